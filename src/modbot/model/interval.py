"""A guaranteed bound of where a chain's tool point can be, in time linear in the joints.

Enumerating the corners of the joint-range box costs 2ⁿ forward kinematics (a 24-module chain
would need 16 million); this instead carries an axis-aligned box of possible tool-point
positions from the tip to the base, one joint at a time, so every step is a few arithmetic
operations. Each step bounds its image exactly, so the result contains every reachable
point; the boxes' corners do not all move together, so the bound is larger than the
workspace (the usual "wrapping" of interval arithmetic), more so for long rotary chains.

The chain is as the kernels take it (`modbot.model.kernels.forward`):
T = Π_i placement_i · motion_i(q_i) · tool, where motion_i translates along (P) or turns
about (R) the z axis.
"""

from __future__ import annotations

import math

import numpy as np

from modbot.model import kernels
from modbot.model.transforms import Matrix


def tool_point_box(
    placements: Matrix, kinds: Matrix, tool: Matrix, lower: Matrix, upper: Matrix
) -> tuple[Matrix, Matrix]:
    """Lower and upper corners (3,) of a box containing the tool point for every q with
    lower ≤ q ≤ upper, in base coordinates."""
    low = np.array(tool[:3, 3], dtype=float)
    high = low.copy()
    for i in range(len(kinds) - 1, -1, -1):
        if kinds[i] == kernels.PRISMATIC:
            low[2] += lower[i]
            high[2] += upper[i]
        else:
            low, high = _turned_about_z(low, high, float(lower[i]), float(upper[i]))
        low, high = _transformed(placements[i], low, high)
    return low, high


def _transformed(transform: Matrix, low: Matrix, high: Matrix) -> tuple[Matrix, Matrix]:
    """The exact bounding box of a box's image under a rigid transform."""
    centre = 0.5 * (low + high)
    half = 0.5 * (high - low)
    rotation = transform[:3, :3]
    moved = rotation @ centre + transform[:3, 3]
    reach = np.abs(rotation) @ half
    return moved - reach, moved + reach


def _turned_about_z(
    low: Matrix, high: Matrix, first: float, last: float
) -> tuple[Matrix, Matrix]:
    """The bounding box of a box turned about z by every angle in [first, last].

    For one point at polar (r, φ), x = r·cos(φ + θ) and y = r·sin(φ + θ); over a box the
    extremes of these linear functions are at its corners, so the x and y ranges are those
    of the four xy corners, each over the angle interval. z does not change.
    """
    new_low = low.copy()
    new_high = high.copy()
    xs: list[float] = []
    ys: list[float] = []
    for x in (low[0], high[0]):
        for y in (low[1], high[1]):
            radius = math.hypot(x, y)
            phase = math.atan2(y, x)
            c_low, c_high = _cos_range(phase + first, phase + last)
            s_low, s_high = _cos_range(phase + first - math.pi / 2, phase + last - math.pi / 2)
            xs += [radius * c_low, radius * c_high]
            ys += [radius * s_low, radius * s_high]
    new_low[0], new_high[0] = min(xs), max(xs)
    new_low[1], new_high[1] = min(ys), max(ys)
    return new_low, new_high


def _cos_range(start: float, end: float) -> tuple[float, float]:
    """The least and greatest cos(a) for a in [start, end]."""
    if end - start >= 2 * math.pi:
        return -1.0, 1.0
    values = [math.cos(start), math.cos(end)]
    # Interior extremes: cos is 1 at 2kπ and -1 at (2k+1)π.
    first_peak = math.ceil(start / math.pi)
    for k in range(first_peak, math.floor(end / math.pi) + 1):
        values.append(1.0 if k % 2 == 0 else -1.0)
    return min(values), max(values)
