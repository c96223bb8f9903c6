"""A module's own behaviours (thesis §5.3): initiative, autonomy, reactivity — with numbers."""

from __future__ import annotations

import pytest

from modbot.agents import RequestRefused
from modbot.mechatronic.control_agent import default_zero
from modbot.mechatronic.names import control_agent_name
from modbot.model import load_catalogue

from .support import cell_of, run_robot, sample_positions

LINEAR = load_catalogue().modules["linear-dgpil-32-300"]
#: The agreed zero of a linear module: its lower stop plus the cushioning zone (catalogue).
ZERO = LINEAR.range[0] + LINEAR.actuator.cushioning_length


def test_the_zero_of_a_linear_module_is_clear_of_its_lower_cushion() -> None:
    assert default_zero(LINEAR) == pytest.approx(ZERO) == pytest.approx(0.02)


def test_initiative_each_module_drives_itself_to_zero_unasked() -> None:
    start = {"z": 0.15, "x": 0.10, "y": 0.25}
    cell = cell_of("cartesian_3dof", initial_q=start)

    async def body(handle, user, clock):
        before = {m: handle.cell.true_position(m) for m in start}
        trace = await sample_positions(handle, clock, 3.0)
        return before, {m: values[-1] for m, values in trace.items()}

    before, after = run_robot(body, cell)
    assert before == pytest.approx(start, abs=1e-9)
    for module_id in start:
        print(f"initiative {module_id}: {start[module_id]:.3f} m -> {after[module_id]:.5f} m")
        assert after[module_id] == pytest.approx(ZERO, abs=0.2e-3)


def test_autonomy_with_no_reference_a_module_keeps_its_zero() -> None:
    cell = cell_of("cartesian_3dof", payload_kg=0.5)

    async def body(handle, user, clock):
        await clock.sleep(2.0)  # initiative done: at zero
        return await sample_positions(handle, clock, 5.0, period=0.01)

    trace = run_robot(body, cell)
    for module_id, values in trace.items():
        worst = max(abs(v - ZERO) for v in values)
        print(f"autonomy {module_id}: worst deviation from zero over 5 s {worst * 1e3:.3f} mm")
        assert worst < 0.5e-3  # the stick-slip hunting of a light joint stays inside 0.5 mm


def test_reactivity_a_50_n_push_for_0_2_s_is_corrected_within_0_5_mm() -> None:
    cell = cell_of("cartesian_3dof")

    async def body(handle, user, clock):
        await clock.sleep(2.0)
        rest = handle.cell.true_position("x")
        handle.cell.push("x", 50.0, 0.2)
        during = await sample_positions(handle, clock, 0.2)
        after = await sample_positions(handle, clock, 0.8)
        return rest, during["x"], after["x"]

    rest, during, after = run_robot(body, cell)
    deflection = max(abs(v - rest) for v in during + after)
    final = abs(after[-1] - rest)
    print(f"reactivity x: deflection {deflection * 1e3:.3f} mm, 0.8 s after the push "
          f"{final * 1e3:.3f} mm")
    assert deflection > 0.05e-3  # the push did move the joint
    assert final < 0.5e-3
    # Back within 0.5 mm at most 0.5 s after the push ended.
    assert max(abs(v - rest) for v in after[500:]) < 0.5e-3


def test_set_gains_changes_the_running_loop() -> None:
    """Doubling KD stiffens the joint: the same push deflects it much less; bad gains refused.

    The push (120 N) is well above the joint's 40 N breakaway friction, so what resists it
    is the control law, not the seal.
    """
    cell = cell_of("cartesian_3dof")

    async def push_deflection(handle, clock) -> float:
        await clock.sleep(1.0)
        rest = handle.cell.true_position("x")
        handle.cell.push("x", 120.0, 0.2)
        trace = await sample_positions(handle, clock, 0.4)
        return max(abs(v - rest) for v in trace["x"])

    async def body(handle, user, clock):
        control = control_agent_name("x")
        gains = (await user.request(control, "status"))["gains"]
        before = await push_deflection(handle, clock)
        answer = await user.request(control, "set_gains", {"gains": {"kd": 2 * gains["kd"]}})
        after = await push_deflection(handle, clock)
        status = await user.request(control, "status")
        with pytest.raises(RequestRefused, match="kd"):
            await user.request(control, "set_gains", {"gains": {"kd": -1.0}})
        with pytest.raises(RequestRefused, match="unknown gain"):
            await user.request(control, "set_gains", {"gains": {"kp": 3.0}})
        with pytest.raises(RequestRefused, match="'kd' must be a finite number"):
            await user.request(control, "set_gains", {"gains": {"kd": 10**400}})
        with pytest.raises(RequestRefused, match="kd: Input should be less than or equal"):
            await user.request(control, "set_gains", {"gains": {"kd": 1e300}})
        return gains, answer, status, before, after

    gains, answer, status, before, after = run_robot(body, cell)
    print(f"ct kd {gains['kd']:.0f}: {before * 1e3:.3f} mm; kd x2: {after * 1e3:.3f} mm")
    assert answer["gains"]["kd"] == pytest.approx(2 * gains["kd"])
    assert status["gains"]["kd"] == pytest.approx(2 * gains["kd"])
    assert status["controller"] == "ct"
    assert after < 0.7 * before


def test_a_module_refuses_what_would_take_it_beyond_its_travel() -> None:
    from modbot.mechatronic.control_agent import point_to_point

    cell = cell_of("cartesian_3dof")

    async def body(handle, user, clock):
        control = control_agent_name("x")
        beyond = point_to_point("x", 0.02, 0.35, 1.0).to_dict()
        others = point_to_point("y", 0.02, 0.10, 1.0).to_dict()
        refusals = []
        for args in (
            {"trajectory": beyond, "start_time": clock.now() + 0.1},
            {"trajectory": others, "start_time": clock.now() + 0.1},
            {"trajectory": point_to_point("x", 0.02, 0.1, 1.0).to_dict(),
             "start_time": clock.now() - 1.0},
        ):
            with pytest.raises(RequestRefused) as refused:
                await user.request(control, "follow", args)
            refusals.append(refused.value.reason)
        with pytest.raises(RequestRefused, match="outside its travel"):
            await user.request(control, "hold", {"position": -0.01})
        return refusals

    beyond, others, late = run_robot(body, cell)
    assert "module 'x'" in beyond and "0.35 is outside its travel [0, 0.3]" in beyond
    assert "trajectory of module 'y'" in others
    assert "in the past" in late


def test_the_resource_agents_stop_latches_until_the_controller_is_told_to_hold() -> None:
    from modbot.agents import RequestFailed
    from modbot.mechatronic.names import resource_agent_name

    cell = cell_of("cartesian_3dof")

    async def body(handle, user, clock):
        await clock.sleep(1.0)
        resource, control = resource_agent_name("x"), control_agent_name("x")
        await user.request(resource, "stop")
        await clock.sleep(0.2)
        joint = handle.cell.joint("x")
        valve = float(handle.cell.world.valve_commands[joint])
        centre = float(handle.cell.world.valve_centres[joint])
        stopped = (await user.request(control, "status"))["state"]
        with pytest.raises(RequestFailed, match="stopped"):
            await user.request(resource, "set_valve", {"volts": 6.0})
        position = await user.request(control, "hold", {"position": 0.05})
        await clock.sleep(2.0)
        return valve, centre, stopped, position, handle.cell.true_position("x")

    valve, centre, stopped, position, final = run_robot(body, cell)
    assert valve == centre and stopped == "stopped"
    assert position == 0.05 and final == pytest.approx(0.05, abs=0.5e-3)
