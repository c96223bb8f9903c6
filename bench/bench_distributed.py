"""The robot with each module in its own OS process, over Zenoh on 127.0.0.1, in real time.

Figures, each with its anchor measured in the same run:

* self-configuration: from the last module online (its agents instantiated and
  registered) to the robot's skills registered (the leader's first "ready" status), across
  processes — against the same runtime code with every platform in one process on the
  in-process transport (ratio). The full run repeats it by stopping the last module of the
  chain and starting it again (re-configuration with warm processes);
* the case-study variant submitted with `modbot follow`: tracking error per joint against
  the same plan and controllers run in-process in lock-step (`simulate_plan`), and each
  module's control-loop period error (p99) and missed deadlines during the run;
* the same with the world as time master (``modbot world --clock lockstep``): the largest
  difference, over joints and over RMS / max / final error and end position, between the
  distributed run's trajectory phase and its in-process replay (`replay_phase`, same
  state at the phase's start), and the wall time of the phase against the replay's
  (ratio) — once on the machine as it is and once while two busy-loop processes load it.

    python bench/bench_distributed.py [--quick] [--json]

`--quick` does one start-up, the real-time case study and one lock-step run of a short
two-point task (no busy loops); on this 2-core machine it takes ≈ 30 s idle, minutes loaded.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from modbot.agents import Agent, InProcessNetwork, InProcessTransport, Platform
from modbot.agents.auth import PlatformKey
from modbot.agents.clock import run_realtime
from modbot.agents.zenoh_transport import ZenohTransport
from modbot.mechatronic import names
from modbot.model import load
from modbot.motion import plan_trajectory, simulate_plan
from modbot.motion.joint_models import make_controllers
from modbot.motion.keypoints import parse_key_points_csv
from modbot.runtime.busy_load import BusyLoad
from modbot.runtime.launcher import ProcessGroup
from modbot.runtime.leader_host import LeaderHostOptions, start_leader_host
from modbot.runtime.module_host import ModuleHostOptions, start_module_host
from modbot.runtime.network import NetworkOptions, free_local_port
from modbot.runtime.replay import replay_phase
from modbot.runtime.world_agent import WorldAgent, world_agent_name
from modbot.runtime.world_server import WorldServer
from modbot.world import SimulatedWorld

ROOT = Path(__file__).resolve().parent.parent
ASSEMBLY = ROOT / "examples" / "cartesian_3dof.toml"
VARIANT = ROOT / "examples" / "case_study_variant.csv"
MODULES = ("z", "x", "y")
KEY = "bench-distributed-key-0123456789"
GOAL_CONFIGURATION_MS = 300.0
_STATUS_AT = re.compile(r"status at (\d+\.\d+)")
_ONLINE_AT = re.compile(r"online at (\d+\.\d+)")


def _stamp(pattern: re.Pattern[str], line: str) -> float:
    found = pattern.search(line)
    if found is None:
        raise RuntimeError(f"no time stamp in {line!r}")
    return float(found.group(1))


# -- the anchor: the same hosts in one process ---------------------------------------------
async def _in_process_configuration(clock: Any) -> float:
    """ms from the last module host online to the leader's ready status, in one process."""
    network = InProcessNetwork()
    robot = load(ASSEMBLY)
    platforms = []

    async def platform(name: str) -> Platform:
        p = Platform(name, InProcessTransport(network))
        await p.start()
        platforms.append(p)
        return p

    world_platform = await platform("world")
    server = WorldServer(robot, "anchor", realtime_priority=None)
    await world_platform.add_agent(WorldAgent(world_agent_name("anchor"), server))
    await server.start(world_platform)
    leader_platform = await platform("pc")
    status = leader_platform.subscribe(names.robot_status_topic("anchor"))
    await start_leader_host(LeaderHostOptions(NetworkOptions(), robot="anchor"), leader_platform)
    online = 0.0
    try:
        for module_id in MODULES:
            host = await start_module_host(
                ModuleHostOptions(
                    module_id, NetworkOptions(), robot="anchor", realtime_priority=None
                ),
                await platform(f"anchor-{module_id}"),
            )
            online = max(online, host.online_at)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            sample = await status.get(timeout=1.0)
            if sample is not None and sample[1].get("state") == "ready":
                return (float(sample[1]["time"]) - online) * 1e3
        raise RuntimeError("the in-process robot did not configure within 10 s")
    finally:
        await server.stop()
        for p in reversed(platforms):
            await p.stop()


# -- the distributed robot -----------------------------------------------------------------
def _start_module(group: ProcessGroup, module_id: str, endpoint: str) -> Any:
    return group.start(
        f"module {module_id}",
        "module",
        "--id",
        module_id,
        "--robot",
        "bench",
        "--connect",
        endpoint,
    )


def _configuration_ms(leader: Any, online_lines: list[str]) -> float:
    ready = _stamp(_STATUS_AT, leader.wait_for("status at", 60))
    return (ready - max(_stamp(_ONLINE_AT, line) for line in online_lines)) * 1e3


async def _loop_statistics(endpoint: str) -> dict[str, Any]:
    """Each module controller's loop statistics and the world's, asked over Zenoh."""
    platform = Platform("bench-observer", ZenohTransport(key=PlatformKey(KEY), connect=[endpoint]))
    await platform.start()
    try:
        agent = await platform.add_agent(Agent("bench-observer"))
        found: dict[str, Any] = {}
        for module_id in MODULES:
            status = await agent.request(names.control_agent_name(module_id, "bench"), "status", {})
            assert isinstance(status, dict)
            found[module_id] = status["loop"]
        world = await agent.request(world_agent_name("bench"), "state", {})
        assert isinstance(world, dict)
        found["world"] = {**world["loop"], "watchdog_trips": world["watchdog_trips"]}
        return found
    finally:
        await platform.stop()


def _follow(
    endpoint: str, robot: str = "bench", points: Path = VARIANT, timeout_s: float = 120
) -> dict[str, Any]:
    run = subprocess.run(
        [sys.executable, "-m", "modbot", "follow", "--robot", robot, "--connect", endpoint,
         "--points", str(points), "--json"],
        capture_output=True, text=True, timeout=timeout_s, cwd=ROOT,
        env={**os.environ, "MODBOT_PLATFORM_KEY": KEY},
    )  # fmt: skip
    if run.returncode != 0:
        raise RuntimeError(f"modbot follow failed ({run.returncode}): {run.stdout} {run.stderr}")
    report: dict[str, Any] = json.loads(run.stdout)
    return report


def _lock_step_case_study() -> list[dict[str, Any]]:
    robot = load(ASSEMBLY)
    points = parse_key_points_csv(VARIANT.read_text(), str(VARIANT))
    plan = plan_trajectory(robot, points.points, times=points.times, spline="clamped")
    result = simulate_plan(plan, SimulatedWorld(robot), make_controllers(robot, "ct"))
    return [j.as_dict() for j in result.joints]


def run_distributed(reconfigurations: int) -> dict[str, Any]:
    endpoint = f"tcp/127.0.0.1:{free_local_port()}"
    group = ProcessGroup(KEY, cwd=ROOT)
    try:
        leader = group.start("leader", "leader", "--robot", "bench", "--listen", endpoint)
        leader.wait_for("ready", 60)
        world = group.start(
            "world", "world", str(ASSEMBLY), "--robot", "bench", "--connect", endpoint
        )
        world.wait_for("ready", 60)
        modules = {m: _start_module(group, m, endpoint) for m in MODULES}
        lines = {m: p.wait_for("ready", 60) for m, p in modules.items()}
        first = _configuration_ms(leader, list(lines.values()))
        again = []
        for _ in range(reconfigurations):
            leader.drain()
            modules["y"].terminate()
            leader.wait_for("y (lost)", 30)
            modules["y"] = _start_module(group, "y", endpoint)
            lines["y"] = modules["y"].wait_for("ready", 60)
            again.append(_configuration_ms(leader, list(lines.values())))
        report = _follow(endpoint)
        loops = run_realtime(lambda clock: _loop_statistics(endpoint))
        return {"configuration_ms": first, "reconfiguration_ms": again, "follow": report,
                "loops": loops}  # fmt: skip
    finally:
        group.close()


#: Busy-loop processes of the loaded lock-step run, and their bound (s).
BUSY_LOOPS_PER_CORE = 1
BUSY_LIMIT_S = 600


def _replay_figures(report: dict[str, Any], points: Path) -> dict[str, Any]:
    """The distributed lock-step phase against its in-process replay."""
    robot = load(ASSEMBLY)
    key_points = parse_key_points_csv(points.read_text(), str(points))
    plan = plan_trajectory(robot, key_points.points, times=key_points.times, spline="clamped")
    phase = report["lockstep"][-1]
    replay = replay_phase(robot, phase, plan, controller="ct")
    differences = []
    for joint, anchor, q_end, q_anchor in zip(
        report["joints"], replay.tracking, phase["end_positions"], replay.positions, strict=True
    ):
        differences += [abs(joint[n] - getattr(anchor, n))
                        for n in ("rms_error_m", "max_error_m", "final_error_m")]
        differences.append(abs(q_end - q_anchor))
    ticks = phase["end_tick"] - phase["start_tick"]
    return {
        "max_difference_m": max(differences),
        "equal_to_1e-9_m": max(differences) <= 1e-9,
        "ticks": ticks,
        "answer_faults": len(phase["faults"]),
        "wall_s_distributed": round(phase["wall_s"], 2),
        "wall_s_in_process": round(replay.wall_s, 3),
        "wall_ratio_distributed_over_in_process": round(phase["wall_s"] / replay.wall_s, 1),
        "tick_ms_distributed": round(phase["wall_s"] / ticks * 1e3, 3),
        "rms_error_mm": [round(j["rms_error_m"] * 1e3, 3) for j in report["joints"]],
        "load_average_1min": round(os.getloadavg()[0], 1),
    }


def run_lockstep(points: Path, *, loaded: bool) -> dict[str, Any]:
    """Start the robot with a lock-step world, run `modbot follow` (idle, then loaded)."""
    endpoint = f"tcp/127.0.0.1:{free_local_port()}"
    group = ProcessGroup(KEY, cwd=ROOT)
    try:
        leader = group.start("leader", "leader", "--robot", "lockstep", "--listen", endpoint)
        leader.wait_for("ready", 60)
        world = group.start("world", "world", str(ASSEMBLY), "--robot", "lockstep",
                            "--connect", endpoint, "--clock", "lockstep")  # fmt: skip
        world.wait_for("ready", 60)
        modules = [
            group.start(
                f"module {m}", "module", "--id", m, "--robot", "lockstep", "--connect", endpoint
            )
            for m in MODULES
        ]
        for module in modules:
            module.wait_for("ready", 90)
        leader.wait_for("configured as", 60)
        figures = {"idle": _replay_figures(_follow(endpoint, "lockstep", points, 900), points)}
        if loaded:
            with BusyLoad(per_core=BUSY_LOOPS_PER_CORE, max_s=BUSY_LIMIT_S):
                report = _follow(endpoint, "lockstep", points, 900)
                figures["loaded"] = _replay_figures(report, points)
        return figures
    finally:
        group.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one start-up and the case study")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    started = time.monotonic()
    figures_load = round(os.getloadavg()[0], 1)
    anchor_runs = 1 if args.quick else 3
    anchor_ms = [run_realtime(_in_process_configuration) for _ in range(anchor_runs)]
    distributed = run_distributed(0 if args.quick else 3)
    lock_step = _lock_step_case_study()
    configurations = [distributed["configuration_ms"], *distributed["reconfiguration_ms"]]
    median_ms = statistics.median(configurations)
    anchor_median = statistics.median(anchor_ms)
    figures: dict[str, Any] = {
        "configuration_ms_over_zenoh": [round(v, 1) for v in configurations],
        "configuration_ms_over_zenoh_median": round(median_ms, 1),
        "configuration_ms_in_process": [round(v, 1) for v in anchor_ms],
        "configuration_ms_in_process_median": round(anchor_median, 1),
        "configuration_ratio_zenoh_over_in_process": round(median_ms / anchor_median, 2),
        "goal_configuration_ms": GOAL_CONFIGURATION_MS,
        "goal_configuration_met": median_ms <= GOAL_CONFIGURATION_MS,
        "load_average_1min_start": figures_load,
    }
    for joint, in_process in zip(distributed["follow"]["joints"], lock_step, strict=True):
        module = joint["module_id"]
        loop = distributed["loops"][module]
        figures[f"joint_{module}"] = {
            "rms_error_mm_over_zenoh": round(joint["rms_error_m"] * 1e3, 3),
            "rms_error_mm_in_process": round(in_process["rms_error_m"] * 1e3, 3),
            "max_error_mm_over_zenoh": round(joint["max_error_m"] * 1e3, 3),
            "max_error_mm_in_process": round(in_process["max_error_m"] * 1e3, 3),
            "final_error_mm_over_zenoh": round(joint["final_error_m"] * 1e3, 3),
            "rms_ratio_zenoh_over_in_process": round(
                joint["rms_error_m"] / in_process["rms_error_m"], 1
            ),
            "loop_period_error_p99_us": round(loop["lateness_p99_us"], 1),
            "loop_missed_deadlines": loop["missed_deadlines"],
            "loop_ticks": loop["ticks"],
            "loop_realtime": loop["realtime"],
        }
    world_loop = distributed["loops"]["world"]
    figures["world_loop"] = {
        "period_error_p99_us": round(world_loop["lateness_p99_us"], 1),
        "missed_deadlines": world_loop["missed_deadlines"],
        "ticks": world_loop["ticks"],
        "valve_watchdog_trips": world_loop["watchdog_trips"],
    }
    if args.quick:
        short = Path(tempfile.mkdtemp()) / "two_points.csv"
        short.write_text("x,y,z,t\n0.12,0.10,0.05,0\n0.20,0.22,0.15,1.5\n", encoding="utf-8")
        figures["lockstep_two_points"] = run_lockstep(short, loaded=False)
    else:
        figures["lockstep_case_study"] = run_lockstep(VARIANT, loaded=True)
    figures["load_average_1min_end"] = round(os.getloadavg()[0], 1)
    figures["wall_s"] = round(time.monotonic() - started, 1)
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:44s} {value}")


if __name__ == "__main__":
    main()
