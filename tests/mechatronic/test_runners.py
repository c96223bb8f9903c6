"""Lock-step simulated time: modules tick in a fixed order, then the world, every period."""

from __future__ import annotations

import pytest

from modbot.agents import run_simulated
from modbot.mechatronic.runners import LockstepScheduler


def test_modules_tick_in_order_then_the_physics_and_a_failing_tick_stops_only_its_loop() -> None:
    calls: list[tuple[str, float]] = []
    errors: list[str] = []

    async def main(clock):
        scheduler = LockstepScheduler(clock, period_s=0.001)
        scheduler.add_physics(lambda dt: calls.append(("world", dt)))
        first, second = scheduler.runner(), scheduler.runner()

        def failing(t: float) -> None:
            calls.append(("b", t))
            if len([c for c in calls if c[0] == "b"]) == 3:
                raise RuntimeError("sensor unplugged")

        first.start(lambda t: calls.append(("a", t)), name="a")
        second.start(failing, name="b", on_error=lambda e: errors.append(str(e)))
        await clock.sleep(0.0055)
        first.stop()
        return scheduler.participants, first.statistics(), second.error

    participants, stats, error = run_simulated(main)
    names = [name for name, _ in calls]
    assert names[:9] == ["a", "b", "world"] * 3
    assert names[9:] == ["a", "world"] * 2
    times = [t for name, t in calls if name == "a"]
    assert times == pytest.approx([0.001 * k for k in range(1, 6)])
    assert all(dt == 0.001 for name, dt in calls if name == "world")
    assert errors == ["sensor unplugged"] and isinstance(error, RuntimeError)
    assert participants == []
    assert stats.ticks == 5 and stats.missed_deadlines == 0 and not stats.realtime
