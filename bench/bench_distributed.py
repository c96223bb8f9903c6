"""The robot with each module in its own OS process, over Zenoh on 127.0.0.1, in real time.

Figures, each with its anchor measured in the same run:

* self-configuration: from the last module online (its agents instantiated and
  registered) to the robot's skills registered (the leader's first "ready" status), across
  processes — against the same runtime code with every platform in one process on the
  in-process transport (ratio). The full run repeats it by stopping the last module of the
  chain and starting it again (re-configuration with warm processes);
* the case-study variant submitted with `modbot follow`: tracking error per joint against
  the same plan and controllers run in-process in lock-step (`simulate_plan`), and each
  module's control-loop period error (p99) and missed deadlines during the run.

    python bench/bench_distributed.py [--quick] [--json]

`--quick` does one start-up and the case study (≤ 30 s on an idle 2-core machine).
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
import subprocess
import sys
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
from modbot.runtime.launcher import ProcessGroup
from modbot.runtime.leader_host import LeaderHostOptions, start_leader_host
from modbot.runtime.module_host import ModuleHostOptions, start_module_host
from modbot.runtime.network import NetworkOptions, free_local_port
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


def _follow(endpoint: str) -> dict[str, Any]:
    run = subprocess.run(
        [sys.executable, "-m", "modbot", "follow", "--robot", "bench", "--connect", endpoint,
         "--points", str(VARIANT), "--json"],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
        env={**__import__("os").environ, "MODBOT_PLATFORM_KEY": KEY},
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one start-up and the case study")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    started = time.monotonic()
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
    figures["wall_s"] = round(time.monotonic() - started, 1)
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:44s} {value}")


if __name__ == "__main__":
    main()
