"""Shared test agents and a one-platform simulated runner."""

from collections.abc import Awaitable, Callable
from typing import Any

from modbot.agents import Agent, Platform, SimulatedClock, native_skill, run_simulated


class Calculator(Agent):
    """Offers a sync skill, an async (long) skill, one that fails and a busy-able one."""

    @native_skill(doc="Sum of two numbers")
    def add(self, a: float, b: float) -> float:
        return a + b

    @native_skill()
    async def slow_add(self, a: float, b: float, seconds: float = 1.0) -> float:
        await self.clock.sleep(seconds)
        return a + b

    @native_skill()
    def divide(self, a: float, b: float) -> float:
        return a / b

    @native_skill(exclusive=True)
    async def exclusive_job(self, seconds: float) -> str:
        await self.clock.sleep(seconds)
        return "done"


def simulate(body: Callable[[Platform, SimulatedClock], Awaitable[Any]], seed: int = 0) -> Any:
    """Run ``body(platform, clock)`` on a started simulated platform, stopping it after."""

    async def main(clock: SimulatedClock) -> Any:
        platform = Platform("test")
        await platform.start()
        try:
            return await body(platform, clock)
        finally:
            await platform.stop()

    return run_simulated(main, seed=seed)
