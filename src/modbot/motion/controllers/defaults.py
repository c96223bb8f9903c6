"""Default gains for each law, derived from the joint's own model, and a controller factory.

The computed-torque gains start from the thesis's Table 5.2 (taken from Sarmanho 2014); the
others are designed here from the third-order model of the joint, so they follow the
module's actuator and load instead of being numbers tuned for one machine.

How Table 5.2 is read. The thesis gives KD = 80, λ = 20, 20, 30, Ka = 20, 40, 60 without units.
λ (1/s) and Ka (1/s) are rates whatever the machine. KD multiplies s (m/s) to give a force,
and the error dynamics on s are H·ṡ = −KD·s: taken as 80 N·s/m, s would decay at
80/8.5 ≈ 9 1/s on our z joint (8.5 kg moving) — slower than λ, the opposite of the design
intent, and the joint would be 1.6 kN/m soft (5 mm of error against 8 N of unmodelled force,
measured: RMS 5.3 mm). Read as a rate, KD_i = 80 1/s × H_ii, s decays at 80 1/s, four times
faster than q̃ on the surface, on every joint whatever its mass. The inner force loop must be
faster still than that outer loop (time-scale separation of a cascade): Ka = 3 × 80 = 240 1/s
rather than 20–60 1/s (the valve's 1.6 ms spool lag allows it). `table_5_2_literal` keeps the
unscaled numbers so the difference can be measured.

Two additions the thesis does not have, both needed to meet 0.1 mm against a model mismatch:
Slotine–Li adaptation of a constant force and of the friction level (Γ = 50 1/s × KD, an
integral time of 20 ms), and a friction-compensation smoothing ε chosen so that its
stiffness near rest, F_c·λ/ε, keeps the joint's "friction mode" at 200 rad/s — below the force
loop's bandwidth (a light joint with ε = 2 mm/s hunts at ±0.7 mm).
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

# Table 5.2 (thesis §5.2.2): KD, λ, Ka for joints 1, 2, 3.
TABLE_5_2: dict[str, tuple[float, float, float]] = {
    "kd": (80.0, 80.0, 80.0),
    "lam": (20.0, 20.0, 30.0),
    "ka": (20.0, 40.0, 60.0),
}

# Table 5.2 read as rates (see the module docstring), 1/s.
KD_RATE = 80.0
FORCE_LOOP_RATE = 3.0 * KD_RATE
ADAPTATION_RATE = 50.0
FRICTION_MODE_RAD_S = 200.0

_CONTROLLERS: dict[str, type[JointController]] = {
    "pid": PidController,
    "pva": PvaController,
    "smc": SlidingModeController,
    "ct": ComputedTorqueController,
}


def table_5_2_literal(joint: int) -> ComputedTorqueGains:
    """Table 5.2 as printed (KD taken as N·s/m), no adaptation: the thesis's gains unscaled."""
    column = min(joint, len(TABLE_5_2["kd"]) - 1)
    return ComputedTorqueGains(
        kd=TABLE_5_2["kd"][column], lam=TABLE_5_2["lam"][column], ka=TABLE_5_2["ka"][column]
    )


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
        literal = table_5_2_literal(joint)
        kd = KD_RATE * model.inertia
        friction = model.actuator.friction.coulomb
        return ComputedTorqueGains(
            kd=kd,
            lam=literal.lam,
            ka=FORCE_LOOP_RATE,
            friction_smoothing=max(
                friction * literal.lam / (model.inertia * FRICTION_MODE_RAD_S**2), 1e-4
            ),
            adapt_load=ADAPTATION_RATE * kd,
            adapt_friction=ADAPTATION_RATE * kd,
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
