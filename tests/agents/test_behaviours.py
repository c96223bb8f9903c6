"""JADE's behaviours on the simulated clock: scheduling, templates, errors, FSM."""

import time

import pytest

from modbot.agents import (
    AclMessage,
    Agent,
    CyclicBehaviour,
    FSMBehaviour,
    MessageTemplate,
    OneShotBehaviour,
    ParallelBehaviour,
    Platform,
    SequentialBehaviour,
    SimulatedClock,
    TickerBehaviour,
    WakerBehaviour,
    run_simulated,
)

from .helpers import simulate


class Record(OneShotBehaviour):
    def __init__(self, log: list[str], label: str, pause: float = 0.0) -> None:
        super().__init__(label)
        self.log = log
        self.label = label
        self.pause = pause

    async def run(self) -> None:
        if self.pause:
            await self.agent.clock.sleep(self.pause)
        self.log.append(self.label)


class Counter(TickerBehaviour):
    async def on_tick(self) -> None:
        pass


def test_ticker_ticks_on_absolute_deadlines_and_waker_fires_once() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[int, list[float]]:
        agent = await platform.add_agent(Agent("a"))
        ticker = agent.add_behaviour(Counter(0.01))
        woke: list[float] = []

        class Wake(WakerBehaviour):
            async def on_wake(self) -> None:
                woke.append(clock.now())

        agent.add_behaviour(Wake(0.25))
        await clock.sleep(1.0 + 1e-9)
        assert isinstance(ticker, Counter)
        return ticker.ticks, woke

    ticks, woke = simulate(body)
    assert ticks == 100
    assert woke == [pytest.approx(0.25)]


def test_many_1ms_tickers_for_8_simulated_seconds_are_cheap() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> int:
        tickers = []
        for index in range(6):
            agent = await platform.add_agent(Agent(f"module{index}"))
            tickers.append(agent.add_behaviour(Counter(0.001)))
        await clock.sleep(8.0 + 1e-9)
        return sum(t.ticks for t in tickers)  # type: ignore[attr-defined]

    started = time.process_time()
    ticks = simulate(body)
    cpu = time.process_time() - started
    assert ticks == 6 * 8000
    assert cpu < 3.0, f"{ticks} ticks took {cpu:.2f} s of CPU"


def test_a_ticker_that_overruns_skips_ticks_and_counts_them() -> None:
    class Slow(TickerBehaviour):
        async def on_tick(self) -> None:
            await self.agent.clock.sleep(0.025)  # 2.5 periods

    async def body(platform: Platform, clock: SimulatedClock) -> tuple[int, int]:
        agent = await platform.add_agent(Agent("a"))
        slow = agent.add_behaviour(Slow(0.01))
        await clock.sleep(0.3)
        return slow.ticks, slow.missed  # type: ignore[attr-defined]

    ticks, missed = simulate(body)
    assert ticks == 10  # a tick starts every 30 ms: at 10, 40, ..., 280 ms
    assert missed >= 2 * (ticks - 1)


def test_sequential_runs_in_order_and_parallel_runs_concurrently() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[list[str], float]:
        agent = await platform.add_agent(Agent("a"))
        log: list[str] = []
        agent.add_behaviour(
            SequentialBehaviour(
                Record(log, "first", 0.2),
                ParallelBehaviour(Record(log, "p-slow", 0.3), Record(log, "p-fast", 0.1)),
                Record(log, "last"),
            )
        )
        await clock.sleep(1.0)
        return log, clock.now()

    log, _ = simulate(body)
    assert log == ["first", "p-fast", "p-slow", "last"]


def test_parallel_any_ends_with_the_first_child_and_cancels_the_rest() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> list[str]:
        agent = await platform.add_agent(Agent("a"))
        log: list[str] = []
        agent.add_behaviour(
            SequentialBehaviour(
                ParallelBehaviour(Record(log, "slow", 5.0), Record(log, "fast", 0.1), when="any"),
                Record(log, "after"),
            )
        )
        await clock.sleep(10.0)
        return log

    assert simulate(body) == ["fast", "after"]


def test_fsm_follows_exit_codes_to_a_final_state() -> None:
    class Count(OneShotBehaviour):
        def __init__(self, counter: list[int]) -> None:
            super().__init__("count")
            self.counter = counter

        async def run(self) -> None:
            self.counter.append(len(self.counter))
            self.exit_code = "again" if len(self.counter) < 3 else "enough"

    async def body(platform: Platform, clock: SimulatedClock) -> tuple[list[int], list[str]]:
        agent = await platform.add_agent(Agent("a"))
        counter: list[int] = []
        log: list[str] = []
        fsm = FSMBehaviour("machine")
        fsm.add_state("count", Count(counter), initial=True)
        fsm.add_state("done", Record(log, "done"), final=True)
        fsm.add_transition("count", "count", "again")
        fsm.add_transition("count", "done", "enough")
        agent.add_behaviour(fsm)
        await clock.sleep(1.0)
        return counter, log

    assert simulate(body) == ([0, 1, 2], ["done"])


def test_an_fsm_without_a_transition_for_an_exit_code_is_reported_not_fatal() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> list[tuple[str, str]]:
        agent = await platform.add_agent(Agent("a"))
        fsm = FSMBehaviour("machine")
        fsm.add_state("start", Record([], "x"), initial=True)
        fsm.add_state("end", Record([], "y"), final=True)
        agent.add_behaviour(fsm)
        await clock.sleep(1.0)
        return agent.behaviour_errors

    errors = simulate(body)
    assert errors and "no transition" in errors[0][1]


def test_a_raising_behaviour_is_removed_and_the_agent_and_others_live_on() -> None:
    class Boom(OneShotBehaviour):
        async def run(self) -> None:
            raise RuntimeError("sensor unplugged")

    async def body(
        platform: Platform, clock: SimulatedClock
    ) -> tuple[list[tuple[str, str]], int, str]:
        agent = await platform.add_agent(Agent("a"))
        ticker = agent.add_behaviour(Counter(0.1))
        agent.add_behaviour(Boom("boom"))
        await clock.sleep(1.05)
        return agent.behaviour_errors, ticker.ticks, agent.state.value  # type: ignore[attr-defined]

    errors, ticks, state = simulate(body)
    assert errors == [("boom", "RuntimeError: sensor unplugged")]
    assert ticks == 10 and state == "active"


def test_a_behaviour_blocked_on_receive_never_freezes_the_others() -> None:
    class Listener(CyclicBehaviour):
        async def run(self) -> None:
            await self.receive()  # nobody sends anything

    async def body(platform: Platform, clock: SimulatedClock) -> int:
        agent = await platform.add_agent(Agent("a"))
        agent.add_behaviour(Listener())
        ticker = agent.add_behaviour(Counter(0.01))
        await clock.sleep(0.5 + 1e-9)
        return ticker.ticks  # type: ignore[attr-defined]

    assert simulate(body) == 50


def test_templates_route_messages_to_their_behaviours_and_the_rest_to_the_mailbox() -> None:
    class Collect(CyclicBehaviour):
        def __init__(self, seen: list[str]) -> None:
            super().__init__("collect")
            self.seen = seen

        async def run(self) -> None:
            message = await self.receive()
            if message is not None:
                self.seen.append(message.content)

    async def body(platform: Platform, clock: SimulatedClock) -> tuple[list[str], str | None]:
        receiver = await platform.add_agent(Agent("rx"))
        sender = await platform.add_agent(Agent("tx"))
        seen: list[str] = []
        receiver.add_behaviour(Collect(seen), MessageTemplate(ontology="alarm"))
        sender.send(AclMessage.create("inform", "tx", "rx", "fire", ontology="alarm"))
        sender.send(AclMessage.create("inform", "tx", "rx", "chat"))
        sender.send(AclMessage.create("inform", "tx", "rx", "smoke", ontology="alarm"))
        await clock.sleep(0.1)
        rest = await receiver.receive(MessageTemplate.of("inform", sender="tx"), timeout=0.1)
        return seen, rest.content if rest else None

    assert simulate(body) == (["fire", "smoke"], "chat")


def test_receive_with_timeout_returns_none_at_the_deadline() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[object, float]:
        agent = await platform.add_agent(Agent("a"))
        got = await agent.receive(MessageTemplate.of("inform"), timeout=0.4)
        return got, clock.now()

    got, now = simulate(body)
    assert got is None and now == pytest.approx(0.4)


def test_the_same_agent_code_runs_on_the_wall_clock() -> None:
    from modbot.agents import WallClock, run_realtime

    async def main(clock: WallClock) -> tuple[int, float]:
        platform = Platform("wall")
        await platform.start()
        agent = await platform.add_agent(Agent("a"))
        started = clock.now()
        ticker = agent.add_behaviour(Counter(0.01))
        await clock.sleep(0.105)
        elapsed = clock.now() - started
        await platform.stop()
        assert isinstance(ticker, Counter)
        return ticker.ticks + ticker.missed, elapsed

    ticks, elapsed = run_realtime(main)
    # every 10 ms deadline that passed was either ticked or counted as missed
    assert int(elapsed / 0.01) - 2 <= ticks <= int(elapsed / 0.01)


def test_behaviours_added_before_start_run_when_the_agent_starts() -> None:
    async def main(clock: SimulatedClock) -> list[str]:
        log: list[str] = []
        agent = Agent("early")
        agent.add_behaviour(Record(log, "ran"))
        platform = Platform("p")
        await platform.start()
        await platform.add_agent(agent)
        await clock.sleep(0.1)
        await platform.stop()
        return log

    assert run_simulated(main) == ["ran"]
