"""The one way modbot reads a user's file: a regular file, UTF-8, of bounded size.

Every input file (catalogue and type files, assemblies, key-point tables, recordings) goes
through `read_text`, so that a careless path cannot hang or exhaust the process: a FIFO would
block a plain ``open`` forever and ``/dev/zero`` would be read until memory runs out, so only
regular files are read, opened without blocking and read to at most the limit. Bytes that are
not UTF-8 (a binary file, a spreadsheet saved as UTF-16) are one clear error, never a
`UnicodeDecodeError`. `read_toml` adds the TOML parse, with the parser's recursion on deeply
nested input turned into the same kind of error.

Errors are raised as the caller's own `ModbotError` subclass, so each layer keeps reporting
its failures under its own name (`CatalogueError`, `AssemblyError`, `TrajectoryError`, ...).
"""

from __future__ import annotations

import errno
import os
import stat
import tomllib
from pathlib import Path
from typing import Any

from modbot.errors import ModbotError

MIB = 1024 * 1024
# A catalogue or an assembly of the maximum chain length is a few hundred KB.
TOML_LIMIT_BYTES = 4 * MIB
# A key-point table of 100,000 rows is about 3 MB.
CSV_LIMIT_BYTES = 8 * MIB
# A telemetry recording of a long run at 1 kHz per joint is large.
RECORDING_LIMIT_BYTES = 512 * MIB

_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")
_UTF8_BOM = "\ufeff"


def read_text(
    path: str | Path,
    *,
    what: str,
    limit: int,
    error: type[ModbotError] = ModbotError,
) -> str:
    """The text of a regular UTF-8 file of at most ``limit`` bytes, or ``error`` naming it.

    ``what`` says what the file was expected to be ("assembly file", "key-point table"),
    so that the message tells the user what modbot was trying to read.
    """
    file = Path(path)
    try:
        descriptor = os.open(file, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as failure:
        raise error(f"{file}: cannot read {what}: {_reason(failure)}") from None
    except ValueError:  # a NUL character in the path
        raise error(f"cannot read {what} {str(file)!r}: the path contains a NUL character") \
            from None
    try:
        status = os.fstat(descriptor)
        if not stat.S_ISREG(status.st_mode):
            raise error(
                f"{file}: cannot read {what}: it is {_kind(status.st_mode)}, expected a "
                "regular file"
            )
        if status.st_size > limit:
            raise error(
                f"{file}: {what} is {status.st_size:,} bytes, more than the limit of "
                f"{limit:,} bytes"
            )
        with os.fdopen(descriptor, "rb", closefd=True) as stream:
            descriptor = -1
            data = stream.read(limit + 1)
    except OSError as failure:
        raise error(f"{file}: cannot read {what}: {_reason(failure)}") from None
    finally:
        if descriptor >= 0:
            os.close(descriptor)
    if len(data) > limit:  # the file grew while it was read
        raise error(f"{file}: {what} is more than the limit of {limit:,} bytes")
    return _decode(file, data, what, error)


def read_toml(
    path: str | Path,
    *,
    what: str,
    error: type[ModbotError] = ModbotError,
    limit: int = TOML_LIMIT_BYTES,
) -> dict[str, Any]:
    """A TOML file's document, read with `read_text`; syntax errors name the line."""
    text = read_text(path, what=what, limit=limit, error=error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as failure:
        raise error(f"{path}: not valid TOML: {failure}") from None
    except RecursionError:
        raise error(
            f"{path}: not valid TOML for a {what}: arrays or tables are nested too deeply"
        ) from None


def _decode(file: Path, data: bytes, what: str, error: type[ModbotError]) -> str:
    if data.startswith(_UTF16_BOMS):
        raise error(
            f"{file}: {what} is UTF-16 text, expected UTF-8; save it as UTF-8"
        )
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as failure:
        raise error(
            f"{file}: {what} is not UTF-8 text (byte 0x{data[failure.start]:02x} at offset "
            f"{failure.start}); expected a UTF-8 text file"
        ) from None
    if "\x00" in text:
        raise error(
            f"{file}: {what} contains a NUL byte at offset {text.index(chr(0))}; expected a "
            "text file, not a binary one"
        )
    return text.removeprefix(_UTF8_BOM)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _reason(failure: OSError) -> str:
    if failure.errno == errno.EISDIR:
        return "it is a directory, expected a regular file"
    return failure.strerror or str(failure)
