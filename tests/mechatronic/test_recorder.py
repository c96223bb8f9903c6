"""The telemetry recorder writes a CSV a user can load back, sample for sample."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from modbot.mechatronic.errors import TelemetryError
from modbot.mechatronic.recorder import TelemetryRecorder, load_telemetry
from modbot.mechatronic.tasks import request_task

from .support import cell_of, run_robot


def test_a_recorded_move_loads_back_with_every_module_at_100_hz(tmp_path: Path) -> None:
    path = tmp_path / "run" / "telemetry.csv"

    async def body(handle, user, clock):
        recorder = TelemetryRecorder(handle.platform, path)
        await recorder.start()
        begun = clock.now()
        outcome = await request_task(
            user, handle.leader.aid, "move", {"x": 0.1, "y": 0.15, "z": 0.05}
        )
        rows = await recorder.stop()
        return outcome, rows, clock.now() - begun, recorder.dropped

    outcome, rows, seconds, dropped = run_robot(body, cell_of("cartesian_3dof"))
    assert outcome.ok, outcome.reason
    samples = load_telemetry(path)
    assert len(samples) == rows and dropped == 0
    for module_id in ("z", "x", "y"):
        mine = [s for s in samples if s.module_id == module_id]
        assert len(mine) == pytest.approx(100 * seconds, abs=2)
        assert all(b.t - a.t == pytest.approx(0.01) for a, b in itertools.pairwise(mine))
        assert all(s.error == pytest.approx(s.position - s.reference) for s in mine)
        assert {s.state for s in mine} <= {"following", "holding"}
    final = {s.module_id: s.reference for s in samples[-3:]}
    assert final == pytest.approx({"x": 0.1, "y": 0.15, "z": 0.05})


def test_a_file_that_is_not_a_record_is_refused_naming_the_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n", encoding="utf-8")
    with pytest.raises(TelemetryError, match="not a telemetry record"):
        load_telemetry(bad)
    header = (
        "robot,module_id,t,reference,position,error,velocity_estimate,pressure_a,"
        "pressure_b,valve_v,controller,state,fault,fault_reason,stop,gap_s\n"
    )
    bad.write_text(header + "robot1,x,0.1,0,0,0,0,0,0,abc,ct,holding,,,,0\n", encoding="utf-8")
    with pytest.raises(TelemetryError, match="line 2"):
        load_telemetry(bad)
