"""``modbot world --modbus-base-port P``: every module's I/O as a Modbus TCP server.

The world process then serves, besides its platform topics, one `RemoteIoServer` per module
on 127.0.0.1 (module j of the assembly on port P + j), wired to the module's joint through
`WorldServer.read_joint`/`command_valve` — so a Modbus valve write feeds the same valve
watchdog as a topic command, the fieldbus watchdog a real coupler has. The converters'
scales are those of each module's catalogue sensors.
"""

from __future__ import annotations

from dataclasses import dataclass

from modbot.drivers import JointReading
from modbot.drivers.codes import ConverterScales
from modbot.runtime.world_server import WorldServer
from modbot.world.devices.modbus_io import RemoteIoServer


@dataclass
class ServedJoint:
    """One module's joint of a running `WorldServer`, as a `Driver`."""

    server: WorldServer
    module_id: str

    def read_sensors(self) -> JointReading:
        return self.server.read_joint(self.server.module(self.module_id))

    def set_valve(self, volts: float) -> None:
        self.server.command_valve(self.server.module(self.module_id), volts)

    def stop(self) -> None:
        wires = self.server.module(self.module_id)
        self.server.command_valve(wires, float(self.server.world.valve_centres[wires.joint]))


async def start_remote_io(server: WorldServer, base_port: int) -> list[RemoteIoServer]:
    """Start one Modbus TCP server per module; all are stopped again if one cannot listen."""
    started: list[RemoteIoServer] = []
    try:
        for module in server.robot.modules:
            wires = server.module(module.id)
            remote = RemoteIoServer(
                ServedJoint(server, module.id),
                ConverterScales.of_sensors(module.type.actuator.sensors),
                port=base_port + wires.joint,
            )
            await remote.start()
            started.append(remote)
    except BaseException:
        await stop_remote_io(started)
        raise
    return started


async def stop_remote_io(servers: list[RemoteIoServer]) -> None:
    for remote in servers:
        await remote.stop()
