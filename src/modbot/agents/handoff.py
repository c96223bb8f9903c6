"""Hand calls from foreign threads to an event loop, many per loop wake-up.

A transport's receiving thread (Zenoh's) must never run agent code: it checks a sample
and hands it on. Doing that with one ``call_soon_threadsafe`` per sample costs a
self-pipe write, an event-loop wake-up and a hand-over of the interpreter lock *per
message*; under load those dominate (a pipelined request stream spent most of its CPU in
futex wake-ups). `LoopHandoff` queues the calls and wakes the loop only when no drain is
already pending, so a burst of samples that arrives while the loop is busy costs one
wake-up and is handled in one go. A single message still costs exactly one wake-up.

Calls run in the order they were handed over. The queue and the "drain pending" flag rely
only on `collections.deque` appends/pops and one attribute store being atomic, as they are
under the interpreter lock.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque
from collections.abc import Callable
from typing import Any

logger = logging.getLogger(__name__)

#: Calls run per loop callback before other callbacks get their turn (fairness).
DRAIN_BATCH = 256


class LoopHandoff:
    """Like ``loop.call_soon_threadsafe``, but one wake-up serves every queued call."""

    __slots__ = ("_calls", "_loop", "_pending", "wakeups")

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._calls: deque[tuple[Callable[..., None], tuple[Any, ...]]] = deque()
        self._pending = False
        #: Loop wake-ups taken so far (calls per wake-up measures the batching).
        self.wakeups = 0

    def call(self, function: Callable[..., None], *args: Any) -> None:
        """Run ``function(*args)`` on the loop soon (any thread, never blocks).

        Dropped once the loop has closed (the process is shutting down).
        """
        loop = self._loop
        if loop.is_closed():
            return
        self._calls.append((function, args))
        if self._pending:
            return
        self._pending = True
        self.wakeups += 1
        try:
            loop.call_soon_threadsafe(self._drain)
        except RuntimeError:  # the loop closed since the check: nothing will drain
            self._calls.clear()

    def _drain(self) -> None:
        # Clear the flag before taking calls: a call() racing with this drain either sees
        # the flag cleared (and schedules another drain) or has its call taken below.
        self._pending = False
        calls = self._calls
        for _ in range(DRAIN_BATCH):
            if not calls:
                return
            function, args = calls.popleft()
            try:
                function(*args)
            except Exception:  # one bad call must not strand the ones queued behind it
                logger.exception("call %r handed to the event loop failed", function)
        if calls and not self._pending:  # more left: let other callbacks run first
            self._pending = True
            self._loop.call_soon(self._drain)
