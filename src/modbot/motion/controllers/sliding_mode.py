"""Sliding-mode control with a boundary layer (thesis Annex A.3, Fig. 3.16; docs/architecture.md).

The surface S = c3·ë + c2·ė + c1·e (e = q − qd) makes the error decay as ë + (c2/c3)·ė +
(c1/c3)·e = 0 once S = 0. The law cancels the third-order model's dynamics and pushes S to
zero at rate η; inside the boundary layer |S| < φ the switching term sat(S/φ) is linear, which
removes the chattering that sgn(S) causes on a real valve.
"""

from __future__ import annotations

from modbot.motion.controllers.base import JointController
from modbot.motion.gains import Gains, SlidingModeGains
from modbot.motion.signals import JointEstimate, JointMeasurement, JointReference


class SlidingModeController(JointController):
    kind = "smc"

    def _apply_gains(self, gains: Gains) -> None:
        assert isinstance(gains, SlidingModeGains)
        self._c1 = gains.c1
        self._c2 = gains.c2
        self._c3 = gains.c3
        self._eta = gains.eta
        self._inverse_phi = 1.0 / gains.phi
        plant = self.model.third_order()
        self._inverse_b0 = 1.0 / plant.b0
        self._a1 = plant.a1
        self._a2 = plant.a2

    def _reset_law(self, position: float) -> None:
        """Sliding mode keeps no memory beyond the state estimator."""

    def _command(
        self,
        reference: JointReference,
        estimate: JointEstimate,
        measurement: JointMeasurement,
        dt: float,
    ) -> float:
        e = estimate.position - reference.position
        de = estimate.velocity - reference.velocity
        dde = estimate.acceleration - reference.acceleration
        c3 = self._c3
        surface = c3 * dde + self._c2 * de + self._c1 * e
        switching = min(max(surface * self._inverse_phi, -1.0), 1.0)
        # Ṡ = c3·(−a2·ÿ − a1·ẏ + b0·u − y⃛d) + c2·ë + c1·ė  set to  −η·sat(S/φ).
        offset = (
            (
                c3
                * (self._a2 * estimate.acceleration + self._a1 * estimate.velocity + reference.jerk)
                - self._c2 * dde
                - self._c1 * de
                - self._eta * switching
            )
            * self._inverse_b0
            / c3
        )
        return self._centre + self._past_overlap(offset)
