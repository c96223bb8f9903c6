"""The thesis's Cartesian case study (Fig. 3.2, Tables 4.2, 4.3, eq. 4.1–4.4) comes out exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

import modbot
from modbot.model.dh import dh_matrix


def test_recognised_as_cartesian_with_the_seeds_dh_table(cartesian: modbot.Robot) -> None:
    assert cartesian.geometry == "cartesian"
    assert cartesian.joint_types == ("P", "P", "P")
    assert [m.id for m in cartesian.modules] == ["z", "x", "y"]
    for row in cartesian.dh:
        assert row.joint == "P"
        assert row.theta == pytest.approx(math.pi / 2, abs=1e-12)
        assert row.alpha == pytest.approx(math.pi / 2, abs=1e-12)
        assert row.a == pytest.approx(0.0, abs=1e-12)
        assert row.d == pytest.approx(0.0, abs=1e-12)  # no offset on the variable d_i
    np.testing.assert_allclose(cartesian.base_transform, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(cartesian.tool_transform, np.eye(4), atol=1e-12)


def test_each_link_matrix_is_eq_4_1(cartesian: modbot.Robot) -> None:
    # Eq. 4.1 written out by the thesis: [[0,0,1,0],[1,0,0,0],[0,1,0,d],[0,0,0,1]].
    d = 0.123
    expected = np.array([[0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, d], [0, 0, 0, 1]], dtype=float)
    for row in cartesian.dh:
        np.testing.assert_allclose(row.matrix(d), expected, atol=1e-12)
        np.testing.assert_allclose(
            dh_matrix(row.theta, d, row.a, row.alpha), expected, atol=1e-12
        )


def test_forward_kinematics_is_eq_4_4(cartesian: modbot.Robot, configurations) -> None:
    for d1, d2, d3 in configurations(cartesian, 20):
        expected = np.array(
            [[1, 0, 0, d2], [0, 1, 0, d3], [0, 0, 1, d1], [0, 0, 0, 1]], dtype=float
        )
        np.testing.assert_allclose(cartesian.fk([d1, d2, d3]), expected, atol=1e-12)


def test_joint_limits_are_table_4_3(cartesian: modbot.Robot) -> None:
    np.testing.assert_allclose(cartesian.joint_limits, [[0.0, 0.3]] * 3)
    np.testing.assert_allclose(cartesian.velocity_limits, [1.0] * 3)
    # 483 N at 6 bar (Table 3.1): the piston area of a 32 mm bore times the supply pressure.
    area = math.pi * 0.032**2 / 4
    np.testing.assert_allclose(cartesian.force_limits, [area * 6e5] * 3, rtol=1e-7)
    assert cartesian.force_limits[0] == pytest.approx(483, abs=0.5)


def test_table_5_1_points_against_the_workspace(cartesian: modbot.Robot) -> None:
    inside = [(0.12, 0.1, 0.0), (0.0942, 0.098, 0.0567), (0.1542, 0.1467, 0.193),
              (0.3, 0.1028, 0.2999)]
    for point in inside:
        assert cartesian.contains(point).inside, point
    p4 = cartesian.contains((0.32, 0.32, 0.32))
    assert not p4.inside
    assert [v.module_id for v in p4.violations] == ["z", "x", "y"]
    for violation in p4.violations:
        assert violation.limit == pytest.approx(0.3)
        assert violation.excess == pytest.approx(0.02)
    assert "joint 1 (module z)" in str(p4)
    with pytest.raises(modbot.UnreachableError, match=r"0\.0200 beyond") as caught:
        cartesian.ik([0.32, 0.32, 0.32])
    assert caught.value.distance == pytest.approx(math.sqrt(3) * 0.02)
