"""The FIPA lifecycle: legal transitions only, suspension holds work and messages."""

import pytest

from modbot.agents import (
    AclMessage,
    Agent,
    AgentState,
    LifecycleError,
    Platform,
    PlatformError,
    SimulatedClock,
    TickerBehaviour,
)
from modbot.agents.lifecycle import TRANSITIONS, check_transition

from .helpers import Calculator, simulate


class Counter(TickerBehaviour):
    async def on_tick(self) -> None:
        pass


def test_only_fipa_transitions_are_legal() -> None:
    legal = {(a, b) for a, targets in TRANSITIONS.items() for b in targets}
    for current in AgentState:
        for target in AgentState:
            if (current, target) in legal:
                check_transition("x", current, target)
            else:
                with pytest.raises(LifecycleError, match=f"agent x: cannot go from {current}"):
                    check_transition("x", current, target)
    assert (AgentState.SUSPENDED, AgentState.WAITING) not in legal
    assert not TRANSITIONS[AgentState.DELETED]


def test_setup_and_takedown_hooks_run_once() -> None:
    calls: list[str] = []

    class Hooked(Agent):
        async def setup(self) -> None:
            calls.append(f"setup {self.state.value}")

        async def takedown(self) -> None:
            calls.append(f"takedown {self.state.value}")

    async def body(platform: Platform, clock: SimulatedClock) -> None:
        agent = await platform.add_agent(Hooked("h"))
        await agent.delete()
        await agent.delete()
        assert "h" not in platform.agents

    simulate(body)
    assert calls == ["setup active", "takedown deleted"]


def test_suspended_agents_pause_behaviours_and_hold_messages_until_resumed() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[int, int, float]:
        calc = await platform.add_agent(Calculator("calc"))
        user = await platform.add_agent(Agent("user"))
        ticker = calc.add_behaviour(Counter(0.1))
        await clock.sleep(0.55)
        calc.suspend()
        ticks_at_suspend = ticker.ticks  # type: ignore[attr-defined]
        clock.call_later(1.0, calc.resume)
        result = await user.request("calc", "add", {"a": 1, "b": 1})
        answered_at = clock.now()
        with pytest.raises(LifecycleError):
            calc.wake()  # it is active, not waiting
        return ticks_at_suspend, result, answered_at

    ticks, result, answered = simulate(body)
    assert ticks == 5 and result == 2
    assert answered == pytest.approx(1.55)


def test_a_waiting_agent_wakes_on_the_next_message() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[str, str]:
        sleeper = await platform.add_agent(Agent("sleeper"))
        sender = await platform.add_agent(Agent("sender"))
        sleeper.wait()
        before = sleeper.state.value
        sender.send(AclMessage.create("inform", "sender", "sleeper", "wake up"))
        await clock.sleep(0.01)
        return before, sleeper.state.value

    assert simulate(body) == ("waiting", "active")


def test_duplicate_names_and_failing_setups_are_refused_clearly() -> None:
    class Broken(Agent):
        async def setup(self) -> None:
            raise ValueError("no hardware")

    async def body(platform: Platform, clock: SimulatedClock) -> None:
        await platform.add_agent(Agent("twin"))
        with pytest.raises(PlatformError, match="an agent 'twin' already exists"):
            await platform.add_agent(Agent("twin"))
        broken = Broken("broken")
        with pytest.raises(PlatformError, match="broken: setup failed: ValueError: no hardware"):
            await platform.add_agent(broken)
        assert broken.state is AgentState.DELETED and "broken" not in platform.agents

    simulate(body)
