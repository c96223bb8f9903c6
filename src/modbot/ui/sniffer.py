"""Message records for the sequence view (JADE's sniffer), kept short enough to stream.

A record carries who spoke to whom, the performative, protocol and conversation, the
action or topic the message is about, and a truncated rendering of its content: a follow
request holds a whole trajectory, which the sequence view needs only to name.
"""

from __future__ import annotations

import json
from collections import deque
from typing import Any

from modbot.agents.message import AclMessage

_SUMMARY_CHARS = 240
_RECENT = 256


def subject(content: Any) -> str:
    """The action or topic a message's content is about ("" when it names none)."""
    if isinstance(content, dict):
        for key in ("action", "topic"):
            value = content.get(key)
            if isinstance(value, str):
                return value
    return ""


def record_of(time: float, message: AclMessage) -> dict[str, Any]:
    """The sequence-view record of one message seen at ``time``."""
    text = json.dumps(message.content, separators=(",", ":"), default=str)
    if len(text) > _SUMMARY_CHARS:
        text = text[: _SUMMARY_CHARS - 1] + "…"
    return {
        "time": time,
        "performative": message.performative.value,
        "sender": message.sender.name,
        "receivers": [r.name for r in message.receivers],
        "protocol": message.protocol or "none",
        "conversation_id": message.conversation_id,
        "subject": subject(message.content),
        "content": text,
    }


def is_housekeeping(record: dict[str, Any]) -> bool:
    """Lease renewals and platform surveys (``describe`` to or from an ``ams`` agent)."""
    if record["subject"] == "renew":
        return True
    parties = [record["sender"], *record["receivers"]]
    return record["subject"] == "describe" and any(p.startswith("ams@") for p in parties)


class MessageLog:
    """The last ``maxlen`` records, deduplicated: a message seen leaving one platform and
    arriving at another is shown once. Housekeeping (lease renewals, a few per second per
    platform; platform surveys) is kept in a short log of its own, so hours of it never push
    a conversation out."""

    def __init__(self, maxlen: int = 2000, housekeeping: int = 200) -> None:
        self.records: deque[dict[str, Any]] = deque(maxlen=maxlen)
        self.housekeeping: deque[dict[str, Any]] = deque(maxlen=housekeeping)
        # The recent messages themselves (alive, so their ids cannot be reused meanwhile).
        self._recent: deque[AclMessage] = deque()
        self._recent_ids: set[int] = set()
        self.total = 0

    def add(self, time: float, message: AclMessage) -> dict[str, Any] | None:
        """Record ``message``; None when this very message was recorded already."""
        key = id(message)
        if key in self._recent_ids:
            return None
        if len(self._recent) >= _RECENT:
            self._recent_ids.discard(id(self._recent.popleft()))
        self._recent.append(message)
        self._recent_ids.add(key)
        record = record_of(time, message)
        self.total += 1
        record["seq"] = self.total
        record["housekeeping"] = is_housekeeping(record)
        (self.housekeeping if record["housekeeping"] else self.records).append(record)
        return record

    def platforms(self) -> set[str]:
        """The platforms whose ``ams`` agent sent a recorded message (its renewals)."""
        return {
            str(r["sender"])[len("ams@"):]
            for r in (*self.housekeeping, *self.records)
            if str(r["sender"]).startswith("ams@")
        }

    def select(
        self, protocol: str | None = None, agent: str | None = None, limit: int = 500
    ) -> list[dict[str, Any]]:
        """The newest ``limit`` records of a protocol and/or involving an agent, oldest first."""
        merged = sorted((*self.records, *self.housekeeping), key=lambda r: int(r["seq"]))
        found = [
            r
            for r in merged
            if (protocol is None or r["protocol"] == protocol)
            and (agent is None or r["sender"] == agent or agent in r["receivers"])
        ]
        return found[-limit:]
