"""What a module's sensors report: quantised like the hardware's converters, noisy on request.

The controller must see what the real module would see: an absolute position sensor with a
fixed resolution (DGPIL: 0.01 mm), two 12-bit pressure channels over the sensor range and
a 12-bit accelerometer. Noise, when asked for, is Gaussian with a standard deviation of
`noise_lsb` counts, added before quantisation (as thermal noise on an ADC input is), from a
seeded generator so that a run is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from modbot.model.actuator import SensorSpec

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SensorReading:
    """One sample of every joint's sensors, arrays of shape (n,), taken at `time` (s).

    position: m (or rad); pressure_a, pressure_b: gauge Pa of chambers A (the one that
    pushes toward +q) and B; acceleration: m/s² (or rad/s²) along the joint axis.
    """

    time: float
    position: FloatArray
    pressure_a: FloatArray
    pressure_b: FloatArray
    acceleration: FloatArray


class Quantiser:
    """The converters of all joints: a (6, n) table of resolutions and code ranges.

    Rows: position lsb, pressure low end, pressure lsb, top pressure code, acceleration
    lsb, half the acceleration codes. Pressure codes are unsigned 0..2^bits−1 over the
    sensor range; acceleration codes are signed, so that zero is exactly representable.
    """

    def __init__(self, sensors: list[SensorSpec]) -> None:
        low = np.array([s.pressure_range_pa[0] for s in sensors])
        high = np.array([s.pressure_range_pa[1] for s in sensors])
        pressure_codes = np.array([2.0**s.pressure_bits - 1.0 for s in sensors])
        acceleration_half = np.array([2.0 ** (s.acceleration_bits - 1) for s in sensors])
        self.table = np.array(
            [
                [s.position_resolution for s in sensors],
                low,
                (high - low) / pressure_codes,
                pressure_codes,
                np.array([s.acceleration_range for s in sensors]) / acceleration_half,
                acceleration_half,
            ]
        )

    def sample(
        self,
        time: float,
        position: FloatArray,
        pressure_a: FloatArray,
        pressure_b: FloatArray,
        acceleration: FloatArray,
        noise: FloatArray | None,
    ) -> SensorReading:
        """Quantise true values (pressures gauge), with `noise` — a (4, n) array in counts for
        the four channels in that order — added first, or none. Readings beyond a
        converter's range stick at its end code, as a saturated ADC does."""
        codes = _quantise(
            self.table,
            position,
            pressure_a,
            pressure_b,
            acceleration,
            _NO_NOISE if noise is None else noise,
        )
        return SensorReading(time, codes[0], codes[1], codes[2], codes[3])


_NO_NOISE = np.zeros((4, 0))


@njit(cache=True)
def _quantise(
    table: np.ndarray,
    position: np.ndarray,
    pressure_a: np.ndarray,
    pressure_b: np.ndarray,
    acceleration: np.ndarray,
    noise: np.ndarray,
) -> np.ndarray:
    n = position.shape[0]
    noisy = noise.shape[1] == n
    out = np.empty((4, n))
    for i in range(n):
        e0 = noise[0, i] if noisy else 0.0
        e1 = noise[1, i] if noisy else 0.0
        e2 = noise[2, i] if noisy else 0.0
        e3 = noise[3, i] if noisy else 0.0
        position_lsb = table[0, i]
        low = table[1, i]
        pressure_lsb = table[2, i]
        top = table[3, i]
        acceleration_lsb = table[4, i]
        half = table[5, i]
        out[0, i] = np.rint(position[i] / position_lsb + e0) * position_lsb
        code = np.rint((pressure_a[i] - low) / pressure_lsb + e1)
        out[1, i] = low + min(top, max(0.0, code)) * pressure_lsb
        code = np.rint((pressure_b[i] - low) / pressure_lsb + e2)
        out[2, i] = low + min(top, max(0.0, code)) * pressure_lsb
        code = np.rint(acceleration[i] / acceleration_lsb + e3)
        out[3, i] = min(half - 1.0, max(-half, code)) * acceleration_lsb
    return out
