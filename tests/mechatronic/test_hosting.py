"""Each module host runs only a distribution agent; the module's agents arrive serialized."""

from __future__ import annotations

import pytest

from modbot.agents import Agent, InProcessTransport, Platform, RequestFailed, run_simulated
from modbot.agents.distribution import DistributionAgent
from modbot.mechatronic.hosting import module_agent_registry, module_descriptions
from modbot.mechatronic.launch import start_cell
from modbot.mechatronic.names import distribution_agent_name

from .support import cell_of


def test_distribution_agents_start_the_modules_and_the_robot_configures() -> None:
    cell = cell_of("cartesian_3dof")

    async def main(clock):
        handle = await start_cell(cell, clock, start_modules=False)
        hosts = []
        for module_id in cell.module_ids:
            host = f"pi-{module_id}"
            platform = Platform(host, InProcessTransport(handle.network), clock)
            await platform.start()
            registry = module_agent_registry(
                {module_id: cell.driver(module_id)}, handle.runner, host=host,
                catalogue=cell.catalogue,
            )
            await platform.add_agent(DistributionAgent(distribution_agent_name(host), registry))
            hosts.append(platform)
        generator = await handle.platform.add_agent(Agent("generator"))
        for module_id in cell.module_ids:
            for description in module_descriptions(cell.report(module_id)):
                await generator.request(
                    distribution_agent_name(f"pi-{module_id}"),
                    "instantiate",
                    {"description": description.to_json()},
                )
        await handle.wait_ready(timeout=1.0)
        status = handle.leader.robot_status()
        wrong = module_descriptions(cell.report("x"))[0].to_json()
        with pytest.raises(RequestFailed, match="no hardware for module 'x'"):
            await generator.request(
                distribution_agent_name("pi-z"), "instantiate", {"description": wrong}
            )
        for platform in hosts:
            await platform.stop()
        await handle.stop()
        await handle.platform.stop()
        return status

    status = run_simulated(main)
    assert status.state == "ready" and status.geometry == "cartesian"
    assert {m.id: m.host for m in status.modules} == {"z": "pi-z", "x": "pi-x", "y": "pi-y"}
