"""The thesis's case study end to end, through the robot's agents (what `modbot demo` runs).

Modules start and register, the leader recognises the robot (chain, DH table), the Table 5.1
key points are submitted and refused for P4, the runnable variant (P4 moved inside the
strokes) is followed with the computed-torque controller against a world with a payload
and more friction than the controllers know, and the tracking results, figures and a
telemetry record are written. `run_demo` does it on simulated time (deterministic with a
seed, faster than real time); `run_demo_realtime` does the same on the wall clock, with
real-time loop threads, handing the caller the platform first so a dashboard can attach.
"""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from modbot.agents import (
    Agent,
    Clock,
    InProcessNetwork,
    InProcessTransport,
    Platform,
    WallClock,
    run_simulated,
)
from modbot.agents.yellow_pages import YellowPages
from modbot.files import CSV_LIMIT_BYTES, read_text
from modbot.mechatronic import names
from modbot.mechatronic.cell import SimulatedCell
from modbot.mechatronic.errors import MechatronicError
from modbot.mechatronic.launch import CellHandle, start_cell
from modbot.mechatronic.recorder import TelemetryRecorder, load_telemetry
from modbot.mechatronic.tasks import request_task
from modbot.model import load_assembly
from modbot.model.examples import example_path, examples_directory
from modbot.model.summary import describe
from modbot.motion.keypoints import KeyPoints, parse_key_points_csv, table_5_1

DEFAULT_OUT = Path("out/demo")
TELEMETRY_FILE = "telemetry.csv"


@dataclass(frozen=True)
class DemoOptions:
    """What the demo runs: the robot, the points, the controller and the world's mismatch."""

    example: str = "cartesian_3dof"
    points: Path | None = None
    controller: str = "ct"
    seed: int = 0
    payload_kg: float = 0.5
    friction_scale: float = 1.2
    out: Path | None = DEFAULT_OUT
    plots: bool = True
    #: Further recordings of the run: (path, format), format one of csv, mcap, rosbag2.
    recordings: tuple[tuple[Path, str], ...] = ()


def variant_points(path: Path | None = None) -> KeyPoints:
    """The runnable variant of Table 5.1 (``examples/case_study_variant.csv`` by default)."""
    file = path if path is not None else examples_directory() / "case_study_variant.csv"
    text = read_text(file, what="key-point table", limit=CSV_LIMIT_BYTES,
                     error=MechatronicError)
    return parse_key_points_csv(text, str(file))


PlatformReady = Callable[[Platform, CellHandle], Awaitable[None]]


async def _case_study(
    clock: Clock,
    options: DemoOptions,
    *,
    realtime: bool,
    platform_ready: PlatformReady | None = None,
) -> dict[str, Any]:
    network = InProcessNetwork()
    platform = Platform("pc", InProcessTransport(network), clock)
    await platform.start()
    await platform.add_agent(YellowPages(names.YELLOW_PAGES, area=names.DEFAULT_LINE))
    recorder = None
    if options.out is not None:
        recorder = TelemetryRecorder(platform, options.out / TELEMETRY_FILE)
        await recorder.start()
    extra = await start_recordings(platform, example_path(options.example), options.recordings)
    cell = SimulatedCell(
        load_assembly(example_path(options.example)),
        payload_kg=options.payload_kg,
        friction_scale=options.friction_scale,
        noise_seed=options.seed,
    )
    report: dict[str, Any] = {}
    rows = 0
    begun = time.perf_counter()
    handle = await start_cell(
        cell, clock, platform=platform, network=network, controller=options.controller,
        separate_platforms=realtime,
    )
    try:
        if platform_ready is not None:
            await platform_ready(platform, handle)
        await handle.wait_ready(timeout=10.0)
        startup_ms = (time.perf_counter() - begun) * 1e3
        report = await _run_tasks(handle, clock, options)
        report["startup_ms"] = startup_ms
    finally:
        await handle.stop()
        if recorder is not None:
            rows = await recorder.stop()
        report["recordings"] = [
            {"path": str(r.path), "rows": await r.stop(), "dropped": r.dropped} for r in extra
        ]
        await platform.stop()
    if recorder is not None:
        report["telemetry"] = {"path": str(recorder.path), "rows": rows,
                               "dropped": recorder.dropped}
        samples = load_telemetry(recorder.path)
        _add_peak_valve(report, samples, cell)
        if options.plots:
            report["plots"] = _plots(report, samples, options)
    return report


async def start_recordings(
    platform: Platform, assembly: Path, recordings: tuple[tuple[Path, str], ...]
) -> list[TelemetryRecorder]:
    """Start one recorder per (path, format) on ``platform`` for the assembly's robot."""
    if not recordings:
        return []
    from modbot.model import load
    from modbot.ros.recording import open_recording

    robot = load(assembly)
    started = []
    for path, format in recordings:
        recorder = TelemetryRecorder(platform, open_recording(path, robot, format))
        await recorder.start()
        started.append(recorder)
    return started


def _add_peak_valve(report: dict[str, Any], samples: list[Any], cell: SimulatedCell) -> None:
    """Each joint's largest valve command away from centre during the variant (telemetry)."""
    start = report["variant_start_s"]
    end = start + report["duration_s"]
    for joint in report["joints"]:
        module_type = cell.catalogue.modules[cell.robot.modules[joint["joint"]].type.name]
        centre = module_type.actuator.valve.command_centre_v
        offsets = [
            abs(s.valve_v - centre) for s in samples
            if s.module_id == joint["module_id"] and start <= s.t <= end
        ]
        joint["peak_valve_offset_v"] = max(offsets, default=0.0)


async def _run_tasks(handle: CellHandle, clock: Clock, options: DemoOptions) -> dict[str, Any]:
    leader = handle.leader
    robot = leader.robot
    assert robot is not None
    summary = describe(robot)
    user = await handle.platform.add_agent(Agent("user"))
    await clock.sleep(1.0)  # every module has taken the initiative: the robot rests at zero
    table = table_5_1()
    refused = await request_task(
        user, leader.aid, "follow",
        {"points": table.points.tolist(), "times": table.times.tolist()},
    )
    rejected = refused.details.get("rejected_points", []) if not refused.ok else []
    points = variant_points(options.points)
    outcome = await request_task(
        user, leader.aid, "follow",
        {"points": points.points.tolist(), "times": points.times.tolist()},
        timeout=120.0,
    )
    if not outcome.ok:
        raise MechatronicError(f"the case study variant failed: {outcome.reason}")
    result = outcome.result
    assert isinstance(result, dict)
    hits = handle.cell.world.end_stop_hits
    joints = [
        {**joint, "end_stop_hits": int(hits[joint["joint"]])} for joint in result["results"]
    ]
    return {
        "robot": leader.robot_name,
        "assembly": options.example,
        "controller": options.controller,
        "seed": options.seed,
        "mismatch": {"payload_kg": options.payload_kg, "friction_scale": options.friction_scale},
        "configuration_ms": leader.configuration_ms,
        "geometry": robot.geometry,
        "summary": summary,
        "dh": summary["dh"],
        "chain": summary["chain"],
        "table_5_1": {"refused": not refused.ok, "reason": refused.reason},
        "rejected_points": rejected,
        "points": points.source,
        "variant_start_s": result["start_time"],
        "duration_s": result["duration_s"],
        "approach": result["approach"],
        "joints": joints,
        "key_points": points.points.tolist(),
        "knot_times": points.times.tolist(),
    }


def _plots(report: dict[str, Any], samples: list[Any], options: DemoOptions) -> list[str]:
    """Reference and position per joint from the telemetry record, with motion's figures."""
    from modbot.model import load
    from modbot.motion import ClosedLoopRecord, SimulationResult, plan_trajectory
    from modbot.motion.plots import tracking_figure

    assert options.out is not None
    robot = load(example_path(options.example))
    plan = plan_trajectory(
        robot, np.array(report["key_points"]), times=report["knot_times"], spline="clamped"
    )
    ids = [m.id for m in robot.modules]
    by_module = {m: [s for s in samples if s.module_id == m] for m in ids}
    count = min(len(v) for v in by_module.values())
    columns = {
        name: np.array([[getattr(by_module[m][k], name) for m in ids] for k in range(count)])
        for name in ("t", "reference", "position", "valve_v", "velocity_estimate",
                     "pressure_a", "pressure_b")
    }
    time_column = columns["t"][:, 0]
    record = ClosedLoopRecord(
        time=time_column,
        reference=columns["reference"],
        position=columns["position"],
        measured=columns["position"],
        command=columns["valve_v"],
        velocity=columns["velocity_estimate"],
        pressure_a=columns["pressure_a"],
        pressure_b=columns["pressure_b"],
    )
    start = float(report["variant_start_s"])
    result = SimulationResult(record, start, start + float(report["duration_s"]), ())
    written = []
    for j, module_id in enumerate(ids):
        figure = tracking_figure(
            plan, result, j, f"joint {j + 1} (module {module_id})", options.controller
        )
        path = options.out / f"joint{j + 1}_{module_id}_{options.controller}.png"
        figure.savefig(path, dpi=100)
        written.append(str(path))
    return written


def run_demo(options: DemoOptions | None = None) -> dict[str, Any]:
    """The case study on simulated time (deterministic for a seed); the report as data."""
    chosen = options or DemoOptions()

    async def main(clock: Clock) -> dict[str, Any]:
        return await _case_study(clock, chosen, realtime=False)

    return run_simulated(main, seed=chosen.seed)


async def run_demo_realtime(
    platform_ready: PlatformReady | None = None,
    options: DemoOptions | None = None,
    *,
    clock: Clock | None = None,
) -> dict[str, Any]:
    """The case study in real time: wall clock, one loop thread per module, world thread.

    Await it on a running asyncio loop. ``platform_ready(platform, handle)`` is awaited as
    soon as every module's agents run (before the robot is configured): attach a dashboard
    to ``platform`` (it hosts the yellow pages and the leader; each module has a platform of
    its own on the same in-process network) and keep ``handle`` to pull modules. Returns the
    same report as `run_demo`.
    """
    chosen = options or DemoOptions()
    return await _case_study(
        clock if clock is not None else WallClock(), chosen, realtime=True,
        platform_ready=platform_ready,
    )
