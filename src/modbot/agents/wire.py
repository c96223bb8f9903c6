"""The one wire encoding of an ACL message: a UTF-8 JSON object checked against a schema.

Field names are FIPA's (``conversation-id``, ``reply-with``...). Decoding validates the
whole object with pydantic (unknown fields and unknown performatives are errors), so a
malformed message is rejected in one place with a message naming the bad field. When the
sender can still be read, `MalformedMessage` carries it so the platform can answer
``not-understood``.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from modbot.agents.aid import AgentId
from modbot.agents.errors import InvalidAgentId, MessageError
from modbot.agents.message import AclMessage, JSONValue, Performative, check_json_content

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


class _WireMessage(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True, frozen=True)

    acl: int = Field(ge=WIRE_VERSION, le=WIRE_VERSION)
    performative: Performative
    sender: str
    receivers: list[str] = Field(min_length=1)
    content: JSONValue = None
    language: str | None = None
    ontology: str | None = None
    protocol: str | None = None
    conversation_id: str | None = Field(default=None, alias="conversation-id")
    reply_with: str | None = Field(default=None, alias="reply-with")
    in_reply_to: str | None = Field(default=None, alias="in-reply-to")
    reply_by: float | None = Field(default=None, alias="reply-by")
    reply_to: list[str] = Field(default_factory=list, alias="reply-to")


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
    return json.dumps(message_to_dict(message), separators=(",", ":")).encode()


def decode_message(data: bytes) -> AclMessage:
    """The message in ``data``; raises `MalformedMessage` naming what is wrong."""
    try:
        wire = _WireMessage.model_validate_json(data)
    except ValidationError as error:
        raise _malformed(data, _explain(error)) from None
    try:
        return AclMessage(
            wire.performative,
            AgentId(wire.sender),
            tuple(AgentId(r) for r in wire.receivers),
            wire.content,
            language=wire.language,
            ontology=wire.ontology,
            protocol=wire.protocol,
            conversation_id=wire.conversation_id,
            reply_with=wire.reply_with,
            in_reply_to=wire.in_reply_to,
            reply_by=wire.reply_by,
            reply_to=tuple(AgentId(r) for r in wire.reply_to),
        )
    except InvalidAgentId as error:
        raise _malformed(data, str(error)) from None


def _explain(error: ValidationError) -> str:
    parts = []
    for item in error.errors()[:3]:
        where = ".".join(str(p) for p in item["loc"]) or "message"
        parts.append(f"{where}: {item['msg']}")
    return "malformed ACL message: " + "; ".join(parts)


def _malformed(data: bytes, reason: str) -> MalformedMessage:
    """Salvage the reply fields of a bad message so its sender can be told."""
    try:
        raw = json.loads(data)
    except (ValueError, UnicodeDecodeError):
        return MalformedMessage(reason)
    if not isinstance(raw, dict):
        return MalformedMessage(reason)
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
