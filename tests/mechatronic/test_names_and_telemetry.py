"""Names, topics and the telemetry/status schemas shared with the runtime and the dashboard."""

import json

import pytest

from modbot.agents import AgentId
from modbot.agents.topics import check_topic, topic_matches
from modbot.mechatronic.errors import InvalidName, TelemetryError
from modbot.mechatronic.names import (
    control_agent_name,
    distribution_agent_name,
    leader_agent_name,
    module_of,
    resource_agent_name,
    robot_area,
    robot_status_topic,
    telemetry_topic,
    world_sensor_topic,
    world_valve_topic,
)
from modbot.mechatronic.telemetry import RobotStatus, TelemetrySample


def test_agent_names_are_valid_agent_ids_and_name_their_module() -> None:
    names = [
        resource_agent_name("M1", "robot7"),
        control_agent_name("M1", "robot7"),
        leader_agent_name("robot7"),
        distribution_agent_name("pi-3"),
    ]
    assert [AgentId(n).name for n in names] == [
        "M1.resource@robot7",
        "M1.control@robot7",
        "robot7.leader",
        "da.pi-3",
    ]
    assert module_of(names[0]) == module_of(names[1]) == "M1"
    assert module_of(names[2]) is None
    assert robot_area("robot7", "hall") == "hall/robot7"


def test_topics_are_valid_and_the_pattern_matches_every_module() -> None:
    topics = [
        telemetry_topic("robot1", "M1"),
        robot_status_topic("robot1"),
        world_sensor_topic("robot1", "M1"),
        world_valve_topic("robot1", "M1"),
    ]
    for topic in topics:
        check_topic(topic)
    assert topic_matches(telemetry_topic("robot1"), "telemetry/robot1/M2")
    assert not topic_matches(telemetry_topic("robot1"), "telemetry/robot2/M2")


@pytest.mark.parametrize("bad", ["", "a b", "x/y", "@m", "-m", "m.1"])
def test_bad_names_are_refused_naming_them(bad: str) -> None:
    with pytest.raises(InvalidName, match="module id"):
        resource_agent_name(bad)


def test_telemetry_sample_round_trips_through_json_and_names_a_bad_field() -> None:
    sample = TelemetrySample(
        robot="robot1", module_id="M1", t=1.5, reference=0.1, position=0.1002, error=0.0002,
        velocity_estimate=0.0, pressure_a=3e5, pressure_b=2.9e5, valve_v=5.1, controller="ct",
        state="holding",
    )
    wire = json.loads(json.dumps(sample.to_json()))
    assert TelemetrySample.from_json(wire) == sample
    with pytest.raises(TelemetryError, match="state"):
        TelemetrySample.from_json({**wire, "state": "dancing"})
    with pytest.raises(TelemetryError, match="valve_v"):
        TelemetrySample.from_json({k: v for k, v in wire.items() if k != "valve_v"})


def test_robot_status_round_trips_through_json() -> None:
    status = RobotStatus(
        robot="robot1", state="ready", geometry="cartesian", joint_types="PPP",
        dh=[{"theta": 1.57, "d": 0.0, "a": 0.0, "alpha": 1.57, "joint": "P"}],
        joint_limits=[(0.0, 0.3)],
        modules=[{"id": "z", "type": "linear", "joint": 0, "state": "active", "host": "pc",
                  "agents": ["z.resource@robot1"]}],
        time=2.0,
    )
    wire = json.loads(json.dumps(status.to_json()))
    assert RobotStatus.from_json(wire) == status
    with pytest.raises(TelemetryError, match=r"modules\.0\.state"):
        RobotStatus.from_json({**wire, "modules": [{**wire["modules"][0], "state": "asleep"}]})


def test_the_public_names_of_the_mechatronic_layer_are_there() -> None:
    import modbot.mechatronic as mechatronic

    assert "start_cell" in mechatronic.__all__ and "CoalitionLeader" in mechatronic.__all__
    for name in mechatronic.__all__:
        assert getattr(mechatronic, name) is not None, name
