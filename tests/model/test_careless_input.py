"""Careless input files (issue 12): every one is a one-line error naming the file and what
was expected, never a traceback, a hang or a physically impossible robot."""

from __future__ import annotations

import math
import os
import re
import time
from pathlib import Path

import pytest

import modbot
from modbot.errors import ModbotError
from modbot.files import read_text
from modbot.model import AssemblyError, CatalogueError
from modbot.model.assembly import MAX_MODULES, Assembly
from modbot.model.catalogue import shipped_catalogue_path
from modbot.model.examples import chain_assembly, example_path

SHIPPED = shipped_catalogue_path().read_text()
CARTESIAN = example_path("cartesian_3dof").read_text()


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _one_line(error: pytest.ExceptionInfo[ModbotError], *fragments: str) -> str:
    message = str(error.value)
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message, f"{fragment!r} not in {message!r}"
    return message


# -- reading files ------------------------------------------------------------------------

def test_a_fifo_is_refused_at_once(tmp_path: Path) -> None:
    fifo = tmp_path / "types.toml"
    os.mkfifo(fifo)
    start = time.monotonic()
    with pytest.raises(CatalogueError) as error:
        modbot.load(_write(tmp_path, "robot.toml", f'types = ["{fifo}"]\n' + CARTESIAN))
    assert time.monotonic() - start < 5.0  # it used to block forever
    _one_line(error, str(fifo), "a FIFO (named pipe), expected a regular file")


def test_dev_zero_is_not_read(tmp_path: Path) -> None:
    robot = _write(tmp_path, "robot.toml", 'types = ["/dev/zero"]\n' + CARTESIAN)
    with pytest.raises(CatalogueError) as error:
        modbot.load(robot)
    _one_line(error, "/dev/zero", "a character device, expected a regular file")


def test_a_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(AssemblyError) as error:
        modbot.load(tmp_path)
    _one_line(error, str(tmp_path), "directory")


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-le", "utf-32"])
def test_utf16_and_binary_files_name_the_encoding(tmp_path: Path, encoding: str) -> None:
    path = tmp_path / "robot.toml"
    path.write_bytes(CARTESIAN.encode(encoding))
    with pytest.raises(AssemblyError) as error:
        modbot.load(path)
    _one_line(error, str(path), "UTF")


def test_binary_type_file(tmp_path: Path) -> None:
    path = tmp_path / "types.toml"
    path.write_bytes(bytes(range(256)))
    with pytest.raises(CatalogueError) as error:
        modbot.load_catalogue(path)
    _one_line(error, str(path), "type file", "expected")


def test_a_utf8_bom_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "robot.toml"
    path.write_bytes(b"\xef\xbb\xbf" + CARTESIAN.encode())
    assert modbot.load(path).geometry == "cartesian"


def test_size_limit(tmp_path: Path) -> None:
    path = _write(tmp_path, "big.csv", "x,y,z,t\n" + "0,0,0,0\n" * 100)
    assert read_text(path, what="table", limit=10_000)
    with pytest.raises(ModbotError) as error:
        read_text(path, what="key-point table", limit=100)
    _one_line(error, str(path), "more than the limit of 100 bytes")


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_deeply_nested_toml(tmp_path: Path, depth: int) -> None:
    path = _write(tmp_path, "robot.toml", CARTESIAN + f"deep = {'[' * depth}{']' * depth}\n")
    with pytest.raises(AssemblyError) as error:
        modbot.load(path)
    _one_line(error, str(path))


def test_a_huge_value_is_shown_cut(tmp_path: Path) -> None:
    path = _write(tmp_path, "robot.toml", CARTESIAN.replace('"cartesian_3dof"', '"' + "n" * 10**6
                                                            + '"').replace("name =", "nom ="))
    with pytest.raises(AssemblyError) as error:
        modbot.load(path)
    assert len(_one_line(error, str(path), "nom")) < 500


# -- physical validation --------------------------------------------------------------------

def _catalogue_with(tmp_path: Path, old: str, new: str) -> Path:
    assert old in SHIPPED, old
    return _write(tmp_path, "catalogue.toml", SHIPPED.replace(old, new, 1))


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("range = [0.0, 0.300]", "range = [0, inf]", r"modules\.linear-dgpil-32-300\.range\.1: "
         r"Input should be a finite number"),
        ("range = [0.0, 0.300]", "range = [0.3, 0.0]",
         r"range \[0\.3, 0\.0\] must have low < high"),
        ("range = [0.0, 0.300]", "range = [0.0, 300.0]", r"expected limits within ±10\.0 m "
         r"\(is the stroke written in mm\?\)"),
        ("range = [-2.356194490192345, 2.356194490192345]", "range = [-135, 135]",
         r"rotary module: expected limits within ±2π"),
        ("velocity_limit = 1.0 ", "velocity_limit = inf ", r"velocity_limit: Input should be a "
         r"finite number"),
        ("velocity_limit = 1.0 ", "velocity_limit = 50.0 ", r"expected at most 10\.0 m/s"),
        ("mass = 2.9", "mass = 1e300", r"fixed_part\.mass: Input should be less than or equal "
         r"to 1000"),
        ("mass = 2.9", "mass = -2.9", r"fixed_part\.mass: Input should be greater than 0"),
        ("inertia = [0.066893,", "inertia = [nan,", r"fixed_part\.inertia\.0: Input should be a "
         r"finite number"),
        ("inertia = [0.066893, 0.066399,", "inertia = [-0.066893, 0.066399,",
         r"not positive definite"),
        ("cushioning_length = 0.020 ", "cushioning_length = 1.0 ",
         r"cushioning_length = 1\.0 m at each end of travel does not fit the stroke of 0\.3 m"),
        ("cushioning_length = 0.020 ", "cushioning_length = 0.15 ", r"less than half the stroke"),
        ("pressure_range_pa = [0.0, 1.0e6]", "pressure_range_pa = [1.0e6, 0.0]",
         r"pressure_range_pa = \[1000000\.0, 0\.0\] must be ordered low < high"),
        ("supply_pressure_range_pa = [4.0e5, 8.0e5]", "supply_pressure_range_pa = [8.0e5, 4.0e5]",
         r"supply_pressure_range_pa = \[800000\.0, 400000\.0\] must be ordered"),
        ('output_frame = { xyz = [0.0, 0.0, 0.0], rpy_deg = [90.0, 0.0, 90.0] }',
         'output_frame = { xyz = [0.0, nan, 0.0], rpy_deg = [90.0, 0.0, 90.0] }',
         r"output_frame\.xyz\.1: Input should be a finite number"),
        ("static = 40.0", "static = inf", r"friction\.static: Input should be a finite number"),
        ("supply_pressure_pa = 6.0e5", "supply_pressure_pa = 6.0e12", r"supply_pressure_pa"),
    ],
)
def test_impossible_catalogue_values(tmp_path: Path, old: str, new: str, expected: str) -> None:
    path = _catalogue_with(tmp_path, old, new)
    with pytest.raises(CatalogueError) as error:
        modbot.load_catalogue(path, include_shipped=False)
    message = _one_line(error, str(path))
    assert re.search(expected, message), message


@pytest.mark.parametrize(
    ("gravity", "expected"),
    [("[0, 0, nan]", r"base\.gravity\.2: Input should be a finite number"),
     ("[0, 0, -1e3]", r"magnitude 1000 m/s²; expected at most 49\.03 m/s² \(5 g\)"),
     ("[inf, 0, 0]", r"finite number")],
)
def test_impossible_gravity(tmp_path: Path, gravity: str, expected: str) -> None:
    text = CARTESIAN.replace('type = "base-floor"', f'type = "base-floor"\ngravity = {gravity}')
    path = _write(tmp_path, "robot.toml", text)
    with pytest.raises(AssemblyError) as error:
        modbot.load(path)
    assert re.search(expected, _one_line(error, str(path)))


def test_plausible_gravity_is_kept(tmp_path: Path) -> None:
    text = CARTESIAN.replace('type = "base-floor"', 'type = "base-floor"\ngravity = [0, 0, -1.62]')
    assert modbot.load(_write(tmp_path, "moon.toml", text)).gravity_vector[2] == -1.62


def test_the_maximum_chain_length_is_a_clear_error() -> None:
    with pytest.raises(AssemblyError, match=rf"has {MAX_MODULES + 1} active modules; a chain "
                                            rf"has at most {MAX_MODULES}"):
        Assembly.model_validate(chain_assembly(MAX_MODULES + 1))


def test_the_shipped_catalogue_and_examples_pass_every_check() -> None:
    catalogue = modbot.load_catalogue()
    for module in catalogue.modules.values():
        low, high = module.range
        assert 2 * module.actuator.cushioning_length < high - low
    assert math.isfinite(modbot.load(example_path("arm_6dof")).mass_matrix([0.0] * 6).sum())
