"""PVA state feedback (Annex A.2): position, velocity and acceleration gains by pole placement.

On the third-order model b0/(s(s² + a2·s + a1)) the three gains place all three closed-loop
poles. The model's inverse applied to the reference (jerk, acceleration and velocity) is added
as feed-forward, so the loop only has to correct what the model does not predict.
"""

from __future__ import annotations

from modbot.motion.controllers.base import JointController
from modbot.motion.gains import Gains, PvaGains
from modbot.motion.signals import JointEstimate, JointMeasurement, JointReference


class PvaController(JointController):
    kind = "pva"

    def _apply_gains(self, gains: Gains) -> None:
        assert isinstance(gains, PvaGains)
        self._kp = gains.kp
        self._kv = gains.kv
        self._ka = gains.ka
        plant = self.model.third_order()
        self._inverse_b0 = 1.0 / plant.b0
        self._a1 = plant.a1
        self._a2 = plant.a2

    def _reset_law(self, position: float) -> None:
        """PVA keeps no memory beyond the state estimator."""

    def _command(
        self,
        reference: JointReference,
        estimate: JointEstimate,
        measurement: JointMeasurement,
        dt: float,
    ) -> float:
        feed_forward = (
            reference.jerk + self._a2 * reference.acceleration + self._a1 * reference.velocity
        ) * self._inverse_b0
        offset = (
            feed_forward
            + self._kp * (reference.position - estimate.position)
            + self._kv * (reference.velocity - estimate.velocity)
            + self._ka * (reference.acceleration - estimate.acceleration)
        )
        return self._centre + self._past_overlap(offset)
