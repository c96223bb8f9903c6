"""`modbot world`: the simulated physical robot as its own process on the platform network.

It loads the true assembly, steps its world in real time (`WorldServer`), hosts the world
agent (`WorldAgent`: what each module's pins sense, the truth, test hooks) and publishes a
presence sample on the world's presence topic a few times a second. It prints one
``ready`` line when all of that runs and serves until SIGINT/SIGTERM.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
from dataclasses import dataclass
from pathlib import Path

from modbot.agents import Platform
from modbot.agents.clock import run_realtime
from modbot.mechatronic.names import check_name, world_presence_topic
from modbot.runtime.lockstep_world import LockstepWorldServer
from modbot.runtime.network import NetworkOptions, publishes_from_any_thread, wait_for_signal
from modbot.runtime.realtime import prepare_realtime_process
from modbot.runtime.remote_io import RemoteIo
from modbot.runtime.world_agent import WorldAgent, world_agent_name
from modbot.runtime.world_server import WorldServer

#: Presence samples per second on the world's presence topic.
PRESENCE_RATE_HZ = 5.0


@dataclass(frozen=True)
class WorldOptions:
    """What `modbot world` was asked to simulate."""

    file: Path
    robot: str
    network: NetworkOptions
    payload_kg: float = 0.0
    friction_scale: float = 1.0
    seed: int | None = None
    valve_timeout_s: float = 0.1
    realtime_priority: int | None = 50
    clock: str = "realtime"
    answer_timeout_s: float = 1.0
    #: Serve module j's I/O over Modbus TCP on 127.0.0.1:(P + j) (`modbot.runtime.remote_io`).
    modbus_base_port: int | None = None


async def announce_presence(server: WorldServer, platform: Platform, robot: str) -> None:
    """Publish the world's presence (and its clock mode) `PRESENCE_RATE_HZ` times a second."""
    topic = world_presence_topic(robot)
    while True:
        platform.publish(
            topic,
            {
                "robot": robot,
                "agent": world_agent_name(robot),
                "modules": list(server.modules),
                "pid": os.getpid(),
                "time": platform.clock.now(),
                "running": server.running,
                "clock": "lockstep" if isinstance(server, LockstepWorldServer) else "realtime",
            },
        )
        await asyncio.sleep(1.0 / PRESENCE_RATE_HZ)


async def serve_world(options: WorldOptions) -> int:
    """Run the world until signalled; returns the exit status."""
    from modbot.model import load

    prepare_realtime_process(options.realtime_priority)
    robot_name = check_name(options.robot, "robot")
    robot = load(options.file)
    knobs = {
        "payload_kg": options.payload_kg,
        "friction_scale": options.friction_scale,
        "noise_seed": options.seed,
        "valve_timeout_s": options.valve_timeout_s,
        "realtime_priority": options.realtime_priority,
    }
    server: WorldServer
    if options.clock == "lockstep":
        server = LockstepWorldServer(
            robot, robot_name, answer_timeout_s=options.answer_timeout_s, **knobs
        )
    else:
        server = WorldServer(robot, robot_name, **knobs)  # type: ignore[arg-type]
    platform = Platform(f"world-{robot_name}", options.network.transport())
    await platform.start()
    presence: asyncio.Task[None] | None = None
    remote_io: RemoteIo | None = None
    try:
        await platform.add_agent(WorldAgent(world_agent_name(robot_name), server))
        await server.start(platform, publish_from_loop_thread=publishes_from_any_thread(platform))
        if options.modbus_base_port is not None:
            remote_io = RemoteIo(server, options.modbus_base_port)
            await remote_io.start()
            ports = ", ".join(
                f"{m} on 127.0.0.1:{r.port}"
                for m, r in zip(server.modules, remote_io.servers, strict=True)
            )
            print(f"modbot world {robot_name}: Modbus TCP I/O: {ports}", flush=True)
        presence = asyncio.create_task(announce_presence(server, platform, robot_name))
        modules = ", ".join(server.modules)
        pace = (
            f"lock-step, {server.period_s * 1e3:g} ms ticks"
            if isinstance(server, LockstepWorldServer)
            else f"stepping at {1 / server.period_s:.0f} Hz"
        )
        print(
            f"modbot world {robot_name}: ready: {robot.geometry} robot, modules {modules}, "
            f"{pace}; agent {world_agent_name(robot_name)}",
            flush=True,
        )
        await wait_for_signal()
    finally:
        if presence is not None:
            presence.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await presence
        if remote_io is not None:
            await remote_io.stop()
        await server.stop()
        state = server.state()
        await platform.stop()
    loop = state["loop"]
    print(
        f"modbot world {robot_name}: stopped after {loop['ticks']} ticks, "
        f"{loop['missed_deadlines']} missed deadlines, "
        f"period error p99 {loop['lateness_p99_us']:.0f} µs",
        flush=True,
    )
    return 0


def run_world(options: WorldOptions) -> int:
    """The process entry point (blocking)."""
    return run_realtime(lambda clock: serve_world(options))
