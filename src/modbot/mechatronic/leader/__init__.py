"""The coalition leader, in four parts that can each be read and tested alone.

- `membership` — the member table: which modules' agents the yellow pages announce, and
  which modules of the chain were lost, and why;
- `configuration` — self-configuration: port reports → robot → module settings, workspace
  and the skills the robot offers;
- `status` — the status view: the leader's state as one `RobotStatus`;
- `execution` — task execution: a plan run on the modules under supervision (hold, abort,
  results).

`agent` holds `CoalitionLeader`, the agent that ties them together.
"""

from __future__ import annotations

from modbot.mechatronic.leader.agent import TASK_ACTIONS, CoalitionLeader
from modbot.mechatronic.leader.configuration import WORKSPACE_SAMPLES
from modbot.mechatronic.leader.execution import (
    MOVE_MIN_S,
    MOVE_SPEED_FRACTION,
    LostModule,
    TaskExecution,
)
from modbot.mechatronic.leader.membership import Member, MemberTable

__all__ = [
    "MOVE_MIN_S",
    "MOVE_SPEED_FRACTION",
    "TASK_ACTIONS",
    "WORKSPACE_SAMPLES",
    "CoalitionLeader",
    "LostModule",
    "Member",
    "MemberTable",
    "TaskExecution",
]
