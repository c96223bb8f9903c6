"""Real `modbot` OS processes for the distributed tests: started, awaited, always killed.

Every process is started with a deadline for its ``ready`` line and registered with a
`ProcessGroup`, whose `close` (called from fixtures' ``finally``) sends SIGTERM, waits a
little and then SIGKILLs whatever is left, so no test leaves a process behind.
"""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
KEY = "runtime-test-key-0123456789abcdef"


@dataclass
class ModbotProcess:
    """One ``python -m modbot ...`` child with its output collected line by line."""

    name: str
    popen: subprocess.Popen[str]
    lines: queue.Queue[str] = field(default_factory=queue.Queue)
    output: list[str] = field(default_factory=list)

    def wait_for(self, text: str, timeout_s: float) -> str:
        """The first output line containing ``text`` (fails naming what was printed)."""
        deadline = time.monotonic() + timeout_s
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise AssertionError(
                    f"{self.name}: no line with {text!r} within {timeout_s} s; output so far:\n"
                    + "".join(self.output)
                )
            try:
                line = self.lines.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                if self.popen.poll() is not None and self.lines.empty():
                    raise AssertionError(
                        f"{self.name}: exited with {self.popen.returncode} before printing "
                        f"{text!r}:\n" + "".join(self.output)
                    ) from None
                continue
            if text in line:
                return line

    def kill(self) -> None:
        """SIGKILL: the process dies at once, as a module whose power is cut."""
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait(5)

    def terminate(self, timeout_s: float = 10.0) -> int:
        """SIGTERM and wait for the clean exit; returns the exit status."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        return self.popen.returncode


class ProcessGroup:
    """Children started by one test or fixture; `close` always leaves none running."""

    def __init__(self) -> None:
        self.processes: list[ModbotProcess] = []

    def start(self, name: str, *args: str) -> ModbotProcess:
        env = {**os.environ, "MODBOT_PLATFORM_KEY": KEY, "PYTHONUNBUFFERED": "1"}
        popen = subprocess.Popen(
            [sys.executable, "-m", "modbot", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=ROOT,
        )
        process = ModbotProcess(name, popen)
        threading.Thread(target=_pump, args=(process,), daemon=True).start()
        self.processes.append(process)
        return process

    def close(self) -> None:
        for process in self.processes:
            if process.popen.poll() is None:
                process.popen.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + 10
        for process in self.processes:
            try:
                process.popen.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.popen.kill()
                process.popen.wait(5)


def _pump(process: ModbotProcess) -> None:
    assert process.popen.stdout is not None
    for line in process.popen.stdout:
        process.output.append(line)
        process.lines.put(line)
