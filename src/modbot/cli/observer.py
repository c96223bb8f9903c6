"""Options shared by the commands that join a running platform's Zenoh network as observers.

`modbot agents` and `modbot serve` both join as a short-lived platform of their own, so
they take the same endpoint, key, namespace and scouting options and open the same kind
of transport: defined once here so the two cannot drift apart.
"""

from __future__ import annotations

import argparse
from typing import Any

DEFAULT_CONNECT = "tcp/127.0.0.1:7447"


def add_observer_arguments(parser: argparse.ArgumentParser) -> None:
    """``--connect``, ``--key-file``, ``--namespace`` and ``--scout``."""
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help=f"Zenoh endpoint of a platform or router (default {DEFAULT_CONNECT})",
    )
    parser.add_argument(
        "--key-file", help="file holding the platform key (default: $MODBOT_PLATFORM_KEY)"
    )
    parser.add_argument("--namespace", default="modbot", help="Zenoh key prefix (default modbot)")
    parser.add_argument(
        "--scout", action="store_true", help="also find peers by multicast scouting (LAN only)"
    )


def connect_endpoints(args: argparse.Namespace) -> list[str]:
    """The endpoints to connect to: those given, else the default leader's."""
    return list(args.connect or [DEFAULT_CONNECT])


def observer_key(args: argparse.Namespace) -> Any:
    """The platform key from ``--key-file``, else from ``MODBOT_PLATFORM_KEY``."""
    from modbot.agents import PlatformKey

    return PlatformKey.from_file(args.key_file) if args.key_file else PlatformKey.from_env()


def observer_transport(args: argparse.Namespace, key: Any) -> Any:
    """A Zenoh transport that only connects (it listens nowhere), as the options ask."""
    from modbot.agents import ZenohTransport

    return ZenohTransport(
        key=key,
        listen=[],
        connect=connect_endpoints(args),
        scout=args.scout,
        namespace=args.namespace,
    )
