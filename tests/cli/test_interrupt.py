"""Ctrl-C ends every long-running command cleanly: one line on stderr, no traceback.

Each command runs as a real subprocess and gets SIGINT while it is starting up or running
(the moment varies with the machine's load, which is the point: any moment must be clean).
The commands run side by side to keep the test short.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from modbot.model.examples import example_path

KEY = "interrupt-test-key-0123456789abcdef"


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def endpoint(port: int) -> str:
    return f"tcp/127.0.0.1:{port}"

CASE_STUDY = str(example_path("cartesian_3dof"))
NOBODY = endpoint(9)  # nothing listens on the discard port: the command waits for peers


def _commands() -> dict[str, list[str]]:
    return {
        "demo": ["demo"],
        "simulate": ["simulate", CASE_STUDY],
        "leader": ["leader", "--listen", endpoint(free_port())],
        "module": ["module", "--id", "z", "--listen", endpoint(free_port())],
        "follow": ["follow", "--connect", NOBODY, "--wait", "60"],
        "serve": ["serve", "--connect", NOBODY, "--port", str(free_port())],
        "demo --ui": ["demo", "--ui", "--port", str(free_port())],
    }


def _interrupt(arguments: list[str], after_s: float) -> tuple[int | None, str]:
    process = subprocess.Popen(
        [sys.executable, "-m", "modbot", *arguments],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "MODBOT_PLATFORM_KEY": KEY},
    )
    time.sleep(after_s)
    process.send_signal(signal.SIGINT)
    try:
        _, stderr = process.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        process.kill()
        _, stderr = process.communicate()
        return None, stderr
    return process.returncode, stderr


@pytest.mark.timeout(300)
def test_ctrl_c_ends_every_command_with_one_line() -> None:
    commands = _commands()
    with ThreadPoolExecutor(len(commands)) as pool:
        futures = {name: pool.submit(_interrupt, args, 6.0) for name, args in commands.items()}
        outcomes = {name: future.result() for name, future in futures.items()}
    for name, (status, stderr) in outcomes.items():
        assert status is not None, f"modbot {name} did not stop within 90 s of Ctrl-C"
        assert "Traceback" not in stderr, f"modbot {name}:\n{stderr}"
        lines = stderr.strip().splitlines()
        assert len(lines) == 1, f"modbot {name}: {len(lines)} lines:\n{stderr}"
        command = name.split()[0]
        assert lines[0] == f"modbot {command}: interrupted (Ctrl-C), stopped", lines
        assert status in (130, -signal.SIGINT), f"modbot {name}: exit status {status}"
