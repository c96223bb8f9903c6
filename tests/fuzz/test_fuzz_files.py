"""Fuzz the files a user writes: assemblies, catalogues (type files) and key-point tables.

Each case mutates a shipped example (a value replaced by NaN, ±inf, a huge or negative
number, a reversed pair, a wrong type; a key dropped or added; the bytes flipped, cut,
re-encoded as UTF-16 or nested thousands deep; ``types = [...]`` pointing at /dev/zero, a
FIFO or a directory) and loads it the way `modbot inspect` and `modbot simulate` do. Every
case must end, within its time box, either accepted or with a `ModbotError` whose message
is one line naming the file. An accepted case must pass the physical-plausibility oracle
(`tests.fuzz.support`), which shares no code with the validators.

Size: ``MODBOT_FUZZ_EXAMPLES`` cases per target (default 100: ~10 s of CPU in all, 40-50 s
of wall time on the loaded 2-core machine). The run is derandomised, so CI sees the same
cases every time.
"""

from __future__ import annotations

import copy
import math
import os
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import modbot
from modbot.errors import ModbotError
from modbot.model.catalogue import shipped_catalogue_path
from modbot.model.examples import EXAMPLES, example_path, examples_directory
from modbot.motion import PointsOutsideWorkspaceError, validate_key_points
from modbot.motion.keypoints import parse_key_points_csv
from modbot.motion.planning import knots_from

from .support import EXAMPLES as CASES
from .support import (
    TALLIES,
    CaseTimeout,
    assembly_problems,
    catalogue_problems,
    key_point_problems,
    robot_problems,
    tally,
    time_box,
    to_toml,
)

FUZZ = settings(
    max_examples=CASES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                           HealthCheck.data_too_large],
)

INTERESTING_NUMBERS = [
    math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e300, -1e300, 1e-300, 10**400, -(10**30),
    1e12, 1e-12, 2**63, 1.0, 0.5,
]
INTERESTING_VALUES: list[Any] = [
    "", "x" * 200_000, "é", "\x00", True, [], {}, [[[]]], [1, 2], [math.nan] * 3,
    {"mass": 1.0},
]


# -- mutations ----------------------------------------------------------------------------

def _leaves(value: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Paths to every value of a document (tables, arrays and scalars alike)."""
    found = [path] if path else []
    if isinstance(value, dict):
        for key, item in value.items():
            found += _leaves(item, (*path, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            found += _leaves(item, (*path, index))
    return found


def _get(document: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        document = document[part]
    return document


def _set(document: Any, path: tuple[Any, ...], value: Any) -> None:
    _get(document, path[:-1])[path[-1]] = value


def _delete(document: Any, path: tuple[Any, ...]) -> None:
    del _get(document, path[:-1])[path[-1]]


def _replacement(draw: st.DrawFn, old: Any) -> Any:
    kind = draw(st.sampled_from(["number", "value", "scale", "reverse", "negate", "perturb"]))
    number = isinstance(old, int | float) and not isinstance(old, bool)
    if kind == "scale" and number:
        return old * draw(st.sampled_from([1e3, 1e-3, 1e6, 1e12, -1.0, 0.0, 1e300]))
    if kind == "perturb" and number:  # a plausible edit, so that accepted files get checked
        return old * draw(st.floats(0.5, 2.0))
    if kind == "reverse" and isinstance(old, list) and len(old) >= 2:
        return list(reversed(old))
    if kind == "negate" and isinstance(old, list) and old and all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in old
    ):
        return [-v for v in old]
    if kind == "value":  # a copy: a later mutation must not change the shared sample
        return copy.deepcopy(draw(st.sampled_from(INTERESTING_VALUES)))
    return draw(st.sampled_from(INTERESTING_NUMBERS))


@st.composite
def mutated_document(draw: st.DrawFn, document: dict[str, Any]) -> dict[str, Any]:
    """One to three structural mutations of a parsed TOML document."""
    mutated = tomllib.loads(to_toml(document))  # a deep copy
    for _ in range(draw(st.integers(1, 3))):
        paths = _leaves(mutated)
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
        if action == "delete":
            _delete(mutated, path)
        elif action == "add" and isinstance(_get(mutated, path), dict):
            _get(mutated, path)[draw(st.sampled_from(["extra", "mass", "range", "joint"]))] = \
                copy.deepcopy(draw(st.sampled_from(INTERESTING_NUMBERS + INTERESTING_VALUES)))
        else:
            _set(mutated, path, _replacement(draw, _get(mutated, path)))
    return mutated


@st.composite
def mutated_bytes(draw: st.DrawFn, text: str) -> bytes:
    """The file's bytes damaged the way a careless user or a bad copy damages them."""
    data = text.encode("utf-8")
    kind = draw(st.sampled_from(["flip", "cut", "utf16", "binary", "nest", "bom", "splice",
                                 "huge_line"]))
    if kind == "flip":
        where = draw(st.integers(0, len(data) - 1))
        return data[:where] + bytes([draw(st.integers(0, 255))]) + data[where + 1:]
    if kind == "cut":
        return data[: draw(st.integers(0, len(data)))]
    if kind == "utf16":
        return text.encode(draw(st.sampled_from(["utf-16", "utf-16-le", "utf-32"])))
    if kind == "binary":
        return bytes(draw(st.binary(min_size=1, max_size=512)))
    if kind == "nest":
        depth = draw(st.sampled_from([100, 1_000, 10_000, 100_000]))
        opener, closer = draw(st.sampled_from([("[", "]"), ("{a = ", "}")]))
        return data + f"\ndeep = {opener * depth}1{closer * depth}\n".encode()
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    if kind == "splice":
        lines = data.splitlines(keepends=True)
        i = draw(st.integers(0, len(lines) - 1))
        j = draw(st.integers(0, len(lines) - 1))
        return b"".join(lines[:i] + lines[j:j + 3] + lines[i:])
    return data + b"\nhuge = \"" + b"9" * draw(st.sampled_from([10**4, 10**6])) + b"\"\n"


# -- running a case -----------------------------------------------------------------------

def _one_line_error(error: ModbotError, files: list[Path]) -> None:
    message = str(error)
    assert "\n" not in message, f"a multi-line error: {message!r}"
    assert message.strip(), "an empty error message"
    assert len(message) < 4000, f"an error of {len(message)} characters"
    assert any(str(file) in message for file in files), \
        f"the error names none of the files {files}: {message}"


def _run(target: str, file: Path, load: Any, also: list[Path] | None = None) -> Any | None:
    """Load within the time box: the result, or None after a one-line `ModbotError`."""
    outcomes = _TALLIES[target]
    try:
        with time_box():
            result = load()
    except CaseTimeout:
        outcomes.add("hang")
        pytest.fail(f"{target}: loading {file} did not finish in time: a hang")
    except ModbotError as error:
        _one_line_error(error, [file, *(also or [])])
        outcomes.add("rejected: " + type(error).__name__)
        return None
    outcomes.add("accepted")
    return result


_TALLIES = {name: tally(name) for name in ("assembly", "catalogue", "key points")}


@pytest.fixture(scope="module")
def documents() -> dict[str, dict[str, Any]]:
    found = {name: tomllib.loads(example_path(name).read_text()) for name in EXAMPLES}
    found["catalogue"] = tomllib.loads(shipped_catalogue_path().read_text())
    return found


@pytest.fixture(scope="module")
def special_files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Paths that are not regular UTF-8 files, for ``types = [...]`` and direct loads."""
    folder = tmp_path_factory.mktemp("special")
    fifo = folder / "fifo.toml"
    os.mkfifo(fifo)
    binary = folder / "binary.toml"
    binary.write_bytes(bytes(range(256)) * 8)
    utf16 = folder / "utf16.toml"
    utf16.write_text('[bases.b]\nmounting = "floor"\ndimensions = [1, 1, 1]\n',
                     encoding="utf-16")
    return {"fifo": fifo, "dev_zero": Path("/dev/zero"), "directory": folder,
            "binary": binary, "utf16": utf16, "missing": folder / "missing.toml"}


@pytest.mark.timeout(600)
@FUZZ
@given(data=st.data())
def test_mutated_assemblies(
    data: st.DataObject, documents: dict[str, dict[str, Any]], special_files: dict[str, Path],
    tmp_path: Path,
) -> None:
    name = data.draw(st.sampled_from(EXAMPLES))
    file = tmp_path / f"fuzz_{name}.toml"
    how = data.draw(st.sampled_from(["document", "document", "bytes", "types"]))
    document: dict[str, Any] | None = None
    also: list[Path] = []
    if how == "document":
        document = data.draw(mutated_document(documents[name]))
        file.write_text(to_toml(document), encoding="utf-8")
    elif how == "bytes":
        file.write_bytes(data.draw(mutated_bytes(example_path(name).read_text())))
    else:
        document = dict(documents[name])
        special = data.draw(st.sampled_from(sorted(special_files)))
        document["types"] = [str(special_files[special])]
        also.append(special_files[special])  # the error names the type file it could not read
        file.write_text(to_toml(document), encoding="utf-8")
    robot = _run("assembly", file, lambda: modbot.load(file), also)
    if robot is None:
        return
    raw = document if document is not None else tomllib.loads(file.read_text("utf-8-sig"))
    problems = assembly_problems(raw) + robot_problems(robot)
    assert not problems, f"accepted a physically impossible assembly {file}: {problems}"


@pytest.mark.timeout(600)
@FUZZ
@given(data=st.data())
def test_mutated_catalogues(
    data: st.DataObject, documents: dict[str, dict[str, Any]], tmp_path: Path
) -> None:
    file = tmp_path / "fuzz_catalogue.toml"
    document: dict[str, Any] | None = None
    if data.draw(st.integers(0, 3)) > 0:
        document = data.draw(mutated_document(documents["catalogue"]))
        file.write_text(to_toml(document), encoding="utf-8")
    else:
        file.write_bytes(data.draw(mutated_bytes(shipped_catalogue_path().read_text())))
    name = data.draw(st.sampled_from(EXAMPLES))

    def load() -> Any:
        catalogue = modbot.load_catalogue(file, include_shipped=False)
        return catalogue, modbot.load(example_path(name), catalogue)

    def recognised() -> Any:
        try:
            return load()
        except ModbotError as error:
            # Recognition errors name the assembly, not the type file: say which it was.
            if str(file) in str(error):
                raise
            raise ModbotError(f"{file} (with {name}): {error}") from None

    loaded = _run("catalogue", file, recognised)
    if loaded is None:
        return
    raw = document if document is not None else tomllib.loads(file.read_text("utf-8-sig"))
    problems = catalogue_problems(raw) + robot_problems(loaded[1])
    assert not problems, f"accepted a physically impossible catalogue {file}: {problems}"


@pytest.fixture(scope="module")
def cartesian() -> modbot.Robot:
    return modbot.load(example_path("cartesian_3dof"))


@pytest.mark.timeout(600)
@FUZZ
@given(data=st.data())
def test_mutated_key_point_tables(
    data: st.DataObject, tmp_path: Path, cartesian: modbot.Robot
) -> None:
    """Read, time-checked and checked against the workspace, as `modbot simulate` does."""
    source = examples_directory() / data.draw(
        st.sampled_from(["case_study_points.csv", "case_study_variant.csv"])
    )
    text = source.read_text()
    kind = data.draw(st.sampled_from(["cell", "cell", "times", "bytes", "rows", "columns"]))
    lines = text.splitlines()
    rows = [i for i, line in enumerate(lines) if line and not line.startswith("#")]
    if kind == "cell":
        i = data.draw(st.sampled_from(rows))
        cells = lines[i].split(",")
        j = data.draw(st.integers(0, len(cells) - 1))
        cells[j] = data.draw(st.sampled_from(
            ["nan", "inf", "-inf", "1e308", "1e999", "", "abc", "0x10", "1_0", "9" * 200,
             "9" * 200_000, '"', "1,2", "\x00", "١٢"]
        ))
        lines[i] = ",".join(cells)
        file_text = "\n".join(lines) + "\n"
    elif kind == "times":
        factor = data.draw(st.sampled_from([1e3, 1e6, 1e12, -1.0, 0.0, 1e-9]))
        file_text = _scaled_times(lines, rows, factor)
    elif kind == "rows":
        count = data.draw(st.sampled_from([0, 1, 2, 10_000]))
        file_text = "\n".join(lines[:rows[0] + 1] + [lines[rows[1]]] * count) + "\n"
    elif kind == "columns":
        header = data.draw(st.sampled_from(["x,y,z", "x,y,z,t,t", "t,z,y,x", "a,b,c,d", ""]))
        file_text = "\n".join([header, *lines[rows[0] + 1:]]) + "\n"
    else:
        file_text = ""
    file = tmp_path / "points.csv"
    if kind == "bytes":
        file.write_bytes(data.draw(mutated_bytes(text)))
    else:
        file.write_text(file_text, encoding="utf-8")

    def load() -> Any:
        from modbot.files import CSV_LIMIT_BYTES, read_text
        from modbot.motion.errors import TrajectoryError

        table = parse_key_points_csv(
            read_text(file, what="key-point table", limit=CSV_LIMIT_BYTES,
                      error=TrajectoryError),
            str(file),
        )
        try:
            knots = knots_from(table.times, None, len(table.times))
            rejected = validate_key_points(cartesian, table.points)
            if rejected:
                raise PointsOutsideWorkspaceError(tuple(rejected))
            return table, knots
        except ModbotError as error:
            raise ModbotError(f"{file}: {error}") from None

    loaded = _run("key points", file, load)
    if loaded is None:
        return
    table, knots = loaded
    problems = key_point_problems(table.points, np.asarray(knots))
    assert not problems, f"accepted an impossible key-point table {file}: {problems}"


def _scaled_times(lines: list[str], rows: list[int], factor: float) -> str:
    header = [c.strip() for c in lines[rows[0]].split(",")]
    column = header.index("t")
    out = list(lines)
    for i in rows[1:]:
        cells = lines[i].split(",")
        cells[column] = repr(float(cells[column]) * factor)
        out[i] = ",".join(cells)
    return "\n".join(out) + "\n"


def test_print_fuzz_figures(capsys: pytest.CaptureFixture[str]) -> None:
    """Show the outcome counts of the targets above (run last in this file; `-s` shows)."""
    with capsys.disabled():
        for found in TALLIES:
            if found.outcomes:
                print(f"\nfuzz {found.summary()}")
    for found in TALLIES:
        assert "hang" not in found.outcomes
