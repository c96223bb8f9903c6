"""The status view: the leader's picture of the robot as one `RobotStatus`.

What the dashboard, `modbot follow` and the ``status`` skill show: the robot's state and
model (geometry, DH rows, joint limits, workspace), every module the yellow pages announce
or that was lost (with its joint in the chain), and the current task. A pure function of
the leader's state, so the view can be built and checked without an agent.
"""

from __future__ import annotations

from typing import Any

from modbot.mechatronic.leader.membership import MemberTable
from modbot.mechatronic.telemetry import DHEntry, ModuleEntry, RobotState, RobotStatus, TaskStatus
from modbot.model import Robot


def module_entries(table: MemberTable, chain: tuple[str, ...]) -> list[ModuleEntry]:
    """One entry per announced or lost module, by id: lost, active (in ``chain``) or connected."""
    entries = []
    for module_id in sorted(set(table.members) | set(table.lost)):
        member = table.members.get(module_id)
        state = (
            "lost" if module_id in table.lost
            else "active" if module_id in chain
            else "connected"
        )
        entries.append(
            ModuleEntry(
                id=module_id,
                type=member.type if member else "",
                joint=chain.index(module_id) if module_id in chain else None,
                state=state,
                host=member.host if member else "",
                agents=[
                    a.name for a in (member.resource, member.control) if a is not None
                ] if member else [],
            )
        )
    return entries


def robot_status(
    *,
    robot_name: str,
    state: RobotState,
    message: str,
    robot: Robot | None,
    chain: tuple[str, ...],
    table: MemberTable,
    workspace: dict[str, Any] | None,
    task: TaskStatus | None,
    configuration_ms: float | None,
    time: float,
) -> RobotStatus:
    """The status of robot ``robot_name``; ``chain`` counts only while ``robot`` is set."""
    active = chain if robot is not None else ()
    return RobotStatus(
        robot=robot_name,
        state=state,
        geometry=robot.geometry if robot else None,
        joint_types="".join(robot.joint_types) if robot else None,
        dh=[
            DHEntry(theta=row.theta, d=row.d, a=row.a, alpha=row.alpha, joint=row.joint)
            for row in (robot.dh if robot else ())
        ],
        joint_limits=[(float(lo), float(hi)) for lo, hi in robot.joint_limits] if robot else [],
        modules=module_entries(table, active),
        workspace=workspace,
        task=task,
        configuration_ms=configuration_ms,
        message=message,
        time=time,
    )
