"""Where the distributed tests find the examples, and the key their processes share."""

from __future__ import annotations

from pathlib import Path

from modbot.runtime.launcher import ModbotProcess, ProcessGroup

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
KEY = "runtime-test-key-0123456789abcdef"


def process_group() -> ProcessGroup:
    """A group of `modbot` children with the tests' key, run from the repository root."""
    return ProcessGroup(KEY, cwd=ROOT)


__all__ = ["EXAMPLES", "KEY", "ROOT", "ModbotProcess", "ProcessGroup", "process_group"]
