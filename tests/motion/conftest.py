"""Fixtures of the motion tests: a DGPIL-32-like actuator and the stand-in Cartesian robot."""

from __future__ import annotations

import pytest

from modbot.model.actuator import ActuatorSpec

from .stand_ins import FakeCartesianRobot, dgpil32


@pytest.fixture
def actuator() -> ActuatorSpec:
    return dgpil32()


@pytest.fixture
def robot() -> FakeCartesianRobot:
    return FakeCartesianRobot()
