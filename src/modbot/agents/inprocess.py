"""The in-process transport: several platforms in one process, one event loop, no copying.

Messages are handed over as objects (content was checked to be JSON at send time, so the
same code works over Zenoh). `InProcessNetwork.isolate` cuts a platform off without telling
anyone — the in-process stand-in for a pulled cable, used to test lease expiry.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from modbot.agents.aid import AgentId
from modbot.agents.errors import PlatformError
from modbot.agents.message import AclMessage, JSONValue
from modbot.agents.topics import TopicSubscription, TopicTable, check_topic
from modbot.agents.transport import Transport

if TYPE_CHECKING:
    from modbot.agents.platform import Platform


class InProcessNetwork:
    """The shared medium of in-process platforms: who hosts which agent, and topics."""

    def __init__(self) -> None:
        self.hosts: dict[str, InProcessTransport] = {}
        self.topics = TopicTable()
        self.isolated: set[InProcessTransport] = set()
        self.members: list[InProcessTransport] = []

    def isolate(self, platform: Platform) -> None:
        """Cut ``platform`` off: its messages and others' to it are lost, silently."""
        if isinstance(platform.transport, InProcessTransport):
            self.isolated.add(platform.transport)

    def reconnect(self, platform: Platform) -> None:
        """Undo `isolate`."""
        if isinstance(platform.transport, InProcessTransport):
            self.isolated.discard(platform.transport)


class InProcessTransport(Transport):
    """Connects platforms that share one `InProcessNetwork` (a fresh one when not given)."""

    supports_simulated_time = True

    def __init__(self, network: InProcessNetwork | None = None) -> None:
        super().__init__()
        self.network = network if network is not None else InProcessNetwork()
        self.sent = 0
        self.lost = 0

    async def open(self, platform: Platform) -> None:
        self.platform = platform
        self.network.members.append(self)

    async def close(self) -> None:
        network = self.network
        for name, host in list(network.hosts.items()):
            if host is self:
                self.detach(AgentId(name))
        if self in network.members:
            network.members.remove(self)

    def attach(self, agent: AgentId) -> None:
        host = self.network.hosts.get(agent.name)
        if host is not None and host is not self:
            raise PlatformError(
                f"agent {agent}: the name is already used on platform "
                f"{host.platform.name if host.platform else '?'}"
            )
        self.network.hosts[agent.name] = self

    def detach(self, agent: AgentId) -> None:
        network = self.network
        if network.hosts.get(agent.name) is self:
            del network.hosts[agent.name]
            if self not in network.isolated:
                for member in list(network.members):
                    if member is not self and member not in network.isolated:
                        member._agent_gone(agent)

    def send(self, message: AclMessage, receiver: AgentId) -> bool:
        network = self.network
        host = network.hosts.get(receiver.name)
        if host is None:
            return False
        self.sent += 1
        if self in network.isolated or host in network.isolated:
            self.lost += 1
            return True
        target = host.platform
        assert target is not None
        target.clock.loop.call_soon(target.deliver, message, receiver)
        return True

    def publish(self, topic: str, value: JSONValue) -> None:
        if self in self.network.isolated:
            return
        self.network.topics.dispatch(topic, value)

    def subscribe(self, pattern: str, *, maxsize: int = 256) -> TopicSubscription:
        check_topic(pattern, pattern=True)
        subscription = TopicSubscription(pattern, maxsize, self.network.topics.remove)
        self.network.topics.add(subscription)
        return subscription

    def stats(self) -> dict[str, int]:
        return {"sent": self.sent, "lost": self.lost}
