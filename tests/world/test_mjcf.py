"""The MJCF export: MuJoCo's view of a recognised robot equals the robot model's own.

MuJoCo (CRBA/RNE over the MJCF) and the model (compiled kinematics, pinocchio dynamics over
the link data) are independent implementations, so agreement is a real check of the export.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from modbot.errors import ModbotError
from modbot.model.mjcf import to_mjcf
from modbot.model.recognition import load

from .robots import EXAMPLES, example

ROBOTS = ["cartesian_3dof", "cylindrical_3dof", "scara_3dof", "arm_6dof"]


def _compiled(mjcf: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(mjcf)
    return model, mujoco.MjData(model)


def _rigid_body_terms(model: mujoco.MjModel, data: mujoco.MjData, q: np.ndarray) -> tuple:
    data.qpos[:] = q
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    return mass, data.qfrc_bias.copy()


@pytest.mark.parametrize("name", ROBOTS)
def test_mjcf_kinematics_and_dynamics_match_the_robot_model(name: str) -> None:
    robot = example(name)
    model, data = _compiled(to_mjcf(robot))
    assert model.nq == robot.n
    tcp = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(robot.joint_limits[:, 0], robot.joint_limits[:, 1])
        mass, bias = _rigid_body_terms(model, data, q)
        pose = robot.fk(q)
        np.testing.assert_allclose(data.site_xpos[tcp], pose[:3, 3], atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[tcp].reshape(3, 3), pose[:3, :3], atol=1e-12)
        np.testing.assert_allclose(mass, robot.mass_matrix(q), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(bias, robot.gravity(q), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_ranges_are_the_module_travel(name: str) -> None:
    robot = example(name)
    model, _ = _compiled(to_mjcf(robot))
    np.testing.assert_allclose(model.jnt_range, robot.joint_limits)
    assert list(model.jnt_type) == [
        mujoco.mjtJoint.mjJNT_SLIDE if kind == "P" else mujoco.mjtJoint.mjJNT_HINGE
        for kind in robot.joint_types
    ]


def test_payload_adds_its_weight_to_the_vertical_joint() -> None:
    robot = example("cartesian_3dof")  # joint 1 lifts everything along −gravity
    payload = 2.5
    q = robot.joint_limits.mean(axis=1)
    _, bare = _rigid_body_terms(*_compiled(to_mjcf(robot)), q)
    loaded_model, loaded_data = _compiled(to_mjcf(robot, payload_kg=payload))
    _, loaded = _rigid_body_terms(loaded_model, loaded_data, q)
    g = float(np.linalg.norm(robot.gravity_vector))
    assert loaded[0] - bare[0] == pytest.approx(payload * g, rel=1e-12)
    np.testing.assert_allclose(loaded[1:], bare[1:], atol=1e-12)


def _wall_mounted(tmp_path: Path) -> Path:
    text = (EXAMPLES / "cartesian_3dof.toml").read_text()
    assert 'type = "base-floor"' in text
    path = tmp_path / "cartesian_wall.toml"
    path.write_text(text.replace('type = "base-floor"', 'type = "base-wall"'))
    return path


def test_gravity_follows_the_base_mounting(tmp_path: Path) -> None:
    floor = example("cartesian_3dof")
    wall = load(_wall_mounted(tmp_path))
    for robot in (floor, wall):
        model, data = _compiled(to_mjcf(robot))
        np.testing.assert_allclose(model.opt.gravity, robot.gravity_vector)
        q = robot.joint_limits.mean(axis=1)
        _, bias = _rigid_body_terms(model, data, q)
        # Static joint forces are minus the weights projected on each prismatic axis:
        # b = −Σ_bodies m·Jᵀ·g; with every joint prismatic, J's columns are the joint axes.
        tcp_frames = robot.link_frames(q)
        axes = np.array([frame[:3, 2] for frame in tcp_frames[: robot.n]])
        moved = np.array([model.body_subtreemass[model.jnt_bodyid[j]] for j in range(robot.n)])
        np.testing.assert_allclose(bias, -moved * (axes @ robot.gravity_vector), atol=1e-9)
    # On the floor the first (vertical) joint carries the weight; on the wall it does not.
    assert abs(_rigid_body_terms(*_compiled(to_mjcf(floor)), q)[1][0]) > 10
    assert abs(_rigid_body_terms(*_compiled(to_mjcf(wall)), q)[1][0]) < 1e-9


def test_export_is_a_pure_function_of_the_robot() -> None:
    robot = example("scara_3dof")
    assert to_mjcf(robot, 1.0) == to_mjcf(robot, 1.0)
    assert to_mjcf(robot) != to_mjcf(robot, 1.0)


@pytest.mark.parametrize("payload", [-1.0, float("nan")])
def test_impossible_payload_is_refused(payload: float) -> None:
    with pytest.raises(ModbotError, match="payload_kg"):
        to_mjcf(example("cartesian_3dof"), payload)
