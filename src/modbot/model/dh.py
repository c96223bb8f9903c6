"""The standard Denavit–Hartenberg table, derived from the composed joint frames.

The kinematic model is the chain of fixed frames and joint motions (see `links`); the DH table
is a report derived from it, as the thesis asks (§3.2): θ, d, a, α per link with
A_i = Rz(θ_i)·Tz(d_i)·Tx(a_i)·Rx(α_i), plus a fixed base transform (robot base frame → DH
frame 0) and tool transform (DH frame n → tool) where the chain needs them.

DH leaves choices open, made here so that offsets vanish where the geometry allows:
* each axis line passes through its module's joint frame origin (for a prismatic joint any
  parallel line would do; the module's own keeps the table close to the hardware);
* between parallel axes the common normal starts at the previous frame's origin (d = 0);
* on coinciding axes the frame is not moved or turned;
* frame 0 sits on joint 1's axis, at the foot of the base origin, x along the base's x where
  it can.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from modbot.model.links import LinkSpec
from modbot.model.transforms import Matrix, cross3, homogeneous, rot_x, rot_z

_PARALLEL = 1e-9
_SNAP = 1e-12


@dataclass(frozen=True)
class DHRow:
    """One link of the standard DH table; the joint variable's field holds its q = 0 value."""

    theta: float
    d: float
    a: float
    alpha: float
    joint: str

    def matrix(self, q: float = 0.0) -> Matrix:
        theta = self.theta + (q if self.joint == "R" else 0.0)
        d = self.d + (q if self.joint == "P" else 0.0)
        return dh_matrix(theta, d, self.a, self.alpha)


def dh_matrix(theta: float, d: float, a: float, alpha: float) -> Matrix:
    rotation_z = homogeneous(rot_z(theta))
    rotation_z[2, 3] = d
    twist = homogeneous(rot_x(alpha))
    twist[0, 3] = a
    return rotation_z @ twist


@dataclass(frozen=True)
class DHModel:
    rows: tuple[DHRow, ...]
    base_transform: Matrix
    tool_transform: Matrix

    def fk(self, q: Sequence[float] | Matrix) -> Matrix:
        transform = self.base_transform.copy()
        for row, value in zip(self.rows, q, strict=True):
            transform = transform @ row.matrix(float(value))
        return transform @ self.tool_transform


def zero_frames(links: Sequence[LinkSpec]) -> list[Matrix]:
    """Each joint's frame in the base frame with every joint at zero."""
    frames = []
    current = np.eye(4)
    for link in links:
        current = current @ link.parent_to_joint
        frames.append(current)
    return frames


def axis_lines(links: Sequence[LinkSpec]) -> list[tuple[Matrix, Matrix]]:
    """(point, direction) of every joint axis at q = 0, through each joint frame's origin."""
    return [(f[:3, 3].copy(), f[:3, 2].copy()) for f in zero_frames(links)]


def derive_dh(links: Sequence[LinkSpec], tool_in_last: Matrix) -> DHModel:
    frames = zero_frames(links)
    tool = frames[-1] @ tool_in_last
    lines = axis_lines(links)
    point, direction = lines[0]
    origin = point + (np.zeros(3) - point) @ direction * direction
    frame = _frame(origin, _perpendicular(np.array([1.0, 0.0, 0.0]), direction), direction)
    base_transform = frame
    rows = []
    for index, link in enumerate(links):
        if index + 1 < len(links):
            following = _next_frame(frame, *lines[index + 1])
        else:
            following = _last_frame(frame, tool)
        rows.append(_row(frame, following, link.joint))
        frame = following
    tool_transform = np.linalg.inv(frame) @ tool
    return DHModel(
        rows=tuple(rows),
        base_transform=_clean(base_transform),
        tool_transform=_clean(tool_transform),
    )


def _frame(origin: Matrix, x: Matrix, z: Matrix) -> Matrix:
    x = x / np.linalg.norm(x)
    z = z / np.linalg.norm(z)
    return homogeneous(np.column_stack([x, cross3(z, x), z]), origin)


def _perpendicular(preferred: Matrix, z: Matrix) -> Matrix:
    """`preferred` made perpendicular to z, or another base axis if it is (nearly) along z."""
    for candidate in (preferred, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])):
        projected = candidate - (candidate @ z) * z
        if np.linalg.norm(projected) > 0.1:
            return projected / np.linalg.norm(projected)
    raise AssertionError("no axis perpendicular to z")  # unreachable for a unit z


def _next_frame(frame: Matrix, point: Matrix, direction: Matrix) -> Matrix:
    """DH frame i from frame i-1 and the line of joint i+1."""
    origin, z_previous, x_previous = frame[:3, 3], frame[:3, 2], frame[:3, 0]
    cross = cross3(z_previous, direction)
    offset = point - origin
    if np.linalg.norm(cross) > _PARALLEL:
        normal = cross / np.linalg.norm(cross)
        # Feet of the common normal on both lines.
        matrix = np.column_stack([z_previous, -direction])
        s, t = np.linalg.lstsq(matrix, offset - (offset @ normal) * normal, rcond=None)[0]
        foot_previous = origin + s * z_previous
        foot_next = point + t * direction
        gap = foot_next - foot_previous
        x = gap / np.linalg.norm(gap) if np.linalg.norm(gap) > _PARALLEL else normal
        return _frame(foot_next, x, direction)
    along = offset - (offset @ z_previous) * z_previous
    if np.linalg.norm(along) > _PARALLEL:
        return _frame(origin + along, along, direction)
    return _frame(origin, x_previous, direction)


def _last_frame(frame: Matrix, tool: Matrix) -> Matrix:
    """Frame n on the last joint's line, as close to the tool frame as DH allows."""
    origin, z_previous, x_previous = frame[:3, 3], frame[:3, 2], frame[:3, 0]
    offset = tool[:3, 3] - origin
    radial = offset - (offset @ z_previous) * z_previous
    if np.linalg.norm(radial) > _PARALLEL:
        x = radial / np.linalg.norm(radial)
    else:
        projected = tool[:3, 0] - (tool[:3, 0] @ z_previous) * z_previous
        x = projected / np.linalg.norm(projected) if np.linalg.norm(projected) > 0.1 \
            else x_previous
    z_tool = tool[:3, 2] - (tool[:3, 2] @ x) * x
    z = z_tool / np.linalg.norm(z_tool) if np.linalg.norm(z_tool) > 0.1 else z_previous
    return _frame(origin + (offset @ z_previous) * z_previous + radial, x, z)


def _row(previous: Matrix, following: Matrix, joint: str) -> DHRow:
    x0, z0, o0 = previous[:3, 0], previous[:3, 2], previous[:3, 3]
    x1, z1, o1 = following[:3, 0], following[:3, 2], following[:3, 3]
    theta = math.atan2(float(cross3(x0, x1) @ z0), float(x0 @ x1))
    alpha = math.atan2(float(cross3(z0, z1) @ x1), float(z0 @ z1))
    return DHRow(
        theta=_snap(theta),
        d=_snap(float((o1 - o0) @ z0)),
        a=_snap(float((o1 - o0) @ x1)),
        alpha=_snap(alpha),
        joint=joint,
    )


def _snap(value: float) -> float:
    return 0.0 if abs(value) < _SNAP else value


def _clean(transform: Matrix) -> Matrix:
    cleaned = transform.copy()
    cleaned[np.abs(cleaned) < _SNAP] = 0.0
    return cleaned
