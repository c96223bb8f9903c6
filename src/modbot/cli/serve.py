"""`modbot serve`: the web dashboard, attached to a running platform over Zenoh.

The dashboard joins the platform's Zenoh network as a platform of its own (same key and
namespace), with its dashboard agent and a sniffer for the sequence view, and serves the
page on 127.0.0.1 unless ``--host`` says otherwise. For the in-process case study with the
dashboard, use ``modbot demo --ui``.
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from modbot.cli.observer import add_observer_arguments, observer_key, observer_transport


def register(subparsers: Any) -> None:
    from modbot.mechatronic.names import DEFAULT_ROBOT

    parser = subparsers.add_parser(
        "serve",
        help="serve the web dashboard of a running platform (over Zenoh)",
        description="Join a running platform's Zenoh network and serve the dashboard: "
        "modules and agents, structure, key-point task, tuning, live plots, messages.",
    )
    parser.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8765, help="port to bind (default 8765)")
    add_observer_arguments(parser)
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot to show (default robot1)")
    parser.add_argument(
        "--base", default="base-floor", help="catalogue type of the robot's base, as the leader's"
    )
    parser.add_argument(
        "--effector", default="suction-flat", help="catalogue type of the effector, as the leader's"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from modbot.agents import run_realtime

    key = observer_key(args)
    run_realtime(lambda clock: _serve(args, key))
    return 0


async def _serve(args: argparse.Namespace, key: Any) -> None:
    from modbot.agents import Platform
    from modbot.mechatronic.names import check_name
    from modbot.ui import DashboardServer, RobotRecogniser
    from modbot.ui.zenoh_sniffer import ZenohSniffer

    robot = check_name(args.robot, "robot")
    transport = observer_transport(args, key)
    platform = Platform(f"dashboard-{os.getpid()}", transport)
    await platform.start()
    server = DashboardServer(
        platform,
        robot=robot,
        recogniser=RobotRecogniser(base=args.base, effector=args.effector),
        host=args.host,
        port=args.port,
        agent_name=f"dashboard.{robot}@{platform.name}",
    )
    sniffer = ZenohSniffer(transport, server.agent)
    try:
        url = await server.start()
        sniffer.start()
        print(f"modbot serve: dashboard of {robot} on {url} (Ctrl-C stops)", flush=True)
        await server.wait()
    finally:
        sniffer.stop()
        await server.stop()
        await platform.stop()
