"""Closed-form inverse kinematics (position) for the geometries recognised by `structure`.

Each solver is built once from the chain's axis lines and tool point at q = 0 (base frame)
and returns every candidate joint vector for a target point, ignoring joint limits (the
caller picks one within limits, or reports which joint is exceeded and by how much). None of
them assumes a particular DH table: they use the geometry the recognition found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from modbot.model.transforms import Matrix


@dataclass(frozen=True)
class Candidates:
    """Joint vectors reaching the target, or none and how far the target is from reach."""

    solutions: tuple[Matrix, ...]
    distance: float = 0.0


def _signed_angle(u: Matrix, v: Matrix, axis: Matrix) -> float:
    return math.atan2(float(np.cross(u, v) @ axis), float(u @ v))


def _rotate(vector: Matrix, axis: Matrix, angle: float) -> Matrix:
    """Rodrigues' rotation of a vector perpendicular to axis."""
    return vector * math.cos(angle) + np.cross(axis, vector) * math.sin(angle)


class CartesianSolver:
    """P P P: p = p0 + U·q, a linear system."""

    def __init__(self, axes: Sequence[Matrix], tool_point: Matrix) -> None:
        self._inverse = np.linalg.inv(np.column_stack(axes))
        self._origin = np.asarray(tool_point, dtype=float)

    def candidates(self, point: Matrix) -> Candidates:
        return Candidates((self._inverse @ (point - self._origin),))


class CylindricalSolver:
    """R P P: height from joint 2, radius from joint 3, angle from joint 1."""

    def __init__(self, lines: Sequence[tuple[Matrix, Matrix]], tool_point: Matrix) -> None:
        (self._centre, self._axis), (_, lift), (_, reach) = lines[:3]
        start = tool_point - self._centre
        self._height0 = float(start @ self._axis)
        self._lift = float(lift @ self._axis)
        self._radial0 = start - self._height0 * self._axis
        self._reach = reach
        self._b = float(self._radial0 @ reach)
        self._c = float(self._radial0 @ self._radial0)

    def candidates(self, point: Matrix) -> Candidates:
        offset = point - self._centre
        height = float(offset @ self._axis)
        radial = offset - height * self._axis
        radius2 = float(radial @ radial)
        q2 = (height - self._height0) / self._lift
        discriminant = self._b * self._b - self._c + radius2
        if discriminant < 0:
            inner = math.sqrt(self._c - self._b * self._b)
            return Candidates((), distance=inner - math.sqrt(radius2))
        solutions = []
        for sign in (1.0, -1.0):
            q3 = -self._b + sign * math.sqrt(discriminant)
            moved = self._radial0 + q3 * self._reach
            q1 = _signed_angle(moved, radial, self._axis) if radius2 > 0 else 0.0
            solutions.append(np.array([q1, q2, q3]))
        return Candidates(tuple(solutions))


class ScaraSolver:
    """R R P with parallel axes: a planar two-link arm plus a vertical joint."""

    def __init__(self, lines: Sequence[tuple[Matrix, Matrix]], tool_point: Matrix) -> None:
        (first, axis), (second, _), (_, lift) = lines[:3]
        self._axis = axis
        self._lift = float(lift @ axis)
        self._height0 = float(tool_point @ axis)
        self._o1 = self._flat(first)
        self._o2 = self._flat(second)
        self._tip = self._flat(tool_point)
        self._l1 = float(np.linalg.norm(self._o2 - self._o1))
        self._l2 = float(np.linalg.norm(self._tip - self._o2))
        self._phi0 = _signed_angle(self._o2 - self._o1, self._tip - self._o2, axis)

    def _flat(self, point: Matrix) -> Matrix:
        return point - float(point @ self._axis) * self._axis

    def candidates(self, point: Matrix) -> Candidates:
        q3 = (float(point @ self._axis) - self._height0) / self._lift
        target = self._flat(point) - self._o1
        distance = float(np.linalg.norm(target))
        l1, l2 = self._l1, self._l2
        if distance > l1 + l2:
            return Candidates((), distance=distance - (l1 + l2))
        if distance < abs(l1 - l2):
            return Candidates((), distance=abs(l1 - l2) - distance)
        cosine = (distance**2 - l1**2 - l2**2) / (2.0 * l1 * l2) if l1 * l2 > 0 else 1.0
        spread = math.acos(max(-1.0, min(1.0, cosine)))
        solutions = []
        for phi in (spread, -spread):
            q2 = _wrap(phi - self._phi0)
            tip = self._o2 + _rotate(self._tip - self._o2, self._axis, q2) - self._o1
            q1 = _signed_angle(tip, target, self._axis) if distance > 0 else 0.0
            solutions.append(np.array([q1, q2, q3]))
        return Candidates(tuple(solutions))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


ClosedFormSolver = CartesianSolver | CylindricalSolver | ScaraSolver


def closed_form_solver(
    geometry: str, lines: Sequence[tuple[Matrix, Matrix]], tool_point: Matrix
) -> ClosedFormSolver | None:
    """The solver for a recognised 3-joint geometry, or None where none is known."""
    if len(lines) != 3:
        return None
    if geometry == "cartesian":
        return CartesianSolver([direction for _, direction in lines], tool_point)
    if geometry == "cylindrical":
        return CylindricalSolver(lines, tool_point)
    if geometry == "scara":
        return ScaraSolver(lines, tool_point)
    return None
