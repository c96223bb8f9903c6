"""Dynamics from pinocchio on the recognised links, checked against first principles."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import modbot
from modbot.model.catalogue import STANDARD_GRAVITY
from modbot.model.examples import EXAMPLES


def test_cartesian_mass_matrix_is_the_mass_each_axis_carries(cartesian: modbot.Robot) -> None:
    # A Cartesian robot's H is diagonal: each joint accelerates everything it carries.
    tool = cartesian.tool_link.mass
    carried = [sum(link.mass for link in cartesian.links[i:]) + tool for i in range(3)]
    q = [0.1, 0.2, 0.3]
    np.testing.assert_allclose(cartesian.mass_matrix(q), np.diag(carried), atol=1e-12)
    # Joint 1 lifts everything straight up against gravity; joints 2 and 3 move horizontally.
    np.testing.assert_allclose(
        cartesian.gravity(q), [carried[0] * STANDARD_GRAVITY, 0.0, 0.0], atol=1e-9
    )
    np.testing.assert_allclose(cartesian.coriolis(q, [0.3, -0.2, 0.1]), np.zeros((3, 3)))


@pytest.mark.parametrize("name", EXAMPLES)
def test_inverse_dynamics_is_h_qdd_plus_c_qd_plus_g(robots, configurations, name: str) -> None:
    robot = robots[name]
    rng = np.random.default_rng(5)
    for q in configurations(robot, 5, seed=6):
        qd, qdd = rng.normal(size=robot.n), rng.normal(size=robot.n)
        mass = robot.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(mass) > 0)
        expected = mass @ qdd + robot.coriolis(q, qd) @ qd + robot.gravity(q)
        np.testing.assert_allclose(robot.inverse_dynamics(q, qd, qdd), expected, atol=1e-9)
        np.testing.assert_allclose(robot.gravity_torques(q), robot.gravity(q))


@pytest.mark.parametrize("name", EXAMPLES)
def test_dynamics_equal_pinocchio_on_the_exported_urdf(robots, configurations, name: str) -> None:
    robot = robots[name]
    model = pin.buildModelFromXML(robot.to_urdf())
    model.gravity.linear = robot.gravity_vector
    data = model.createData()
    for q in configurations(robot, 5, seed=7):
        mass = pin.crba(model, data, q)
        np.testing.assert_allclose(robot.mass_matrix(q), np.triu(mass) + np.triu(mass, 1).T,
                                   atol=1e-12)
        np.testing.assert_allclose(
            robot.gravity(q), pin.computeGeneralizedGravity(model, data, q), atol=1e-10
        )


def test_gravity_torque_is_the_potential_energy_gradient(robots, configurations) -> None:
    # g(q) = ∂V/∂q with V = -Σ m_i gᵀ c_i(q): computed here from link frames and masses alone.
    robot = robots["arm_6dof"]

    def potential(q: np.ndarray) -> float:
        frames = robot.link_frames(q)
        energy = 0.0
        for link, frame in zip(robot.links, frames, strict=False):
            energy -= link.mass * robot.gravity_vector @ (frame[:3, :3] @ link.com + frame[:3, 3])
        tool = frames[-1]
        energy -= robot.tool_link.mass * robot.gravity_vector @ (
            tool[:3, :3] @ robot.tool_link.com + tool[:3, 3]
        )
        return energy

    for q in configurations(robot, 3, seed=8):
        gradient = [
            (potential(q + step) - potential(q - step)) / 2e-6
            for step in np.eye(robot.n) * 1e-6
        ]
        np.testing.assert_allclose(robot.gravity(q), gradient, atol=1e-6)


def test_gravity_follows_the_base_mounting(cartesian: modbot.Robot) -> None:
    catalogue = modbot.load_catalogue()
    cases = (
        (modbot.model.BaseInstance(type="base-ceiling"), [0, 0, STANDARD_GRAVITY]),
        (modbot.model.BaseInstance(type="base-wall"), [-STANDARD_GRAVITY, 0, 0]),
        (modbot.model.BaseInstance(type="base-floor", gravity=(0.0, -9.0, -1.0)), [0, -9, -1]),
    )
    for base, expected in cases:
        assembly = modbot.Assembly.model_validate(
            {**cartesian.assembly.model_dump(by_alias=True), "base": base}
        )
        robot = modbot.recognise_structure(assembly, catalogue)
        np.testing.assert_allclose(robot.gravity_vector, expected)
        # Each prismatic joint holds the weight component along its axis (z, x, y).
        tool = robot.tool_link.mass
        carried = np.array([sum(link.mass for link in robot.links[i:]) + tool for i in range(3)])
        axes = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], dtype=float)
        np.testing.assert_allclose(
            robot.gravity([0.1, 0.1, 0.1]), -carried * (axes @ np.asarray(expected, float)),
            atol=1e-9,
        )


@pytest.mark.parametrize("name", EXAMPLES)
def test_links_carry_every_moving_part_once(robots, name: str) -> None:
    # What moves: every module's carriage/shaft, every connector after the first, every
    # module's fixed part but the first's, and the effector. The base side stays put.
    robot = robots[name]
    moving = sum(m.type.moving_part.mass for m in robot.modules)
    moving += sum(c.type.inertial.mass for c in robot.connectors[1:])
    moving += sum(m.type.fixed_part.mass for m in robot.modules[1:])
    moving += robot.effector_type.inertial.mass
    carried = sum(link.mass for link in robot.links) + robot.tool_link.mass
    assert carried == pytest.approx(moving, rel=1e-12)


def test_dynamics_give_the_same_answers_from_several_threads(robots, configurations) -> None:
    import threading

    robot = robots["arm_6dof"]
    qs = configurations(robot, 50, seed=9)
    expected = [robot.mass_matrix(q) for q in qs]
    failures: list[int] = []

    def work() -> None:
        for _ in range(20):
            for index, q in enumerate(qs):
                if not np.allclose(robot.mass_matrix(q), expected[index], atol=1e-12):
                    failures.append(index)

    threads = [threading.Thread(target=work) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=60)
    assert failures == []
