"""The one wire encoding of an ACL message: a UTF-8 JSON object checked against a schema.

Field names are FIPA's (``conversation-id``, ``reply-with``...). Decoding parses with
pydantic-core's JSON parser and checks every field's type (unknown fields and unknown
performatives are errors), so a malformed message is rejected in one place with a message
naming the bad field. (A pydantic model did the same checks at 6× the cost; this sits on
the hot path of every remote message.) When the
sender can still be read, `MalformedMessage` carries it so the platform can answer
``not-understood``.
"""

from __future__ import annotations

from typing import Any

import pydantic_core

from modbot.agents.aid import AgentId, as_agent_id
from modbot.agents.errors import InvalidAgentId, MessageError
from modbot.agents.message import AclMessage, Performative, check_json_content

#: Version of the envelope; bumped on incompatible changes.
WIRE_VERSION = 1


class MalformedMessage(MessageError):
    """Bytes that are not a valid ACL message; ``sender`` etc. are filled when readable."""

    def __init__(
        self,
        message: str,
        *,
        sender: AgentId | None = None,
        reply_with: str | None = None,
        conversation_id: str | None = None,
        protocol: str | None = None,
    ) -> None:
        super().__init__(message)
        self.sender = sender
        self.reply_with = reply_with
        self.conversation_id = conversation_id
        self.protocol = protocol


_OPTIONAL_TEXT = (
    "language",
    "ontology",
    "protocol",
    "conversation-id",
    "reply-with",
    "in-reply-to",
)
_FIELDS = frozenset(
    (
        "acl",
        "performative",
        "sender",
        "receivers",
        "content",
        "reply-by",
        "reply-to",
        *_OPTIONAL_TEXT,
    )
)
_PERFORMATIVES = {p.value: p for p in Performative}


def message_to_dict(message: AclMessage) -> dict[str, Any]:
    """The wire object of ``message`` (fields that are unset are left out)."""
    wire: dict[str, Any] = {
        "acl": WIRE_VERSION,
        "performative": message.performative.value,
        "sender": message.sender.name,
        "receivers": [r.name for r in message.receivers],
    }
    if message.content is not None:
        wire["content"] = message.content
    for key, value in (
        ("language", message.language),
        ("ontology", message.ontology),
        ("protocol", message.protocol),
        ("conversation-id", message.conversation_id),
        ("reply-with", message.reply_with),
        ("in-reply-to", message.in_reply_to),
        ("reply-by", message.reply_by),
    ):
        if value is not None:
            wire[key] = value
    if message.reply_to:
        wire["reply-to"] = [r.name for r in message.reply_to]
    return wire


def encode_message(message: AclMessage, *, check: bool = True) -> bytes:
    """UTF-8 JSON bytes of ``message``; raises `MessageError` for non-JSON content.

    ``check=False`` skips the content check when the platform already made it at send time.
    """
    if check:
        check_json_content(message.content, f"message {message.describe()}: content")
    return pydantic_core.to_json(message_to_dict(message))


def decode_message(data: bytes) -> AclMessage:
    """The message in ``data``; raises `MalformedMessage` naming what is wrong."""
    try:
        wire = pydantic_core.from_json(data)
    except ValueError as error:
        raise MalformedMessage(f"malformed ACL message: not JSON ({error})") from None
    if type(wire) is not dict:
        raise MalformedMessage("malformed ACL message: expected a JSON object")
    try:
        return _from_wire(wire)
    except (MessageError, InvalidAgentId) as error:
        raise _malformed(wire, f"malformed ACL message: {error}") from None


def _from_wire(wire: dict[str, Any]) -> AclMessage:
    unknown = wire.keys() - _FIELDS
    if unknown:
        raise MessageError(f"unknown fields {sorted(unknown)}")
    if wire.get("acl") != WIRE_VERSION:
        raise MessageError(f"acl: version {wire.get('acl')!r}, expected {WIRE_VERSION}")
    act = _PERFORMATIVES.get(wire.get("performative"))  # type: ignore[arg-type]
    if act is None:
        raise MessageError(f"performative: {wire.get('performative')!r} is not a FIPA act")
    sender = wire.get("sender")
    receivers = wire.get("receivers")
    if type(sender) is not str:
        raise MessageError("sender: expected an agent name")
    if type(receivers) is not list or not receivers or any(type(r) is not str for r in receivers):
        raise MessageError("receivers: expected a non-empty list of agent names")
    for key in _OPTIONAL_TEXT:
        value = wire.get(key)
        if value is not None and type(value) is not str:
            raise MessageError(f"{key}: expected a string, got {value!r}")
    reply_by = wire.get("reply-by")
    if reply_by is not None and type(reply_by) not in (int, float):
        raise MessageError(f"reply-by: expected a time in seconds, got {reply_by!r}")
    reply_to = wire.get("reply-to", [])
    if type(reply_to) is not list or any(type(r) is not str for r in reply_to):
        raise MessageError("reply-to: expected a list of agent names")
    return AclMessage(
        act,
        as_agent_id(sender),
        tuple(as_agent_id(r) for r in receivers),
        wire.get("content"),
        language=wire.get("language"),
        ontology=wire.get("ontology"),
        protocol=wire.get("protocol"),
        conversation_id=wire.get("conversation-id"),
        reply_with=wire.get("reply-with"),
        in_reply_to=wire.get("in-reply-to"),
        reply_by=float(reply_by) if reply_by is not None else None,
        reply_to=tuple(as_agent_id(r) for r in reply_to),
    )


def _malformed(raw: dict[str, Any], reason: str) -> MalformedMessage:
    """Salvage the reply fields of a bad message so its sender can be told."""
    try:
        sender = AgentId(raw["sender"]) if isinstance(raw.get("sender"), str) else None
    except InvalidAgentId:
        sender = None

    def text(key: str) -> str | None:
        value = raw.get(key)
        return value if isinstance(value, str) else None

    return MalformedMessage(
        reason,
        sender=sender,
        reply_with=text("reply-with"),
        conversation_id=text("conversation-id"),
        protocol=text("protocol"),
    )
