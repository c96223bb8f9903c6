"""The robot with every module in its own OS process, over Zenoh on 127.0.0.1.

One set of processes — `modbot leader`, `modbot world`, three `modbot module` — serves the
tests of this file in order: the robot configures itself, follows the case-study variant
submitted with `modbot follow`, survives losing a module mid-motion, and recovers when the
module comes back. Every process is killed at the end, whatever happens.
"""

from __future__ import annotations

import asyncio
import json
import re
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Iterator
from dataclasses import dataclass

import pytest

from modbot.agents import Agent, Platform
from modbot.agents.auth import PlatformKey
from modbot.agents.zenoh_transport import ZenohTransport
from modbot.model import load
from modbot.motion import plan_trajectory, simulate_plan
from modbot.motion.joint_models import make_controllers
from modbot.motion.keypoints import parse_key_points_csv
from modbot.runtime.network import free_local_port
from modbot.runtime.world_agent import world_agent_name
from modbot.world import SimulatedWorld

from .processes import EXAMPLES, KEY, ROOT, ModbotProcess, ProcessGroup, process_group

ROBOT = "dist1"
ASSEMBLY = EXAMPLES / "cartesian_3dof.toml"
VARIANT = EXAMPLES / "case_study_variant.csv"
MODULES = ("z", "x", "y")
#: How much worse than the lock-step in-process run a joint may track over Zenoh, on 2
#: shared cores: the samples are 1–2 ms old when the loop reads them, and on a loaded
#: machine the event loops that carry samples and commands stall for 100 ms at times (the
#: valves are then centred) and the joints catch up afterwards. Measured with the
#: benchmark: 1–2 mm RMS on a quiet machine, tens of mm under a load of 10 on 2 cores.
RMS_MARGIN_M = 0.025
FINAL_MARGIN_M = 0.005


@dataclass
class Robot:
    endpoint: str
    group: ProcessGroup
    leader: ModbotProcess
    world: ModbotProcess
    modules: dict[str, ModbotProcess]
    online_at: dict[str, float]


def _start_module(group: ProcessGroup, module_id: str, endpoint: str) -> ModbotProcess:
    return group.start(
        f"module {module_id}", "module", "--id", module_id, "--robot", ROBOT, "--connect", endpoint
    )


def _online_at(line: str) -> float:
    found = re.search(r"online at (\d+\.\d+)", line)
    assert found, line
    return float(found.group(1))


@pytest.fixture(scope="module")
def robot() -> Iterator[Robot]:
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
        modules = {m: _start_module(group, m, endpoint) for m in MODULES}
        online = {m: _online_at(p.wait_for("ready", 40)) for m, p in modules.items()}
        yield Robot(endpoint, group, leader, world, modules, online)
    finally:
        group.close()


@pytest.fixture
async def observer(robot: Robot) -> AsyncIterator[Agent]:
    """An agent of this test process on the robot's network (to ask the world for the truth)."""
    platform = Platform("observer", ZenohTransport(key=PlatformKey(KEY), connect=[robot.endpoint]))
    await platform.start()
    try:
        yield await platform.add_agent(Agent("observer"))
    finally:
        await platform.stop()


def _follow(robot: Robot, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "modbot",
            "follow",
            "--robot",
            ROBOT,
            "--connect",
            robot.endpoint,
            "--points",
            str(VARIANT),
            "--json",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
        env={**__import__("os").environ, "MODBOT_PLATFORM_KEY": KEY},
    )


def _outputs(robot: Robot) -> str:
    """The last lines of every process, for failure messages."""
    processes = [robot.leader, robot.world, *robot.modules.values()]
    return "\n".join(f"--- {p.name}:\n" + "".join(p.output[-15:]) for p in processes)


def _in_process_run() -> list[dict]:
    """The same case study run in-process, in lock-step: the anchor of the distributed run."""
    robot = load(ASSEMBLY)
    points = parse_key_points_csv(VARIANT.read_text(), str(VARIANT))
    plan = plan_trajectory(robot, points.points, times=points.times, spline="clamped")
    result = simulate_plan(plan, SimulatedWorld(robot), make_controllers(robot, "ct"))
    return [j.as_dict() for j in result.joints]


@pytest.mark.timeout(90)
def test_the_robot_configures_itself_from_its_module_processes(robot: Robot) -> None:
    line = robot.leader.wait_for("configured as", 30)
    assert "cartesian PPP robot, chain z → x → y" in line
    rows = [robot.leader.wait_for(f"  {i}    ", 5) for i in (1, 2, 3)]
    for row in rows:  # Table 4.2: θ = 90°, a = 0, α = 90°, prismatic
        assert row.split()[1:] == ["90.00", "0.0000", "0.0000", "90.00", "P"]
    ready_at = float(re.search(r"status at (\d+\.\d+)", line).group(1))  # type: ignore[union-attr]
    # from the last module online to the robot's skills registered, across processes
    latency = ready_at - max(robot.online_at.values())
    assert latency < 1.0, f"self-configuration took {latency:.3f} s"


@pytest.mark.timeout(120)
def test_follow_runs_the_case_study_variant_close_to_the_in_process_run(robot: Robot) -> None:
    follow = _follow(robot)
    anchor = _in_process_run()
    try:
        out, err = follow.communicate(timeout=90)
    finally:
        if follow.poll() is None:
            follow.kill()
    assert follow.returncode == 0, out + err + _outputs(robot)
    report = json.loads(out)
    assert report["ok"] and report["geometry"] == "cartesian"
    distributed = report["joints"]
    assert [j["module_id"] for j in distributed] == [j["module_id"] for j in anchor]
    for over_zenoh, in_process in zip(distributed, anchor, strict=True):
        assert over_zenoh["samples"] > 7000  # the whole 8 s trajectory at 1 kHz, per module
        assert over_zenoh["rms_error_m"] <= in_process["rms_error_m"] + RMS_MARGIN_M, over_zenoh
        assert over_zenoh["final_error_m"] <= in_process["final_error_m"] + FINAL_MARGIN_M


async def _truth(observer: Agent) -> dict:
    state = await observer.request(world_agent_name(ROBOT), "state", {}, timeout=5)
    assert isinstance(state, dict)
    return state


@pytest.mark.timeout(120)
async def test_a_module_killed_mid_motion_fails_the_task_and_the_others_hold(
    robot: Robot, observer: Agent
) -> None:
    robot.leader.drain()
    follow = _follow(robot)
    try:
        robot.leader.wait_for("moving", 30)
        await asyncio.sleep(4.0)  # in the middle of the trajectory
        robot.modules["x"].kill()
        at_loss = await _truth(observer)
        out, err = await asyncio.to_thread(follow.communicate, timeout=30)
    finally:
        if follow.poll() is None:
            follow.kill()
    assert follow.returncode == 2, out + err + _outputs(robot)
    report = json.loads(out)
    assert not report["ok"]
    assert "module 'x' lost" in report["reason"] and report["details"]["module_id"] == "x"

    held = await _truth(observer)
    await asyncio.sleep(0.5)
    later = await _truth(observer)
    for module, after in zip(held["modules"], later["modules"], strict=True):
        low, high = module["limits"]
        assert low <= after["position"] <= high
        assert after["end_stop_hits"] == next(
            m["end_stop_hits"] for m in at_loss["modules"] if m["id"] == module["id"]
        ), f"{module['id']} hit an end stop after the loss"
        if module["id"] != "x":  # the others hold where the leader told them
            assert abs(after["position"] - module["position"]) < 2e-3, (module, after)
    dead = next(m for m in later["modules"] if m["id"] == "x")
    assert dead["watchdog_tripped"], "the dead module's valve was not centred"


@pytest.mark.timeout(90)
def test_the_robot_is_restored_when_the_module_comes_back(robot: Robot) -> None:
    started = time.monotonic()
    robot.leader.drain()
    robot.modules["x"] = _start_module(robot.group, "x", robot.endpoint)
    robot.modules["x"].wait_for("ready", 40)
    line = robot.leader.wait_for("chain z → x → y", 30)
    assert "configured as cartesian" in line
    assert time.monotonic() - started < 60
