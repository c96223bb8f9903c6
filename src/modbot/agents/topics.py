"""Lightweight topic streams for high-rate data (telemetry at 50–1000 Hz).

Topic samples bypass agents' mailboxes and ACL: a publisher hands a JSON value to the
transport, every matching `TopicSubscription` gets it in a bounded queue at once. A full
queue drops its oldest sample and counts it, so a slow subscriber never stalls the
publisher and always sees the latest data. Topic names are ``/``-separated chunks; a
subscription may use Zenoh's wildcards ``*`` (one chunk) and ``**`` (any number).

A real-time consumer that only ever wants the newest sample (a 1 kHz sensor stream read by
a control thread) gives the subscription a *listener* instead of reading its queue: each
sample is then handed to ``listener(topic, value)`` as soon as it has arrived and been
authenticated, on the transport's receiving thread where the transport has one (Zenoh's),
and is not queued. Waking the event loop for each of 1,000 samples a second costs more
than the sample is worth: a self-pipe write, an event-loop iteration and a task switch,
all under the interpreter lock that the control thread needs.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import AsyncIterator, Callable
from typing import Any

from modbot.agents.errors import MessageError
from modbot.agents.message import JSONValue


class TopicSubscription:
    """Samples of one topic pattern as ``(topic, value)`` pairs, newest kept when full."""

    def __init__(
        self,
        pattern: str,
        maxsize: int,
        on_close: Callable[[TopicSubscription], None] | None = None,
    ) -> None:
        if maxsize < 1:
            raise MessageError(f"subscription to {pattern!r}: maxsize {maxsize} must be >= 1")
        self.pattern = pattern
        self.maxsize = maxsize
        self.received = 0
        self.dropped = 0
        self.closed = False
        self._samples: deque[tuple[str, JSONValue]] = deque()
        self._waiter: asyncio.Future[None] | None = None
        self._on_close = on_close
        self.listener: Callable[[str, JSONValue], None] | None = None

    def listen(self, listener: Callable[[str, JSONValue], None]) -> None:
        """Hand every sample from now on to ``listener(topic, value)`` instead of queueing it.

        The listener may run on a transport thread: it must be quick, thread-safe and must
        not touch asyncio objects (see the module docstring).
        """
        self.listener = listener

    def push(self, topic: str, value: JSONValue) -> None:
        """Queue a sample (called by the transport, never blocks)."""
        if self.closed:
            return
        self.received += 1
        listener = self.listener
        if listener is not None:
            listener(topic, value)
            return
        if len(self._samples) >= self.maxsize:
            self._samples.popleft()
            self.dropped += 1
        self._samples.append((topic, value))
        waiter = self._waiter
        if waiter is not None and not waiter.done():
            waiter.set_result(None)

    def pending(self) -> int:
        """Samples queued and not yet taken."""
        return len(self._samples)

    def take_all(self) -> list[tuple[str, JSONValue]]:
        """Every queued sample, oldest first, without waiting."""
        samples = list(self._samples)
        self._samples.clear()
        return samples

    async def get(self, timeout: float | None = None) -> tuple[str, JSONValue] | None:
        """The oldest queued sample, waiting at most ``timeout`` s; None on timeout/close."""
        while not self._samples:
            if self.closed:
                return None
            loop = asyncio.get_running_loop()
            self._waiter = loop.create_future()
            try:
                await asyncio.wait_for(self._waiter, timeout)
            except TimeoutError:
                return None
            finally:
                self._waiter = None
        return self._samples.popleft()

    def __aiter__(self) -> AsyncIterator[tuple[str, JSONValue]]:
        return self._iterate()

    async def _iterate(self) -> AsyncIterator[tuple[str, JSONValue]]:
        while True:
            sample = await self.get()
            if sample is None:
                return
            yield sample

    def close(self) -> None:
        """Stop receiving; a waiting `get` returns None."""
        if self.closed:
            return
        self.closed = True
        if self._waiter is not None and not self._waiter.done():
            self._waiter.set_result(None)
        if self._on_close is not None:
            self._on_close(self)


def check_topic(topic: str, *, pattern: bool = False) -> None:
    """Raise `MessageError` unless ``topic`` is a usable topic (or pattern) name."""
    if not isinstance(topic, str) or not topic or topic.startswith("/") or topic.endswith("/"):
        raise MessageError(f"topic {topic!r}: expected '/'-separated names like 'telemetry/m1'")
    for chunk in topic.split("/"):
        if not chunk or any(c in chunk for c in "?#$") or chunk.startswith("@"):
            raise MessageError(f"topic {topic!r}: bad chunk {chunk!r}")
        if ("*" in chunk) and (not pattern or chunk not in ("*", "**")):
            raise MessageError(
                f"topic {topic!r}: '*' and '**' are allowed only as whole chunks of a "
                "subscription pattern"
            )


def topic_matches(pattern: str, topic: str) -> bool:
    """Whether ``topic`` is matched by ``pattern`` (``*`` one chunk, ``**`` any number)."""
    if pattern == topic:
        return True
    if "*" not in pattern:
        return False
    return _match(pattern.split("/"), topic.split("/"))


def _match(pattern: list[str], topic: list[str]) -> bool:
    if not pattern:
        return not topic
    head, rest = pattern[0], pattern[1:]
    if head == "**":
        return any(_match(rest, topic[i:]) for i in range(len(topic) + 1))
    if not topic:
        return False
    return (head == "*" or head == topic[0]) and _match(rest, topic[1:])


class TopicTable:
    """The subscriptions of one process, keyed by pattern, with a match cache."""

    def __init__(self) -> None:
        self._by_pattern: dict[str, list[TopicSubscription]] = {}
        self._cache: dict[str, list[TopicSubscription]] = {}

    def add(self, subscription: TopicSubscription) -> None:
        """Start delivering matching samples to ``subscription``."""
        self._by_pattern.setdefault(subscription.pattern, []).append(subscription)
        self._cache.clear()

    def remove(self, subscription: TopicSubscription) -> None:
        """Stop delivering to ``subscription``."""
        subs = self._by_pattern.get(subscription.pattern, [])
        if subscription in subs:
            subs.remove(subscription)
            if not subs:
                del self._by_pattern[subscription.pattern]
        self._cache.clear()

    def matching(self, topic: str) -> list[TopicSubscription]:
        """The subscriptions whose pattern matches ``topic``."""
        found = self._cache.get(topic)
        if found is None:
            found = [
                sub
                for pattern, subs in self._by_pattern.items()
                if topic_matches(pattern, topic)
                for sub in subs
            ]
            self._cache[topic] = found
        return found

    def dispatch(self, topic: str, value: Any) -> None:
        """Push one sample to every matching subscription."""
        for subscription in self.matching(topic):
            subscription.push(topic, value)
