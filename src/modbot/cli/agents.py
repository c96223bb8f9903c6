"""`modbot agents`: list the agents, areas and skills of a running platform (over Zenoh).

It joins the Zenoh network as a short-lived platform of its own (same key and namespace),
finds every platform through the liveliness tokens of their ``ams@<platform>`` agents, asks
each to ``describe`` itself, and prints agents, states, skills and the areas of every
yellow-pages agent (``--json`` prints one JSON object instead).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import time
from typing import Any

from modbot.cli.observer import (
    add_observer_arguments,
    connect_endpoints,
    observer_key,
    observer_transport,
)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "agents",
        help="list the agents, areas and skills of a running platform",
        description="Join the platform's Zenoh network, ask every platform to describe "
        "itself and list its agents, their skills and the yellow-pages areas.",
    )
    add_observer_arguments(parser)
    parser.add_argument(
        "--wait", type=float, default=1.0, help="seconds to wait for platforms (default 1)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from modbot.agents import run_realtime

    key = observer_key(args)
    report = run_realtime(lambda clock: _survey(args, key))
    print(json.dumps(report, indent=2) if args.json else _as_text(report))
    return 0


async def _survey(args: argparse.Namespace, key: Any) -> dict[str, Any]:
    from modbot.agents import Agent, Platform, ProtocolError
    from modbot.errors import ModbotError

    connect = connect_endpoints(args)
    transport = observer_transport(args, key)
    platform = Platform(f"cli-{os.getpid()}", transport)
    await platform.start()
    try:
        asker = await platform.add_agent(Agent(f"cli@cli-{os.getpid()}"))
        names = await _platforms(transport, platform.ams_id.name, args.wait)
        if not names:
            raise ModbotError(
                f"no platform found at {', '.join(connect)} within {args.wait} s "
                "(is one running there, with the same namespace?)"
            )
        platforms, silent = [], []
        for name in sorted(names):
            try:
                platforms.append(await asker.request(name, "describe", timeout=args.wait + 1))
            except ProtocolError as error:
                silent.append({"agent": name, "reason": error.reason})
        if not platforms:
            raise ModbotError(
                f"{len(silent)} platform(s) found but none answered: wrong platform key? "
                f"({', '.join(s['agent'] for s in silent)})"
            )
        areas = {
            agent["name"]: agent["areas"]
            for described in platforms
            for agent in described["agents"]
            if "areas" in agent
        }
        return {"platforms": platforms, "areas": areas, "unanswered": silent}
    finally:
        await platform.stop()


async def _platforms(transport: Any, own: str, wait: float) -> set[str]:
    """Names of the ``ams`` agents seen, once the set stopped growing (or ``wait`` passed)."""
    deadline = time.monotonic() + wait
    seen: set[str] = set()
    stable_since = time.monotonic()
    while time.monotonic() < deadline:
        current = {n for n in transport.remote_agents if n.startswith("ams@") and n != own}
        if current != seen:
            seen, stable_since = current, time.monotonic()
        elif seen and time.monotonic() - stable_since > 0.2:
            break
        await asyncio.sleep(0.02)
    return seen


def _as_text(report: dict[str, Any]) -> str:
    lines = []
    for described in report["platforms"]:
        lines.append(
            f"platform {described['platform']} ({described['clock']} clock, "
            f"{len(described['agents'])} agents)"
        )
        for agent in described["agents"]:
            skills = ", ".join(s["name"] for s in agent["skills"]) or "-"
            lines.append(f"  {agent['name']:<32} {agent['class']:<20} {agent['state']:<9} {skills}")
    for directory, areas in report["areas"].items():
        lines.append(f"areas of {directory}:")
        for area, count in sorted(areas.items()):
            lines.append(f"  {area:<40} {count} agent(s)")
    for silent in report["unanswered"]:
        lines.append(f"no answer from {silent['agent']}: {silent['reason']}")
    return "\n".join(lines)
