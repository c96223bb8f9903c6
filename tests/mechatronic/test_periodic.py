"""The module control loop's runner: absolute deadlines, honest statistics, safe failure."""

import itertools
import threading
import time

import pytest

from modbot.mechatronic.periodic import LoopError, PeriodicLoop


def test_ticks_at_absolute_deadlines_without_drift() -> None:
    deadlines: list[float] = []
    loop = PeriodicLoop(deadlines.append, 0.002, name="drift")
    loop.start()
    time.sleep(0.3)
    loop.stop()
    stats = loop.statistics()
    assert stats.ticks == len(deadlines) > 50
    steps = [b - a for a, b in itertools.pairwise(deadlines)]
    # Each deadline is a whole number of periods after the previous one: no accumulated drift.
    for step in steps:
        assert step == pytest.approx(round(step / 0.002) * 0.002, abs=1e-9)
    assert stats.missed_deadlines == sum(round(s / 0.002) - 1 for s in steps)


def test_a_slow_tick_is_counted_as_missed_deadlines_not_burst() -> None:
    calls: list[float] = []

    def tick(deadline: float) -> None:
        calls.append(deadline)
        if len(calls) == 3:
            time.sleep(0.0105)  # the deadlines 2, 4, 6 and 8 ms after this one pass

    loop = PeriodicLoop(tick, 0.002, name="slow")
    loop.start()
    time.sleep(0.1)
    loop.stop()
    stats = loop.statistics()
    assert stats.missed_deadlines >= 4
    assert stats.tick_duration_max_us >= 10_000
    # No burst after the overrun: the tick after the slow one is at least 5 periods later.
    assert calls[3] - calls[2] >= 5 * 0.002 - 1e-9


def test_a_failing_tick_stops_the_loop_and_reports() -> None:
    seen: list[BaseException] = []
    done = threading.Event()

    def tick(deadline: float) -> None:
        raise RuntimeError("valve driver gone")

    def on_error(error: BaseException) -> None:
        seen.append(error)
        done.set()

    loop = PeriodicLoop(tick, 0.001, name="fail", on_error=on_error)
    loop.start()
    assert done.wait(1.0)
    loop.stop()
    assert isinstance(loop.error, RuntimeError)
    assert seen == [loop.error]
    assert not loop.running


def test_bad_period_and_double_start_are_clear_errors() -> None:
    with pytest.raises(LoopError, match="period_s=0"):
        PeriodicLoop(lambda t: None, 0, name="zero")
    loop = PeriodicLoop(lambda t: None, 0.01, name="twice")
    loop.start()
    with pytest.raises(LoopError, match="already started"):
        loop.start()
    loop.stop()
