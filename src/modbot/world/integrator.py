"""The compiled 10 kHz loop: pneumatics of every joint plus the joint-space rigid body.

Why the rigid body is integrated here and not by MuJoCo at 10 kHz: one `mj_step` call from
Python costs more than the whole pneumatic sub-step, so stepping MuJoCo at the pneumatic
rate caps the real-time factor. Instead the world asks MuJoCo for the rigid-body terms of
the assembled robot — mass matrix M(q) and bias forces b(q, q̇) = C(q, q̇)·q̇ + g(q) — once
per rigid-body step (1 kHz by default) and this kernel sub-steps
M·q̈ = τ_pneumatic + τ_push − b − τ_friction with them frozen. The error of freezing is
second order in the rigid-body step and zero for a Cartesian robot (M constant, b = gravity);
`tests/world/test_coupling.py` measures it against MuJoCo stepping at 10 kHz.

Each sub-step: spool lag → chamber pressures (volumes from q, q̇) → free velocity from the
semi-implicit Euler step (viscous friction implicit) → projected Gauss–Seidel on the joint
constraints: Coulomb/Stribeck friction as an impulse bounded by F(|q̇|)·dt (a body whose
momentum friction can cancel within the step sticks exactly, so there is no chattering at
any rate) and the hard stops as one-sided velocity constraints that let the joint arrive
exactly at the stop and then hold it (a perfectly inelastic impact) → positions.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modbot.world.pneumatics import chamber_pressure_step, edge_opening, spool_target

# Columns of the per-joint parameter table (see `modbot.world.parameters`).
AREA = 0
LOWER = 1
UPPER = 2
DEAD_A = 3
DEAD_B = 4
CUSHION_LENGTH = 5
CUSHION_CONDUCTANCE = 6
CONDUCTANCE = 7
CRITICAL_RATIO = 8
SPOOL_TIME_CONSTANT = 9
OVERLAP = 10
LEAKAGE = 11
POLYTROPIC_IN = 12
POLYTROPIC_OUT = 13
POLYTROPIC_VOLUME = 14
FRICTION_STATIC = 15
FRICTION_COULOMB = 16
FRICTION_VISCOUS = 17
STRIBECK_VELOCITY = 18
SUPPLY_ABSOLUTE = 19
HIT_SPEED = 20
COMMAND_MIN = 21
COMMAND_CENTRE = 22
COMMAND_MAX = 23
N_PARAMETERS = 24

# Columns of the per-joint state table (pressures absolute, Pa).
SPOOL = 0
PRESSURE_A = 1
PRESSURE_B = 2
CONTACT = 3
IMPACT_SPEED_MAX = 4
N_STATE = 5

# Columns of the per-joint event counters.
HARD_STOP_HITS = 0
CUSHION_ENTRIES = 1
N_COUNTERS = 2

_GAUSS_SEIDEL_SWEEPS = 8
_IMPULSE_TOLERANCE = 1e-12
"""N·s: a sweep that changes no impulse by more than this has converged."""


@njit(cache=True)
def mobility_matrix(params: np.ndarray, mass_matrix: np.ndarray, dt: float) -> np.ndarray:
    """(M + dt·D)⁻¹, D the diagonal viscous friction: what the semi-implicit step needs.

    It changes only with M, so the world computes it once per rigid-body step. The matrix is
    symmetric positive definite, so Gauss–Jordan without pivoting is safe, and for n ≤ 6 it
    is several times cheaper than a LAPACK call.
    """
    n = mass_matrix.shape[0]
    work = mass_matrix.copy()
    inverse = np.eye(n)
    for i in range(n):
        work[i, i] += dt * params[i, FRICTION_VISCOUS]
    for i in range(n):
        pivot = 1.0 / work[i, i]
        for j in range(n):
            work[i, j] *= pivot
            inverse[i, j] *= pivot
        for k in range(n):
            if k != i:
                factor = work[k, i]
                if factor != 0.0:
                    for j in range(n):
                        work[k, j] -= factor * work[i, j]
                        inverse[k, j] -= factor * inverse[i, j]
    return inverse


@njit(cache=True)
def first_command_outside(volts: np.ndarray, params: np.ndarray) -> int:
    """Index of the first valve command outside its valve's range (or NaN), else −1."""
    for i in range(volts.shape[0]):
        if not params[i, COMMAND_MIN] <= volts[i] <= params[i, COMMAND_MAX]:
            return i
    return -1


@njit(cache=True)
def _pneumatic_substep(
    p: np.ndarray, s: np.ndarray, target: float, spool_decay: float, q: float, qd: float, dt: float
) -> float:
    """Advance spool and chambers of one joint by dt; return the piston force A·(pa − pb)."""
    spool = target + (s[SPOOL] - target) * spool_decay
    s[SPOOL] = spool
    area = p[AREA]
    c = p[CONDUCTANCE]
    overlap = p[OVERLAP]
    leakage = p[LEAKAGE]
    from_lower = q - p[LOWER]
    from_upper = p[UPPER] - q
    throttle_a = p[CUSHION_CONDUCTANCE] if from_lower < p[CUSHION_LENGTH] else 0.0
    throttle_b = p[CUSHION_CONDUCTANCE] if from_upper < p[CUSHION_LENGTH] else 0.0
    s[PRESSURE_A] = chamber_pressure_step(
        s[PRESSURE_A],
        dt,
        p[DEAD_A] + area * max(from_lower, 0.0),
        area * qd,
        c * edge_opening(spool, overlap, leakage),
        c * edge_opening(-spool, overlap, leakage),
        throttle_a,
        p[CRITICAL_RATIO],
        p[SUPPLY_ABSOLUTE],
        p[POLYTROPIC_IN],
        p[POLYTROPIC_OUT],
        p[POLYTROPIC_VOLUME],
    )
    s[PRESSURE_B] = chamber_pressure_step(
        s[PRESSURE_B],
        dt,
        p[DEAD_B] + area * max(from_upper, 0.0),
        -area * qd,
        c * edge_opening(-spool, overlap, leakage),
        c * edge_opening(spool, overlap, leakage),
        throttle_b,
        p[CRITICAL_RATIO],
        p[SUPPLY_ABSOLUTE],
        p[POLYTROPIC_IN],
        p[POLYTROPIC_OUT],
        p[POLYTROPIC_VOLUME],
    )
    return area * (s[PRESSURE_A] - s[PRESSURE_B])


@njit(cache=True)
def valve_targets(
    params: np.ndarray, volts: np.ndarray, dt: float, target: np.ndarray, decay: np.ndarray
) -> None:
    """Spool target of each held voltage and the spool lag's decay factor over one step dt."""
    for i in range(volts.shape[0]):
        p = params[i]
        target[i] = spool_target(volts[i], p[COMMAND_MIN], p[COMMAND_CENTRE], p[COMMAND_MAX])
        decay[i] = math.exp(-dt / p[SPOOL_TIME_CONSTANT])


@njit(cache=True)
def pneumatic_step(
    params: np.ndarray,
    state: np.ndarray,
    target: np.ndarray,
    decay: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    dt: float,
    force: np.ndarray,
) -> None:
    """Advance every joint's spool and chambers by dt at (q, q̇); write A·(pa − pb) to `force`."""
    for i in range(q.shape[0]):
        force[i] = _pneumatic_substep(params[i], state[i], target[i], decay[i], q[i], qd[i], dt)


@njit(cache=True)
def _friction_bound(p: np.ndarray, speed: float) -> float:
    """Largest dry-friction force at this sliding speed: Stribeck curve from static to Coulomb."""
    ratio = speed / p[STRIBECK_VELOCITY]
    return p[FRICTION_COULOMB] + (p[FRICTION_STATIC] - p[FRICTION_COULOMB]) * math.exp(
        -ratio * ratio
    )


@njit(cache=True)
def advance(
    params: np.ndarray,
    state: np.ndarray,
    counters: np.ndarray,
    q: np.ndarray,
    qd: np.ndarray,
    volts: np.ndarray,
    push_force: np.ndarray,
    push_steps: np.ndarray,
    mass_matrix: np.ndarray,
    mobility: np.ndarray,
    bias: np.ndarray,
    dt: float,
    n_steps: int,
) -> None:
    """Integrate every joint `n_steps` sub-steps of `dt` with M and b frozen (all in place).

    `mobility` is (M + dt·D)⁻¹ with D the diagonal viscous friction (see `mobility_matrix`).
    """
    n = q.shape[0]
    force = np.zeros(n)
    momentum = np.zeros(n)
    v = np.zeros(n)
    bound = np.zeros(n)
    friction_impulse = np.zeros(n)
    stop_impulse = np.zeros(n)
    target = np.zeros(n)
    decay = np.zeros(n)
    valve_targets(params, volts, dt, target, decay)
    for _ in range(n_steps):
        pneumatic_step(params, state, target, decay, q, qd, dt, force)
        for i in range(n):
            force[i] -= bias[i]
            if push_steps[i] > 0:
                force[i] += push_force[i]
                push_steps[i] -= 1
            bound[i] = dt * _friction_bound(params[i], abs(qd[i]))
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += mass_matrix[i, j] * qd[j]
            momentum[i] = acc + dt * force[i]
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += mobility[i, j] * momentum[j]
            v[i] = acc
            friction_impulse[i] = 0.0
            stop_impulse[i] = 0.0
        for _sweep in range(_GAUSS_SEIDEL_SWEEPS):
            largest = 0.0
            for i in range(n):
                w = mobility[i, i]
                new = min(bound[i], max(-bound[i], friction_impulse[i] - v[i] / w))
                delta = new - friction_impulse[i]
                friction_impulse[i] = new
                if delta != 0.0:
                    largest = max(largest, abs(delta))
                    for j in range(n):
                        v[j] += mobility[j, i] * delta
                # One stop at a time can be reached within a step: the nearer one.
                lower_gap = q[i] - params[i, LOWER]
                upper_gap = params[i, UPPER] - q[i]
                if lower_gap <= upper_gap:
                    new = max(0.0, stop_impulse[i] + (-lower_gap / dt - v[i]) / w)
                else:
                    new = min(0.0, stop_impulse[i] + (upper_gap / dt - v[i]) / w)
                delta = new - stop_impulse[i]
                stop_impulse[i] = new
                if delta != 0.0:
                    largest = max(largest, abs(delta))
                    for j in range(n):
                        v[j] += mobility[j, i] * delta
            if largest <= _IMPULSE_TOLERANCE:
                break
        for i in range(n):
            p = params[i]
            q_old = q[i]
            contact = 0.0
            if stop_impulse[i] > 0.0:
                contact = -1.0
            elif stop_impulse[i] < 0.0:
                contact = 1.0
            if contact != 0.0 and state[i, CONTACT] != contact:
                speed = abs(qd[i])
                if speed >= p[HIT_SPEED]:
                    counters[i, HARD_STOP_HITS] += 1
                state[i, IMPACT_SPEED_MAX] = max(state[i, IMPACT_SPEED_MAX], speed)
            state[i, CONTACT] = contact
            if contact == 0.0:
                q[i] = min(p[UPPER], max(p[LOWER], q_old + dt * v[i]))
            else:
                # The binding stop constraint lands the joint exactly on the stop.
                q[i] = p[LOWER] if contact < 0.0 else p[UPPER]
                v[i] = (q[i] - q_old) / dt
            qd[i] = v[i]
            zone = p[CUSHION_LENGTH]
            if zone > 0.0 and (
                (q_old - p[LOWER] >= zone > q[i] - p[LOWER])
                or (p[UPPER] - q_old >= zone > p[UPPER] - q[i])
            ):
                counters[i, CUSHION_ENTRIES] += 1
