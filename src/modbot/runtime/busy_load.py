"""Load the machine on purpose: busy-loop processes, bounded in time, for loaded-run tests.

A distributed robot must stay safe when its computers are starved (issue 11): the tests
and the benchmark that show it start `BusyLoad` around a real-time run. Each worker is a
separate Python process (so the GIL does not serialise them) spinning on the monotonic
clock until its own deadline, so even a caller that dies leaves nothing running for long;
leaving the ``with`` block kills every worker it started, by its pid.
"""

from __future__ import annotations

import os
import subprocess
import sys
from types import TracebackType

from modbot.runtime.errors import RuntimeSetupError

_SPIN = (
    "import sys, time\n"
    "end = time.monotonic() + float(sys.argv[1])\n"
    "while time.monotonic() < end:\n"
    "    pass\n"
)


class BusyLoad:
    """``per_core`` busy-loop processes per CPU core, each ending after ``max_s`` at most."""

    def __init__(self, *, per_core: int = 2, max_s: float = 120.0) -> None:
        if per_core < 1:
            raise RuntimeSetupError(f"busy load: per_core={per_core} must be ≥ 1")
        if not 0 < max_s <= 600:
            raise RuntimeSetupError(f"busy load: max_s={max_s} must be in (0, 600] s")
        self.workers = per_core * (os.cpu_count() or 1)
        self.max_s = max_s
        self._processes: list[subprocess.Popen[bytes]] = []

    def __enter__(self) -> BusyLoad:
        for _ in range(self.workers):
            self._processes.append(
                subprocess.Popen(
                    [sys.executable, "-c", _SPIN, str(self.max_s)],
                    stdin=subprocess.DEVNULL,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        return self

    @property
    def running(self) -> int:
        """How many workers are still spinning."""
        return sum(1 for p in self._processes if p.poll() is None)

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        for process in self._processes:
            if process.poll() is None:
                process.kill()
        for process in self._processes:
            process.wait(5)
        self._processes.clear()
