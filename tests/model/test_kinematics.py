"""Forward kinematics, DH table and Jacobian of every example agree with independent models."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import modbot
from modbot.model.examples import EXAMPLES


@pytest.mark.parametrize("name", EXAMPLES)
def test_dh_table_reproduces_fk(robots, configurations, name: str) -> None:
    robot = robots[name]
    for q in configurations(robot, 25, seed=1):
        np.testing.assert_allclose(robot.dh_fk(q), robot.fk(q), atol=1e-12)


@pytest.mark.parametrize("name", EXAMPLES)
def test_fk_equals_pinocchio_on_the_exported_urdf(robots, configurations, name: str) -> None:
    robot = robots[name]
    model = pin.buildModelFromXML(robot.to_urdf())
    data = model.createData()
    tool = model.getFrameId("tool")
    assert model.nq == robot.n
    for q in configurations(robot, 25, seed=2):
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, robot.fk(q), atol=1e-12)


@pytest.mark.parametrize("name", EXAMPLES)
def test_link_frames_end_with_the_tool(robots, configurations, name: str) -> None:
    robot = robots[name]
    q = configurations(robot, 1, seed=3)[0]
    frames = robot.link_frames(q)
    assert len(frames) == robot.n + 1
    np.testing.assert_allclose(frames[-1], robot.fk(q), atol=1e-12)
    # Each frame composed from its link's placement and joint motion, independently of the kernels.
    current = np.eye(4)
    for link, value, frame in zip(robot.links, q, frames, strict=False):
        motion = np.eye(4)
        if link.joint == "P":
            motion[2, 3] = value
        else:
            motion[:2, :2] = [[np.cos(value), -np.sin(value)], [np.sin(value), np.cos(value)]]
        current = current @ link.parent_to_joint @ motion
        np.testing.assert_allclose(frame, current, atol=1e-12)


@pytest.mark.parametrize("name", EXAMPLES)
def test_jacobian_matches_finite_differences(robots, configurations, name: str) -> None:
    robot = robots[name]
    step = 1e-7
    for q in configurations(robot, 5, seed=4):
        jacobian = robot.jacobian(q)
        base = robot.fk(q)
        for joint in range(robot.n):
            moved = q.copy()
            moved[joint] += step
            pose = robot.fk(moved)
            linear = (pose[:3, 3] - base[:3, 3]) / step
            rotation = (pose[:3, :3] - base[:3, :3]) / step @ base[:3, :3].T
            angular = np.array([rotation[2, 1], rotation[0, 2], rotation[1, 0]])
            np.testing.assert_allclose(jacobian[:3, joint], linear, atol=1e-5)
            np.testing.assert_allclose(jacobian[3:, joint], angular, atol=1e-5)


def test_geometries_are_recognised(robots) -> None:
    assert {name: robot.geometry for name, robot in robots.items()} == {
        "cartesian_3dof": "cartesian",
        "cylindrical_3dof": "cylindrical",
        "scara_3dof": "scara",
        "arm_6dof": "articulated",
    }


def test_bad_joint_vector_is_a_clear_error(cartesian: modbot.Robot) -> None:
    with pytest.raises(modbot.ModbotError, match="3 finite joint values"):
        cartesian.fk([0.1, 0.2])
    with pytest.raises(modbot.ModbotError, match="3 finite joint values"):
        cartesian.jacobian([0.1, np.nan, 0.0])
