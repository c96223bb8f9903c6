"""FIPA ACL messages: the one thing agents exchange, on every transport.

A message is a plain value (slots dataclass) so building one costs about a microsecond: the
in-process transport hands the very object to the receiver, Zenoh encodes it with
`modbot.agents.wire`. Treat a received message and its content as read-only: several local
receivers may share one object.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Any

from modbot.agents.aid import AgentId, as_agent_id
from modbot.agents.errors import MessageError

#: What ``content`` may hold: anything `json.dumps` writes without help.
JSONValue = Any


class Performative(StrEnum):
    """The FIPA communicative acts (FIPA SC00037J), spelled as on the wire."""

    ACCEPT_PROPOSAL = "accept-proposal"
    AGREE = "agree"
    CANCEL = "cancel"
    CFP = "cfp"
    CONFIRM = "confirm"
    DISCONFIRM = "disconfirm"
    FAILURE = "failure"
    INFORM = "inform"
    INFORM_IF = "inform-if"
    INFORM_REF = "inform-ref"
    NOT_UNDERSTOOD = "not-understood"
    PROPAGATE = "propagate"
    PROPOSE = "propose"
    PROXY = "proxy"
    QUERY_IF = "query-if"
    QUERY_REF = "query-ref"
    REFUSE = "refuse"
    REJECT_PROPOSAL = "reject-proposal"
    REQUEST = "request"
    REQUEST_WHEN = "request-when"
    REQUEST_WHENEVER = "request-whenever"
    SUBSCRIBE = "subscribe"


_MAX_DEPTH = 64


def check_json_content(value: JSONValue, where: str = "content") -> None:
    """Raise `MessageError` unless ``value`` is plain JSON (dict/list/str/int/float/bool/None).

    Checked at send time on every transport so code that works in-process also works over
    Zenoh. Exact types are required (a numpy float is refused even though it subclasses
    float) because the wire must not depend on which library produced a number.
    """
    problem = _problem(value, 0)
    if problem is not None:
        path, reason = problem
        raise MessageError(f"{where}{''.join(reversed(path))}: {reason}")


_SCALARS = frozenset((str, int, bool, type(None)))

#: Where in the content the first non-JSON value sits (innermost step first), and why.
_Problem = tuple[list[str], str]


def _problem(value: JSONValue, depth: int) -> _Problem | None:
    """The first non-JSON value under ``value``, or None.

    The path is built only on the way back from a failure, so valid content — every message
    sent — costs no string formatting.
    """
    kind = type(value)
    if kind in _SCALARS:
        return None
    if kind is float:
        if math.isfinite(value):
            return None
        return [], f"{value!r} is not JSON (JSON has no NaN or Infinity)"
    if depth >= _MAX_DEPTH:
        return [], f"nested deeper than {_MAX_DEPTH} levels"
    if kind is dict:
        for key, item in value.items():
            if type(key) is not str:
                return [], f"key {key!r} is not a string (JSON keys are)"
            if type(item) not in _SCALARS and (problem := _problem(item, depth + 1)):
                problem[0].append(f".{key}")
                return problem
        return None
    if kind is list or kind is tuple:
        for index, item in enumerate(value):
            if type(item) not in _SCALARS and (problem := _problem(item, depth + 1)):
                problem[0].append(f"[{index}]")
                return problem
        return None
    hint = (
        " (convert numpy values with .tolist() / float())"
        if kind.__module__.startswith("numpy")
        else ""
    )
    return [], (
        f"a {kind.__module__}.{kind.__qualname__} is not JSON-serializable; expected "
        f"dict, list, str, int, float, bool or None{hint}"
    )


@dataclass(slots=True)
class AclMessage:
    """One FIPA ACL message.

    ``reply_by`` is an absolute time on the platform `Clock` (wall-clock seconds since the
    epoch over Zenoh, virtual seconds in simulation). ``reply_with`` / ``in_reply_to`` link a
    reply to the message it answers; ``conversation_id`` groups a whole protocol run.
    """

    performative: Performative
    sender: AgentId
    receivers: tuple[AgentId, ...]
    content: JSONValue = None
    language: str | None = "json"
    ontology: str | None = None
    protocol: str | None = None
    conversation_id: str | None = None
    reply_with: str | None = None
    in_reply_to: str | None = None
    reply_by: float | None = None
    reply_to: tuple[AgentId, ...] = field(default=())

    @classmethod
    def create(
        cls,
        performative: Performative | str,
        sender: AgentId | str,
        receivers: AgentId | str | tuple[AgentId | str, ...] | list[AgentId | str],
        content: JSONValue = None,
        **fields: Any,
    ) -> AclMessage:
        """Build a message from loose arguments (strings for names and performatives)."""
        if isinstance(receivers, (AgentId, str)):
            receivers = (receivers,)
        try:
            act = Performative(performative)
        except ValueError:
            raise MessageError(
                f"performative {performative!r}: expected one of "
                f"{', '.join(p.value for p in Performative)}"
            ) from None
        reply_to = tuple(as_agent_id(r) for r in fields.pop("reply_to", ()))
        return cls(
            act,
            as_agent_id(sender),
            tuple(as_agent_id(r) for r in receivers),
            content,
            reply_to=reply_to,
            **fields,
        )

    def reply(
        self,
        performative: Performative | str,
        content: JSONValue = None,
        *,
        sender: AgentId | None = None,
    ) -> AclMessage:
        """The answer to this message: receivers, protocol, conversation and in-reply-to filled.

        ``sender`` defaults to the only receiver; pass it when the message had several.
        """
        if sender is None:
            if len(self.receivers) != 1:
                raise MessageError(
                    f"reply to a message with {len(self.receivers)} receivers: pass sender="
                )
            sender = self.receivers[0]
        return AclMessage(
            performative if type(performative) is Performative else Performative(performative),
            sender,
            self.reply_to or (self.sender,),
            content,
            language=self.language,
            ontology=self.ontology,
            protocol=self.protocol,
            conversation_id=self.conversation_id,
            in_reply_to=self.reply_with,
        )

    def with_fields(self, **changes: Any) -> AclMessage:
        """A copy with some fields changed (messages are shared, so never mutate one)."""
        return replace(self, **changes)

    def describe(self) -> str:
        """One line for logs: performative, sender → receivers, protocol and conversation."""
        to = ",".join(r.name for r in self.receivers)
        extra = f" {self.protocol}" if self.protocol else ""
        conv = f" conv={self.conversation_id}" if self.conversation_id else ""
        return f"{self.performative.value} {self.sender.name}->{to}{extra}{conv}"
