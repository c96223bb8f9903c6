"""`modbot ros --robot R`: the robot as ROS 2 topics over DDS, without a ROS installation.

Two ways to have a robot to bridge: ``--simulate`` runs the in-process robot of an example
(or ``--assembly``) in real time, as ``modbot demo --ui`` does; otherwise the bridge joins a
running platform's Zenoh network as an observer, like ``modbot serve``, and needs the
robot's ``--assembly`` file for its URDF. DDS stays on 127.0.0.1 without multicast unless
``--lan`` is given.
"""

from __future__ import annotations

import argparse
import asyncio
import os
from pathlib import Path
from typing import Any

from modbot.cli.observer import add_observer_arguments, observer_key, observer_transport


def register(subparsers: Any) -> None:
    from modbot.mechatronic.names import DEFAULT_ROBOT
    from modbot.ros.topics import DEFAULT_COMMAND_TOPIC, DEFAULT_STATUS_TOPIC

    parser = subparsers.add_parser(
        "ros",
        help="publish a running robot as ROS 2 topics over DDS (no ROS installation needed)",
        description="Bridge a robot to ROS 2: /joint_states, /robot_description (transient "
        "local), /tf, and JointTrajectory commands turned into follow tasks.",
    )
    parser.add_argument("--robot", default=DEFAULT_ROBOT, help="robot to bridge (default robot1)")
    parser.add_argument(
        "--simulate", action="store_true",
        help="run the robot here in real time (the example Cartesian robot unless --assembly)",
    )
    parser.add_argument("--assembly", metavar="TOML", help="the robot's assembly file (its URDF)")
    parser.add_argument("--domain", type=int, default=0, help="ROS_DOMAIN_ID (default 0)")
    parser.add_argument(
        "--lan", action="store_true",
        help="discover and talk on the LAN (default: 127.0.0.1 only, multicast off)",
    )
    parser.add_argument("--command-topic", default=DEFAULT_COMMAND_TOPIC,
                        help=f"JointTrajectory commands (default {DEFAULT_COMMAND_TOPIC})")
    parser.add_argument("--status-topic", default=DEFAULT_STATUS_TOPIC,
                        help=f"command outcomes (default {DEFAULT_STATUS_TOPIC})")
    parser.add_argument("--no-tf", action="store_true",
                        help="leave /tf to robot_state_publisher")
    add_observer_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from modbot.ros.bridge import BridgeOptions
    from modbot.ros.errors import BridgeError

    if not 0 <= args.domain <= 232:
        raise BridgeError(f"--domain must be a ROS domain id 0..232, got {args.domain}")
    for option, topic in (("--command-topic", args.command_topic),
                          ("--status-topic", args.status_topic)):
        if not topic.startswith("/") or " " in topic:
            raise BridgeError(f"{option} {topic!r}: expected a ROS topic name like /a/b")
    if not args.simulate and args.assembly is None:
        raise BridgeError("--assembly FILE is needed to bridge a robot over Zenoh "
                          "(or --simulate to run one here)")
    options = BridgeOptions(
        domain_id=args.domain, lan=args.lan, command_topic=args.command_topic,
        status_topic=args.status_topic, publish_tf=not args.no_tf,
    )
    asyncio.run(_simulated(args, options) if args.simulate else _attached(args, options))
    return 0


def _announce(args: argparse.Namespace, options: Any) -> None:
    where = "the LAN" if options.lan else "127.0.0.1 only"
    print(
        f"modbot ros: {args.robot} on ROS 2 domain {options.domain_id} ({where}): "
        f"/joint_states, /robot_description, /tf; JointTrajectory on {options.command_topic}, "
        f"outcomes on {options.status_topic} (Ctrl-C stops)",
        flush=True,
    )


async def _serve(bridge: Any, args: argparse.Namespace) -> None:
    await bridge.start()
    try:
        _announce(args, bridge.options)
        await asyncio.Event().wait()  # until Ctrl-C cancels us
    finally:
        await bridge.stop()


async def _simulated(args: argparse.Namespace, options: Any) -> None:
    from modbot.agents import WallClock
    from modbot.model.examples import example_path
    from modbot.ros.bridge import RosBridge
    from modbot.ui.live import start_live_robot

    assembly = Path(args.assembly) if args.assembly else example_path("cartesian_3dof")
    live = await start_live_robot(WallClock(), assembly=assembly)
    try:
        robot = live.handle.leader.robot
        assert robot is not None  # start_live_robot returns once the robot is configured
        bridge = RosBridge(live.platform, robot, robot_name=live.handle.robot, options=options)
        await _serve(bridge, args)
    finally:
        await live.stop()


async def _attached(args: argparse.Namespace, options: Any) -> None:
    from modbot.agents import Platform
    from modbot.model import load
    from modbot.ros.bridge import RosBridge

    robot = load(args.assembly)
    platform = Platform(f"ros-{os.getpid()}", observer_transport(args, observer_key(args)))
    await platform.start()
    try:
        await _serve(RosBridge(platform, robot, robot_name=args.robot, options=options), args)
    finally:
        await platform.stop()
