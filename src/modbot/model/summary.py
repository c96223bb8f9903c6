"""A recognised robot described as plain data, for `modbot inspect`, the demo and the UI.

Everything here is JSON-ready (lists, floats, strings); angles of the DH table are given in
degrees as well as radians because people read them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product
from typing import Any

import numpy as np

from modbot.model.ik import restart_table
from modbot.model.robot import Robot
from modbot.model.transforms import Matrix

_SAMPLES = 4096


@dataclass(frozen=True)
class WorkspaceBounds:
    """Axis-aligned box around the reachable tool points, and the largest distance from the
    base origin, estimated from the joint-range corners plus a fixed low-discrepancy sample
    (exact for Cartesian robots)."""

    lower: Matrix
    upper: Matrix
    max_reach: float
    exact: bool


def workspace_bounds(robot: Robot, samples: int = _SAMPLES) -> WorkspaceBounds:
    low, high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    corners = np.array(list(product(*zip(low, high, strict=True))))
    configurations = corners if robot.geometry == "cartesian" else np.vstack(
        [corners, restart_table(low, high, samples)]
    )
    points = np.array([robot.fk(q)[:3, 3] for q in configurations])
    return WorkspaceBounds(
        lower=points.min(axis=0),
        upper=points.max(axis=0),
        max_reach=float(np.linalg.norm(points, axis=1).max()),
        exact=robot.geometry == "cartesian",
    )


def _matrix(transform: Matrix) -> list[list[float]]:
    return [[round(float(v), 12) + 0.0 for v in row] for row in transform]


def describe(robot: Robot) -> dict[str, Any]:
    """The chain, DH table, geometry, limits and workspace of a robot."""
    chain: list[dict[str, Any]] = [{"part": "base", "type": robot.base_type.name,
                                    "mounting": robot.base_type.mounting}]
    for index, connector in enumerate(robot.connectors):
        chain.append({"part": "connector", "type": connector.type.name,
                      "kind": connector.type.kind, "orientation": connector.orientation})
        if index < robot.n:
            module = robot.modules[index]
            chain.append({"part": "module", "id": module.id, "type": module.type.name,
                          "joint": module.joint})
    chain.append({"part": "effector", "type": robot.effector_type.name})
    bounds = workspace_bounds(robot)
    return {
        "name": robot.name,
        "geometry": robot.geometry,
        "joint_types": "".join(robot.joint_types),
        "chain": chain,
        "dh": [
            {
                "link": index + 1,
                "module": robot.modules[index].id,
                "joint": row.joint,
                "variable": "theta" if row.joint == "R" else "d",
                "theta_deg": round(math.degrees(row.theta), 9) + 0.0,
                "d": round(row.d, 12) + 0.0,
                "a": round(row.a, 12) + 0.0,
                "alpha_deg": round(math.degrees(row.alpha), 9) + 0.0,
                "theta": row.theta,
                "alpha": row.alpha,
            }
            for index, row in enumerate(robot.dh)
        ],
        "base_transform": _matrix(robot.base_transform),
        "tool_transform": _matrix(robot.tool_transform),
        "joints": [
            {
                "index": index + 1,
                "module": module.id,
                "joint": module.joint,
                "unit": "m" if module.joint == "P" else "rad",
                "limits": [float(v) for v in robot.joint_limits[index]],
                "velocity_limit": float(robot.velocity_limits[index]),
                "force_limit": float(robot.force_limits[index]),
                "moving_mass": float(robot.links[index].mass),
            }
            for index, module in enumerate(robot.modules)
        ],
        "gravity": [float(v) for v in robot.gravity_vector],
        "workspace": {
            "lower": [float(v) for v in bounds.lower],
            "upper": [float(v) for v in bounds.upper],
            "max_reach": bounds.max_reach,
            "exact": bounds.exact,
        },
    }
