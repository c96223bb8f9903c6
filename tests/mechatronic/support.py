"""Running a robot of the examples through its agents, on simulated time, for the tests."""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from typing import Any

from modbot.agents import Agent, SimulatedClock, run_simulated
from modbot.mechatronic.cell import SimulatedCell
from modbot.mechatronic.launch import CellHandle, start_cell
from modbot.model import load_assembly
from modbot.model.examples import example_path


def cell_of(example: str, **options: Any) -> SimulatedCell:
    """A simulated cell of a shipped example assembly."""
    return SimulatedCell(load_assembly(example_path(example)), **options)


def run_robot(
    body: Callable[[CellHandle, Agent, SimulatedClock], Awaitable[Any]],
    cell: SimulatedCell,
    *,
    seed: int = 0,
    ready: bool = True,
    **start: Any,
) -> Any:
    """Start the cell's agents on simulated time, wait until configured, run ``body``."""

    async def main(clock: SimulatedClock) -> Any:
        handle = await start_cell(cell, clock, **start)
        try:
            if ready:
                await handle.wait_ready()
            user = await handle.platform.add_agent(Agent("user"))
            return await body(handle, user, clock)
        finally:
            await handle.stop()
            await handle.platform.stop()

    return run_simulated(main, seed=seed)


async def sample_positions(
    handle: CellHandle, clock: SimulatedClock, seconds: float, period: float = 0.001
) -> dict[str, list[float]]:
    """The cell's true joint positions every ``period`` for ``seconds`` (evaluation only)."""
    trace: dict[str, list[float]] = {m: [] for m in handle.cell.module_ids}
    for _ in range(round(seconds / period)):
        await clock.sleep(period)
        for module_id in trace:
            trace[module_id].append(handle.cell.true_position(module_id))
    return trace
