"""Exceptions of the agent platform, all `ModbotError`s so the CLI prints them as one line.

Each names the agent, message field, skill or expression at fault and what was expected, so
the caller can act on it without reading a traceback.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from modbot.errors import ModbotError


class AgentError(ModbotError):
    """Base of every error raised by `modbot.agents`."""


class InvalidAgentId(AgentError):
    """An agent name that cannot be used as an address (see `AgentId`)."""


class MessageError(AgentError):
    """A message that cannot be built, encoded or decoded (bad field, non-JSON content)."""


class AuthenticationError(AgentError):
    """A missing or unusable platform key."""


class LifecycleError(AgentError):
    """An illegal FIPA lifecycle transition (e.g. resuming an agent that is not suspended)."""


class PlatformError(AgentError):
    """A platform that cannot do what was asked (duplicate agent name, not started, ...)."""


class SimulationStalled(AgentError):
    """Simulated time cannot advance: every task waits and no timer is due (a deadlock)."""


class ProtocolError(AgentError):
    """An interaction protocol ended without the result the initiator asked for.

    Carries the receiver, the action and the reason so callers can log or branch on them
    (empty when not known), and ``details``: whatever else the answer's content carried
    next to its reason (e.g. the key points a robot rejected).
    """

    def __init__(
        self,
        message: str,
        *,
        receiver: str = "",
        action: str = "",
        reason: str = "",
        details: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(message)
        self.receiver = receiver
        self.action = action
        self.reason = reason
        self.details: dict[str, Any] = dict(details or {})


class RequestRefused(ProtocolError):
    """The responder answered `refuse` to a FIPA request."""


class RequestFailed(ProtocolError):
    """The responder agreed (or started) but answered `failure`."""


class NotUnderstood(ProtocolError):
    """The responder answered `not-understood` (unknown action, malformed content)."""


class RequestTimeout(ProtocolError):
    """No final answer before the deadline: a silent, dead or unreachable responder."""


class ContractNetFailed(ProtocolError):
    """A Contract Net round ended with no proposal accepted or the winner failed."""


class SkillError(AgentError):
    """A skill or skill document that is invalid, or a skill call with bad arguments."""


class ExpressionError(SkillError):
    """A decision expression outside the safe subset, or one that fails on its inputs."""


class DistributionError(AgentError):
    """An agent description the distribution agent cannot instantiate."""
