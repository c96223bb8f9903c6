"""The leader's membership table: which modules' agents the yellow pages announce now.

A module belongs to the robot once both its agents are registered — the resource agent
(with the module's port report, type and host) and the control agent (with its zero
position). The table folds the yellow pages' join/leave notices into that picture and
remembers which modules of the robot's chain were lost, and why, so that a task can name
them and the robot re-configures without them. It is plain data: no agent, no I/O.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from modbot.agents import AgentId
from modbot.agents.message import JSONValue
from modbot.errors import ModbotError
from modbot.mechatronic import names
from modbot.mechatronic.resource import PROPERTY_REPORT
from modbot.model import ModuleReport

_log = logging.getLogger(__name__)


@dataclass
class Member:
    """What the yellow pages say about one module's agents."""

    module_id: str
    resource: AgentId | None = None
    control: AgentId | None = None
    report: ModuleReport | None = None
    host: str = ""
    type: str = ""
    zero_position: float | None = None

    @property
    def complete(self) -> bool:
        """Both agents are registered and the resource agent's port report is valid."""
        return self.resource is not None and self.control is not None and self.report is not None


@dataclass
class MemberTable:
    """The modules announced in the robot's area, and the lost ones of its chain.

    ``owner`` names the table's leader in log lines. ``lost`` maps a module id to why it is
    lost ("left", "expired", "silent"...); a module stays lost until both its agents are
    registered again (or, for "silent", until its telemetry resumes).
    """

    owner: str = "leader"
    members: dict[str, Member] = field(default_factory=dict)
    lost: dict[str, str] = field(default_factory=dict)

    def apply(self, notice: JSONValue, chain: tuple[str, ...]) -> bool:
        """Fold one membership notice into the table; True if it mattered.

        ``chain`` is the robot's current (or last) chain: a module of it that leaves is lost.
        """
        if not isinstance(notice, dict) or not isinstance(notice.get("registration"), dict):
            return False
        registration = notice["registration"]
        properties = registration.get("properties", {})
        role = properties.get("role")
        module_id = properties.get("module_id")
        if role not in (names.ROLE_RESOURCE, names.ROLE_CONTROL) or not isinstance(module_id, str):
            return False
        agent = AgentId(str(registration["agent"]))
        event = notice.get("event")
        member = self.members.setdefault(module_id, Member(module_id))
        if event == "leave":
            if role == names.ROLE_RESOURCE:
                member.resource, member.report = None, None
            else:
                member.control = None
            reason = str(notice.get("reason", "left"))
            if module_id in chain:
                self.lost[module_id] = reason
            if member.resource is None and member.control is None:
                del self.members[module_id]
            return True
        if role == names.ROLE_RESOURCE:
            member.resource = agent
            member.host = str(properties.get("host", ""))
            member.type = str(properties.get("type", ""))
            try:
                member.report = ModuleReport.model_validate(properties.get(PROPERTY_REPORT))
            except (ValueError, ModbotError) as error:
                # The model names what is wrong (`AssemblyError`); the module stays
                # incomplete rather than ending the leader's membership behaviour.
                _log.warning("%s: module %s sent a bad report: %s", self.owner, module_id, error)
                member.report = None
        else:
            member.control = agent
            zero = properties.get("zero_position")
            member.zero_position = float(zero) if isinstance(zero, int | float) else None
        if member.resource is not None and member.control is not None:
            self.lost.pop(module_id, None)
        return True

    def complete_reports(self) -> tuple[ModuleReport, ...]:
        """The port reports of every complete, not-lost module, ordered by module id."""
        reports = [
            m.report for m in self.members.values()
            if m.complete and m.report is not None and m.module_id not in self.lost
        ]
        return tuple(sorted(reports, key=lambda r: r.id))

    def control_agent(self, module_id: str) -> AgentId | None:
        """The control agent registered for ``module_id``, if any."""
        member = self.members.get(module_id)
        return member.control if member is not None else None

    def zero_positions(self, chain: tuple[str, ...]) -> list[float]:
        """Each chain module's announced zero position (0 where none was announced)."""
        zeros = []
        for module_id in chain:
            zero = self.members[module_id].zero_position
            zeros.append(0.0 if zero is None else zero)
        return zeros

    def lost_message(self) -> str:
        """One line naming every lost module and why ("" when none is)."""
        return ", ".join(f"module {m!r} lost ({why})" for m, why in sorted(self.lost.items()))
