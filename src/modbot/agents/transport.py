"""The communication layer under a `Platform` (the thesis's two-layer rule).

Agents never touch a transport: they send ACL messages through their platform, which
delivers to local agents itself and hands the rest to its transport. A transport moves
messages to agents of other platforms, carries topic streams, and tells the platform when a
remote agent vanishes (presence). Two implementations: `InProcessTransport` (platforms of
one process, the embedded default) and `ZenohTransport` (other processes and hosts).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import TYPE_CHECKING

from modbot.agents.aid import AgentId
from modbot.agents.message import AclMessage, JSONValue
from modbot.agents.topics import TopicSubscription

if TYPE_CHECKING:
    from modbot.agents.platform import Platform

#: Called with the id of a remote agent that left (its process died or was cut off).
PresenceCallback = Callable[[AgentId], None]


class Transport(ABC):
    """What a platform needs to reach agents and topics beyond itself."""

    #: Whether this transport works on a simulated clock (single thread, no real I/O).
    supports_simulated_time: bool = False

    def __init__(self) -> None:
        self.platform: Platform | None = None
        self._presence_callbacks: list[PresenceCallback] = []

    @abstractmethod
    async def open(self, platform: Platform) -> None:
        """Connect on behalf of ``platform`` (called by `Platform.start`)."""

    @abstractmethod
    async def close(self) -> None:
        """Disconnect; agents of this platform become unreachable to others."""

    @abstractmethod
    def attach(self, agent: AgentId) -> None:
        """Make a newly started local agent reachable from other platforms."""

    @abstractmethod
    def detach(self, agent: AgentId) -> None:
        """Make a local agent unreachable (it was deleted)."""

    @abstractmethod
    def send(self, message: AclMessage, receiver: AgentId) -> bool:
        """Hand ``message`` on for remote ``receiver``; False if it is known not to exist.

        Never blocks; True means "sent", not "delivered" (a dead receiver is noticed by
        the protocol's timeout).
        """

    @abstractmethod
    def publish(self, topic: str, value: JSONValue) -> None:
        """Send one sample on ``topic`` to every subscriber, in every platform (no blocking)."""

    @abstractmethod
    def subscribe(self, pattern: str, *, maxsize: int = 256) -> TopicSubscription:
        """Receive samples of topics matching ``pattern`` in a bounded queue."""

    def watch_presence(self, callback: PresenceCallback) -> None:
        """Call ``callback(agent)`` when a remote agent disappears."""
        self._presence_callbacks.append(callback)

    def _agent_gone(self, agent: AgentId) -> None:
        for callback in list(self._presence_callbacks):
            callback(agent)

    def stats(self) -> dict[str, int]:
        """Counters (messages sent, received, rejected...), for the tap and the CLI."""
        return {}
