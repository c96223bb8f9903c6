"""`modbot follow`: submit a key-point task to a running robot and report how it went.

The client joins the platform network with one agent, waits (bounded) for the robot's
leader to be ready, sends the key points as a FIPA Request for the leader's ``follow``
skill and waits for the final answer: ``inform`` with the per-joint tracking results, or
``failure`` with the reasons (rejected key points with their index, joint, module and
excess; the module lost during the motion).

The client never waits long on a leader that is gone: the leader must answer a first
``status`` within ``LEADER_TIMEOUT_S``, and while the task runs the client asks for the
leader's status every ``_LIVENESS_PERIOD_S``; when it has not answered for
``LEADER_TIMEOUT_S`` the client gives up naming the leader. So a task may take as long
as it needs (a lock-step run on a loaded machine is slower than real time) while a
vanished leader is noticed within seconds.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import time
from dataclasses import dataclass
from typing import Any

from modbot.agents import Agent, Platform, ProtocolError, RequestTimeout
from modbot.agents.clock import run_realtime
from modbot.mechatronic import names
from modbot.mechatronic.tasks import TaskOutcome, request_task
from modbot.motion.keypoints import KeyPoints
from modbot.runtime.errors import RuntimeSetupError
from modbot.runtime.module_host import ask_until_answered
from modbot.runtime.network import NetworkOptions

#: The longest a task may run (a safety net; a gone leader is noticed much sooner).
TASK_LIMIT_S = 3600.0

#: How long a client waits for a leader that does not answer at all, before giving up.
LEADER_TIMEOUT_S = 3.0
_LIVENESS_PERIOD_S = 0.5


class LeaderGone(RuntimeSetupError):
    """The robot's leader did not answer within `LEADER_TIMEOUT_S`."""


@dataclass(frozen=True)
class FollowRequest:
    """One follow task for robot ``robot``."""

    robot: str
    key_points: KeyPoints
    network: NetworkOptions
    spline: str = "clamped"
    controller: str | None = None
    rescale: bool = False
    wait_s: float = 30.0


async def wait_until_ready(agent: Agent, robot: str, wait_s: float) -> dict[str, Any]:
    """The leader's status once it reports ``ready`` (raises after ``wait_s`` seconds)."""
    leader = names.leader_agent_name(robot)
    deadline = time.monotonic() + wait_s
    status: dict[str, Any] = {}
    while time.monotonic() < deadline:
        try:
            status = await ask_until_answered(
                agent,
                leader,
                "status",
                {},
                deadline=min(deadline, time.monotonic() + LEADER_TIMEOUT_S),
                hint=f"is `modbot leader --robot {robot}` running with the same platform "
                f"key? (gave up after {min(wait_s, LEADER_TIMEOUT_S):g} s)",
            )
        except RuntimeSetupError as error:
            raise LeaderGone(str(error)) from None
        if status.get("state") == "ready":
            return status
        await asyncio.sleep(0.2)
    raise RuntimeSetupError(
        f"robot {robot!r} is not ready after {wait_s:g} s: {status.get('state')}: "
        f"{status.get('message', '')}"
    )


async def submit_follow(request: FollowRequest) -> tuple[TaskOutcome, dict[str, Any]]:
    """Send the task and return the leader's answer and its status before the task."""
    platform = Platform(f"client-{os.getpid()}", request.network.transport())
    await platform.start()
    try:
        agent = await platform.add_agent(Agent(f"follow-client-{os.getpid()}"))
        status = await wait_until_ready(agent, request.robot, request.wait_s)
        points = request.key_points
        args: dict[str, Any] = {
            "points": [[float(v) for v in row] for row in points.points],
            "times": [float(t) for t in points.times],
            "spline": request.spline,
            "rescale": request.rescale,
        }
        if request.controller is not None:
            args["controller"] = request.controller
        outcome = await run_task_watched(agent, request.robot, "follow", args)
        return outcome, status
    finally:
        await platform.stop()


async def run_task_watched(
    agent: Agent, robot: str, action: str, args: dict[str, Any]
) -> TaskOutcome:
    """Ask the leader of ``robot`` for a task and wait for its end, or for the leader to go.

    Raises `LeaderGone` when the leader stops answering status requests for
    `LEADER_TIMEOUT_S` while the task runs.
    """
    leader = names.leader_agent_name(robot)
    task = asyncio.create_task(request_task(agent, leader, action, args, timeout=TASK_LIMIT_S))
    answered = time.monotonic()
    try:
        while not task.done():
            await asyncio.wait({task}, timeout=_LIVENESS_PERIOD_S)
            if task.done():
                break
            try:
                await agent.request(leader, "status", {}, timeout=_LIVENESS_PERIOD_S * 2)
                answered = time.monotonic()
            except ProtocolError:
                silence = time.monotonic() - answered
                if silence > LEADER_TIMEOUT_S:
                    raise LeaderGone(
                        f"robot {robot!r}: its leader {leader} stopped answering during the "
                        f"task ({silence:.1f} s without an answer, limit {LEADER_TIMEOUT_S:g} s)"
                    ) from None
        try:
            return task.result()
        except RequestTimeout as error:
            raise RuntimeSetupError(f"robot {robot!r}: {error}") from None
        except ProtocolError as error:
            raise RuntimeSetupError(f"robot {robot!r}: {error.reason}") from None
    finally:
        if not task.done():
            task.cancel()
            with contextlib.suppress(BaseException):
                await task


def run_follow(request: FollowRequest) -> tuple[TaskOutcome, dict[str, Any]]:
    """The blocking entry point of `modbot follow`."""
    return run_realtime(lambda clock: submit_follow(request))
