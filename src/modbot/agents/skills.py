"""Skills (R-MAS-2): what an agent offers, described for the yellow pages, callable by request.

`AtomicSkill` wraps a native Python callable of an agent (``move(y)``, ``read_pressure()``).
Composite and decision skills, built from other skills, live in `modbot.agents.composite_skills`.
Every skill has a `SkillSpec` (name, descriptive parameters that yellow-pages searches can
constrain, named inputs, a doc line) and a JSON form.

Mark methods of an `Agent` subclass with `native_skill` to give every instance that atomic
skill; only such methods can be named by a serialized agent description, so a description
can never reach an arbitrary attribute.
"""

from __future__ import annotations

import inspect
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, TypeVar

from modbot.agents.errors import SkillError
from modbot.agents.message import JSONValue, check_json_content

if TYPE_CHECKING:
    from modbot.agents.agent import Agent

F = TypeVar("F", bound=Callable[..., Any])

#: Attribute set on methods marked with `native_skill`.
NATIVE_SKILL_MARK = "__modbot_native_skill__"


@dataclass(frozen=True)
class SkillSpec:
    """What the yellow pages know of a skill.

    ``parameters`` are static properties a search may constrain (``{"stroke_mm": 300}``);
    ``inputs`` name the call arguments and their types, for callers and UIs.
    """

    name: str
    kind: str = "atomic"
    parameters: dict[str, JSONValue] = field(default_factory=dict)
    inputs: dict[str, str] = field(default_factory=dict)
    doc: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise SkillError(f"skill name {self.name!r}: expected a non-empty string")
        check_json_content(self.parameters, f"skill {self.name}: parameters")

    def to_json(self) -> dict[str, JSONValue]:
        """The JSON form used in registrations and agent descriptions."""
        return {
            "name": self.name,
            "kind": self.kind,
            "parameters": dict(self.parameters),
            "inputs": dict(self.inputs),
            "doc": self.doc,
        }

    @classmethod
    def from_json(cls, data: JSONValue, where: str = "skill") -> SkillSpec:
        """Parse the JSON form; raises `SkillError` naming the bad field."""
        if not isinstance(data, dict) or not isinstance(data.get("name"), str):
            raise SkillError(f"{where}: expected an object with a string 'name', got {data!r}")
        parameters = data.get("parameters", {})
        inputs = data.get("inputs", {})
        if not isinstance(parameters, dict) or not isinstance(inputs, dict):
            raise SkillError(f"{where} {data['name']}: 'parameters'/'inputs' must be objects")
        if not all(isinstance(v, str) for v in inputs.values()):
            raise SkillError(f"{where} {data['name']}: 'inputs' values must be type names")
        return cls(
            data["name"],
            str(data.get("kind", "atomic")),
            dict(parameters),
            dict(inputs),
            str(data.get("doc", "")),
        )


class Skill(ABC):
    """A named capability an agent executes on request (or in a Contract Net).

    ``exclusive`` skills run one at a time: while one runs (or is promised to a Contract
    Net initiator) the agent refuses further calls and cfps as busy, as FIPA expects.
    """

    def __init__(self, spec: SkillSpec, *, exclusive: bool = False) -> None:
        self.spec = spec
        self.exclusive = exclusive
        self.active = 0
        self.reserved = 0

    @property
    def name(self) -> str:
        """The skill's name (what a request's ``action`` names)."""
        return self.spec.name

    def busy(self) -> bool:
        """Whether a new call must be refused now."""
        return self.exclusive and (self.active + self.reserved) > 0

    def validate(self, args: dict[str, JSONValue]) -> None:
        """Raise `SkillError` if ``args`` cannot be passed to this skill (→ refuse)."""
        return None

    def bid(self, agent: Agent, args: dict[str, JSONValue]) -> JSONValue:
        """The proposal for a Contract Net cfp; None means refuse. Default: ``{}``."""
        return {}

    @abstractmethod
    def start(self, agent: Agent, args: dict[str, JSONValue]) -> Any:
        """Begin the skill: return its result, or an awaitable of it."""

    async def call(self, agent: Agent, args: dict[str, JSONValue]) -> JSONValue:
        """Run the skill to its result (validation included)."""
        self.validate(args)
        self.active += 1
        try:
            outcome = self.start(agent, args)
            if inspect.isawaitable(outcome):
                outcome = await outcome
            return outcome
        finally:
            self.active -= 1

    @abstractmethod
    def to_json(self) -> dict[str, JSONValue]:
        """The serialized form (see `modbot.agents.composite_skills.skill_from_json`)."""


class AtomicSkill(Skill):
    """A native callable of an agent, called with the request's ``args`` as keywords.

    The callable may be sync (answered at once with ``inform``) or async (answered ``agree``
    first, then ``inform`` when done). ``bid(args)`` returns a Contract Net proposal or None
    to refuse; ``native`` is the method name when the skill came from `native_skill`.
    """

    def __init__(
        self,
        name: str,
        function: Callable[..., Any],
        *,
        parameters: dict[str, JSONValue] | None = None,
        inputs: dict[str, str] | None = None,
        doc: str = "",
        bid: Callable[[dict[str, JSONValue]], JSONValue] | None = None,
        exclusive: bool = False,
        native: str | None = None,
    ) -> None:
        signature = inspect.signature(function)
        params = list(signature.parameters.values())
        self._open = any(p.kind is p.VAR_KEYWORD for p in params)
        self._allowed = {
            p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        }
        self._required = {
            p.name
            for p in params
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.default is p.empty
        }
        if inputs is None:
            inputs = {p.name: _type_name(p.annotation) for p in params if p.name in self._allowed}
        spec = SkillSpec(
            name, "atomic", dict(parameters or {}), inputs, doc or _first_line(function)
        )
        super().__init__(spec, exclusive=exclusive)
        self.function = function
        self.is_async = inspect.iscoroutinefunction(function)
        self.native = native
        self._bid = bid

    def validate(self, args: dict[str, JSONValue]) -> None:
        keys = args.keys()
        missing = self._required - keys
        extra = set() if self._open else keys - self._allowed
        if missing or extra:
            problems = []
            if missing:
                problems.append(f"missing {sorted(missing)}")
            if extra:
                problems.append(f"unexpected {sorted(extra)}")
            raise SkillError(
                f"skill {self.name}: {' and '.join(problems)}; it takes {sorted(self._allowed)}"
            )

    def bid(self, agent: Agent, args: dict[str, JSONValue]) -> JSONValue:
        return {} if self._bid is None else self._bid(args)

    def start(self, agent: Agent, args: dict[str, JSONValue]) -> Any:
        return self.function(**args)

    def to_json(self) -> dict[str, JSONValue]:
        data = self.spec.to_json()
        if self.native is not None:
            data["native"] = self.native
        if self.exclusive:
            data["exclusive"] = True
        return data


def native_skill(
    name: str | None = None,
    *,
    parameters: dict[str, JSONValue] | None = None,
    doc: str = "",
    exclusive: bool = False,
    bid: str | None = None,
) -> Callable[[F], F]:
    """Mark an agent method as an atomic skill every instance offers.

    ``bid`` names another method of the agent returning the Contract Net proposal for given
    args (or None to refuse).
    """

    def mark(method: F) -> F:
        setattr(
            method,
            NATIVE_SKILL_MARK,
            {
                "name": name or method.__name__,
                "parameters": parameters or {},
                "doc": doc,
                "exclusive": exclusive,
                "bid": bid,
            },
        )
        return method

    return mark


def native_skills_of(agent: Agent) -> list[AtomicSkill]:
    """The atomic skills the class of ``agent`` marks with `native_skill`, bound to it."""
    return [bind_native(agent, attribute) for attribute in type(agent).native_skill_table()]


def bind_native(
    agent: Agent,
    attribute: str,
    *,
    name: str | None = None,
    parameters: dict[str, JSONValue] | None = None,
    doc: str | None = None,
    exclusive: bool | None = None,
) -> AtomicSkill:
    """The atomic skill of native method ``attribute`` of ``agent``, options overridable."""
    mark = type(agent).native_skill_table()[attribute]
    bidder: Callable[[dict[str, JSONValue]], JSONValue] | None = None
    if mark["bid"] is not None:
        method = getattr(agent, mark["bid"])

        def bidder(args: dict[str, JSONValue]) -> JSONValue:
            return method(**args)

    return AtomicSkill(
        name or mark["name"],
        getattr(agent, attribute),
        parameters=dict(parameters if parameters is not None else mark["parameters"]),
        doc=doc if doc is not None else mark["doc"],
        exclusive=mark["exclusive"] if exclusive is None else exclusive,
        bid=bidder,
        native=attribute,
    )


def _type_name(annotation: Any) -> str:
    if annotation is inspect.Parameter.empty:
        return "any"
    return annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "any")


def _first_line(function: Callable[..., Any]) -> str:
    doc = inspect.getdoc(function) or ""
    return doc.splitlines()[0] if doc else ""
