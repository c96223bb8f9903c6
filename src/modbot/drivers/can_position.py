"""The DGPIL's position on a CAN bus, read with python-can (SocketCAN on the Pi).

Message layout (documented in docs/hardware-protocol.md), the shape of a CANopen encoder's
(CiA 406) first transmit PDO so that an off-the-shelf encoder can be mapped to it: standard
11-bit identifier ``0x180 + node_id``, eight data bytes — position in counts (i32,
little-endian, the object 0x6004 "position value"), status (u8: bit 0 sensor error, e.g.
the magnet strip lost), a message counter (u8, +1 per message) and two reserved zero bytes.
The node sends it cyclically, every control period (1 ms).

`CanPositionSensor` keeps only the newest message: each `counts` call drains what arrived
(the first one waits up to ``timeout_s`` for a message). The same message for
``stale_reads`` reads in a row (the node fell silent) is a ``timeout`` `DriverFault`, a set
error bit a ``sensor`` fault. It is a `PositionSource` of `SpiDriver`,
which centres the valve before raising them.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

from modbot.drivers.driver import DriverFault
from modbot.drivers.lifecycle import HardwareError

if TYPE_CHECKING:
    import can

TPDO1_BASE = 0x180
SENSOR_ERROR = 0x01
_LAYOUT = struct.Struct("<iBB2x")


class CanConfig(BaseModel):
    """``[can]`` of a hardware file: where the position sensor node is."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    interface: str = Field(default="socketcan", min_length=1)
    channel: str = Field(default="can0", min_length=1)
    node_id: int = Field(default=1, ge=1, le=127)
    bitrate: int = Field(default=1_000_000, ge=10_000, le=1_000_000)
    timeout_s: float = Field(default=0.05, gt=0, le=1.0)
    stale_reads: int = Field(default=5, ge=1, le=10_000)

    @property
    def arbitration_id(self) -> int:
        return TPDO1_BASE + self.node_id


def encode_position(counts: int, status: int, counter: int) -> bytes:
    return _LAYOUT.pack(counts, status, counter & 0xFF)


def decode_position(data: bytes | bytearray) -> tuple[int, int, int]:
    """(counts, status, counter) of a position message; ValueError when not 8 bytes."""
    if len(data) != _LAYOUT.size:
        raise ValueError(f"position message has {len(data)} bytes, expected {_LAYOUT.size}")
    counts, status, counter = _LAYOUT.unpack(bytes(data))
    return counts, status, counter


def _check_socketcan(channel: str) -> None:
    state = Path("/sys/class/net") / channel / "operstate"
    if not state.parent.exists():
        raise HardwareError(f"CAN interface {channel} does not exist (check [can] channel)")
    if state.read_text(encoding="ascii").strip() == "down":
        raise HardwareError(
            f"CAN interface {channel} is down (ip link set {channel} up type can bitrate ...)"
        )


class CanPositionSensor:
    """The position sensor node of ``config`` (on ``bus`` when given, e.g. a virtual bus)."""

    def __init__(self, config: CanConfig, *, bus: can.BusABC | None = None) -> None:
        self.config = config
        self.device = f"CAN position sensor node {config.node_id} on {config.channel}"
        self._given = bus
        self._bus: can.BusABC | None = None
        self._latest: tuple[int, int, int] | None = None
        self._used_counter: int | None = None
        self._repeats = 0
        self.messages = 0

    def open(self) -> None:
        import can

        config = self.config
        if self._given is not None:
            self._bus = self._given
        else:
            if config.interface == "socketcan":
                _check_socketcan(config.channel)
            try:
                self._bus = can.Bus(
                    interface=config.interface, channel=config.channel, bitrate=config.bitrate
                )
            except (can.CanError, OSError, ValueError) as error:
                raise HardwareError(f"{self.device}: cannot open the bus: {error}") from None
        self._bus.set_filters([{"can_id": config.arbitration_id, "can_mask": 0x7FF}])
        self._latest = None
        self._used_counter = None
        self._repeats = 0

    def close(self) -> None:
        bus, self._bus = self._bus, None
        if bus is not None and bus is not self._given:
            bus.shutdown()

    def _take(self, timeout: float) -> bool:
        assert self._bus is not None
        message = self._bus.recv(timeout)
        if message is None:
            return False
        try:
            self._latest = decode_position(message.data)
        except ValueError as error:
            raise DriverFault("malformed", f"{self.device}: {error}") from None
        self.messages += 1
        return True

    def counts(self) -> int:
        if self._bus is None:
            raise HardwareError(f"{self.device}: not open")
        while self._take(0.0):
            pass
        if self._latest is None and not self._take(self.config.timeout_s):
            raise DriverFault(
                "timeout",
                f"{self.device}: no position message within {self.config.timeout_s * 1e3:g} ms",
            )
        assert self._latest is not None
        counts, status, counter = self._latest
        if counter == self._used_counter:
            self._repeats += 1
            if self._repeats >= self.config.stale_reads:
                raise DriverFault(
                    "timeout",
                    f"{self.device}: no new position message for {self._repeats} reads",
                )
        else:
            self._repeats = 0
        if status & SENSOR_ERROR:
            raise DriverFault("sensor", f"{self.device} reports a sensor error (status {status})")
        self._used_counter = counter
        return counts
