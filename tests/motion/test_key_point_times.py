"""Key-point times get a sanity bound (issue 12): times written in milliseconds used to start
an 8,004 s simulation, and times ×1e12 tried to allocate petabytes for the dynamics grid."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from modbot.cli import main
from modbot.motion import TrajectoryError, plan_trajectory
from modbot.motion.keypoints import MAX_CELL_CHARS, parse_key_points_csv
from modbot.motion.planning import MAX_TRAJECTORY_S, knots_from

from .stand_ins import TABLE_5_1_TIMES, TABLE_5_1_VARIANT, FakeCartesianRobot

ROBOT = str(Path(__file__).resolve().parents[2] / "examples" / "cartesian_3dof.toml")


@pytest.mark.parametrize("factor", [1e3, 1e6, 1e12, 1e300])
def test_times_past_the_bound_are_refused_with_a_units_hint(
    robot: FakeCartesianRobot, factor: float
) -> None:
    times = np.asarray(TABLE_5_1_TIMES) * factor
    start = time.monotonic()
    with pytest.raises(TrajectoryError, match=r"a trajectory lasts at most 600 s\. Times are in "
                                              r"seconds: were they written in milliseconds\?"):
        plan_trajectory(robot, TABLE_5_1_VARIANT, times=times)
    assert time.monotonic() - start < 10.0  # refused before anything is sampled


def test_durations_are_bounded_too() -> None:
    with pytest.raises(TrajectoryError, match="span 601 s"):
        knots_from(None, [300.0, 301.0], 3)
    assert knots_from(None, [300.0, 300.0], 3)[-1] == MAX_TRAJECTORY_S


def test_a_long_but_plausible_task_is_kept(robot: FakeCartesianRobot) -> None:
    times = np.asarray(TABLE_5_1_TIMES) * 10.0  # 80 s: slow, but a task
    plan = plan_trajectory(robot, TABLE_5_1_VARIANT, times=times)
    assert plan.knots[-1] == pytest.approx(times[-1])


def test_a_huge_csv_cell_names_line_and_column() -> None:
    text = "x,y,z,t\n0,0,0,0\n" + "1" * 200_000 + ",0,0,1\n"
    with pytest.raises(TrajectoryError, match=rf"pts\.csv line 3: not a readable CSV table .*at "
                                              rf"most {MAX_CELL_CHARS} characters"):
        parse_key_points_csv(text, "pts.csv")
    text = "x,y,z,t\n0,0,0,0\n" + "1" * 1000 + ",0,0,1\n"
    with pytest.raises(TrajectoryError, match=r"pts\.csv line 3, column 'x': a cell of 1,000 "):
        parse_key_points_csv(text, "pts.csv")


def test_simulate_refuses_a_table_in_milliseconds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    points = tmp_path / "ms.csv"
    rows = [f"{x},{y},{z},{t * 1000:.1f}" for (x, y, z), t in
            zip(TABLE_5_1_VARIANT, TABLE_5_1_TIMES, strict=True)]
    points.write_text("x,y,z,t\n" + "\n".join(rows) + "\n")
    assert main(["simulate", ROBOT, "--points", str(points), "--json"]) == 2
    error = capsys.readouterr().err.strip()
    assert "\n" not in error and "milliseconds" in error
