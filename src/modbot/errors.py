"""The one exception family a user of modbot needs to catch.

Every failure caused by the user's input (a bad catalogue file, an impossible assembly, an
unreachable key point, a malformed message) is a `ModbotError` subclass whose message names
the offending item and what was expected. The CLI turns these into a one-line error and a
non-zero exit status instead of a traceback.
"""


class ModbotError(Exception):
    """Base class of every error modbot raises for bad input or an impossible request."""


def shown_input(value: object, limit: int = 80) -> str:
    """A found value for a one-line error: its repr (so a newline shows as ``\\n``), cut
    to ``limit`` characters (a mistyped file can put a megabyte in one field)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"
