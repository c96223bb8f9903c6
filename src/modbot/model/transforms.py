"""Homogeneous transforms as plain 4x4 numpy arrays: the small vocabulary the model speaks.

Rotations use the URDF convention for roll-pitch-yaw (fixed axes x, y, z:
R = Rz(yaw)·Ry(pitch)·Rx(roll)) so that catalogue frames, URDF export and MJCF export agree.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Matrix = NDArray[np.float64]


def rot_x(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> Matrix:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> Matrix:
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def matrix_rpy(rotation: Matrix) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix (inverse of `rpy_matrix`, pitch in [-π/2, π/2])."""
    pitch = math.atan2(-rotation[2, 0], math.hypot(rotation[0, 0], rotation[1, 0]))
    if abs(math.cos(pitch)) < 1e-12:
        # Gimbal lock: only roll ± yaw is defined; put it all in the roll.
        roll = math.atan2(-rotation[1, 2], rotation[1, 1])
        return roll, pitch, 0.0
    roll = math.atan2(rotation[2, 1], rotation[2, 2])
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    return roll, pitch, yaw


def cross3(a: Matrix, b: Matrix) -> Matrix:
    """a × b of two 3-vectors: the formula of `np.cross`, bit for bit, without its general
    axis handling (which costs ~10 µs a call; recognition makes several per module)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def homogeneous(rotation: Matrix | None = None, translation: object = (0.0, 0.0, 0.0)) -> Matrix:
    transform = np.eye(4)
    if rotation is not None:
        transform[:3, :3] = rotation
    transform[:3, 3] = np.asarray(translation, dtype=float)
    return transform


def translation(x: float, y: float, z: float) -> Matrix:
    return homogeneous(None, (x, y, z))


def pose(xyz: object, rpy: object) -> Matrix:
    roll, pitch, yaw = (float(v) for v in np.asarray(rpy, dtype=float))
    return homogeneous(rpy_matrix(roll, pitch, yaw), xyz)


def inverse(transform: Matrix) -> Matrix:
    rotation = transform[:3, :3]
    result = np.eye(4)
    result[:3, :3] = rotation.T
    result[:3, 3] = -rotation.T @ transform[:3, 3]
    return result


def joint_motion(kind: str, value: float) -> Matrix:
    """The motion of a one-DOF joint whose axis is the z axis of its frame."""
    if kind == "P":
        return translation(0.0, 0.0, value)
    return homogeneous(rot_z(value))


def rotation_angle(rotation: Matrix) -> float:
    """The angle (rad) of a rotation matrix, robust near 0 and π."""
    cosine = (float(np.trace(rotation)) - 1.0) / 2.0
    skew = np.array(
        [
            rotation[2, 1] - rotation[1, 2],
            rotation[0, 2] - rotation[2, 0],
            rotation[1, 0] - rotation[0, 1],
        ]
    )
    return math.atan2(float(np.linalg.norm(skew)) / 2.0, cosine)
