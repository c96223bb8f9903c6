"""Bounded message queues with template-matching waiters, cheaper than `asyncio.Queue`.

A message for which a waiter is already waiting goes straight to that waiter; otherwise it
is queued. A full queue drops the new message and counts it: a flood must never block the
sender or grow memory without bound.
"""

from __future__ import annotations

import asyncio
import logging
from collections import deque

from modbot.agents.message import AclMessage
from modbot.agents.template import MessageTemplate

logger = logging.getLogger(__name__)

#: A full mailbox logs its first drop and then one in this many.
_LOG_EVERY = 1000


class Mailbox:
    """Queued messages of one agent or behaviour, taken by template, oldest first."""

    __slots__ = ("_messages", "_waiters", "capacity", "dropped", "owner")

    def __init__(self, owner: str, capacity: int = 10_000) -> None:
        self.owner = owner
        self.capacity = capacity
        self.dropped = 0
        self._messages: deque[AclMessage] = deque()
        self._waiters: list[tuple[MessageTemplate | None, asyncio.Future[AclMessage]]] = []

    def __len__(self) -> int:
        return len(self._messages)

    def put(self, message: AclMessage) -> None:
        """Hand ``message`` to the first waiter it matches, else queue it (or drop it if full)."""
        for index, (template, future) in enumerate(self._waiters):
            if future.done():
                continue
            if template is None or template.match(message):
                del self._waiters[index]
                future.set_result(message)
                return
        if len(self._messages) >= self.capacity:
            self.dropped += 1
            if self.dropped % _LOG_EVERY == 1:
                logger.warning(
                    "%s: mailbox full (%d messages), dropped %s (%d dropped so far)",
                    self.owner,
                    self.capacity,
                    message.describe(),
                    self.dropped,
                )
            return
        self._messages.append(message)

    def take(self, template: MessageTemplate | None = None) -> AclMessage | None:
        """Remove and return the oldest queued message matching ``template``, if any."""
        messages = self._messages
        if template is None:
            return messages.popleft() if messages else None
        for index, message in enumerate(messages):
            if template.match(message):
                del messages[index]
                return message
        return None

    async def get(
        self,
        loop: asyncio.AbstractEventLoop,
        template: MessageTemplate | None = None,
        timeout: float | None = None,
    ) -> AclMessage | None:
        """The next matching message, waiting at most ``timeout`` s (None: forever)."""
        message = self.take(template)
        if message is not None or timeout == 0:
            return message
        future: asyncio.Future[AclMessage] = loop.create_future()
        entry = (template, future)
        self._waiters.append(entry)
        handle = loop.call_later(timeout, _expire, future) if timeout is not None else None
        try:
            return await future
        except TimeoutError:
            return None
        finally:
            if handle is not None:
                handle.cancel()
            if entry in self._waiters:
                self._waiters.remove(entry)

    def has_waiter(self) -> bool:
        """Whether someone is waiting on this mailbox right now."""
        return any(not f.done() for _, f in self._waiters)


def _expire(future: asyncio.Future[AclMessage]) -> None:
    if not future.done():
        future.set_exception(TimeoutError())
