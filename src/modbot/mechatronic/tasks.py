"""FIPA Request for a robot's tasks, whose failures carry their reasons as data.

The generic responder of `modbot.agents` answers a failed skill with a one-line reason. A
robot task that fails must say more, in a form a program can use: which key points lie
outside the workspace (index, point, joint, module, excess) or which module was lost. So the
leader claims the requests for its task skills with a behaviour and answers them here:
``agree``, then ``inform`` {action, result} or ``failure`` {action, reason, **details}
(`TaskFailed.details`). Callers that only read ``reason`` (the generic `Agent.request`)
still get the one-line message; `request_task` returns the details too.

A task's size is bounded before its handler sees it (`task_size_problem`): at most
`MAX_TASK_POINTS` key points and `MAX_TASK_BYTES` of arguments. Planning, inverse
kinematics and the modules' trajectories all grow with the points; without a bound one
signed 100,000-point request kept the leader busy long enough for modules' leases to expire.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import pydantic_core

from modbot.agents import (
    AclMessage,
    Agent,
    AgentId,
    CyclicBehaviour,
    MessageTemplate,
    Performative,
    RequestTimeout,
)
from modbot.agents.message import JSONValue, check_json_content
from modbot.agents.request import PROTOCOL, parse_action
from modbot.errors import ModbotError
from modbot.mechatronic.errors import TaskFailed

_log = logging.getLogger(__name__)

#: The most key points one task may have (the case study has 10).
MAX_TASK_POINTS = 1000
#: The largest a task's arguments may be, as JSON bytes.
MAX_TASK_BYTES = 256 * 1024


def task_size_problem(action: str, args: dict[str, Any]) -> str | None:
    """Why a task is too big to be parsed (naming the limit), or ``None``."""
    points = args.get("points")
    if isinstance(points, list) and len(points) > MAX_TASK_POINTS:
        return (
            f"task {action}: {len(points)} key points, the limit is {MAX_TASK_POINTS} "
            "(split the path into several tasks)"
        )
    size = len(pydantic_core.to_json(args))
    if size > MAX_TASK_BYTES:
        return f"task {action}: arguments of {size} bytes, the limit is {MAX_TASK_BYTES} bytes"
    return None

TaskHandler = Callable[..., Awaitable[JSONValue]]


def task_template(actions: frozenset[str]) -> MessageTemplate:
    """Requests whose action is one of ``actions``."""

    def wanted(message: AclMessage) -> bool:
        content = message.content
        return isinstance(content, dict) and content.get("action") in actions

    return MessageTemplate(
        performative=Performative.REQUEST, protocol=PROTOCOL, predicate=wanted
    )


class TaskResponder(CyclicBehaviour):
    """Answers requests for ``handlers`` (action → async function of the request's args).

    ``busy()`` returning a reason refuses a request at once (one task at a time).
    """

    def __init__(
        self,
        handlers: dict[str, TaskHandler],
        busy: Callable[[str], str | None],
    ) -> None:
        super().__init__("task responder")
        self.handlers = handlers
        self.busy = busy

    async def run(self) -> None:
        message = await self.receive()
        if message is None:
            return
        parsed = parse_action(message)
        agent = self.agent
        if isinstance(parsed, str):
            agent.reply(message, Performative.NOT_UNDERSTOOD, {"action": None, "reason": parsed})
            return
        action, args = parsed
        handler = self.handlers[action]
        reason = task_size_problem(action, args) or self.busy(action)
        if reason is not None:
            agent.reply(message, Performative.REFUSE, {"action": action, "reason": reason})
            return
        try:
            call = handler(**args)
        except TypeError as error:
            agent.reply(
                message,
                Performative.REFUSE,
                {"action": action, "reason": f"bad arguments for {action}: {error}"},
            )
            return
        agent.reply(message, Performative.AGREE, {"action": action})
        agent.spawn(self._answer(message, action, call), name=f"task {action}")

    async def _answer(self, message: AclMessage, action: str, call: Awaitable[JSONValue]) -> None:
        agent = self.agent
        try:
            result = await call
            check_json_content(result, f"result of task {action}")
        except asyncio.CancelledError:
            agent.reply(
                message, Performative.FAILURE, {"action": action, "reason": "leader stopped"}
            )
            raise
        except TaskFailed as error:
            agent.reply(
                message,
                Performative.FAILURE,
                {**error.details, "action": action, "reason": str(error)},
            )
            return
        except ModbotError as error:
            agent.reply(message, Performative.FAILURE, {"action": action, "reason": str(error)})
            return
        except Exception as error:
            _log.exception("%s: task %s raised", agent.name, action)
            agent.reply(
                message,
                Performative.FAILURE,
                {"action": action, "reason": f"{type(error).__name__}: {error}"},
            )
            return
        agent.reply(message, Performative.INFORM, {"action": action, "result": result})


@dataclass
class TaskOutcome:
    """What a robot answered to a task: the result, or the reason and its details."""

    ok: bool
    result: JSONValue = None
    reason: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    performative: str = ""


async def request_task(
    agent: Agent,
    leader: AgentId | str,
    action: str,
    args: dict[str, JSONValue] | None = None,
    *,
    timeout: float = 60.0,
) -> TaskOutcome:
    """Ask a robot's leader for a task and return its full answer (details of a failure too).

    Raises `RequestTimeout` when no final answer comes within ``timeout`` seconds.
    """
    target = leader if isinstance(leader, AgentId) else AgentId(leader)
    loop = agent.clock.loop
    token = agent.new_token()
    answer: asyncio.Future[AclMessage] = loop.create_future()

    def on_reply(message: AclMessage) -> None:
        if message.performative is not Performative.AGREE and not answer.done():
            answer.set_result(message)

    agent.expect_replies(token, on_reply)
    agent.send(
        AclMessage(
            Performative.REQUEST,
            agent.aid,
            (target,),
            {"action": action, "args": args if args is not None else {}},
            protocol=PROTOCOL,
            conversation_id=token,
            reply_with=token,
            reply_by=agent.clock.now() + timeout,
        )
    )
    try:
        reply = await asyncio.wait_for(answer, timeout)
    except TimeoutError:
        raise RequestTimeout(
            f"task {action!r} at {target}: no answer within {timeout} s",
            receiver=target.name,
            action=action,
            reason="timeout",
        ) from None
    finally:
        agent.forget_replies(token)
    content = reply.content if isinstance(reply.content, dict) else {}
    if reply.performative is Performative.INFORM:
        return TaskOutcome(True, content.get("result"), performative="inform")
    details = {k: v for k, v in content.items() if k not in ("action", "reason")}
    return TaskOutcome(
        False,
        reason=str(content.get("reason", reply.content)),
        details=details,
        performative=reply.performative.value,
    )
