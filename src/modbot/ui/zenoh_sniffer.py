"""The sequence view over Zenoh: every agent's ACL messages, not only the dashboard's own.

In one process the platform's `MessageTap` sees every message. Attached over Zenoh, the
dashboard's platform sees only the messages it sends and receives, so — like JADE's
sniffer — the dashboard also listens to every agent's inbox key (``<ns>/acl/**``) on the
transport's session. Only samples the transport itself would accept are shown (its own
`ZenohTransport.open_sample`: size, then tag or decryption, then freshness, with a replay
memory of the sniffer's own); the rest are counted and dropped.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import zenoh

from modbot.agents.message import AclMessage
from modbot.agents.wire import MalformedMessage, decode_message
from modbot.agents.zenoh_transport import ZenohTransport
from modbot.ui.agent import DashboardAgent


class ZenohSniffer:
    """Feeds ``agent``'s sequence view with the ACL traffic on ``transport``'s network."""

    def __init__(self, transport: ZenohTransport, agent: DashboardAgent) -> None:
        self.transport = transport
        self.agent = agent
        self.seen = 0
        self.rejected = 0
        self._subscriber: Any = None
        self._loop: asyncio.AbstractEventLoop | None = None

    def start(self) -> None:
        """Subscribe to every agent's inbox (call on the platform's loop, after it started)."""
        session = self.transport.session
        if session is None:
            raise RuntimeError("the Zenoh transport is not open")
        self._loop = asyncio.get_running_loop()
        prefix = f"{self.transport.namespace}/acl/"
        opener = self.transport.new_opener()

        def on_sample(sample: zenoh.Sample) -> None:
            payload = self.transport.open_sample(opener, sample)
            if payload is None:
                self.rejected += 1
                return
            try:
                message = decode_message(payload)
            except MalformedMessage:
                self.rejected += 1
                return
            loop = self._loop
            if loop is not None and not loop.is_closed():
                with contextlib.suppress(RuntimeError):
                    loop.call_soon_threadsafe(self._show, message)

        self._subscriber = session.declare_subscriber(prefix + "**", on_sample)

    def _show(self, message: AclMessage) -> None:
        self.seen += 1
        self.agent.observe_message(self.agent.clock.now(), message)

    def stop(self) -> None:
        if self._subscriber is not None and self.transport.session is not None:
            self._subscriber.undeclare()
        self._subscriber = None
