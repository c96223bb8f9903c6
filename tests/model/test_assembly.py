"""Every way an assembly can fail to be a robot gets an AssemblyError naming ids and ports."""

from __future__ import annotations

import copy
import json
import tomllib
from pathlib import Path

import pytest

import modbot
from modbot.model import Assembly, AssemblyError, ModuleReport
from modbot.model.examples import EXAMPLES, example_path


@pytest.fixture(scope="module")
def catalogue() -> modbot.Catalogue:
    return modbot.load_catalogue()


def cartesian_document() -> dict:
    return tomllib.loads(example_path("cartesian_3dof").read_text())


def recognise(document: dict, catalogue: modbot.Catalogue) -> modbot.Robot:
    return modbot.recognise_structure(Assembly.model_validate(document), catalogue)


def fails(document: dict, catalogue: modbot.Catalogue, *fragments: str) -> str:
    with pytest.raises(AssemblyError) as caught:
        recognise(document, catalogue)
    message = str(caught.value)
    for fragment in fragments:
        assert fragment in message, message
    return message


def test_the_examples_are_valid(catalogue) -> None:
    for name in EXAMPLES:
        assert modbot.load(example_path(name)).n == len(modbot.load_assembly(
            example_path(name)).modules)


def test_no_base(catalogue) -> None:
    document = cartesian_document()
    del document["base"]
    fails(document, catalogue, "has no base")


def test_two_bases(catalogue) -> None:
    document = cartesian_document()
    document["modules"].append({"id": "w", "type": "linear-dgpil-32-300"})
    document["connections"].append({"from": "base", "to": "w", "connector": "aux-1-base"})
    fails(document, catalogue, "two modules ('z' and 'w') are mounted on the base")
    document = cartesian_document()
    document["modules"][1]["type"] = "base-floor"
    fails(document, catalogue, "module 'x' has type 'base-floor', which is a base type",
          "exactly one base")


def test_unknown_type(catalogue) -> None:
    document = cartesian_document()
    document["modules"][2]["type"] = "linear-xyz"
    fails(document, catalogue, "module 'y' has unknown type 'linear-xyz'",
          "linear-dgpil-32-300")


def test_duplicate_id(catalogue) -> None:
    document = cartesian_document()
    document["modules"][2]["id"] = "x"
    fails(document, catalogue, "duplicate module id 'x'")


def test_module_not_connected(catalogue) -> None:
    document = cartesian_document()
    document["modules"].append({"id": "spare", "type": "linear-dgpil-32-300"})
    fails(document, catalogue, "module 'spare' is not connected")


def test_chain_that_never_reaches_the_effector(catalogue) -> None:
    document = cartesian_document()
    document["connections"].pop()
    fails(document, catalogue, "module 'y' output port is free")


def test_cycle(catalogue) -> None:
    document = cartesian_document()
    document["modules"] += [{"id": "p", "type": "linear-dgpil-32-300"},
                            {"id": "r", "type": "linear-dgpil-32-300"}]
    document["connections"] += [{"from": "p", "to": "r", "connector": "aux-2-link"},
                                {"from": "r", "to": "p", "connector": "aux-2-link"}]
    fails(document, catalogue, "cycle", "p → r → p")


def test_branch(catalogue) -> None:
    document = cartesian_document()
    document["modules"].append({"id": "w", "type": "linear-dgpil-32-300"})
    document["connections"].append({"from": "x", "to": "w", "connector": "aux-2-link"})
    fails(document, catalogue, "branch at module 'x'", "'y' and 'w'",
          "only serial chains are supported")


def test_two_active_modules_joined_with_no_auxiliary_module(catalogue) -> None:
    document = cartesian_document()
    del document["connections"][1]["connector"]
    fails(document, catalogue, "connection z.output → x.input has no auxiliary module",
          "link connector (type 2)")


@pytest.mark.parametrize(
    ("index", "connector", "expected"),
    [
        (0, "aux-2-link", "in the place of a base connector (type 1)"),
        (3, "aux-1-base", "in the place of a tool connector (type 3)"),
        (1, "aux-3-tool", "in the place of a link connector (type 2)"),
    ],
)
def test_auxiliary_module_in_the_wrong_place(catalogue, index, connector, expected) -> None:
    document = cartesian_document()
    document["connections"][index]["connector"] = connector
    fails(document, catalogue, f"uses '{connector}'", expected)


@pytest.mark.parametrize("orientation", [2, -1])
def test_orientation_index_out_of_range(catalogue, orientation: int) -> None:
    document = cartesian_document()
    document["connections"][2]["orientation"] = orientation
    fails(document, catalogue, "connection x.output → y.input",
          f"orientation {orientation} out of range", "0 to 1")


def test_incompatible_connector_sizes(tmp_path: Path) -> None:
    shipped = tomllib.loads(modbot.model.catalogue.shipped_catalogue_path().read_text())
    plate = copy.deepcopy(shipped["connectors"]["aux-2-link"])
    plate["flange_size"] = "40"
    (tmp_path / "mine.toml").write_text(_toml({"connectors": {"aux-2-link-40": plate}}))
    document = cartesian_document()
    document["connections"][1]["connector"] = "aux-2-link-40"
    catalogue = modbot.load_catalogue(tmp_path / "mine.toml")
    fails(document, catalogue, "incompatible connector sizes", "'aux-2-link-40'",
          "flange size '40'", "module 'z'", "'32'")


def test_module_mounted_backwards(catalogue) -> None:
    document = cartesian_document()
    document["connections"][1]["to"] = "x.output"
    fails(document, catalogue, "module 'x' is mounted backwards")


def test_unknown_module_and_port_in_a_connection(catalogue) -> None:
    document = cartesian_document()
    document["connections"][1]["to"] = "q"
    fails(document, catalogue, "unknown module 'q'")
    document = cartesian_document()
    document["connections"][1]["to"] = "x.side"
    fails(document, catalogue, "module 'x' has no port 'side'")


def test_assembly_file_errors_name_the_file_and_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[base]\ntype = "base-floor"\n[[modules]]\nid = "z"\n')
    with pytest.raises(AssemblyError, match=r"bad\.toml: modules\.0\.type: Field required"):
        modbot.load(path)
    path.write_text("[base\n")
    with pytest.raises(AssemblyError, match=r"bad\.toml: not valid TOML"):
        modbot.load(path)
    with pytest.raises(AssemblyError, match="cannot read assembly file"):
        modbot.load(tmp_path / "missing.toml")


def test_port_reports_round_trip_through_json(robots) -> None:
    for robot in robots.values():
        assembly = robot.assembly
        reports = [ModuleReport.model_validate(json.loads(json.dumps(r.model_dump(mode="json"))))
                   for r in assembly.port_reports()]
        assert [r.id for r in reports] == assembly.chain_ids()
        rebuilt = Assembly.from_port_reports(
            reports, base=assembly.base, effector=assembly.effector, name=assembly.name
        )
        assert [_joined(c) for c in rebuilt.ordered_connections()] == [
            _joined(c) for c in assembly.ordered_connections()
        ]
        again = modbot.recognise_structure(rebuilt, modbot.load_catalogue())
        assert again.dh == robot.dh


def test_port_reports_must_agree_on_both_ends(cartesian) -> None:
    reports = cartesian.assembly.port_reports()
    x = reports[1]
    ports = (x.ports[0].model_copy(update={"orientation": 1}), x.ports[1])
    reports[1] = x.model_copy(update={"ports": ports})
    with pytest.raises(AssemblyError, match=r"module 'z' port output and module 'x' port input "
                                            r"disagree.*orientation 0.*orientation 1"):
        Assembly.from_port_reports(reports, base="base-floor", effector="suction-flat")
    with pytest.raises(AssemblyError, match="senses module 'x', which sent no report"):
        Assembly.from_port_reports([r for r in cartesian.assembly.port_reports() if r.id != "x"],
                                   base="base-floor", effector="suction-flat")


def _joined(connection: modbot.model.Connection) -> tuple:
    return (connection.start, connection.end, connection.connector, connection.orientation)


def _toml(document: dict) -> str:
    """A minimal TOML writer for the nested tables these tests need."""
    lines: list[str] = []

    def value(item: object) -> str:
        if isinstance(item, str):
            return json.dumps(item)
        if isinstance(item, list | tuple):
            return "[" + ", ".join(value(v) for v in item) + "]"
        if isinstance(item, dict):
            return "{ " + ", ".join(f"{k} = {value(v)}" for k, v in item.items()) + " }"
        return repr(item)

    def table(prefix: str, content: dict) -> None:
        lines.append(f"[{prefix}]")
        nested = {k: v for k, v in content.items() if isinstance(v, dict)}
        for key, item in content.items():
            if key not in nested:
                lines.append(f"{key} = {value(item)}")
        for key, item in nested.items():
            table(f"{prefix}.{key}", item)

    for section, entries in document.items():
        for name, entry in entries.items():
            table(f"{section}.{name}", entry)
    return "\n".join(lines) + "\n"


def test_schema_errors_in_code_are_assembly_errors_too() -> None:
    with pytest.raises(AssemblyError, match=r"modules\.0\.id: String should match pattern"):
        Assembly.model_validate({**cartesian_document(), "modules": [{"id": "a b", "type": "t"}]})
    with pytest.raises(AssemblyError, match=r"bad module report: ports\.0\.port: Input should be "
                                            r"'input' or 'output'"):
        ModuleReport.model_validate({"id": "z", "type": "t", "ports": [{"port": "side"}]})
