"""Who may drive the dashboard: Jupyter's rules, as one ASGI middleware in front of the app.

The dashboard can move machinery, and a browser will send requests to 127.0.0.1 on behalf
of any page it shows. So, for every request before any route runs:

* **Host** must name this server (loopback names, the bound address, or names the user
  allowed): a page on ``evil.example`` that rebinds its DNS name to 127.0.0.1 sends
  ``Host: evil.example`` and is refused (DNS rebinding). Bound to a wildcard address
  (``0.0.0.0``, ``::``) the server cannot know its names, so the Host check is off there
  and the token is the protection.
* **Origin**, when a browser sends one, must be this server's own (same scheme-less
  host:port as Host) or an allowed one: a cross-site ``fetch``/form/WebSocket is refused.
  (A WebSocket handshake always carries Origin, and browsers do not apply CORS to it.)
* **Token** (``secrets.token_urlsafe(32)`` unless given) on every ``/api`` request and the
  WebSocket: header ``Authorization: token <t>`` (or ``Bearer``), ``X-Modbot-Token``, or
  ``?token=`` in the URL (the link printed at start; a WebSocket cannot set headers). The
  page and its static files carry no state and need none.
* **Content type**: a request with a body must declare ``application/json``. A cross-site
  form can only send ``text/plain``, urlencoded or multipart without a CORS preflight, and
  no preflight is ever answered. A body must state its length (411 without; the server
  enforces it), and one over ``MAX_BODY_BYTES`` is refused (413) before it is read.

Refusals are JSON ``{"detail": {"reason": ...}}`` naming the header or field (403, 411, 413, 415),
the shape every other refusal of the API has.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import secrets
from collections.abc import Awaitable, Callable, Iterable, MutableMapping
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlsplit

from modbot.errors import ModbotError

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

#: Environment variable a deployment may set the dashboard's token with.
TOKEN_ENV_VAR = "MODBOT_UI_TOKEN"
#: The largest request body accepted, bytes (a key-point table at its limit is ~60 kB).
MAX_BODY_BYTES = 1024 * 1024
_LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
_WILDCARDS = frozenset({"0.0.0.0", "::", ""})
_PROTECTED = ("/api", "/ws")


class AccessError(ModbotError):
    """The dashboard's access settings cannot be honoured (e.g. no token off loopback)."""


def new_token() -> str:
    """A fresh random token (256 bits, URL-safe)."""
    return secrets.token_urlsafe(32)


def is_loopback(host: str) -> bool:
    """Whether binding ``host`` keeps the server on this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


@dataclass(frozen=True)
class AccessPolicy:
    """What `Guard` lets through. ``token=None`` disables the token (loopback only).

    ``hosts`` are the names the server answers to (``None``: any, for a wildcard bind);
    ``origins`` are extra allowed origins besides the server's own, e.g.
    ``"http://robot-cell.local:8765"``.
    """

    token: str | None
    hosts: frozenset[str] | None
    origins: frozenset[str] = frozenset()

    @classmethod
    def for_bind(
        cls,
        host: str,
        token: str | None,
        *,
        allow_hosts: Iterable[str] = (),
        allow_origins: Iterable[str] = (),
    ) -> AccessPolicy:
        """The policy for a server bound to ``host``; refuses no token off loopback."""
        if token is not None and len(token) < 16:
            raise AccessError(f"dashboard token: {len(token)} characters, expected at least 16")
        if token is None and not is_loopback(host):
            raise AccessError(
                f"dashboard: --host {host} is reachable from other machines; it needs a token "
                "(drop --no-token, or give one with --token / MODBOT_UI_TOKEN)"
            )
        names: frozenset[str] | None
        if host in _WILDCARDS:
            names = None
        else:
            names = _LOOPBACK_NAMES | {host.strip("[]").lower()} | {
                h.lower() for h in allow_hosts
            }
        return cls(token, names, frozenset(o.rstrip("/").lower() for o in allow_origins))


class Guard:
    """ASGI middleware applying an `AccessPolicy` to HTTP requests and WebSockets."""

    def __init__(self, app: ASGIApp, policy: AccessPolicy) -> None:
        self.app = app
        self.policy = policy

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope["headers"]}
        refusal = self._refusal(scope, headers)
        if refusal is not None:
            status, reason = refusal
            if kind == "websocket":
                await send({"type": "websocket.close", "code": 1008, "reason": reason[:120]})
            else:
                await _respond(send, status, reason)
            return
        await self.app(scope, receive, send)

    def _refusal(self, scope: Scope, headers: dict[str, str]) -> tuple[int, str] | None:
        policy = self.policy
        host = headers.get("host", "")
        if policy.hosts is not None and _hostname(host) not in policy.hosts:
            return 403, f"Host header {host[:80]!r} is not a name of this dashboard"
        origin = headers.get("origin")
        if origin is not None and not self._same_origin(origin, host):
            return 403, f"Origin {origin[:80]!r} may not use this dashboard (cross-site request)"
        path: str = scope.get("path", "")
        if policy.token is not None and path.startswith(_PROTECTED):
            given = _token(headers, scope.get("query_string", b""))
            if given is None:
                return 403, "token: missing (open the URL printed at start, or send the header "\
                    "'Authorization: token <token>')"
            if not hmac.compare_digest(given.encode(), policy.token.encode()):
                return 403, "token: wrong token"
        if scope["type"] == "http" and scope.get("method") not in ("GET", "HEAD", "OPTIONS"):
            length = headers.get("content-length")
            if length is None or not length.isdigit():
                return 411, "Content-Length: missing or not a number (no chunked bodies)"
            if int(length) > MAX_BODY_BYTES:
                return 413, f"Content-Length: {int(length)} bytes, the limit is {MAX_BODY_BYTES}"
            content_type = headers.get("content-type", "").split(";")[0].strip().lower()
            if int(length) > 0 and content_type != "application/json":
                return 415, (
                    f"Content-Type: {content_type or 'none'!r}, expected 'application/json'"
                )
        return None

    def _same_origin(self, origin: str, host: str) -> bool:
        origin = origin.rstrip("/").lower()
        if origin in self.policy.origins:
            return True
        parts = urlsplit(origin)
        return parts.scheme in ("http", "https") and bool(host) and parts.netloc == host.lower()


def _hostname(host: str) -> str:
    """The name in a Host header, without the port (``[::1]:8765`` → ``::1``)."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


def _token(headers: dict[str, str], query_string: bytes) -> str | None:
    authorization = headers.get("authorization", "")
    scheme, _, value = authorization.partition(" ")
    if scheme.lower() in ("token", "bearer") and value.strip():
        return value.strip()
    if headers.get("x-modbot-token"):
        return headers["x-modbot-token"].strip()
    values = parse_qs(query_string.decode("latin-1")).get("token")
    return values[0] if values else None


async def _respond(send: Send, status: int, reason: str) -> None:
    body = json.dumps({"detail": {"reason": reason}}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [(b"content-type", b"application/json"), (b"content-length",
                                                                 str(len(body)).encode())],
        }
    )
    await send({"type": "http.response.body", "body": body})
