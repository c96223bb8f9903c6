"""`modbot follow`: submit a key-point task to a running robot and report how it went.

The client joins the platform network with one agent, waits (bounded) for the robot's
leader to be ready, sends the key points as a FIPA Request for the leader's ``follow``
skill and waits for the final answer: ``inform`` with the per-joint tracking results, or
``failure`` with the reasons (rejected key points with their index, joint, module and
excess; the module lost during the motion).
"""

from __future__ import annotations

import asyncio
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

#: Seconds allowed beyond the trajectory's own duration (approach, lead, settling, replies).
TASK_MARGIN_S = 30.0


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
        status = await ask_until_answered(
            agent,
            leader,
            "status",
            {},
            deadline=deadline,
            hint=f"is `modbot leader --robot {robot}` running with the same platform key?",
        )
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
        duration = float(points.times[-1] - points.times[0]) if len(points.times) else 0.0
        try:
            outcome = await request_task(
                agent,
                names.leader_agent_name(request.robot),
                "follow",
                args,
                timeout=duration + TASK_MARGIN_S,
            )
        except RequestTimeout as error:
            raise RuntimeSetupError(f"robot {request.robot!r}: {error}") from None
        except ProtocolError as error:
            raise RuntimeSetupError(f"robot {request.robot!r}: {error.reason}") from None
        return outcome, status
    finally:
        await platform.stop()


def run_follow(request: FollowRequest) -> tuple[TaskOutcome, dict[str, Any]]:
    """The blocking entry point of `modbot follow`."""
    return run_realtime(lambda clock: submit_follow(request))
