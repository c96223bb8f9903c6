"""Simulation speed of the 3-DOF Cartesian world: real-time factor against plain MuJoCo.

The world runs as the case study will: pneumatics at 10 kHz, a 1 kHz control loop reading
the quantised sensors and commanding the valves (a PD position controller, velocity by
differencing the position sensor, with velocity feed-forward, tracking a slow sinusoid per
joint; friction on). The anchor, in the same run, is a plain
`mj_step` loop of the same MJCF model at the same 10 kHz with no pneumatics at all, and the
naive coupling (MuJoCo stepping at 10 kHz, pneumatics applied before every step) shows what
the world's coupling scheme buys. Each figure is the best of several repetitions.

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

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "cartesian_3dof.toml"
CONTROL_PERIOD_S = 1e-3
FREQUENCY_HZ = 0.5
KP_V_PER_M = 100.0
KD_V_PER_M_PER_S = 10.0
GOAL_REAL_TIME_FACTOR = 20.0


def reference(world: SimulatedWorld, t: float) -> tuple[np.ndarray, np.ndarray]:
    """A slow sinusoid per joint around mid-travel, ±1/3 of the travel, phases apart."""
    low, high = world.limits[:, 0], world.limits[:, 1]
    phase = 2 * math.pi * FREQUENCY_HZ * t + np.arange(world.n) * 2.0 * math.pi / world.n
    amplitude = (high - low) / 3.0
    return (
        0.5 * (low + high) + amplitude * np.sin(phase),
        amplitude * 2 * math.pi * FREQUENCY_HZ * np.cos(phase),
    )


def run_world(world: SimulatedWorld, simulated_s: float) -> tuple[float, float]:
    """Wall time of `simulated_s` of closed-loop control, and the worst tracking error
    after the first second."""
    world.reset()
    centre = world.valve_centres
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
        volts = centre + KP_V_PER_M * error + KD_V_PER_M_PER_S * (qd_ref - velocity)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (≤ 30 s in all)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    simulated_s, repeats = (4.0, 3) if args.quick else (20.0, 5)

    robot = load(EXAMPLE)
    world = SimulatedWorld(robot)
    frictionless = SimulatedWorld(robot, friction_scale=0.0)
    run_world(world, 0.01)  # compile or load the kernels outside the timing
    run_naive(frictionless, 0.01)

    world_s, worst_error = min(run_world(world, simulated_s) for _ in range(repeats))
    plain_s = min(run_plain_mujoco(world.mjcf, simulated_s) for _ in range(repeats))
    naive_s = min(run_naive(frictionless, simulated_s) for _ in range(max(1, repeats - 2)))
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
