"""The message tap: every ACL message a platform sends or receives, for sequence diagrams.

Records are bounded (oldest dropped), counters are not. Listeners are called with each
record as it happens (the UI streams them); a listener that raises is removed.
"""

from __future__ import annotations

import logging
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass

from modbot.agents.message import AclMessage, JSONValue

logger = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class TapRecord:
    """One message as seen by the tap; ``direction`` is "out" (sent here) or "in"."""

    time: float
    direction: str
    message: AclMessage

    def to_json(self) -> dict[str, JSONValue]:
        """A JSON form for UIs and logs."""
        m = self.message
        return {
            "time": self.time,
            "direction": self.direction,
            "performative": m.performative.value,
            "sender": m.sender.name,
            "receivers": [r.name for r in m.receivers],
            "protocol": m.protocol,
            "conversation_id": m.conversation_id,
            "ontology": m.ontology,
            "content": m.content,
        }


class MessageTap:
    """Bounded record of messages plus counts per performative and per protocol."""

    def __init__(self, maxlen: int = 10_000) -> None:
        self.records: deque[TapRecord] = deque(maxlen=maxlen)
        self.by_performative: Counter[str] = Counter()
        self.by_protocol: Counter[str] = Counter()
        self.total = 0
        self._listeners: list[Callable[[TapRecord], None]] = []

    def record(self, time: float, direction: str, message: AclMessage) -> None:
        """Note one message (called by the platform)."""
        entry = TapRecord(time, direction, message)
        self.records.append(entry)
        self.total += 1
        self.by_performative[message.performative.value] += 1
        self.by_protocol[message.protocol or "none"] += 1
        for listener in list(self._listeners):
            try:
                listener(entry)
            except Exception:
                logger.exception("message tap listener raised; removed")
                self._listeners.remove(listener)

    def listen(self, listener: Callable[[TapRecord], None]) -> None:
        """Call ``listener(record)`` for every future message."""
        self._listeners.append(listener)

    def unlisten(self, listener: Callable[[TapRecord], None]) -> None:
        """Stop calling ``listener``."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    def conversation(self, conversation_id: str) -> list[TapRecord]:
        """The recorded messages of one conversation, in order."""
        return [r for r in self.records if r.message.conversation_id == conversation_id]

    def counts(self) -> dict[str, dict[str, int]]:
        """``{"performative": {...}, "protocol": {...}}`` counts since the tap started."""
        return {
            "performative": dict(self.by_performative),
            "protocol": dict(self.by_protocol),
        }
