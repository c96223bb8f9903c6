"""Replay detection: which (sender session, counter, timestamp) triples a receiver accepts.

A signature proves who made a message, not when: a captured message put again unchanged
verifies. So every sealed message also carries its sender's *session* (16 random bytes
drawn when the sender's transport opens), a *counter* that session increments for every
message, and the sender's wall-clock *timestamp*. A `ReplayGuard` accepts a message when

* its timestamp is within ``window_s`` of the receiver's clock (either side), and not
  earlier than the receiver's own start minus ``skew_s`` — so a message captured before
  the receiver restarted cannot be replayed to the fresh receiver, whose memory is empty;
* its counter has not been seen from that session, and is no further than ``depth``
  behind the highest counter seen from it (a sliding window, as IPsec and DTLS keep: a
  receiver that sees only some of a sender's keys sees gaps, and messages on different
  publishers may overtake each other; both are fine, a repeat is not).

A restarted sender draws a new session, so it is never locked out by what it sent before.
A session whose newest message is older than ``window_s`` is forgotten: any replay of its
messages is then stale by timestamp, so forgetting it loses nothing, and the memory stays
bounded by the number of senders active within one window.

The guard is pure (clock injected) and thread-safe: Zenoh calls a subscriber's callback
from its own threads.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

#: How far a message's timestamp may differ from the receiver's clock, s (latency + skew).
#: Generous on purpose: replays within a session are caught by the counter, and a restarted
#: receiver by ``skew_s``; the window only bounds how long a session must be remembered, and
#: a message delayed by a loaded host must not be lost as stale.
DEFAULT_WINDOW_S = 10.0
#: How much earlier than the receiver's start a message may be stamped (clock skew), s.
DEFAULT_SKEW_S = 0.5
#: How many counters behind the highest one a message may arrive and still be accepted.
DEFAULT_DEPTH = 4096


@dataclass(slots=True)
class _Session:
    highest: int
    seen: int  # bit i set: counter highest - i was accepted
    newest_stamp: float  # the latest timestamp accepted from the session


class ReplayGuard:
    """Accepts each (session, counter) once, within a time window; see the module docstring.

    ``check`` returns ``None`` for a fresh message, or the reason it is refused
    (``"stale"``, ``"future"``, ``"replay"``, ``"too old"``); ``counts`` tallies the refusals.
    """

    def __init__(
        self,
        *,
        window_s: float = DEFAULT_WINDOW_S,
        skew_s: float = DEFAULT_SKEW_S,
        depth: int = DEFAULT_DEPTH,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if not (window_s > 0 and skew_s >= 0 and depth > 0):
            raise ValueError(
                f"replay guard: window_s={window_s}, skew_s={skew_s}, depth={depth}: expected "
                "window_s > 0, skew_s >= 0, depth > 0"
            )
        self.window_s = float(window_s)
        self.depth = int(depth)
        self._mask = (1 << self.depth) - 1
        self._clock = clock
        self._earliest = clock() - float(skew_s)
        self._sessions: dict[bytes, _Session] = {}
        self._lock = threading.Lock()
        self._next_prune = 0.0
        self.counts = {"stale": 0, "future": 0, "replay": 0, "too old": 0}

    def check(self, session: bytes, counter: int, timestamp: float) -> str | None:
        """``None`` (and the counter is remembered) when fresh, else why it is refused."""
        now = self._clock()
        with self._lock:
            reason = self._check(session, counter, timestamp, now)
            if reason is not None:
                self.counts[reason] += 1
            if now >= self._next_prune:
                self._prune(now)
            return reason

    def _check(self, session: bytes, counter: int, timestamp: float, now: float) -> str | None:
        if not timestamp >= max(now - self.window_s, self._earliest):  # also catches NaN
            return "stale"
        if timestamp > now + self.window_s:
            return "future"
        state = self._sessions.get(session)
        if state is None:
            self._sessions[session] = _Session(counter, 1, timestamp)
            return None
        if counter > state.highest:
            shift = counter - state.highest
            state.seen = ((state.seen << shift) | 1) & self._mask if shift < self.depth else 1
            state.highest = counter
        else:
            behind = state.highest - counter
            if behind >= self.depth:
                return "too old"
            bit = 1 << behind
            if state.seen & bit:
                return "replay"
            state.seen |= bit
        state.newest_stamp = max(state.newest_stamp, timestamp)
        return None

    def _prune(self, now: float) -> None:
        """Forget sessions whose every message is stale by now: their replays are refused anyway."""
        cutoff = now - self.window_s
        for session in [s for s, state in self._sessions.items() if state.newest_stamp < cutoff]:
            del self._sessions[session]
        self._next_prune = now + self.window_s

    @property
    def sessions(self) -> int:
        """How many sender sessions are remembered now."""
        return len(self._sessions)
