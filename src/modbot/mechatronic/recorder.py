"""Telemetry to a file a user can load: a topic subscriber writing to a sink, CSV by default.

The recorder is a plain subscriber of ``telemetry/<robot>/*`` on any platform (the demo's,
a dashboard's, a process of the distributed runtime): it never slows the modules down — a
full queue drops its oldest samples and counts them in ``dropped``. What it writes is a
`RecordingSink`: `CsvSink` here (one row per sample, columns `TELEMETRY_FIELDS`), MCAP and
rosbag2 in `modbot.ros.recording`. A sink that wants the robot's status (task events,
faults) gets every ``robot/<robot>/status`` too.

Every batch of samples reaches the file before the recorder waits for the next one, so a
run killed at any point leaves a readable file holding every sample up to the kill (the
header is on disk before the first sample). `load_telemetry` reads a CSV back through the
sample schema, so a corrupted file fails naming the line and the field.
"""

from __future__ import annotations

import asyncio
import csv
import io
import logging
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Protocol

from modbot.agents import Platform
from modbot.agents.topics import TopicSubscription
from modbot.files import RECORDING_LIMIT_BYTES, read_text
from modbot.mechatronic import names
from modbot.mechatronic.errors import TelemetryError
from modbot.mechatronic.telemetry import TELEMETRY_FIELDS, RobotStatus, TelemetrySample

if TYPE_CHECKING:
    from modbot.motion.simulation import SimulationResult

_TEXT_FIELDS = {"robot", "module_id", "controller", "state", "fault", "fault_reason", "stop"}
_log = logging.getLogger(__name__)


class RecordingSink(Protocol):
    """Where a recorder writes: samples in arrival order, statuses if it wants them."""

    path: Path
    wants_status: bool

    def write_samples(self, samples: Sequence[TelemetrySample]) -> None:
        """Write a batch and make it durable (an interrupted run keeps it)."""

    def write_status(self, status: RobotStatus) -> None:
        """Write what a status changes (task events, faults), durably."""

    def close(self) -> None:
        """Finish the file (indexes, metadata) and close it."""


class CsvSink:
    """One CSV row per sample; the header and each batch are flushed as they are written."""

    wants_status = False

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: IO[str] | None = self.path.open("w", encoding="utf-8", newline="")
        except OSError as error:
            raise TelemetryError(f"cannot write telemetry {self.path}: {error.strerror}") from None
        self._file.write(",".join(TELEMETRY_FIELDS) + "\r\n")
        self._file.flush()

    def write_samples(self, samples: Sequence[TelemetrySample]) -> None:
        assert self._file is not None
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerows([getattr(s, k) for k in TELEMETRY_FIELDS] for s in samples)
        self._file.write(buffer.getvalue())
        self._file.flush()

    def write_status(self, status: RobotStatus) -> None:
        raise TelemetryError(f"{self.path}: a CSV telemetry record holds no robot status")

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class TelemetryRecorder:
    """Writes every telemetry sample of ``robot`` to ``sink`` (a CSV path, or a sink)."""

    def __init__(
        self,
        platform: Platform,
        sink: str | Path | RecordingSink,
        *,
        robot: str = names.DEFAULT_ROBOT,
        maxsize: int = 65_536,
    ) -> None:
        self.platform = platform
        self._sink_or_path = sink
        self.sink: RecordingSink | None = None
        self.pattern = names.telemetry_topic(robot)
        self.status_topic = names.robot_status_topic(robot)
        self.maxsize = maxsize
        self.rows = 0
        self.rejected = 0
        self._streams: list[tuple[TopicSubscription, Callable[[list[Any]], None]]] = []
        self._tasks: list[asyncio.Task[None]] = []

    @property
    def path(self) -> Path:
        """The file (or, for rosbag2, the directory) being written."""
        given = self._sink_or_path
        return Path(given) if isinstance(given, str | Path) else given.path

    @property
    def dropped(self) -> int:
        """Samples lost because the recorder fell behind (0 in a healthy run)."""
        return sum(subscription.dropped for subscription, _ in self._streams)

    async def start(self) -> None:
        """Open the sink and start writing samples (and statuses, if it wants them)."""
        given = self._sink_or_path
        self.sink = CsvSink(given) if isinstance(given, str | Path) else given
        self._streams.append(
            (self.platform.subscribe(self.pattern, maxsize=self.maxsize), self._samples)
        )
        if self.sink.wants_status:
            self._streams.append(
                (self.platform.subscribe(self.status_topic, maxsize=self.maxsize), self._statuses)
            )
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._record(*stream)) for stream in self._streams]

    async def _record(
        self, subscription: TopicSubscription, write: Callable[[list[Any]], None]
    ) -> None:
        while True:
            first = await subscription.get()
            if first is None:
                return
            write([first[1], *(value for _, value in subscription.take_all())])

    def _samples(self, values: list[Any]) -> None:
        assert self.sink is not None
        samples = []
        for value in values:
            try:
                samples.append(TelemetrySample.from_json(value))
            except TelemetryError as error:
                self.rejected += 1
                _log.warning("recorder %s: sample not recorded: %s", self.path, error)
        if samples:
            self.sink.write_samples(samples)
            self.rows += len(samples)

    def _statuses(self, values: list[Any]) -> None:
        assert self.sink is not None
        for value in values:
            try:
                status = RobotStatus.from_json(value)
            except TelemetryError as error:
                _log.warning("recorder %s: status not recorded: %s", self.path, error)
                continue
            self.sink.write_status(status)

    async def stop(self) -> int:
        """Write what is still queued, close the sink; returns the number of samples."""
        for subscription, writer in self._streams:
            rest = [value for _, value in subscription.take_all()]
            if rest:
                writer(rest)
            subscription.close()
        for task in self._tasks:
            task.cancel()
        results = await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks.clear()
        if self.sink is not None:
            self.sink.close()
        for result in results:
            if isinstance(result, Exception):
                # a sink that failed ended the recording: say so rather than leave a short file
                raise result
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


def simulation_samples(
    result: SimulationResult,
    module_ids: Sequence[str],
    *,
    robot: str,
    controller: str,
    period_s: float = 0.01,
) -> list[TelemetrySample]:
    """An offline simulation (`modbot simulate`) as the telemetry its modules would stream.

    One sample per module every ``period_s`` (the modules' 100 Hz by default), in time
    order, so the simulation records to the same formats as a run of the robot's agents.
    The loop is ``following`` between the plan's start and end and ``holding`` otherwise;
    the velocity is the world's (there is no module estimator offline).
    """
    record = result.record
    dt = float(record.time[1] - record.time[0]) if len(record.time) > 1 else period_s
    step = max(1, round(period_s / dt))
    samples = []
    start, end = result.trajectory_start_s, result.trajectory_end_s
    for k in range(0, len(record.time), step):
        t = float(record.time[k])
        state = "following" if start <= t <= end else "holding"
        for j, module_id in enumerate(module_ids):
            position, reference = float(record.position[k, j]), float(record.reference[k, j])
            samples.append(TelemetrySample(
                robot=robot, module_id=module_id, t=t, reference=reference, position=position,
                error=position - reference, velocity_estimate=float(record.velocity[k, j]),
                pressure_a=float(record.pressure_a[k, j]),
                pressure_b=float(record.pressure_b[k, j]),
                valve_v=float(record.command[k, j]), controller=controller, state=state,
            ))
    return samples
