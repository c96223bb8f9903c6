"""The SPI link: frames, the microcontroller emulator against the world, the fault policy."""

from __future__ import annotations

import random

import numpy as np
import pytest

from modbot.drivers import DriverFault, SimDriver
from modbot.drivers import spi_frames as frames
from modbot.drivers.hardware_file import load_hardware_file
from modbot.drivers.lifecycle import HardwareError

from .hardware_support import HARDWARE, emulated_spi, spi_file, world


def test_frames_round_trip_and_every_single_bit_error_is_caught() -> None:
    rng = random.Random(3)
    for _ in range(200):
        reply = frames.Reply(
            echo=rng.randrange(1 << 16),
            status=rng.randrange(8),
            sample=rng.randrange(256),
            position=rng.randrange(-(1 << 31), 1 << 31),
            pressure_a=rng.randrange(4096),
            pressure_b=rng.randrange(4096),
            acceleration=rng.randrange(-2048, 2048),
        )
        encoded = frames.encode_reply(reply)
        assert len(encoded) == frames.FRAME_BYTES
        assert frames.decode_reply(encoded) == reply
        command = frames.Command(rng.randrange(1 << 16), rng.randrange(4096), frames.READ_ONLY)
        assert frames.decode_command(frames.encode_command(command)) == command
        bit = rng.randrange(8 * frames.FRAME_BYTES)
        corrupted = list(encoded)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        with pytest.raises(frames.FrameError, match="CRC"):
            frames.decode_reply(corrupted)


def test_frame_checks_name_what_is_wrong() -> None:
    good = frames.encode_command(frames.Command(1, 2048))
    with pytest.raises(frames.FrameError, match="17 bytes, expected 18"):
        frames.decode_command(good[:17])
    wrong_version = good[:16]
    wrong_version[1] = 2
    body = bytes(wrong_version)
    sealed = list(body) + list(frames.crc16(body).to_bytes(2, "big"))
    with pytest.raises(frames.FrameError, match="version 2, expected 1"):
        frames.decode_command(sealed)
    with pytest.raises(frames.FrameError, match="expected 0x5a"):
        frames.decode_reply(good)


def test_readings_through_the_link_equal_the_world_bit_for_bit() -> None:
    """Random valve commands for 300 ms: every sample the driver decodes is the world's."""
    sim = world()
    reference = SimDriver(sim, 0)
    driver, emulator = emulated_spi(sim)
    rng = np.random.default_rng(5)
    scales = spi_file().scales
    with driver:
        for k in range(300):
            volts = float(rng.uniform(3.0, 7.0)) if k % 20 == 0 else None
            read = driver.read_sensors()
            truth = reference.read_sensors()
            assert (read.position, read.pressure_a, read.pressure_b, read.acceleration) == (
                truth.position, truth.pressure_a, truth.pressure_b, truth.acceleration
            )
            if volts is not None:
                driver.set_valve(volts)
                assert sim.valve_commands[0] == scales.volts(scales.valve_code(volts))
                assert abs(sim.valve_commands[0] - volts) <= scales.valve_lsb / 2
            sim.step(None, 0.001)
    assert emulator.rejected == 0 and emulator.dropped == 0
    assert sim.valve_commands[0] == 5.0  # close() centres the valve


def test_occasional_crc_errors_and_dropped_frames_are_absorbed_and_counted() -> None:
    sim = world()
    driver, emulator = emulated_spi(sim, crc_error_rate=0.0005, miss_rate=0.0005, seed=2)
    with driver:
        for _ in range(2000):
            driver.read_sensors()
            driver.set_valve(5.2)
            sim.step(None, 0.001)
        statistics = driver.statistics  # type: ignore[attr-defined]
    assert emulator.rejected + emulator.dropped > 0
    assert statistics.errors > 0 or statistics.missed > 0
    assert driver.fault is None


def test_crc_errors_at_one_percent_fault_the_link_and_centre_the_valve() -> None:
    sim = world()
    driver, emulator = emulated_spi(sim, crc_error_rate=0.01, seed=1)
    with driver, pytest.raises(DriverFault) as raised:
        for _ in range(5000):
            driver.read_sensors()
            driver.set_valve(6.0)
            sim.step(None, 0.001)
    fault = raised.value
    assert fault.code == "crc"
    assert "SPI microcontroller" in fault.reason and "/dev/spidev0.0" in fault.reason
    for _ in range(30):  # the centring frame itself may be hit: then the watchdog centres
        emulator.poll()
        sim.step(None, 0.001)
    assert sim.valve_commands[0] == 5.0
    with pytest.raises(DriverFault) as again:  # latched: never retried behind the loop
        driver.read_sensors()
    assert again.value is fault


def test_a_device_that_stops_answering_is_a_timeout_and_its_watchdog_centres_the_valve() -> None:
    sim = world()
    driver, emulator = emulated_spi(sim)
    with driver:
        driver.set_valve(7.0)
        emulator.stop_answering()
        with pytest.raises(DriverFault) as raised:
            driver.read_sensors()
        assert raised.value.code == "timeout"
        assert "stopped answering" in raised.value.reason
        assert sim.valve_commands[0] != 5.0  # nobody could centre it yet
        for _ in range(25):
            emulator.poll()
            sim.step(None, 0.001)
        assert sim.valve_commands[0] == 5.0
        assert emulator.watchdog_trips == 1


@pytest.mark.parametrize(
    ("fault", "value", "code"),
    [("position_override", 0.40, "out_of_range"), ("sensor_fault", True, "sensor")],
)
def test_a_reading_out_of_range_or_a_sensor_flag_faults(
    fault: str, value: object, code: str
) -> None:
    sim = world()
    driver, emulator = emulated_spi(sim)
    with driver:
        driver.set_valve(6.5)
        setattr(emulator, fault, value)
        with pytest.raises(DriverFault) as raised:
            driver.read_sensors()
        assert raised.value.code == code
        assert sim.valve_commands[0] == 5.0


def test_a_frozen_sample_counter_is_stale() -> None:
    sim = world()
    driver, _ = emulated_spi(sim)
    with driver, pytest.raises(DriverFault, match=r"stale: .*same sensor sample for 20 reads"):
        for _ in range(25):
            driver.read_sensors()  # the world never steps


def test_a_missing_spi_device_is_one_clear_error(tmp_path) -> None:
    text = (HARDWARE / "spi.toml").read_text().replace("bus = 0", "bus = 7")
    path = tmp_path / "spi.toml"
    path.write_text(text)
    hardware = load_hardware_file(path)
    sim = world()
    from modbot.drivers.hardware_file import build_driver

    driver = build_driver(hardware, "z", sim.robot.modules[0].type)
    with pytest.raises(HardwareError, match=r"/dev/spidev7.0 does not exist: enable SPI"):
        driver.open()


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("bus = 0", "bus = 12", "spi.bus: Input should be less than or equal to 9 (got 12)"),
        (
            "position_lsb = 1.0e-5",
            "position_lsb = -1.0",
            "scales.position_lsb: Input should be greater than 0",
        ),
        (
            'driver = "spi"',
            'driver = "i2c"',
            "unknown driver 'i2c'; expected one of 'spi', 'modbus'",
        ),
        (
            "speed_hz = 1_000_000",
            'speed_hz = "fast"',
            "spi.speed_hz: Input should be a valid integer",
        ),
        ("mode = 0", "mode = 0\nphase = 1", "spi.phase: Extra inputs are not permitted"),
    ],
)
def test_a_wrong_hardware_file_is_one_line_naming_the_key(tmp_path, old, new, message) -> None:
    text = (HARDWARE / "spi.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(HardwareError) as raised:
        load_hardware_file(path)
    assert message in str(raised.value)
    assert str(path) in str(raised.value) and "\n" not in str(raised.value)
