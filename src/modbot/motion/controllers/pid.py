"""PID position control (thesis Annex A.1, docs/architecture.md): the industrial baseline.

The derivative acts on the error through a first-order filter (a raw difference of a position
quantised to 0.01 mm at 1 kHz is 10 mm/s steps of noise). The integral is clamped and frozen
while the valve is saturated in the direction it pushes, so it does not wind up during a
large move and overshoot afterwards.
"""

from __future__ import annotations

from modbot.motion.controllers.base import JointController
from modbot.motion.gains import Gains, PidGains
from modbot.motion.signals import JointEstimate, JointMeasurement, JointReference


class PidController(JointController):
    kind = "pid"

    def _apply_gains(self, gains: Gains) -> None:
        assert isinstance(gains, PidGains)
        self._kp = gains.kp
        self._ki = gains.ki
        self._kd = gains.kd
        self._tf = gains.derivative_filter_s
        self._integral_limit = gains.integral_limit_v

    def _reset_law(self, position: float) -> None:
        self._integral_v = 0.0
        self._derivative = 0.0
        self._previous_error: float | None = None

    def _command(
        self,
        reference: JointReference,
        estimate: JointEstimate,
        measurement: JointMeasurement,
        dt: float,
    ) -> float:
        error = reference.position - measurement.position
        previous = self._previous_error
        if previous is not None:
            raw = (error - previous) / dt
            self._derivative += (raw - self._derivative) * (dt / (self._tf + dt))
        self._previous_error = error
        proportional = self._kp * error + self._kd * self._derivative
        integral = self._integral_v + self._ki * error * dt
        limit = self._integral_limit
        integral = min(max(integral, -limit), limit)
        offset, saturated = self._saturate_offset(self._past_overlap(proportional + integral))
        # Anti-windup: only integrate when doing so does not push further into saturation.
        if not saturated or (integral - self._integral_v) * offset < 0.0:
            self._integral_v = integral
        return self._centre + offset
