"""Self-configuration of the robot's agents, in-process: how fast, and how it scales.

1. Self-configuration time: from the moment the last module is online (the yellow pages
   has registered both of its agents) to the moment the robot's composite skills are
   registered (the leader's registration with ``move`` arrives at the yellow pages), for the
   case study's Cartesian robot and the 6-DOF arm. Wall time (the agents run on simulated
   time, where messages take no virtual time, so this is the platform's own cost). Anchor,
   in the same run: `recognise_structure` of the same assembly called directly (plus
   `Assembly.from_port_reports`, which the leader needs too). Goal ≤ 50 ms.
2. Scale: a production-line area with 30 robots × 6 modules (180 modules, each with its
   resource agent and its controller, + 30 leaders) on one platform and one yellow pages,
   every module's loop in one lock-step schedule with its robot's world: wall time until
   all robots are configured (goal ≤ 10 s), then one robot's re-configuration after a
   module swap (pulled out → 5 DOF, a replacement put back → 6 DOF), wall time from the
   replacement's agents online to the robot's skills registered again (goal ≤ 500 ms).

3. The module behaviours and the case study through the agents, on simulated time (numbers
   the README quotes): in the catalogue's world, initiative (positions after 3 s, started
   mid-stroke), autonomy (worst deviation from zero over the next 5 s), reactivity (a 50 N
   push for 0.2 s on x: deflection, and error 0.8 s later); then the case study variant
   with computed torque against the mismatched world (0.5 kg payload, friction ×1.2, sensor
   noise): per-joint RMS error, and simulated seconds per wall second of the task.

    python bench/bench_mechatronic.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from typing import Any

from modbot.agents import InProcessNetwork, InProcessTransport, Platform, run_simulated
from modbot.agents.clock import SimulatedClock
from modbot.agents.yellow_pages import Registration, YellowPages
from modbot.mechatronic import names
from modbot.mechatronic.cell import SimulatedCell
from modbot.mechatronic.launch import start_cell
from modbot.mechatronic.runners import LockstepScheduler
from modbot.model import Assembly, load_assembly, load_catalogue, recognise_structure
from modbot.model.examples import example_path

GOAL_CONFIGURATION_MS = 50.0
GOAL_SCALE_S = 10.0
GOAL_SWAP_MS = 500.0


class TimedYellowPages(YellowPages):
    """The yellow pages, noting the wall time of every registration it receives."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.arrivals: list[tuple[float, Registration]] = []

    def add(self, registration: Registration) -> Registration:
        self.arrivals.append((time.perf_counter(), registration))
        return super().add(registration)


def configuration_once(example: str, seed: int) -> float:
    """Wall ms from the last module's last registration to the robot's skills registered."""
    catalogue = load_catalogue()

    async def main(clock: SimulatedClock) -> float:
        network = InProcessNetwork()
        platform = Platform("pc", InProcessTransport(network), clock)
        await platform.start()
        pages = TimedYellowPages(names.YELLOW_PAGES, area=names.DEFAULT_LINE)
        await platform.add_agent(pages)
        cell = SimulatedCell(load_assembly(example_path(example)), catalogue)
        handle = await start_cell(cell, clock, platform=platform, network=network)
        await handle.wait_ready(timeout=5.0)
        modules = [t for t, r in pages.arrivals if r.properties.get("module_id") is not None]
        skills = [
            t for t, r in pages.arrivals
            if r.properties.get("role") == names.ROLE_LEADER and r.skill("move") is not None
        ]
        await handle.stop()
        await platform.stop()
        return (skills[0] - max(modules)) * 1e3

    return float(run_simulated(main, seed=seed))


def recognition_anchor(example: str, repeats: int) -> float:
    """Median wall ms of rebuilding the assembly from port reports and recognising it."""
    catalogue = load_catalogue()
    assembly = load_assembly(example_path(example))
    reports = assembly.port_reports()
    assert assembly.base is not None and assembly.effector is not None
    times = []
    for _ in range(repeats):
        begun = time.perf_counter()
        rebuilt = Assembly.from_port_reports(
            reports, base=assembly.base, effector=assembly.effector, name=assembly.name
        )
        recognise_structure(rebuilt, catalogue)
        times.append((time.perf_counter() - begun) * 1e3)
    return statistics.median(times)


def scale(robots: int, example: str = "arm_6dof") -> dict[str, float]:
    """All robots of a line configured on one platform, then one module swap."""
    catalogue = load_catalogue()
    assembly = load_assembly(example_path(example))

    async def main(clock: SimulatedClock) -> dict[str, float]:
        network = InProcessNetwork()
        platform = Platform("line", InProcessTransport(network), clock)
        await platform.start()
        await platform.add_agent(YellowPages(names.YELLOW_PAGES, area=names.DEFAULT_LINE))
        scheduler = LockstepScheduler(clock)
        begun = time.perf_counter()
        handles = []
        for index in range(robots):
            cell = SimulatedCell(assembly, catalogue)
            handles.append(
                await start_cell(
                    cell, clock, robot=f"robot{index + 1}", platform=platform,
                    scheduler=scheduler, network=network,
                )
            )
        for handle in handles:
            await handle.wait_ready(timeout=30.0)
        configured_s = time.perf_counter() - begun
        agents = len(platform.agents)
        target = handles[robots // 2]
        module = target.cell.module_ids[-1]
        pulled = time.perf_counter()
        await target.remove_module(module)
        await target.wait_ready(timeout=5.0, modules=len(target.cell.module_ids))
        pulled_ms = (time.perf_counter() - pulled) * 1e3
        await target.restore_module(module)
        online = time.perf_counter()
        await target.wait_ready(timeout=5.0, modules=len(target.cell.module_ids))
        swap_ms = (time.perf_counter() - online) * 1e3
        for handle in handles:
            await handle.stop()
        await platform.stop()
        return {
            "robots": robots,
            "modules": robots * len(assembly.modules),
            "agents": agents,
            "all_configured_s": configured_s,
            "module_pulled_reconfiguration_ms": pulled_ms,
            "module_swap_reconfiguration_ms": swap_ms,
            "leader_configuration_ms": float(target.leader.configuration_ms or 0.0),
        }

    result: dict[str, float] = run_simulated(main, seed=0, idle_limit=30.0)
    return result


def behaviours() -> dict[str, Any]:
    """Initiative, autonomy, reactivity, and the case study variant, through the agents."""
    from modbot.agents import Agent
    from modbot.mechatronic.control_agent import default_zero
    from modbot.mechatronic.demo import variant_points
    from modbot.mechatronic.tasks import request_task

    assembly = load_assembly(example_path("cartesian_3dof"))
    catalogue = load_catalogue()
    points = variant_points()

    async def main(clock: SimulatedClock) -> dict[str, Any]:
        start = {"z": 0.15, "x": 0.10, "y": 0.25}
        cell = SimulatedCell(assembly, initial_q=start)
        handle = await start_cell(cell, clock)
        await handle.wait_ready()
        await clock.sleep(3.0)
        initiative = {m: cell.true_position(m) for m in start}
        zero = default_zero(catalogue.modules[assembly.module("z").type])
        worst = dict.fromkeys(start, 0.0)
        for _ in range(500):
            await clock.sleep(0.01)
            for m in start:
                worst[m] = max(worst[m], abs(cell.true_position(m) - zero))
        rest = cell.true_position("x")
        cell.push("x", 50.0, 0.2)
        deflection = 0.0
        for _ in range(1000):
            await clock.sleep(0.001)
            deflection = max(deflection, abs(cell.true_position("x") - rest))
        after = abs(cell.true_position("x") - rest)
        await handle.stop()
        await handle.platform.stop()
        cell = SimulatedCell(assembly, payload_kg=0.5, friction_scale=1.2, noise_seed=1)
        handle = await start_cell(cell, clock)
        await handle.wait_ready()
        await clock.sleep(1.0)
        user = await handle.platform.add_agent(Agent("user"))
        simulated = clock.now()
        wall = time.perf_counter()
        outcome = await request_task(
            user, handle.leader.aid, "follow",
            {"points": points.points.tolist(), "times": points.times.tolist()}, timeout=60,
        )
        wall = time.perf_counter() - wall
        simulated = clock.now() - simulated
        await handle.stop()
        await handle.platform.stop()
        assert outcome.ok, outcome.reason
        return {
            "initiative_m": initiative,
            "autonomy_worst_deviation_m": worst,
            "push_deflection_m": deflection,
            "push_error_after_0_8_s_m": after,
            "case_study_rms_m": {
                r["module_id"]: r["rms_error_m"] for r in outcome.result["results"]
            },
            "case_study_simulated_s": simulated,
            "case_study_wall_s": wall,
            "real_time_factor": simulated / wall,
        }

    result: dict[str, Any] = run_simulated(main, seed=1)
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (≤ 30 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    repeats = 3 if args.quick else 9
    figures: dict[str, Any] = {"quick": args.quick}
    for example in ("cartesian_3dof", "arm_6dof"):
        configuration_once(example, 0)  # warm-up: numba caches, imports
        runs = [configuration_once(example, seed) for seed in range(repeats)]
        anchor = recognition_anchor(example, 20 * repeats)
        median = statistics.median(runs)
        figures[example] = {
            "configuration_ms_median": median,
            "configuration_ms_max": max(runs),
            "recognition_anchor_ms": anchor,
            "ratio_to_anchor": median / anchor,
            "goal_ms": GOAL_CONFIGURATION_MS,
            "met": median <= GOAL_CONFIGURATION_MS,
        }
    line = scale(30)
    line["goal_all_configured_s"] = GOAL_SCALE_S
    line["goal_swap_ms"] = GOAL_SWAP_MS
    line["met"] = (
        line["all_configured_s"] <= GOAL_SCALE_S
        and line["module_swap_reconfiguration_ms"] <= GOAL_SWAP_MS
    )
    figures["line_30x6"] = line
    figures["behaviours"] = behaviours()
    if args.json:
        print(json.dumps(figures))
        return
    for example in ("cartesian_3dof", "arm_6dof"):
        f = figures[example]
        print(
            f"{example}: self-configuration {f['configuration_ms_median']:.2f} ms median "
            f"(max {f['configuration_ms_max']:.2f}) vs recognise_structure "
            f"{f['recognition_anchor_ms']:.2f} ms (ratio {f['ratio_to_anchor']:.1f}); "
            f"goal ≤ {GOAL_CONFIGURATION_MS:g} ms: {'met' if f['met'] else 'NOT met'}"
        )
    print(
        f"line of {line['robots']} robots × 6 modules ({line['agents']} agents on one "
        f"platform): all configured in {line['all_configured_s']:.2f} s (goal ≤ "
        f"{GOAL_SCALE_S:g} s); module pulled → 5 DOF in "
        f"{line['module_pulled_reconfiguration_ms']:.1f} ms; replacement online → 6 DOF in "
        f"{line['module_swap_reconfiguration_ms']:.1f} ms (goal ≤ {GOAL_SWAP_MS:g} ms): "
        f"{'met' if line['met'] else 'NOT met'}"
    )
    b = figures["behaviours"]
    mm = {k: f"{v * 1e3:.2f}" for k, v in b["initiative_m"].items()}
    print(f"initiative: from 150/100/250 mm to {mm} mm after 3 s")
    worst = {k: f"{v * 1e3:.3f}" for k, v in b["autonomy_worst_deviation_m"].items()}
    print(f"autonomy: worst deviation from zero over 5 s {worst} mm")
    print(
        f"reactivity: 50 N for 0.2 s on x deflects {b['push_deflection_m'] * 1e3:.3f} mm, "
        f"{b['push_error_after_0_8_s_m'] * 1e3:.3f} mm left 0.8 s after"
    )
    rms = {k: f"{v * 1e3:.3f}" for k, v in b["case_study_rms_m"].items()}
    print(
        f"case study variant (ct): RMS {rms} mm; {b['case_study_simulated_s']:.2f} s simulated "
        f"in {b['case_study_wall_s']:.2f} s ({b['real_time_factor']:.1f}× real time)"
    )


if __name__ == "__main__":
    main()
