"""The straightforward coupling the world's scheme is measured against.

MuJoCo integrates the rigid body at the pneumatic rate itself (`mj_step` every 0.1 ms) and
the same compiled pneumatics feed it A·(pa − pb) before every step. It is exact as far as
the coupling goes and slow (one Python→MuJoCo call per pneumatic step): the tests use it to
bound the error of freezing M and b over a rigid-body step, the benchmark to show what that
buys. Friction and the world's own hard stops are not part of it, so it only applies to a
frictionless world moving clear of its stops.
"""

from __future__ import annotations

import mujoco
import numpy as np

from modbot.world.kernel import pneumatic_step, valve_targets
from modbot.world.parameters import WorldConfigurationError
from modbot.world.sensors import FloatArray
from modbot.world.simulated_world import SimulatedWorld


class NaiveCoupling:
    """A copy of `world`'s present state, advanced by MuJoCo at the pneumatic rate."""

    def __init__(self, world: SimulatedWorld) -> None:
        if world.friction_scale != 0.0:
            raise WorldConfigurationError(
                "the naive coupling models no friction; build the world with friction_scale=0"
            )
        self._model = mujoco.MjModel.from_xml_string(world.mjcf)
        self._data = mujoco.MjData(self._model)
        q, qd = world.joint_state()
        self._data.qpos[:] = q
        self._data.qvel[:] = qd
        self._params, self._state = world.kernel_tables()
        self._dt = world.pneumatic_step_s
        self._steps = 0
        n = world.n
        self._force = np.zeros(n)
        self._target = np.zeros(n)
        self._decay = np.zeros(n)

    @property
    def time(self) -> float:
        return self._steps * self._dt

    def step(self, valve_commands_v: FloatArray, duration_s: float = 0.001) -> None:
        """Hold the valve voltages for `duration_s` (a whole number of pneumatic steps)."""
        volts = np.asarray(valve_commands_v, dtype=float)
        valve_targets(self._params, volts, self._dt, self._target, self._decay)
        model, data = self._model, self._data
        for _ in range(round(duration_s / self._dt)):
            pneumatic_step(
                self._params,
                self._state,
                self._target,
                self._decay,
                data.qpos,
                data.qvel,
                self._dt,
                self._force,
            )
            data.qfrc_applied[:] = self._force
            mujoco.mj_step(model, data)
            self._steps += 1

    def joint_state(self) -> tuple[FloatArray, FloatArray]:
        return self._data.qpos.copy(), self._data.qvel.copy()
