"""A simulated module's hardware: one joint of a SimulatedWorld behind the Driver protocol."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modbot.drivers import Driver, JointReading, SimDriver
from modbot.errors import ModbotError
from modbot.model.recognition import load
from modbot.model.robot import Robot
from modbot.world import SimulatedWorld

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "cartesian_3dof.toml"


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load(EXAMPLE)


def test_each_module_drives_its_own_joint_and_the_clock_owner_steps_the_world(robot: Robot) -> None:
    world = SimulatedWorld(robot)
    world.reset(np.array([0.1, 0.15, 0.15]))
    drivers = [SimDriver(world, joint) for joint in range(world.n)]
    assert all(isinstance(driver, Driver) for driver in drivers)
    drivers[1].set_valve(8.0)
    np.testing.assert_array_equal(world.valve_commands, [5.0, 8.0, 5.0])
    before = drivers[1].read_sensors()
    assert isinstance(before, JointReading)
    for _ in range(20):  # the drivers never advance time; whoever owns the clock does
        world.step()
    after = drivers[1].read_sensors()
    assert after.time == pytest.approx(before.time + 0.02)
    assert after.position > before.position
    assert after.pressure_a > after.pressure_b
    sample = world.read_sensors()
    assert (after.position, after.pressure_a, after.pressure_b, after.acceleration) == (
        sample.position[1],
        sample.pressure_a[1],
        sample.pressure_b[1],
        sample.acceleration[1],
    )
    assert drivers[0].read_sensors().position == sample.position[0]


def test_stop_centres_the_valve(robot: Robot) -> None:
    world = SimulatedWorld(robot)
    driver = SimDriver(world, 2)
    driver.set_valve(0.0)
    driver.stop()
    assert world.valve_commands[2] == world.valve_centres[2]


def test_bad_joint_or_voltage_is_refused(robot: Robot) -> None:
    world = SimulatedWorld(robot)
    with pytest.raises(ModbotError, match="joint 3 does not exist"):
        SimDriver(world, 3)
    with pytest.raises(ModbotError, match=r"valve command 12.0 V for joint 0"):
        SimDriver(world, 0).set_valve(12.0)
