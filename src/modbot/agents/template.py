"""Message templates: which messages a `receive` or a behaviour takes (JADE's MessageTemplate)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from modbot.agents.aid import AgentId, as_agent_id
from modbot.agents.message import AclMessage, Performative


@dataclass(frozen=True, slots=True)
class MessageTemplate:
    """Matches a message when every given field matches (unset fields match anything).

    ``performative`` may be one act or a set of acts. Combine templates with ``&``, ``|``
    and ``~``; ``predicate`` adds any test on the message (it must not raise).
    """

    performative: Performative | frozenset[Performative] | None = None
    sender: AgentId | None = None
    protocol: str | None = None
    conversation_id: str | None = None
    ontology: str | None = None
    in_reply_to: str | None = None
    predicate: Callable[[AclMessage], bool] | None = None

    @classmethod
    def of(
        cls,
        performative: Performative | str | set[Performative | str] | None = None,
        sender: AgentId | str | None = None,
        **fields: str | Callable[[AclMessage], bool] | None,
    ) -> MessageTemplate:
        """Build a template from loose arguments (strings for acts and names)."""
        act: Performative | frozenset[Performative] | None
        if isinstance(performative, set):
            act = frozenset(Performative(p) for p in performative)
        else:
            act = Performative(performative) if performative is not None else None
        who = as_agent_id(sender) if sender is not None else None
        return cls(act, who, **fields)  # type: ignore[arg-type]

    def match(self, message: AclMessage) -> bool:
        """Whether ``message`` fits this template."""
        act = self.performative
        if act is not None:
            if isinstance(act, frozenset):
                if message.performative not in act:
                    return False
            elif message.performative is not act:
                return False
        if self.sender is not None and message.sender != self.sender:
            return False
        if self.protocol is not None and message.protocol != self.protocol:
            return False
        if self.conversation_id is not None and message.conversation_id != self.conversation_id:
            return False
        if self.ontology is not None and message.ontology != self.ontology:
            return False
        if self.in_reply_to is not None and message.in_reply_to != self.in_reply_to:
            return False
        return self.predicate is None or self.predicate(message)

    def __and__(self, other: MessageTemplate) -> MessageTemplate:
        return MessageTemplate(predicate=lambda m: self.match(m) and other.match(m))

    def __or__(self, other: MessageTemplate) -> MessageTemplate:
        return MessageTemplate(predicate=lambda m: self.match(m) or other.match(m))

    def __invert__(self) -> MessageTemplate:
        return MessageTemplate(predicate=lambda m: not self.match(m))


#: A template that matches every message.
ANY_MESSAGE = MessageTemplate()
