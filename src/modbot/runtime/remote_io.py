"""``modbot world --modbus-base-port P``: every module's I/O as a Modbus TCP server.

The world process then serves, besides its platform topics, one `RemoteIoServer` per module
on 127.0.0.1 (module j of the assembly on port P + j, `RemoteIo`), wired to the module's
joint through `WorldServer.read_joint`/`command_valve` — so a Modbus valve write feeds the
same valve watchdog as a topic command, the fieldbus watchdog a real coupler has. The
converters' scales are those of each module's catalogue sensors.
"""

from __future__ import annotations

import asyncio
import threading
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


class RemoteIo:
    """The world's Modbus servers, on an event loop of their own in a thread.

    Not on the platform's event loop: 6,000 requests a second (two per module and tick)
    would compete there with the platform's messages, and a platform stall would stall the
    fieldbus — a real coupler answers whatever its master's network does.
    """

    def __init__(self, server: WorldServer, base_port: int) -> None:
        self.servers = [
            RemoteIoServer(
                ServedJoint(server, module.id),
                ConverterScales.of_sensors(module.type.actuator.sensors),
                port=base_port + server.module(module.id).joint,
            )
            for module in server.robot.modules
        ]
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="modbus I/O")

    async def start(self) -> None:
        """Listen on every port; all are closed again if one cannot listen."""
        self._thread.start()
        try:
            for remote in self.servers:
                await asyncio.wrap_future(
                    asyncio.run_coroutine_threadsafe(remote.start(), self._loop)
                )
        except BaseException:
            await self.stop()
            raise

    async def stop(self) -> None:
        if not self._thread.is_alive():
            return
        for remote in self.servers:
            await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(remote.stop(), self._loop))
        self._loop.call_soon_threadsafe(self._loop.stop)
        await asyncio.to_thread(self._thread.join)
        self._loop.close()
