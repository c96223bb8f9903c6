"""The real-time distributed case study idle and on a machine loaded on purpose, side by side.

Leader, world and three modules each in their own process over Zenoh on 127.0.0.1, real
time; the case-study variant submitted with `modbot follow`, once as the machine is and
once while two busy-loop processes per core (`modbot.runtime.busy_load.BusyLoad`) starve
it. Each run reports its outcome (success inside the target windows, or the supervision
fault and the module that raised it), each joint's max error against its following-error
window, end-stop impacts and cushion entries (the world's truth), the modules' missed
deadlines, and the machine's load average. The anchor is the same plan run in-process in
lock-step (`simulate_plan`): its max error per joint, and the ratio of each run's to it.

    python bench/bench_supervision.py [--quick] [--json]

`--quick` runs the idle and the loaded case once each (≈ 30 s of processes on 2 cores).
The full run repeats the loaded case three times (the outcome under load is not fixed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from modbot.agents import Agent, Platform
from modbot.agents.auth import PlatformKey
from modbot.agents.clock import run_realtime
from modbot.agents.zenoh_transport import ZenohTransport
from modbot.mechatronic import names
from modbot.model import load, load_catalogue
from modbot.motion import plan_trajectory, simulate_plan
from modbot.motion.joint_models import make_controllers
from modbot.motion.keypoints import parse_key_points_csv
from modbot.runtime.busy_load import BusyLoad
from modbot.runtime.launcher import ProcessGroup
from modbot.runtime.network import free_local_port
from modbot.runtime.world_agent import world_agent_name
from modbot.world import SimulatedWorld

ROOT = Path(__file__).resolve().parent.parent
ASSEMBLY = ROOT / "examples" / "cartesian_3dof.toml"
VARIANT = ROOT / "examples" / "case_study_variant.csv"
MODULES = ("z", "x", "y")
ROBOT = "benchsup"
KEY = "bench-supervision-key-0123456789"


async def _observe(endpoint: str) -> dict[str, Any]:
    """The world's truth and each module's loop statistics and fault, over Zenoh."""
    platform = Platform("bench-observer", ZenohTransport(key=PlatformKey(KEY), connect=[endpoint]))
    await platform.start()
    try:
        agent = await platform.add_agent(Agent("bench-observer"))
        world = await agent.request(world_agent_name(ROBOT), "state", {}, timeout=10)
        modules = {}
        for module_id in MODULES:
            status = await agent.request(
                names.control_agent_name(module_id, ROBOT), "status", {}, timeout=10
            )
            assert isinstance(status, dict)
            modules[module_id] = {"loop": status["loop"], "fault": status["fault"]}
        assert isinstance(world, dict)
        return {"world": world, "modules": modules}
    finally:
        await platform.stop()


def _follow(endpoint: str) -> dict[str, Any]:
    run = subprocess.run(
        [sys.executable, "-m", "modbot", "follow", "--robot", ROBOT, "--connect", endpoint,
         "--points", str(VARIANT), "--json", "--wait", "30"],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
        env={**os.environ, "MODBOT_PLATFORM_KEY": KEY},
    )  # fmt: skip
    if run.returncode not in (0, 2) or not run.stdout.strip():
        raise RuntimeError(f"modbot follow failed ({run.returncode}): {run.stdout} {run.stderr}")
    report: dict[str, Any] = json.loads(run.stdout)
    return report


def one_run(loaded: bool) -> dict[str, Any]:
    """Start the robot's processes, run the case study (under load if asked), observe."""
    endpoint = f"tcp/127.0.0.1:{free_local_port()}"
    group = ProcessGroup(KEY, cwd=ROOT)
    try:
        leader = group.start(
            "leader", "leader", "--robot", ROBOT, "--listen", endpoint, "--telemetry-timeout", "2"
        )
        leader.wait_for("ready", 120)
        world = group.start("world", "world", str(ASSEMBLY), "--robot", ROBOT, "--connect",
                            endpoint)  # fmt: skip
        world.wait_for("ready", 120)
        modules = [
            group.start(f"module {m}", "module", "--id", m, "--robot", ROBOT, "--connect",
                        endpoint)
            for m in MODULES
        ]  # fmt: skip
        for process in modules:
            process.wait_for("ready", 120)
        load_before = os.getloadavg()[0]
        if loaded:
            with BusyLoad(per_core=2, max_s=90):
                report = _follow(endpoint)
                load_during = os.getloadavg()[0]
        else:
            report = _follow(endpoint)
            load_during = os.getloadavg()[0]
        observed = run_realtime(lambda clock: _observe(endpoint))
    finally:
        group.close()
    return {"report": report, "observed": observed, "load": [load_before, load_during]}


def _anchor() -> dict[str, float]:
    robot = load(ASSEMBLY)
    points = parse_key_points_csv(VARIANT.read_text(), str(VARIANT))
    plan = plan_trajectory(robot, points.points, times=points.times, spline="clamped")
    result = simulate_plan(plan, SimulatedWorld(robot), make_controllers(robot, "ct"))
    return {j.module_id: j.max_error_m for j in result.joints}


def summarise(run: dict[str, Any], anchor: dict[str, float], window: float) -> dict[str, Any]:
    report, observed = run["report"], run["observed"]
    joints = report["joints"] if report["ok"] else report.get("details", {}).get("results", [])
    details = report.get("details", {})
    summary: dict[str, Any] = {
        "outcome": "succeeded" if report["ok"] else "failed",
        "reason": report.get("reason", ""),
        "fault_module": details.get("module_id"),
        "fault_code": (details.get("fault") or {}).get("code"),
        "load_average_1min_before_during": [round(v, 1) for v in run["load"]],
    }
    truth = {m["id"]: m for m in observed["world"]["modules"]}
    for joint in joints:
        module = joint["module_id"]
        loop = observed["modules"][module]["loop"]
        summary[f"joint_{module}"] = {
            "max_error_mm": round(joint["max_error_m"] * 1e3, 3),
            "max_error_ratio_to_window": round(joint["max_error_m"] / window, 3),
            "max_error_ratio_to_in_process": round(joint["max_error_m"] / anchor[module], 1),
            "reached": joint.get("reached"),
            "end_stop_hits": truth[module]["end_stop_hits"],
            "cushion_entries": truth[module]["cushion_entries"],
            "missed_deadlines": loop["missed_deadlines"],
            "loop_ticks": loop["ticks"],
        }
    summary["end_stop_hits_total"] = sum(m["end_stop_hits"] for m in truth.values())
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one idle and one loaded run")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    started = time.monotonic()
    window = load_catalogue().modules["linear-dgpil-32-300"].actuator.supervision
    anchor = _anchor()
    idle = summarise(one_run(loaded=False), anchor, window.following_error_window)
    loaded = [
        summarise(one_run(loaded=True), anchor, window.following_error_window)
        for _ in range(1 if args.quick else 3)
    ]
    figures: dict[str, Any] = {
        "following_error_window_mm": window.following_error_window * 1e3,
        "in_process_max_error_mm": {m: round(v * 1e3, 3) for m, v in anchor.items()},
        "busy_workers": BusyLoad(per_core=2).workers,
        "idle": idle,
        "loaded": loaded,
        "loaded_clean_outcomes": sum(
            1 for run in loaded
            if run["end_stop_hits_total"] == 0
            and (run["outcome"] == "succeeded" or run["fault_module"] is not None)
        ),
        "wall_s": round(time.monotonic() - started, 1),
    }  # fmt: skip
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:32s} {json.dumps(value)}")


if __name__ == "__main__":
    main()
