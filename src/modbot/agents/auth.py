"""Platform keys: HMAC-SHA256 tags that prove a message comes from a member of the platform.

Every platform process that shares one Zenoh network and one key can talk; a process
without the key (a rogue, a misconfigured neighbour) has its messages dropped and counted.
The key comes from code, a file, or the ``MODBOT_PLATFORM_KEY`` environment variable.
"""

from __future__ import annotations

import hashlib
import hmac
import os
from pathlib import Path

from modbot.agents.errors import AuthenticationError

#: Environment variable read by `PlatformKey.from_env`.
KEY_ENV_VAR = "MODBOT_PLATFORM_KEY"
_MIN_KEY_BYTES = 16
TAG_BYTES = hashlib.sha256().digest_size


class PlatformKey:
    """A shared secret of at least 16 bytes; signs and verifies encoded messages."""

    __slots__ = ("_secret",)

    def __init__(self, secret: bytes | str) -> None:
        raw = secret.encode() if isinstance(secret, str) else bytes(secret)
        if len(raw) < _MIN_KEY_BYTES:
            raise AuthenticationError(
                f"platform key: {len(raw)} bytes is too short, expected at least {_MIN_KEY_BYTES}"
            )
        self._secret = raw

    @classmethod
    def from_env(cls, variable: str = KEY_ENV_VAR) -> PlatformKey:
        """The key in environment variable ``variable`` (raises when unset)."""
        value = os.environ.get(variable)
        if not value:
            raise AuthenticationError(
                f"no platform key: set {variable} (the same secret in every process of the "
                "platform) or pass key="
            )
        return cls(value)

    @classmethod
    def from_file(cls, path: str | Path) -> PlatformKey:
        """The key stored in a file (surrounding whitespace stripped)."""
        try:
            return cls(Path(path).read_bytes().strip())
        except OSError as error:
            raise AuthenticationError(f"platform key file {path}: {error.strerror}") from None

    def sign(self, data: bytes) -> bytes:
        """The tag to send along with ``data``."""
        return hmac.digest(self._secret, data, "sha256")

    def derive(self, info: bytes, *, salt: bytes) -> bytes:
        """A 32-byte subkey for one purpose (``info``) and one context (``salt``): HKDF-SHA256.

        Encryption keys are derived, never the platform key itself, so the key that signs
        is not also the key that encrypts, and each sender session encrypts under its own.
        """
        from cryptography.hazmat.primitives import hashes
        from cryptography.hazmat.primitives.kdf.hkdf import HKDF

        return HKDF(algorithm=hashes.SHA256(), length=32, salt=salt, info=info).derive(
            self._secret
        )

    def verify(self, data: bytes, tag: bytes | None) -> bool:
        """Whether ``tag`` was made with this key over exactly ``data`` (constant time)."""
        if tag is None or len(tag) != TAG_BYTES:
            return False
        return hmac.compare_digest(self.sign(data), tag)

    def __repr__(self) -> str:
        return "PlatformKey(<secret>)"
