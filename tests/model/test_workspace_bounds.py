"""Workspace bounds cost the same per joint at any chain length, and the interval bound
really contains the workspace (issue 12: `modbot inspect` enumerated all 2ⁿ limit corners)."""

from __future__ import annotations

import numpy as np
import pytest

import modbot
from modbot.model.assembly import Assembly
from modbot.model.examples import EXAMPLES, chain_assembly, example_path
from modbot.model.ik import ChainKinematics
from modbot.model.robot import Robot
from modbot.model.summary import describe, workspace_bounds


def _chain(count: int) -> Robot:
    return modbot.recognise_structure(Assembly.model_validate(chain_assembly(count)),
                                      modbot.load_catalogue())


def _robots() -> list[Robot]:
    return [modbot.load(example_path(name)) for name in EXAMPLES] + [
        _chain(n) for n in (3, 5, 8, 12, 24)
    ]


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: f"{r.name}")
def test_the_interval_bound_contains_every_reached_point(robot: Robot) -> None:
    bounds = workspace_bounds(robot, samples=256)
    rng = np.random.default_rng(5)
    low, high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    configurations = rng.uniform(low, high, (1500, robot.n))
    # Corners and faces too, where the extremes of a box usually are.
    configurations[:500] = np.where(rng.random((500, robot.n)) < 0.5, low, high)
    points = np.array([robot.fk(q)[:3, 3] for q in configurations])
    slack = 1e-9
    assert np.all(points >= bounds.outer_lower - slack)
    assert np.all(points <= bounds.outer_upper + slack)
    assert np.linalg.norm(points, axis=1).max() <= bounds.outer_max_reach + slack
    # The sampled box lies inside the guaranteed one.
    assert np.all(bounds.lower >= bounds.outer_lower - slack)
    assert np.all(bounds.upper <= bounds.outer_upper + slack)


def test_cartesian_bounds_are_exact_both_ways() -> None:
    bounds = workspace_bounds(modbot.load(example_path("cartesian_3dof")))
    assert bounds.exact and bounds.method == "exact"
    np.testing.assert_allclose(bounds.lower, bounds.outer_lower, atol=1e-12)
    np.testing.assert_allclose(bounds.upper, bounds.outer_upper, atol=1e-12)


@pytest.mark.parametrize("count", [8, 16, 24, 64])
def test_inspect_evaluates_a_bounded_number_of_configurations(
    count: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    robot = _chain(count)
    calls = 0
    original = ChainKinematics.fk

    def counting(self: ChainKinematics, q: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        return original(self, q)

    monkeypatch.setattr(ChainKinematics, "fk", counting)
    summary = describe(robot)
    assert 0 < calls <= 4096 + 256  # not 2ⁿ: 16 million corners at 24 modules
    workspace = summary["workspace"]
    assert workspace["method"] == "sampled" and workspace["outer"]["method"] == "interval"
    assert len(summary["joints"]) == count
