"""The Zenoh transport: platforms in other processes and on other hosts.

Key expressions under a namespace (default ``modbot``):

* ``<ns>/acl/<agent>`` — ACL messages to one agent (one subscriber per local agent);
* ``<ns>/topic/<topic>`` — topic streams (telemetry);
* ``<ns>/alive/<agent>`` — a liveliness token per agent: presence, and fast leave
  notices when a process dies (its session's tokens vanish).

Every payload is sealed (`modbot.agents.envelope`): the Zenoh attachment carries the
sender's session, a per-message counter and a timestamp, bound to the key expression and
the payload by an HMAC-SHA256 tag made with the platform key — or, with ``encrypt=True``
(``MODBOT_ENCRYPT=1``), the payload itself is ChaCha20-Poly1305 ciphertext. A sample is
first measured: one larger than ``max_message_bytes`` is dropped and counted (``oversize``)
before it is copied, verified or parsed, so a flood of huge puts costs the receiver almost
nothing. Then samples without a valid tag are dropped and counted (``rejected``,
``topic_rejected``), and authentic ones already seen or outside the time window are
dropped and counted as replays (``replayed``, ``topic_replayed``; `modbot.agents.freshness`)
— all before they reach the event loop. So a process without the key can neither register
in the yellow pages nor make an agent act, nor replay what it captured: an ACL request or a
valve command is acted on once. A liveliness token vanishing only
counts as a leave once a liveliness query confirms no such token is left, so a rogue
cannot fake a leave by declaring and dropping a token of the same name.

Zenoh callbacks run on Zenoh's threads; they only check the tag, copy the bytes and hand
them to the event loop through a `LoopHandoff` — a slow agent never stalls Zenoh, and a
burst of messages costs one loop wake-up, not one each. A topic subscription with a
listener (`TopicSubscription.listen`) gets its samples on the callback thread instead,
without that hop.
(Running them directly on Zenoh's network thread, ``indirect=False``, saved no latency
here and cut pipelined throughput by a third: the network thread then queues for the GIL.)

Each agent's inbox key has two publishers. The first ACL message sent in an event-loop
iteration goes *express* (flushed at once: a lone request or reply pays no batching
delay); the others sent in the same iteration — a burst — are batched, so Zenoh packs them
into few TCP writes. All-express capped pipelined requests at about 7,000/s on 2 cores;
all-batched added ~25 µs to a lone message; this mix gets both (both publishers share one
priority queue, so order is kept — a test checks it).

Configuration is built in code (`zenoh_config`): peer or client mode, ``tcp/127.0.0.1``
endpoints, multicast scouting **off** unless ``scout=True`` (for LANs; Zenoh's stock
configuration scouts on every interface, which we never allow by default), and a 1 s
transport lease so a frozen peer is noticed within about a second.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import pydantic_core
import zenoh

from modbot.agents.aid import AgentId
from modbot.agents.auth import PlatformKey
from modbot.agents.envelope import Opener, Sealer
from modbot.agents.errors import InvalidAgentId, PlatformError
from modbot.agents.freshness import DEFAULT_WINDOW_S, ReplayGuard
from modbot.agents.handoff import LoopHandoff
from modbot.agents.message import AclMessage, JSONValue
from modbot.agents.topics import TopicSubscription, check_topic
from modbot.agents.transport import Transport
from modbot.agents.wire import MalformedMessage, decode_message, encode_message

if TYPE_CHECKING:
    from modbot.agents.platform import Platform

logger = logging.getLogger(__name__)

#: The default TCP port of a site's first peer or router.
DEFAULT_PORT = 7447
_MAX_PUBLISHERS = 1024
#: The largest payload a receiver accepts, bytes; larger ones are dropped unread. The
#: biggest legitimate messages are module trajectories of a key-point task at its limit
#: (`modbot.mechatronic.tasks.MAX_TASK_POINTS`), well under this.
DEFAULT_MAX_MESSAGE_BYTES = 4 * 1024 * 1024
#: Environment variable that switches payload encryption on ("1") in every process.
ENCRYPT_ENV_VAR = "MODBOT_ENCRYPT"


def encryption_from_env(variable: str = ENCRYPT_ENV_VAR) -> bool:
    """Whether ``variable`` asks for encryption ("1"/"true"/"yes"; unset or "0" is off)."""
    value = os.environ.get(variable, "").strip().lower()
    if value in ("", "0", "false", "no", "off"):
        return False
    if value in ("1", "true", "yes", "on"):
        return True
    raise PlatformError(f"{variable}={value!r}: expected 1 (encrypt) or 0 (sign only)")


def zenoh_config(
    *,
    mode: str = "peer",
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    scout: bool = False,
    lease_ms: int = 1000,
) -> zenoh.Config:
    """A Zenoh configuration with safe defaults (loopback endpoints, no multicast).

    ``scout=True`` enables multicast scouting for plug-and-produce discovery on a LAN.
    """
    if mode not in ("peer", "client", "router"):
        raise PlatformError(f"zenoh mode {mode!r}: expected 'peer', 'client' or 'router'")
    if mode == "client" and not connect:
        raise PlatformError("zenoh client mode needs at least one connect endpoint")
    for endpoint in (*listen, *connect):
        if not isinstance(endpoint, str) or "/" not in endpoint:
            raise PlatformError(f"zenoh endpoint {endpoint!r}: expected e.g. tcp/127.0.0.1:7447")
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    config.insert_json5("scouting/multicast/enabled", json.dumps(scout))
    config.insert_json5("transport/link/tx/lease", json.dumps(lease_ms))
    return config


class ZenohTransport(Transport):
    """ACL messages, topics and presence over one Zenoh session.

    ``key`` defaults to `PlatformKey.from_env` (``MODBOT_PLATFORM_KEY``); without a key the
    transport refuses to open. ``listen`` defaults to an ephemeral loopback port;
    ``connect`` lists peers or routers to join. Pass ``config`` to use your own Zenoh
    configuration instead (you then own its safety; Zenoh's TLS/mTLS goes there).
    ``encrypt`` defaults to ``MODBOT_ENCRYPT``; every process of a platform must agree.
    ``freshness_window_s`` is how far a message's timestamp may be from this host's clock.
    """

    def __init__(
        self,
        *,
        key: PlatformKey | None = None,
        listen: Sequence[str] = ("tcp/127.0.0.1:0",),
        connect: Sequence[str] = (),
        mode: str = "peer",
        scout: bool = False,
        namespace: str = "modbot",
        config: zenoh.Config | None = None,
        encrypt: bool | None = None,
        max_message_bytes: int = DEFAULT_MAX_MESSAGE_BYTES,
        freshness_window_s: float = DEFAULT_WINDOW_S,
    ) -> None:
        super().__init__()
        check_topic(namespace)
        if not max_message_bytes > 0:
            raise PlatformError(f"max_message_bytes={max_message_bytes}: expected > 0")
        if not freshness_window_s > 0:
            raise PlatformError(f"freshness_window_s={freshness_window_s}: expected > 0")
        self.key = key if key is not None else PlatformKey.from_env()
        self.encrypt = encryption_from_env() if encrypt is None else bool(encrypt)
        self.max_message_bytes = int(max_message_bytes)
        self.freshness_window_s = float(freshness_window_s)
        self._sealer = Sealer(self.key, encrypt=self.encrypt)
        self._openers: dict[int, tuple[bool, Opener]] = {}  # id → (is an ACL inbox, opener)
        self._retired = {"rejected": 0, "replayed": 0, "topic_rejected": 0, "topic_replayed": 0}
        self.namespace = namespace
        self._config = (
            config
            if config is not None
            else zenoh_config(mode=mode, listen=listen, connect=connect, scout=scout)
        )
        self.session: zenoh.Session | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._handoff: LoopHandoff | None = None
        self._inboxes: dict[str, tuple[Any, Any, Opener]] = {}
        self._acl_publishers: dict[str, tuple[zenoh.Publisher, zenoh.Publisher]] = {}
        self._topic_publishers: dict[str, Any] = {}
        self._burst = False
        self._topic_subscribers: dict[int, Any] = {}
        self._presence: Any = None
        self.remote_agents: set[str] = set()
        self._last: tuple[AclMessage | None, bytes] = (None, b"")
        self.counters = {"sent": 0, "received": 0, "oversize": 0, "topic_bad_json": 0}

    # -- keys -------------------------------------------------------------------------------
    def _acl_key(self, agent: str) -> str:
        return f"{self.namespace}/acl/{agent}"

    def _alive_key(self, agent: str) -> str:
        return f"{self.namespace}/alive/{agent}"

    # -- sealing ----------------------------------------------------------------------------
    def new_opener(self) -> Opener:
        """A receiving end with its own replay memory, for one subscription on this network."""
        guard = ReplayGuard(window_s=self.freshness_window_s)
        return Opener(self.key, encrypt=self.encrypt, guard=guard)

    def open_sample(self, opener: Opener, sample: zenoh.Sample) -> bytes | None:
        """The plaintext of ``sample`` if it is small enough, authentic and fresh, else None.

        The size is read from Zenoh's buffer before anything is copied, verified or parsed.
        """
        if len(sample.payload) > self.max_message_bytes:
            self.counters["oversize"] += 1
            return None
        attachment = sample.attachment
        return opener.open(
            str(sample.key_expr),
            sample.payload.to_bytes(),
            attachment.to_bytes() if attachment is not None else None,
        )

    def _track(self, opener: Opener, acl: bool) -> None:
        self._openers[id(opener)] = (acl, opener)

    def _retire(self, opener: Opener) -> None:
        """Keep a closed subscription's counts in the totals."""
        entry = self._openers.pop(id(opener), None)
        if entry is not None:
            prefix = "" if entry[0] else "topic_"
            self._retired[prefix + "rejected"] += opener.forged
            self._retired[prefix + "replayed"] += opener.replayed

    # -- lifecycle --------------------------------------------------------------------------
    async def open(self, platform: Platform) -> None:
        self.platform = platform
        self._sealer = Sealer(self.key, encrypt=self.encrypt)  # a new session per opening
        self._loop = asyncio.get_running_loop()
        self._handoff = LoopHandoff(self._loop)
        try:
            self.session = await asyncio.to_thread(zenoh.open, self._config)
        except zenoh.ZError as error:
            raise PlatformError(f"platform {platform.name}: cannot open Zenoh: {error}") from None
        self._presence = self.session.liveliness().declare_subscriber(
            f"{self.namespace}/alive/*", self._on_presence, history=True
        )

    async def close(self) -> None:
        session = self.session
        if session is None:
            return
        self.session = None
        self._inboxes.clear()
        self._acl_publishers.clear()
        self._topic_publishers.clear()
        await asyncio.to_thread(session.close)

    def _call_in_loop(self, function: Callable[..., Any], *args: Any) -> None:
        handoff = self._handoff
        if handoff is not None:
            handoff.call(function, *args)

    # -- agents -----------------------------------------------------------------------------
    def attach(self, agent: AgentId) -> None:
        session = self._require_session()
        key = self._acl_key(agent.name)
        opener = self.new_opener()

        def on_sample(sample: zenoh.Sample) -> None:
            payload = self.open_sample(opener, sample)
            if payload is not None:
                self._call_in_loop(self._on_message, agent, payload)

        subscriber = session.declare_subscriber(key, on_sample)
        token = session.liveliness().declare_token(self._alive_key(agent.name))
        self._track(opener, acl=True)
        self._inboxes[agent.name] = (subscriber, token, opener)

    def detach(self, agent: AgentId) -> None:
        entry = self._inboxes.pop(agent.name, None)
        if entry is not None:
            subscriber, token, opener = entry
            self._retire(opener)
            if self.session is not None:
                subscriber.undeclare()
                token.undeclare()

    def _on_message(self, receiver: AgentId, payload: bytes) -> None:
        platform = self.platform
        if platform is None:
            return
        self.counters["received"] += 1
        try:
            message = decode_message(payload)
        except MalformedMessage as error:
            platform.reject_malformed(error, receiver)
            return
        platform.deliver(message, receiver)

    def send(self, message: AclMessage, receiver: AgentId) -> bool:
        session = self._require_session()
        last_message, payload = self._last
        if last_message is not message:
            payload = encode_message(message, check=False)
            self._last = (message, payload)
        key = self._acl_key(receiver.name)
        publishers = self._acl_publishers.get(key)
        if publishers is None:
            if len(self._acl_publishers) >= _MAX_PUBLISHERS:
                for publisher in self._acl_publishers.pop(next(iter(self._acl_publishers))):
                    publisher.undeclare()
            express, batched = (
                session.declare_publisher(
                    key, congestion_control=zenoh.CongestionControl.BLOCK, express=flag
                )
                for flag in (True, False)
            )
            publishers = self._acl_publishers[key] = (express, batched)
        if self._burst:  # the rest are batched (see the module docstring)
            publisher = publishers[1]
        else:  # the first message of this loop iteration leaves at once (express)
            publisher = publishers[0]
            self._burst = True
            loop = self._loop
            assert loop is not None  # set by open(), like the session
            loop.call_soon(self._end_burst)
        wire, attachment = self._sealer.seal(key, payload)
        publisher.put(wire, attachment=attachment)
        self.counters["sent"] += 1
        return True

    def _end_burst(self) -> None:
        self._burst = False

    # -- presence ---------------------------------------------------------------------------
    def _on_presence(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        name = key.rsplit("/", 1)[-1]
        if sample.kind == zenoh.SampleKind.PUT:
            self._call_in_loop(self.remote_agents.add, name)
            return
        session = self.session
        if session is None:
            return
        replies: list[Any] = []

        def settle() -> None:
            if not any(r.ok is not None for r in replies):
                self._call_in_loop(self._gone, name)

        with contextlib.suppress(zenoh.ZError):  # the session closed meanwhile
            session.liveliness().get(
                key, zenoh.handlers.Callback(replies.append, settle), timeout=1.0
            )

    def _gone(self, name: str) -> None:
        self.remote_agents.discard(name)
        if name in self._inboxes:
            return
        try:
            agent = AgentId(name)
        except InvalidAgentId:
            return
        self._agent_gone(agent)

    # -- topics -----------------------------------------------------------------------------
    def publish(self, topic: str, value: JSONValue) -> None:
        session = self._require_session()
        key = f"{self.namespace}/topic/{topic}"
        payload = pydantic_core.to_json(value)
        publisher = self._topic_publishers.get(key)
        if publisher is None:
            check_topic(topic)
            publisher = session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.DROP, express=True
            )
            self._topic_publishers[key] = publisher
        wire, attachment = self._sealer.seal(key, payload)
        publisher.put(wire, attachment=attachment)

    def subscribe(self, pattern: str, *, maxsize: int = 256) -> TopicSubscription:
        session = self._require_session()
        prefix = f"{self.namespace}/topic/"
        subscription = TopicSubscription(pattern, maxsize, self._unsubscribe)
        opener = self.new_opener()

        def on_sample(sample: zenoh.Sample) -> None:
            payload = self.open_sample(opener, sample)
            if payload is None:
                return
            key = str(sample.key_expr)
            try:
                value = pydantic_core.from_json(payload)
            except ValueError:
                self.counters["topic_bad_json"] += 1
                return
            if subscription.listener is not None:  # a real-time reader: no event-loop hop
                subscription.push(key[len(prefix) :], value)
            else:
                self._call_in_loop(subscription.push, key[len(prefix) :], value)

        self._track(opener, acl=False)
        self._topic_subscribers[id(subscription)] = (
            session.declare_subscriber(prefix + pattern, on_sample),
            opener,
        )
        return subscription

    def _unsubscribe(self, subscription: TopicSubscription) -> None:
        entry = self._topic_subscribers.pop(id(subscription), None)
        if entry is not None:
            subscriber, opener = entry
            self._retire(opener)
            if self.session is not None:
                subscriber.undeclare()

    def _require_session(self) -> zenoh.Session:
        if self.session is None:
            raise PlatformError("Zenoh transport is not open (start the platform first)")
        return self.session

    def stats(self) -> dict[str, int]:
        """Messages sent and received, and every kind of drop.

        ``oversize`` larger than ``max_message_bytes``; ``rejected`` / ``topic_rejected``
        not authentic (no key, wrong key, altered, wrong mode); ``replayed`` /
        ``topic_replayed`` authentic but already seen or outside the time window;
        ``topic_bad_json`` authentic topic samples that are not JSON.
        """
        totals = dict(self._retired)
        for acl, opener in self._openers.values():
            prefix = "" if acl else "topic_"
            totals[prefix + "rejected"] += opener.forged
            totals[prefix + "replayed"] += opener.replayed
        wakeups = self._handoff.wakeups if self._handoff is not None else 0
        return {**self.counters, **totals, "loop_wakeups": wakeups}
