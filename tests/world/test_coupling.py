"""The world's coupling scheme against MuJoCo integrating the rigid body at 10 kHz itself.

The world asks MuJoCo for M(q) and b(q, q̇) once per rigid-body step and sub-steps the
joint motion with them frozen. For a Cartesian robot both are constant, so the two must
agree to rounding; for robots whose inertia changes with q the freezing error must be
small and shrink in proportion to the rigid-body step (a first-order scheme), vanishing
when the rigid-body rate equals the pneumatic rate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from modbot.world import SimulatedWorld
from modbot.world.reference import NaiveCoupling

from .robots import example


def _worst_deviation(name: str, rigid_body_rate_hz: int, amplitude_v: float) -> tuple[float, float]:
    """Largest |q_world − q_naive| over 0.3 s of an open-loop valve pattern, and the largest
    excursion from the start (to compare it with)."""
    robot = example(name)
    world = SimulatedWorld(robot, friction_scale=0.0, rigid_body_rate_hz=rigid_body_rate_hz)
    start = robot.joint_limits.mean(axis=1)
    world.reset(start)
    naive = NaiveCoupling(world)
    worst = excursion = 0.0
    for tick in range(300):
        phase = 2 * math.pi * 2.0 * tick * 1e-3 + np.arange(robot.n)
        volts = world.valve_centres + amplitude_v * np.sin(phase)
        world.step(volts)
        naive.step(volts)
        q_world = world.joint_state()[0]
        worst = max(worst, float(np.abs(q_world - naive.joint_state()[0]).max()))
        excursion = max(excursion, float(np.abs(q_world - start).max()))
    assert np.all(world.end_stop_hits == 0), "the comparison must stay clear of the stops"
    return worst, excursion


def test_cartesian_robot_matches_mujoco_to_rounding() -> None:
    worst, excursion = _worst_deviation("cartesian_3dof", 1_000, 0.8)
    assert excursion > 0.05
    assert worst < 1e-12


@pytest.mark.parametrize("name, amplitude_v", [("scara_3dof", 0.5), ("arm_6dof", 0.15)])
def test_freezing_error_is_small_and_first_order(name: str, amplitude_v: float) -> None:
    coarse, excursion = _worst_deviation(name, 1_000, amplitude_v)
    fine, _ = _worst_deviation(name, 2_000, amplitude_v)
    exact, _ = _worst_deviation(name, 10_000, amplitude_v)
    assert excursion > 0.3  # rad: the arm really swings
    assert coarse < 0.01 * excursion
    assert 1.5 < coarse / fine < 3.0  # halving the step about halves the error
    assert exact < 1e-10
