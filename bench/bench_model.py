"""Robot model benchmark: fk, Jacobian and IK per call against Robotics Toolbox, same run.

For the Cartesian and the 6-DOF examples: 1,000 random reachable targets (fk of random joint
vectors within the limits; 100 with --quick), solved by modbot's `ik` and by Robotics
Toolbox's compiled `ETS.ik_LM` and `ETS.ik_NR` on an ETS built from modbot's DH table. Every
answer is verified by an independent forward kinematics (pinocchio on the exported URDF) at
10 µm / 0.1 mrad and must lie within the joint limits. Also: closed-form IK time and the
time to recognise a 6-module chain. Figures are per call: median and p99, in µs.

    python bench/bench_model.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

import modbot
from modbot.model import Robot
from modbot.model.examples import example_path
from modbot.model.ik import IKResult
from modbot.model.transforms import rotation_angle

POSITION_TOLERANCE = 1e-5  # m
ROTATION_TOLERANCE = 1e-4  # rad
SECTION_TIME_LIMIT = 60.0  # s per timed loop, a bound on every loop
RTB_TOLERANCE = 1e-12  # RTB's tol bounds E = ½·eᵀe: ‖e‖ ≤ 1.4e-6, like modbot's 1e-6


def timed(call: Callable[[Any], Any], inputs: list[Any]) -> tuple[list[float], list[Any]]:
    """Per-call wall time (µs) and results, stopping early if the loop's time bound is hit."""
    times, results = [], []
    deadline = time.perf_counter() + SECTION_TIME_LIMIT
    for item in inputs:
        start = time.perf_counter_ns()
        result = call(item)
        times.append((time.perf_counter_ns() - start) / 1000.0)
        results.append(result)
        if time.perf_counter() > deadline:
            break
    return times, results


def stats(times: list[float]) -> dict[str, float]:
    return {"median_us": float(np.median(times)), "p99_us": float(np.percentile(times, 99)),
            "calls": len(times)}


def rtb_robot(robot: modbot.Robot) -> Any:
    import roboticstoolbox as rtb
    from spatialmath import SE3

    links = []
    for row, (low, high) in zip(robot.dh, robot.joint_limits, strict=True):
        if row.joint == "P":
            links.append(rtb.PrismaticDH(theta=row.theta, a=row.a, alpha=row.alpha,
                                         offset=row.d, qlim=[low, high]))
        else:
            links.append(rtb.RevoluteDH(d=row.d, a=row.a, alpha=row.alpha, offset=row.theta,
                                        qlim=[low, high]))
    return rtb.DHRobot(links, base=SE3(robot.base_transform.copy()),
                       tool=SE3(robot.tool_transform.copy()), name=robot.name)


class Verifier:
    """Independent forward kinematics: pinocchio on the exported URDF."""

    def __init__(self, robot: modbot.Robot) -> None:
        self.model = pin.buildModelFromXML(robot.to_urdf())
        self.data = self.model.createData()
        self.tool = self.model.getFrameId("tool")
        self.limits = robot.joint_limits

    def reaches(self, q: Any, target: np.ndarray) -> bool:
        if q is None or not np.all(np.isfinite(q)):
            return False
        q = np.asarray(q, dtype=float)
        if np.any(q < self.limits[:, 0] - 1e-9) or np.any(q > self.limits[:, 1] + 1e-9):
            return False
        pin.framesForwardKinematics(self.model, self.data, q)
        pose = self.data.oMf[self.tool].homogeneous
        return bool(np.linalg.norm(pose[:3, 3] - target[:3, 3]) <= POSITION_TOLERANCE
                    and rotation_angle(pose[:3, :3].T @ target[:3, :3]) <= ROTATION_TOLERANCE)


def ik_section(name: str, solve: Callable[[np.ndarray], Any], targets: list[np.ndarray],
               verifier: Verifier) -> dict[str, Any]:
    times, answers = timed(solve, targets)
    verified = sum(verifier.reaches(q, t) for q, t in zip(answers, targets, strict=False))
    return {**stats(times), "success_rate": verified / len(answers), "solver": name}


def bench_robot(example: str, count: int, rng: np.random.Generator) -> dict[str, Any]:
    robot = modbot.load(example_path(example))
    other = rtb_robot(robot)
    ets = other.ets()
    verifier = Verifier(robot)
    low, high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
    configurations = list(rng.uniform(low, high, (count, robot.n)))
    targets = [robot.fk(q) for q in configurations]
    # The anchor must model the same robot.
    for q in configurations[:20]:
        np.testing.assert_allclose(ets.eval(q), robot.fk(q), atol=1e-9)

    def modbot_ik(target: np.ndarray, method: str) -> Any:
        result = robot.ik(target, method=method, strict=False)
        return result.q if result.converged else None

    def rtb_ik(target: np.ndarray, solver: str) -> Any:
        solution = getattr(ets, solver)(target, tol=RTB_TOLERANCE)
        return solution.q if solution.success else None

    figures: dict[str, Any] = {
        "fk": {"modbot": stats(timed(robot.fk, configurations)[0]),
               "rtb_ets_eval": stats(timed(ets.eval, configurations)[0])},
        "jacobian": {"modbot": stats(timed(robot.jacobian, configurations)[0]),
                     "rtb_jacob0": stats(timed(ets.jacob0, configurations)[0])},
        "ik": {
            "modbot_auto": ik_section("auto", lambda t: modbot_ik(t, "auto"), targets, verifier),
            "modbot_dls": ik_section("dls", lambda t: modbot_ik(t, "dls"), targets, verifier),
            "modbot_newton": ik_section("newton", lambda t: modbot_ik(t, "newton"), targets,
                                        verifier),
            "rtb_ik_LM": ik_section("ik_LM", lambda t: rtb_ik(t, "ik_LM"), targets, verifier),
            "rtb_ik_NR": ik_section("ik_NR", lambda t: rtb_ik(t, "ik_NR"), targets, verifier),
        },
    }
    for kind in ("fk", "jacobian"):
        ours, theirs = figures[kind].values()
        figures[kind]["ratio"] = ours["median_us"] / theirs["median_us"]
    ik = figures["ik"]
    ik["ratio_auto_vs_ik_LM"] = ik["modbot_auto"]["median_us"] / ik["rtb_ik_LM"]["median_us"]
    ik["ratio_dls_vs_ik_LM"] = ik["modbot_dls"]["median_us"] / ik["rtb_ik_LM"]["median_us"]
    return figures


def closed_form_section(count: int, rng: np.random.Generator) -> dict[str, Any]:
    results = {}
    for example in ("cartesian_3dof", "cylindrical_3dof", "scara_3dof"):
        robot = modbot.load(example_path(example))
        low, high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
        points = [robot.fk(q)[:3, 3] for q in rng.uniform(low, high, (count, robot.n))]
        def closed_form(p: np.ndarray, r: Robot = robot) -> IKResult:
            return r.ik(p, method="closed_form")

        times, answers = timed(closed_form, points)
        assert all(a.converged for a in answers)
        results[example] = stats(times)
    return results


def urdf_section(rng: np.random.Generator) -> dict[str, float]:
    """Robotics Toolbox loads every exported URDF; largest fk difference from modbot's."""
    import tempfile
    from pathlib import Path

    import roboticstoolbox as rtb
    from roboticstoolbox.models.URDF import URDFRobot

    differences = {}
    with tempfile.TemporaryDirectory() as directory:
        for example in ("cartesian_3dof", "cylindrical_3dof", "scara_3dof", "arm_6dof"):
            robot = modbot.load(example_path(example))
            path = Path(directory) / f"{example}.urdf"
            path.write_text(robot.to_urdf())
            links, name, *_ = URDFRobot.URDF_read(path)
            other = rtb.Robot(links, name=name)
            low, high = robot.joint_limits[:, 0], robot.joint_limits[:, 1]
            differences[example] = max(
                float(np.abs(other.fkine(q, end="tool").A - robot.fk(q)).max())
                for q in rng.uniform(low, high, (20, robot.n))
            )
    return differences


def recognition_section(count: int) -> dict[str, Any]:
    assembly = modbot.load_assembly(example_path("arm_6dof"))
    catalogue = modbot.load_catalogue()
    modbot.recognise_structure(assembly, catalogue)
    times, _ = timed(lambda _: modbot.recognise_structure(assembly, catalogue), [None] * count)
    return {"modules": len(assembly.modules), **stats(times)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="100 targets instead of 1,000")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    count = 100 if args.quick else 1000
    rng = np.random.default_rng(2016)
    # Warm up the compiled kernels so compilation is not timed.
    warm = modbot.load(example_path("arm_6dof"))
    warm.ik(warm.fk(np.zeros(6)))
    report = {
        "targets": count,
        "cartesian_3dof": bench_robot("cartesian_3dof", count, rng),
        "arm_6dof": bench_robot("arm_6dof", count, rng),
        "closed_form_ik": closed_form_section(count, rng),
        "recognition_6_modules": recognition_section(min(count, 200)),
        "rtb_urdf_max_fk_difference": urdf_section(rng),
    }
    if args.json:
        print(json.dumps(report))
    else:
        print_report(report)
    return 0


def print_report(report: dict[str, Any]) -> None:
    print(f"modbot model benchmark, {report['targets']} targets per robot (µs per call)")
    for example in ("cartesian_3dof", "arm_6dof"):
        figures = report[example]
        print(f"\n{example}")
        for kind in ("fk", "jacobian"):
            (_, ours), (theirs_name, theirs) = list(figures[kind].items())[:2]
            print(f"  {kind:<9} modbot {ours['median_us']:8.2f} (p99 {ours['p99_us']:8.2f})   "
                  f"{theirs_name} {theirs['median_us']:8.2f} (p99 {theirs['p99_us']:8.2f})   "
                  f"ratio {figures[kind]['ratio']:.2f}")
        for name, section in figures["ik"].items():
            if isinstance(section, dict):
                print(f"  ik {name:<14} median {section['median_us']:9.2f}  p99 "
                      f"{section['p99_us']:9.2f}  success {100 * section['success_rate']:6.2f} %")
        print(f"  ik ratio (modbot auto / RTB ik_LM, median): "
              f"{figures['ik']['ratio_auto_vs_ik_LM']:.3f}")
    print("\nclosed-form ik")
    for example, section in report["closed_form_ik"].items():
        print(f"  {example:<17} median {section['median_us']:6.2f}  p99 {section['p99_us']:6.2f}")
    worst = max(report["rtb_urdf_max_fk_difference"].values())
    print(f"\nRobotics Toolbox loads every exported URDF: largest fk difference {worst:.2g}")
    section = report["recognition_6_modules"]
    print(f"\nrecognising a {section['modules']}-module chain: median "
          f"{section['median_us'] / 1000:.3f} ms, p99 {section['p99_us'] / 1000:.3f} ms")


if __name__ == "__main__":
    sys.exit(main())
