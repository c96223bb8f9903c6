"""A linear third-order servo-positioner: the plant the PVA and sliding-mode laws are designed on.

M·ÿ = f − B·ẏ − load, ḟ = M·(b0·u − a1·ẏ), with u the valve volts from centre: exactly
b0/(s(s² + a2·s + a1)) with a2 = B/M. Pressures are reported as p0 ± f/(2A) so the force a
controller computes from them is f. Integrated with a fine RK4 step so its own error is far
below what the tests measure.
"""

from __future__ import annotations

import numpy as np

from modbot.motion import PneumaticJointModel, ThirdOrderModel


class LinearPlant:
    def __init__(self, model: PneumaticJointModel, plant: ThirdOrderModel, load: float = 0.0):
        self.mass = model.inertia
        self.area = model.area
        self.plant = plant
        self.load = load
        self.centre = model.actuator.valve.command_centre_v
        self.state = np.zeros(3)  # y, ẏ, f

    def reset(self, position: float) -> None:
        self.state = np.array([position, 0.0, self.load])

    def _rate(self, x: np.ndarray, u: float) -> np.ndarray:
        _y, v, f = x
        m, p = self.mass, self.plant
        return np.array([v, (f - p.a2 * m * v - self.load) / m, m * (p.b0 * u - p.a1 * v)])

    def step(self, volts: float, duration: float, substeps: int = 10) -> None:
        u = volts - self.centre
        h = duration / substeps
        x = self.state
        for _ in range(substeps):
            k1 = self._rate(x, u)
            k2 = self._rate(x + 0.5 * h * k1, u)
            k3 = self._rate(x + 0.5 * h * k2, u)
            k4 = self._rate(x + h * k3, u)
            x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.state = x

    @property
    def acceleration(self) -> float:
        return float(self._rate(self.state, 0.0)[1])

    def pressures(self) -> tuple[float, float]:
        f = self.state[2]
        return 3e5 + f / (2 * self.area), 3e5 - f / (2 * self.area)
