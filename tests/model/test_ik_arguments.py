"""`ik` refuses what it cannot answer truly: bad tolerances and non-rigid pose targets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modbot
from modbot.errors import ModbotError
from modbot.model.transforms import rpy_matrix


@pytest.mark.parametrize("tol", [math.inf, math.nan, 0.0, -1e-6, 0.5, 10.0])
def test_tol_must_be_finite_positive_and_small(robots, tol: float) -> None:
    arm: modbot.Robot = robots["arm_6dof"]
    far = np.eye(4)
    far[:3, 3] = [5.0, 0.0, 0.0]  # out of reach: tol=inf used to report converged=True
    with pytest.raises(ModbotError, match=r"ik tol = .* expected a finite tolerance in \(0, "):
        arm.ik(far, tol=tol, strict=False)


@pytest.mark.parametrize("rotation_tol", [math.inf, math.nan, 0.0, -1.0, 4.0])
def test_rotation_tol_is_checked(robots, rotation_tol: float) -> None:
    with pytest.raises(ModbotError, match=r"ik rotation_tol = "):
        robots["arm_6dof"].ik(np.eye(4), rotation_tol=rotation_tol)


@pytest.mark.parametrize(
    ("name", "value"), [("max_iterations", 0), ("max_iterations", 10**9),
                        ("restarts", -1), ("max_iterations", 2.5), ("restarts", True)]
)
def test_iteration_counts_are_checked(robots, name: str, value: object) -> None:
    with pytest.raises(ModbotError, match=rf"ik {name}"):
        robots["arm_6dof"].ik(np.eye(4), **{name: value})


def _pose(robot: modbot.Robot, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    limits = robot.joint_limits
    return robot.fk(rng.uniform(limits[:, 0], limits[:, 1]))


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda p: p @ np.diag([2.0, 1.0, 1.0, 1.0]), "not orthonormal"),
        (lambda p: p @ np.diag([1.0, 1.0, 1.0 + 1e-3, 1.0]), "not orthonormal"),
        (lambda p: p @ np.diag([-1.0, 1.0, 1.0, 1.0]), "reflection"),
        (lambda p: p + np.vstack([np.zeros((3, 4)), [0.1, 0, 0, 0]]), "last row"),
        (lambda p: p * 0.0, "last row"),
    ],
)
def test_a_non_rigid_pose_is_refused(robots, damage, message: str) -> None:
    arm: modbot.Robot = robots["arm_6dof"]
    for seed in range(5):
        with pytest.raises(ModbotError, match=message):
            arm.ik(damage(_pose(arm, seed)), strict=False)


def test_rigid_poses_still_solve(robots) -> None:
    """Random reachable poses, with rounding noise well inside the rigidity tolerance."""
    arm: modbot.Robot = robots["arm_6dof"]
    rng = np.random.default_rng(3)
    for seed in range(20):
        pose = _pose(arm, seed)
        pose[:3, :3] = pose[:3, :3] @ rpy_matrix(*(rng.normal(0, 1e-9, 3)))
        result = arm.ik(pose)
        assert result.converged
        np.testing.assert_allclose(arm.fk(result.q)[:3, 3], pose[:3, 3], atol=1e-5)
