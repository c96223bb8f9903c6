"""`modbot module --id M`: one module's computer in its own process.

It starts the module's distribution agent, which instantiates the module's resource agent
(reaching its joint in the `modbot world` process) and its controller (a 1 kHz real-time
loop) from serialized descriptions; both register with the robot's leader.
"""

from __future__ import annotations

import argparse
from typing import Any

from modbot.cli.world import add_network_arguments, add_realtime_argument, network_options


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "module",
        help="run one module's agents in its own process, over Zenoh",
        description="Start a module's distribution agent; it instantiates the module's "
        "resource agent and 1 kHz controller, which join the robot of `modbot leader`.",
    )
    parser.add_argument("--id", required=True, dest="module_id", help="the module's id, e.g. M1")
    add_network_arguments(parser, listener=False)
    parser.add_argument("--host", help="this computer's name (default <robot>-<id>)")
    parser.add_argument("--line", default="line", help="production line area (default line)")
    parser.add_argument(
        "--controller",
        choices=("pid", "pva", "smc", "ct"),
        default="ct",
        help="control law the module starts with (the leader may change it)",
    )
    parser.add_argument(
        "--startup-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="how long to wait for the world and the leader (default 30 s)",
    )
    add_realtime_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from modbot.runtime.module_host import ModuleHostOptions, run_module

    return run_module(
        ModuleHostOptions(
            module_id=args.module_id,
            network=network_options(args, listener=False),
            robot=args.robot,
            line=args.line,
            host=args.host,
            controller=args.controller,
            startup_timeout_s=args.startup_timeout,
            realtime_priority=args.realtime_priority or None,
        )
    )
