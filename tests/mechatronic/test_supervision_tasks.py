"""Supervision through the robot's agents, on simulated time: faults fail tasks, windows end them.

The Cartesian example in lock-step with its agents. A module's limits are set like its
gains (``set_supervision``), so each case below provokes its outcome with the catalogue's
physics unchanged: a following-error window tighter than the computed-torque case study's
error faults a module mid-task (the leader fails the task naming it, the others hold, the
fault stays until ``reset``); a target window tighter than the residual fails the task
naming the joint and the residual.
"""

from __future__ import annotations

from modbot.agents import ProtocolError
from modbot.mechatronic import names
from modbot.mechatronic.tasks import request_task

from .support import cell_of, run_robot

POINTS = {"points": [[0.12, 0.1, 0.05], [0.2, 0.15, 0.1]], "times": [0.0, 2.0]}


def control(module_id: str) -> str:
    return names.control_agent_name(module_id, names.DEFAULT_ROBOT)


def test_a_module_fault_fails_the_task_naming_it_the_others_hold_and_reset_clears_it() -> None:
    async def body(handle, user, clock):
        await user.request(control("x"), "set_supervision",
                           {"limits": {"following_error_window": 5e-5}})  # fmt: skip
        failed = await request_task(user, handle.leader.aid, "follow", POINTS)
        x = await user.request(control("x"), "status", {})
        positions = {m: handle.cell.true_position(m) for m in ("z", "y")}
        await clock.sleep(0.5)
        drift = {m: abs(handle.cell.true_position(m) - positions[m]) for m in positions}
        status = handle.leader.robot_status()
        try:
            await user.request(control("x"), "hold", {})
            refused = ""
        except ProtocolError as error:
            refused = error.reason
        reset = await user.request(handle.leader.aid, "reset", {})
        after = await user.request(control("x"), "status", {})
        await user.request(control("x"), "set_supervision",
                           {"limits": {"following_error_window": 0.01}})  # fmt: skip
        again = await request_task(user, handle.leader.aid, "follow", POINTS)
        return failed, x, drift, status, refused, reset, after, again

    failed, x, drift, status, refused, reset, after, again = run_robot(
        body, cell_of("cartesian_3dof")
    )
    assert not failed.ok
    assert "module 'x' faulted: following_error" in failed.reason, failed.reason
    assert failed.details["module_id"] == "x"
    assert failed.details["fault"]["code"] == "following_error"
    assert failed.details["fault"]["stop"] == "centre"
    assert sorted(failed.details["held"]) == ["y", "z"]
    assert [r["module_id"] for r in failed.details["results"]] == ["z", "x", "y"]
    assert x["state"] == "faulted" and x["fault"]["code"] == "following_error"
    assert all(d < 1e-3 for d in drift.values()), drift
    entry = next(m for m in status.modules if m.id == "x")
    assert entry.fault.startswith("following_error: ")
    assert status.task is not None and status.task.state == "failed"
    assert "is faulted (following_error" in refused and "until reset" in refused
    assert reset["modules"]["x"]["cleared"]["code"] == "following_error"
    assert reset["modules"]["z"]["cleared"] is None
    assert after["fault"] is None and after["state"] == "holding"
    assert again.ok, again.reason
    assert all(j["reached"] for j in again.result["results"])


def test_a_joint_outside_its_target_window_after_the_settle_time_fails_the_task() -> None:
    async def body(handle, user, clock):
        await user.request(control("y"), "set_supervision",
                           {"limits": {"target_window": 1e-6, "target_speed_window": 1e-6}})
        return await request_task(user, handle.leader.aid, "follow", POINTS)  # fmt: skip

    outcome = run_robot(body, cell_of("cartesian_3dof"))
    assert not outcome.ok
    assert "joint 3 (module y) did not reach its target window" in outcome.reason, outcome.reason
    results = outcome.details["results"]
    y = next(r for r in results if r["module_id"] == "y")
    assert not y["reached"] and outcome.details["module_id"] == "y"
    assert all(r["reached"] for r in results if r["module_id"] != "y")
    assert f"{abs(y['residual_m']) * 1e3:.3f} mm" in outcome.reason


def test_bad_supervision_limits_are_refused_naming_the_field() -> None:
    async def body(handle, user, clock):
        reasons = []
        for limits in ({"following_error_window": -1.0}, {"window": 0.01}, "tight"):
            try:
                await user.request(control("z"), "set_supervision", {"limits": limits})
            except ProtocolError as error:
                reasons.append(error.reason)
        return reasons

    negative, unknown, not_object = run_robot(body, cell_of("cartesian_3dof"))
    assert "following_error_window: Input should be greater than 0" in negative
    assert "window: Extra inputs are not permitted" in unknown
    assert "limits must be an object" in not_object
