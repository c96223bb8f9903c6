"""A DGPIL-32-like actuator and a one-joint test bench for the kernel tests.

The actuator values are written here, from the datasheet and the issue, rather than read
from the shipped catalogue, so that each physics test states the numbers its expectation
is derived from.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from modbot.model import load_catalogue
from modbot.model.actuator import ActuatorSpec, FrictionSpec, SensorSpec, ValveSpec, bore_area
from modbot.world import kernel as col
from modbot.world.kernel import ATMOSPHERE, advance, centred_equilibrium_pressure, mobility_matrix
from modbot.world.parameters import actuator_row

LITRE_PER_S_BAR = 1e-3 / 1e5  # l/(s·bar) in m³/(s·Pa)


def dgpil32(**changes: object) -> ActuatorSpec:
    """A DGPIL-32 with an MPYE valve (C = 2.75 l/(s·bar), b = 0.3), 15 cm³ dead volumes."""
    values: dict[str, object] = {
        "kind": "pneumatic_linear",
        "effective_area": bore_area(0.032),
        "supply_pressure_pa": 6e5,
        "supply_pressure_range_pa": (4e5, 8e5),
        "dead_volume_a_m3": 15e-6,
        "dead_volume_b_m3": 15e-6,
        "cushioning_length": 0.020,
        "valve": ValveSpec(
            model="MPYE-5-1/8-HF",
            sonic_conductance_m3_per_s_pa=2.75 * LITRE_PER_S_BAR,
            critical_pressure_ratio=0.3,
            spool_time_constant_s=1.6e-3,
            overlap_fraction=0.02,
            leakage_fraction=0.005,
        ),
        "friction": FrictionSpec(static=40.0, coulomb=25.0, viscous=60.0, stribeck_velocity=0.01),
        "sensors": SensorSpec(position_resolution=1e-5),
        # supervision limits do not enter the physics: the shipped ones
        "supervision": load_catalogue().modules["linear-dgpil-32-300"].actuator.supervision,
    }
    values.update(changes)
    return ActuatorSpec.model_validate(values)


@dataclass
class OneJoint:
    """One actuator driving a rigid mass (or inertia) `inertia` under a constant load.

    `load` is the bias force b of M·q̈ = τ − b (m·g for a vertical joint, 0 horizontal).
    """

    spec: ActuatorSpec
    lower: float = 0.0
    upper: float = 0.3
    inertia: float = 4.0
    load: float = 0.0
    q: float = 0.15
    friction_scale: float = 1.0
    dt: float = 1e-4
    params: np.ndarray = field(init=False)
    state: np.ndarray = field(init=False)
    counters: np.ndarray = field(init=False)
    position: np.ndarray = field(init=False)
    velocity: np.ndarray = field(init=False)
    push_force: np.ndarray = field(init=False)
    push_steps: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.params = actuator_row(
            self.spec, self.lower, self.upper, self.spec.supply_pressure_pa, self.friction_scale
        )[None, :]
        rest = centred_equilibrium_pressure(
            self.params[0, col.CRITICAL_RATIO], self.params[0, col.SUPPLY_ABSOLUTE]
        )
        self.state = np.zeros((1, col.N_STATE))
        self.state[0, col.PRESSURE_A] = rest
        self.state[0, col.PRESSURE_B] = rest
        self.counters = np.zeros((1, col.N_COUNTERS), dtype=np.int64)
        self.position = np.array([self.q])
        self.velocity = np.zeros(1)
        self.push_force = np.zeros(1)
        self.push_steps = np.zeros(1, dtype=np.int64)

    def run(self, volts: float, duration: float) -> np.ndarray:
        """Hold `volts` for `duration`; rows of (t, q, q̇, pa, pb) (gauge) every step."""
        mass = np.array([[self.inertia]])
        mobility = mobility_matrix(self.params, mass, self.dt)
        command = np.array([volts])
        bias = np.array([self.load])
        steps = round(duration / self.dt)
        log = np.empty((steps, 5))
        for k in range(steps):
            advance(
                self.params,
                self.state,
                self.counters,
                self.position,
                self.velocity,
                command,
                self.push_force,
                self.push_steps,
                mass,
                mobility,
                bias,
                self.dt,
                1,
            )
            log[k] = (
                (k + 1) * self.dt,
                self.position[0],
                self.velocity[0],
                self.state[0, col.PRESSURE_A] - ATMOSPHERE,
                self.state[0, col.PRESSURE_B] - ATMOSPHERE,
            )
        return log

    def push(self, force: float, duration: float) -> None:
        self.push_force[0] = force
        self.push_steps[0] = round(duration / self.dt)

    @property
    def force(self) -> float:
        return float(
            self.spec.effective_area
            * (self.state[0, col.PRESSURE_A] - self.state[0, col.PRESSURE_B])
        )
