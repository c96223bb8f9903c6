"""The module catalogue: what each kind of part is, read from TOML and validated by pydantic.

A catalogue file has up to four tables of named types, one entry per type:

* ``[modules.NAME]`` — active (mechatronic) modules: one joint, an actuator, two ports;
* ``[connectors.NAME]`` — auxiliary modules of kind ``base`` (type 1), ``link`` (type 2) or
  ``tool`` (type 3), each with its two fixing orientations (the pin positions);
* ``[bases.NAME]`` — fixed bases, with how they are mounted (which sets gravity);
* ``[effectors.NAME]`` — end effectors with their dimensions and tool centre point.

Every part declares its port frames in its own coordinates. A port frame's z axis points
along the chain, from the base towards the effector, so two mating ports coincide. Units are
SI throughout (m, kg, kg·m², rad), except the ``rpy_deg`` and ``orientations_deg`` angles of
frames, which are degrees because people write them. The shipped catalogue lives in
``modbot/data/catalogue.toml``; users add their own files beside it.

Every number is checked when a file is read, not when the physics later misbehaves: all of
them finite, masses positive, inertias positive definite and physically realisable, ranges
ordered, and each magnitude within what a module of a modular arm can have (`MAX_LENGTH_M`,
`MAX_MASS_KG`, ...). Those bounds are deliberately generous: they catch a slipped exponent
or a unit mistake (a mass of 1e300, a stroke in millimetres), not an unusual design.
A parsed file is cached by its identity (path, inode, size, modification time), so loading
many robots parses the catalogue once.
"""

from __future__ import annotations

import functools
import math
import os
import threading
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from modbot.errors import shown_input
from modbot.files import read_toml
from modbot.model.actuator import ActuatorSpec
from modbot.model.errors import CatalogueError
from modbot.model.transforms import Matrix, homogeneous, pose, rot_z

_STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

# Plausibility bounds of a part of a modular arm (see the module docstring).
MAX_LENGTH_M = 100.0
MAX_MASS_KG = 1000.0
MAX_INERTIA_KG_M2 = 1.0e4
MAX_ANGLE_DEG = 3600.0
MAX_STROKE_M = 10.0
MAX_TURN_RAD = 2 * math.pi
MAX_LINEAR_SPEED_M_S = 10.0
MAX_ANGULAR_SPEED_RAD_S = 100.0

# Names are ids people type; descriptions are a paragraph. Longer is a broken file, and
# error messages that quote names stay one readable line.
MAX_NAME_CHARS = 128
MAX_DESCRIPTION_CHARS = 10_000
Name = Annotated[str, Field(min_length=1, max_length=MAX_NAME_CHARS)]
Description = Annotated[str, Field(max_length=MAX_DESCRIPTION_CHARS)]

Vector3 = tuple[float, float, float]
Position = Annotated[float, Field(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M)]
Angle = Annotated[float, Field(ge=-MAX_ANGLE_DEG, le=MAX_ANGLE_DEG)]
PositiveLength = Annotated[float, Field(gt=0, le=MAX_LENGTH_M)]
InertiaEntry = Annotated[float, Field(ge=-MAX_INERTIA_KG_M2, le=MAX_INERTIA_KG_M2)]


class Frame(BaseModel):
    """A frame's pose in the coordinates of the part that declares it."""

    model_config = _STRICT

    xyz: tuple[Position, Position, Position] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[Angle, Angle, Angle] = (0.0, 0.0, 0.0)

    def matrix(self) -> Matrix:
        """The pose as 4x4; rotation entries within 1e-15 of -1, 0 or 1 are made exact, so
        right angles written in degrees give exact permutation matrices."""
        return _frame_matrix(self.xyz, self.rpy_deg).copy()


@functools.lru_cache(maxsize=1024)
def _frame_matrix(xyz: Vector3, rpy_deg: Vector3) -> Matrix:
    """A frame's matrix, computed once per distinct frame: a chain repeats few part types,
    and recognising a long one would otherwise rebuild the same matrices per module."""
    transform = pose(xyz, [math.radians(a) for a in rpy_deg])
    rotation = transform[:3, :3]
    exact = np.round(rotation)
    close = np.abs(rotation - exact) < 1e-15
    rotation[close] = exact[close]
    transform.setflags(write=False)
    return transform


class Inertial(BaseModel):
    """Mass, centre of mass and inertia (about the centre of mass) of a rigid part.

    ``inertia`` is (ixx, iyy, izz, ixy, ixz, iyz) in the coordinates named by the owner.
    """

    model_config = _STRICT

    mass: float = Field(gt=0, le=MAX_MASS_KG, description="kg")
    com: tuple[Position, Position, Position] = (0.0, 0.0, 0.0)
    inertia: tuple[
        InertiaEntry, InertiaEntry, InertiaEntry, InertiaEntry, InertiaEntry, InertiaEntry
    ]

    @model_validator(mode="after")
    def _physical_inertia(self) -> Inertial:
        tensor = self.inertia_matrix()
        eigenvalues = np.linalg.eigvalsh(tensor)
        if eigenvalues[0] <= 0:
            raise ValueError(f"inertia {self.inertia} is not positive definite")
        a, b, c = eigenvalues
        if a + b < c * (1 - 1e-9):
            raise ValueError(
                f"inertia {self.inertia} breaks the triangle inequality of a rigid body "
                f"(principal moments {a:.4g}, {b:.4g}, {c:.4g})"
            )
        return self

    def inertia_matrix(self) -> Matrix:
        ixx, iyy, izz, ixy, ixz, iyz = self.inertia
        return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


class ModuleType(BaseModel):
    """An active module: one joint (P or R) between its input and its output port.

    Module coordinates are its input port frame. ``joint_frame`` is the joint frame at q = 0
    in those coordinates; the joint moves along (P) or about (R) that frame's z axis.
    ``output_frame`` is the output port in the joint's *moving* frame. ``fixed_part`` is given
    in module (input) coordinates, ``moving_part`` in the moving joint frame.
    """

    model_config = _STRICT

    name: Name
    description: Description = ""
    joint: Literal["P", "R"]
    range: tuple[float, float] = Field(description="joint limits, m or rad")
    velocity_limit: float = Field(
        gt=0, le=MAX_ANGULAR_SPEED_RAD_S, description="module limit, m/s or rad/s"
    )
    flange_size: Name = Field(description="connector interface of both ports")
    length: PositiveLength
    joint_frame: Frame = Frame()
    output_frame: Frame = Frame()
    fixed_part: Inertial
    moving_part: Inertial
    actuator: ActuatorSpec

    @model_validator(mode="after")
    def _consistent(self) -> ModuleType:
        low, high = self.range
        if not low < high:
            raise ValueError(f"range [{low}, {high}] must have low < high")
        self._plausible_motion(low, high)
        cushion = self.actuator.cushioning_length
        if not 2 * cushion < high - low:
            unit = "m" if self.joint == "P" else "rad"
            raise ValueError(
                f"actuator.cushioning_length = {cushion} {unit} at each end of travel does not "
                f"fit the stroke of {high - low:.6g} {unit} (range [{low}, {high}]); expected "
                f"less than half the stroke, {(high - low) / 2:.6g} {unit}"
            )
        expected = "pneumatic_linear" if self.joint == "P" else "pneumatic_rotary"
        if self.actuator.kind != expected:
            raise ValueError(
                f"a joint '{self.joint}' module needs actuator.kind = '{expected}', "
                f"got '{self.actuator.kind}'"
            )
        return self

    def _plausible_motion(self, low: float, high: float) -> None:
        """A stroke within `MAX_STROKE_M`, a turn within ±`MAX_TURN_RAD`, and a speed that
        a pneumatic module can reach: limits a slipped unit or exponent goes past."""
        if self.joint == "P":
            if max(abs(low), abs(high)) > MAX_STROKE_M:
                raise ValueError(
                    f"range [{low}, {high}] m of a linear module: expected limits within "
                    f"±{MAX_STROKE_M} m (is the stroke written in mm?)"
                )
            if self.velocity_limit > MAX_LINEAR_SPEED_M_S:
                raise ValueError(
                    f"velocity_limit = {self.velocity_limit} m/s of a linear module: expected "
                    f"at most {MAX_LINEAR_SPEED_M_S} m/s"
                )
        elif max(abs(low), abs(high)) > MAX_TURN_RAD:
            raise ValueError(
                f"range [{low}, {high}] rad of a rotary module: expected limits within "
                f"±2π = ±{MAX_TURN_RAD:.4f} rad (is the range written in degrees?)"
            )


class ConnectorType(BaseModel):
    """An auxiliary (passive) module joining two parts, in one of two fixing orientations.

    Connector coordinates are its input port (the side towards the base). ``output_frame`` is
    its output port at orientation 0; orientation k turns the connector by
    ``orientations_deg[k]`` about its input port's z axis, where the pin sits.
    """

    model_config = _STRICT

    name: Name
    description: Description = ""
    kind: Literal["base", "link", "tool"]
    flange_size: Name = Field(description="interface towards active modules")
    output_frame: Frame = Frame()
    orientations_deg: tuple[Angle, Angle]
    dimensions: tuple[PositiveLength, PositiveLength, PositiveLength]
    inertial: Inertial

    def turn(self, orientation: int) -> Matrix:
        """The connector's own frame as mounted: its input port turned by the orientation."""
        return homogeneous(rot_z(math.radians(self.orientations_deg[orientation])))

    def transform(self, orientation: int) -> Matrix:
        """Output port in input port coordinates, as mounted in this orientation."""
        return self.turn(orientation) @ self.output_frame.matrix()


class BaseType(BaseModel):
    """A fixed base. Its frame is the robot's base frame; ``mount`` is its port there."""

    model_config = _STRICT

    name: Name
    description: Description = ""
    mounting: Literal["floor", "wall", "ceiling"]
    mount: Frame = Frame()
    dimensions: tuple[PositiveLength, PositiveLength, PositiveLength]


class EffectorType(BaseModel):
    """An end effector: its mounting port is its origin, ``tcp`` the tool centre point."""

    model_config = _STRICT

    name: Name
    description: Description = ""
    kind: Literal["gripper", "suction", "magnetic", "tool"]
    tcp: Frame = Frame()
    dimensions: tuple[PositiveLength, PositiveLength, PositiveLength]
    inertial: Inertial


_SECTIONS: dict[str, type[BaseModel]] = {
    "modules": ModuleType,
    "connectors": ConnectorType,
    "bases": BaseType,
    "effectors": EffectorType,
}

STANDARD_GRAVITY = 9.80665

_MOUNTING_GRAVITY: dict[str, Vector3] = {
    # Base frame z points away from the mounting surface; on a wall, base x points up.
    "floor": (0.0, 0.0, -STANDARD_GRAVITY),
    "ceiling": (0.0, 0.0, STANDARD_GRAVITY),
    "wall": (-STANDARD_GRAVITY, 0.0, 0.0),
}


def mounting_gravity(mounting: str) -> Vector3:
    """Gravity in the base frame for a base mounted this way."""
    return _MOUNTING_GRAVITY[mounting]


@dataclass(frozen=True)
class Catalogue:
    """Every known part type by name, and which file each came from."""

    modules: Mapping[str, ModuleType]
    connectors: Mapping[str, ConnectorType]
    bases: Mapping[str, BaseType]
    effectors: Mapping[str, EffectorType]
    sources: Mapping[str, str]

    def kind_of(self, type_name: str) -> str | None:
        """Which section ("modules", "connectors", ...) defines a type, or None."""
        for section in _SECTIONS:
            if type_name in getattr(self, section):
                return section
        return None

    def names(self) -> list[str]:
        return sorted(self.sources)


def shipped_catalogue_path() -> Path:
    return Path(str(resources.files("modbot") / "data" / "catalogue.toml"))


def load_catalogue(*paths: str | Path, include_shipped: bool = True) -> Catalogue:
    """The shipped catalogue plus the user's type files, in order.

    A type name may be defined only once across all files: a user file cannot silently
    redefine a shipped type (give yours a new name instead). Each file is parsed once and
    cached until it changes on disk (`_parsed_types`).
    """
    files = ([shipped_catalogue_path()] if include_shipped else []) + [Path(p) for p in paths]
    sections: dict[str, dict[str, Any]] = {name: {} for name in _SECTIONS}
    sources: dict[str, str] = {}
    for file in files:
        for section, name, entry in _parsed_types(file):
            if name in sources:
                raise CatalogueError(
                    f"{file}: [{section}.{name}]: type '{name}' is already defined in "
                    f"{sources[name]}; give the new type its own name"
                )
            sources[name] = str(file)
            sections[section][name] = entry
    return Catalogue(
        modules=MappingProxyType(sections["modules"]),
        connectors=MappingProxyType(sections["connectors"]),
        bases=MappingProxyType(sections["bases"]),
        effectors=MappingProxyType(sections["effectors"]),
        sources=MappingProxyType(sources),
    )


_ParsedTypes = tuple[tuple[str, str, BaseModel], ...]
_CACHE_SIZE = 64
_cache: dict[tuple[str, int, int, int, int], _ParsedTypes] = {}
_cache_lock = threading.Lock()


def _parsed_types(file: Path) -> _ParsedTypes:
    """The validated entries of a type file, parsed once per version of the file.

    The key is the file's identity and version (resolved path, device, inode, size and
    modification time in ns), so an edited file is read again; the entries are frozen
    pydantic models, safe to share. A file that cannot be stat'ed is read uncached, so that
    `read_toml` reports why.
    """
    try:
        status = os.stat(file)
        key = (str(file.resolve()), status.st_dev, status.st_ino, status.st_size,
               status.st_mtime_ns)
    except (OSError, RuntimeError):
        return tuple(_read_types(file))
    with _cache_lock:
        cached = _cache.get(key)
    if cached is not None:
        return cached
    parsed = tuple(_read_types(file))
    with _cache_lock:
        if len(_cache) >= _CACHE_SIZE:
            _cache.pop(next(iter(_cache)))
        _cache[key] = parsed
    return parsed


def _read_types(file: Path) -> Iterable[tuple[str, str, BaseModel]]:
    document = read_toml(file, what="type file", error=CatalogueError)
    unknown = sorted(set(document) - set(_SECTIONS))
    if unknown:
        raise CatalogueError(
            f"{file}: unknown table {shown_input(unknown[0])}; expected only "
            + ", ".join(f"[{s}.NAME]" for s in _SECTIONS)
        )
    for section, schema in _SECTIONS.items():
        entries = document.get(section, {})
        if not isinstance(entries, dict):
            raise CatalogueError(f"{file}: '{section}' must be a table of named types")
        for name, entry in entries.items():
            if len(name) > MAX_NAME_CHARS:
                raise CatalogueError(
                    f"{file}: [{section}.{shown_input(name, 40)}]: a type name of {len(name):,} "
                    f"characters; expected at most {MAX_NAME_CHARS}"
                )
            if not isinstance(entry, dict):
                raise CatalogueError(f"{file}: [{section}.{name}] must be a table")
            try:
                yield section, name, schema.model_validate({"name": name, **entry})
            except ValidationError as error:
                raise CatalogueError(_describe(file, f"{section}.{name}", error)) from None


def _describe(file: Path, where: str, error: ValidationError) -> str:
    """One line per problem: file, dotted key, what was expected and what was found."""
    problems = []
    for item in error.errors():
        key = ".".join([where, *(str(part) for part in item["loc"])])
        shown = item["loc"] and item["type"] != "missing"
        found = f" (got {shown_input(item['input'])})" if shown else ""
        message = item["msg"].removeprefix("Value error, ")
        problems.append(f"{key}: {message}{found}")
    return f"{file}: " + "; ".join(problems)
