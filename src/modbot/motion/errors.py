"""Errors the motion layer raises for bad key points, impossible trajectories and bad gains.

Each message names the offending item (point index, joint and module, gain name) and what was
expected, so that the CLI can print it as one line and a skill can return it to the user.
"""

from __future__ import annotations

from dataclasses import dataclass

from modbot.errors import ModbotError


class MotionError(ModbotError):
    """Base class of the motion layer's errors."""


class TrajectoryError(MotionError):
    """A trajectory cannot be built or read as asked (bad times, bad points, bad message)."""


@dataclass(frozen=True)
class RejectedPoint:
    """A key point outside the workspace: which point, which joint, and by how much.

    `excess` is in the joint's unit (metres for a linear module, radians for a rotary one):
    how far beyond its nearest limit the joint would have to go to reach the point. `joint`
    is the 0-based index; messages count joints from 1, as the robot model's do.
    """

    index: int
    point: tuple[float, ...]
    joint: int
    module_id: str
    value: float
    limit: float
    excess: float

    def describe(self) -> str:
        coordinates = ", ".join(f"{c:g}" for c in self.point)
        return (
            f"point {self.index} ({coordinates}) needs joint {self.joint + 1} "
            f"(module {self.module_id!r}) at {self.value:.4f}, beyond its limit "
            f"{self.limit:.4f} by {self.excess:.4f}"
        )

    def as_dict(self) -> dict[str, object]:
        return {
            "index": self.index,
            "point": list(self.point),
            "joint": self.joint,
            "module_id": self.module_id,
            "value": self.value,
            "limit": self.limit,
            "excess_m": self.excess,
        }


class PointsOutsideWorkspaceError(TrajectoryError):
    """One or more key points cannot be reached; every rejected point is listed."""

    def __init__(self, rejected: tuple[RejectedPoint, ...]) -> None:
        self.rejected = rejected
        details = "; ".join(r.describe() for r in rejected)
        super().__init__(f"{len(rejected)} key point(s) outside the workspace: {details}")


class LimitViolationError(TrajectoryError):
    """The spline asks a joint for more speed or force than its module can give."""


class GainsError(MotionError):
    """A controller's gains are unknown, missing, not finite or outside their valid range."""
