"""Run inside a fresh network namespace: two platforms find each other by multicast alone.

Started by test_zenoh_scouting.py under ``unshare -n`` (only ``lo`` exists there, so the
multicast scouting it enables cannot leave this machine). Prints one JSON line.
"""

from __future__ import annotations

import asyncio
import json

from modbot.agents import Agent, Platform, ProtocolError, native_skill
from modbot.agents.auth import PlatformKey
from modbot.agents.clock import WallClock, run_realtime
from modbot.agents.zenoh_transport import ZenohTransport

KEY = PlatformKey("scouting-test-key-0123456789")


class Calculator(Agent):
    @native_skill()
    def add(self, a: float, b: float) -> float:
        return a + b


async def main(clock: WallClock) -> None:
    found = Platform("found", ZenohTransport(key=KEY, scout=True))
    seeker = Platform("seeker", ZenohTransport(key=KEY, scout=True))
    await found.start()
    await seeker.start()
    await found.add_agent(Calculator("calc@found"))
    user = await seeker.add_agent(Agent("user@seeker"))
    result: object = None
    started = clock.now()
    while clock.now() - started < 10 and result is None:
        try:
            result = await user.request("calc@found", "add", {"a": 2, "b": 3}, timeout=0.5)
        except ProtocolError:
            await asyncio.sleep(0.1)
    print(json.dumps({"result": result, "seconds": round(clock.now() - started, 3)}), flush=True)
    await seeker.stop()
    await found.stop()


run_realtime(main)
