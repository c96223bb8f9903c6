"""The sealed form of every payload on the wire: who, which, when — signed, or encrypted too.

A `Sealer` is one sender *session* (16 random bytes drawn when a transport opens). For each
message it writes a 33-byte header — mode, session, counter (one per message, never
reused), wall-clock timestamp — into the Zenoh attachment and binds that header, the key
expression and the payload together:

* **signed** (mode 1, the default): attachment = header + HMAC-SHA256(header · key
  expression · payload) made with the platform key. Anyone on the network reads the
  payload; nobody without the key can make or alter one.
* **sealed** (mode 2, ``encrypt=True``): the payload is ChaCha20-Poly1305 ciphertext under
  a key derived (HKDF-SHA256) from the platform key and the session, with the counter as
  the nonce and the header and key expression as associated data; attachment = header.
  A peer without the key reads nothing but key expressions and sizes.

An `Opener` is one receiving subscription: it checks the mode, the tag (or decrypts), and
only then asks its `ReplayGuard` whether (session, counter, timestamp) is fresh, so a forged
header cannot pollute the replay memory. It returns the plaintext or ``None`` and counts why
(``forged`` for a bad tag, a wrong mode or a short attachment; the guard's reasons for
replays). Each subscription has its own opener: two subscriptions matching the same sample
must both get it, which one shared replay memory would forbid.

Why an AEAD of the payload rather than Zenoh's TLS: it needs no certificates beyond the
key a deployment already distributes, it protects end to end through Zenoh routers (TLS
protects each hop and the router sees plaintext), and a peer that connects without the key
reads nothing even when it is allowed to connect. TLS/mTLS additionally hides key
expressions and keeps keyless peers off the network; pass a Zenoh ``config`` for that.
"""

from __future__ import annotations

import itertools
import os
import struct
import threading
import time
from collections import OrderedDict
from collections.abc import Callable

from cryptography.exceptions import InvalidTag
from cryptography.hazmat.primitives.ciphers.aead import ChaCha20Poly1305

from modbot.agents.auth import TAG_BYTES, PlatformKey
from modbot.agents.freshness import ReplayGuard

SIGNED = 1
SEALED = 2
_HEADER = struct.Struct("!B16sQd")  # mode, session, counter, timestamp (s since the epoch)
HEADER_BYTES = _HEADER.size
_SESSION_BYTES = 16
_SEAL_INFO = b"modbot payload seal v1"
_MAX_CACHED_CIPHERS = 1024


def _cipher(key: PlatformKey, session: bytes) -> ChaCha20Poly1305:
    return ChaCha20Poly1305(key.derive(_SEAL_INFO, salt=session))


def _nonce(counter: int) -> bytes:
    return counter.to_bytes(12, "big")


class Sealer:
    """One sender session: seals every outgoing payload for its key expression."""

    def __init__(
        self, key: PlatformKey, *, encrypt: bool = False, clock: Callable[[], float] = time.time
    ) -> None:
        self.key = key
        self.encrypt = encrypt
        self.session = os.urandom(_SESSION_BYTES)
        self._mode = SEALED if encrypt else SIGNED
        self._counter = itertools.count(1)  # next() is atomic: senders on several threads
        self._clock = clock
        self._aead = _cipher(key, self.session) if encrypt else None

    def seal(self, key_expr: str, payload: bytes) -> tuple[bytes, bytes]:
        """(bytes to put, attachment) for ``payload`` on ``key_expr``."""
        counter = next(self._counter)
        header = _HEADER.pack(self._mode, self.session, counter, self._clock())
        bound = header + key_expr.encode()
        if self._aead is not None:
            return self._aead.encrypt(_nonce(counter), payload, bound), header
        return payload, header + self.key.sign(bound + b"\0" + payload)


class Opener:
    """One subscription's receiving end: authenticity (and decryption), then freshness."""

    def __init__(self, key: PlatformKey, *, encrypt: bool, guard: ReplayGuard) -> None:
        self.key = key
        self.encrypt = encrypt
        self.guard = guard
        self._mode = SEALED if encrypt else SIGNED
        self._ciphers: OrderedDict[bytes, ChaCha20Poly1305] = OrderedDict()
        self._lock = threading.Lock()
        self.forged = 0

    def open(self, key_expr: str, payload: bytes, attachment: bytes | None) -> bytes | None:
        """The plaintext of an authentic, fresh message, else ``None`` (counted)."""
        expected = HEADER_BYTES if self.encrypt else HEADER_BYTES + TAG_BYTES
        if attachment is None or len(attachment) != expected:
            self.forged += 1
            return None
        header = attachment[:HEADER_BYTES]
        mode, session, counter, stamp = _HEADER.unpack(header)
        if mode != self._mode:
            self.forged += 1
            return None
        bound = header + key_expr.encode()
        if self.encrypt:
            try:
                plain = self._session_cipher(session).decrypt(_nonce(counter), payload, bound)
            except InvalidTag:
                self.forged += 1
                return None
        else:
            if not self.key.verify(bound + b"\0" + payload, attachment[HEADER_BYTES:]):
                self.forged += 1
                return None
            plain = payload
        if self.guard.check(session, counter, stamp) is not None:
            return None
        return plain

    def _session_cipher(self, session: bytes) -> ChaCha20Poly1305:
        """The session's cipher, derived once (HKDF) and kept for the busiest sessions."""
        with self._lock:
            cipher = self._ciphers.get(session)
            if cipher is not None:
                self._ciphers.move_to_end(session)
                return cipher
            cipher = self._ciphers[session] = _cipher(self.key, session)
            if len(self._ciphers) > _MAX_CACHED_CIPHERS:
                self._ciphers.popitem(last=False)
            return cipher

    @property
    def replayed(self) -> int:
        """Authentic messages refused as replays (repeat, stale, future or too old)."""
        return sum(self.guard.counts.values())
