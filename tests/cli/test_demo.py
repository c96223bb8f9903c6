"""`modbot demo` runs the case study through the robot's agents, on simulated time."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from modbot.cli import main
from modbot.mechatronic.recorder import load_telemetry


def test_demo_prints_the_chain_the_dh_table_the_p4_rejection_and_the_tracking(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    assert main(["demo", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "cartesian (PPP)" in out
    assert "Denavit-Hartenberg" in out
    for name in ("P0", "P1", "P2", "P3"):
        assert f"{name} (" in out
    p4 = next(line for line in out.splitlines() if line.strip().startswith("P4"))
    assert "REJECTED" in p4
    for module in ("z", "x", "y"):
        assert f"(module {module}) needs 0.3200 m, limit 0.3000 m, 20.0 mm beyond" in p4
    lines = out.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("joint  module  RMS"))
    rows = [line.split() for line in lines[header + 1 : header + 4]]
    tracking = {row[1]: float(row[2]) for row in rows}
    assert set(tracking) == {"z", "x", "y"}
    assert all(0 < rms < 1.0 for rms in tracking.values())  # mm
    for module in ("z", "x", "y"):
        assert any(p.name.endswith(f"_{module}_ct.png") for p in tmp_path.iterdir())


def test_demo_json_is_deterministic_for_a_seed_in_any_process_and_directory(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """One run in this process, one as ``python -m modbot`` from another directory."""
    assert main(["demo", "--json", "--seed", "3", "--out", str(tmp_path / "here")]) == 0
    first = json.loads(capsys.readouterr().out)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    completed = subprocess.run(
        [sys.executable, "-m", "modbot", "demo", "--json", "--seed", "3"],
        cwd=elsewhere, capture_output=True, text=True, timeout=120, check=False,
    )
    assert completed.returncode == 0, completed.stderr
    second = json.loads(completed.stdout)
    assert (elsewhere / "out" / "demo" / "telemetry.csv").is_file()
    assert first["joints"] == second["joints"]
    for key in ("configuration_ms", "geometry", "dh", "rejected_points", "joints"):
        assert key in first
    assert first["geometry"] == "cartesian"
    assert [r["module_id"] for r in first["rejected_points"]] == ["z", "x", "y"]
    assert {r["index"] for r in first["rejected_points"]} == {4}
    assert first["rejected_points"][0]["point"] == [0.32, 0.32, 0.32]
    assert [j["module_id"] for j in first["joints"]] == ["z", "x", "y"]
    for joint in first["joints"]:
        assert set(joint) >= {"rms_error_m", "max_error_m", "final_error_m", "end_stop_hits"}
        assert joint["samples"] == pytest.approx(first["duration_s"] * 1000, abs=2)
    samples = load_telemetry(first["telemetry"]["path"])
    assert len(samples) == first["telemetry"]["rows"] > 3 * 100 * first["duration_s"]
    assert {s.module_id for s in samples} == {"z", "x", "y"}
