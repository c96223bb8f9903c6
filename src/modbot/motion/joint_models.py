"""What each module's controller knows about its own joint, from the recognised robot.

Self-configuration gives every module its actuator data (from its catalogue type) and the
leader tells it the inertia it moves (H_ii of the robot model at mid-travel). The world's
payload and extra friction are, by design, not in here.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from modbot.motion.controllers.base import JointController
from modbot.motion.controllers.defaults import make_controller
from modbot.motion.errors import MotionError
from modbot.motion.gains import Gains
from modbot.motion.pneumatics import PneumaticJointModel
from modbot.motion.robot_protocol import RobotLike


def joint_models(robot: RobotLike, q: np.ndarray | None = None) -> tuple[PneumaticJointModel, ...]:
    """One `PneumaticJointModel` per joint, inertia from H(q) (default: mid-travel)."""
    limits = np.asarray(robot.joint_limits, dtype=float)
    at = limits.mean(axis=1) if q is None else np.asarray(q, dtype=float)
    inertia = np.diagonal(robot.mass_matrix(at))
    models = []
    for j, module in enumerate(robot.modules):
        actuator = getattr(module.type, "actuator", None)
        if actuator is None:
            raise MotionError(f"module {module.id!r} (joint {j + 1}) has no actuator to control")
        models.append(
            PneumaticJointModel(
                actuator, float(limits[j, 0]), float(limits[j, 1]), float(inertia[j])
            )
        )
    return tuple(models)


def make_controllers(
    robot: RobotLike,
    kind: str,
    gains: Sequence[Gains | Mapping[str, Any] | None] | None = None,
) -> list[JointController]:
    """A controller of one kind for every joint, default gains unless given per joint."""
    models = joint_models(robot)
    if gains is not None and len(gains) != len(models):
        raise MotionError(f"{len(gains)} gain sets given for a robot with {len(models)} joints")
    return [
        make_controller(kind, model, j, None if gains is None else gains[j])
        for j, model in enumerate(models)
    ]
