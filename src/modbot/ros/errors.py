"""Errors of the ROS-side features (recordings, the DDS bridge), each naming what is wrong."""

from __future__ import annotations

from modbot.errors import ModbotError


class RosError(ModbotError):
    """Base of every error raised by `modbot.ros`."""


class RecordingError(RosError):
    """A recording that cannot be written or read back (bad path, format, or content)."""


class BridgeError(RosError):
    """The DDS bridge cannot start or cannot do what was asked."""
