"""Multicast scouting (opt-in): tested only inside a network namespace made for the test."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).parent
SETUP = "ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo"


def _namespace_problem() -> str | None:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs the unshare and ip commands (util-linux, iproute2)"
    probe = subprocess.run(
        ["unshare", "-n", "sh", "-c", SETUP], capture_output=True, text=True, timeout=10
    )
    if probe.returncode != 0:
        return f"cannot create a network namespace here: {probe.stderr.strip()}"
    return None


def test_platforms_discover_each_other_by_multicast_scouting_in_a_namespace() -> None:
    problem = _namespace_problem()
    if problem is not None:
        pytest.skip(problem)
    script = HERE / "zenoh_scouting_check.py"
    run = subprocess.run(
        ["unshare", "-n", "sh", "-c", f"{SETUP} && exec {sys.executable} {script}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    outcome = json.loads(run.stdout.strip().splitlines()[-1])
    assert outcome["result"] == 5
