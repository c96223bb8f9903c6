"""The simulated driver: one joint of a `SimulatedWorld` seen as a module's hardware.

The driver only reads the world's sensors and sets its valve; it never advances time.
Whoever owns the clock steps the world (in lock-step simulation, the world is one more
participant on the simulated clock: every module's loop runs sense → control → actuate
through its driver, then the world is stepped to the next tick with the valve voltages the
drivers left in it). That keeps one code path for simulation and hardware: on hardware the
physics simply happens between two reads.
"""

from __future__ import annotations

from modbot.drivers.driver import JointReading
from modbot.world import SimulatedWorld, WorldConfigurationError


class SimDriver:
    """The `Driver` of joint `joint` of `world`."""

    def __init__(self, world: SimulatedWorld, joint: int) -> None:
        if not 0 <= joint < world.n:
            raise WorldConfigurationError(
                f"joint {joint} does not exist; the world has joints 0..{world.n - 1}"
            )
        self.world = world
        self.joint = joint
        self._centre = float(world.valve_centres[joint])

    def read_sensors(self) -> JointReading:
        reading = self.world.read_sensors()
        j = self.joint
        return JointReading(
            time=reading.time,
            position=float(reading.position[j]),
            pressure_a=float(reading.pressure_a[j]),
            pressure_b=float(reading.pressure_b[j]),
            acceleration=float(reading.acceleration[j]),
        )

    def set_valve(self, volts: float) -> None:
        self.world.set_valve(self.joint, volts)

    def stop(self) -> None:
        self.world.set_valve(self.joint, self._centre)
