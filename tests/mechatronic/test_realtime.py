"""The same module loops on the wall clock: a thread per module, deadlines counted."""

from __future__ import annotations

import time

import pytest

from modbot.agents import Agent, WallClock, run_realtime
from modbot.mechatronic.controller import default_zero
from modbot.mechatronic.launch import start_cell
from modbot.mechatronic.names import control_agent_name

from .support import cell_of

HOLD_S = 1.0


def test_a_short_hold_in_wall_clock_time_reports_its_loop_statistics() -> None:
    cell = cell_of("cartesian_3dof")

    async def main(clock: WallClock) -> tuple[dict, float, dict]:
        handle = await start_cell(cell, clock)
        try:
            await handle.wait_ready(timeout=5.0)
            user = await handle.platform.add_agent(Agent("user"))
            modules = cell.module_ids
            first = {m: await user.request(control_agent_name(m), "status") for m in modules}
            begun = time.perf_counter()
            await clock.sleep(HOLD_S)
            elapsed = time.perf_counter() - begun
            last = {m: await user.request(control_agent_name(m), "status") for m in modules}
            return first, elapsed, last
        finally:
            await handle.stop()
            await handle.platform.stop()

    first, elapsed, last = run_realtime(main)
    zero = default_zero(cell.catalogue.modules["linear-dgpil-32-300"])
    for module_id in cell.module_ids:
        loop = last[module_id]["loop"]
        ticks = loop["ticks"] - first[module_id]["loop"]["ticks"]
        missed = loop["missed_deadlines"] - first[module_id]["loop"]["missed_deadlines"]
        print(
            f"{module_id}: {ticks} ticks + {missed} missed in {elapsed:.3f} s, lateness p99 "
            f"{loop['lateness_p99_us']:.0f} µs, max tick {loop['tick_duration_max_us']:.0f} µs, "
            f"SCHED_FIFO {loop['realtime']}"
        )
        assert loop["running"] and loop["error"] is None
        # Every period of the hold is either a tick or a counted missed deadline.
        assert ticks + missed == pytest.approx(elapsed / 1e-3, rel=0.05, abs=5)
        assert ticks > 0.5 * elapsed / 1e-3
        assert last[module_id]["state"] in ("holding", "following")
    # Initiative took them to zero (0.5 s) and the real-time loops held them there.
    for module_id in cell.module_ids:
        assert last[module_id]["position"] == pytest.approx(zero, abs=0.5e-3)
