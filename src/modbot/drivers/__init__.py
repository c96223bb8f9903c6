"""A module's hardware boundary: the `Driver` protocol and its simulated implementation.

The real drivers implement the same protocol, each in its own module: `spi` (the Pi ↔
microcontroller link, frames in `spi_frames`), `can_position` (the position sensor on
CAN), `modbus` (Modbus TCP remote I/O), with their lifecycle and fault latch in
`lifecycle` and their selection from a hardware file in `hardware_file`. They are not
imported here, so that importing the package needs neither python-can nor pymodbus.
"""

from modbot.drivers.driver import Driver, DriverFault, JointReading, SensorGap
from modbot.drivers.sim import SimDriver

__all__ = ["Driver", "DriverFault", "JointReading", "SensorGap", "SimDriver"]
