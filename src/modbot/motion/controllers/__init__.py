"""Per-joint control laws: PID, PVA, sliding mode and computed torque (R-CTL-1)."""

from modbot.motion.controllers.base import JointController
from modbot.motion.controllers.computed_torque import ComputedTorqueController
from modbot.motion.controllers.defaults import (
    TABLE_5_2,
    default_gains,
    make_controller,
    table_5_2_literal,
)
from modbot.motion.controllers.pid import PidController
from modbot.motion.controllers.pva import PvaController
from modbot.motion.controllers.sliding_mode import SlidingModeController

__all__ = [
    "TABLE_5_2",
    "ComputedTorqueController",
    "JointController",
    "PidController",
    "PvaController",
    "SlidingModeController",
    "default_gains",
    "make_controller",
    "table_5_2_literal",
]
