"""`modbot demo`: the model part of the seed's case study, until the robot's agents run it.

Loads the Cartesian example (Fig. 3.2), shows what structure recognition made of it (chain,
DH table, geometry, limits) and checks the key points of Table 5.1 against the workspace:
P0–P3 are inside, P4 = (0.32, 0.32, 0.32) needs 320 mm on every joint and is rejected.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

# Seed Table 5.1, metres.
KEY_POINTS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("P0", (0.12, 0.1, 0.0)),
    ("P1", (0.0942, 0.098, 0.0567)),
    ("P2", (0.1542, 0.1467, 0.193)),
    ("P3", (0.3, 0.1028, 0.2999)),
    ("P4", (0.32, 0.32, 0.32)),
)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "demo",
        help="run the case study: recognise the Cartesian robot, check the key points",
        description="Recognise the seed's Cartesian robot from examples/cartesian_3dof.toml "
        "and check the key points of its Table 5.1 against the workspace.",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def case_study() -> dict[str, Any]:
    """The demo's findings as plain data."""
    from modbot.model import load
    from modbot.model.examples import example_path
    from modbot.model.summary import describe

    path = example_path("cartesian_3dof")
    robot = load(path)
    points = []
    for name, point in KEY_POINTS:
        containment = robot.contains(point)
        entry: dict[str, Any] = {"name": name, "point": list(point),
                                 "inside": containment.inside, "verdict": str(containment)}
        if containment.inside:
            result = robot.ik(point)
            entry["q"] = [float(v) for v in result.q]
        else:
            entry["violations"] = [
                {"joint": v.joint + 1, "module": v.module_id, "value": v.value,
                 "limit": v.limit, "excess": v.excess}
                for v in containment.violations
            ]
        points.append(entry)
    return {"assembly": str(path), "robot": describe(robot), "key_points": points}


def run(args: argparse.Namespace) -> int:
    from modbot.cli.inspect import format_summary

    result = case_study()
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"modbot demo: the seed's Cartesian case study ({result['assembly']})\n")
    print(format_summary(result["robot"]))
    print("\nkey points (Table 5.1) against the workspace:")
    for entry in result["key_points"]:
        x, y, z = entry["point"]
        where = f"{entry['name']} ({x:.4f}, {y:.4f}, {z:.4f})"
        if entry["inside"]:
            q = ", ".join(f"{v:.4f}" for v in entry["q"])
            print(f"  {where}: inside, q = ({q}) m")
        else:
            reasons = "; ".join(
                f"joint {v['joint']} (module {v['module']}) needs {v['value']:.4f} m, "
                f"limit {v['limit']:.4f} m, {v['excess'] * 1000:.1f} mm beyond"
                for v in entry["violations"]
            )
            print(f"  {where}: REJECTED, {reasons}")
    return 0
