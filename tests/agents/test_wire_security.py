"""Freshness, encryption and size limits on the wire (issue 12, "Network").

Unit level: the replay guard and the envelope, with an injected clock. Over Zenoh on
127.0.0.1: a keyless peer captures a signed ACL request and a valve sample and puts them
again unchanged (each is acted on once, and the replays are counted); with encryption on it
reads no plaintext; its 10 MB puts are dropped unread and counted while traffic goes on.
"""

from __future__ import annotations

import asyncio
import json
import os
import random
import threading
from typing import Any

import pytest
import zenoh

from modbot.agents import Agent, Platform, native_skill
from modbot.agents.auth import PlatformKey
from modbot.agents.envelope import HEADER_BYTES, Opener, Sealer
from modbot.agents.errors import PlatformError
from modbot.agents.freshness import ReplayGuard
from modbot.agents.zenoh_transport import ZenohTransport, zenoh_config

from .zenoh_support import KEY, endpoint, free_port


class FakeClock:
    def __init__(self, now: float = 1_000.0) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


# -- the replay guard --------------------------------------------------------------------


def test_each_counter_of_a_session_is_accepted_once_in_any_order() -> None:
    rng = random.Random(12)
    for trial in range(20):
        clock = FakeClock()
        guard = ReplayGuard(clock=clock, depth=256)
        session = os.urandom(16)
        counters = list(range(1, 200))
        rng.shuffle(counters)  # any reordering within the window
        sends = counters + rng.sample(counters, 50)  # and 50 repeats
        verdicts = [guard.check(session, c, clock.now) for c in sends]
        assert verdicts[:199] == [None] * 199, trial
        assert verdicts[199:] == ["replay"] * 50, trial
        assert guard.counts["replay"] == 50


def test_timestamps_outside_the_window_and_counters_too_far_behind_are_refused() -> None:
    clock = FakeClock()
    guard = ReplayGuard(clock=clock, window_s=2.0, depth=64)
    clock.now += 10.0  # long after the receiver started
    session = b"s" * 16
    assert guard.check(session, 1000, clock.now) is None
    assert guard.check(session, 1000 - 64, clock.now) == "too old"
    assert guard.check(session, 1001, clock.now - 2.5) == "stale"
    assert guard.check(session, 1002, clock.now + 2.5) == "future"
    assert guard.check(session, 1003, float("nan")) == "stale"
    assert guard.check(session, 1001, clock.now - 1.5) is None  # late but inside the window
    assert guard.counts == {"stale": 2, "future": 1, "replay": 0, "too old": 1}


def test_a_restarted_sender_is_accepted_and_a_restarted_receiver_refuses_old_messages() -> None:
    clock = FakeClock()
    key = PlatformKey(KEY)
    guard = ReplayGuard(clock=clock)
    opener = Opener(key, encrypt=False, guard=guard)
    first = Sealer(key, clock=clock)
    captured = [first.seal("k", b"move %d" % i) for i in range(3)]
    assert all(opener.open("k", *m) is not None for m in captured)
    restarted = Sealer(key, clock=clock)  # a new session: its counter starts at 1 again
    assert opener.open("k", *restarted.seal("k", b"move 0")) == b"move 0"
    assert all(opener.open("k", *m) is None for m in captured)  # replays, same receiver
    clock.now += 1.0  # the receiver restarts 1 s later with an empty memory
    fresh_receiver = Opener(key, encrypt=False, guard=ReplayGuard(clock=clock, skew_s=0.5))
    assert all(fresh_receiver.open("k", *m) is None for m in captured)
    assert fresh_receiver.guard.counts["stale"] == 3
    assert fresh_receiver.open("k", *restarted.seal("k", b"move 1")) == b"move 1"


def test_sessions_silent_for_a_window_are_forgotten() -> None:
    clock = FakeClock()
    guard = ReplayGuard(clock=clock, window_s=2.0)
    for _ in range(100):
        assert guard.check(os.urandom(16), 1, clock.now) is None
    assert guard.sessions == 100
    clock.now += 4.1
    assert guard.check(b"n" * 16, 1, clock.now) is None
    assert guard.sessions == 1


def test_bad_guard_settings_are_named() -> None:
    with pytest.raises(ValueError, match="window_s=0"):
        ReplayGuard(window_s=0)


# -- the envelope ------------------------------------------------------------------------


@pytest.mark.parametrize("encrypt", [False, True])
def test_altered_headers_payloads_and_keys_are_forged(encrypt: bool) -> None:
    key = PlatformKey(KEY)
    sealer = Sealer(key, encrypt=encrypt)
    opener = Opener(key, encrypt=encrypt, guard=ReplayGuard())
    wire, attachment = sealer.seal("modbot/acl/b", b'{"secret": 1}')
    tampered_header = bytes([attachment[0]]) + bytes([attachment[1] ^ 1]) + attachment[2:]
    for args in (
        ("modbot/acl/c", wire, attachment),  # re-routed
        ("modbot/acl/b", wire[:-1] + bytes([wire[-1] ^ 1]), attachment),  # altered
        ("modbot/acl/b", wire, tampered_header),  # another session
        ("modbot/acl/b", wire, attachment[:HEADER_BYTES - 1]),  # short
        ("modbot/acl/b", wire, None),  # unsigned
    ):
        assert opener.open(*args) is None
    assert opener.forged == 5
    keyless = Opener(PlatformKey("another-key-of-the-right-length"), encrypt=encrypt,
                     guard=ReplayGuard())
    assert keyless.open("modbot/acl/b", wire, attachment) is None
    plain_opener = Opener(key, encrypt=not encrypt, guard=ReplayGuard())
    assert plain_opener.open("modbot/acl/b", wire, attachment) is None  # no downgrade
    assert opener.open("modbot/acl/b", wire, attachment) == b'{"secret": 1}'
    assert (b"secret" in wire) is (not encrypt)


# -- over Zenoh --------------------------------------------------------------------------


class Mover(Agent):
    """Counts the times it was asked to move, as the leader's task skills would run."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.moves = 0

    @native_skill(doc="move once")
    def move(self, to: float) -> float:
        self.moves += 1
        return to


class Recorder:
    """A keyless peer: a raw Zenoh session that captures everything under the namespace."""

    def __init__(self, ports: list[int]) -> None:
        self.session = zenoh.open(zenoh_config(connect=[endpoint(p) for p in ports]))
        self.samples: list[tuple[str, bytes, bytes | None]] = []
        self._lock = threading.Lock()

        def keep(sample: zenoh.Sample) -> None:
            attachment = sample.attachment
            with self._lock:
                self.samples.append((str(sample.key_expr), sample.payload.to_bytes(),
                                     attachment.to_bytes() if attachment is not None else None))

        self.subscriber = self.session.declare_subscriber("modbot/**", keep)

    def captured(self, prefix: str) -> list[tuple[str, bytes, bytes | None]]:
        with self._lock:
            return [s for s in self.samples if s[0].startswith(prefix)]

    def replay(self, sample: tuple[str, bytes, bytes | None], times: int) -> None:
        key, payload, attachment = sample
        for _ in range(times):
            self.session.put(key, payload, attachment=attachment)

    def close(self) -> None:
        self.session.close()


async def _until(predicate: Any, timeout: float = 10.0) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not predicate():
        assert loop.time() < deadline, "condition not reached in time"
        await asyncio.sleep(0.02)


async def _network(encrypt: bool) -> tuple[Platform, Platform, list[int]]:
    """Two platforms, each listening on a port of its own (the keyless peer joins both)."""
    ports = [free_port(), free_port()]
    key = PlatformKey(KEY)
    home = Platform("home", ZenohTransport(key=key, listen=[endpoint(ports[0])],
                                           encrypt=encrypt))
    away = Platform("away", ZenohTransport(key=key, listen=[endpoint(ports[1])],
                                           connect=[endpoint(ports[0])], encrypt=encrypt))
    await home.start()
    await away.start()
    return home, away, ports


@pytest.mark.parametrize("encrypt", [False, True])
async def test_a_replayed_request_and_valve_sample_are_acted_on_once(encrypt: bool) -> None:
    home, away, ports = await _network(encrypt)
    recorder = await asyncio.to_thread(Recorder, ports)
    try:
        mover = await home.add_agent(Mover("mover@home"))
        user = await away.add_agent(Agent("user@away"))
        valves: list[Any] = []
        subscription = home.transport.subscribe("world/robot1/z/valve")
        subscription.listen(lambda topic, value: valves.append(value))
        await _until(lambda: "mover@home" in away.transport.remote_agents)  # type: ignore[attr-defined]
        await asyncio.sleep(0.3)  # the recorder's subscription has reached the peers
        assert await user.request("mover@home", "move", {"to": 0.259}) == 0.259
        away.transport.publish("world/robot1/z/valve", {"volts": 7.5})
        await _until(lambda: valves and recorder.captured("modbot/acl/mover"))
        await _until(lambda: recorder.captured("modbot/topic/world"))
        request = recorder.captured("modbot/acl/mover@home")[0]
        valve = recorder.captured("modbot/topic/world/robot1/z/valve")[0]
        recorder.replay(request, 3)
        recorder.replay(valve, 3)
        stats = home.transport.stats
        await _until(lambda: stats()["replayed"] >= 3 and stats()["topic_replayed"] >= 3)
        await asyncio.sleep(0.2)
        assert mover.moves == 1 and valves == [{"volts": 7.5}]  # type: ignore[attr-defined]
        assert stats()["replayed"] == 3 and stats()["topic_replayed"] == 3
        assert stats()["rejected"] == 0 and stats()["topic_rejected"] == 0
        if encrypt:
            everything = b"".join(p + (a or b"") for _, p, a in recorder.captured("modbot/"))
            for secret in (b"move", b"0.259", b"volts", b"7.5", b"user@away"):
                assert secret not in everything, secret
        else:
            assert b"volts" in valve[1]  # signing alone hides nothing
        subscription.close()
    finally:
        await asyncio.to_thread(recorder.close)
        await away.stop()
        await home.stop()


async def test_huge_puts_are_dropped_unread_and_counted_while_traffic_goes_on() -> None:
    home, away, ports = await _network(False)
    recorder = await asyncio.to_thread(Recorder, ports)
    try:
        await home.add_agent(Mover("mover@home"))
        user = await away.add_agent(Agent("user@away"))
        await _until(lambda: "mover@home" in away.transport.remote_agents)  # type: ignore[attr-defined]
        await asyncio.sleep(0.3)
        huge = b"x" * (10 * 1024 * 1024)
        for _ in range(5):
            await asyncio.to_thread(
                recorder.session.put, "modbot/acl/mover@home", huge,
                congestion_control=zenoh.CongestionControl.BLOCK,
            )
        await _until(lambda: home.transport.stats()["oversize"] >= 5, timeout=30)
        assert await user.request("mover@home", "move", {"to": 0.1}) == 0.1
        assert home.transport.stats()["rejected"] == 0  # dropped before verification
    finally:
        await asyncio.to_thread(recorder.close)
        await away.stop()
        await home.stop()


def test_encryption_is_switched_on_by_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MODBOT_ENCRYPT", "1")
    assert ZenohTransport(key=PlatformKey(KEY)).encrypt is True
    monkeypatch.setenv("MODBOT_ENCRYPT", "0")
    assert ZenohTransport(key=PlatformKey(KEY)).encrypt is False
    monkeypatch.setenv("MODBOT_ENCRYPT", "maybe")
    with pytest.raises(PlatformError, match="MODBOT_ENCRYPT='maybe'"):
        ZenohTransport(key=PlatformKey(KEY))
    with pytest.raises(PlatformError, match="max_message_bytes=0"):
        ZenohTransport(key=PlatformKey(KEY), encrypt=False, max_message_bytes=0)


def test_the_stats_name_every_kind_of_drop() -> None:
    stats = ZenohTransport(key=PlatformKey(KEY), encrypt=False).stats()
    assert {"oversize", "rejected", "replayed", "topic_rejected", "topic_replayed",
            "topic_bad_json"} <= set(stats)
    assert json.dumps(stats)
