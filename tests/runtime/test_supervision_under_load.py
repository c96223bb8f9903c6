"""The real-time distributed case study on a machine loaded on purpose: safe at any load.

Leader, world and three modules each in their own process over Zenoh on 127.0.0.1, in real
time, while two busy-loop processes per core (`BusyLoad`, bounded in time) starve them.
What must hold at any load — not figures an idle machine gives, those are in
``bench/bench_supervision.py`` — is that the task ends in one of two clean ways: a success
with every joint inside its target window, or a failure naming the module and its
supervision fault (or the module lost); that no joint hits an end stop; and that no module
measured an error beyond its following-error window by more than the joint can run at its
speed limit in the window's time.
"""

from __future__ import annotations

import asyncio
import json
import os
import subprocess
import sys
from typing import Any

import pytest

from modbot.agents import Agent, Platform
from modbot.agents.auth import PlatformKey
from modbot.agents.zenoh_transport import ZenohTransport
from modbot.model import load_catalogue
from modbot.runtime.busy_load import BusyLoad
from modbot.runtime.network import free_local_port
from modbot.runtime.world_agent import world_agent_name

from .processes import EXAMPLES, KEY, ROOT, process_group

ROBOT = "loaded1"
ASSEMBLY = EXAMPLES / "cartesian_3dof.toml"
VARIANT = EXAMPLES / "case_study_variant.csv"
MODULES = ("z", "x", "y")
LINEAR = load_catalogue().modules["linear-dgpil-32-300"]


async def _truth(endpoint: str) -> dict[str, Any]:
    platform = Platform("load-observer", ZenohTransport(key=PlatformKey(KEY), connect=[endpoint]))
    await platform.start()
    try:
        agent = await platform.add_agent(Agent("load-observer"))
        state = await agent.request(world_agent_name(ROBOT), "state", {}, timeout=10)
        assert isinstance(state, dict)
        return state
    finally:
        await platform.stop()


def _follow(endpoint: str) -> tuple[int, dict[str, Any], str]:
    run = subprocess.run(
        [sys.executable, "-m", "modbot", "follow", "--robot", ROBOT, "--connect", endpoint,
         "--points", str(VARIANT), "--json", "--wait", "20"],
        capture_output=True, text=True, timeout=60, cwd=ROOT,
        env={**os.environ, "MODBOT_PLATFORM_KEY": KEY},
    )  # fmt: skip
    report = json.loads(run.stdout) if run.stdout.strip() else {}
    return run.returncode, report, run.stderr


@pytest.mark.timeout(150)
def test_the_loaded_real_time_case_study_succeeds_in_its_windows_or_fails_cleanly() -> None:
    endpoint = f"tcp/127.0.0.1:{free_local_port()}"
    group = process_group()
    try:
        leader = group.start(
            "leader", "leader", "--robot", ROBOT, "--listen", endpoint, "--telemetry-timeout", "2"
        )
        leader.wait_for("ready", 30)
        world = group.start(
            "world", "world", str(ASSEMBLY), "--robot", ROBOT, "--connect", endpoint
        )
        world.wait_for("ready", 30)
        modules = {
            m: group.start(f"module {m}", "module", "--id", m, "--robot", ROBOT,
                           "--connect", endpoint)
            for m in MODULES
        }  # fmt: skip
        for process in modules.values():
            process.wait_for("ready", 40)
        with BusyLoad(per_core=2, max_s=50) as load:
            code, report, stderr = _follow(endpoint)
            assert load.running == load.workers, "the load ended before the task did"
        truth = asyncio.run(_truth(endpoint))
        outputs = "\n".join(f"--- {p.name}:\n" + "".join(p.output[-10:]) for p in group.processes)
    finally:
        group.close()

    assert code in (0, 2) and report, f"modbot follow exited {code}: {stderr}\n{outputs}"
    limits = LINEAR.actuator.supervision
    if report["ok"]:
        joints = report["joints"]
        assert [j["module_id"] for j in joints] == list(MODULES)
        for joint in joints:
            assert joint["reached"], joint
            assert abs(joint["residual_m"]) <= limits.target_window, joint
            assert abs(joint["residual_speed"]) <= limits.target_speed_window, joint
    else:
        details = report["details"]
        module = details.get("module_id")
        assert module in MODULES, report
        assert f"module {module!r}" in report["reason"], report
        fault = details.get("fault")
        if fault is not None:  # a supervision fault, named with its stop
            assert fault["code"] in report["reason"] and fault["stop"] in ("centre", "hold")
        else:  # or the module was lost (its loop or its process gave up)
            assert "lost" in report["reason"], report
        joints = details.get("results", [])
    bound = limits.following_error_window + LINEAR.velocity_limit * limits.following_error_time_s
    for joint in joints:
        assert joint["max_error_m"] <= bound, (joint, report.get("reason"))
    for module in truth["modules"]:
        assert module["end_stop_hits"] == 0, (module, report.get("reason"), outputs)
