"""Run a planned trajectory on a world with one controller per joint, and measure the result.

This is the case study's experiment (thesis §5.2.2) made measurable: the robot rests at the
first key point with every loop already holding it (`lead_s`), follows the plan, then holds
the last point while it settles (`settle_s`). Tracking errors are taken on the world's TRUE
joint positions against the reference, not on the quantised readings the controllers see.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from modbot.motion.closed_loop import ClosedLoop, ClosedLoopRecord, JointLoop, WorldLike
from modbot.motion.controllers.base import JointController
from modbot.motion.errors import MotionError
from modbot.motion.planning import TrajectoryPlan


class SimulatedWorldLike(WorldLike, Protocol):
    """A world that can be placed at rest and counts hard end-stop hits per joint."""

    def reset(self, q: np.ndarray) -> object: ...

    @property
    def end_stop_hits(self) -> Any: ...


@dataclass(frozen=True)
class JointTracking:
    """How well one joint followed its reference (metres or radians, volts)."""

    joint: int
    module_id: str
    rms_error_m: float
    max_error_m: float
    final_error_m: float
    peak_valve_offset_v: float
    end_stop_hits: int

    def as_dict(self) -> dict[str, Any]:
        return {
            "joint": self.joint,
            "module_id": self.module_id,
            "rms_error_m": self.rms_error_m,
            "max_error_m": self.max_error_m,
            "final_error_m": self.final_error_m,
            "peak_valve_offset_v": self.peak_valve_offset_v,
            "end_stop_hits": self.end_stop_hits,
        }


@dataclass(frozen=True)
class SimulationResult:
    """The record of a run, the window the trajectory occupied in it, and per-joint results."""

    record: ClosedLoopRecord
    trajectory_start_s: float
    trajectory_end_s: float
    joints: tuple[JointTracking, ...]


def _hits(world: SimulatedWorldLike, n: int) -> np.ndarray:
    hits = np.asarray(world.end_stop_hits, dtype=int).reshape(-1)
    if hits.size != n:
        raise MotionError(f"world reports end-stop hits for {hits.size} joints, expected {n}")
    return hits


def tracking(
    record: ClosedLoopRecord,
    start_s: float,
    end_s: float,
    module_ids: Sequence[str],
    valve_centre_v: Sequence[float],
    end_stop_hits: Sequence[int],
) -> tuple[JointTracking, ...]:
    """Per-joint tracking results: RMS and max over [start_s, end_s], final at the last tick."""
    error = record.position - record.reference
    window = (record.time >= start_s - 1e-12) & (record.time <= end_s + 1e-12)
    if not np.any(window):
        raise MotionError(f"the record holds no tick between {start_s} s and {end_s} s")
    results = []
    for j, module_id in enumerate(module_ids):
        e = error[window, j]
        results.append(
            JointTracking(
                joint=j,
                module_id=module_id,
                rms_error_m=float(np.sqrt(np.mean(e * e))),
                max_error_m=float(np.max(np.abs(e))),
                final_error_m=float(abs(error[-1, j])),
                peak_valve_offset_v=float(np.max(np.abs(record.command[:, j] - valve_centre_v[j]))),
                end_stop_hits=int(end_stop_hits[j]),
            )
        )
    return tuple(results)


def simulate_plan(
    plan: TrajectoryPlan,
    world: SimulatedWorldLike,
    controllers: Sequence[JointController],
    *,
    control_period_s: float = 1e-3,
    lead_s: float = 0.5,
    settle_s: float = 1.0,
) -> SimulationResult:
    """Place the world at the plan's first point, run the loops through the plan, measure."""
    n = len(plan.joints)
    if len(controllers) != n:
        raise MotionError(f"the plan has {n} joints but {len(controllers)} controllers were given")
    for name, value in (("lead_s", lead_s), ("settle_s", settle_s)):
        if not (math.isfinite(value) and value >= 0):
            raise MotionError(f"{name} must be ≥ 0 s, got {value}")
    q0 = plan.joint_points[0]
    world.reset(q0)
    hits_before = _hits(world, n)
    reading = world.read_sensors()
    loops = []
    for j, (trajectory, controller) in enumerate(zip(plan.joints, controllers, strict=True)):
        controller.reset(float(reading.position[j]))
        loop = JointLoop(controller, hold_position=float(q0[j]))
        loop.hold(float(q0[j]), trajectory.hold_force[0])
        loops.append(loop)
    closed = ClosedLoop(world, loops, control_period_s)
    lead = closed.run(lead_s)
    for loop, trajectory in zip(loops, plan.joints, strict=True):
        loop.follow(trajectory, start_time=closed.time)
    start = closed.time
    rest = closed.run(plan.duration + settle_s)
    record = ClosedLoopRecord(
        *(np.concatenate((a, b)) for a, b in zip(_fields(lead), _fields(rest), strict=True))
    )
    end = start + plan.duration
    hits = _hits(world, n) - hits_before
    joints = tracking(
        record,
        start,
        end,
        [t.module_id for t in plan.joints],
        [c.model.actuator.valve.command_centre_v for c in controllers],
        hits.tolist(),
    )
    return SimulationResult(record, start, end, joints)


def _fields(record: ClosedLoopRecord) -> tuple[np.ndarray, ...]:
    return tuple(getattr(record, f.name) for f in dataclasses.fields(record))
