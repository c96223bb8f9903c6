"""Inverse kinematics: ik(fk(q)) round trips, limits are respected, misses say how far."""

from __future__ import annotations

import numpy as np
import pytest

import modbot
from modbot.model.examples import EXAMPLES
from modbot.model.transforms import rotation_angle

POSITION_TOLERANCE = 1e-5  # 10 µm
ROTATION_TOLERANCE = 1e-4  # 0.1 mrad


def assert_reaches(robot: modbot.Robot, result, target: np.ndarray) -> None:
    assert result.converged
    low, high = robot.joint_limits.T
    assert np.all(result.q >= low) and np.all(result.q <= high)
    reached = robot.fk(result.q)
    if target.shape == (3,):
        assert np.linalg.norm(reached[:3, 3] - target) < POSITION_TOLERANCE
    else:
        assert np.linalg.norm(reached[:3, 3] - target[:3, 3]) < POSITION_TOLERANCE
        assert rotation_angle(reached[:3, :3].T @ target[:3, :3]) < ROTATION_TOLERANCE


@pytest.mark.parametrize("name", ["cartesian_3dof", "cylindrical_3dof", "scara_3dof"])
@pytest.mark.parametrize("method", ["auto", "closed_form", "dls", "newton"])
def test_position_round_trip(robots, configurations, name: str, method: str) -> None:
    robot = robots[name]
    for q in configurations(robot, 40, seed=10):
        target = robot.fk(q)[:3, 3]
        result = robot.ik(target, method=method)
        assert_reaches(robot, result, target)
        expected = "closed_form" if method == "auto" else method
        assert result.method == expected


def test_closed_form_prefers_the_solution_nearest_q0(robots, configurations) -> None:
    robot = robots["scara_3dof"]
    for q in configurations(robot, 20, seed=11):
        result = robot.ik(robot.fk(q)[:3, 3], q0=q)
        np.testing.assert_allclose(result.q, q, atol=1e-9)


def test_six_joint_arm_pose_round_trip(robots, configurations) -> None:
    robot = robots["arm_6dof"]
    for q in configurations(robot, 100, seed=12):
        target = robot.fk(q)
        assert_reaches(robot, robot.ik(target), target)
    for q in configurations(robot, 10, seed=13):
        target = robot.fk(q)
        assert_reaches(robot, robot.ik(target, method="newton", restarts=60), target)


def test_position_only_target_on_the_six_joint_arm(robots, configurations) -> None:
    robot = robots["arm_6dof"]
    for q in configurations(robot, 20, seed=14):
        target = robot.fk(q)[:3, 3]
        assert_reaches(robot, robot.ik(target), target)


def test_cartesian_pose_target_with_the_robots_orientation(cartesian) -> None:
    target = cartesian.fk([0.1, 0.2, 0.05])
    result = cartesian.ik(target)
    assert result.method == "closed_form"
    np.testing.assert_allclose(result.q, [0.1, 0.2, 0.05], atol=1e-12)


@pytest.mark.parametrize(
    ("name", "point", "distance"),
    [
        # Upper arm 0.25 m; forearm 0.20 m plus the gripper pointing along it, 0.09 m.
        ("scara_3dof", (1.0, 0.0, 0.2), 1.0 - 0.25 - (0.20 + 0.09)),
        ("cartesian_3dof", (0.1, -0.05, 0.1), 0.05),
    ],
)
def test_unreachable_targets_say_how_far_outside(robots, name, point, distance) -> None:
    robot = robots[name]
    with pytest.raises(modbot.UnreachableError) as caught:
        robot.ik(point)
    assert caught.value.distance == pytest.approx(distance, abs=1e-9)
    assert f"{distance:.4f}" in str(caught.value)
    containment = robot.contains(point)
    assert not containment.inside
    assert containment.distance == pytest.approx(distance, abs=1e-9)


def test_unreachable_numeric_target_raises_or_reports(robots) -> None:
    robot = robots["arm_6dof"]
    far = np.eye(4)
    far[:3, 3] = [3.0, 0.0, 0.5]
    with pytest.raises(modbot.UnreachableError, match="not reachable within the joint limits"):
        robot.ik(far, restarts=3)
    result = robot.ik(far, restarts=3, strict=False)
    assert not result.converged
    assert result.error > 2.0
    low, high = robot.joint_limits.T
    assert np.all(result.q >= low) and np.all(result.q <= high)
    assert not robot.contains((3.0, 0.0, 0.5)).inside


def test_containment_names_the_violated_joint(robots) -> None:
    robot = robots["cylindrical_3dof"]
    inside = robot.fk([0.3, 0.1, 0.1])[:3, 3]
    assert robot.contains(inside).inside
    lifted = inside + np.array([0.0, 0.0, 0.25])  # the lift has 0.2 m left
    result = robot.contains(lifted)
    assert not result.inside
    assert [(v.joint, v.module_id) for v in result.violations] == [(1, "lift")]
    assert result.violations[0].excess == pytest.approx(0.05)
    assert "joint 2 (module lift)" in str(result)


@pytest.mark.parametrize("name", EXAMPLES)
def test_bad_ik_arguments_are_clear_errors(robots, name) -> None:
    robot = robots[name]
    with pytest.raises(modbot.ModbotError, match=r"point \(3,\) or a pose \(4, 4\)"):
        robot.ik([0.1, 0.2])
    with pytest.raises(modbot.ModbotError, match="unknown IK method"):
        robot.ik([0.1, 0.2, 0.3], method="magic")
    with pytest.raises(modbot.ModbotError, match="q0 must be"):
        robot.ik([0.1, 0.2, 0.3], q0=[0.0])
