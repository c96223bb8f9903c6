"""Flipping one orientation pin changes the recognised robot the way the physics says."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

import modbot
from modbot.model import Assembly
from modbot.model.examples import example_path
from modbot.model.transforms import homogeneous, rot_x, rot_y, rot_z


def flipped(example: str, connection: int, orientation: int = 1) -> modbot.Robot:
    document = tomllib.loads(example_path(example).read_text())
    document["connections"][connection]["orientation"] = orientation
    return modbot.recognise_structure(Assembly.model_validate(document), modbot.load_catalogue())


def test_turning_the_base_connector_turns_the_whole_cartesian_robot(configurations) -> None:
    # aux-1-base orientation 1 is a quarter turn about the base's z axis: the robot keeps its
    # shape (still Cartesian) but joint 2 now moves along +y and joint 3 along -x.
    robot = flipped("cartesian_3dof", 0)
    assert robot.geometry == "cartesian"
    for d1, d2, d3 in configurations(robot, 10):
        expected = homogeneous(rot_z(math.pi / 2), (-d3, d2, d1))
        np.testing.assert_allclose(robot.fk([d1, d2, d3]), expected, atol=1e-12)


def test_turning_the_first_link_plate_makes_joint_3_parallel_to_joint_1(configurations) -> None:
    # The z → x plate sits on z's carriage, whose face normal is the base x axis. A quarter
    # turn about it leaves joint 2 moving along x but carries joint 3 from +y to +z, parallel
    # to joint 1: no longer a Cartesian robot, and the tool is turned by 90° about x.
    robot = flipped("cartesian_3dof", 1)
    assert robot.geometry == "generic"
    for d1, d2, d3 in configurations(robot, 10):
        expected = homogeneous(rot_x(math.pi / 2), (d2, 0.0, d1 + d3))
        np.testing.assert_allclose(robot.fk([d1, d2, d3]), expected, atol=1e-12)
    assert robot.dh != modbot.load(example_path("cartesian_3dof")).dh


def test_turning_the_second_link_plate_turns_only_the_last_carriage(configurations) -> None:
    # The x → y plate's normal is joint 3's own axis (base y): a quarter turn about it leaves
    # every axis where it was (still Cartesian, same positions) and turns the tool by 90°
    # about y.
    robot = flipped("cartesian_3dof", 2)
    assert robot.geometry == "cartesian"
    for d1, d2, d3 in configurations(robot, 10):
        expected = homogeneous(rot_y(math.pi / 2), (d2, d3, d1))
        np.testing.assert_allclose(robot.fk([d1, d2, d3]), expected, atol=1e-12)


def test_turning_the_scara_upper_arm_is_half_a_turn_of_the_shoulder(robots, configurations) -> None:
    # aux-2-arm-250 in orientation 1 points the other way on the shoulder's flange, which is
    # the same as the shoulder turned by π: fk_flipped(q) = fk(q + (π, 0, 0)).
    original = robots["scara_3dof"]
    robot = flipped("scara_3dof", 1)
    assert robot.geometry == "scara"
    half_turn = np.array([math.pi, 0.0, 0.0])
    for q in configurations(robot, 10):
        np.testing.assert_allclose(robot.fk(q), original.fk(q + half_turn), atol=1e-12)
    assert robot.dh[0].theta == pytest.approx(original.dh[0].theta + math.pi)
