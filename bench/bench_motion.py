"""Motion benchmark: controller step cost per joint, trajectory planning, closed-loop speed.

Controller step (each law, one joint): `step(reference, measurement, dt)` timed call by call
over a recorded case-study run's inputs (so every branch a real run takes is exercised),
median and p99 in µs, against the ANCHOR of the same run: a bare PID step written inline in
plain Python floats (error, integral, filtered derivative, clamp) — the irreducible cost of a
control law in this interpreter, so the ratio is what our structure (state estimator, gains
objects, overlap compensation, force-loop inversion) costs on top. Goal: ≤ 20 µs median.

Planning: Table 5.1's variant (5 points × 3 joints) through workspace checks, IK, clamped
splines, speed/force limits, feed-forward, and a 1 kHz table, against the ANCHOR of scipy's
CubicSpline alone (fit + position/velocity/acceleration at 1 kHz). Goal: ≤ 5 ms.

Closed loop: the whole case study (8 s trajectory + 0.5 s lead + 1 s settling; 10 kHz
pneumatics, 1 kHz control, computed torque) in simulated time: real-time factor.

Case study: `modbot simulate examples/cartesian_3dof.toml --points
examples/case_study_variant.csv --json` for every controller and both splines, plus the
computed-torque law with Table 5.2's gains as printed; per joint RMS, max and final error,
peak valve command and end-stop hits (world: 0.5 kg payload, friction ×1.2, both unknown to
the controllers).

    python bench/bench_motion.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from modbot.cli import main as modbot_main
from modbot.model import load
from modbot.motion import (
    JointController,
    JointMeasurement,
    plan_trajectory,
    simulate_plan,
    table_5_2_literal,
)
from modbot.motion.joint_models import make_controllers
from modbot.motion.keypoints import parse_key_points_csv
from modbot.world import SimulatedWorld

ROOT = Path(__file__).resolve().parents[1]
SECTION_TIME_LIMIT = 20.0  # s per timed loop, a bound on every loop


def stats(times: list[float]) -> dict[str, float]:
    return {
        "median_us": float(np.median(times)),
        "p99_us": float(np.percentile(times, 99)),
        "calls": len(times),
    }


def time_calls(call: Callable[[int], Any], count: int) -> list[float]:
    times = []
    deadline = time.perf_counter() + SECTION_TIME_LIMIT
    for k in range(count):
        start = time.perf_counter_ns()
        call(k)
        times.append((time.perf_counter_ns() - start) / 1000.0)
        if time.perf_counter() > deadline:
            break
    return times


def bare_pid() -> Callable[[float, float, float], float]:
    """The anchor: a PID step in plain floats, no objects, no estimator."""
    state = [0.0, 0.0, 0.0]  # integral, filtered derivative, previous error
    kp, ki, kd, tf, limit = 20.0, 40.0, 1.5, 0.002, 1.0

    def step(reference: float, position: float, dt: float) -> float:
        error = reference - position
        state[1] += ((error - state[2]) / dt - state[1]) * (dt / (tf + dt))
        state[2] = error
        integral = min(max(state[0] + ki * error * dt, -limit), limit)
        state[0] = integral
        return min(max(5.0 + kp * error + kd * state[1] + integral, 0.0), 10.0)

    return step


def controller_costs(robot: Any, plan: Any, count: int) -> dict[str, Any]:
    """Record one case-study run's sensor readings, then replay them into every law."""
    world = SimulatedWorld(robot, payload_kg=0.5, friction_scale=1.2)
    result = simulate_plan(plan, world, make_controllers(robot, "ct"), lead_s=0.1, settle_s=0.2)
    record = result.record
    joint = 0
    ticks = min(count, record.time.size)
    trajectory = plan.joints[joint]
    references = [trajectory.evaluate(t - result.trajectory_start_s) for t in record.time[:ticks]]
    # Pressures are not recorded; a force consistent with the reference is enough to exercise
    # the force loop's branches. Positions and accelerations are the recorded ones.
    measurements = [
        JointMeasurement(
            float(record.measured[k, joint]),
            3.0e5 + 0.5 * references[k].force_ff / 8.04e-4,
            3.0e5 - 0.5 * references[k].force_ff / 8.04e-4,
            float(references[k].acceleration),
        )
        for k in range(ticks)
    ]
    figures: dict[str, Any] = {}
    dt = 1e-3
    anchor = bare_pid()
    anchor_times = time_calls(
        lambda k: anchor(references[k].position, measurements[k].position, dt), ticks
    )
    figures["anchor_bare_pid_step"] = stats(anchor_times)
    anchor_median = figures["anchor_bare_pid_step"]["median_us"]
    for kind in ("pid", "pva", "smc", "ct"):
        controller = make_controllers(robot, kind)[joint]
        controller.reset(measurements[0].position)
        def step(k: int, c: JointController = controller) -> float:
            return c.step(references[k], measurements[k], dt)

        times = time_calls(step, ticks)
        figures[kind] = {**stats(times), "ratio_to_anchor": float(np.median(times)) / anchor_median}
        def tick(k: int, c: JointController = controller) -> float:
            reference = trajectory.evaluate(record.time[k] - result.trajectory_start_s)
            return c.step(reference, measurements[k], dt)

        tick_times = time_calls(tick, ticks)
        figures[kind]["with_trajectory_evaluation"] = stats(tick_times)
    return figures


def planning_costs(robot: Any, points: Any, repeats: int) -> dict[str, Any]:
    def plan(_: int) -> None:
        plan_trajectory(robot, points.points, times=points.times, spline="clamped").table(1000.0)

    def anchor(_: int) -> None:
        spline = CubicSpline(points.times, points.points, axis=0, bc_type="clamped")
        t = np.arange(math.floor(points.times[-1] * 1000) + 1) / 1000.0
        spline(t), spline(t, 1), spline(t, 2)

    plan(0)
    ours = time_calls(plan, repeats)
    scipy_only = time_calls(anchor, repeats)
    return {
        "plan_5_points_3_joints_1khz_ms": float(np.median(ours)) / 1000.0,
        "plan_p99_ms": float(np.percentile(ours, 99)) / 1000.0,
        "anchor_scipy_cubicspline_ms": float(np.median(scipy_only)) / 1000.0,
        "ratio_to_anchor": float(np.median(ours) / np.median(scipy_only)),
    }


def closed_loop_speed(robot: Any, plan: Any) -> dict[str, float]:
    world = SimulatedWorld(robot, payload_kg=0.5, friction_scale=1.2)
    controllers = make_controllers(robot, "ct")
    start = time.perf_counter()
    result = simulate_plan(plan, world, controllers)
    elapsed = time.perf_counter() - start
    simulated = float(result.record.time[-1] + 1e-3)
    return {
        "simulated_s": simulated,
        "wall_s": elapsed,
        "real_time_factor": simulated / elapsed,
    }


def simulate_json(*args: str) -> dict[str, Any]:
    """What `modbot simulate … --json` prints, run in this process."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = modbot_main(["simulate", *args, "--json"])
    if status != 0:
        raise RuntimeError(f"modbot simulate {' '.join(args)} exited {status}")
    report: dict[str, Any] = json.loads(out.getvalue())
    return report


def case_study(robot_file: Path, points_file: Path) -> dict[str, Any]:
    base = (str(robot_file), "--points", str(points_file))
    runs: dict[str, Any] = {}
    for spline in ("clamped", "natural"):
        for kind in ("pid", "pva", "smc", "ct"):
            report = simulate_json(*base, "--controller", kind, "--spline", spline)
            runs[f"{kind}_{spline}"] = report["joints"]
    literal = [table_5_2_literal(j).as_dict() for j in range(3)]
    report = simulate_json(*base, "--controller", "ct", "--gains", json.dumps(literal))
    runs["ct_table_5_2_literal_clamped"] = report["joints"]
    report = simulate_json(*base, "--seed", "1")
    runs["ct_clamped_sensor_noise_seed_1"] = report["joints"]
    report = simulate_json(*base, "--friction-scale", "1.5", "--payload", "1.0")
    runs["ct_clamped_friction_1.5_payload_1kg"] = report["joints"]
    return runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls (≤ 30 s in all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    robot = load(ROOT / "examples" / "cartesian_3dof.toml")
    path = ROOT / "examples" / "case_study_variant.csv"
    points = parse_key_points_csv(path.read_text(encoding="utf-8"), str(path))
    plan = plan_trajectory(robot, points.points, times=points.times, spline="clamped")
    figures = {
        "controller_step_us": controller_costs(robot, plan, 2_000 if args.quick else 9_000),
        "planning": planning_costs(robot, points, 30 if args.quick else 200),
        "closed_loop": closed_loop_speed(robot, plan),
        "case_study": case_study(ROOT / "examples" / "cartesian_3dof.toml", path),
        "quick": args.quick,
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    steps = figures["controller_step_us"]
    anchor = steps["anchor_bare_pid_step"]
    print(f"anchor: bare PID step {anchor['median_us']:.2f} µs median, {anchor['p99_us']:.2f} p99")
    for kind in ("pid", "pva", "smc", "ct"):
        s = steps[kind]
        full = s["with_trajectory_evaluation"]
        print(
            f"{kind:>4} step: {s['median_us']:.2f} µs median, {s['p99_us']:.2f} p99 "
            f"(×{s['ratio_to_anchor']:.1f} anchor); with trajectory evaluation "
            f"{full['median_us']:.2f} / {full['p99_us']:.2f} µs"
        )
    p = figures["planning"]
    print(
        f"planning 5 points × 3 joints at 1 kHz: {p['plan_5_points_3_joints_1khz_ms']:.2f} ms "
        f"median (p99 {p['plan_p99_ms']:.2f}); scipy CubicSpline alone "
        f"{p['anchor_scipy_cubicspline_ms']:.3f} ms (×{p['ratio_to_anchor']:.1f})"
    )
    c = figures["closed_loop"]
    print(
        f"closed loop: {c['simulated_s']:.2f} s simulated in {c['wall_s']:.2f} s "
        f"(real-time factor {c['real_time_factor']:.1f})"
    )
    print("case study, per joint z/x/y: RMS | max | final (mm), peak valve (V), end-stop hits")
    for name, joints in figures["case_study"].items():
        cells = " | ".join(
            "/".join(f"{j[key] * 1e3:.3f}" for j in joints)
            for key in ("rms_error_m", "max_error_m", "final_error_m")
        )
        valve = "/".join(f"{j['peak_valve_offset_v']:.2f}" for j in joints)
        hits = sum(j["end_stop_hits"] for j in joints)
        print(f"  {name:<36} {cells}  V {valve}  hits {hits}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
