"""Simulated and wall-clock time: the same code, deterministic and fast in simulation."""

import asyncio
import time

import pytest

from modbot.agents import SimulatedClock, SimulationStalled, WallClock, run_realtime, run_simulated


def test_simulated_time_jumps_to_the_next_timer_without_waiting() -> None:
    async def main(clock: SimulatedClock) -> list[float]:
        stamps = []
        await clock.sleep(3600.0)
        stamps.append(clock.now())
        await clock.sleep_until(7200.5)
        stamps.append(clock.now())
        return stamps

    started = time.perf_counter()
    assert run_simulated(main) == [3600.0, 7200.5]
    assert time.perf_counter() - started < 1.0


def test_same_seed_same_run_and_interleaving() -> None:
    async def main(clock: SimulatedClock) -> list[tuple[str, float]]:
        log: list[tuple[str, float]] = []

        async def worker(name: str) -> None:
            for _ in range(5):
                await clock.sleep(clock.rng.uniform(0.001, 0.01))
                log.append((name, clock.now()))

        await asyncio.gather(worker("a"), worker("b"), worker("c"))
        return log

    assert run_simulated(main, seed=7) == run_simulated(main, seed=7)
    assert run_simulated(main, seed=7) != run_simulated(main, seed=8)


def test_timers_fire_in_order_at_exact_virtual_times() -> None:
    async def main(clock: SimulatedClock) -> list[tuple[str, float]]:
        fired: list[tuple[str, float]] = []
        clock.call_at(2.0, lambda: fired.append(("b", clock.now())))
        clock.call_later(1.0, lambda: fired.append(("a", clock.now())))
        await clock.sleep(3.0)
        return fired

    assert run_simulated(main) == [("a", 1.0), ("b", 2.0)]


def test_a_deadlock_in_simulation_raises_instead_of_hanging() -> None:
    async def main(clock: SimulatedClock) -> None:
        await asyncio.get_running_loop().create_future()  # nobody will ever resolve it

    with pytest.raises(SimulationStalled, match="no timer is due"):
        run_simulated(main, idle_limit=0.05)


def test_wall_clock_is_epoch_seconds_and_really_waits() -> None:
    async def main(clock: WallClock) -> tuple[float, float, float]:
        before = clock.now()
        await clock.sleep_until(before + 0.05)
        return before, clock.now(), time.time()

    before, after, epoch = run_realtime(main)
    assert abs(after - epoch) < 0.01
    assert 0.045 <= after - before < 0.5
