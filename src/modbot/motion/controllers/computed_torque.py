"""Computed torque (Slotine–Li, as adapted to pneumatic arms by Bobrow & McDonell and Sarmanho).

Outer loop, per joint (seed eq. 4.12): τd = H·q̈r + C·q̇r + g − KD·s + F̂(q̇r), with
q̇r = q̇d − λ·q̃, s = q̇ − q̇r, q̃ = q − qd. The planner sends [H·q̈d + C·q̇d + g] along the
desired motion (`force_ff`) and H_ii (`inertia`), so the module adds only its own correction
H_ii·(q̈r − q̈d); for the Cartesian robot H is constant and diagonal and C = 0, so this split is
exact, for others it neglects the cross terms of the error (the feed-forward stays exact).
F̂ is the catalogue friction evaluated at q̇r: during motion it cancels friction along the
path, at rest (q̇r = −λ·q̃) it pushes against the remaining position error.

Inner loop: the actuator force f = A·(pa − pb) is measured by the two pressure sensors, and
the valve is set so that d(f − τd)/dt = −Ka·(f − τd), by inverting the chamber model.
"""

from __future__ import annotations

from modbot.motion.controllers.base import JointController
from modbot.motion.gains import ComputedTorqueGains, Gains
from modbot.motion.signals import JointEstimate, JointMeasurement, JointReference


class ComputedTorqueController(JointController):
    kind = "ct"

    def _apply_gains(self, gains: Gains) -> None:
        assert isinstance(gains, ComputedTorqueGains)
        self._kd = gains.kd
        self._lam = gains.lam
        self._ka = gains.ka
        self._friction_gain = gains.friction_compensation
        self._friction_smoothing = gains.friction_smoothing

    def _reset_law(self, position: float) -> None:
        self.last_force_demand = 0.0

    def _command(
        self,
        reference: JointReference,
        estimate: JointEstimate,
        measurement: JointMeasurement,
        dt: float,
    ) -> float:
        model = self.model
        inertia = reference.inertia if reference.inertia > 0.0 else model.inertia
        lam = self._lam
        kd = self._kd
        error = estimate.position - reference.position
        error_rate = estimate.velocity - reference.velocity
        error_acceleration = estimate.acceleration - reference.acceleration
        reference_velocity = reference.velocity - lam * error
        sliding = error_rate + lam * error
        demand = (
            reference.force_ff
            - inertia * lam * error_rate
            - kd * sliding
            + self._friction_gain * model.friction(reference_velocity, self._friction_smoothing)
        )
        # dτd/dt along the motion: the feed-forward's rate plus the feedback terms' rates.
        demand_rate = (
            inertia * reference.jerk
            - inertia * lam * error_acceleration
            - kd * (error_acceleration + lam * error_rate)
        )
        force = model.area * (measurement.pressure_a - measurement.pressure_b)
        self.last_force_demand = demand
        return model.valve_command(
            demand_rate - self._ka * (force - demand),
            estimate.position,
            estimate.velocity,
            measurement.pressure_a,
            measurement.pressure_b,
        )
