"""Telemetry to a file a user can load: a topic subscriber writing CSV, and its reader.

The recorder is a plain subscriber of ``telemetry/<robot>/*`` on any platform (the demo's,
a dashboard's, a process of the distributed runtime): it never slows the modules down — a
full queue drops its oldest samples and counts them in ``dropped``. One row per sample,
columns `TELEMETRY_FIELDS`; `load_telemetry` reads a file back through the sample schema,
so a corrupted file fails naming the line and the field.
"""

from __future__ import annotations

import asyncio
import contextlib
import csv
from pathlib import Path
from typing import IO, Any

from modbot.agents import Platform
from modbot.agents.topics import TopicSubscription
from modbot.files import RECORDING_LIMIT_BYTES, read_text
from modbot.mechatronic import names
from modbot.mechatronic.errors import TelemetryError
from modbot.mechatronic.telemetry import TELEMETRY_FIELDS, TelemetrySample

_TEXT_FIELDS = {"robot", "module_id", "controller", "state"}


class TelemetryRecorder:
    """Writes every telemetry sample of ``robot`` to a CSV file at ``path`` until `stop`."""

    def __init__(
        self,
        platform: Platform,
        path: str | Path,
        *,
        robot: str = names.DEFAULT_ROBOT,
        maxsize: int = 65_536,
    ) -> None:
        self.platform = platform
        self.path = Path(path)
        self.pattern = names.telemetry_topic(robot)
        self.maxsize = maxsize
        self.rows = 0
        self._subscription: TopicSubscription | None = None
        self._task: asyncio.Task[None] | None = None
        self._file: IO[str] | None = None
        self._writer: Any = None

    @property
    def dropped(self) -> int:
        """Samples lost because the recorder fell behind (0 in a healthy run)."""
        return 0 if self._subscription is None else self._subscription.dropped

    async def start(self) -> None:
        """Open the file (header first) and start writing samples as they come."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8", newline="")
        self._writer = csv.DictWriter(self._file, fieldnames=TELEMETRY_FIELDS)
        self._writer.writeheader()
        self._subscription = self.platform.subscribe(self.pattern, maxsize=self.maxsize)
        self._task = asyncio.get_running_loop().create_task(self._record(), name="recorder")

    async def _record(self) -> None:
        assert self._subscription is not None
        while True:
            sample = await self._subscription.get()
            if sample is None:
                return
            self._write(sample[1])
            for _, value in self._subscription.take_all():
                self._write(value)

    def _write(self, value: Any) -> None:
        if isinstance(value, dict):
            self._writer.writerow({k: value.get(k) for k in TELEMETRY_FIELDS})
            self.rows += 1

    async def stop(self) -> int:
        """Write what is still queued, close the file; returns the number of rows."""
        if self._subscription is not None:
            for _, value in self._subscription.take_all():
                self._write(value)
            self._subscription.close()
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._file is not None:
            self._file.close()
            self._file = None
        return self.rows


def load_telemetry(path: str | Path) -> list[TelemetrySample]:
    """Read a recorded telemetry CSV back into samples (checked against the schema)."""
    file = Path(path)
    text = read_text(file, what="telemetry recording", limit=RECORDING_LIMIT_BYTES,
                     error=TelemetryError)
    reader = csv.DictReader(text.splitlines())
    if tuple(reader.fieldnames or ()) != TELEMETRY_FIELDS:
        raise TelemetryError(
            f"{file}: columns {reader.fieldnames} are not a telemetry record; expected "
            f"{list(TELEMETRY_FIELDS)}"
        )
    samples = []
    for line, row in enumerate(reader, start=2):
        try:
            values = {
                k: v if k in _TEXT_FIELDS else float(v) for k, v in row.items()
            }
        except (TypeError, ValueError) as error:
            raise TelemetryError(f"{file} line {line}: {error}") from None
        try:
            samples.append(TelemetrySample.from_json(values))
        except TelemetryError as error:
            raise TelemetryError(f"{file} line {line}: {error}") from None
    return samples
