"""Starting the processes of a distributed robot from Python (tests, benchmarks, scripts).

`ProcessGroup.start("world", "world", FILE, ...)` runs ``python -m modbot world FILE ...``
with the given platform key in its environment and collects its output line by line;
`ModbotProcess.wait_for` waits, bounded, for a line (each process prints one with
``ready`` once it serves). `ProcessGroup.close` sends SIGTERM to every child, waits a little
and SIGKILLs whatever is left, so a caller that closes in ``finally`` leaves none behind.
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

from modbot.runtime.errors import RuntimeSetupError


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
                raise RuntimeSetupError(
                    f"{self.name}: no line with {text!r} within {timeout_s} s; output so far:\n"
                    + "".join(self.output)
                )
            try:
                line = self.lines.get(timeout=min(remaining, 0.2))
            except queue.Empty:
                if self.popen.poll() is not None and self.lines.empty():
                    raise RuntimeSetupError(
                        f"{self.name}: exited with {self.popen.returncode} before printing "
                        f"{text!r}:\n" + "".join(self.output)
                    ) from None
                continue
            if text in line:
                return line

    def drain(self) -> None:
        """Forget the lines printed so far, so that `wait_for` only sees what comes next."""
        while True:
            try:
                self.lines.get_nowait()
            except queue.Empty:
                return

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
    """Children sharing one platform ``key``; `close` always leaves none running.

    ``cwd`` is where relative paths given to the children are resolved.
    """

    def __init__(self, key: str, *, cwd: Path | None = None) -> None:
        self.key = key
        self.cwd = cwd
        self.processes: list[ModbotProcess] = []

    def start(self, name: str, *args: str) -> ModbotProcess:
        """Start ``python -m modbot ARGS`` (named ``name`` in messages)."""
        env = {**os.environ, "MODBOT_PLATFORM_KEY": self.key, "PYTHONUNBUFFERED": "1"}
        popen = subprocess.Popen(
            [sys.executable, "-m", "modbot", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            text=True,
            env=env,
            cwd=self.cwd,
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
