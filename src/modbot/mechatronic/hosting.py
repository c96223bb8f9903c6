"""A module's agents started by its host's distribution agent, from serialized descriptions.

The thesis starts only a distribution agent on each module's computer (R-MAS-4); a generator
elsewhere sends it the module's agents as descriptions (class name + JSON parameters) and it
instantiates them. What cannot travel as JSON — the hardware driver and the loop runner —
belongs to the host: `module_agent_registry` binds them, so a description names only the
module id and its settings, and a host can only ever start agents for hardware it has.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from modbot.agents.distribution import AgentClassRegistry, AgentDescription
from modbot.drivers import Driver
from modbot.mechatronic import names
from modbot.mechatronic.control_agent import ControlAgent
from modbot.mechatronic.errors import ModuleError
from modbot.mechatronic.resource import ResourceAgent
from modbot.mechatronic.runners import LoopRunner
from modbot.model import Catalogue, ModuleReport

RESOURCE_CLASS = "ResourceAgent"
CONTROLLER_CLASS = "ControlAgent"


def _check_name(name: str, expected: str) -> None:
    if name != expected:
        raise ModuleError(f"agent description names {name!r}, but this agent must be {expected!r}")


def module_agent_registry(
    drivers: Mapping[str, Driver],
    runner: Callable[[], LoopRunner],
    *,
    catalogue: Catalogue | None = None,
    host: str = "local",
) -> AgentClassRegistry:
    """The agent classes a module host allows, bound to its drivers and its loop runner."""

    def driver_of(module_id: str) -> Driver:
        try:
            return drivers[module_id]
        except KeyError:
            raise ModuleError(
                f"host {host!r} has no hardware for module {module_id!r}; it drives "
                f"{sorted(drivers)}"
            ) from None

    class HostedResourceAgent(ResourceAgent):
        def __init__(
            self,
            name: str,
            *,
            module_id: str,
            report: dict[str, Any],
            robot: str = names.DEFAULT_ROBOT,
            line: str = names.DEFAULT_LINE,
            lease: float = 1.0,
        ) -> None:
            _check_name(name, names.resource_agent_name(module_id, robot))
            super().__init__(
                module_id,
                driver_of(module_id),
                ModuleReport.model_validate(report),
                robot=robot,
                line=line,
                host=host,
                lease=lease,
                catalogue=catalogue,
            )

    class HostedControlAgent(ControlAgent):
        def __init__(
            self,
            name: str,
            *,
            module_id: str,
            robot: str = names.DEFAULT_ROBOT,
            line: str = names.DEFAULT_LINE,
            controller: str = "ct",
            zero_position: float | None = None,
            telemetry_rate_hz: float = 100.0,
            lease: float = 1.0,
        ) -> None:
            _check_name(name, names.control_agent_name(module_id, robot))
            driver_of(module_id)
            super().__init__(
                module_id,
                runner(),
                robot=robot,
                line=line,
                controller=controller,
                zero_position=zero_position,
                telemetry_rate_hz=telemetry_rate_hz,
                lease=lease,
            )

    return AgentClassRegistry(
        {RESOURCE_CLASS: HostedResourceAgent, CONTROLLER_CLASS: HostedControlAgent}
    )


def module_descriptions(
    report: ModuleReport,
    *,
    robot: str = names.DEFAULT_ROBOT,
    line: str = names.DEFAULT_LINE,
    controller: str = "ct",
    lease: float = 1.0,
) -> list[AgentDescription]:
    """The serialized agents of one module, resource agent first (send them in order)."""
    module_id = report.id
    common: dict[str, Any] = {"module_id": module_id, "robot": robot, "line": line,
                              "lease": lease}
    return [
        AgentDescription(
            RESOURCE_CLASS,
            names.resource_agent_name(module_id, robot),
            {**common, "report": report.model_dump(mode="json")},
        ),
        AgentDescription(
            CONTROLLER_CLASS,
            names.control_agent_name(module_id, robot),
            {**common, "controller": controller},
        ),
    ]
