"""A module's agents as a distribution agent builds them: from JSON parameters only.

`ResourceAgent` and `ModuleController` (`modbot.mechatronic`) take live objects — a
`Driver`, a `ModuleReport`, a `LoopRunner` — and derive their own names from the module id.
A serialized agent description carries only JSON, and the distribution agent passes the
agent's name first. These two subclasses are the adapters a module's computer allows in its
class registry: they build the remote driver (the joint lives in the world process), parse
the report and choose the real-time runner from plain parameters, and check that the name
they were given is the one the robot's naming scheme expects.
"""

from __future__ import annotations

import asyncio
from typing import Any

from modbot.agents import Clock
from modbot.drivers import Driver
from modbot.drivers.hardware_file import driver_from_file
from modbot.drivers.lifecycle import HardwareDriver
from modbot.drivers.remote import RemoteDriver
from modbot.mechatronic import names
from modbot.mechatronic.controller import ModuleController
from modbot.mechatronic.periodic import LoopStatistics
from modbot.mechatronic.resource import ResourceAgent
from modbot.mechatronic.runners import OnError, RealtimeRunner, Tick
from modbot.model import ModuleReport
from modbot.runtime.errors import RuntimeSetupError
from modbot.runtime.network import publishes_from_any_thread


def _check_name(given: str, expected: str, what: str) -> None:
    if given != expected:
        raise RuntimeSetupError(
            f"{what}: described as {given!r}, but its name must be {expected!r}"
        )


class HostedResourceAgent(ResourceAgent):
    """The resource agent of a module whose joint is reached over the world's topics.

    ``report`` is the module's `ModuleReport` as JSON (what its pins sense);
    ``valve_centre_v`` the voltage that closes its valve; ``stale_after_s`` how old a
    sensor sample may get before the driver declares the world gone. With ``hardware`` (the
    path of a hardware file, `modbot.drivers.hardware_file`) the joint is the module's own
    device instead, opened when the agent starts and closed when it ends.
    """

    def __init__(
        self,
        name: str,
        module_id: str,
        report: dict[str, Any],
        valve_centre_v: float,
        *,
        robot: str = names.DEFAULT_ROBOT,
        line: str = names.DEFAULT_LINE,
        host: str = "local",
        directory: str = names.YELLOW_PAGES,
        lease: float = 1.0,
        stale_after_s: float = 0.5,
        hardware: str | None = None,
    ) -> None:
        _check_name(name, names.resource_agent_name(module_id, robot), "resource agent")
        description = ModuleReport.model_validate(report)
        driver: Driver
        self.remote: RemoteDriver | None = None
        self.device: HardwareDriver | None = None
        if hardware is None:
            driver = self.remote = RemoteDriver(
                names.world_sensor_topic(robot, module_id),
                names.world_valve_topic(robot, module_id),
                valve_centre_v=valve_centre_v,
                stale_after_s=stale_after_s,
            )
        else:  # the module's own hardware, described by its hardware file
            driver = self.device = driver_from_file(hardware, module_id, description.type)
        super().__init__(
            module_id,
            driver,
            description,
            robot=robot,
            line=line,
            host=host,
            directory=directory,
            lease=lease,
        )

    async def setup(self) -> None:
        if self.remote is not None:
            self.remote.publish_from_caller = publishes_from_any_thread(self.platform)
            await self.remote.connect(self.platform)
        if self.device is not None:
            await asyncio.to_thread(self.device.open)
        await super().setup()

    async def takedown(self) -> None:
        await super().takedown()
        if self.remote is not None:
            await self.remote.close()
        if self.device is not None:
            self.device.close()


class PlatformRealtimeRunner:
    """A `RealtimeRunner` that binds to its agent's platform clock when the agent starts.

    A runner needs the clock, which an agent only has once it is on a platform; a serialized
    description cannot carry one. `bind` (from the agent's setup) creates the real runner.
    """

    def __init__(self, *, period_s: float = 1e-3, realtime_priority: int | None = 50) -> None:
        self.period_s = period_s
        self.realtime_priority = realtime_priority
        self._runner: RealtimeRunner | None = None

    def bind(self, clock: Clock) -> None:
        if self._runner is None:
            self._runner = RealtimeRunner(
                clock, period_s=self.period_s, realtime_priority=self.realtime_priority
            )

    def _bound(self) -> RealtimeRunner:
        if self._runner is None:
            raise RuntimeSetupError("real-time runner: bind(clock) must come before start()")
        return self._runner

    @property
    def running(self) -> bool:
        return self._runner is not None and self._runner.running

    @property
    def error(self) -> BaseException | None:
        return None if self._runner is None else self._runner.error

    def start(self, tick: Tick, *, name: str, on_error: OnError | None = None) -> None:
        self._bound().start(tick, name=name, on_error=on_error)

    def stop(self) -> None:
        if self._runner is not None:
            self._runner.stop()

    def statistics(self) -> LoopStatistics:
        if self._runner is None:
            return LoopStatistics(0, 0, 0.0, 0.0, 0.0, 0.0, False)
        return self._runner.statistics()


class HostedModuleController(ModuleController):
    """The module controller with its loop in a real-time thread (`PlatformRealtimeRunner`)."""

    def __init__(
        self,
        name: str,
        module_id: str,
        *,
        robot: str = names.DEFAULT_ROBOT,
        line: str = names.DEFAULT_LINE,
        directory: str = names.YELLOW_PAGES,
        controller: str = "ct",
        zero_position: float | None = None,
        telemetry_rate_hz: float = 100.0,
        lease: float = 1.0,
        period_s: float = 1e-3,
        realtime_priority: int | None = 50,
    ) -> None:
        _check_name(name, names.control_agent_name(module_id, robot), "module controller")
        self.realtime = PlatformRealtimeRunner(
            period_s=period_s, realtime_priority=realtime_priority
        )
        super().__init__(
            module_id,
            self.realtime,
            robot=robot,
            line=line,
            directory=directory,
            controller=controller,
            zero_position=zero_position,
            telemetry_rate_hz=telemetry_rate_hz,
            lease=lease,
        )

    async def setup(self) -> None:
        self.realtime.bind(self.clock)
        await super().setup()
