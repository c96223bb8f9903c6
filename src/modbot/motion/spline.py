"""One joint's trajectory as a compact, self-contained message: piecewise cubic + feed-forward.

The coalition leader plans all joints on common knots and sends each module only its own
`JointTrajectory`; the module evaluates it at 1 kHz. So the form is the spline's own data
(knots and the four coefficients of each segment, in local time t − t_k) rather than a table
of samples: a 5-point, 8 s trajectory is a few hundred bytes of JSON instead of 8000 rows, and
evaluating it is a bisection over a handful of knots plus Horner's rule in plain floats.
The model feed-forward (force and diagonal inertia along the desired motion) rides along as
piecewise-linear curves on breakpoints the planner chose.
"""

from __future__ import annotations

import itertools
import math
from bisect import bisect_right
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from modbot.motion.errors import TrajectoryError
from modbot.motion.signals import JointReference


def _float_tuple(value: object, name: str, where: str) -> tuple[float, ...]:
    if not isinstance(value, Sequence) or isinstance(value, str):
        raise TrajectoryError(f"{where}: {name!r} must be a list of numbers, got {value!r}")
    try:
        numbers = tuple(float(v) for v in value)
    except (TypeError, ValueError) as error:
        raise TrajectoryError(f"{where}: {name!r} must hold only numbers ({error})") from None
    if not all(math.isfinite(v) for v in numbers):
        raise TrajectoryError(f"{where}: {name!r} must hold only finite numbers")
    return numbers


def _require_keys(data: Mapping[str, Any], keys: set[str], where: str) -> None:
    missing = keys - set(data)
    unknown = set(data) - keys
    if missing or unknown:
        raise TrajectoryError(
            f"{where}: expected keys {sorted(keys)}, missing {sorted(missing)}, "
            f"unknown {sorted(unknown)}"
        )


def _pair(values: tuple[float, ...], where: str) -> tuple[float, float]:
    if len(values) != 2:
        raise TrajectoryError(f"{where}: 'hold_force' must be [start, end], got {list(values)}")
    return values[0], values[1]


def _increasing(values: tuple[float, ...], name: str, where: str) -> None:
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise TrajectoryError(f"{where}: {name!r} must be strictly increasing, got {values}")


@dataclass(frozen=True)
class PiecewiseLinear:
    """A curve through (time, value) breakpoints, held constant outside them."""

    times: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.times) != len(self.values) or not self.times:
            raise TrajectoryError(
                f"piecewise-linear curve: {len(self.times)} times but {len(self.values)} values "
                "(expected the same number, at least one)"
            )
        _increasing(self.times, "times", "piecewise-linear curve")

    @classmethod
    def constant(cls, value: float) -> PiecewiseLinear:
        return cls((0.0,), (float(value),))

    @classmethod
    def fit(
        cls, times: np.ndarray, values: np.ndarray, tolerance: float, keep: Sequence[float] = ()
    ) -> PiecewiseLinear:
        """Keep only the breakpoints needed to stay within `tolerance` of the samples.

        Ramer–Douglas–Peucker on each stretch between the times in `keep` (the spline's knots,
        where the curve has kinks, are always kept): split where the chord deviates most
        until every sample lies within tolerance of the chord through its stretch.
        """
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=float)
        boundaries = {0, len(t) - 1}
        boundaries.update(int(i) for i in np.searchsorted(t, np.asarray(keep, dtype=float)))
        ordered = sorted(i for i in boundaries if i < len(t))
        stack = list(itertools.pairwise(ordered))
        kept = set(ordered)
        while stack:
            a, b = stack.pop()
            if b - a < 2:
                continue
            chord = np.interp(t[a : b + 1], (t[a], t[b]), (v[a], v[b]))
            deviation = np.abs(chord - v[a : b + 1])
            worst = int(np.argmax(deviation))
            if deviation[worst] > tolerance:
                split = a + worst
                kept.add(split)
                stack.extend(((a, split), (split, b)))
        indices = sorted(kept)
        return cls(tuple(float(t[i]) for i in indices), tuple(float(v[i]) for i in indices))

    def __call__(self, t: float) -> float:
        times = self.times
        if t <= times[0]:
            return self.values[0]
        if t >= times[-1]:
            return self.values[-1]
        k = bisect_right(times, t) - 1
        t0, t1 = times[k], times[k + 1]
        v0, v1 = self.values[k], self.values[k + 1]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0)

    def as_dict(self) -> dict[str, list[float]]:
        return {"times": list(self.times), "values": list(self.values)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str) -> PiecewiseLinear:
        if not isinstance(data, Mapping):
            raise TrajectoryError(f"{where}: expected an object with 'times' and 'values'")
        _require_keys(data, {"times", "values"}, where)
        times = _float_tuple(data["times"], "times", where)
        values = _float_tuple(data["values"], "values", where)
        if len(times) != len(values) or not times:
            raise TrajectoryError(
                f"{where}: {len(times)} times but {len(values)} values (expected equal, ≥ 1)"
            )
        _increasing(times, "times", where)
        return cls(times, values)


@dataclass(frozen=True)
class JointTrajectory:
    """The desired motion of one joint: a C² piecewise cubic on the plan's knots.

    Segment k covers [knots[k], knots[k+1]] with q(t) = c3·τ³ + c2·τ² + c1·τ + c0, τ = t − knots[k]
    (`coefficients[k] = (c3, c2, c1, c0)`, scipy's PPoly order). Before the first knot the
    joint is told to wait at the first position, after the last knot to hold the last one.
    """

    joint: int
    module_id: str
    knots: tuple[float, ...]
    coefficients: tuple[tuple[float, float, float, float], ...]
    force_ff: PiecewiseLinear
    inertia: PiecewiseLinear
    hold_force: tuple[float, float]

    def __post_init__(self) -> None:
        where = f"trajectory of joint {self.joint + 1} (module {self.module_id!r})"
        if len(self.knots) < 2 or len(self.coefficients) != len(self.knots) - 1:
            raise TrajectoryError(
                f"{where}: {len(self.knots)} knots need {len(self.knots) - 1} segments, "
                f"got {len(self.coefficients)} (at least 2 knots)"
            )
        _increasing(self.knots, "knots", where)

    @property
    def start_time(self) -> float:
        return self.knots[0]

    @property
    def end_time(self) -> float:
        return self.knots[-1]

    def evaluate(self, t: float) -> JointReference:
        """Position, velocity, acceleration, jerk and feed-forward at time t (seconds)."""
        knots = self.knots
        if t <= knots[0] or t >= knots[-1]:
            end = t >= knots[-1]
            tau = knots[-1] - knots[-2] if end else 0.0
            c3, c2, c1, c0 = self.coefficients[-1 if end else 0]
            position = ((c3 * tau + c2) * tau + c1) * tau + c0
            return JointReference(
                position, 0.0, 0.0, 0.0, self.hold_force[1 if end else 0], self.inertia(t)
            )
        k = bisect_right(knots, t) - 1
        tau = t - knots[k]
        c3, c2, c1, c0 = self.coefficients[k]
        position = ((c3 * tau + c2) * tau + c1) * tau + c0
        return JointReference(
            position,
            (3.0 * c3 * tau + 2.0 * c2) * tau + c1,
            6.0 * c3 * tau + 2.0 * c2,
            6.0 * c3,
            self.force_ff(t),
            self.inertia(t),
        )

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready form: what the leader sends to the module in a message."""
        return {
            "joint": self.joint,
            "module_id": self.module_id,
            "knots": list(self.knots),
            "coefficients": [list(c) for c in self.coefficients],
            "force_ff": self.force_ff.as_dict(),
            "inertia": self.inertia.as_dict(),
            "hold_force": list(self.hold_force),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> JointTrajectory:
        """Read a trajectory message back, naming the field that is wrong."""
        where = "joint trajectory message"
        if not isinstance(data, Mapping):
            raise TrajectoryError(f"{where}: expected an object, got {type(data).__name__}")
        _require_keys(
            data,
            {"joint", "module_id", "knots", "coefficients", "force_ff", "inertia", "hold_force"},
            where,
        )
        joint = data["joint"]
        if not isinstance(joint, int) or isinstance(joint, bool) or joint < 0:
            raise TrajectoryError(f"{where}: 'joint' must be an index ≥ 0, got {joint!r}")
        module_id = data["module_id"]
        if not isinstance(module_id, str) or not module_id:
            raise TrajectoryError(f"{where}: 'module_id' must be a non-empty string")
        knots = _float_tuple(data["knots"], "knots", where)
        raw = data["coefficients"]
        if not isinstance(raw, Sequence) or isinstance(raw, str):
            raise TrajectoryError(f"{where}: 'coefficients' must be a list of segments")
        segments = []
        for k, segment in enumerate(raw):
            coefficients = _float_tuple(segment, f"coefficients[{k}]", where)
            if len(coefficients) != 4:
                raise TrajectoryError(
                    f"{where}: 'coefficients[{k}]' must hold 4 numbers (c3, c2, c1, c0), "
                    f"got {len(coefficients)}"
                )
            segments.append((coefficients[0], coefficients[1], coefficients[2], coefficients[3]))
        return cls(
            joint=joint,
            module_id=module_id,
            knots=knots,
            coefficients=tuple(segments),
            force_ff=PiecewiseLinear.from_dict(data["force_ff"], f"{where}: 'force_ff'"),
            inertia=PiecewiseLinear.from_dict(data["inertia"], f"{where}: 'inertia'"),
            hold_force=_pair(_float_tuple(data["hold_force"], "hold_force", where), where),
        )
