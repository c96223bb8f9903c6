"""A module's hardware boundary: the `Driver` protocol and its simulated implementation.

Real drivers (CAN position sensor, SPI converters) are out of scope for now; they will
implement the same protocol.
"""

from modbot.drivers.driver import Driver, DriverFault, JointReading, SensorGap
from modbot.drivers.sim import SimDriver

__all__ = ["Driver", "DriverFault", "JointReading", "SensorGap", "SimDriver"]
