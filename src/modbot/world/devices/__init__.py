"""Emulated devices: the other side of each real link, driven by the simulated world.

Each emulator implements a device exactly as the drivers of `modbot.drivers` expect it on
hardware — the module's microcontroller behind SPI ``xfer2``, the DGPIL position sensor
node on a CAN bus, a Modbus TCP remote I/O coupler — on one joint of a `SimulatedWorld`
(anything with the `Driver` calls: `SimDriver`, a cell's driver). Faults can be injected,
so that the drivers' fault handling is tested with the real protocol stacks.
"""
