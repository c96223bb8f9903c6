"""Helpers for Zenoh tests: free loopback ports and peer processes."""

from __future__ import annotations

import asyncio
import os
import socket
import subprocess
import sys
from pathlib import Path

PEER_SCRIPT = Path(__file__).with_name("zenoh_peer.py")
KEY = "test-platform-key-0123456789abcdef"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"


async def start_peer(*args: str, key: str = KEY, ready: bool = True) -> subprocess.Popen[str]:
    """Start ``zenoh_peer.py ARGS`` and wait (≤ 20 s) for its READY line."""
    env = {**os.environ, "MODBOT_PLATFORM_KEY": key}
    process = subprocess.Popen(
        [sys.executable, str(PEER_SCRIPT), *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    if ready:
        assert process.stdout is not None
        line = await asyncio.wait_for(asyncio.to_thread(process.stdout.readline), 20)
        assert line.strip() == "READY", f"peer said {line!r}"
    return process


def stop_peer(process: subprocess.Popen[str]) -> None:
    """Close the peer's stdin (it stops cleanly), killing it if it does not."""
    if process.poll() is None:
        try:
            assert process.stdin is not None
            process.stdin.close()
            process.wait(timeout=5)
        except (subprocess.TimeoutExpired, BrokenPipeError):
            process.kill()
            process.wait()
