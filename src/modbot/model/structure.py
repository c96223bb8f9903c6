"""Which classical geometry a chain is, from its joint types and how its axes lie.

Joint types alone do not decide it: three prismatic modules whose axes are not mutually
perpendicular (one pin flipped, say) are not a Cartesian robot. So each class checks the
axis directions at q = 0 as well:

* cartesian — P P P, axes mutually perpendicular;
* cylindrical — R P P, axis 2 parallel to axis 1, axis 3 perpendicular to it;
* scara — R R P, all three axes parallel;
* articulated — R R R (…), axis 2 perpendicular to axis 1, axis 3 parallel to axis 2;
* generic — anything else (still fully modelled, solved numerically).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from modbot.model.transforms import Matrix

GEOMETRIES = ("cartesian", "cylindrical", "scara", "articulated", "generic")
_TOLERANCE = 1e-6


def _parallel(u: Matrix, v: Matrix) -> bool:
    return bool(np.linalg.norm(np.cross(u, v)) < _TOLERANCE)


def _perpendicular(u: Matrix, v: Matrix) -> bool:
    return bool(abs(float(u @ v)) < _TOLERANCE)


def classify(joint_types: Sequence[str], axes: Sequence[Matrix]) -> str:
    """The geometry name for these joint types and axis directions (base frame, q = 0)."""
    kinds = "".join(joint_types)
    if len(kinds) >= 3:
        a, b, c = axes[0], axes[1], axes[2]
        if kinds == "PPP" and all(
            _perpendicular(u, v) for u, v in ((a, b), (b, c), (a, c))
        ):
            return "cartesian"
        if kinds == "RPP" and _parallel(a, b) and _perpendicular(b, c):
            return "cylindrical"
        if kinds == "RRP" and _parallel(a, b) and _parallel(b, c):
            return "scara"
        if kinds.startswith("RRR") and _perpendicular(a, b) and _parallel(b, c):
            return "articulated"
    return "generic"
