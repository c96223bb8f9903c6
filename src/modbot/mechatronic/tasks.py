"""FIPA Request for a robot's tasks: one task at a time, failures with their data.

A robot task that fails says more than a one-line reason, in a form a program can use:
which key points lie outside the workspace (index, point, joint, module, excess) or which
module was lost (`TaskFailed.details`). The generic protocol carries that
(`modbot.agents.request.failure_content` → `ProtocolError.details`); what is left here is
the leader's responder, which refuses a task while another runs or one that is too large,
and `request_task`, which turns the answer into a `TaskOutcome` instead of an exception.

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
    NotUnderstood,
    Performative,
    ProtocolError,
    RequestRefused,
    RequestTimeout,
)
from modbot.agents.message import JSONValue, check_json_content
from modbot.agents.request import PROTOCOL, failure_content, parse_action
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
            agent.reply(message, Performative.FAILURE, failure_content(action, error))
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
    try:
        result = await agent.request(leader, action, args, timeout=timeout)
    except RequestTimeout:
        raise
    except ProtocolError as error:
        return TaskOutcome(
            False,
            reason=error.reason,
            details=error.details,
            performative=_PERFORMATIVES.get(type(error), Performative.FAILURE).value,
        )
    return TaskOutcome(True, result, performative="inform")


_PERFORMATIVES: dict[type[ProtocolError], Performative] = {
    RequestRefused: Performative.REFUSE,
    NotUnderstood: Performative.NOT_UNDERSTOOD,
}
