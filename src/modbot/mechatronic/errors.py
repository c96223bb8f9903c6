"""Errors of the robot's agents, each naming the module, robot or task at fault."""

from __future__ import annotations

from typing import Any

from modbot.errors import ModbotError


class MechatronicError(ModbotError):
    """Base of every error raised by `modbot.mechatronic`."""


class InvalidName(MechatronicError):
    """A robot, line, module or host name that cannot be used in agent names and topics."""


class TelemetryError(MechatronicError):
    """A telemetry sample or robot status that does not fit its schema."""


class ModuleError(MechatronicError):
    """A module's agents cannot do what was asked (unknown type, no resource agent...)."""


class CellError(MechatronicError):
    """The simulated physical cell cannot do what was asked (unknown module, bad attach)."""


class TaskFailed(MechatronicError):
    """A robot task (follow, move, home) failed; ``details`` says why, as JSON.

    ``details`` travels in the FIPA failure's content next to the one-line reason, e.g.
    ``{"rejected_points": [...]}`` or ``{"module_id": "x", "lost_modules": ["x"]}``.
    """

    def __init__(self, message: str, details: dict[str, Any] | None = None) -> None:
        super().__init__(message)
        self.details: dict[str, Any] = dict(details or {})
