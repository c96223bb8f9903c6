"""The robot as rigid links: compose each part's fixed frames and lump the masses each joint moves.

This is the local product of exponentials (Chen & Yang): the pose of joint i's frame in the
moving frame of joint i-1 is the product of the fixed transforms met on the way (previous
module's output port, the connector in its orientation, this module's joint frame); each
joint adds its own motion about (R) or along (P) its frame's z axis. Everything a URDF or
MJCF writer and pinocchio need comes out of here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modbot.model.catalogue import Inertial
from modbot.model.chain import Chain
from modbot.model.transforms import Matrix, inverse


@dataclass(frozen=True)
class LinkSpec:
    """Everything moved by one joint, up to the next joint, in that joint's moving frame."""

    name: str
    module_id: str
    joint: str
    parent_to_joint: Matrix
    axis: Matrix
    limits: tuple[float, float]
    mass: float
    com: Matrix
    inertia: Matrix


@dataclass(frozen=True)
class ToolSpec:
    """The effector (payload-free): its TCP in the last joint's moving frame, its inertia in
    the TCP frame."""

    name: str
    effector_type: str
    parent_to_tool: Matrix
    mass: float
    com: Matrix
    inertia: Matrix


@dataclass(frozen=True)
class _Body:
    mass: float
    com: Matrix
    inertia: Matrix  # about com


def _place(part: Inertial, frame: Matrix) -> _Body:
    rotation = frame[:3, :3]
    return _Body(
        mass=part.mass,
        com=rotation @ np.asarray(part.com) + frame[:3, 3],
        inertia=rotation @ part.inertia_matrix() @ rotation.T,
    )


def _lump(bodies: list[_Body]) -> _Body:
    """One rigid body from several (parallel-axis theorem)."""
    mass = sum(b.mass for b in bodies)
    com = sum((b.mass * b.com for b in bodies), np.zeros(3)) / mass
    inertia = np.zeros((3, 3))
    for body in bodies:
        offset = body.com - com
        shift = offset @ offset * np.eye(3) - np.outer(offset, offset)
        inertia += body.inertia + body.mass * shift
    return _Body(mass=mass, com=com, inertia=inertia)


def build_links(chain: Chain) -> tuple[tuple[LinkSpec, ...], ToolSpec]:
    links = []
    count = len(chain.modules)
    first = chain.connectors[0]
    # The current module's input port, in the previous joint's moving frame (base frame first).
    incoming = chain.base.mount.matrix() @ first.type.transform(first.orientation)
    for index, module in enumerate(chain.modules):
        kind = module.type
        parent_to_joint = incoming @ kind.joint_frame.matrix()
        connector = chain.connectors[index + 1]
        output = kind.output_frame.matrix()
        after_connector = output @ connector.type.transform(connector.orientation)
        parts = [
            _place(kind.moving_part, np.eye(4)),
            _place(connector.type.inertial, output @ connector.type.turn(connector.orientation)),
        ]
        if index + 1 < count:
            parts.append(_place(chain.modules[index + 1].type.fixed_part, after_connector))
        body = _lump(parts)
        links.append(
            LinkSpec(
                name=f"link{index + 1}_{module.id}",
                module_id=module.id,
                joint=kind.joint,
                parent_to_joint=parent_to_joint,
                axis=np.array([0.0, 0.0, 1.0]),
                limits=(float(kind.range[0]), float(kind.range[1])),
                mass=body.mass,
                com=body.com,
                inertia=body.inertia,
            )
        )
        incoming = after_connector
    tcp = chain.effector.tcp.matrix()
    parent_to_tool = incoming @ tcp
    # The effector's own inertia is given in its mounting frame; express it in the TCP frame.
    effector = _place(chain.effector.inertial, inverse(tcp))
    tool = ToolSpec(
        name=f"tool_{chain.effector.name}",
        effector_type=chain.effector.name,
        parent_to_tool=parent_to_tool,
        mass=effector.mass,
        com=effector.com,
        inertia=effector.inertia,
    )
    return tuple(links), tool

