"""``--record FILE`` and ``--record-format``: the options of every command that records a run.

`modbot demo` (simulated or ``--ui`` real time) and `modbot simulate` take the same options
and check them the same way before anything runs, so a misspelt format fails at once with
one line instead of after the run.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_record_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--record",
        action="append",
        metavar="FILE",
        default=[],
        help="also record the run to FILE: .csv, .mcap (Foxglove, PlotJuggler) or a "
        "directory name without suffix (rosbag2, ros2 bag); may be repeated",
    )
    parser.add_argument(
        "--record-format",
        choices=("csv", "mcap", "rosbag2"),
        help="format of every --record FILE (default: from its suffix)",
    )


def recordings(args: argparse.Namespace) -> tuple[tuple[Path, str], ...]:
    """Each ``--record`` path with its format, checked (a clear error before the run)."""
    if not args.record:
        return ()  # no recording: leave the MCAP/rosbag2 libraries unloaded
    from modbot.ros.recording import recording_format

    return tuple(
        (Path(path), recording_format(path, args.record_format)) for path in args.record
    )
