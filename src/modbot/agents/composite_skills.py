"""Composite and decision skills (R-MAS-2): processes over other skills, as JSON.

A composite skill's ``body`` is a tree of steps:

* ``{"call": "move", "agent": "m1@robot", "args": {"y": {"$": "inputs.y"}}, "as": "r1"}`` —
  a skill call: local when ``agent`` is absent (or this agent), remote by FIPA Request, or
  on the first agent a yellow-pages search finds:
  ``{"call": "move", "find": {"directory": "yp", "area": "line/robot1", "where": {...}}}``.
  An argument ``{"$": "<expression>"}`` is computed from the variables; ``as`` stores the
  result under a name for later steps;
* ``{"sequence": [step, ...]}`` and ``{"parallel": [step, ...]}``;
* ``{"if": "<expression>", "then": step, "else": step}`` — a decision inside a process;
* ``{"let": "<expression>", "as": "name"}`` — compute a value.

Expressions (see `modbot.agents.expressions`) read ``inputs`` (the call's arguments),
``state`` (`Agent.expression_state`) and the ``as`` names. The skill's result is its
``result`` expression, or the last step's value. A `DecisionSkill` is a condition with
optional ``then`` / ``else`` steps (without them it returns the boolean).

Everything is validated and every expression compiled when the skill is built, so a bad
document fails at once with the path of the offending step.
"""

from __future__ import annotations

import abc
import asyncio
from typing import TYPE_CHECKING, Any

from modbot.agents.aid import AgentId
from modbot.agents.errors import AgentError, SkillError
from modbot.agents.expressions import Expression
from modbot.agents.message import JSONValue, check_json_content
from modbot.agents.skills import Skill, SkillSpec, bind_native

if TYPE_CHECKING:
    from modbot.agents.agent import Agent

_STEP_KEYS = {
    "call": {"call", "agent", "find", "args", "as", "timeout"},
    "sequence": {"sequence"},
    "parallel": {"parallel"},
    "if": {"if", "then", "else"},
    "let": {"let", "as"},
}


class _Step(abc.ABC):
    """One node of a composite skill's body, compiled and validated when the skill is built."""

    @abc.abstractmethod
    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        """Run the step for ``agent`` with the variables in ``scope``; returns its value."""


class _Call(_Step):
    def __init__(self, data: dict[str, Any], where: str) -> None:
        self.data = data
        self.skill = _text(data, "call", where)
        self.agent = AgentId(data["agent"]) if data.get("agent") is not None else None
        self.find = data.get("find")
        if self.find is not None and (
            not isinstance(self.find, dict) or not isinstance(self.find.get("directory"), str)
        ):
            raise SkillError(f"{where}: 'find' must be an object with a 'directory' name")
        raw_args = data.get("args", {})
        if not isinstance(raw_args, dict):
            raise SkillError(f"{where}: 'args' must be an object")
        self.args = {k: _value(v, f"{where}.args.{k}") for k, v in raw_args.items()}
        self.store = data.get("as")
        self.timeout = float(data.get("timeout", 5.0))

    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        args = {
            k: v.evaluate(scope) if isinstance(v, Expression) else v for k, v in self.args.items()
        }
        target = self.agent
        if self.find is not None:
            target = await self._search(agent)
        if target is None or target == agent.aid:
            skill = agent.skills.get(self.skill)
            if skill is None:
                raise SkillError(
                    f"agent {agent.name}: composite step calls {self.skill!r}, which it "
                    f"does not have (it offers {sorted(agent.skills)})"
                )
            result = await skill.call(agent, args)
        else:
            result = await agent.request(target, self.skill, args, timeout=self.timeout)
        if self.store:
            scope[self.store] = result
        return result

    async def _search(self, agent: Agent) -> AgentId:
        find = self.find
        assert find is not None
        pages = agent.yellow_pages(find["directory"])
        found = await pages.search(
            self.skill, where=find.get("where"), area=find.get("area"), timeout=self.timeout
        )
        if not found:
            raise SkillError(
                f"no agent offers skill {self.skill!r} in the yellow pages "
                f"{find['directory']} (area {find.get('area')!r}, where {find.get('where')!r})"
            )
        return found[0].agent


class _Sequence(_Step):
    def __init__(self, steps: list[_Step]) -> None:
        self.steps = steps

    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        result = None
        for step in self.steps:
            result = await step.run(agent, scope)
        return result


class _Parallel(_Sequence):
    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        return list(await asyncio.gather(*(step.run(agent, scope) for step in self.steps)))


class _If(_Step):
    def __init__(self, condition: Expression, then: _Step | None, orelse: _Step | None) -> None:
        self.condition = condition
        self.then = then
        self.orelse = orelse

    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        chosen = bool(self.condition.evaluate(scope))
        branch = self.then if chosen else self.orelse
        if branch is None:
            return chosen
        return await branch.run(agent, scope)


class _Let(_Step):
    def __init__(self, expression: Expression, store: str | None) -> None:
        self.expression = expression
        self.store = store

    async def run(self, agent: Agent, scope: dict[str, Any]) -> Any:
        value = self.expression.evaluate(scope)
        if self.store:
            scope[self.store] = value
        return value


def _text(data: dict[str, Any], key: str, where: str) -> str:
    value = data.get(key)
    if not isinstance(value, str) or not value:
        raise SkillError(f"{where}: {key!r} must be a non-empty string, got {value!r}")
    return value


def _expression(source: Any, where: str) -> Expression:
    try:
        return Expression(source)
    except SkillError as error:
        raise SkillError(f"{where}: {error}") from None


def _value(raw: Any, where: str) -> Any:
    if isinstance(raw, dict) and set(raw) == {"$"}:
        return _expression(raw["$"], where)
    check_json_content(raw, where)
    return raw


def compile_step(data: Any, where: str = "body") -> _Step:
    """Validate and compile one step of a process; raises `SkillError` with its path."""
    if not isinstance(data, dict):
        raise SkillError(f"{where}: a step must be an object, got {data!r}")
    kinds = [k for k in _STEP_KEYS if k in data]
    if len(kinds) != 1:
        raise SkillError(
            f"{where}: a step needs exactly one of {sorted(_STEP_KEYS)}, got keys {sorted(data)}"
        )
    kind = kinds[0]
    unknown = set(data) - _STEP_KEYS[kind]
    if unknown:
        raise SkillError(f"{where}: unknown keys {sorted(unknown)} in a {kind!r} step")
    try:
        if kind == "call":
            return _Call(data, where)
        if kind in ("sequence", "parallel"):
            items = data[kind]
            if not isinstance(items, list) or not items:
                raise SkillError(f"{where}: {kind!r} must be a non-empty list of steps")
            steps = [compile_step(s, f"{where}.{kind}[{i}]") for i, s in enumerate(items)]
            return _Sequence(steps) if kind == "sequence" else _Parallel(steps)
        if kind == "if":
            then = compile_step(data["then"], f"{where}.then") if "then" in data else None
            orelse = compile_step(data["else"], f"{where}.else") if "else" in data else None
            return _If(_expression(data["if"], f"{where}.if"), then, orelse)
        store = data.get("as")
        return _Let(_expression(data["let"], f"{where}.let"), store)
    except AgentError as error:
        if isinstance(error, SkillError):
            raise
        raise SkillError(f"{where}: {error}") from None


class CompositeSkill(Skill):
    """A process over other skills (see the module docs for the step language)."""

    def __init__(
        self,
        name: str,
        body: dict[str, Any],
        *,
        inputs: dict[str, str] | None = None,
        parameters: dict[str, JSONValue] | None = None,
        result: str | None = None,
        doc: str = "",
        exclusive: bool = False,
    ) -> None:
        super().__init__(
            SkillSpec(name, "composite", dict(parameters or {}), dict(inputs or {}), doc),
            exclusive=exclusive,
        )
        self.body = body
        self.result = result
        self._step = compile_step(body, f"skill {name}: body")
        self._result = _expression(result, f"skill {name}: result") if result else None

    def validate(self, args: dict[str, JSONValue]) -> None:
        missing = set(self.spec.inputs) - set(args)
        if missing:
            raise SkillError(f"skill {self.name}: missing inputs {sorted(missing)}")

    def start(self, agent: Agent, args: dict[str, JSONValue]) -> Any:
        return self._run(agent, args)

    async def _run(self, agent: Agent, args: dict[str, JSONValue]) -> Any:
        scope: dict[str, Any] = {"inputs": dict(args), "state": agent.expression_state()}
        last = await self._step.run(agent, scope)
        return self._result.evaluate(scope) if self._result is not None else last

    def to_json(self) -> dict[str, JSONValue]:
        data = self.spec.to_json()
        data["body"] = self.body
        if self.result is not None:
            data["result"] = self.result
        if self.exclusive:
            data["exclusive"] = True
        return data


class DecisionSkill(Skill):
    """A boolean condition over inputs, agent state and results, with optional branches."""

    def __init__(
        self,
        name: str,
        condition: str,
        *,
        then: dict[str, Any] | None = None,
        orelse: dict[str, Any] | None = None,
        inputs: dict[str, str] | None = None,
        parameters: dict[str, JSONValue] | None = None,
        doc: str = "",
    ) -> None:
        super().__init__(
            SkillSpec(name, "decision", dict(parameters or {}), dict(inputs or {}), doc)
        )
        self.condition = condition
        self.then = then
        self.orelse = orelse
        self._step = _If(
            _expression(condition, f"skill {name}: condition"),
            compile_step(then, f"skill {name}: then") if then is not None else None,
            compile_step(orelse, f"skill {name}: else") if orelse is not None else None,
        )

    def start(self, agent: Agent, args: dict[str, JSONValue]) -> Any:
        scope: dict[str, Any] = {"inputs": dict(args), "state": agent.expression_state()}
        return self._step.run(agent, scope)

    def to_json(self) -> dict[str, JSONValue]:
        data = self.spec.to_json()
        data["condition"] = self.condition
        if self.then is not None:
            data["then"] = self.then
        if self.orelse is not None:
            data["else"] = self.orelse
        return data


def skill_from_json(data: Any, agent: Agent, where: str = "skill") -> Skill:
    """Build the skill a JSON document describes, for ``agent``.

    An ``atomic`` document must name (``native``) a `native_skill` method of the agent's
    class — it may override the skill's public name and its search ``parameters``; nothing
    else about a native call can come from outside. Composite and decision documents are
    compiled (never executed as code).
    """
    if not isinstance(data, dict):
        raise SkillError(f"{where}: expected an object, got {data!r}")
    kind = data.get("kind", "atomic")
    spec = SkillSpec.from_json(data, where)
    if kind == "atomic":
        table = type(agent).native_skill_table()
        native = data.get("native")
        if native is None:  # named by its public skill name
            native = next((a for a, m in table.items() if m["name"] == spec.name), spec.name)
        if native not in table:
            raise SkillError(
                f"{where} {spec.name}: {type(agent).__name__} has no native skill {native!r}; "
                f"it has {sorted(table)}"
            )
        return bind_native(
            agent,
            native,
            name=spec.name,
            parameters=spec.parameters or None,
            doc=spec.doc or None,
            exclusive=data.get("exclusive"),
        )
    if kind == "composite":
        return CompositeSkill(
            spec.name,
            data.get("body"),  # type: ignore[arg-type]
            inputs=spec.inputs,
            parameters=spec.parameters,
            result=data.get("result"),
            doc=spec.doc,
            exclusive=bool(data.get("exclusive", False)),
        )
    if kind == "decision":
        return DecisionSkill(
            spec.name,
            data.get("condition"),  # type: ignore[arg-type]
            then=data.get("then"),
            orelse=data.get("else"),
            inputs=spec.inputs,
            parameters=spec.parameters,
            doc=spec.doc,
        )
    raise SkillError(
        f"{where} {spec.name}: kind {kind!r}, expected 'atomic', 'composite' or 'decision'"
    )
