"""The part of the robot model that planning and control use, stated as a protocol.

`modbot.model`'s robot satisfies it; so can a small stand-in in a test. Keeping the surface
this narrow is what lets the motion layer be tested and reasoned about on its own. The
dynamics are taken from the robot's pinocchio model directly rather than through the robot's
per-call methods: the planner samples them hundreds of times per plan, and the raw calls on
one reused `Data` cost about a tenth as much.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np


class JointViolationLike(Protocol):
    @property
    def joint(self) -> int: ...
    @property
    def module_id(self) -> str: ...
    @property
    def value(self) -> float: ...
    @property
    def limit(self) -> float: ...
    @property
    def excess(self) -> float: ...


class ContainmentLike(Protocol):
    @property
    def inside(self) -> bool: ...
    @property
    def violations(self) -> Sequence[JointViolationLike]: ...


class IKResultLike(Protocol):
    @property
    def q(self) -> np.ndarray: ...
    @property
    def converged(self) -> bool: ...
    @property
    def error(self) -> float: ...


class ModuleLike(Protocol):
    @property
    def id(self) -> str: ...
    @property
    def type(self) -> Any: ...


class RobotLike(Protocol):
    """A serial robot with joint limits, kinematics and rigid-body dynamics."""

    @property
    def n(self) -> int: ...

    @property
    def modules(self) -> Sequence[ModuleLike]: ...

    @property
    def joint_types(self) -> Sequence[str]:
        """'P' (prismatic, metres) or 'R' (revolute, radians) per joint."""

    @property
    def joint_limits(self) -> np.ndarray: ...

    @property
    def velocity_limits(self) -> np.ndarray: ...

    @property
    def force_limits(self) -> np.ndarray: ...

    @property
    def pinocchio_model(self) -> Any:
        """The rigid-body model (pinocchio `Model`) the planner samples the dynamics with."""

    def contains(self, point: Any) -> ContainmentLike: ...

    def ik(self, target: Any, q0: Any = None) -> IKResultLike: ...

    def mass_matrix(self, q: Any) -> np.ndarray: ...
