"""`modbot leader`: the PC of a distributed robot (yellow pages, coalition leader, tap).

It listens for the other processes (by default on tcp/127.0.0.1:7447), recognises the
robot from the modules that register, prints its chain and DH table, and runs the tasks
`modbot follow` submits.
"""

from __future__ import annotations

import argparse
from typing import Any

from modbot.cli.world import add_network_arguments, network_options


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "leader",
        help="run the robot's yellow pages and coalition leader (the PC), over Zenoh",
        description="Host the yellow pages and the coalition leader of a distributed robot; "
        "print its chain and DH table whenever it (re)configures.",
    )
    add_network_arguments(parser, listener=True)
    parser.add_argument("--line", default="line", help="production line area (default line)")
    parser.add_argument("--host", default="pc", help="this computer's name (default pc)")
    parser.add_argument(
        "--base", default="base-floor", help="catalogue type of the base (modules cannot sense it)"
    )
    parser.add_argument(
        "--effector", default="suction-flat", help="catalogue type of the end effector"
    )
    parser.add_argument("--controller", choices=("pid", "pva", "smc", "ct"), default="ct")
    parser.add_argument(
        "--telemetry-timeout",
        type=float,
        default=1.0,
        metavar="S",
        help="a module whose telemetry is silent this long during a task is lost (default "
        "1 s; a module whose process dies is noticed sooner, by its vanished presence)",
    )
    parser.add_argument("--tap", metavar="FILE", help="write every ACL message as a JSON line")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from modbot.runtime.leader_host import LeaderHostOptions, run_leader

    return run_leader(
        LeaderHostOptions(
            network=network_options(args, listener=True),
            robot=args.robot,
            line=args.line,
            host=args.host,
            base=args.base,
            effector=args.effector,
            controller=args.controller,
            telemetry_timeout_s=args.telemetry_timeout,
            tap_file=Path(args.tap) if args.tap else None,
        )
    )
