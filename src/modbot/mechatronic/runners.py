"""Who calls a module's control tick, and when: lock-step simulated time or a real-time thread.

The tick code is the same in both (`modbot.mechatronic.module_loop.ModuleLoop.tick`); only
its caller differs (docs/architecture.md, "Threads and clocks"):

* `LockstepScheduler` — simulated time. The world is one more participant on the clock: at
  each control tick every module's tick runs in a fixed order (the order the modules
  started), then the physics integrates to the next tick. One asyncio task on the simulated
  clock, no thread, so a seed fixes the whole run. `scheduler.runner()` gives each module a
  `LoopRunner` that joins this schedule.
* `RealtimeRunner` — wall-clock time. Each module's loop runs in its own `PeriodicLoop`
  thread with absolute deadlines (SCHED_FIFO where permitted); the tick is handed the
  deadline converted to the platform clock, so trajectories timed on the platform clock
  line up across processes. Missed deadlines are counted by the loop.

A tick that raises stops that loop only; its ``on_error`` (the module's safe state) runs.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from modbot.agents import Clock
from modbot.mechatronic.errors import MechatronicError
from modbot.mechatronic.periodic import LoopStatistics, PeriodicLoop

_log = logging.getLogger(__name__)

Tick = Callable[[float], None]
OnError = Callable[[BaseException], None]


class LoopRunner(Protocol):
    """Calls ``tick(t)`` every ``period_s`` (t on the platform clock) until stopped."""

    @property
    def period_s(self) -> float: ...

    @property
    def running(self) -> bool: ...

    @property
    def error(self) -> BaseException | None: ...

    def start(self, tick: Tick, *, name: str, on_error: OnError | None = None) -> None: ...

    def stop(self) -> None: ...

    def statistics(self) -> LoopStatistics: ...


@dataclass
class _Participant:
    name: str
    tick: Tick
    on_error: OnError | None
    ticks: int = 0
    tick_max_ns: int = 0
    error: BaseException | None = None
    active: bool = True


@dataclass
class LockstepRunner:
    """One module's place in a `LockstepScheduler` (get it from `scheduler.runner()`)."""

    scheduler: LockstepScheduler
    _participant: _Participant | None = field(default=None, init=False)

    @property
    def period_s(self) -> float:
        return self.scheduler.period_s

    @property
    def running(self) -> bool:
        return self._participant is not None and self._participant.active

    @property
    def error(self) -> BaseException | None:
        return None if self._participant is None else self._participant.error

    def start(self, tick: Tick, *, name: str, on_error: OnError | None = None) -> None:
        if self._participant is not None:
            raise MechatronicError(f"loop {name!r} was already started")
        self._participant = self.scheduler._join(name, tick, on_error)

    def stop(self) -> None:
        if self._participant is not None:
            self.scheduler._leave(self._participant)

    def statistics(self) -> LoopStatistics:
        p = self._participant
        return LoopStatistics(
            ticks=0 if p is None else p.ticks,
            missed_deadlines=0,
            lateness_median_us=0.0,
            lateness_p99_us=0.0,
            lateness_max_us=0.0,
            tick_duration_max_us=0.0 if p is None else p.tick_max_ns / 1e3,
            realtime=False,
        )


class LockstepScheduler:
    """Every module's tick in a fixed order, then the physics, once per period of clock time.

    Each ``physics(dt)`` added integrates a world over one period (e.g. `SimulatedCell.step`),
    after all modules ticked. The schedule starts with the first participant, on the next
    multiple of the period, and runs while anyone takes part.
    """

    def __init__(self, clock: Clock, *, period_s: float = 1e-3) -> None:
        if not 0.0 < period_s <= 1.0:
            raise MechatronicError(f"lock-step period_s={period_s} must be in (0, 1] s")
        self.clock = clock
        self.period_s = period_s
        self._physics: list[Callable[[float], None]] = []
        self._participants: list[_Participant] = []
        self._task: asyncio.Task[None] | None = None
        #: Schedule periods run so far.
        self.ticks = 0

    def add_physics(self, physics: Callable[[float], None]) -> None:
        """Integrate ``physics(dt)`` after the modules' ticks, every period."""
        self._physics.append(physics)

    def remove_physics(self, physics: Callable[[float], None]) -> None:
        """Stop integrating ``physics``."""
        if physics in self._physics:
            self._physics.remove(physics)

    def runner(self) -> LockstepRunner:
        """A `LoopRunner` for one module on this schedule."""
        return LockstepRunner(self)

    @property
    def participants(self) -> list[str]:
        """The names of the loops taking part, in tick order."""
        return [p.name for p in self._participants]

    def _join(self, name: str, tick: Tick, on_error: OnError | None) -> _Participant:
        participant = _Participant(name, tick, on_error)
        self._participants.append(participant)
        if self._task is None or self._task.done():
            self._task = self.clock.loop.create_task(self._run(), name="lock-step schedule")
        return participant

    def _leave(self, participant: _Participant) -> None:
        participant.active = False
        if participant in self._participants:
            self._participants.remove(participant)

    async def _run(self) -> None:
        clock = self.clock
        period = self.period_s
        start = (int(clock.now() / period) + 1) * period
        k = 0
        while self._participants:
            t = start + k * period
            await clock.sleep_until(t)
            for participant in list(self._participants):
                self._tick(participant, t)
            for physics in self._physics:
                physics(period)
            self.ticks += 1
            k += 1

    def _tick(self, participant: _Participant, t: float) -> None:
        begun = time.perf_counter_ns()
        try:
            participant.tick(t)
        except Exception as error:
            _log.exception("lock-step loop %r stopped: its tick raised", participant.name)
            participant.error = error
            self._leave(participant)
            if participant.on_error is not None:
                participant.on_error(error)
            return
        participant.ticks += 1
        participant.tick_max_ns = max(participant.tick_max_ns, time.perf_counter_ns() - begun)


class RealtimeRunner:
    """A `PeriodicLoop` thread whose ticks are told the time on the platform clock."""

    def __init__(
        self, clock: Clock, *, period_s: float = 1e-3, realtime_priority: int | None = 50
    ) -> None:
        self.clock = clock
        self.period_s = period_s
        self._priority = realtime_priority
        self._loop: PeriodicLoop | None = None

    @property
    def running(self) -> bool:
        return self._loop is not None and self._loop.running

    @property
    def error(self) -> BaseException | None:
        return None if self._loop is None else self._loop.error

    def start(self, tick: Tick, *, name: str, on_error: OnError | None = None) -> None:
        if self._loop is not None:
            raise MechatronicError(f"loop {name!r} was already started")
        if self.clock.simulated:
            raise MechatronicError(
                f"loop {name!r}: a real-time thread cannot follow simulated time; use a "
                "LockstepScheduler's runner on the simulated clock"
            )
        offset = self.clock.now() - time.monotonic()

        def on_platform_clock(deadline: float) -> None:
            tick(deadline + offset)

        self._loop = PeriodicLoop(
            on_platform_clock,
            self.period_s,
            name=name,
            realtime_priority=self._priority,
            on_error=on_error,
        )
        self._loop.start()

    def stop(self) -> None:
        if self._loop is not None:
            self._loop.stop()

    def statistics(self) -> LoopStatistics:
        if self._loop is None:
            return LoopStatistics(0, 0, 0.0, 0.0, 0.0, 0.0, False)
        return self._loop.statistics()
