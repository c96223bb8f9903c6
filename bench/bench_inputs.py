"""Input benchmark: `modbot.load` and `modbot inspect` on long chains, against parsing alone.

For generated serial chains (`modbot.model.examples.chain_assembly`) of 10, 100 and 1,000
modules, written to a TOML file: the time of `modbot.load(path)` (read, validate, recognise:
frames, DH table, kinematics, pinocchio model), with the catalogue cache warm as in any
process that loads more than one robot, and the time of a cold catalogue read. Anchor, same
run: `tomllib.loads` of the same assembly file, the least any loader must do. The ratio
load/parse and the per-module cost (slope between the two largest sizes) show whether the
cost stays linear. Also the workspace summary `modbot inspect` prints, for 12 and 24 modules.

    python bench/bench_inputs.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import modbot
from modbot.model import catalogue as catalogue_module
from modbot.model.examples import chain_assembly
from modbot.model.summary import describe

SECTION_TIME_LIMIT = 60.0  # s per size, a bound on every loop


def _toml(value: Any) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f'"{k}" = {_toml(v)}' for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return repr(value)


def write_chain(folder: Path, count: int) -> Path:
    path = folder / f"chain_{count}.toml"
    document = chain_assembly(count)
    path.write_text("".join(f"{key} = {_toml(value)}\n" for key, value in document.items()))
    return path


def repeat(call: Callable[[], Any], count: int) -> list[float]:
    """Wall times (ms) of up to ``count`` calls, stopping at the section's time bound."""
    times = []
    deadline = time.perf_counter() + SECTION_TIME_LIMIT
    for _ in range(count):
        start = time.perf_counter()
        call()
        times.append((time.perf_counter() - start) * 1e3)
        if time.perf_counter() > deadline:
            break
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (≤ 30 s)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    repetitions = {10: 20, 100: 5, 1000: 2} if args.quick else {10: 100, 100: 20, 1000: 5}
    report: dict[str, Any] = {"load_average_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as folder:
        paths = {n: write_chain(Path(folder), n) for n in (10, 12, 24, 100, 1000)}
        modbot.load(paths[10])  # compile the kernels once, outside the measurements
        catalogue_module._cache.clear()
        start = time.perf_counter()
        modbot.load_catalogue()
        report["catalogue_cold_ms"] = (time.perf_counter() - start) * 1e3
        report["catalogue_warm_ms"] = statistics.median(repeat(modbot.load_catalogue, 50))
        for n in (10, 100, 1000):
            text = paths[n].read_text()
            path = paths[n]
            load = repeat(functools.partial(modbot.load, path), repetitions[n])
            parse = repeat(functools.partial(tomllib.loads, text), repetitions[n])
            report[f"load_{n}_ms"] = statistics.median(load)
            report[f"parse_{n}_ms"] = statistics.median(parse)
            report[f"load_over_parse_{n}"] = report[f"load_{n}_ms"] / report[f"parse_{n}_ms"]
            report[f"load_per_module_{n}_ms"] = report[f"load_{n}_ms"] / n
        report["load_slope_100_to_1000_ms_per_module"] = (
            (report["load_1000_ms"] - report["load_100_ms"]) / 900
        )
        for n in (12, 24):
            robot = modbot.load(paths[n])
            report[f"inspect_{n}_ms"] = statistics.median(
                repeat(functools.partial(describe, robot), 3 if args.quick else 10)
            )
    report["load_average_after"] = os.getloadavg()
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in report.items():
            shown = ", ".join(f"{v:.2f}" for v in value) if isinstance(value, tuple) \
                else f"{value:.3f}"
            print(f"{key:40s} {shown}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
