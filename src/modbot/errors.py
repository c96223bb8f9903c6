"""The one exception family a user of modbot needs to catch.

Every failure caused by the user's input (a bad catalogue file, an impossible assembly, an
unreachable key point, a malformed message) is a `ModbotError` subclass whose message names
the offending item and what was expected. The CLI turns these into a one-line error and a
non-zero exit status instead of a traceback.
"""


class ModbotError(Exception):
    """Base class of every error modbot raises for bad input or an impossible request."""
