"""The fixture the dashboard's server tests share: one real-time robot per test module."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .support import RobotThread


@pytest.fixture(scope="module")
def robot() -> Iterator[RobotThread]:
    """The case-study robot and the dashboard's app, started once for a test module."""
    running = RobotThread().start()
    try:
        yield running
    finally:
        running.stop()
