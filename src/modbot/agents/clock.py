"""One clock abstraction: simulated (virtual, deterministic) or wall-clock time.

Agents never read `time.time()` or call `asyncio.sleep` for protocol deadlines; they ask the
platform's `Clock`. Both clocks sit on an asyncio event loop:

* `SimulatedClock` runs on a `VirtualTimeEventLoop`, whose ``time()`` is virtual. When no
  callback is ready the loop does not block: it jumps virtual time to the next due timer.
  A run of 8 s of 1 ms tickers therefore costs only the CPU of the ticks themselves, and
  the same program with the same seed always gives the same result. The loop is
  single-threaded by design: threads (executors, Zenoh) would make jumps racy, so use the
  wall clock with them.
* `WallClock` runs on any loop and reports seconds since the epoch, so deadlines
  (``reply-by``) mean the same in every process of a distributed platform.

`run_simulated(main, seed=...)` and `run_realtime(main)` run ``main(clock)`` to the end.
"""

from __future__ import annotations

import asyncio
import random
import selectors
import time
from collections.abc import Awaitable, Callable
from typing import Any, TypeVar

from modbot.agents.errors import SimulationStalled

T = TypeVar("T")


class _VirtualTimeSelector(selectors.DefaultSelector):
    """A selector that advances its loop's virtual time instead of sleeping."""

    def __init__(self, idle_limit: float) -> None:
        super().__init__()
        self.idle_limit = idle_limit
        self.loop: VirtualTimeEventLoop | None = None

    def select(self, timeout: float | None = None) -> list[tuple[selectors.SelectorKey, int]]:
        ready = super().select(0)
        if ready or timeout == 0 or self.loop is None:
            return ready
        if timeout is None:
            # No timer at all: only another thread could wake us (call_soon_threadsafe).
            ready = super().select(self.idle_limit)
            if not ready:
                raise SimulationStalled(
                    f"simulated clock at t={self.loop.time():.6f} s: every task is waiting and "
                    f"no timer is due (nothing happened for {self.idle_limit} s of real time); "
                    "a receive() or request() without a timeout on a message nobody sends?"
                )
            return ready
        self.loop.advance(timeout)
        return []


class VirtualTimeEventLoop(asyncio.SelectorEventLoop):
    """An asyncio loop whose clock is virtual and jumps to the next timer when idle."""

    def __init__(self, idle_limit: float = 5.0) -> None:
        selector = _VirtualTimeSelector(idle_limit)
        super().__init__(selector)
        selector.loop = self
        self._virtual_now = 0.0

    def time(self) -> float:
        return self._virtual_now

    def advance(self, seconds: float) -> None:
        """Move virtual time forward (the selector does this when the loop is idle)."""
        self._virtual_now += seconds


class Clock:
    """Time for agents: ``now()``, sleeps to absolute deadlines, and timers.

    A clock binds to the event loop running when it is first used; ``now()`` is that loop's
    ``time()`` plus a fixed offset (0 in simulation, epoch − monotonic on the wall clock), so
    timers set with `call_at` and deadlines compared with `now` agree exactly.
    """

    simulated: bool = False

    def __init__(self) -> None:
        self._loop: asyncio.AbstractEventLoop | None = None
        self._offset = 0.0

    @property
    def loop(self) -> asyncio.AbstractEventLoop:
        """The event loop this clock runs on (the running loop at first use)."""
        if self._loop is None:
            self._bind(asyncio.get_running_loop())
        assert self._loop is not None
        return self._loop

    def _bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop

    def now(self) -> float:
        """Current time in seconds."""
        return self.loop.time() + self._offset

    async def sleep(self, delay: float) -> None:
        """Sleep ``delay`` seconds of this clock's time."""
        await asyncio.sleep(max(0.0, delay))

    async def sleep_until(self, when: float) -> None:
        """Sleep until absolute time ``when`` (returns at once when it has passed)."""
        loop = self.loop
        delay = when - self._offset - loop.time()
        if delay <= 0:
            await asyncio.sleep(0)
            return
        future = loop.create_future()
        handle = loop.call_at(when - self._offset, _resolve, future)
        try:
            await future
        finally:
            handle.cancel()

    def call_at(self, when: float, callback: Callable[..., object], *args: Any) -> asyncio.Handle:
        """Run ``callback(*args)`` at absolute time ``when``; cancel the returned handle."""
        return self.loop.call_at(when - self._offset, callback, *args)

    def call_later(
        self, delay: float, callback: Callable[..., object], *args: Any
    ) -> asyncio.Handle:
        """Run ``callback(*args)`` after ``delay`` seconds."""
        return self.loop.call_later(max(0.0, delay), callback, *args)


def _resolve(future: asyncio.Future[None]) -> None:
    if not future.done():
        future.set_result(None)


class WallClock(Clock):
    """Real time, as seconds since the epoch (shared meaning across processes and hosts)."""

    def _bind(self, loop: asyncio.AbstractEventLoop) -> None:
        self._loop = loop
        self._offset = time.time() - loop.time()


class SimulatedClock(Clock):
    """Virtual time on a `VirtualTimeEventLoop`, starting at 0, with a seeded `random`.

    ``rng`` is the one source of randomness simulated code should use, so a seed fixes a run.
    """

    simulated = True

    def __init__(self, seed: int = 0) -> None:
        super().__init__()
        self.seed = seed
        self.rng = random.Random(seed)

    def _bind(self, loop: asyncio.AbstractEventLoop) -> None:
        if not isinstance(loop, VirtualTimeEventLoop):
            raise SimulationStalled(
                "SimulatedClock needs a VirtualTimeEventLoop: start it with run_simulated()"
            )
        self._loop = loop


def clock_for_running_loop() -> Clock:
    """The clock that fits the running loop: simulated on a virtual loop, else the wall clock."""
    loop = asyncio.get_running_loop()
    return SimulatedClock() if isinstance(loop, VirtualTimeEventLoop) else WallClock()


def run_simulated(
    main: Callable[[SimulatedClock], Awaitable[T]], *, seed: int = 0, idle_limit: float = 5.0
) -> T:
    """Run ``main(clock)`` on simulated time and return its result.

    Tasks still pending when ``main`` returns are cancelled. ``idle_limit`` is how many real
    seconds the loop waits, with no timer pending, before raising `SimulationStalled`.
    """
    loop = VirtualTimeEventLoop(idle_limit=idle_limit)
    clock = SimulatedClock(seed)
    try:
        asyncio.set_event_loop(loop)
        return loop.run_until_complete(_run_main(main, clock))
    finally:
        try:
            _cancel_all(loop)
            loop.run_until_complete(loop.shutdown_asyncgens())
        finally:
            asyncio.set_event_loop(None)
            loop.close()


def run_realtime(main: Callable[[WallClock], Awaitable[T]]) -> T:
    """Run ``main(clock)`` on the wall clock (`asyncio.run`) and return its result."""
    clock = WallClock()
    return asyncio.run(_run_main(main, clock))


async def _run_main(main: Callable[[Any], Awaitable[T]], clock: Clock) -> T:
    clock._bind(asyncio.get_running_loop())
    return await main(clock)


def _cancel_all(loop: asyncio.AbstractEventLoop) -> None:
    tasks = [t for t in asyncio.all_tasks(loop) if not t.done()]
    for task in tasks:
        task.cancel()
    if tasks:
        loop.run_until_complete(asyncio.gather(*tasks, return_exceptions=True))
