"""Inverse kinematics and workspace membership of a recognised chain.

`auto` uses the closed form where the geometry has one (Cartesian, cylindrical, SCARA; for
position targets, or pose targets whose orientation the robot can hold) and otherwise damped
least squares with restarts. `newton` is the thesis's Newton–Raphson with the pseudo-inverse
(Fig. 4.8), `dls` damped least squares. Joint limits are always respected. A target no
solution reaches raises `UnreachableError`, saying how far it is from what the robot reaches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from modbot.errors import ModbotError
from modbot.model import closed_form, kernels
from modbot.model.closed_form import ClosedFormSolver
from modbot.model.errors import UnreachableError
from modbot.model.transforms import Matrix, rotation_angle

METHODS = ("auto", "closed_form", "newton", "dls")


class IKResult(NamedTuple):
    """A joint vector and how well it reaches the target (errors in m and rad).

    A named tuple rather than a dataclass: it is built on every IK call, and closed-form
    solutions take a few microseconds in all.
    """

    q: Matrix
    converged: bool
    iterations: int
    error: float
    method: str
    rotation_error: float = 0.0


@dataclass(frozen=True)
class JointViolation:
    """One joint that would have to leave its range to reach a point."""

    joint: int
    module_id: str
    value: float
    limit: float
    excess: float

    def __str__(self) -> str:
        return (
            f"joint {self.joint + 1} (module {self.module_id}) would need {self.value:.4f}, "
            f"its limit is {self.limit:.4f} ({self.excess:.4f} beyond)"
        )


@dataclass(frozen=True)
class Containment:
    """Whether a point is in the workspace and, if not, why not."""

    point: tuple[float, float, float]
    inside: bool
    violations: tuple[JointViolation, ...] = ()
    distance: float = 0.0
    q: Matrix | None = field(default=None, compare=False)

    def __bool__(self) -> bool:
        return self.inside

    def __str__(self) -> str:
        where = "(" + ", ".join(f"{v:.4f}" for v in self.point) + ")"
        if self.inside:
            return f"point {where} is inside the workspace"
        reasons = [str(v) for v in self.violations]
        if self.distance > 0:
            reasons.append(f"it lies {self.distance:.4f} m from the nearest reachable point")
        return f"point {where} is outside the workspace: " + "; ".join(reasons)


@dataclass(frozen=True)
class ChainKinematics:
    """The arrays the kernels take, plus what IK needs to choose among solutions."""

    placements: Matrix
    kinds: Matrix
    tool: Matrix
    lower: Matrix
    upper: Matrix
    module_ids: tuple[str, ...]
    solver: ClosedFormSolver | None
    restarts: Matrix  # (k, n) fixed restart configurations, spread over the joint ranges
    middle: Matrix  # the default first start: the middle of every joint range

    def fk(self, q: Matrix) -> Matrix:
        result: Matrix = kernels.forward(self.placements, self.kinds, self.tool, q)
        return result


def restart_table(lower: Matrix, upper: Matrix, count: int) -> Matrix:
    """Fixed, well-spread start configurations (a Halton sequence over the joint ranges)."""
    primes = [2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37]
    # One radical inverse per prime (columns share a prime every 12 joints), each computed
    # once for all rows: the table costs O(count · joints) array work, not Python loops.
    fractions = {}
    for base in primes[: len(lower)]:
        fraction = np.zeros(count)
        index = np.arange(1, count + 1)
        scale = 1.0 / base
        while np.any(index):
            fraction += (index % base) * scale
            index //= base
            scale /= base
        fractions[base] = fraction
    columns = np.column_stack(
        [fractions[primes[column % len(primes)]] for column in range(len(lower))]
    ) if len(lower) else np.empty((count, 0))
    table: Matrix = np.asarray(lower) + columns * (np.asarray(upper) - np.asarray(lower))
    return table


def _violations(chain: ChainKinematics, q: Matrix) -> tuple[JointViolation, ...]:
    found = []
    for index, value in enumerate(q):
        low, high = chain.lower[index], chain.upper[index]
        if value < low - 1e-12 or value > high + 1e-12:
            limit = low if value < low else high
            found.append(
                JointViolation(index, chain.module_ids[index], float(value), float(limit),
                               float(abs(value - limit)))
            )
    return tuple(found)


def _fit_revolute(chain: ChainKinematics, q: Matrix) -> Matrix:
    """Shift revolute angles by whole turns into their range where that helps."""
    fitted = q.copy()
    for index in range(len(q)):
        if chain.kinds[index] != kernels.REVOLUTE:
            continue
        for turn in (0.0, 2 * math.pi, -2 * math.pi):
            if chain.lower[index] - 1e-12 <= q[index] + turn <= chain.upper[index] + 1e-12:
                fitted[index] = q[index] + turn
                break
    return fitted


def _as_target(target: object) -> tuple[Matrix, bool]:
    array = np.ascontiguousarray(target, dtype=float)
    if array.shape == (3,):
        pose = np.eye(4)
        pose[:3, 3] = array
        return pose, True
    if array.shape == (4, 4):
        return array, False
    raise ValueError(f"an IK target is a point (3,) or a pose (4, 4), got shape {array.shape}")


def solve(
    chain: ChainKinematics,
    target: object,
    q0: object = None,
    *,
    method: str = "auto",
    tol: float = 1e-6,
    rotation_tol: float = 1e-6,
    max_iterations: int = 100,
    restarts: int = 100,
    strict: bool = True,
) -> IKResult:
    if method not in METHODS:
        raise ModbotError(f"unknown IK method '{method}'; choose one of {', '.join(METHODS)}")
    n = len(chain.kinds)
    start = None if q0 is None else _check_q0(q0, n)
    if chain.solver is not None and method in ("auto", "closed_form"):
        point = np.asarray(target, dtype=float)
        if point.shape == (3,):
            return _closed_form_position(chain, point, start, strict)
    try:
        pose, position_only = _as_target(target)
    except ValueError as error:
        raise ModbotError(str(error)) from None
    if not math.isfinite(float(pose.sum())):  # any NaN or ±inf makes the sum non-finite
        raise ModbotError("the IK target contains NaN or infinite values")
    if method == "closed_form" and chain.solver is None:
        raise ModbotError("this robot's geometry has no closed-form IK; use 'dls' or 'newton'")
    if chain.solver is not None and method in ("auto", "closed_form"):
        result = _closed_form(chain, pose, position_only, start, rotation_tol)
        if result is not None:
            if not result.converged:
                if strict:
                    _raise_unreachable(chain, pose[:3, 3], result)
                if np.all(np.isfinite(result.q)):
                    clipped = np.clip(result.q, chain.lower, chain.upper)
                    return IKResult(clipped, False, 0, result.error, "closed_form")
            return result
        if method == "closed_form":
            raise ModbotError(
                "closed-form IK solves positions (or poses the robot's fixed orientation "
                "matches); this target's orientation differs"
            )
    numeric = "newton" if method == "newton" else "dls"
    first = start if start is not None else chain.middle
    q, converged, iterations, residual, rotation_error = kernels.solve(
        chain.placements, chain.kinds, chain.tool, pose, position_only, first,
        chain.restarts[: max(0, restarts)], chain.lower, chain.upper, tol, rotation_tol,
        max_iterations, kernels.NEWTON if numeric == "newton" else kernels.DLS,
    )
    if converged:
        return IKResult(q, True, int(iterations), float(residual), numeric,
                        float(rotation_error))
    result = _best_within_limits(chain, pose, position_only, q, int(iterations), numeric)
    if strict:
        _raise_unreachable(chain, pose[:3, 3], result)
    return result


def _best_within_limits(
    chain: ChainKinematics,
    pose: Matrix,
    position_only: bool,
    q: Matrix,
    iterations: int,
    method: str,
) -> IKResult:
    """The best attempt folded and clipped into the joint ranges, with its true residual."""
    inside = np.clip(_fit_revolute(chain, _wrap_revolute(chain, q)), chain.lower, chain.upper)
    reached = chain.fk(inside)
    error = float(np.linalg.norm(reached[:3, 3] - pose[:3, 3]))
    rotation = 0.0 if position_only else rotation_angle(pose[:3, :3] @ reached[:3, :3].T)
    return IKResult(inside, False, iterations, error, method, rotation)


def _wrap_revolute(chain: ChainKinematics, q: Matrix) -> Matrix:
    revolute = chain.kinds == kernels.REVOLUTE
    return np.where(revolute, (q + math.pi) % (2 * math.pi) - math.pi, q)


def _check_q0(q0: object, n: int) -> Matrix:
    array = np.ascontiguousarray(q0, dtype=float)
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise ModbotError(f"q0 must be {n} finite joint values, got {np.asarray(q0).tolist()}")
    return array


def _closed_form_point(
    chain: ChainKinematics, point: Matrix, start: Matrix | None
) -> tuple[Matrix, bool, int, float]:
    assert chain.solver is not None
    q, inside, count, distance = closed_form.solve(
        chain.solver.kind, chain.solver.parameters, np.ascontiguousarray(point), chain.kinds,
        chain.lower, chain.upper, chain.middle if start is None else start, start is not None,
        chain.placements, chain.tool,
    )
    return q, bool(inside), int(count), float(distance)


def _closed_form_position(
    chain: ChainKinematics, point: Matrix, start: Matrix | None, strict: bool
) -> IKResult:
    """Position targets on a closed-form geometry: the fast path, a few microseconds."""
    if not (math.isfinite(point[0]) and math.isfinite(point[1]) and math.isfinite(point[2])):
        raise ModbotError("the IK target contains NaN or infinite values")
    assert chain.solver is not None
    q, inside, count, residual = closed_form.solve(
        chain.solver.kind, chain.solver.parameters, np.ascontiguousarray(point), chain.kinds,
        chain.lower, chain.upper, chain.middle if start is None else start, start is not None,
        chain.placements, chain.tool,
    )
    if inside:
        return IKResult(q, True, 0, residual, "closed_form", 0.0)
    if count == 0:
        result = IKResult(np.full(len(chain.kinds), np.nan), False, 0, residual, "closed_form")
    else:
        reached = chain.fk(np.clip(q, chain.lower, chain.upper))
        error = float(np.linalg.norm(reached[:3, 3] - point))
        result = IKResult(q, False, 0, error, "closed_form")
    if strict:
        _raise_unreachable(chain, point, result)
    clipped = np.clip(result.q, chain.lower, chain.upper) if count else result.q
    return result._replace(q=clipped)


def _closed_form(
    chain: ChainKinematics,
    pose: Matrix,
    position_only: bool,
    start: Matrix | None,
    rotation_tol: float,
) -> IKResult | None:
    """The closed-form answer, or None if a pose target's orientation is out of reach."""
    q, inside, count, distance = _closed_form_point(chain, pose[:3, 3], start)
    if count == 0:
        return IKResult(np.full(len(chain.kinds), np.nan), False, 0, distance, "closed_form")
    if not inside:  # report the limits' closest point, and keep the violating q for errors
        reached = chain.fk(np.clip(q, chain.lower, chain.upper))
        error = float(np.linalg.norm(reached[:3, 3] - pose[:3, 3]))
        return IKResult(q, False, 0, error, "closed_form")
    error, rotation_error = kernels.pose_errors(chain.placements, chain.kinds, chain.tool, q, pose)
    if position_only:
        rotation_error = 0.0
    elif rotation_error > rotation_tol:
        return None
    return IKResult(q, True, 0, float(error), "closed_form", float(rotation_error))


def _raise_unreachable(chain: ChainKinematics, point: Matrix, result: IKResult) -> None:
    where = "(" + ", ".join(f"{v:.4f}" for v in point) + ")"
    if not np.all(np.isfinite(result.q)):
        raise UnreachableError(
            f"target {where} is out of the robot's reach by {result.error:.4f} m", result.error
        )
    violations = _violations(chain, result.q)
    if result.method == "closed_form" and violations:
        at_limits = np.clip(result.q, chain.lower, chain.upper)
        distance = float(np.linalg.norm(chain.fk(at_limits)[:3, 3] - point))
        details = "; ".join(str(v) for v in violations)
        raise UnreachableError(
            f"target {where} is outside the workspace: {details}; with those joints at their "
            f"limits the tool is {distance:.4f} m from the target",
            distance,
        )
    raise UnreachableError(
        f"target {where} is not reachable within the joint limits: the closest pose found "
        f"is {result.error:.4g} m (and {result.rotation_error:.4g} rad) away",
        result.error,
    )


def containment(chain: ChainKinematics, point: Sequence[float]) -> Containment:
    target = np.asarray(point, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ModbotError(f"a workspace point is three finite coordinates, got {list(point)}")
    as_tuple = (float(target[0]), float(target[1]), float(target[2]))
    if chain.solver is not None:
        q, inside, count, distance = _closed_form_point(chain, target, None)
        if inside:
            return Containment(as_tuple, True, q=q)
        if count == 0:
            return Containment(as_tuple, False, distance=distance)
        clipped = np.clip(q, chain.lower, chain.upper)
        distance = float(np.linalg.norm(chain.fk(clipped)[:3, 3] - target))
        return Containment(as_tuple, False, _violations(chain, q), distance, q=q)
    result = solve(chain, target, strict=False)
    if result.converged:
        return Containment(as_tuple, True, q=result.q)
    # Which joints would have to give: solve again with the ranges opened up.
    wide = ChainKinematics(
        chain.placements, chain.kinds, chain.tool,
        np.where(chain.kinds == kernels.REVOLUTE, -2 * math.pi, chain.lower - 10.0),
        np.where(chain.kinds == kernels.REVOLUTE, 2 * math.pi, chain.upper + 10.0),
        chain.module_ids, None, chain.restarts, chain.middle,
    )
    unlimited = solve(wide, target, strict=False)
    violations = _violations(chain, _fit_revolute(chain, unlimited.q)) if unlimited.converged \
        else ()
    return Containment(as_tuple, False, violations, result.error, q=None)
