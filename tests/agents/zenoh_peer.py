"""A platform in its own OS process, for the multi-process Zenoh tests and the CLI test.

Run as ``python zenoh_peer.py ROLE --name NAME [--listen EP] [--connect EP] ...``; the key
comes from ``MODBOT_PLATFORM_KEY``. It prints ``READY`` once its agents run, then serves
until its standard input closes. Roles:

* ``module`` — a `Counter` agent ``counter@NAME`` publishing ``telemetry/NAME`` at 100 Hz,
  registered at ``--directory`` (when given) in ``--area``;
* ``host`` — a yellow-pages agent ``yp@NAME`` (area ``line``) and a registered counter;
* ``rogue`` — tries, with its own (wrong) key, to register ``evil@NAME`` at
  ``--directory`` and to make ``--target`` act; also sends forged unsigned messages;
  prints one JSON line of what happened and exits.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys

import zenoh

from modbot.agents import Agent, Platform, ProtocolError, TickerBehaviour, native_skill
from modbot.agents.clock import WallClock, run_realtime
from modbot.agents.wire import encode_message
from modbot.agents.yellow_pages import YellowPages
from modbot.agents.zenoh_transport import ZenohTransport


class Counter(Agent):
    """Adds numbers and counts how often it was made to act."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.calls = 0

    @native_skill(parameters={"kind": "adder"})
    def add(self, a: float, b: float) -> float:
        self.calls += 1
        return a + b

    @native_skill()
    def calls_made(self) -> int:
        return self.calls


class Telemetry(TickerBehaviour):
    async def on_tick(self) -> None:
        self.agent.platform.publish(f"telemetry/{self.agent.platform.name}", {"tick": self.ticks})


async def _wait_for_stdin_close() -> None:
    await asyncio.to_thread(sys.stdin.read)


async def serve(args: argparse.Namespace, clock: WallClock) -> None:
    transport = ZenohTransport(listen=args.listen, connect=args.connect)
    platform = Platform(args.name, transport)
    await platform.start()
    counter = await platform.add_agent(Counter(f"counter@{args.name}"))
    if args.role == "host":
        await platform.add_agent(YellowPages(f"yp@{args.name}", area="line"))
        await counter.yellow_pages(f"yp@{args.name}").register(["line/cell"])
    if args.role == "module":
        counter.add_behaviour(Telemetry(0.01))
        if args.directory:
            for _ in range(50):  # the directory's process may still be connecting
                try:
                    await counter.yellow_pages(args.directory).register(
                        [args.area], lease=args.lease
                    )
                    break
                except ProtocolError:
                    await asyncio.sleep(0.1)
    print("READY", flush=True)
    await _wait_for_stdin_close()
    await platform.stop()


async def rogue(args: argparse.Namespace, clock: WallClock) -> None:
    transport = ZenohTransport(listen=args.listen, connect=args.connect)
    platform = Platform(args.name, transport)
    await platform.start()
    evil = await platform.add_agent(Counter(f"evil@{args.name}"))
    await asyncio.sleep(0.3)
    outcome: dict[str, str] = {}
    try:
        await evil.yellow_pages(args.directory).register(["line"], timeout=0.5)
        outcome["register"] = "accepted"
    except ProtocolError as error:
        outcome["register"] = type(error).__name__
    try:
        await evil.request(args.target, "add", {"a": 1, "b": 2}, timeout=0.5)
        outcome["request"] = "answered"
    except ProtocolError as error:
        outcome["request"] = type(error).__name__
    # forged messages pretending to come from a member, without any tag or a bad one
    session = transport.session
    assert session is not None
    forged = evil.aid.name
    from modbot.agents import AclMessage

    message = AclMessage.create(
        "request",
        forged,
        args.target,
        {"action": "add", "args": {"a": 5, "b": 5}},
        protocol="fipa-request",
        reply_with="x",
    )
    key = f"modbot/acl/{args.target}"
    session.put(key, encode_message(message))
    session.put(key, encode_message(message), attachment=b"\0" * 32)
    session.put(
        f"modbot/acl/{args.directory}",
        encode_message(
            AclMessage.create(
                "request",
                forged,
                args.directory,
                {"action": "register", "args": {"registration": {"agent": forged}}},
                protocol="fipa-request",
            )
        ),
    )
    await asyncio.sleep(0.2)
    print(json.dumps(outcome), flush=True)
    await platform.stop()


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("role", choices=["module", "host", "rogue"])
    parser.add_argument("--name", required=True)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--directory", default="")
    parser.add_argument("--area", default="line")
    parser.add_argument("--lease", type=float, default=1.0)
    parser.add_argument("--target", default="")
    args = parser.parse_args()
    zenoh.init_log_from_env_or("error")
    if args.role == "rogue":
        run_realtime(lambda clock: rogue(args, clock))
    else:
        run_realtime(lambda clock: serve(args, clock))


if __name__ == "__main__":
    main()
