"""The properties of air that every pneumatic model here uses, written once.

Two models of a module's servo-positioner stay deliberately apart: the controller's own
(`modbot.motion.pneumatics`, derived from the catalogue at self-configuration) and the
world's plant (`modbot.world.kernel`, with the friction, leakage and laminar flow branch the
controller is not told). They must agree on the physics both assume — the gas, its
temperature, the exhaust pressure and the ISO 6358 reference density — so those live here.

`modbot.world.kernel` compiles these values into numba's on-disk cache, which only notices
edits to kernel.py itself: after changing a value here, delete the ``__pycache__`` of
``modbot/world`` (``tests/world/test_pneumatics.py`` fails on a stale cache).
"""

from __future__ import annotations

GAS_CONSTANT = 287.05
"""Specific gas constant of dry air, J/(kg·K)."""
TEMPERATURE = 293.15
"""Supply and chamber temperature, K (chambers treated as isothermal for the flow law)."""
ATMOSPHERE = 101_325.0
"""Absolute pressure of the exhaust, Pa."""
ISO_REFERENCE_DENSITY = 1.185
"""ρ0 of ISO 6358 / ISO 8778 (20 °C, 100 kPa, 65 % RH), kg/m³: scales a sonic conductance."""
