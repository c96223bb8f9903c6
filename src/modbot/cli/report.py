"""The tracking-error table that `modbot demo` and `modbot simulate` print, one row a joint."""

from __future__ import annotations

from typing import Any


def print_joint_errors(joints: list[dict[str, Any]]) -> None:
    """Print RMS / max / final error (mm), peak valve offset and end-stop hits per joint."""
    print("joint  module  RMS (mm)  max (mm)  final (mm)  peak valve (V)  end-stop hits")
    for j in joints:
        print(
            f"{j['joint'] + 1:>5}  {j['module_id']:>6}  {j['rms_error_m'] * 1e3:8.3f}  "
            f"{j['max_error_m'] * 1e3:8.3f}  {j['final_error_m'] * 1e3:10.3f}  "
            f"{j.get('peak_valve_offset_v', 0.0):14.2f}  {j['end_stop_hits']:13d}"
        )
