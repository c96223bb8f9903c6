"""Fixtures of the world tests."""

from __future__ import annotations

import pytest

from modbot.model.actuator import ActuatorSpec

from .pneumatic_bench import dgpil32


@pytest.fixture
def dgpil() -> ActuatorSpec:
    return dgpil32()
