"""Simulation speed of the 3-DOF Cartesian world: real-time factor against plain MuJoCo.

The world runs as the case study will: pneumatics at 10 kHz, a 1 kHz control loop reading
the quantised sensors and commanding the valves (a PD position controller, velocity by
differencing the position sensor, with velocity feed-forward, tracking a slow sinusoid per
joint; friction on). The anchor, in the same run, is a plain
`mj_step` loop of the same MJCF model at the same 10 kHz with no pneumatics at all, and the
naive coupling (MuJoCo stepping at 10 kHz, pneumatics applied before every step) shows what
the world's coupling scheme buys. The same loop on the SCARA (whose inertia changes with q,
so MuJoCo is consulted every millisecond) shows the general case, and the largest
deviation of the world's SCARA from the naive coupling over 0.3 s of an open-loop valve
pattern is the scheme's error. Each speed is the best of several repetitions.

    python bench/bench_world.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np

from modbot.model.recognition import load
from modbot.world import SimulatedWorld
from modbot.world.reference import NaiveCoupling

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
CONTROL_PERIOD_S = 1e-3
FREQUENCY_HZ = 0.5
# PD gains per joint type: V/m and V/(m/s) for linear, V/rad and V/(rad/s) for rotary.
GAINS = {"P": (100.0, 10.0), "R": (20.0, 2.0)}
GOAL_REAL_TIME_FACTOR = 20.0


def reference(world: SimulatedWorld, t: float) -> tuple[np.ndarray, np.ndarray]:
    """A sinusoid per joint around mid-travel, phases apart: ±1/3 of the travel, or less
    where that would be faster than half the module's speed limit."""
    low, high = world.limits[:, 0], world.limits[:, 1]
    omega = 2 * math.pi * FREQUENCY_HZ
    phase = omega * t + np.arange(world.n) * 2.0 * math.pi / world.n
    amplitude = np.minimum((high - low) / 3.0, 0.5 * world.robot.velocity_limits / omega)
    return (
        0.5 * (low + high) + amplitude * np.sin(phase),
        amplitude * omega * np.cos(phase),
    )


def run_world(world: SimulatedWorld, simulated_s: float) -> tuple[float, float]:
    """Wall time of `simulated_s` of closed-loop control, and the worst tracking error
    after the first second."""
    world.reset()
    centre = world.valve_centres
    kp, kd = np.array([GAINS[kind] for kind in world.robot.joint_types]).T
    ticks = round(simulated_s / CONTROL_PERIOD_S)
    previous = world.read_sensors().position
    worst = 0.0
    start = time.perf_counter()
    for tick in range(ticks):
        position = world.read_sensors().position
        velocity = (position - previous) / CONTROL_PERIOD_S
        previous = position
        q_ref, qd_ref = reference(world, tick * CONTROL_PERIOD_S)
        error = q_ref - position
        volts = centre + kp * error + kd * (qd_ref - velocity)
        world.step(np.clip(volts, 0.0, 10.0), CONTROL_PERIOD_S)
        if tick * CONTROL_PERIOD_S > 1.0:
            worst = max(worst, float(np.abs(error).max()))
    return time.perf_counter() - start, worst


def run_plain_mujoco(mjcf: str, simulated_s: float) -> float:
    """Wall time of `simulated_s` of bare `mj_step` calls of the same model at 10 kHz."""
    model = mujoco.MjModel.from_xml_string(mjcf)
    data = mujoco.MjData(model)
    steps = round(simulated_s / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def run_naive(world: SimulatedWorld, simulated_s: float) -> float:
    """Wall time of the naive coupling under a fixed valve pattern (frictionless world)."""
    world.reset(world.limits.mean(axis=1))
    naive = NaiveCoupling(world)
    centre = world.valve_centres
    ticks = round(simulated_s / CONTROL_PERIOD_S)
    start = time.perf_counter()
    for tick in range(ticks):
        phase = 2 * math.pi * 2.0 * tick * CONTROL_PERIOD_S + np.arange(world.n)
        naive.step(centre + 0.5 * np.sin(phase), CONTROL_PERIOD_S)
    return time.perf_counter() - start


def coupling_deviation(world: SimulatedWorld, simulated_s: float) -> tuple[float, float]:
    """Largest |q_world − q_naive| under an open-loop valve pattern (frictionless world),
    and the largest excursion from the start, for scale."""
    start = world.limits.mean(axis=1)
    world.reset(start)
    naive = NaiveCoupling(world)
    worst = excursion = 0.0
    for tick in range(round(simulated_s / CONTROL_PERIOD_S)):
        phase = 2 * math.pi * 2.0 * tick * CONTROL_PERIOD_S + np.arange(world.n)
        volts = world.valve_centres + 0.5 * np.sin(phase)
        world.step(volts, CONTROL_PERIOD_S)
        naive.step(volts, CONTROL_PERIOD_S)
        q = world.joint_state()[0]
        worst = max(worst, float(np.abs(q - naive.joint_state()[0]).max()))
        excursion = max(excursion, float(np.abs(q - start).max()))
    return worst, excursion


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (≤ 30 s in all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    simulated_s, repeats = (4.0, 3) if args.quick else (20.0, 5)

    robot = load(EXAMPLES / "cartesian_3dof.toml")
    world = SimulatedWorld(robot)
    frictionless = SimulatedWorld(robot, friction_scale=0.0)
    # A robot whose inertia changes with q, so MuJoCo is asked at every rigid-body step.
    scara = SimulatedWorld(load(EXAMPLES / "scara_3dof.toml"))
    for warm_up in (world, scara):  # compile or load the kernels outside the timing
        run_world(warm_up, 0.01)
    run_naive(frictionless, 0.01)

    world_s, worst_error = min(run_world(world, simulated_s) for _ in range(repeats))
    scara_s, scara_error = min(run_world(scara, simulated_s) for _ in range(repeats))
    plain_s = min(run_plain_mujoco(world.mjcf, simulated_s) for _ in range(repeats))
    naive_s = min(run_naive(frictionless, simulated_s) for _ in range(max(1, repeats - 2)))
    deviation, excursion = coupling_deviation(SimulatedWorld(scara.robot, friction_scale=0.0), 0.3)
    world_rtf = simulated_s / world_s
    plain_rtf = simulated_s / plain_s
    figures = {
        "simulated_s": simulated_s,
        "repeats": repeats,
        "world_real_time_factor": round(world_rtf, 2),
        "plain_mujoco_real_time_factor": round(plain_rtf, 2),
        "world_over_plain_mujoco": round(world_rtf / plain_rtf, 3),
        "naive_coupling_real_time_factor": round(simulated_s / naive_s, 2),
        "world_us_per_control_tick": round(world_s / (simulated_s / CONTROL_PERIOD_S) * 1e6, 2),
        "pd_control_worst_tracking_error_m": round(worst_error, 5),
        "pd_control_end_stop_hits": int(world.end_stop_hits.sum()),
        "scara_world_real_time_factor": round(simulated_s / scara_s, 2),
        "scara_pd_control_worst_tracking_error_rad_or_m": round(scara_error, 5),
        "scara_coupling_max_deviation_rad": float(f"{deviation:.3g}"),
        "scara_coupling_excursion_rad": round(excursion, 3),
        "goal_real_time_factor": GOAL_REAL_TIME_FACTOR,
        "goal_met": world_rtf >= GOAL_REAL_TIME_FACTOR,
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:36s} {value}")


if __name__ == "__main__":
    main()
