"""What the fuzz suite needs besides hypothesis: a TOML writer, a time box per case, the
outcome tally, and a physical-plausibility oracle that shares no code with the validators.

The oracle answers "could this describe a real part or robot?" from first principles and
from what the recognised robot computes, with bounds looser than the validators' (a module
of 10 t is unusual, not impossible; a negative mass is impossible). A mutated file the
validators accept is a failure only if the oracle finds it impossible, so the suite tests
that the validators cover the physics, not that they agree with themselves.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
from collections import Counter
from collections.abc import Iterator
from typing import Any

import numpy as np

# A case that takes longer than this hangs (the shipped examples load in milliseconds; the
# margin is for a machine loaded by eight engineers).
CASE_SECONDS = 15.0

# How many cases each fuzz target runs: small in CI, larger with MODBOT_FUZZ_EXAMPLES.
EXAMPLES = int(os.environ.get("MODBOT_FUZZ_EXAMPLES", "100"))


class CaseTimeout(Exception):
    """A fuzz case ran past `CASE_SECONDS`: a hang or an unbounded read."""


@contextlib.contextmanager
def time_box(seconds: float = CASE_SECONDS) -> Iterator[None]:
    """Interrupt the case with `CaseTimeout` after ``seconds`` (SIGALRM, main thread).

    Blocking system calls (opening a FIFO, reading a device) are interrupted too: the
    handler raises, so Python does not retry them.
    """

    def expired(signum: int, frame: object) -> None:
        raise CaseTimeout(f"the case ran for more than {seconds} s")

    previous = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


class Tally:
    """Outcomes of one fuzz target, printed at the end of the session (`-s` shows them)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.outcomes: Counter[str] = Counter()

    def add(self, outcome: str) -> None:
        self.outcomes[outcome] += 1

    def summary(self) -> dict[str, Any]:
        return {"target": self.name, "cases": sum(self.outcomes.values()),
                **dict(sorted(self.outcomes.items()))}


TALLIES: list[Tally] = []


def tally(name: str) -> Tally:
    found = Tally(name)
    TALLIES.append(found)
    return found


# -- TOML writing -------------------------------------------------------------------------

def to_toml(document: dict[str, Any]) -> str:
    """A document as TOML, every table inline: any mix of values a mutation makes
    (NaN, huge integers, nested lists, mixed-type arrays) round-trips through tomllib."""
    return "".join(f"{_key(key)} = {_value(value)}\n" for key, value in document.items())


def _key(key: str) -> str:
    return _string(str(key))


def _string(text: str) -> str:
    escaped = json.dumps(text, ensure_ascii=False).replace("\x7f", "\\u007f")
    return escaped


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _string(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


# -- the physical-plausibility oracle -----------------------------------------------------

def _numbers(value: Any, path: str = "") -> Iterator[tuple[str, float]]:
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield path, float(value) if abs(value) < 1e308 or isinstance(value, float) else math.inf
    elif isinstance(value, dict):
        for key, item in value.items():
            yield from _numbers(item, f"{path}.{key}")
    elif isinstance(value, list | tuple):
        for index, item in enumerate(value):
            yield from _numbers(item, f"{path}[{index}]")


def _number(value: Any) -> float | None:
    """A value as the physics reads it (a numeric string is a number), or None."""
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return None


def _pair(value: Any) -> tuple[float, float] | None:
    if isinstance(value, list | tuple) and len(value) == 2:
        low, high = _number(value[0]), _number(value[1])
        if low is not None and high is not None:
            return low, high
    return None


def _body_problems(where: str, body: Any) -> list[str]:
    """A rigid body: positive mass; inertia a positive-definite tensor whose principal
    moments satisfy the triangle inequality (no body has one moment above the others' sum)."""
    if not isinstance(body, dict):
        return []
    problems = []
    mass = _number(body.get("mass"))
    if mass is not None and not 0 < mass < 1e5:
        problems.append(f"{where}.mass = {mass} kg")
    inertia = body.get("inertia")
    if isinstance(inertia, list | tuple) and len(inertia) == 6:
        values = [_number(v) for v in inertia]
        if all(v is not None for v in values):
            ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in values)  # type: ignore[arg-type]
            tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
            if not np.all(np.isfinite(tensor)):
                problems.append(f"{where}.inertia is not finite")
            else:
                moments = np.sort(np.real(np.linalg.eigvals(tensor)))
                scale = max(abs(moments).max(), 1e-300)
                if moments[0] <= 1e-12 * scale or moments[0] + moments[1] < moments[2] * (
                    1 - 1e-6
                ):
                    problems.append(f"{where}.inertia has principal moments {moments}")
    return problems


def catalogue_problems(document: dict[str, Any]) -> list[str]:
    """Why a catalogue document cannot describe real parts (empty: it could)."""
    problems = [f"{path} = {v}" for path, v in _numbers(document) if not math.isfinite(v)]
    modules = document.get("modules", {})
    for name, entry in (modules.items() if isinstance(modules, dict) else ()):
        if not isinstance(entry, dict):
            continue
        where = f"modules.{name}"
        limits = _pair(entry.get("range"))
        if limits is not None and not limits[0] < limits[1]:
            problems.append(f"{where}.range {limits} is not ordered")
        speed = _number(entry.get("velocity_limit"))
        if speed is not None and not 0 < speed < 1e3:
            problems.append(f"{where}.velocity_limit = {speed}")
        for part in ("fixed_part", "moving_part"):
            problems += _body_problems(f"{where}.{part}", entry.get(part))
        actuator = entry.get("actuator")
        if isinstance(actuator, dict):
            problems += _actuator_problems(f"{where}.actuator", actuator, limits)
    for section in ("connectors", "effectors"):
        table = document.get(section, {})
        for name, entry in (table.items() if isinstance(table, dict) else ()):
            if isinstance(entry, dict):
                problems += _body_problems(f"{section}.{name}.inertial", entry.get("inertial"))
    for section in ("connectors", "effectors", "bases", "modules"):
        table = document.get(section, {})
        for name, entry in (table.items() if isinstance(table, dict) else ()):
            if not isinstance(entry, dict):
                continue
            sizes = entry.get("dimensions", [])
            for size in sizes if isinstance(sizes, list) else ():
                value = _number(size)
                if value is not None and value <= 0:
                    problems.append(f"{section}.{name}.dimensions has {value}")
            length = _number(entry.get("length"))
            if length is not None and length <= 0:
                problems.append(f"{section}.{name}.length = {length}")
    return problems


def _actuator_problems(
    where: str, actuator: dict[str, Any], limits: tuple[float, float] | None
) -> list[str]:
    problems = []
    stroke = None if limits is None else limits[1] - limits[0]
    cushion = _number(actuator.get("cushioning_length"))
    if cushion is not None and stroke is not None and not 0 <= cushion < stroke:
        problems.append(f"{where}.cushioning_length = {cushion} on a stroke of {stroke}")
    for key in ("effective_area", "dead_volume_a_m3", "dead_volume_b_m3", "supply_pressure_pa"):
        value = _number(actuator.get(key))
        if value is not None and value <= 0:
            problems.append(f"{where}.{key} = {value}")
    supply = _pair(actuator.get("supply_pressure_range_pa"))
    if supply is not None and not -101_325 <= supply[0] < supply[1]:
        problems.append(f"{where}.supply_pressure_range_pa = {supply}")
    sensors = actuator.get("sensors")
    if isinstance(sensors, dict):
        pressures = _pair(sensors.get("pressure_range_pa"))
        if pressures is not None and not -101_325 <= pressures[0] < pressures[1]:
            problems.append(f"{where}.sensors.pressure_range_pa = {pressures}")
        resolution = _number(sensors.get("position_resolution"))
        if resolution is not None and resolution <= 0:
            problems.append(f"{where}.sensors.position_resolution = {resolution}")
    valve = actuator.get("valve")
    if isinstance(valve, dict):
        for key in ("sonic_conductance_m3_per_s_pa", "spool_time_constant_s"):
            value = _number(valve.get(key))
            if value is not None and value <= 0:
                problems.append(f"{where}.valve.{key} = {value}")
    return problems


def assembly_problems(document: dict[str, Any]) -> list[str]:
    """Why an assembly document cannot be a real robot on a real planet (empty: it could)."""
    problems = [f"{path} = {v}" for path, v in _numbers(document) if not math.isfinite(v)]
    base = document.get("base")
    if isinstance(base, dict) and isinstance(base.get("gravity"), list):
        values = [_number(v) for v in base["gravity"]]
        if all(v is not None for v in values) and math.hypot(*values) > 100.0:  # type: ignore
            problems.append(f"base.gravity {values} is more than 10 g")
    return problems


def robot_problems(robot: Any, seed: int = 0) -> list[str]:
    """What a recognised robot computes that no real robot would: non-finite or non-rigid
    poses, a mass matrix that is not symmetric positive definite, non-finite forces."""
    problems = []
    if not np.all(np.isfinite(robot.gravity_vector)) or np.linalg.norm(robot.gravity_vector) > 100:
        problems.append(f"gravity {robot.gravity_vector}")
    limits = robot.joint_limits
    if not np.all(np.isfinite(limits)) or np.any(limits[:, 0] >= limits[:, 1]):
        problems.append(f"joint limits {limits.tolist()}")
        return problems
    if not np.all(np.isfinite(robot.velocity_limits)) or np.any(robot.velocity_limits <= 0):
        problems.append(f"velocity limits {robot.velocity_limits}")
    if not np.all(np.isfinite(robot.force_limits)) or np.any(robot.force_limits <= 0):
        problems.append(f"force limits {robot.force_limits}")
    rng = np.random.default_rng(seed)
    for q in rng.uniform(limits[:, 0], limits[:, 1], (4, robot.n)):
        pose = robot.fk(q)
        rotation = pose[:3, :3]
        if not np.all(np.isfinite(pose)) or not np.allclose(rotation.T @ rotation, np.eye(3),
                                                           atol=1e-6):
            problems.append(f"fk({q.tolist()}) is not a rigid pose")
        mass = robot.mass_matrix(q)
        if not np.all(np.isfinite(mass)) or not np.allclose(mass, mass.T, rtol=1e-9,
                                                            atol=1e-12):
            problems.append(f"mass matrix at {q.tolist()} is not finite and symmetric")
        elif np.linalg.eigvalsh(mass).min() <= 0:
            problems.append(f"mass matrix at {q.tolist()} is not positive definite")
        if not np.all(np.isfinite(robot.gravity(q))):
            problems.append(f"gravity torques at {q.tolist()} are not finite")
    return problems


def key_point_problems(points: np.ndarray, times: np.ndarray) -> list[str]:
    """Why a key-point table cannot be a task a robot arm performs."""
    problems = []
    if not (np.all(np.isfinite(points)) and np.all(np.isfinite(times))):
        problems.append("non-finite values")
    elif np.any(np.diff(times) <= 0):
        problems.append("times do not increase")
    elif times[-1] - times[0] > 3600.0:
        problems.append(f"a task of {times[-1] - times[0]:.3g} s (over an hour)")
    elif np.abs(points).max() > 1e3:
        problems.append("a point over 1 km away")
    return problems
