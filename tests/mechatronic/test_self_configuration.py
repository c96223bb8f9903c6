"""Modules start, register, and the leader recognises the robot they form — for every example."""

from __future__ import annotations

import math

import pytest

from modbot.mechatronic.names import leader_agent_name
from modbot.mechatronic.telemetry import RobotStatus
from modbot.model import load
from modbot.model.examples import EXAMPLES, example_path

from .support import cell_of, run_robot


@pytest.mark.parametrize("example", EXAMPLES)
def test_each_example_configures_into_its_geometry_through_the_agents(example: str) -> None:
    expected = load(example_path(example))  # the model layer on the file, no agents

    async def body(handle, user, clock):
        in_line = await user.yellow_pages("yp").search("follow", area="line", nested=False)
        in_robot = await user.yellow_pages("yp").search("move", area="line/robot1")
        status = await user.request(leader_agent_name(), "status")
        return in_line, in_robot, RobotStatus.from_json(status)

    in_line, in_robot, status = run_robot(body, cell_of(example))
    assert status.state == "ready"
    assert status.geometry == expected.geometry
    assert status.joint_types == "".join(expected.joint_types)
    assert [m.id for m in sorted(status.modules, key=lambda m: m.joint or 0)] == [
        m.id for m in expected.modules
    ]
    assert all(m.state == "active" for m in status.modules)
    for row, want in zip(status.dh, expected.dh, strict=True):
        assert (row.joint, row.theta, row.d, row.a, row.alpha) == pytest.approx(
            (want.joint, want.theta, want.d, want.a, want.alpha), abs=1e-9
        )
    assert status.configuration_ms is not None and status.configuration_ms < 1000
    # The robot's composite skills are in its own area and in the production line's.
    for found in (in_line, in_robot):
        assert [r.agent.name for r in found] == ["robot1.leader"]
        skill = found[0].skill("follow")
        assert skill is not None and skill.parameters["geometry"] == expected.geometry
        assert skill.parameters["dof"] == expected.n
    assert {"move", "follow", "home", "stop", "status"} <= {s.name for s in in_line[0].skills}


def test_the_cartesian_robot_is_table_4_2() -> None:
    async def body(handle, user, clock):
        return handle.leader.robot_status()

    status = run_robot(body, cell_of("cartesian_3dof"))
    for row in status.dh:
        assert (row.theta, row.a, row.alpha) == pytest.approx((math.pi / 2, 0.0, math.pi / 2))
    assert status.workspace is not None
    assert status.workspace["lower"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-9)
    assert status.workspace["upper"] == pytest.approx([0.3, 0.3, 0.3], abs=1e-9)
