"""Atomic, composite and decision skills, local and remote, and their JSON forms."""

import json

import pytest

from modbot.agents import (
    Agent,
    AgentId,
    Platform,
    RequestFailed,
    SimulatedClock,
    SkillError,
    native_skill,
)
from modbot.agents.composite_skills import CompositeSkill, DecisionSkill, skill_from_json
from modbot.agents.yellow_pages import YellowPages

from .helpers import simulate


class Axis(Agent):
    """A joint that remembers where it was sent and how long a move takes."""

    def __init__(self, name: str, stroke_mm: float = 300.0) -> None:
        super().__init__(name)
        self.position = 0.0
        self.skills["move"].spec.parameters["stroke_mm"] = stroke_mm

    @native_skill(doc="Go to y millimetres")
    async def move(self, y: float) -> float:
        await self.clock.sleep(abs(y - self.position) / 100.0)  # 100 mm/s
        self.position = y
        return self.position

    @native_skill()
    def where(self) -> float:
        return self.position

    def expression_state(self) -> dict:
        return {"position": self.position}


PICK = {
    "sequence": [
        {"call": "move", "agent": "x", "args": {"y": {"$": "inputs.x"}}, "as": "rx"},
        {
            "parallel": [
                {"call": "move", "agent": "y", "args": {"y": {"$": "inputs.y"}}},
                {"call": "move", "agent": "z", "args": {"y": 50}},
            ]
        },
        {"let": "rx + 0", "as": "x_done"},
    ]
}


def test_a_composite_skill_runs_remote_calls_in_sequence_and_parallel() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> tuple:
        for name in ("x", "y", "z"):
            await platform.add_agent(Axis(name))
        robot = await platform.add_agent(Agent("robot"))
        robot.add_skill(
            CompositeSkill(
                "pick",
                PICK,
                inputs={"x": "float", "y": "float"},
                result="[x_done, inputs.y]",
            )
        )
        user = await platform.add_agent(Agent("user"))
        result = await user.request("robot", "pick", {"x": 200, "y": 100})
        return result, clock.now()

    result, now = simulate(body)
    assert result == [200, 100]
    # x takes 2 s, then y (1 s) and z (0.5 s) run together: 3 s in all
    assert now == pytest.approx(3.0)


def test_decision_skills_choose_a_branch_from_results_and_agent_state() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> list:
        axis = await platform.add_agent(Axis("x"))
        axis.add_skill(
            DecisionSkill(
                "park",
                "state.position > inputs.limit",
                then={"call": "move", "args": {"y": 0}},
                orelse={"let": "'already parked'"},
                inputs={"limit": "float"},
            )
        )
        axis.add_skill(DecisionSkill("far", "state.position >= 100"))
        user = await platform.add_agent(Agent("user"))
        answers = [await user.request("x", "park", {"limit": 10})]
        await user.request("x", "move", {"y": 150})
        answers.append(await user.request("x", "far"))
        answers.append(await user.request("x", "park", {"limit": 10}))
        answers.append(await user.request("x", "far"))
        return answers

    assert simulate(body) == ["already parked", True, 0, False]


def test_a_composite_step_can_find_its_agent_in_the_yellow_pages() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> float:
        await platform.add_agent(YellowPages("yp", area="line"))
        short = await platform.add_agent(Axis("short", stroke_mm=100))
        long = await platform.add_agent(Axis("long", stroke_mm=400))
        for joint in (short, long):
            await joint.yellow_pages("yp").register(["line/robot1"])
        robot = await platform.add_agent(Agent("robot"))
        robot.add_skill(
            CompositeSkill(
                "reach",
                {
                    "call": "move",
                    "find": {"directory": "yp", "where": {"stroke_mm": {">=": 300}}},
                    "args": {"y": {"$": "inputs.y"}},
                },
                inputs={"y": "float"},
            )
        )
        user = await platform.add_agent(Agent("user"))
        await user.request("robot", "reach", {"y": 250})
        assert isinstance(long, Axis) and isinstance(short, Axis)
        return long.position + 1000 * short.position

    assert simulate(body) == 250


def test_a_failing_step_fails_the_composite_with_the_cause() -> None:
    async def body(platform: Platform, clock: SimulatedClock) -> str:
        robot = await platform.add_agent(Agent("robot"))
        robot.add_skill(CompositeSkill("go", {"call": "move", "agent": "ghost", "args": {}}))
        user = await platform.add_agent(Agent("user"))
        with pytest.raises(RequestFailed) as failed:
            await user.request("robot", "go")
        return failed.value.reason

    assert "unknown receiver ghost" in simulate(body)


@pytest.mark.parametrize(
    ("body", "problem"),
    [
        ({"call": ""}, "'call' must be a non-empty string"),
        ({"sequence": []}, "non-empty list"),
        ({"call": "a", "run": "rm -rf /"}, r"unknown keys \['run'\]"),
        ({"sequence": [{"if": "x.__dict__", "then": {"let": "1"}}]}, r"body\.sequence\[0\]\.if"),
        ({"call": "a", "args": {"y": {"$": "open('f')"}}}, r"body\.args\.y.*call"),
        ({"call": "a", "agent": "bad name"}, "agent name"),
        ("move", "a step must be an object"),
    ],
)
def test_bad_process_documents_fail_when_built_with_the_step_path(
    body: object, problem: str
) -> None:
    with pytest.raises(SkillError, match=problem):
        CompositeSkill("broken", body)  # type: ignore[arg-type]


def test_skills_round_trip_through_json_and_atomic_ones_only_name_native_methods() -> None:
    axis = Axis("x")
    composite = CompositeSkill("pick", PICK, inputs={"x": "float", "y": "float"}, result="rx")
    decision = DecisionSkill("far", "state.position >= 100", then={"let": "1"})
    for skill in (axis.skills["move"], composite, decision):
        document = json.loads(json.dumps(skill.to_json()))
        rebuilt = skill_from_json(document, axis)
        assert rebuilt.to_json() == skill.to_json()
        assert rebuilt.spec == skill.spec
    renamed = skill_from_json(
        {"name": "travel", "native": "move", "parameters": {"stroke_mm": 200}}, axis
    )
    assert renamed.spec.parameters == {"stroke_mm": 200}
    for bad in ({"name": "evil", "native": "__init__"}, {"name": "delete"}):
        with pytest.raises(SkillError, match="no native skill"):
            skill_from_json(bad, axis)
    with pytest.raises(SkillError, match="kind 'plugin'"):
        skill_from_json({"name": "x", "kind": "plugin"}, axis)
    assert AgentId("x") == axis.aid
