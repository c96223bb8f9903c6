"""The names the robot's agents, topics and yellow-pages areas go by, in one place.

Every process of a distributed robot (a module, the leader, the world, the dashboard) must
agree on these strings without talking first, so they are derived here from the robot's
name and each module's id and nowhere else. Agent names follow `modbot.agents.AgentId`:
``local@part``; a module's agents carry the robot's name after the ``@`` so that 30 robots
whose modules are all called ``M1`` can share one platform network.
"""

from __future__ import annotations

import re

from modbot.mechatronic.errors import InvalidName

DEFAULT_ROBOT = "robot1"
DEFAULT_LINE = "line"
#: The yellow-pages agent of a site (one per platform network that hosts it).
YELLOW_PAGES = "yp"

#: Registration property that tells which of a module's agents an entry is.
ROLE_RESOURCE = "resource"
ROLE_CONTROL = "control"
ROLE_LEADER = "leader"

_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_\-]*")


def check_name(value: str, what: str) -> str:
    """Return ``value`` if it can be a chunk of an agent name and of a topic, else raise."""
    if not isinstance(value, str) or not _NAME.fullmatch(value):
        raise InvalidName(
            f"{what} {value!r}: expected letters, digits, '_' and '-' (not starting with '-'), "
            "e.g. 'robot1' or 'M1'"
        )
    return value


def robot_area(robot: str = DEFAULT_ROBOT, line: str = DEFAULT_LINE) -> str:
    """The robot's "modular robot" yellow-pages area, nested in its production line's."""
    return f"{check_name(line, 'line')}/{check_name(robot, 'robot')}"


def line_area(line: str = DEFAULT_LINE) -> str:
    """The "production line" area where robots publish their composite skills."""
    return check_name(line, "line")


def resource_agent_name(module_id: str, robot: str = DEFAULT_ROBOT) -> str:
    """``M1.resource@robot1``: the module's resource (motor) agent."""
    return f"{check_name(module_id, 'module id')}.resource@{check_name(robot, 'robot')}"


def control_agent_name(module_id: str, robot: str = DEFAULT_ROBOT) -> str:
    """``M1.control@robot1``: the control agent, running the module's loop."""
    return f"{check_name(module_id, 'module id')}.control@{check_name(robot, 'robot')}"


def leader_agent_name(robot: str = DEFAULT_ROBOT) -> str:
    """``robot1.leader``: the coalition leader, the robot as one agent."""
    return f"{check_name(robot, 'robot')}.leader"


def distribution_agent_name(host: str) -> str:
    """``da.<host>``: the distribution agent of one computer."""
    return f"da.{check_name(host, 'host')}"


def telemetry_topic(robot: str = DEFAULT_ROBOT, module_id: str = "*") -> str:
    """``telemetry/<robot>/<module_id>`` (``*`` for a pattern over all modules)."""
    module = module_id if module_id == "*" else check_name(module_id, "module id")
    return f"telemetry/{check_name(robot, 'robot')}/{module}"


def robot_status_topic(robot: str = DEFAULT_ROBOT) -> str:
    """``robot/<robot>/status``: RobotStatus JSON on every change."""
    return f"robot/{check_name(robot, 'robot')}/status"


def world_sensor_topic(robot: str, module_id: str) -> str:
    """``world/<robot>/<module_id>/sensors``: a world process's JointReading stream."""
    return f"world/{check_name(robot, 'robot')}/{check_name(module_id, 'module id')}/sensors"


def world_valve_topic(robot: str, module_id: str) -> str:
    """``world/<robot>/<module_id>/valve``: the volts a module commands from its world."""
    return f"world/{check_name(robot, 'robot')}/{check_name(module_id, 'module id')}/valve"


def world_presence_topic(robot: str = DEFAULT_ROBOT) -> str:
    """``world/<robot>/presence``: the world process's presence token."""
    return f"world/{check_name(robot, 'robot')}/presence"


def module_of(agent_name: str) -> str | None:
    """The module id in ``M1.resource@robot1`` / ``M1.control@robot1``, else None."""
    local = agent_name.partition("@")[0]
    stem, dot, role = local.rpartition(".")
    if dot and role in (ROLE_RESOURCE, ROLE_CONTROL) and _NAME.fullmatch(stem):
        return stem
    return None
