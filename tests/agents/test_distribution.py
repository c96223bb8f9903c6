"""The distribution agent builds described agents from allowed classes only."""

import re

import pytest

from modbot.agents import (
    Agent,
    InProcessNetwork,
    InProcessTransport,
    Platform,
    RequestFailed,
    SimulatedClock,
    native_skill,
    run_simulated,
)
from modbot.agents.distribution import (
    AgentClassRegistry,
    AgentDescription,
    DistributionAgent,
    DistributionError,
)
from modbot.agents.yellow_pages import YellowPages

from .helpers import simulate


class Valve(Agent):
    def __init__(self, name: str, port: int, gain: float = 1.0) -> None:
        super().__init__(name)
        self.port = port
        self.gain = gain

    @native_skill()
    def open_to(self, fraction: float) -> float:
        return fraction * self.gain


REGISTRY = AgentClassRegistry({"valve": Valve})

DESCRIPTION = AgentDescription(
    "valve",
    "v1@module1",
    params={"port": 3, "gain": 2.0},
    skills=[
        {"name": "open_to", "parameters": {"ports": 2}},
        {
            "kind": "decision",
            "name": "wide",
            "condition": "inputs.f > 0.5",
            "inputs": {"f": "float"},
        },
    ],
    registrations=[{"directory": "yp", "areas": ["robot/module1"], "lease": 1.0}],
)


def test_a_described_agent_is_started_registered_and_working() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple:
        await platform.add_agent(YellowPages("yp", area="robot"))
        await platform.add_agent(DistributionAgent("da@module1", REGISTRY))
        user = await platform.add_agent(Agent("user"))
        started = await user.request(
            "da@module1", "instantiate", {"description": DESCRIPTION.to_json()}
        )
        found = await user.yellow_pages("yp").search("open_to", where={"ports": 2})
        opened = await user.request("v1@module1", "open_to", {"fraction": 0.25})
        wide = await user.request("v1@module1", "wide", {"f": 0.7})
        return started, [r.agent.name for r in found], opened, wide

    started, found, opened, wide = simulate(body)
    assert started == {"agent": "v1@module1", "platform": "test"}
    assert found == ["v1@module1"] and opened == 0.5 and wide is True


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        ({"class": "os.system"}, "not allowed on this host; allowed: \\['valve'\\]"),
        ({"params": {"port": 3, "shell": "rm"}}, "do not fit"),
        ({"params": {}}, "do not fit"),
        ({"skills": [{"name": "x", "native": "__init__"}]}, "no native skill"),
        ({"skills": [{"kind": "decision", "name": "d", "condition": "open('f')"}]}, "call"),
        ({"pickle": "gASV..."}, "unknown keys \\['pickle'\\]"),
        ({"name": "bad name"}, "agent name"),
    ],
)
def test_bad_descriptions_fail_clearly_and_start_nothing(change: dict, problem: str) -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[str, list[str]]:
        await platform.add_agent(DistributionAgent("da", REGISTRY))
        user = await platform.add_agent(Agent("user"))
        document = {**DESCRIPTION.to_json(), "registrations": [], **change}
        with pytest.raises(RequestFailed) as failed:
            await user.request("da", "instantiate", {"description": document})
        return failed.value.reason, sorted(platform.agents)

    reason, agents = simulate(body)
    assert "Error" in reason
    assert re.search(problem, reason), reason
    assert agents == ["ams@test", "da", "user"]


def test_the_registry_refuses_non_agents_and_name_clashes() -> None:
    registry = AgentClassRegistry()
    registry.register(Valve, "valve")
    with pytest.raises(DistributionError, match="not an Agent subclass"):
        registry.register(dict, "dict")  # type: ignore[arg-type]
    with pytest.raises(DistributionError, match="already names"):
        registry.register(Agent, "valve")
    assert registry.name_of(Valve) == "valve" and registry.names() == ["valve"]


def test_an_agent_migrates_to_another_host_and_keeps_answering() -> None:
    async def main(clock: SimulatedClock) -> tuple:
        network = InProcessNetwork()
        here = Platform("here", InProcessTransport(network))
        there = Platform("there", InProcessTransport(network))
        await here.start()
        await there.start()
        await here.add_agent(DistributionAgent("da@here", REGISTRY))
        await there.add_agent(DistributionAgent("da@there", REGISTRY))
        user = await here.add_agent(Agent("user@here"))
        description = {**DESCRIPTION.to_json(), "registrations": []}
        await user.request("da@here", "instantiate", {"description": description})
        valve = here.agent("v1@module1")
        await valve.migrate("da@there")
        answer = await user.request("v1@module1", "open_to", {"fraction": 1.0})
        result = (valve.state.value, sorted(here.agents), sorted(there.agents), answer)
        with pytest.raises(DistributionError, match="no description"):
            await user.migrate("da@there")
        await there.stop()
        await here.stop()
        return result

    state, here_agents, there_agents, answer = run_simulated(main)
    assert state == "deleted" and "v1@module1" not in here_agents
    assert "v1@module1" in there_agents and answer == 2.0
