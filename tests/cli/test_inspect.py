"""`modbot inspect FILE [--json]`: chain, DH table, geometry, limits and workspace."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from modbot.cli import main
from modbot.model.examples import EXAMPLES, example_path


def test_inspect_prints_the_case_study(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["inspect", str(example_path("cartesian_3dof"))]) == 0
    out = capsys.readouterr().out
    assert "cartesian (PPP)" in out
    assert "module     z: linear-dgpil-32-300 (joint P)" in out
    assert "base transform: identity" in out and "tool transform: identity" in out
    assert "x ∈ [0.0000, 0.3000], y ∈ [0.0000, 0.3000], z ∈ [0.0000, 0.3000]" in out


@pytest.mark.parametrize("name", EXAMPLES)
def test_inspect_json_is_one_object(capsys: pytest.CaptureFixture[str], name: str) -> None:
    assert main(["inspect", str(example_path(name)), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["name"] == name
    assert len(summary["dh"]) == len(summary["joints"]) == len(summary["joint_types"])
    for row in summary["dh"]:
        assert row["theta_deg"] == pytest.approx(math.degrees(row["theta"]))


def test_inspect_with_a_user_type_file(tmp_path: Path, capsys) -> None:
    types = tmp_path / "bases.toml"
    types.write_text('[bases.bench]\nmounting = "wall"\ndimensions = [1, 1, 0.1]\n')
    robot = tmp_path / "robot.toml"
    robot.write_text(example_path("cartesian_3dof").read_text().replace("base-floor", "bench"))
    assert main(["inspect", str(robot), "--types", str(types), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["gravity"][0] < 0


def test_inspect_reports_a_bad_assembly_in_one_line(tmp_path: Path, capsys) -> None:
    robot = tmp_path / "robot.toml"
    robot.write_text(example_path("cartesian_3dof").read_text().replace('"aux-2-link"',
                                                                      '"aux-3-tool"', 1))
    assert main(["inspect", str(robot)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert err.startswith("modbot inspect: error:")
    assert "connection z.output → x.input uses 'aux-3-tool'" in err
