"""Errors of the distributed runtime: a process that cannot be set up as asked."""

from modbot.errors import ModbotError


class RuntimeSetupError(ModbotError):
    """A distributed process was misconfigured (unknown module, bad endpoint, no world...)."""
