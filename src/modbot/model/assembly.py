"""What was assembled: module instances and the connections between their ports.

An assembly is what the modules sense at start-up (each port knows its neighbour, the
auxiliary module between them and, from the pin, its orientation index) or what a user
writes in a TOML file. It says nothing about geometry; `modbot.model.chain` resolves the
types against a catalogue and `modbot.model.recognition` derives the robot.

Active modules have two ports, ``input`` (towards the base) and ``output`` (towards the
effector). Connection endpoints are written ``"ID"`` or ``"ID.PORT"``; ``"base"`` and
``"effector"`` name the base and the effector. Only serial chains are modelled for now: one
module on the base, each output joined to at most one input, ending at the effector.

A chain has at most `MAX_MODULES` active modules: far beyond any arm that can be built
(every module carries the ones after it), and the bound keeps the cost of recognising and
inspecting a mistyped or generated file bounded.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidatorFunctionWrapHandler,
    field_validator,
    model_validator,
)

from modbot.errors import shown_input
from modbot.files import read_toml
from modbot.model.errors import AssemblyError

BASE = "base"
EFFECTOR = "effector"
INPUT = "input"
OUTPUT = "output"
PORTS = (INPUT, OUTPUT)

_STRICT = ConfigDict(extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False)

MAX_MODULES = 1024
# Ids and type names are typed by people; error messages quote them, so they stay short.
MAX_NAME_CHARS = 128
Name = Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS)]
# Five standard gravities: any planet, a centrifuge test, or a robot in free fall (0).
MAX_GRAVITY_M_S2 = 5 * 9.80665


class BaseInstance(BaseModel):
    """The fixed base; ``gravity`` (m/s², base frame) overrides what its mounting implies."""

    model_config = _STRICT

    type: Name
    gravity: tuple[float, float, float] | None = None

    @field_validator("gravity")
    @classmethod
    def _plausible_gravity(
        cls, gravity: tuple[float, float, float] | None
    ) -> tuple[float, float, float] | None:
        if gravity is not None and math.hypot(*gravity) > MAX_GRAVITY_M_S2:
            raise ValueError(
                f"gravity {list(gravity)} m/s² has magnitude {math.hypot(*gravity):.4g} m/s²; "
                f"expected at most {MAX_GRAVITY_M_S2:.4g} m/s² (5 g)"
            )
        return gravity


class EffectorInstance(BaseModel):
    model_config = _STRICT

    type: Name


class ModuleInstance(BaseModel):
    model_config = _STRICT

    id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_\-]+$")
    type: Name


class Endpoint(BaseModel):
    """One side of a connection: a part and one of its ports."""

    model_config = _STRICT

    part: str
    port: str

    def __str__(self) -> str:
        return self.part if self.part in (BASE, EFFECTOR) else f"{self.part}.{self.port}"


class Connection(BaseModel):
    """``from`` (towards the base) joined to ``to`` through an auxiliary module."""

    model_config = _STRICT

    source: str = Field(alias="from", min_length=1, max_length=2 * MAX_NAME_CHARS)
    target: str = Field(alias="to", min_length=1, max_length=2 * MAX_NAME_CHARS)
    connector: Name | None = None
    orientation: int = 0

    @property
    def start(self) -> Endpoint:
        return _endpoint(self.source, default_port=OUTPUT)

    @property
    def end(self) -> Endpoint:
        return _endpoint(self.target, default_port=INPUT)

    def label(self) -> str:
        return f"{self.start} → {self.end}"


def _endpoint(text: str, default_port: str) -> Endpoint:
    part, _, port = text.partition(".")
    if part in (BASE, EFFECTOR):
        return Endpoint(part=part, port=port or part)
    return Endpoint(part=part, port=port or default_port)


class PortReport(BaseModel):
    """What one port of a module senses: who is attached, through what, which way round."""

    model_config = _STRICT

    port: Literal["input", "output"]
    neighbour: str | None = None
    neighbour_port: str | None = None
    connector: str | None = None
    orientation: int | None = None


def describe_validation_error(error: ValidationError) -> str:
    """One line per problem: dotted key, what was expected and what was found."""
    problems = []
    for item in error.errors():
        key = ".".join(str(part) for part in item["loc"]) or "(top level)"
        shown = item["loc"] and item["type"] != "missing"
        found = f" (got {shown_input(item['input'])})" if shown else ""
        problems.append(f"{key}: {item['msg']}{found}")
    return "; ".join(problems)


class ModuleReport(BaseModel):
    """A module's self-description at start-up: its id, its type and what its ports sense."""

    model_config = _STRICT

    id: str
    type: str
    ports: tuple[PortReport, ...]

    @model_validator(mode="wrap")
    @classmethod
    def _bad_report(cls, data: Any, handler: ValidatorFunctionWrapHandler) -> ModuleReport:
        try:
            report: ModuleReport = handler(data)
        except ValidationError as error:
            raise AssemblyError(f"bad module report: {describe_validation_error(error)}") \
                from None
        return report


class Assembly(BaseModel):
    """A serial chain from a base through active modules to an effector, validated on build.

    Construction raises `AssemblyError` (naming ids and ports) for every structural fault
    that needs no catalogue: a missing base or effector, duplicate ids, unknown parts or
    ports, branches, cycles and modules left unconnected. Type-dependent checks (unknown
    types, connectors in the wrong place, orientation indices, flange sizes) happen when the
    assembly is resolved against a catalogue.
    """

    model_config = _STRICT

    name: Name = "robot"
    description: str = Field(default="", max_length=10_000)
    types: tuple[str, ...] = Field(default=(), max_length=64, description="extra type files")
    base: BaseInstance | None = None
    effector: EffectorInstance | None = None
    modules: tuple[ModuleInstance, ...] = ()
    connections: tuple[Connection, ...] = ()

    @model_validator(mode="wrap")
    @classmethod
    def _validated(cls, data: Any, handler: ValidatorFunctionWrapHandler) -> Assembly:
        """Schema errors become AssemblyErrors too; then the chain's structure is checked."""
        try:
            assembly: Assembly = handler(data)
        except ValidationError as error:
            raise AssemblyError(describe_validation_error(error)) from None
        _check_structure(assembly)
        return assembly

    def module(self, module_id: str) -> ModuleInstance:
        for module in self.modules:
            if module.id == module_id:
                return module
        raise AssemblyError(f"assembly '{self.name}' has no module '{module_id}'")

    def ordered_connections(self) -> list[Connection]:
        """The connections from the base to the effector, in chain order."""
        outgoing = {c.start.part: c for c in self.connections}
        ordered = []
        part = BASE
        while part != EFFECTOR:
            connection = outgoing[part]
            ordered.append(connection)
            part = connection.end.part
        return ordered

    def chain_ids(self) -> list[str]:
        """Module ids from the base to the effector."""
        return [c.end.part for c in self.ordered_connections()[:-1]]

    def port_reports(self) -> list[ModuleReport]:
        """What each module would sense on its ports, in chain order."""
        reports = []
        for module_id in self.chain_ids():
            ports = []
            for connection in self.connections:
                for mine, theirs in ((connection.end, connection.start),
                                     (connection.start, connection.end)):
                    if mine.part == module_id:
                        ports.append(
                            PortReport(
                                port=INPUT if mine.port == INPUT else OUTPUT,
                                neighbour=theirs.part,
                                neighbour_port=theirs.port,
                                connector=connection.connector,
                                orientation=connection.orientation,
                            )
                        )
            ports.sort(key=lambda p: PORTS.index(p.port))
            reports.append(
                ModuleReport(id=module_id, type=self.module(module_id).type, ports=tuple(ports))
            )
        return reports

    @classmethod
    def from_port_reports(
        cls,
        reports: Sequence[ModuleReport],
        *,
        base: BaseInstance | str,
        effector: EffectorInstance | str,
        name: str = "robot",
    ) -> Assembly:
        """Rebuild an assembly from what the modules sensed; both ends of a joint must agree."""
        by_id: dict[str, ModuleReport] = {}
        for report in reports:
            if report.id in by_id:
                raise AssemblyError(f"two modules report the same id '{report.id}'")
            by_id[report.id] = report
        connections: list[Connection] = []
        seen: set[tuple[str, str]] = set()
        for report in reports:
            for port in report.ports:
                if port.neighbour is None or (report.id, port.port) in seen:
                    continue
                seen.add((report.id, port.port))
                neighbour_port = port.neighbour_port or _default_port(port.neighbour, port.port)
                if port.neighbour not in (BASE, EFFECTOR):
                    _check_agreement(report, port, by_id, neighbour_port)
                    seen.add((port.neighbour, neighbour_port))
                here = f"{report.id}.{port.port}"
                there = _endpoint_text(port.neighbour, neighbour_port)
                towards_base = port.port == INPUT or port.neighbour == BASE
                source, target = (there, here) if towards_base else (here, there)
                connections.append(
                    Connection.model_validate(
                        {
                            "from": source,
                            "to": target,
                            "connector": port.connector,
                            "orientation": port.orientation or 0,
                        }
                    )
                )
        return cls(
            name=name,
            base=base if isinstance(base, BaseInstance) else BaseInstance(type=base),
            effector=(
                effector if isinstance(effector, EffectorInstance)
                else EffectorInstance(type=effector)
            ),
            modules=tuple(ModuleInstance(id=r.id, type=r.type) for r in reports),
            connections=tuple(connections),
        )


def _default_port(neighbour: str, my_port: str) -> str:
    if neighbour in (BASE, EFFECTOR):
        return neighbour
    return OUTPUT if my_port == INPUT else INPUT


def _endpoint_text(part: str, port: str) -> str:
    return part if part in (BASE, EFFECTOR) else f"{part}.{port}"


def _check_agreement(
    report: ModuleReport,
    port: PortReport,
    by_id: dict[str, ModuleReport],
    neighbour_port: str,
) -> None:
    here = f"module '{report.id}' port {port.port}"
    assert port.neighbour is not None
    other = by_id.get(port.neighbour)
    if other is None:
        raise AssemblyError(
            f"{here} senses module '{port.neighbour}', which sent no report"
        )
    match = [p for p in other.ports if p.port == neighbour_port]
    if not match:
        raise AssemblyError(
            f"{here} senses module '{other.id}' port {neighbour_port}, "
            f"but '{other.id}' reports nothing on that port"
        )
    theirs = match[0]
    mine = (report.id, port.port, port.connector, port.orientation or 0)
    their_port = theirs.neighbour_port or _default_port(theirs.neighbour or "", theirs.port)
    seen_back = (theirs.neighbour, their_port, theirs.connector, theirs.orientation or 0)
    if mine != seen_back:
        raise AssemblyError(
            f"{here} and module '{other.id}' port {neighbour_port} disagree: "
            f"{report.id} senses ({other.id}.{neighbour_port}, connector {port.connector}, "
            f"orientation {port.orientation}), {other.id} senses "
            f"({theirs.neighbour}.{theirs.neighbour_port}, connector {theirs.connector}, "
            f"orientation {theirs.orientation})"
        )


def _check_structure(assembly: Assembly) -> None:
    name = f"assembly '{assembly.name}'"
    if assembly.base is None:
        raise AssemblyError(f"{name} has no base: add a [base] table naming a base type")
    if assembly.effector is None:
        raise AssemblyError(
            f"{name} has no effector: add an [effector] table naming an effector type"
        )
    if not assembly.modules:
        raise AssemblyError(f"{name} has no active modules: add [[modules]] entries")
    if len(assembly.modules) > MAX_MODULES:
        raise AssemblyError(
            f"{name} has {len(assembly.modules)} active modules; a chain has at most "
            f"{MAX_MODULES}"
        )
    if len(assembly.connections) > MAX_MODULES + 1:
        raise AssemblyError(
            f"{name} has {len(assembly.connections)} connections; a chain of at most "
            f"{MAX_MODULES} modules has at most {MAX_MODULES + 1}"
        )
    ids: set[str] = set()
    for module in assembly.modules:
        if module.id in (BASE, EFFECTOR):
            raise AssemblyError(
                f"{name}: module id '{module.id}' is reserved for the {module.id}; "
                "give the module another id"
            )
        if module.id in ids:
            raise AssemblyError(f"{name}: duplicate module id '{module.id}'")
        ids.add(module.id)
    for connection in assembly.connections:
        _check_endpoints(name, connection, ids)
    _check_single_use(name, assembly.connections)
    _check_cycles(name, assembly.connections)
    _check_reaches_effector(name, assembly.connections, ids)


def _check_endpoints(name: str, connection: Connection, ids: set[str]) -> None:
    label = f"{name}: connection {connection.source} → {connection.target}"
    for endpoint, side in ((connection.start, "from"), (connection.end, "to")):
        if endpoint.part in (BASE, EFFECTOR):
            if endpoint.port != endpoint.part:
                raise AssemblyError(
                    f"{label}: the {endpoint.part} has no port '{endpoint.port}'; "
                    f"write just '{endpoint.part}'"
                )
            continue
        if endpoint.part not in ids:
            raise AssemblyError(
                f"{label}: unknown module '{endpoint.part}' in '{side}'; "
                f"known modules: {', '.join(sorted(ids))}"
            )
        if endpoint.port not in PORTS:
            raise AssemblyError(
                f"{label}: module '{endpoint.part}' has no port '{endpoint.port}'; "
                "ports are 'input' and 'output'"
            )
    start, end = connection.start, connection.end
    if start.part == EFFECTOR or end.part == BASE:
        raise AssemblyError(
            f"{label}: connections run from the base towards the effector; "
            "write the base as 'from' and the effector as 'to'"
        )
    if start.part == end.part:
        raise AssemblyError(f"{label}: a module cannot be connected to itself")
    if start.part != BASE and start.port != OUTPUT:
        raise AssemblyError(
            f"{label}: module '{start.part}' is mounted backwards: its {start.port} port "
            "faces the effector; a module's input port faces the base, its output the effector"
        )
    if end.part != EFFECTOR and end.port != INPUT:
        raise AssemblyError(
            f"{label}: module '{end.part}' is mounted backwards: its {end.port} port faces "
            "the base; a module's input port faces the base, its output the effector"
        )


def _check_single_use(name: str, connections: Iterable[Connection]) -> None:
    """A port takes one connection: a second one is a branch (or a second base/effector)."""
    outgoing: dict[str, Connection] = {}
    incoming: dict[str, Connection] = {}
    for connection in connections:
        start, end = connection.start.part, connection.end.part
        if start in outgoing:
            other = outgoing[start].end.part
            if start == BASE:
                raise AssemblyError(
                    f"{name}: two modules ('{other}' and '{end}') are mounted on the base; "
                    "a serial chain has exactly one base with one module on it"
                )
            raise AssemblyError(
                f"{name}: branch at module '{start}': its output port feeds both "
                f"'{other}' and '{end}'; only serial chains are supported for now"
            )
        if end in incoming:
            other = incoming[end].start.part
            if end == EFFECTOR:
                raise AssemblyError(
                    f"{name}: the effector is connected to both '{other}' and '{start}'; "
                    "a serial chain ends in exactly one effector"
                )
            raise AssemblyError(
                f"{name}: module '{end}' input port is joined to both '{other}' and "
                f"'{start}'; only serial chains are supported for now"
            )
        outgoing[start] = connection
        incoming[end] = connection


def _check_cycles(name: str, connections: Sequence[Connection]) -> None:
    """Every part has at most one successor (`_check_single_use`), so each walk either ends
    or closes a loop; a part already walked from an earlier start is not walked again,
    which keeps the check linear in the number of connections."""
    following = {c.start.part: c.end.part for c in connections}
    walked: set[str] = set()
    for first in following:
        path: list[str] = []
        on_path: set[str] = set()
        part: str | None = first
        while part is not None and part != EFFECTOR and part not in walked:
            walked.add(part)
            path.append(part)
            on_path.add(part)
            part = following.get(part)
        if part is not None and part in on_path:
            loop = " → ".join([*path[path.index(part):], part])
            raise AssemblyError(f"{name}: the modules form a cycle ({loop}); a chain has ends")


def _check_reaches_effector(name: str, connections: Sequence[Connection], ids: set[str]) -> None:
    following = {c.start.part: c.end.part for c in connections}
    if BASE not in following:
        raise AssemblyError(f"{name}: nothing is connected to the base")
    reached = []
    part = following[BASE]
    while part != EFFECTOR:
        reached.append(part)
        if part not in following:
            raise AssemblyError(
                f"{name}: module '{part}' output port is free, so the chain from the base "
                "never reaches the effector; join it to the next module or, through a tool "
                "connector, to the effector"
            )
        part = following[part]
    loose = sorted(ids - set(reached))
    if loose:
        raise AssemblyError(
            f"{name}: module '{loose[0]}' is not connected to the chain from the base "
            f"(chain: base → {' → '.join(reached)} → effector)"
        )


def load_assembly(path: str | Path) -> Assembly:
    """Read and validate an assembly TOML file; relative ``types`` paths are file-relative."""
    file = Path(path)
    document = read_toml(file, what="assembly file", error=AssemblyError)
    document.setdefault("name", file.stem)
    types = document.get("types", [])
    if isinstance(types, list):
        document["types"] = [_type_file(file, t) if isinstance(t, str) else t for t in types]
    try:
        return Assembly.model_validate(document)
    except AssemblyError as error:
        raise AssemblyError(f"{file}: {error}") from None


def _type_file(assembly_file: Path, entry: str) -> str:
    """A ``types = [...]`` entry as an absolute path, relative to the assembly file."""
    if not entry or "\x00" in entry:
        raise AssemblyError(
            f"{assembly_file}: types: {shown_input(entry)} is not a file path; expected the "
            "path of a type file, relative to the assembly file"
        )
    return str((assembly_file.parent / entry).resolve())
