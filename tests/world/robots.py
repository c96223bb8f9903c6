"""The shipped example robots, loaded once per test session."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from modbot.model.recognition import load
from modbot.model.robot import Robot

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@cache
def example(name: str) -> Robot:
    return load(EXAMPLES / f"{name}.toml")
