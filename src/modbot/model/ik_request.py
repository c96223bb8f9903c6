"""The checks every `Robot.ik` call passes before a solver sees it.

They live apart from the solvers (`modbot.model.ik`, `modbot.model.kernels`) because they
are about what was asked, not how it is solved: a tolerance of ``inf`` makes any attempt
"converged", and a 4×4 target whose rotation part is not a rotation (a scaled, sheared or
reflected matrix) describes no pose a rigid tool can take, so a solver would report success
for something that does not exist.
"""

from __future__ import annotations

import math

import numpy as np

from modbot.errors import ModbotError

# Coarser than these, an answer is not a solution of the target: 1 cm and ~6°.
MAX_TOL_M = 0.01
MAX_ROTATION_TOL_RAD = 0.1
MAX_ITERATIONS = 10_000
# How far a pose's rotation part may be from orthonormal (‖RᵀR − I‖, Frobenius) and its
# last row from [0, 0, 0, 1]: loose enough for a rotation composed in floating point.
RIGIDITY_TOL = 1e-6


def check_ik_request(
    target: object,
    *,
    tol: float,
    rotation_tol: float,
    max_iterations: int,
    restarts: int,
) -> None:
    """Raise `ModbotError` naming the argument if an IK request cannot be answered truly."""
    _check_tolerance("tol", tol, MAX_TOL_M, "m")
    _check_tolerance("rotation_tol", rotation_tol, MAX_ROTATION_TOL_RAD, "rad")
    _check_count("max_iterations", max_iterations, 1, MAX_ITERATIONS)
    _check_count("restarts", restarts, 0, MAX_ITERATIONS)
    try:
        array = np.asarray(target, dtype=float)
    except (TypeError, ValueError):
        raise ModbotError(
            "an IK target is a point (3,) or a pose (4, 4) of numbers, got "
            f"{type(target).__name__}"
        ) from None
    if array.shape == (4, 4) and np.all(np.isfinite(array)):
        check_rigid(array)


def check_rigid(pose: np.ndarray) -> None:
    """A 4×4 pose must be a rigid transform: orthonormal rotation, det +1, last row 0 0 0 1."""
    bottom = pose[3]
    if np.max(np.abs(bottom - (0.0, 0.0, 0.0, 1.0))) > RIGIDITY_TOL:
        raise ModbotError(
            f"the IK target pose is not a rigid transform: its last row is {bottom.tolist()}, "
            "expected [0, 0, 0, 1]"
        )
    rotation = pose[:3, :3]
    distance = float(np.linalg.norm(rotation.T @ rotation - np.eye(3)))
    if distance > RIGIDITY_TOL:
        raise ModbotError(
            "the IK target pose is not a rigid transform: its rotation part is not "
            f"orthonormal (‖RᵀR − I‖ = {distance:.3g}, expected ≤ {RIGIDITY_TOL:g}); a scaled "
            "or sheared matrix is no pose"
        )
    if np.linalg.det(rotation) < 0:
        raise ModbotError(
            "the IK target pose is not a rigid transform: its rotation part is a reflection "
            "(determinant −1), expected a rotation (determinant +1)"
        )


def _check_tolerance(name: str, value: float, largest: float, unit: str) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModbotError(f"ik {name} must be a number of {unit}, got {value!r}")
    if not (math.isfinite(value) and 0 < value <= largest):
        raise ModbotError(
            f"ik {name} = {value} {unit}: expected a finite tolerance in (0, {largest:g}] {unit}"
        )


def _check_count(name: str, value: int, least: int, most: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ModbotError(f"ik {name} must be a whole number, got {value!r}")
    if not least <= value <= most:
        raise ModbotError(f"ik {name} = {value}: expected a whole number from {least} to {most}")
