"""`modbot follow`: ask a running robot (`modbot leader` + modules + world) to follow key points.

The key points come from a CSV with columns x, y, z, t (default: the thesis's Table 5.1). The
command waits for the robot to be ready, submits the task and prints the per-joint tracking
results the modules measured (``--json``: one object, with ``joints`` as in
``modbot simulate --json``). Exit status 0 when the task succeeded, 2 with the reasons when
it failed (rejected key points, a module lost during the motion...).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from modbot.cli.world import add_network_arguments, network_options


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "follow",
        help="submit a key-point task to a running distributed robot and print the results",
        description="Send key points to the robot's leader (FIPA Request 'follow') and print "
        "the tracking results per joint; exit 2 with the reasons when the task fails.",
    )
    add_network_arguments(parser, listener=False)
    parser.add_argument(
        "--points", metavar="CSV", help="key points with columns x, y, z, t (default: Table 5.1)"
    )
    parser.add_argument(
        "--controller", choices=("pid", "pva", "smc", "ct"), help="control law for this task"
    )
    parser.add_argument("--spline", choices=("natural", "clamped"), default="clamped")
    parser.add_argument(
        "--rescale", action="store_true", help="stretch time beyond a module's speed or force"
    )
    parser.add_argument(
        "--wait",
        type=float,
        default=30.0,
        metavar="S",
        help="how long to wait for the robot to be ready (default 30 s)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def _key_points(path: str | None) -> Any:
    from modbot.files import CSV_LIMIT_BYTES, read_text
    from modbot.motion import TrajectoryError
    from modbot.motion.keypoints import parse_key_points_csv, table_5_1

    if path is None:
        return table_5_1()
    text = read_text(path, what="key-point table", limit=CSV_LIMIT_BYTES, error=TrajectoryError)
    return parse_key_points_csv(text, path)


def run(args: argparse.Namespace) -> int:
    from modbot.runtime.task_client import FollowRequest, run_follow

    key_points = _key_points(args.points)
    outcome, status = run_follow(
        FollowRequest(
            robot=args.robot,
            key_points=key_points,
            network=network_options(args, listener=False),
            spline=args.spline,
            controller=args.controller,
            rescale=args.rescale,
            wait_s=args.wait,
        )
    )
    result = outcome.result if isinstance(outcome.result, dict) else {}
    report: dict[str, Any] = {
        "robot": args.robot,
        "points": key_points.source,
        "controller": args.controller or "leader's",
        "spline": args.spline,
        "ok": outcome.ok,
        "geometry": status.get("geometry"),
        "configuration_ms": status.get("configuration_ms"),
        "task_id": result.get("task_id"),
        "duration_s": result.get("duration_s"),
        "rejected_points": outcome.details.get("rejected_points", []),
        "joints": result.get("results", []),
    }
    if "lockstep" in result:
        report["lockstep"] = result["lockstep"]
    if not outcome.ok:
        report["reason"] = outcome.reason
        report["details"] = outcome.details
    _print(report, args.json)
    return 0 if outcome.ok else 2


def _print(report: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(report))
        return
    if not report["ok"]:
        for r in report["rejected_points"]:
            coordinates = ", ".join(f"{c:g}" for c in r["point"])
            print(
                f"rejected: point {r['index']} ({coordinates}): joint {r['joint'] + 1} "
                f"(module {r['module_id']}) would need {r['value']:.4f}, limit "
                f"{r['limit']:.4g}, {r['excess_m']:.4f} beyond"
            )
        print(f"task failed: {report['reason']}")
        return
    print(
        f"{report['robot']}: {report['geometry']} robot, task {report['task_id']} done "
        f"({report['duration_s']:.4g} s of trajectory, {report['spline']} spline)"
    )
    print("joint  module  RMS (mm)  max (mm)  final (mm)  samples")
    for j in report["joints"]:
        print(
            f"{j['joint'] + 1:>5}  {j['module_id']:>6}  {j['rms_error_m'] * 1e3:8.3f}  "
            f"{j['max_error_m'] * 1e3:8.3f}  {j['final_error_m'] * 1e3:10.3f}  {j['samples']:7d}"
        )
