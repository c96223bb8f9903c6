"""Shared fixtures: the shipped examples, recognised once per test session."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

import modbot
from modbot.model.examples import EXAMPLES, example_path


@pytest.fixture(scope="session")
def robots() -> dict[str, modbot.Robot]:
    return {name: modbot.load(example_path(name)) for name in EXAMPLES}


@pytest.fixture(scope="session")
def cartesian(robots: dict[str, modbot.Robot]) -> modbot.Robot:
    return robots["cartesian_3dof"]


def _random_configurations(robot: modbot.Robot, count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1], (count, robot.n))


@pytest.fixture(scope="session")
def configurations() -> Callable[..., np.ndarray]:
    """``configurations(robot, count, seed=0)``: random joint vectors within the limits."""
    return _random_configurations
