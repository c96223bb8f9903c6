"""The real drivers' cost per control cycle, and the loop rate each sustains.

Figures, each with its anchor measured in the same run:

* SPI (`SpiDriver` on the microcontroller emulator of a world joint): one cycle is a
  read-only transfer and a valve transfer — frame encode, ``xfer2``, decode and checks.
  Anchor: the bare ``xfer2`` calls on the same emulator with pre-encoded frames, so the
  difference is the driver's own cost (goal ≤ 30 µs per cycle).
* SPI with the position over CAN (python-can virtual bus, the emulated sensor node sending
  one message per cycle, outside the timed part).
* Modbus TCP (`ModbusDriver`, pymodbus client) against the emulated coupler (pymodbus TCP
  server on 127.0.0.1 in its own thread): one exchange of the process image — a write of
  the valve register and a read of the input registers, as the driver's exchange thread
  times it. Anchor: the bare pymodbus client doing the same two requests (goal ≤ 1.3×).
  The control loop's own cycle on the image is in the sustained-rate figure.
* The highest loop rate (of 250 Hz … 4 kHz) at which each driver's cycle runs in a
  `PeriodicLoop` with ≤ 1 % missed deadlines (goal: 1 kHz on SPI and CAN).
* Full run only: the case-study variant over Modbus TCP hardware-in-the-loop (leader, world
  with ``--modbus-base-port``, three ``modbot module --hardware``, ``modbot follow``)
  against the same processes with the `RemoteDriver` (per-joint RMS and final error).

    python bench/bench_drivers.py [--quick] [--json]

The machine is shared: its load average is reported with the figures.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import can

from modbot.drivers import SimDriver
from modbot.drivers import spi_frames as frames
from modbot.drivers.codes import ConverterScales
from modbot.drivers.hardware_file import Devices, build_driver, load_hardware_file
from modbot.drivers.modbus import ModbusDriver
from modbot.mechatronic.periodic import PeriodicLoop
from modbot.model import load
from modbot.runtime.launcher import ProcessGroup
from modbot.runtime.network import free_local_port
from modbot.world import SimulatedWorld
from modbot.world.devices.can_sensor import PositionSensorNode
from modbot.world.devices.microcontroller import MicrocontrollerEmulator
from modbot.world.devices.modbus_io import RemoteIoServer

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"
HARDWARE = EXAMPLES / "hardware"
RATES_HZ = (250, 500, 1000, 2000, 4000)
KEY = "bench-drivers-key-0123456789abcdef"

Cycle = Callable[[], None]


def _world() -> SimulatedWorld:
    return SimulatedWorld(load(EXAMPLES / "cartesian_3dof.toml"))


def _timed(cycle: Cycle, count: int) -> list[float]:
    """µs per call of ``cycle``, ``count`` times (after 200 warm-up calls)."""
    for _ in range(200):
        cycle()
    samples = []
    clock = time.perf_counter_ns
    for _ in range(count):
        begun = clock()
        cycle()
        samples.append((clock() - begun) / 1e3)
    return samples


def _summary(samples: list[float]) -> dict[str, float]:
    ordered = sorted(samples)
    return {
        "median_us": statistics.median(ordered),
        "p99_us": ordered[int(0.99 * (len(ordered) - 1))],
    }


def _sustained_rate(cycle: Cycle, seconds: float) -> dict[str, Any]:
    """The highest rate of RATES_HZ with ≤ 1 % missed deadlines (and each rate's misses)."""
    best = 0
    missed: dict[str, float] = {}
    for rate in RATES_HZ:
        loop = PeriodicLoop(
            lambda _deadline: cycle(), 1.0 / rate, name="bench", realtime_priority=None
        )
        loop.start()
        time.sleep(seconds)
        loop.stop()
        figures = loop.statistics()
        fraction = figures.missed_deadlines / max(1, figures.ticks + figures.missed_deadlines)
        missed[str(rate)] = fraction
        if loop.error is not None:
            raise RuntimeError(f"the {rate} Hz loop failed: {loop.error!r}")
        if fraction <= 0.01:
            best = rate
        else:
            break
    return {"max_rate_hz": best, "missed_fraction_by_rate": missed}


# -- SPI and CAN ------------------------------------------------------------------------
def _spi_rig(with_can: bool) -> tuple[Any, MicrocontrollerEmulator, Cycle, list[can.BusABC]]:
    hardware = load_hardware_file(HARDWARE / ("spi_can.toml" if with_can else "spi.toml"))
    assert hardware.spi is not None
    sim = _world()
    joint = SimDriver(sim, 0)
    emulator = MicrocontrollerEmulator(
        joint, hardware.scales, valve_centre_v=5.0, watchdog_s=hardware.spi.watchdog_s
    )
    buses: list[can.BusABC] = []
    devices = Devices(spi=emulator)
    node = None
    if with_can:
        node_bus = can.Bus(interface="virtual", channel="bench-drivers")
        pi_bus = can.Bus(interface="virtual", channel="bench-drivers")
        buses = [node_bus, pi_bus]
        node = PositionSensorNode(node_bus, joint, hardware.scales, node_id=1)
        node.publish()
        devices = Devices(spi=emulator, can_bus=pi_bus)
    driver = build_driver(hardware, "z", sim.robot.modules[0].type, devices=devices)
    driver.open()
    steps = [0]

    def advance() -> None:  # new sample for the next cycle (outside the driver's cost)
        steps[0] += 1
        if steps[0] % 10 == 0:
            sim.step(None, 0.001)
        if node is not None:
            node.publish()

    return driver, emulator, advance, buses


def bench_spi(count: int, rate_seconds: float, with_can: bool) -> dict[str, Any]:
    driver, emulator, advance, buses = _spi_rig(with_can)
    volts = [5.0 + 0.5 * ((k % 7) - 3) / 3 for k in range(7)]
    k = [0]

    def driver_cycle() -> None:
        driver.read_sensors()
        k[0] += 1
        driver.set_valve(volts[k[0] % 7])

    read = frames.encode_command(frames.Command(1, 0, frames.READ_ONLY))
    write = frames.encode_command(frames.Command(2, 2048, 0))

    def raw_cycle() -> None:
        emulator.xfer2(read)
        emulator.xfer2(write)

    def timed_driver() -> list[float]:
        samples = []
        clock = time.perf_counter_ns
        for _ in range(200):
            driver_cycle()
            advance()
        for _ in range(count):
            begun = clock()
            driver_cycle()
            samples.append((clock() - begun) / 1e3)
            advance()
        return samples

    try:
        cycle = _summary(timed_driver())
        raw = _summary(_timed(raw_cycle, count))

        def loop_cycle() -> None:
            driver_cycle()
            advance()

        rate = _sustained_rate(loop_cycle, rate_seconds)
    finally:
        driver.close()
        for bus in buses:
            bus.shutdown()
    overhead = cycle["median_us"] - raw["median_us"]
    return {
        "cycle": cycle,
        "bare_xfer2_cycle": raw,
        "driver_overhead_us": overhead,
        "ratio_to_bare": cycle["median_us"] / raw["median_us"],
        "goal_overhead_le_30us_met": overhead <= 30.0,
        **rate,
    }


# -- Modbus -------------------------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@contextmanager
def _coupler(sim: SimulatedWorld, port: int) -> Iterator[RemoteIoServer]:
    loop = asyncio.new_event_loop()
    sensors = sim.robot.modules[0].type.actuator.sensors
    server = RemoteIoServer(SimDriver(sim, 0), ConverterScales.of_sensors(sensors), port=port)
    thread = threading.Thread(target=loop.run_forever, daemon=True)
    thread.start()
    asyncio.run_coroutine_threadsafe(server.start(), loop).result(timeout=30)
    try:
        yield server
    finally:
        asyncio.run_coroutine_threadsafe(server.stop(), loop).result(timeout=30)
        loop.call_soon_threadsafe(loop.stop)
        thread.join(timeout=30)
        loop.close()


def bench_modbus(count: int, rate_seconds: float) -> dict[str, Any]:
    from pymodbus.client import ModbusTcpClient

    sim = _world()
    port = _free_port()
    # the example file, with the loaded machine's allowances of the HIL test (stalls of
    # up to 2 s happen under a load of 20+ on 2 cores)
    text = (
        (HARDWARE / "modbus.toml")
        .read_text()
        .replace("z = 15020", f"z = {port}")
        .replace("unit = 1\n", "unit = 1\nstale_after_s = 2.0\n")
        .replace("timeout_s = 0.5 ", "timeout_s = 1.0 ")
    )
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "modbus.toml"
        path.write_text(text)
        hardware = load_hardware_file(path)
    assert hardware.modbus is not None
    registers = hardware.modbus.registers
    def advance() -> None:
        sim.step(None, 0.001)

    with _coupler(sim, port):
        driver = build_driver(hardware, "z", sim.robot.modules[0].type)
        assert isinstance(driver, ModbusDriver)
        bare = ModbusTcpClient("127.0.0.1", port=port, timeout=5.0, retries=1)
        bare.connect()
        try:

            def bare_cycle() -> None:
                bare.read_input_registers(registers.first, count=registers.span, device_id=1)
                bare.write_register(registers.valve, 2048, device_id=1)

            # alternated, so that the machine's load hits both alike: the bare client's
            # round trips, then as long the driver's own exchanges (write + read)
            anchor_samples: list[float] = []
            for _ in range(5):
                anchor_samples += _timed(bare_cycle, count // 5)
                driver.open()
                time.sleep(max(0.05, sum(anchor_samples[-(count // 5) :]) / 1e6))
                driver.close()
            cycle_samples = driver.exchange_durations_us()
            cycle, anchor = _summary(cycle_samples), _summary(anchor_samples)
            driver.open()
            exchanges = driver.exchanges
            time.sleep(rate_seconds)
            exchange_rate = (driver.exchanges - exchanges) / rate_seconds

            def loop_cycle() -> None:
                driver.read_sensors()
                driver.set_valve(5.0)
                advance()

            rate = _sustained_rate(loop_cycle, rate_seconds)
        finally:
            driver.close()
            bare.close()
    ratio = cycle["median_us"] / anchor["median_us"]
    return {
        "cycle": cycle,
        "bare_pymodbus_cycle": anchor,
        "ratio_to_bare": ratio,
        "goal_ratio_le_1_3_met": ratio <= 1.3,
        "exchanges_per_s": exchange_rate,
        **rate,
    }


# -- hardware in the loop against the remote driver (full run only) ------------------------
def _distributed_run(modbus: bool) -> list[dict[str, Any]]:
    endpoint = f"tcp/127.0.0.1:{free_local_port()}"
    robot = "benchhil" if modbus else "benchremote"
    group = ProcessGroup(KEY, cwd=ROOT)
    with tempfile.TemporaryDirectory() as directory:
        extra: list[str] = []
        module_extra: list[str] = []
        if modbus:
            base = free_local_port()
            text = (
                (HARDWARE / "modbus.toml")
                .read_text()
                .replace(
                    "ports = { z = 15020, x = 15021, y = 15022 }",
                    f"ports = {{ z = {base}, x = {base + 1}, y = {base + 2} }}",
                )
            )
            path = Path(directory) / "modbus.toml"
            path.write_text(text)
            extra = ["--modbus-base-port", str(base)]
            module_extra = ["--hardware", str(path)]
        try:
            leader = group.start("leader", "leader", "--robot", robot, "--listen", endpoint)
            leader.wait_for("ready", 60)
            world = group.start(
                "world",
                "world",
                str(EXAMPLES / "cartesian_3dof.toml"),
                "--robot",
                robot,
                "--connect",
                endpoint,
                *extra,
            )
            world.wait_for("ready", 60)
            modules = [
                group.start(
                    f"module {m}",
                    "module",
                    "--id",
                    m,
                    "--robot",
                    robot,
                    "--connect",
                    endpoint,
                    *module_extra,
                )
                for m in ("z", "x", "y")
            ]
            for process in modules:
                process.wait_for("ready", 120)
            leader.wait_for("configured as", 60)
            follow = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "modbot",
                    "follow",
                    "--robot",
                    robot,
                    "--connect",
                    endpoint,
                    "--points",
                    str(EXAMPLES / "case_study_variant.csv"),
                    "--json",
                ],
                capture_output=True,
                text=True,
                timeout=180,
                cwd=ROOT,
                env={**os.environ, "MODBOT_PLATFORM_KEY": KEY},
            )
        finally:
            group.close()
    report = json.loads(follow.stdout)
    if not report["ok"]:
        raise RuntimeError(f"the {'Modbus' if modbus else 'remote'} run failed: {report}")
    return [
        {k: j[k] for k in ("module_id", "rms_error_m", "max_error_m", "final_error_m")}
        for j in report["joints"]
    ]


def bench_hardware_in_the_loop() -> dict[str, Any]:
    remote = _distributed_run(modbus=False)
    modbus = _distributed_run(modbus=True)
    return {
        "remote_driver": remote,
        "modbus_tcp": modbus,
        "rms_difference_mm": {
            a["module_id"]: (b["rms_error_m"] - a["rms_error_m"]) * 1e3
            for a, b in zip(remote, modbus, strict=True)
        },
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples, ≤ 30 s")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    count = 1_000 if args.quick else 20_000
    rate_seconds = 0.4 if args.quick else 2.0
    begun = time.perf_counter()
    load_before = os.getloadavg()
    report: dict[str, Any] = {
        "spi": bench_spi(count, rate_seconds, with_can=False),
        "spi_can": bench_spi(count, rate_seconds, with_can=True),
        "modbus_tcp": bench_modbus(count // 5, rate_seconds),
    }
    if not args.quick:
        report["hardware_in_the_loop"] = bench_hardware_in_the_loop()
    report["load_average"] = [load_before, os.getloadavg()]
    report["seconds"] = time.perf_counter() - begun
    if args.json:
        print(json.dumps(report))
        return
    for name in ("spi", "spi_can", "modbus_tcp"):
        figures = report[name]
        anchor = figures.get("bare_xfer2_cycle") or figures["bare_pymodbus_cycle"]
        print(
            f"{name:10s} cycle {figures['cycle']['median_us']:7.1f} µs (p99 "
            f"{figures['cycle']['p99_us']:7.1f}); bare {anchor['median_us']:7.1f} µs; ratio "
            f"{figures['ratio_to_bare']:.2f}; sustains {figures['max_rate_hz']} Hz"
        )
    if "hardware_in_the_loop" in report:
        for name, difference in report["hardware_in_the_loop"]["rms_difference_mm"].items():
            print(f"HIL {name}: Modbus RMS − remote RMS = {difference:+.2f} mm")
    print(f"load average {report['load_average']}, {report['seconds']:.1f} s")


if __name__ == "__main__":
    main()
