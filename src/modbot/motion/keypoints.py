"""Key points as a user writes them: a CSV table with columns x, y, z, t (metres, seconds).

Parsing takes the text (reading the file is the caller's I/O), so that a bad table is reported
by line and column: a user fixing a 50-row file needs to know which cell is wrong.
The thesis's own case study (Table 5.1) ships here as data, because it is what `modbot simulate`
runs when no file is given.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

import numpy as np

from modbot.errors import shown_input
from modbot.motion.errors import TrajectoryError

COLUMNS = ("x", "y", "z", "t")
# The longest cell a number may take: 64 characters hold any float with all its digits.
MAX_CELL_CHARS = 64

# Table 5.1 (thesis §5.2.1), metres, and its knot times, seconds. P4 is outside the 0.3 m strokes.
TABLE_5_1_POINTS = (
    (0.12, 0.1, 0.0),
    (0.0942, 0.098, 0.0567),
    (0.1542, 0.1467, 0.193),
    (0.3, 0.1028, 0.2999),
    (0.32, 0.32, 0.32),
)
TABLE_5_1_TIMES = (0.0, 2.5795, 5.3923, 6.8803, 8.0044)


@dataclass(frozen=True)
class KeyPoints:
    """Cartesian key points (N, 3) and their knot times (N,)."""

    points: np.ndarray
    times: np.ndarray
    source: str

    def without(self, indices: set[int]) -> KeyPoints:
        """The same table with some points (and their times) left out."""
        keep = [i for i in range(len(self.times)) if i not in indices]
        return KeyPoints(self.points[keep], self.times[keep], self.source)


def table_5_1() -> KeyPoints:
    return KeyPoints(np.array(TABLE_5_1_POINTS), np.array(TABLE_5_1_TIMES), "thesis Table 5.1")


def parse_key_points_csv(text: str, source: str) -> KeyPoints:
    """Read a key-point table; any problem names the file, the line and the column."""
    reader = csv.reader(io.StringIO(text))
    try:
        rows = list(reader)
    except csv.Error as error:  # e.g. a cell beyond the csv module's field size limit
        raise TrajectoryError(
            f"{source} line {reader.line_num}: not a readable CSV table ({error}); expected "
            f"numbers of at most {MAX_CELL_CHARS} characters"
        ) from None
    numbered = [
        (number, row)
        for number, row in enumerate(rows, start=1)
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
    ]
    if not numbered:
        raise TrajectoryError(f"{source}: empty key-point table, expected a header x,y,z,t")
    header_line, header = numbered[0]
    names = [c.strip().lower() for c in header]
    missing = [c for c in COLUMNS if c not in names]
    unknown = [c for c in names if c not in COLUMNS]
    if missing or unknown or len(names) != len(set(names)):
        raise TrajectoryError(
            f"{source} line {header_line}: header must name the columns x, y, z, t once each "
            f"(got {shown_input(', '.join(names))}; missing {missing or 'none'}, unknown "
            f"{shown_input(unknown) if unknown else 'none'})"
        )
    position = {name: names.index(name) for name in COLUMNS}
    values = []
    for number, row in numbered[1:]:
        if len(row) != len(names):
            raise TrajectoryError(
                f"{source} line {number}: {len(row)} fields, expected {len(names)} (x, y, z, t)"
            )
        record = []
        for name in COLUMNS:
            cell = row[position[name]].strip()
            if len(cell) > MAX_CELL_CHARS:
                raise TrajectoryError(
                    f"{source} line {number}, column {name!r}: a cell of {len(cell):,} "
                    f"characters; expected a number of at most {MAX_CELL_CHARS}"
                )
            try:
                value = float(cell)
            except ValueError:
                raise TrajectoryError(
                    f"{source} line {number}, column {name!r}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise TrajectoryError(
                    f"{source} line {number}, column {name!r}: {cell!r} is not a finite number"
                )
            record.append(value)
        values.append(record)
    if len(values) < 2:
        raise TrajectoryError(
            f"{source}: a trajectory needs at least 2 key points, got {len(values)}"
        )
    table = np.array(values)
    return KeyPoints(table[:, :3], table[:, 3], source)
