"""Default gains for each law, derived from the joint's own model, and a controller factory.

Only the computed-torque gains come from the seed (Table 5.2, taken from Sarmanho 2014); the
others are designed here from the third-order model of the joint, so they follow the
module's actuator and load instead of being numbers tuned for one machine.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from modbot.motion.controllers.base import JointController
from modbot.motion.controllers.computed_torque import ComputedTorqueController
from modbot.motion.controllers.pid import PidController
from modbot.motion.controllers.pva import PvaController
from modbot.motion.controllers.sliding_mode import SlidingModeController
from modbot.motion.errors import GainsError
from modbot.motion.estimator import StateEstimator
from modbot.motion.gains import (
    CONTROLLER_KINDS,
    ComputedTorqueGains,
    Gains,
    PidGains,
    PvaGains,
    SlidingModeGains,
)
from modbot.motion.pneumatics import PneumaticJointModel

# Table 5.2 (seed §5.2.2): KD, λ, Ka for joints 1, 2, 3.
TABLE_5_2: dict[str, tuple[float, float, float]] = {
    "kd": (80.0, 80.0, 80.0),
    "lam": (20.0, 20.0, 30.0),
    "ka": (20.0, 40.0, 60.0),
}

_CONTROLLERS: dict[str, type[JointController]] = {
    "pid": PidController,
    "pva": PvaController,
    "smc": SlidingModeController,
    "ct": ComputedTorqueController,
}


def default_gains(kind: str, model: PneumaticJointModel, joint: int) -> Gains:
    """The gains a joint starts with for a control law (`joint` picks the Table 5.2 column)."""
    plant = model.third_order()
    omega = plant.natural_frequency_rad_s
    if kind == "pid":
        # Pneumatic PID is limited by the plant's low damping: with u = kp·e + kd·ė the loop
        # s³ + a2·s² + (a1 + b0·kd)·s + b0·kp is stable only while b0·kp < a2·(a1 + b0·kd).
        kd = plant.a1 / plant.b0
        kp = 0.5 * plant.a2 * (plant.a1 + plant.b0 * kd) / plant.b0
        return PidGains(kp=kp, ki=2.0 * kp, kd=kd, derivative_filter_s=0.002, integral_limit_v=1.0)
    if kind == "pva":
        # Three poles at 2ωn: faster than the open loop, well inside the valve's 100 Hz.
        pole = complex(-2.0 * omega, 0.0)
        return PvaGains.from_poles(plant, (pole, pole, pole))
    if kind == "smc":
        # Error surface ë + 2ζω·ė + ω²·e = 0 with ω = 2ωn, ζ = 1; the layer is reached in 5 ms.
        w = 2.0 * omega
        phi = 2.0
        return SlidingModeGains(c1=w * w, c2=2.0 * w, c3=1.0, eta=phi / 0.005, phi=phi)
    if kind == "ct":
        column = min(joint, len(TABLE_5_2["kd"]) - 1)
        return ComputedTorqueGains(
            kd=TABLE_5_2["kd"][column], lam=TABLE_5_2["lam"][column], ka=TABLE_5_2["ka"][column]
        )
    raise GainsError(f"unknown controller {kind!r}: expected one of {list(CONTROLLER_KINDS)}")


def make_controller(
    kind: str,
    model: PneumaticJointModel,
    joint: int,
    gains: Gains | Mapping[str, Any] | None = None,
    estimator: StateEstimator | None = None,
) -> JointController:
    """A controller of the named kind ('pid', 'pva', 'smc', 'ct') for one joint."""
    if kind not in _CONTROLLERS:
        raise GainsError(f"unknown controller {kind!r}: expected one of {list(CONTROLLER_KINDS)}")
    chosen = gains if gains is not None else default_gains(kind, model, joint)
    return _CONTROLLERS[kind](model, chosen, estimator)
