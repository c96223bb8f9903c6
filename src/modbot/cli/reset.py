"""`modbot reset`: clear the latched supervision faults of a running robot's modules.

A module that faulted (following error, missed deadlines, end-of-travel approach, a sensor
or driver fault) stays in its stop until someone who has looked at the machine resets it;
this is that explicit act. The command asks the robot's leader for its ``reset`` skill,
which resets every module of the robot and answers what each had latched. Exit status 0 when
the robot answered, 2 with the reason when it refused or could not be reached.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

from modbot.cli.world import add_network_arguments, network_options


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "reset",
        help="clear the latched supervision faults of a running robot's modules",
        description="Ask the robot's leader to reset every module's supervision; each "
        "module then holds where it is. Prints what each module had latched.",
    )
    add_network_arguments(parser, listener=False)
    parser.add_argument(
        "--wait", type=float, default=10.0, metavar="S",
        help="how long to wait for the leader to answer (default 10 s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


async def _reset(args: argparse.Namespace) -> Any:
    from modbot.agents import Agent, Platform
    from modbot.mechatronic import names
    from modbot.runtime.module_host import ask_until_answered

    platform = Platform(f"reset-{os.getpid()}", network_options(args, listener=False).transport())
    await platform.start()
    try:
        agent = await platform.add_agent(Agent(f"reset-client-{os.getpid()}"))
        return await ask_until_answered(
            agent,
            names.leader_agent_name(args.robot),
            "reset",
            {},
            deadline=time.monotonic() + args.wait,
            hint=f"is `modbot leader --robot {args.robot}` running with the same platform key?",
        )
    finally:
        await platform.stop()


def run(args: argparse.Namespace) -> int:
    from modbot.agents.clock import run_realtime

    result = run_realtime(lambda clock: _reset(args))
    if args.json:
        print(json.dumps({"robot": args.robot, **result}))
        return 0
    for module_id, cleared in sorted(result.get("modules", {}).items()):
        fault = cleared.get("cleared") if isinstance(cleared, dict) else None
        what = "no fault" if fault is None else f"cleared {fault['code']}: {fault['reason']}"
        print(f"module {module_id}: {what}; holds at {cleared.get('holding')}")
    return 0
