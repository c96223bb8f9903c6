"""An assembly resolved against a catalogue: the serial chain with every part's type.

This is where the type-dependent checks live, each naming the module ids and ports
involved: unknown types, a part of the wrong kind (a second base among the modules, a link
connector at the base...), a missing auxiliary module between two parts, an orientation
index the connector does not have, and flange sizes that do not fit.
"""

from __future__ import annotations

from dataclasses import dataclass

from modbot.model.assembly import BASE, EFFECTOR, Assembly, Connection
from modbot.model.catalogue import (
    BaseType,
    Catalogue,
    ConnectorType,
    EffectorType,
    ModuleType,
    mounting_gravity,
)
from modbot.model.errors import AssemblyError

_KIND_LABEL = {"base": "base connector (type 1)", "link": "link connector (type 2)",
               "tool": "tool connector (type 3)"}
_SECTION_LABEL = {"modules": "an active module type", "connectors": "a connector type",
                  "bases": "a base type", "effectors": "an effector type"}


@dataclass(frozen=True)
class JointModule:
    """One active module of the chain, in chain order."""

    id: str
    type: ModuleType

    @property
    def joint(self) -> str:
        return self.type.joint


@dataclass(frozen=True)
class PlacedConnector:
    """An auxiliary module as mounted: its type and the orientation index its pin reports."""

    type: ConnectorType
    orientation: int
    connection: Connection


@dataclass(frozen=True)
class Chain:
    """base — connector — module — connector — … — module — connector — effector."""

    base: BaseType
    gravity: tuple[float, float, float]
    modules: tuple[JointModule, ...]
    connectors: tuple[PlacedConnector, ...]  # len(modules) + 1, base side first
    effector: EffectorType


def resolve_chain(assembly: Assembly, catalogue: Catalogue) -> Chain:
    assert assembly.base is not None and assembly.effector is not None
    name = f"assembly '{assembly.name}'"
    base = _lookup(catalogue, "bases", assembly.base.type, f"{name}: the base")
    effector = _lookup(catalogue, "effectors", assembly.effector.type, f"{name}: the effector")
    assert isinstance(base, BaseType) and isinstance(effector, EffectorType)
    modules = []
    instances = {module.id: module for module in assembly.modules}
    for module_id in assembly.chain_ids():
        instance = instances[module_id]
        module_type = _lookup(catalogue, "modules", instance.type, f"{name}: module '{module_id}'")
        assert isinstance(module_type, ModuleType)
        modules.append(JointModule(id=module_id, type=module_type))
    by_id = {m.id: m for m in modules}
    connectors = []
    for connection in assembly.ordered_connections():
        start, end = connection.start.part, connection.end.part
        expected = "base" if start == BASE else "tool" if end == EFFECTOR else "link"
        label = f"{name}: connection {connection.label()}"
        if connection.connector is None:
            raise AssemblyError(
                f"{label} has no auxiliary module: parts must be joined through a "
                f"{_KIND_LABEL[expected]}; name one in 'connector'"
            )
        connector = _lookup(catalogue, "connectors", connection.connector, label)
        assert isinstance(connector, ConnectorType)
        if connector.kind != expected:
            raise AssemblyError(
                f"{label} uses '{connector.name}', a {_KIND_LABEL[connector.kind]}, in the "
                f"place of a {_KIND_LABEL[expected]}"
            )
        count = len(connector.orientations_deg)
        if not 0 <= connection.orientation < count:
            raise AssemblyError(
                f"{label}: orientation {connection.orientation} out of range: connector "
                f"'{connector.name}' has fixing orientations 0 to {count - 1}"
            )
        for part in (start, end):
            module = by_id.get(part)
            if module is not None and module.type.flange_size != connector.flange_size:
                raise AssemblyError(
                    f"{label}: incompatible connector sizes: connector '{connector.name}' has "
                    f"flange size '{connector.flange_size}' but module '{part}' "
                    f"({module.type.name}) has '{module.type.flange_size}'"
                )
        connectors.append(PlacedConnector(connector, connection.orientation, connection))
    gravity = assembly.base.gravity or mounting_gravity(base.mounting)
    return Chain(
        base=base,
        gravity=(float(gravity[0]), float(gravity[1]), float(gravity[2])),
        modules=tuple(modules),
        connectors=tuple(connectors),
        effector=effector,
    )


def _lookup(catalogue: Catalogue, section: str, type_name: str, who: str) -> object:
    table = getattr(catalogue, section)
    if type_name in table:
        return table[type_name]
    found = catalogue.kind_of(type_name)
    if found is not None:
        extra = ""
        if section == "modules" and found == "bases":
            extra = "; an assembly has exactly one base, given in its [base] table"
        raise AssemblyError(
            f"{who} has type '{type_name}', which is {_SECTION_LABEL[found]}, not "
            f"{_SECTION_LABEL[section]}{extra}"
        )
    known = ", ".join(sorted(table)) or "none"
    raise AssemblyError(
        f"{who} has unknown type '{type_name}'; known {section}: {known}"
    )
