"""The WebSocket hub: fans the dashboard's events out to every connected browser.

Telemetry arrives at 50–1000 Hz per joint; sending one WebSocket frame per sample would
cost the server more than everything else it does. So samples are queued per module,
thinned to at most ``max_rate_hz`` per module (a token bucket on the samples' own clock, so
a stream at or below that rate passes whole despite its jitter), and flushed as one
columnar frame per flush (the front end hands the columns to uPlot as they are). Each frame is
serialised once per variant — with or without valve and pressures, which a browser asks
for on demand — not once per browser. Every browser has a bounded outbox that drops its
oldest frame when full, so a slow or stalled tab never slows the robot's agents.

The hub is fed on the platform's event loop; a browser's outbox lives on the web server's
loop (the same loop in `modbot serve`, another thread's under a test client), so handing
a frame over is thread-safe.
"""

from __future__ import annotations

import asyncio
import json
from collections import deque
from dataclasses import dataclass, field
from typing import Any

#: Sample fields every telemetry frame carries, per module, as columns.
TRACKING_FIELDS = ("t", "reference", "position", "error")
#: Sample fields added for browsers that asked for the pneumatics.
PNEUMATIC_FIELDS = ("valve_v", "pressure_a", "pressure_b")


def dumps(value: Any) -> str:
    """Compact JSON, as every frame is written."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False)


class Client:
    """One browser connection: a bounded outbox read by its WebSocket sender."""

    def __init__(self, loop: asyncio.AbstractEventLoop, maxsize: int = 256) -> None:
        self.loop = loop
        self.maxsize = maxsize
        self.pneumatics = False
        self.sent = 0
        self.dropped = 0
        self.closed = False
        self._outbox: deque[str] = deque()
        self._ready = asyncio.Event()

    def offer(self, frame: str) -> None:
        """Queue ``frame`` for sending (any thread); the oldest frame goes when full."""
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.loop:
            self._put(frame)
        elif not self.loop.is_closed():
            self.loop.call_soon_threadsafe(self._put, frame)

    def _put(self, frame: str) -> None:
        if self.closed:
            return
        if len(self._outbox) >= self.maxsize:
            self._outbox.popleft()
            self.dropped += 1
        self._outbox.append(frame)
        self._ready.set()

    async def next_frame(self) -> str | None:
        """The oldest queued frame (waits for one); None once the client is closed."""
        while not self._outbox:
            if self.closed:
                return None
            self._ready.clear()
            await self._ready.wait()
        self.sent += 1
        return self._outbox.popleft()

    def close(self) -> None:
        """Stop queueing; a waiting `next_frame` returns None (call on the client's loop)."""
        self.closed = True
        self._ready.set()


#: How much of a stream's timing jitter the thinning absorbs: a module may send a burst of
#: the samples of this many seconds at the cap after a gap (a late publisher catching up).
_JITTER_S = 0.1


@dataclass
class _ModuleBuffer:
    columns: dict[str, list[Any]] = field(default_factory=dict)
    last_t: float | None = None
    credit: float = 0.0
    state: str = ""
    controller: str = ""


class Hub:
    """Every browser's view of the platform: events at once, telemetry in batches."""

    def __init__(self, *, max_rate_hz: float = 50.0, message_batch: int = 200) -> None:
        self.max_rate_hz = max_rate_hz
        self.burst = max(2.0, max_rate_hz * _JITTER_S)
        self.message_batch = message_batch
        self.clients: set[Client] = set()
        self.samples_in = 0
        self.samples_out = 0
        self.frames = 0
        self._telemetry: dict[tuple[str, str], _ModuleBuffer] = {}
        self._messages: list[dict[str, Any]] = []

    # -- clients -----------------------------------------------------------------------------
    def add(self, client: Client) -> None:
        self.clients.add(client)

    def remove(self, client: Client) -> None:
        self.clients.discard(client)

    # -- input (platform loop) ---------------------------------------------------------------
    def telemetry(self, sample: dict[str, Any]) -> None:
        """Queue one TelemetrySample (as its JSON dict) for the next flush."""
        self.samples_in += 1
        if not self.clients:
            return
        key = (str(sample.get("robot", "")), str(sample.get("module_id", "")))
        buffer = self._telemetry.get(key)
        if buffer is None:
            buffer = self._telemetry[key] = _ModuleBuffer(
                {name: [] for name in (*TRACKING_FIELDS, *PNEUMATIC_FIELDS)}, credit=self.burst
            )
        t = sample.get("t")
        if not isinstance(t, int | float):
            return
        if buffer.last_t is not None:
            gained = max(0.0, float(t) - buffer.last_t) * self.max_rate_hz
            buffer.credit = min(self.burst, buffer.credit + gained)
        buffer.last_t = float(t)
        if buffer.credit < 1.0 - 1e-6:  # the tolerance absorbs rounding of the time stamps
            return
        buffer.credit = max(0.0, buffer.credit - 1.0)
        for name, column in buffer.columns.items():
            column.append(sample.get(name))
        buffer.state = str(sample.get("state", ""))
        buffer.controller = str(sample.get("controller", ""))

    def message(self, record: dict[str, Any]) -> None:
        """Queue one message-tap record for the next flush."""
        if self.clients:
            self._messages.append(record)

    def event(self, kind: str, **payload: Any) -> None:
        """Send ``{"type": kind, ...payload}`` to every browser now."""
        if not self.clients:
            return
        frame = dumps({"type": kind, **payload})
        for client in list(self.clients):
            client.offer(frame)

    def send_to(self, client: Client, kind: str, **payload: Any) -> None:
        """Send one event to one browser (its first snapshot)."""
        client.offer(dumps({"type": kind, **payload}))

    # -- output --------------------------------------------------------------------------------
    def flush(self) -> int:
        """Send the queued telemetry and messages; returns the number of frames offered."""
        offered = 0
        if self._messages:
            records, self._messages = self._messages, []
            for start in range(0, len(records), self.message_batch):
                batch = records[start : start + self.message_batch]
                offered += self._broadcast(dumps({"type": "messages", "records": batch}))
        if not any(b.columns["t"] for b in self._telemetry.values()):
            return offered
        compact: dict[str, dict[str, Any]] = {}
        full: dict[str, dict[str, Any]] = {}
        for (robot, module_id), buffer in self._telemetry.items():
            if not buffer.columns["t"]:
                continue
            self.samples_out += len(buffer.columns["t"])
            meta = {"robot": robot, "state": buffer.state, "controller": buffer.controller}
            tracking = {name: buffer.columns[name] for name in TRACKING_FIELDS}
            compact[module_id] = {**meta, **tracking}
            full[module_id] = {**compact[module_id],
                               **{name: buffer.columns[name] for name in PNEUMATIC_FIELDS}}
            buffer.columns = {name: [] for name in buffer.columns}
        frames: dict[bool, str] = {}
        for client in list(self.clients):
            wants = client.pneumatics
            if wants not in frames:
                frames[wants] = dumps({"type": "telemetry", "modules": full if wants else compact})
            client.offer(frames[wants])
            offered += 1
        self.frames += 1
        return offered

    def _broadcast(self, frame: str) -> int:
        for client in list(self.clients):
            client.offer(frame)
        return len(self.clients)

    def stats(self) -> dict[str, int]:
        """Counters for the dashboard's own health line."""
        return {
            "clients": len(self.clients),
            "samples_in": self.samples_in,
            "samples_out": self.samples_out,
            "frames": self.frames,
            "dropped": sum(c.dropped for c in self.clients),
        }
