"""Errors of the robot model layer, all `ModbotError`s so the CLI reports them in one line.

Each message names the offending item (file and key of a catalogue entry, id and port of a
module, index of a joint) and what was expected, so a user can fix the file or assembly.
"""

from __future__ import annotations

from modbot.errors import ModbotError


class CatalogueError(ModbotError):
    """A module type file is unreadable or a type in it is invalid."""


class AssemblyError(ModbotError):
    """An assembly cannot form a robot: every validation failure of an assembly is one."""


class UnreachableError(ModbotError):
    """An inverse-kinematics target lies outside the robot's workspace."""

    def __init__(self, message: str, distance: float) -> None:
        super().__init__(message)
        self.distance = distance
