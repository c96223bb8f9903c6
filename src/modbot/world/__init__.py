"""The physical stand-in: pneumatic servo-positioners driving the MuJoCo rigid body.

`SimulatedWorld` is what a module's driver talks to in simulation; `SensorReading` is one
sample of all its sensors. See `modbot.world.simulated_world` for the coupling scheme.
"""

from modbot.world.parameters import WorldConfigurationError
from modbot.world.sensors import SensorReading
from modbot.world.simulated_world import SimulatedWorld

__all__ = ["SensorReading", "SimulatedWorld", "WorldConfigurationError"]
