"""How a distributed process joins the platform network, and how it is told to leave.

One process listens (the leader, or a Zenoh router), the others connect to it; every
endpoint is TCP and multicast scouting stays off (`modbot.agents.zenoh_transport`), so by
default nothing leaves 127.0.0.1. The platform key comes from ``--key`` or from
``MODBOT_PLATFORM_KEY``; every process of one robot needs the same key.

`wait_for_signal` lets a process serve until SIGINT or SIGTERM, so ``kill`` and
Ctrl-C both take the clean path (valves centred, agents deregistered, Zenoh closed).
"""

from __future__ import annotations

import asyncio
import contextlib
import signal
import socket
from collections.abc import Sequence
from dataclasses import dataclass

from modbot.agents import Platform
from modbot.agents.auth import PlatformKey
from modbot.agents.zenoh_transport import DEFAULT_PORT, ZenohTransport
from modbot.runtime.errors import RuntimeSetupError

#: Where the leader listens and the other processes connect, unless told otherwise.
DEFAULT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_PORT}"


@dataclass(frozen=True)
class NetworkOptions:
    """Endpoints and key of one process (``listen=()`` and ``connect=()`` are both allowed)."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    key: str | None = None

    def transport(self) -> ZenohTransport:
        """A Zenoh transport on these endpoints (an ephemeral loopback port when not listening).

        Peers that only connect still listen on an ephemeral loopback port so that the
        others can reach them directly once Zenoh's gossip has told them where it is.
        """
        for endpoint in (*self.listen, *self.connect):
            check_endpoint(endpoint)
        key = PlatformKey(self.key) if self.key else PlatformKey.from_env()
        listen = self.listen or ("tcp/127.0.0.1:0",)
        return ZenohTransport(key=key, listen=listen, connect=self.connect)


def publishes_from_any_thread(platform: Platform) -> bool:
    """Whether ``platform``'s transport may publish from a thread other than its event loop.

    Zenoh's publishers are thread-safe; the in-process transport hands samples straight to
    asyncio objects of the subscribers, which only their event loop may touch.
    """
    return isinstance(platform.transport, ZenohTransport)


def check_endpoint(endpoint: str) -> str:
    """Return ``endpoint`` if it reads ``tcp/<host>:<port>``, else raise naming it."""
    protocol, _, address = endpoint.partition("/")
    host, _, port = address.rpartition(":")
    if protocol not in ("tcp", "tls", "udp", "quic") or not host or not port.isdigit():
        raise RuntimeSetupError(
            f"endpoint {endpoint!r}: expected <protocol>/<host>:<port>, e.g. {DEFAULT_ENDPOINT}"
        )
    return endpoint


def options_for(
    *, listen: Sequence[str] | None, connect: Sequence[str] | None, key: str | None, listener: bool
) -> NetworkOptions:
    """The options of a CLI process: a ``listener`` (the leader) listens on the default
    endpoint unless told otherwise; the others connect to it."""
    listen_to = tuple(listen or ())
    connect_to = tuple(connect or ())
    if listener and not listen_to and not connect_to:
        listen_to = (DEFAULT_ENDPOINT,)
    if not listener and not listen_to and not connect_to:
        connect_to = (DEFAULT_ENDPOINT,)
    return NetworkOptions(listen_to, connect_to, key)


def free_local_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago (for tests and benchmarks)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


async def wait_for_signal() -> int:
    """Wait for SIGINT or SIGTERM; returns the signal number."""
    loop = asyncio.get_running_loop()
    received: asyncio.Future[int] = loop.create_future()
    handled = (signal.SIGINT, signal.SIGTERM)
    for number in handled:
        loop.add_signal_handler(number, _settle, received, number)
    try:
        return await received
    finally:
        for number in handled:
            with contextlib.suppress(ValueError, RuntimeError):
                loop.remove_signal_handler(number)


def _settle(future: asyncio.Future[int], number: int) -> None:
    if not future.done():
        future.set_result(number)
