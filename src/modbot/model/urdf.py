"""URDF export of a recognised robot, loadable by pinocchio and Robotics Toolbox.

One link per joint (named after its module) carrying the lumped inertia of everything that
joint moves, a fixed ``tool`` link for the effector at the tool centre point, and a
``base_link`` for the base frame. Joint axes are each joint frame's z axis.
"""

from __future__ import annotations

from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

from modbot.model.transforms import Matrix, matrix_rpy

if TYPE_CHECKING:
    from modbot.model.robot import Robot

#: The URDF's root link (the base frame) and the tool centre point's link.
BASE_LINK = "base_link"
TOOL_LINK = "tool"


def joint_name(index: int, module_id: str) -> str:
    """The URDF name of the joint at 0-based ``index``, driven by module ``module_id``.

    Tools that pair joint states with the URDF (RViz, Foxglove) match on this name, so the
    recordings and the ROS bridge take it from here too.
    """
    return f"joint{index + 1}_{module_id}"


def _origin(transform: Matrix) -> str:
    x, y, z = (float(v) for v in transform[:3, 3])
    roll, pitch, yaw = matrix_rpy(transform[:3, :3])
    return f'<origin xyz="{x:.17g} {y:.17g} {z:.17g}" rpy="{roll:.17g} {pitch:.17g} {yaw:.17g}"/>'


def _inertial(mass: float, com: Matrix, inertia: Matrix) -> str:
    i = inertia
    return (
        "<inertial>"
        f'<origin xyz="{com[0]:.17g} {com[1]:.17g} {com[2]:.17g}" rpy="0 0 0"/>'
        f'<mass value="{mass:.17g}"/>'
        f'<inertia ixx="{i[0, 0]:.17g}" ixy="{i[0, 1]:.17g}" ixz="{i[0, 2]:.17g}" '
        f'iyy="{i[1, 1]:.17g}" iyz="{i[1, 2]:.17g}" izz="{i[2, 2]:.17g}"/>'
        "</inertial>"
    )


def robot_to_urdf(robot: Robot) -> str:
    lines = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr(robot.name)}>",
        f"  <link name={quoteattr(BASE_LINK)}/>",
    ]
    parent = BASE_LINK
    for index, link in enumerate(robot.links):
        kind = "prismatic" if link.joint == "P" else "revolute"
        low, high = link.limits
        lines += [
            f"  <link name={quoteattr(link.name)}>{_inertial(link.mass, link.com, link.inertia)}"
            "</link>",
            f"  <joint name={quoteattr(joint_name(index, link.module_id))} type={quoteattr(kind)}>",
            f"    <parent link={quoteattr(parent)}/><child link={quoteattr(link.name)}/>",
            f"    {_origin(link.parent_to_joint)}",
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{low:.17g}" upper="{high:.17g}" '
            f'effort="{robot.force_limits[index]:.17g}" '
            f'velocity="{robot.velocity_limits[index]:.17g}"/>',
            "  </joint>",
        ]
        parent = link.name
    tool = robot.tool_link
    lines += [
        f"  <link name={quoteattr(TOOL_LINK)}>"
        f"{_inertial(tool.mass, tool.com, tool.inertia)}</link>",
        '  <joint name="tool_joint" type="fixed">',
        f"    <parent link={quoteattr(parent)}/><child link={quoteattr(TOOL_LINK)}/>",
        f"    {_origin(tool.parent_to_tool)}",
        "  </joint>",
        "</robot>",
        "",
    ]
    return "\n".join(lines)
