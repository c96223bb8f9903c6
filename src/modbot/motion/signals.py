"""What flows through one joint's control loop each tick: reference in, sensors in, volts out.

These are the only types a module's own 1 kHz loop handles, so they hold one joint's scalars
(plain floats, no arrays): a module never sees another module's state. `slots=True` keeps
creating them cheap enough to build one per tick.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class JointReference:
    """The desired motion of one joint at one instant, as the planner sent it.

    `force_ff` is the model's force (or torque) along the desired trajectory,
    [H(qd)·q̈d + C(qd, q̇d)·q̇d + g(qd)] for this joint, and `inertia` the diagonal term
    H_ii(qd): the leader computes both from the robot's dynamics so that each module can
    apply computed-torque control with its own measurements only.
    """

    position: float
    velocity: float = 0.0
    acceleration: float = 0.0
    jerk: float = 0.0
    force_ff: float = 0.0
    inertia: float = 0.0


@dataclass(frozen=True, slots=True)
class JointMeasurement:
    """One joint's sensors as the hardware gives them: gauge pressures in Pa, SI otherwise."""

    position: float
    pressure_a: float
    pressure_b: float
    acceleration: float


@dataclass(frozen=True, slots=True)
class JointEstimate:
    """The state a control law works on: filtered position, velocity and acceleration."""

    position: float
    velocity: float
    acceleration: float
