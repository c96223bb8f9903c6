"""A periodic loop in its own thread, woken at absolute deadlines.

A module's 1 kHz control loop must not run on the asyncio timer: the event loop wakes about
0.5 ms late and misses a few percent of 1 ms deadlines. Here each tick is scheduled at an
absolute deadline (t0 + k·period), so lateness never accumulates; the thread asks for
SCHED_FIFO where the OS permits it and a 1 ns timer slack otherwise; missed deadlines are
counted and reported, never silent. A deadline is missed when its tick cannot start before
the next one is due (a long tick or a late wake-up): the loop then skips the periods it
lost (it does not burst to catch up) and counts each of them as missed.
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from modbot.errors import ModbotError

_log = logging.getLogger(__name__)

_PR_SET_TIMERSLACK = 29
_LATENESS_WINDOW = 65_536


class LoopError(ModbotError):
    """A periodic loop was misused (bad period, started twice) or its tick raised."""


@dataclass(frozen=True)
class LoopStatistics:
    """How well a periodic loop kept its deadlines (lateness = wake-up time − deadline)."""

    ticks: int
    missed_deadlines: int
    lateness_median_us: float
    lateness_p99_us: float
    lateness_max_us: float
    tick_duration_max_us: float
    realtime: bool

    def as_dict(self) -> dict[str, float | int | bool]:
        return {
            "ticks": self.ticks,
            "missed_deadlines": self.missed_deadlines,
            "lateness_median_us": self.lateness_median_us,
            "lateness_p99_us": self.lateness_p99_us,
            "lateness_max_us": self.lateness_max_us,
            "tick_duration_max_us": self.tick_duration_max_us,
            "realtime": self.realtime,
        }


def _ask_for_realtime(priority: int | None) -> bool:
    """Best effort: SCHED_FIFO for the calling thread, else a minimal timer slack."""
    if priority is not None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            return True
        except (OSError, AttributeError) as error:
            _log.info("SCHED_FIFO not permitted (%s); running with normal priority", error)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0)
    return False


class PeriodicLoop:
    """Calls ``tick(deadline_s)`` every ``period_s`` in a dedicated thread.

    ``deadline_s`` is the scheduled time of the tick on ``time.monotonic()``'s scale, so a
    tick computes with the time it *should* run at, not the jittered time it woke at.
    If a tick raises, the loop stops, `error` holds the exception and `on_error` (when
    given) is called from the loop thread so the owner can put its hardware in a safe state.
    """

    def __init__(
        self,
        tick: Callable[[float], None],
        period_s: float,
        *,
        name: str,
        realtime_priority: int | None = 50,
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        if not 0.0 < period_s <= 10.0:
            raise LoopError(f"loop {name!r}: period_s={period_s} must be in (0, 10] seconds")
        self._tick = tick
        self._period_ns = round(period_s * 1e9)
        self.name = name
        self._priority = realtime_priority
        self._on_error = on_error
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lateness_ns = np.zeros(_LATENESS_WINDOW, dtype=np.int64)
        self._ticks = 0
        self._missed = 0
        self._tick_max_ns = 0
        self._realtime = False
        self.error: BaseException | None = None

    @property
    def period_s(self) -> float:
        return self._period_ns / 1e9

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> None:
        if self._thread is not None:
            raise LoopError(f"loop {self.name!r} was already started")
        self._thread = threading.Thread(target=self._run, name=self.name, daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Ask the loop to end after its current tick and wait for the thread."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                raise LoopError(f"loop {self.name!r} did not stop within {timeout_s} s")

    def statistics(self) -> LoopStatistics:
        count = min(self._ticks, _LATENESS_WINDOW)
        window = self._lateness_ns[:count] / 1e3
        if count:
            median, p99, worst = np.percentile(window, [50, 99, 100])
        else:
            median = p99 = worst = 0.0
        return LoopStatistics(
            ticks=self._ticks,
            missed_deadlines=self._missed,
            lateness_median_us=float(median),
            lateness_p99_us=float(p99),
            lateness_max_us=float(worst),
            tick_duration_max_us=self._tick_max_ns / 1e3,
            realtime=self._realtime,
        )

    def _run(self) -> None:
        self._realtime = _ask_for_realtime(self._priority)
        period = self._period_ns
        deadline = time.monotonic_ns() + period
        while not self._stop.is_set():
            remaining = deadline - time.monotonic_ns()
            if remaining > 0:
                time.sleep(remaining / 1e9)
            woke = time.monotonic_ns()
            if woke - deadline >= period:
                skipped = (woke - deadline) // period
                self._missed += int(skipped)
                deadline += skipped * period
            self._lateness_ns[self._ticks % _LATENESS_WINDOW] = woke - deadline
            self._ticks += 1
            try:
                self._tick(deadline / 1e9)
            except BaseException as error:  # the owner decides what a failed tick means
                self.error = error
                _log.exception("loop %r stopped: its tick raised", self.name)
                if self._on_error is not None:
                    self._on_error(error)
                return
            self._tick_max_ns = max(self._tick_max_ns, time.monotonic_ns() - woke)
            deadline += period
