"""Modules pulled out, put back, or lost mid-motion: the robot re-forms itself, or holds."""

from __future__ import annotations

import pytest

from modbot.mechatronic.cell import without_module
from modbot.mechatronic.names import robot_status_topic
from modbot.mechatronic.tasks import request_task
from modbot.mechatronic.telemetry import RobotStatus
from modbot.model import recognise_structure

from .support import cell_of, run_robot


def test_removing_a_module_while_idle_gives_a_2_dof_robot_within_1_s_and_back() -> None:
    cell = cell_of("cartesian_3dof")
    expected_3 = recognise_structure(cell.full_assembly, cell.catalogue)

    async def body(handle, user, clock):
        statuses = handle.platform.subscribe(robot_status_topic(), maxsize=1000)
        await clock.sleep(1.0)
        await handle.remove_module("y")
        took_out = await handle.wait_ready(timeout=1.0, modules=2)
        two = handle.leader.robot_status()
        found = await user.yellow_pages("yp").search("move", area="line")
        reach = await request_task(
            user, handle.leader.aid, "move", {"x": 0.1, "y": 0.0, "z": 0.15}
        )
        beyond = await request_task(
            user, handle.leader.aid, "move", {"x": 0.1, "y": 0.1, "z": 0.15}
        )
        await handle.restore_module("y")
        put_back = await handle.wait_ready(timeout=1.0, modules=3)
        three = handle.leader.robot_status()
        counts = {
            "x registrations": handle.modules["x"].resource.registrations,
            "z registrations": handle.modules["z"].resource.registrations,
            "configurations": handle.leader.configurations,
            "worlds": handle.cell.rebuilds,
        }
        return took_out, two, found, reach, beyond, put_back, three, statuses.take_all(), counts

    took_out, two, found, reach, beyond, put_back, three, published, counts = run_robot(
        body, cell
    )
    # x's output pins sensed y go and come back (two re-registrations), z's never changed;
    # the robot was configured three times, on three worlds the cell built.
    assert counts == {
        "x registrations": 3, "z registrations": 1, "configurations": 3, "worlds": 3
    }
    print(f"3 -> 2 DOF in {took_out * 1e3:.1f} ms, 2 -> 3 DOF in {put_back * 1e3:.1f} ms "
          "(simulated time)")
    assert took_out < 1.0 and put_back < 1.0
    two_dof = recognise_structure(without_module(cell.full_assembly, "y"), cell.catalogue)
    assert two.joint_types == "PP" and [m.id for m in two.modules if m.joint is not None] == [
        "x", "z"
    ]
    # Its new workspace: y no longer moves, the tool sits where the x module's output is.
    assert two.workspace is not None
    lower, upper = two.workspace["lower"], two.workspace["upper"]
    assert upper[1] - lower[1] == pytest.approx(0.0, abs=1e-9)
    assert upper[0] - lower[0] == pytest.approx(0.3) and upper[2] - lower[2] == pytest.approx(0.3)
    skill = found[0].skill("follow")
    assert skill is not None and skill.parameters["dof"] == 2
    assert reach.ok, reach.reason
    assert not beyond.ok
    [rejected] = beyond.details["rejected_points"]
    assert rejected["index"] == 0 and rejected["excess_m"] == pytest.approx(0.1, abs=1e-6)
    assert two.geometry == two_dof.geometry
    assert two.dh[1].alpha == pytest.approx(two_dof.dh[1].alpha)
    assert three.geometry == expected_3.geometry
    assert three.joint_types == "PPP"
    states = [RobotStatus.from_json(value).state for _, value in published]
    assert states[-1] == "ready" and ("configuring" in states or "degraded" in states)


def test_a_module_lost_mid_motion_others_hold_and_the_task_fails_naming_it() -> None:
    cell = cell_of("cartesian_3dof")
    points = [[0.05, 0.05, 0.05], [0.25, 0.25, 0.25]]

    async def body(handle, user, clock):
        await clock.sleep(1.0)
        task = clock.loop.create_task(
            request_task(user, handle.leader.aid, "follow", {"points": points, "times": [0, 4]})
        )
        while handle.leader.task is None or handle.leader.task.progress < 0.5:
            await clock.sleep(0.01)
        handle.isolate("x")
        lost_at = clock.now()
        outcome = await task
        failed_at = clock.now()
        held = {m: handle.cell.true_position(m) for m in ("z", "y")}
        await clock.sleep(1.0)
        after = {m: handle.cell.true_position(m) for m in ("z", "y")}
        degraded = handle.leader.robot_status()
        handle.reconnect("x")
        back = await handle.wait_ready(timeout=3.0)
        return outcome, failed_at - lost_at, held, after, degraded, back

    outcome, reaction, held, after, degraded, back = run_robot(
        body, cell, separate_platforms=True
    )
    print(f"lost module detected and task failed {reaction * 1e3:.0f} ms after the cut; "
          f"robot back {back:.2f} s after reconnecting")
    assert not outcome.ok
    assert outcome.details["module_id"] == "x" and "'x'" in outcome.reason
    assert reaction < 0.5
    for module_id in ("z", "y"):
        assert after[module_id] == pytest.approx(held[module_id], abs=0.5e-3)
    assert (cell.world.end_stop_hits == 0).all()
    lows, highs = cell.robot.joint_limits[:, 0], cell.robot.joint_limits[:, 1]
    for j, module_id in enumerate(cell.module_ids):
        assert lows[j] <= cell.true_position(module_id) <= highs[j]
    assert degraded.state == "degraded"
    assert {m.id: m.state for m in degraded.modules}["x"] == "lost"
    assert degraded.task is not None and degraded.task.state == "failed"
