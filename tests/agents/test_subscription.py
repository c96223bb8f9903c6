"""FIPA Subscribe/notify with cancel."""

import pytest

from modbot.agents import Agent, Platform, RequestRefused, SimulatedClock

from .helpers import simulate


class Sensor(Agent):
    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.notice_topics.add("pressure")


def test_subscribers_get_every_notice_until_they_cancel() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple:
        sensor = await platform.add_agent(Sensor("sensor"))
        watcher = await platform.add_agent(Agent("watcher"))
        subscription = await watcher.subscribe("sensor", "pressure")
        sent = [sensor.notify("pressure", {"bar": bar}) for bar in (5.0, 5.5)]
        first = await subscription.get(timeout=1)
        second = await subscription.get(timeout=1)
        subscription.cancel()
        await clock.sleep(0.01)
        after_cancel = sensor.notify("pressure", {"bar": 6.0})
        return sent, first, second, after_cancel, subscription.ended

    sent, first, second, after_cancel, ended = simulate(body)
    assert sent == [1, 1]
    assert (first, second) == ({"bar": 5.0}, {"bar": 5.5})
    assert after_cancel == 0 and ended


def test_an_unknown_topic_is_refused_naming_the_offered_ones() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> str:
        await platform.add_agent(Sensor("sensor"))
        watcher = await platform.add_agent(Agent("watcher"))
        with pytest.raises(RequestRefused) as refused:
            await watcher.subscribe("sensor", "temperature")
        return refused.value.reason

    assert "['pressure']" in simulate(body)


def test_a_deleted_publisher_ends_its_subscriptions() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[bool, str, list]:
        sensor = await platform.add_agent(Sensor("sensor"))
        watcher = await platform.add_agent(Agent("watcher"))
        subscription = await watcher.subscribe("sensor", "pressure")
        await sensor.delete()
        notices = [notice async for notice in subscription]
        return subscription.ended, subscription.end_reason, notices

    ended, reason, notices = simulate(body)
    assert ended and "sensor was deleted" in reason and notices == []


def test_a_slow_subscriber_keeps_the_newest_notices_and_counts_drops() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple[list, int]:
        sensor = await platform.add_agent(Sensor("sensor"))
        watcher = await platform.add_agent(Agent("watcher"))
        subscription = await watcher.subscribe("sensor", "pressure", maxsize=2)
        for bar in range(5):
            sensor.notify("pressure", bar)
        await clock.sleep(0.01)
        return subscription.pending(), subscription.dropped

    assert simulate(body) == ([3, 4], 3)
