"""Debian's headless Chromium under Playwright, and servers started as a user would start them.

Playwright never downloads a browser here: it drives ``/usr/bin/chromium`` (``make test``
installs Debian's package when it is missing) with a fresh profile and no network chatter.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest
from playwright.sync_api import Page, sync_playwright

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",  # WebGL on the CPU, for the 3D view
]
VIEWPORT = {"width": 1600, "height": 1000}


def require_chromium() -> None:
    """Skip on a developer machine without Chromium; fail in CI, which must have it."""
    if CHROMIUM.exists():
        return
    message = f"{CHROMIUM} is missing: `make test` installs Debian's chromium (as root)"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


@contextlib.contextmanager
def chromium_page() -> Iterator[Page]:
    """One page of a fresh headless Chromium; page errors fail the test that caused them."""
    require_chromium()
    with sync_playwright() as playwright, tempfile.TemporaryDirectory() as profile:
        context = playwright.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            viewport=VIEWPORT,  # type: ignore[arg-type]
        )
        try:
            page = context.new_page()
            errors: list[str] = []
            page.on("pageerror", lambda error: errors.append(str(error)))
            page.errors = errors  # type: ignore[attr-defined]
            yield page
        finally:
            context.close()


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextlib.contextmanager
def modbot_process(
    arguments: Sequence[str], ready: str, *, timeout: float = 60, env: dict[str, str] | None = None
) -> Iterator[subprocess.Popen[str]]:
    """Run ``modbot ARGUMENTS`` until a stdout line contains ``ready``; SIGINT at the end."""
    process = subprocess.Popen(
        [sys.executable, "-m", "modbot", *arguments],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, **(env or {})},
    )
    assert process.stdout is not None
    output: list[str] = []
    selector = selectors.DefaultSelector()
    selector.register(process.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    try:
        while not any(ready in line for line in output):
            if process.poll() is not None or time.monotonic() > deadline:
                rest = process.stdout.read() if process.poll() is not None else ""
                raise AssertionError(
                    f"modbot {' '.join(arguments)} did not print {ready!r} within {timeout} s; "
                    f"output:\n{''.join(output)}{rest}"
                )
            if selector.select(0.2):
                output.append(process.stdout.readline())
        process.output = output  # type: ignore[attr-defined]
        yield process
    finally:
        selector.close()
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(15)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5)
        process.stdout.close()


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` so far (all its threads), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of stat)
    return ticks / os.sysconf("SC_CLK_TCK")
