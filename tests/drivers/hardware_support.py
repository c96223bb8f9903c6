"""A world joint behind each real driver's emulated device, for the driver tests."""

from __future__ import annotations

from modbot.drivers import SimDriver
from modbot.drivers.hardware_file import Devices, HardwareFile, build_driver, load_hardware_file
from modbot.drivers.lifecycle import HardwareDriver
from modbot.model import load
from modbot.model.examples import examples_directory
from modbot.world import SimulatedWorld
from modbot.world.devices.microcontroller import MicrocontrollerEmulator

HARDWARE = examples_directory() / "hardware"


def world() -> SimulatedWorld:
    return SimulatedWorld(load(examples_directory() / "cartesian_3dof.toml"))


def spi_file() -> HardwareFile:
    return load_hardware_file(HARDWARE / "spi.toml")


def emulated_spi(
    sim: SimulatedWorld, joint: int = 0, hardware: HardwareFile | None = None, **faults: float
) -> tuple[HardwareDriver, MicrocontrollerEmulator]:
    """An (unopened) SPI driver of ``joint`` on a microcontroller emulator."""
    hardware = hardware or spi_file()
    assert hardware.spi is not None
    module_type = sim.robot.modules[joint].type
    emulator = MicrocontrollerEmulator(
        SimDriver(sim, joint),
        hardware.scales,
        valve_centre_v=module_type.actuator.valve.command_centre_v,
        watchdog_s=hardware.spi.watchdog_s,
        seed=int(faults.pop("seed", 0)),
        **faults,
    )
    driver = build_driver(hardware, sim.robot.modules[joint].id, module_type,
                          devices=Devices(spi=emulator))
    return driver, emulator
