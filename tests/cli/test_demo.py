"""`modbot demo` runs the model part of the case study (until the agents run all of it)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from modbot.cli import main


def test_demo_checks_table_5_1(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo"]) == 0
    out = capsys.readouterr().out
    assert "cartesian (PPP)" in out
    for name in ("P0", "P1", "P2", "P3"):
        assert f"{name} (" in out
    p4 = next(line for line in out.splitlines() if line.strip().startswith("P4"))
    assert "REJECTED" in p4
    for module in ("z", "x", "y"):
        assert f"(module {module}) needs 0.3200 m, limit 0.3000 m, 20.0 mm beyond" in p4


def test_demo_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    verdicts = {p["name"]: p["inside"] for p in result["key_points"]}
    assert verdicts == {"P0": True, "P1": True, "P2": True, "P3": True, "P4": False}
    p4 = result["key_points"][-1]
    assert [v["module"] for v in p4["violations"]] == ["z", "x", "y"]
    assert all(v["excess"] == pytest.approx(0.02) for v in p4["violations"])
    assert result["robot"]["geometry"] == "cartesian"


def test_demo_runs_as_a_module_from_another_directory(tmp_path) -> None:
    completed = subprocess.run(
        [sys.executable, "-m", "modbot", "demo", "--json"],
        cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
    )
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)["key_points"][4]["inside"] is False
