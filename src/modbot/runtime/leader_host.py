"""`modbot leader`: the PC of a distributed robot — yellow pages, coalition leader, message tap.

It hosts the site's yellow-pages agent (root area: the production line, so the robot's area
nests in it) and the robot's `CoalitionLeader`, which recognises the robot from whichever
module processes register and runs its tasks. Every ACL message of the platform passes a
`MessageTap`; ``--tap FILE`` writes each as one JSON line. The host follows the leader's
status topic and prints a line on every change of state, and the chain and DH table each
time the robot is (re)configured.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from modbot.agents import MessageTap, Platform
from modbot.agents.clock import run_realtime
from modbot.agents.tap import TapRecord
from modbot.agents.yellow_pages import YellowPages
from modbot.errors import ModbotError
from modbot.mechatronic import names
from modbot.mechatronic.leader import WORKSPACE_SAMPLES
from modbot.mechatronic.telemetry import RobotStatus
from modbot.model import load
from modbot.model.examples import EXAMPLES, example_path
from modbot.model.summary import workspace_bounds
from modbot.runtime.hosted_leader import HostedLeader
from modbot.runtime.network import NetworkOptions, wait_for_signal
from modbot.runtime.realtime import raise_io_weight


@dataclass(frozen=True)
class LeaderHostOptions:
    """What `modbot leader` was asked to run."""

    network: NetworkOptions
    robot: str = names.DEFAULT_ROBOT
    line: str = names.DEFAULT_LINE
    host: str = "pc"
    base: str = "base-floor"
    effector: str = "suction-flat"
    controller: str = "ct"
    telemetry_timeout_s: float = 1.0
    tap_file: Path | None = None
    world_timeout_s: float = 1.0


def warm_up_model() -> None:
    """Recognise the shipped example robots once, so that the model's compiled kernels
    (numba caches, pinocchio models) are loaded before the first self-configuration rather
    than during it — measured: 0.8 s of the first configuration on 2 busy cores, against
    30–50 ms warm. Does nothing when the examples are not installed."""
    try:
        paths = [example_path(name) for name in EXAMPLES]
    except ModbotError:
        return
    for path in paths:
        workspace_bounds(load(path), WORKSPACE_SAMPLES)


async def start_leader_host(options: LeaderHostOptions, platform: Platform) -> HostedLeader:
    """Start the yellow pages and the coalition leader on ``platform`` (started)."""
    await platform.add_agent(YellowPages(names.YELLOW_PAGES, area=names.line_area(options.line)))
    leader = HostedLeader(
        options.robot,
        line=options.line,
        base=options.base,
        effector=options.effector,
        controller=options.controller,
        telemetry_timeout_s=options.telemetry_timeout_s,
        world_timeout_s=options.world_timeout_s,
    )
    await platform.add_agent(leader)
    return leader


def describe_status(status: RobotStatus, *, with_model: bool) -> list[str]:
    """The lines the leader host prints for a status: its state, its last task's outcome,
    and (``with_model``) the chain and DH table of the configured robot."""
    modules = ", ".join(f"{m.id} ({m.state})" for m in status.modules) or "none"
    lines = [f"robot {status.robot}: {status.state}: {status.message} [modules: {modules}]"]
    if status.task is not None and status.task.state != "running":
        lines.append(
            f"  task {status.task.id} ({status.task.action}) {status.task.state}: "
            f"{status.task.message}"
        )
    if with_model and status.geometry is not None:
        chain = [m.id for m in sorted(status.modules, key=_joint_order) if m.joint is not None]
        took = status.configuration_ms
        lines.append(
            f"  configured as {status.geometry} {status.joint_types} robot, chain "
            f"{' → '.join(chain)}"
            + (f", in {took:.1f} ms" if took is not None else "")
            + f" (status at {status.time:.6f})"
        )
        lines.append("  DH   theta (deg)   d (m)      a (m)      alpha (deg)  joint")
        for i, row in enumerate(status.dh, start=1):
            lines.append(
                f"  {i:<4} {math.degrees(row.theta):11.2f}   {row.d:<9.4f}  {row.a:<9.4f}  "
                f"{math.degrees(row.alpha):11.2f}  {row.joint}"
            )
    return lines


def _joint_order(module: object) -> int:
    joint = getattr(module, "joint", None)
    return joint if isinstance(joint, int) else 1 << 30


async def _print_status_changes(platform: Platform, robot: str) -> None:
    subscription = platform.subscribe(names.robot_status_topic(robot), maxsize=64)
    shown: tuple[object, ...] = ()
    model: tuple[object, ...] = ()
    try:
        async for _, value in subscription:
            status = RobotStatus.from_json(value)
            task = status.task
            key = (
                status.state,
                status.message,
                tuple((m.id, m.state) for m in status.modules),
                None if task is None else (task.id, task.state),
            )
            configured = (status.geometry, status.configuration_ms, tuple(status.dh))
            new_model = status.state == "ready" and configured != model
            if key != shown or new_model:
                shown = key
                if new_model:
                    model = configured
                print("\n".join(describe_status(status, with_model=new_model)), flush=True)
    finally:
        subscription.close()


def _tap_writer(stream: IO[str]) -> object:
    def write(record: TapRecord) -> None:
        stream.write(json.dumps(record.to_json()) + "\n")

    return write


async def serve_leader(options: LeaderHostOptions) -> int:
    """Run the PC's agents until signalled; returns the exit status."""
    raise_io_weight()  # it supervises the modules' telemetry with a deadline
    tap = MessageTap()
    platform = Platform(
        names.check_name(options.host, "host"), options.network.transport(), tap=tap
    )
    stream = options.tap_file.open("w", encoding="utf-8") if options.tap_file else None
    if stream is not None:
        tap.listen(_tap_writer(stream))  # type: ignore[arg-type]
    await platform.start()
    printer = asyncio.create_task(_print_status_changes(platform, options.robot))
    try:
        await asyncio.to_thread(warm_up_model)
        leader = await start_leader_host(options, platform)
        endpoints = ", ".join(options.network.listen) or "an ephemeral port"
        print(
            f"modbot leader {options.robot}: ready: yellow pages {names.YELLOW_PAGES} (area "
            f"{names.line_area(options.line)}), leader {leader.name}, listening on {endpoints}",
            flush=True,
        )
        await wait_for_signal()
    finally:
        printer.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await printer
        await platform.stop()
        if stream is not None:
            stream.close()
    counts = tap.counts()
    print(f"modbot leader {options.robot}: stopped; messages seen: {counts}", flush=True)
    return 0


def run_leader(options: LeaderHostOptions) -> int:
    """The process entry point (blocking)."""
    return run_realtime(lambda clock: serve_leader(options))
