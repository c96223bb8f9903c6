"""Closed-form inverse kinematics (position) for the geometries recognised by `structure`.

Each solver is built once from the chain's axis lines and tool point at q = 0 (base frame),
packed into a parameter vector, and evaluated by one compiled function that computes every
candidate joint vector, turns revolute angles by whole turns into their ranges, and picks
the candidate within the limits closest to q0 (or, when none is inside, the one that
violates the limits least, so the caller can say which joint by how much). None of them
assumes a particular DH table: they use the geometry the recognition found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from modbot.model.kernels import forward
from modbot.model.transforms import Matrix

CARTESIAN = 0
CYLINDRICAL = 1
SCARA = 2
_KINDS = {"cartesian": CARTESIAN, "cylindrical": CYLINDRICAL, "scara": SCARA}


@dataclass(frozen=True)
class ClosedFormSolver:
    """Which closed form, and its parameters (see `_candidates` for the layout)."""

    kind: int
    parameters: Matrix


def _signed_angle(u: Matrix, v: Matrix, axis: Matrix) -> float:
    return math.atan2(float(np.cross(u, v) @ axis), float(u @ v))


def closed_form_solver(
    geometry: str, lines: Sequence[tuple[Matrix, Matrix]], tool_point: Matrix
) -> ClosedFormSolver | None:
    """The solver for a recognised 3-joint geometry, or None where none is known."""
    if len(lines) != 3 or geometry not in _KINDS:
        return None
    kind = _KINDS[geometry]
    if kind == CARTESIAN:
        inverse = np.linalg.inv(np.column_stack([direction for _, direction in lines]))
        parameters = np.concatenate([inverse.ravel(), tool_point])
    elif kind == CYLINDRICAL:
        (centre, axis), (_, lift), (_, reach) = lines
        start = tool_point - centre
        height0 = float(start @ axis)
        radial0 = start - height0 * axis
        parameters = np.concatenate(
            [centre, axis, reach, radial0,
             [height0, float(lift @ axis), float(radial0 @ reach), float(radial0 @ radial0)]]
        )
    else:
        (first, axis), (second, _), (_, lift) = lines

        def flat(point: Matrix) -> Matrix:
            return point - float(point @ axis) * axis

        o1, o2, tip = flat(first), flat(second), flat(tool_point)
        parameters = np.concatenate(
            [axis, o1, o2, tip,
             [float(lift @ axis), float(tool_point @ axis), float(np.linalg.norm(o2 - o1)),
              float(np.linalg.norm(tip - o2)), _signed_angle(o2 - o1, tip - o2, axis)]]
        )
    return ClosedFormSolver(kind, np.ascontiguousarray(parameters, dtype=float))


@njit(cache=True)
def _dot(a, b):  # type: ignore[no-untyped-def]
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def _angle_about(u, v, axis):  # type: ignore[no-untyped-def]
    cx = u[1] * v[2] - u[2] * v[1]
    cy = u[2] * v[0] - u[0] * v[2]
    cz = u[0] * v[1] - u[1] * v[0]
    return math.atan2(cx * axis[0] + cy * axis[1] + cz * axis[2], _dot(u, v))


@njit(cache=True)
def _candidates(kind, p, point, out):  # type: ignore[no-untyped-def]
    """Fill out (2, 3) with candidate joint vectors; return (count, distance out of reach)."""
    if kind == CARTESIAN:
        for r in range(3):
            total = 0.0
            for c in range(3):
                total += p[3 * r + c] * (point[c] - p[9 + c])
            out[0, r] = total
        return 1, 0.0
    if kind == CYLINDRICAL:
        centre, axis, reach, radial0 = p[0:3], p[3:6], p[6:9], p[9:12]
        height0, lift, b, c = p[12], p[13], p[14], p[15]
        offset = point - centre
        height = _dot(offset, axis)
        radial = offset - height * axis
        radius2 = _dot(radial, radial)
        q2 = (height - height0) / lift
        discriminant = b * b - c + radius2
        if discriminant < 0.0:
            return 0, math.sqrt(max(c - b * b, 0.0)) - math.sqrt(radius2)
        for index in range(2):
            sign = 1.0 if index == 0 else -1.0
            q3 = -b + sign * math.sqrt(discriminant)
            moved = radial0 + q3 * reach
            out[index, 0] = _angle_about(moved, radial, axis) if radius2 > 0.0 else 0.0
            out[index, 1] = q2
            out[index, 2] = q3
        return 2, 0.0
    axis, o1, o2, tip = p[0:3], p[3:6], p[6:9], p[9:12]
    lift, height0, l1, l2, phi0 = p[12], p[13], p[14], p[15], p[16]
    along = _dot(point, axis)
    q3 = (along - height0) / lift
    target = point - along * axis - o1
    distance = math.sqrt(_dot(target, target))
    if distance > l1 + l2:
        return 0, distance - (l1 + l2)
    if distance < abs(l1 - l2):
        return 0, abs(l1 - l2) - distance
    cosine = (distance * distance - l1 * l1 - l2 * l2) / (2.0 * l1 * l2) if l1 * l2 > 0 else 1.0
    spread = math.acos(max(-1.0, min(1.0, cosine)))
    arm = tip - o2
    for index in range(2):
        phi = spread if index == 0 else -spread
        q2 = (phi - phi0 + math.pi) % (2.0 * math.pi) - math.pi
        cosine2, sine2 = math.cos(q2), math.sin(q2)
        turned = arm * cosine2 + np.cross(axis, arm) * sine2
        reached = o2 + turned - o1
        out[index, 0] = _angle_about(reached, target, axis) if distance > 0.0 else 0.0
        out[index, 1] = q2
        out[index, 2] = q3
    return 2, 0.0


@njit(cache=True)
def solve(kind, parameters, point, kinds, lower, upper, q0, use_q0, placements, tool):  # type: ignore[no-untyped-def]
    """(q, inside, candidates found, residual or distance out of reach) for a target point.

    ``q`` is the candidate within the limits closest to ``q0`` (the first one without q0),
    else the candidate with the least total limit violation. With a solution inside the
    limits the last value is its residual, checked by forward kinematics; with no candidate
    at all it is how far the point is out of reach.
    """
    found = np.empty((2, 3))
    count, distance = _candidates(kind, parameters, point, found)
    best = np.zeros(3)
    best_inside = False
    best_score = np.inf
    for index in range(count):
        excess = 0.0
        for k in range(3):
            value = found[index, k]
            if kinds[k] == 0:
                value = (value + math.pi) % (2.0 * math.pi) - math.pi
                if value < lower[k] - 1e-12:
                    value += 2.0 * math.pi
                elif value > upper[k] + 1e-12:
                    value -= 2.0 * math.pi
            found[index, k] = value
            excess += max(lower[k] - value, 0.0) + max(value - upper[k], 0.0)
        inside = excess <= 1e-12
        if inside:
            score = 0.0
            if use_q0:
                for k in range(3):
                    score += (found[index, k] - q0[k]) ** 2
            if not best_inside or score < best_score:
                best_inside = True
                best_score = score
                for k in range(3):
                    best[k] = min(max(found[index, k], lower[k]), upper[k])
        elif not best_inside and excess < best_score:
            best_score = excess
            best[:] = found[index]
    if best_inside:
        end = forward(placements, kinds, tool, best)
        distance = math.sqrt((end[0, 3] - point[0]) ** 2 + (end[1, 3] - point[1]) ** 2
                             + (end[2, 3] - point[2]) ** 2)
    return best, best_inside, count, distance
