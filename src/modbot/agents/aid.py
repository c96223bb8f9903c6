"""Agent identifiers: the one address an agent has, on every transport."""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass

from modbot.agents.errors import InvalidAgentId

# Letters, digits and ``._-`` with at most one ``@`` splitting the local name from the host
# or platform part (as JADE's ``local@platform``). These characters are also legal inside a
# single Zenoh key-expression chunk, so a name maps to a key with no escaping.
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*(@[A-Za-z0-9_][A-Za-z0-9_.\-]*)?")
_MAX_LENGTH = 200


@dataclass(frozen=True, slots=True, order=True)
class AgentId:
    """The unique name of an agent on a platform network, e.g. ``m1.resource@robot1``.

    Several platforms (OS processes) sharing one Zenoh network share one name space, so two
    agents must never use the same name; the part after ``@`` conventionally names the host
    or robot the agent belongs to.
    """

    name: str

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or len(self.name) > _MAX_LENGTH:
            raise InvalidAgentId(
                f"agent name {self.name!r}: expected a string of at most {_MAX_LENGTH} chars"
            )
        if not _NAME.fullmatch(self.name):
            raise InvalidAgentId(
                f"agent name {self.name!r}: expected letters, digits and '._-' with at most "
                "one '@' (e.g. 'm1.resource@robot1'), not starting with '.', '-' or '@'"
            )

    @property
    def local(self) -> str:
        """The part before ``@`` (the whole name when there is none)."""
        return self.name.partition("@")[0]

    @property
    def host(self) -> str:
        """The part after ``@``, or "" when the name has none."""
        return self.name.partition("@")[2]

    def __str__(self) -> str:
        return self.name


def as_agent_id(value: AgentId | str) -> AgentId:
    """Accept an `AgentId` or its name, so callers can write plain strings."""
    if isinstance(value, AgentId):
        return value
    return _agent_id_of(value) if type(value) is str else AgentId(value)


@functools.lru_cache(maxsize=4096)
def _agent_id_of(name: str) -> AgentId:
    """Ids of the names used lately: each is validated once, not on every call."""
    return AgentId(name)
