"""The case-study robot in real time on a thread of its own, with the dashboard's web app.

Server tests talk to the app through FastAPI's TestClient (its own thread and loop), the
way a browser would; the robot's agents and the dashboard agent run on this loop, so every
call crosses threads exactly as it may in production.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Coroutine
from typing import Any, TypeVar

from fastapi import FastAPI

from modbot.agents import WallClock
from modbot.mechatronic import names
from modbot.ui.agent import DashboardAgent
from modbot.ui.app import Dashboard, create_app
from modbot.ui.hub import Hub
from modbot.ui.live import LiveRobot, start_live_robot
from modbot.ui.security import AccessPolicy, new_token

T = TypeVar("T")


class RobotThread:
    """A `LiveRobot` plus a `DashboardAgent` on an event loop in a background thread."""

    def __init__(self) -> None:
        self.loop = asyncio.new_event_loop()
        self.thread = threading.Thread(target=self.loop.run_forever, name="robot", daemon=True)
        self.robot: LiveRobot | None = None
        self.agent: DashboardAgent | None = None
        self.app: FastAPI | None = None
        self.token = new_token()

    def start(self) -> RobotThread:
        self.thread.start()
        self.call(self._start, timeout=60)
        return self

    async def _start(self) -> None:
        self.robot = await start_live_robot(WallClock())
        self.agent = DashboardAgent(
            f"dashboard.{names.DEFAULT_ROBOT}",
            robot=names.DEFAULT_ROBOT,
            directory=names.YELLOW_PAGES,
            hub=Hub(),
            recogniser=self.robot.recogniser,
        )
        await self.robot.platform.add_agent(self.agent)
        self.app = create_app(
            Dashboard(self.agent, self.loop, self.robot.bench),
            AccessPolicy.for_bind("127.0.0.1", self.token),
        )

    def call(self, function: Callable[[], Coroutine[Any, Any, T]], timeout: float = 30) -> T:
        """Run ``function()`` on the robot's loop and wait for its result."""
        return asyncio.run_coroutine_threadsafe(function(), self.loop).result(timeout)

    def stop(self) -> None:
        async def shutdown() -> None:
            if self.agent is not None:
                await self.agent.delete()
            if self.robot is not None:
                await self.robot.stop()

        try:
            self.call(shutdown, timeout=30)
        finally:
            self.loop.call_soon_threadsafe(self.loop.stop)
            self.thread.join(10)


def wait_until(condition: Callable[[], bool], timeout: float, what: str) -> float:
    """Poll ``condition`` (bounded in time); returns how long it took, fails naming ``what``."""
    begun = time.monotonic()
    while not condition():
        if time.monotonic() - begun > timeout:
            raise AssertionError(f"{what} did not happen within {timeout} s")
        time.sleep(0.02)
    return time.monotonic() - begun
