"""Compiled kinematics of a serial chain: forward kinematics, Jacobian and iterative IK.

A chain is three arrays: ``placements`` (n, 4, 4), each joint's frame in the previous joint's
moving frame at q = 0; ``kinds`` (n,), 0 for revolute, 1 for prismatic, the joint moving about
or along its frame's z axis; and ``tool`` (4, 4), the tool frame in the last moving frame.
The IK loop runs here, compiled by numba, because per-call Python overhead would otherwise
dominate a 6-DOF solve; these functions hold no state between calls.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

REVOLUTE = 0
PRISMATIC = 1
NEWTON = 0
DLS = 1


@njit(cache=True)
def _compose(a, b):  # type: ignore[no-untyped-def]
    out = np.empty((4, 4))
    for i in range(3):
        for j in range(4):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]
        out[i, 3] += a[i, 3]
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0
    return out


@njit(cache=True)
def _move(frame, kind, value):  # type: ignore[no-untyped-def]
    """frame · motion(kind, value) for a joint along/about the frame's z axis."""
    out = frame.copy()
    if kind == PRISMATIC:
        for i in range(3):
            out[i, 3] = frame[i, 3] + frame[i, 2] * value
    else:
        c = math.cos(value)
        s = math.sin(value)
        for i in range(3):
            x = frame[i, 0]
            y = frame[i, 1]
            out[i, 0] = c * x + s * y
            out[i, 1] = -s * x + c * y
    return out


@njit(cache=True)
def link_frames(placements, kinds, tool, q):  # type: ignore[no-untyped-def]
    """(n + 1, 4, 4): every joint's moving frame, then the tool, in the base frame."""
    n = kinds.shape[0]
    frames = np.empty((n + 1, 4, 4))
    current = np.eye(4)
    for i in range(n):
        current = _move(_compose(current, placements[i]), kinds[i], q[i])
        frames[i] = current
    frames[n] = _compose(current, tool)
    return frames


@njit(cache=True)
def forward(placements, kinds, tool, q):  # type: ignore[no-untyped-def]
    n = kinds.shape[0]
    current = np.eye(4)
    for i in range(n):
        current = _move(_compose(current, placements[i]), kinds[i], q[i])
    return _compose(current, tool)


@njit(cache=True)
def _pose_and_jacobian(placements, kinds, tool, q):  # type: ignore[no-untyped-def]
    n = kinds.shape[0]
    axes = np.empty((n, 3))
    origins = np.empty((n, 3))
    current = np.eye(4)
    for i in range(n):
        current = _move(_compose(current, placements[i]), kinds[i], q[i])
        for k in range(3):
            axes[i, k] = current[k, 2]
            origins[i, k] = current[k, 3]
    end = _compose(current, tool)
    jacobian = np.zeros((6, n))
    for i in range(n):
        if kinds[i] == PRISMATIC:
            for k in range(3):
                jacobian[k, i] = axes[i, k]
        else:
            rx = end[0, 3] - origins[i, 0]
            ry = end[1, 3] - origins[i, 1]
            rz = end[2, 3] - origins[i, 2]
            jacobian[0, i] = axes[i, 1] * rz - axes[i, 2] * ry
            jacobian[1, i] = axes[i, 2] * rx - axes[i, 0] * rz
            jacobian[2, i] = axes[i, 0] * ry - axes[i, 1] * rx
            for k in range(3):
                jacobian[3 + k, i] = axes[i, k]
    return end, jacobian


@njit(cache=True)
def jacobian(placements, kinds, tool, q):  # type: ignore[no-untyped-def]
    """Geometric Jacobian (6, n) at the tool point, rows [linear; angular], base frame."""
    return _pose_and_jacobian(placements, kinds, tool, q)[1]


@njit(cache=True)
def _rotation_error(target, current):  # type: ignore[no-untyped-def]
    """Axis-angle vector ω (base frame) with exp(ω) · R_current = R_target."""
    r = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            r[i, j] = (target[i, 0] * current[j, 0] + target[i, 1] * current[j, 1]
                       + target[i, 2] * current[j, 2])
    vee = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    sine = 0.5 * math.sqrt(vee[0] ** 2 + vee[1] ** 2 + vee[2] ** 2)
    cosine = 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)
    angle = math.atan2(sine, cosine)
    if sine > 1e-6:
        return vee * (angle / (2.0 * sine))
    if cosine > 0.0:
        return 0.5 * vee
    # Near π: the axis is the column of R + I with the largest norm.
    best = 0
    for k in range(3):
        if r[k, k] > r[best, best]:
            best = k
    axis = np.empty(3)
    for k in range(3):
        axis[k] = r[k, best] + (1.0 if k == best else 0.0)
    axis /= math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    return axis * angle


@njit(cache=True)
def _residual(target, end, position_only):  # type: ignore[no-untyped-def]
    size = 3 if position_only else 6
    error = np.empty(size)
    for k in range(3):
        error[k] = target[k, 3] - end[k, 3]
    if not position_only:
        error[3:] = _rotation_error(target, end)
    return error


@njit(cache=True)
def _norms(error):  # type: ignore[no-untyped-def]
    position = math.sqrt(error[0] ** 2 + error[1] ** 2 + error[2] ** 2)
    rotation = 0.0
    if error.shape[0] == 6:
        rotation = math.sqrt(error[3] ** 2 + error[4] ** 2 + error[5] ** 2)
    return position, rotation


@njit(cache=True)
def solve(placements, kinds, tool, target, position_only, starts, lower, upper,  # type: ignore[no-untyped-def]
          tolerance, rotation_tolerance, max_iterations, method):
    """Iterate from each start in turn until one converges within the joint limits.

    NEWTON is the seed's Newton–Raphson step q ← q + pinv(J)·e; DLS is damped least squares
    with the error-dependent damping of Sugihara (2011), robust near singularities. Each
    step is clipped to the joint limits; an attempt that stops moving gives way to the next
    start. Returns (q, converged, iterations, position error, rotation error) of the
    converged solution or of the best attempt.
    """
    n = kinds.shape[0]
    best_q = starts[0].copy()
    best_cost = np.inf
    best_position = np.inf
    best_rotation = np.inf
    iterations = 0
    for attempt in range(starts.shape[0]):
        q = starts[attempt].copy()
        for k in range(n):
            q[k] = min(max(q[k], lower[k]), upper[k])
        for step_index in range(max_iterations + 1):
            end, full = _pose_and_jacobian(placements, kinds, tool, q)
            error = _residual(target, end, position_only)
            position, rotation = _norms(error)
            if position + rotation < best_cost:
                best_cost = position + rotation
                best_q[:] = q
                best_position = position
                best_rotation = rotation
            if position <= tolerance and rotation <= rotation_tolerance:
                return best_q, True, iterations, best_position, best_rotation
            if step_index == max_iterations:
                break
            iterations += 1
            jac = np.ascontiguousarray(full[: error.shape[0]])
            if method == NEWTON:
                step = np.linalg.pinv(jac) @ error
            else:
                normal = jac.T @ jac
                damping = 0.5 * (error @ error) + 1e-9
                for k in range(n):
                    normal[k, k] += damping
                step = np.linalg.solve(normal, jac.T @ error)
            moved = 0.0
            for k in range(n):
                updated = min(max(q[k] + step[k], lower[k]), upper[k])
                moved += (updated - q[k]) ** 2
                q[k] = updated
            if moved < 1e-28:
                break
    return best_q, False, iterations, best_position, best_rotation
