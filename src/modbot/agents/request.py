"""FIPA Request (SC00026H): initiator helper and the responder for an agent's skills.

Content convention: the request carries ``{"action": name, "args": {...}}``; ``inform``
carries ``{"action": name, "result": value}`` (inform-result, or inform-done with a null
result); ``refuse`` / ``failure`` / ``not-understood`` carry ``{"action", "reason"}``, and a
failure from an error with a ``details`` dict its details next to them, which the initiator
gets as `ProtocolError.details`.

The responder answers a sync skill with ``inform`` at once and an async skill with
``agree`` and later ``inform`` or ``failure`` (FIPA lets a responder skip ``agree`` when it
answers at once). Bad arguments or a busy exclusive skill → ``refuse``; an exception in
the skill → ``failure`` with the error; a request whose ``reply-by`` has passed is dropped
(its initiator has given up).
"""

from __future__ import annotations

import asyncio
import inspect
import logging
from typing import TYPE_CHECKING, Any

from modbot.agents.aid import AgentId, as_agent_id
from modbot.agents.errors import (
    MessageError,
    NotUnderstood,
    ProtocolError,
    RequestFailed,
    RequestRefused,
    RequestTimeout,
    SkillError,
)
from modbot.agents.message import AclMessage, JSONValue, Performative
from modbot.errors import ModbotError

if TYPE_CHECKING:
    from modbot.agents.agent import Agent
    from modbot.agents.skills import Skill

logger = logging.getLogger(__name__)

PROTOCOL = "fipa-request"

_FINAL = {
    Performative.INFORM,
    Performative.REFUSE,
    Performative.FAILURE,
    Performative.NOT_UNDERSTOOD,
}


async def request(
    agent: Agent,
    receiver: AgentId | str,
    action: str,
    args: dict[str, JSONValue] | None = None,
    *,
    timeout: float = 5.0,
    ontology: str | None = None,
) -> JSONValue:
    """Ask ``receiver`` to perform ``action`` and return the result it informs.

    Usable from a behaviour or from any coroutine on the platform's loop.
    """
    target = as_agent_id(receiver)
    clock = agent.clock
    loop = clock.loop
    token = agent.new_token()
    future: asyncio.Future[AclMessage] = loop.create_future()
    agreed = False

    def on_reply(message: AclMessage) -> None:
        nonlocal agreed
        if message.performative is Performative.AGREE:
            agreed = True
        elif message.performative in _FINAL and not future.done():
            future.set_result(message)

    agent.expect_replies(token, on_reply, immediate=True)
    message = AclMessage(
        Performative.REQUEST,
        agent.aid,
        (target,),
        {"action": action, "args": args if args is not None else {}},
        ontology=ontology,
        protocol=PROTOCOL,
        conversation_id=token,
        reply_with=token,
        reply_by=clock.now() + timeout,
    )
    handle = loop.call_later(timeout, _expire, future)
    try:
        agent.send(message)
        reply = await future
    except TimeoutError:
        stage = "agreed but sent no result" if agreed else "sent no answer"
        raise RequestTimeout(
            f"request {action!r} to {target}: {stage} within {timeout} s (silent, dead or "
            "unreachable responder)",
            receiver=target.name,
            action=action,
            reason="timeout",
        ) from None
    finally:
        handle.cancel()
        agent.forget_replies(token)
    return _outcome(reply, target, action)


def _outcome(reply: AclMessage, target: AgentId, action: str) -> JSONValue:
    content = reply.content if isinstance(reply.content, dict) else {}
    act = reply.performative
    if act is Performative.INFORM:
        return content.get("result")
    reason = str(content.get("reason", reply.content))
    details = {k: v for k, v in content.items() if k not in ("action", "reason")}
    error: type[ProtocolError] = {
        Performative.REFUSE: RequestRefused,
        Performative.FAILURE: RequestFailed,
        Performative.NOT_UNDERSTOOD: NotUnderstood,
    }.get(act, ProtocolError)
    raise error(
        f"request {action!r} to {target}: {act.value} ({reason})",
        receiver=target.name,
        action=action,
        reason=reason,
        details=details,
    )


def _expire(future: asyncio.Future[Any]) -> None:
    if not future.done():
        future.set_exception(TimeoutError())


def parse_action(message: AclMessage) -> tuple[str, dict[str, JSONValue]] | str:
    """``(action, args)`` of a request/cfp, or the reason it is not understood."""
    content = message.content
    if type(content) is not dict or type(content.get("action")) is not str:
        return "content must be an object {'action': <skill name>, 'args': {...}}"
    args = content.get("args", {})
    if type(args) is not dict:
        return f"'args' of action {content['action']!r} must be an object"
    return content["action"], args


def respond(agent: Agent, message: AclMessage) -> bool:
    """Answer a FIPA request for one of ``agent``'s skills; False leaves it to the mailbox.

    An agent with no skill at all leaves requests to its own behaviours.
    """
    if message.performative is not Performative.REQUEST or not agent.skills:
        return False
    parsed = parse_action(message)
    if isinstance(parsed, str):
        agent.reply(message, Performative.NOT_UNDERSTOOD, {"action": None, "reason": parsed})
        return True
    action, args = parsed
    skill = agent.skills.get(action)
    if skill is None:
        agent.reply(
            message,
            Performative.NOT_UNDERSTOOD,
            {
                "action": action,
                "reason": f"agent {agent.name} has no skill {action!r}; it offers "
                f"{sorted(agent.skills)}",
            },
        )
        return True
    if message.reply_by is not None and agent.clock.now() > message.reply_by:
        logger.info("%s: dropped late %s (reply-by passed)", agent.name, message.describe())
        return True
    run_skill(agent, message, skill, action, args)
    return True


def run_skill(
    agent: Agent,
    message: AclMessage,
    skill: Skill,
    action: str,
    args: dict[str, JSONValue],
    *,
    agree: bool = True,
) -> None:
    """Execute ``skill`` for ``message`` and send the protocol's answers.

    ``agree`` sends FIPA's ``agree`` before a long (async) skill; Contract Net has none.
    """
    if skill.busy():
        agent.reply(message, Performative.REFUSE, {"action": action, "reason": "busy"})
        return
    try:
        skill.validate(args)
    except SkillError as error:
        agent.reply(message, Performative.REFUSE, {"action": action, "reason": str(error)})
        return
    skill.active += 1
    try:
        outcome = skill.start(agent, args)
    except Exception as error:
        skill.active -= 1
        _fail(agent, message, action, error)
        return
    if not inspect.isawaitable(outcome):
        skill.active -= 1
        _inform(agent, message, action, outcome)
        return
    if agree:
        agent.reply(message, Performative.AGREE, {"action": action})
    agent.spawn(_finish(agent, message, skill, action, outcome), name=f"skill {action}")


async def _finish(
    agent: Agent, message: AclMessage, skill: Skill, action: str, outcome: Any
) -> None:
    try:
        result = await outcome
    except asyncio.CancelledError:
        raise
    except Exception as error:
        _fail(agent, message, action, error)
        return
    finally:
        skill.active -= 1
    _inform(agent, message, action, result)


def _inform(agent: Agent, message: AclMessage, action: str, result: JSONValue) -> None:
    try:
        agent.reply(message, Performative.INFORM, {"action": action, "result": result})
    except MessageError as error:
        _fail(agent, message, action, MessageError(f"result of skill {action}: {error}"))


def failure_content(action: str, error: BaseException) -> dict[str, JSONValue]:
    """The content of a ``failure`` for ``error``.

    A `ModbotError` that carries a ``details`` dict (such as a robot's `TaskFailed`) sends
    it along, with its message as the reason: failure data travels in the generic protocol.
    """
    details = getattr(error, "details", None)
    if isinstance(error, ModbotError) and isinstance(details, dict):
        return {**details, "action": action, "reason": str(error)}
    return {"action": action, "reason": f"{type(error).__name__}: {error}"}


def _fail(agent: Agent, message: AclMessage, action: str, error: BaseException) -> None:
    logger.info("%s: skill %s failed: %s: %s", agent.name, action, type(error).__name__, error)
    agent.reply(message, Performative.FAILURE, failure_content(action, error))
