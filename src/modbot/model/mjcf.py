"""MJCF (MuJoCo's model format) of a recognised robot: the rigid body the world simulates.

Next to the URDF export, written from the same link data so the simulated body and the
controller's model describe one robot. Each joint becomes a body nested in its parent at
the joint's q = 0 pose, with a slide (P) or hinge (R) joint along its axis, its travel as
the joint range and its lumped inertia; the effector and an optional payload (a 20 mm
sphere of `payload_kg` at the tool centre point) hang from the last body; gravity follows
the base mounting. Geoms are for pictures only (no collisions): the world handles the
hard stops itself and self-collision of the chain is not modelled.
"""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from modbot.model.errors import AssemblyError
from modbot.model.robot import Robot

_PAYLOAD_RADIUS = 0.02
_LINK_RADIUS = 0.02
_JOINT_TYPE = {"P": "slide", "R": "hinge"}


def _numbers(values: Any) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _placement(transform: Any) -> str:
    """pos and xyaxes attributes of a 4x4 transform (xyaxes: the first two rotation columns)."""
    matrix = np.asarray(transform, dtype=float)
    rotation = matrix[:3, :3]
    return (
        f'pos="{_numbers(matrix[:3, 3])}" '
        f'xyaxes="{_numbers(rotation[:, 0])} {_numbers(rotation[:, 1])}"'
    )


def _inertial(mass: float, com: Any, inertia: Any) -> str:
    tensor = np.asarray(inertia, dtype=float)
    full = [tensor[0, 0], tensor[1, 1], tensor[2, 2], tensor[0, 1], tensor[0, 2], tensor[1, 2]]
    return (
        f'<inertial pos="{_numbers(com)}" mass="{float(mass):.17g}" '
        f'fullinertia="{_numbers(full)}"/>'
    )


def _segment(start: Any, end: Any) -> str:
    """A visual capsule between two points of a body (a sphere when they coincide)."""
    a = np.asarray(start, dtype=float)
    b = np.asarray(end, dtype=float)
    if np.linalg.norm(b - a) < 1e-6:
        return f'<geom type="sphere" size="{_LINK_RADIUS}" pos="{_numbers(a)}"/>'
    return f'<geom type="capsule" size="{_LINK_RADIUS}" fromto="{_numbers(a)} {_numbers(b)}"/>'


def to_mjcf(robot: Robot, payload_kg: float = 0.0, *, timestep_s: float = 1e-4) -> str:
    """The MJCF text of `robot` with a payload of `payload_kg` at its tool centre point.

    `timestep_s` is MuJoCo's own step (the pneumatic rate by default), used by anyone who
    steps the model with `mj_step`; the world only asks MuJoCo for the rigid-body terms.
    """
    if not np.isfinite(payload_kg) or payload_kg < 0:
        raise AssemblyError(f"payload_kg must be a finite mass ≥ 0 kg, got {payload_kg}")
    if not np.isfinite(timestep_s) or timestep_s <= 0:
        raise AssemblyError(f"timestep_s must be a positive time, got {timestep_s}")
    links = list(robot.links)
    tool = robot.tool_link
    lines = [
        f"<mujoco model={quoteattr('modbot')}>",
        '  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>',
        f'  <option timestep="{timestep_s:.17g}" gravity="{_numbers(robot.gravity_vector)}"/>',
        '  <default><geom contype="0" conaffinity="0" rgba="0.6 0.65 0.7 1"/></default>',
        "  <worldbody>",
    ]
    depth = 2
    for index, link in enumerate(links):
        indent = "  " * depth
        following = (
            links[index + 1].parent_to_joint if index + 1 < len(links) else tool.parent_to_tool
        )
        joint_type = _JOINT_TYPE.get(link.joint)
        if joint_type is None:
            raise AssemblyError(f"link {link.name}: joint type {link.joint!r}, expected P or R")
        low, high = link.limits
        lines += [
            f"{indent}<body name={quoteattr(link.name)} {_placement(link.parent_to_joint)}>",
            f'{indent}  <joint name={quoteattr(f"joint{index + 1}")} type="{joint_type}" '
            f'axis="{_numbers(link.axis)}" range="{low:.17g} {high:.17g}"/>',
            f"{indent}  {_inertial(link.mass, link.com, link.inertia)}",
            f"{indent}  {_segment(np.zeros(3), np.asarray(following)[:3, 3])}",
        ]
        depth += 1
    indent = "  " * depth
    lines.append(f"{indent}<body name={quoteattr(tool.name)} {_placement(tool.parent_to_tool)}>")
    if tool.mass > 0:
        lines.append(f"{indent}  {_inertial(tool.mass, tool.com, tool.inertia)}")
    lines.append(f'{indent}  <site name="tcp" size="0.005"/>')
    if payload_kg > 0:
        sphere = 0.4 * payload_kg * _PAYLOAD_RADIUS**2
        lines += [
            f'{indent}  <body name="payload">',
            f'{indent}    <inertial pos="0 0 0" mass="{payload_kg:.17g}" '
            f'diaginertia="{_numbers([sphere, sphere, sphere])}"/>',
            f'{indent}    <geom type="sphere" size="{_PAYLOAD_RADIUS}" rgba="0.8 0.4 0.2 1"/>',
            f"{indent}  </body>",
        ]
    lines.append(f"{indent}</body>")
    for level in range(depth - 1, 1, -1):
        lines.append("  " * level + "</body>")
    lines += ["  </worldbody>", "</mujoco>", ""]
    return "\n".join(lines)
