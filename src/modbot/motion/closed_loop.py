"""The closed loop: every tick, each joint senses, controls and actuates, then the world moves.

Two pieces, because the distributed robot splits them: a `JointLoop` is what ONE module runs
(its controller and the trajectory it was sent — it sees only its own sensors), and a
`ClosedLoop` steps a world and all joint loops in lock-step, in a fixed order, for simulated
time: read the sensors at t, run every joint's loop, command the valves, integrate the world
to t + dt. Deterministic and faster than real time; the recorded true positions (not the
quantised ones the controllers see) are what tracking errors are measured on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from modbot.motion.controllers.base import JointController
from modbot.motion.errors import MotionError
from modbot.motion.signals import JointMeasurement, JointReference
from modbot.motion.spline import JointTrajectory


class SensorReadingLike(Protocol):
    @property
    def position(self) -> np.ndarray: ...
    @property
    def pressure_a(self) -> np.ndarray: ...
    @property
    def pressure_b(self) -> np.ndarray: ...
    @property
    def acceleration(self) -> np.ndarray: ...


class WorldLike(Protocol):
    """The simulated (or real) plant as the loop drives it."""

    def step(self, valve_commands_v: np.ndarray, duration_s: float = ...) -> object: ...

    def read_sensors(self) -> SensorReadingLike: ...

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]: ...


class JointLoop:
    """One module's control loop: follow the trajectory it was sent, else hold position.

    With no trajectory the loop holds where it was told to (autonomy, R-CTL-2: it keeps its
    zero position); after a trajectory ends it holds the last point.
    """

    def __init__(self, controller: JointController, hold_position: float = 0.0) -> None:
        self.controller = controller
        self._trajectory: JointTrajectory | None = None
        self._start = 0.0
        self._hold = JointReference(hold_position)
        self.last_reference = self._hold

    def follow(self, trajectory: JointTrajectory, start_time: float) -> None:
        """Start following `trajectory` with its first knot at `start_time` (loop time)."""
        if not math.isfinite(start_time):
            raise MotionError(f"trajectory start time must be finite, got {start_time}")
        self._trajectory = trajectory
        self._start = start_time - trajectory.start_time

    def hold(self, position: float, force_ff: float = 0.0) -> None:
        """Stop following and hold a position (with a static feed-forward force)."""
        self._trajectory = None
        self._hold = JointReference(position, force_ff=force_ff)

    def reference(self, t: float) -> JointReference:
        if self._trajectory is None:
            return self._hold
        return self._trajectory.evaluate(t - self._start)

    def tick(self, t: float, measurement: JointMeasurement, dt: float) -> float:
        """One control cycle at loop time t: the valve command in volts."""
        reference = self.reference(t)
        self.last_reference = reference
        return self.controller.step(reference, measurement, dt)


@dataclass(frozen=True)
class ClosedLoopRecord:
    """What happened, tick by tick: rows are ticks, columns joints (SI units, volts).

    ``velocity`` is the world's true joint velocity, ``pressure_a``/``pressure_b`` the
    chambers' measured gauge pressures (Pa): what a telemetry record of the run holds.
    """

    time: np.ndarray
    reference: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    velocity: np.ndarray
    pressure_a: np.ndarray
    pressure_b: np.ndarray


class ClosedLoop:
    """A world and one `JointLoop` per joint, stepped together at the control period."""

    def __init__(
        self, world: WorldLike, loops: Sequence[JointLoop], control_period_s: float = 1e-3
    ) -> None:
        if not (math.isfinite(control_period_s) and control_period_s > 0):
            raise MotionError(f"control period must be > 0 s, got {control_period_s}")
        self.world = world
        self.loops = tuple(loops)
        self.period = control_period_s
        self.time = 0.0
        self._commands = np.empty(len(self.loops))
        self.last_reading: SensorReadingLike | None = None

    def step(self) -> np.ndarray:
        """One tick for every joint: sense at t, control, actuate, integrate to t + dt."""
        reading = self.world.read_sensors()
        self.last_reading = reading
        position = reading.position
        pa = reading.pressure_a
        pb = reading.pressure_b
        acceleration = reading.acceleration
        commands = self._commands
        t = self.time
        dt = self.period
        for j, loop in enumerate(self.loops):
            measurement = JointMeasurement(
                float(position[j]), float(pa[j]), float(pb[j]), float(acceleration[j])
            )
            commands[j] = loop.tick(t, measurement, dt)
        self.world.step(commands, duration_s=dt)
        self.time = t + dt
        return commands

    def run(self, duration_s: float) -> ClosedLoopRecord:
        """Run for `duration_s` of loop time, recording every tick."""
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise MotionError(f"run duration must be ≥ 0 s, got {duration_s}")
        ticks = round(duration_s / self.period)
        n = len(self.loops)
        record = ClosedLoopRecord(
            time=np.empty(ticks),
            reference=np.empty((ticks, n)),
            position=np.empty((ticks, n)),
            measured=np.empty((ticks, n)),
            command=np.empty((ticks, n)),
            velocity=np.empty((ticks, n)),
            pressure_a=np.empty((ticks, n)),
            pressure_b=np.empty((ticks, n)),
        )
        for k in range(ticks):
            t = self.time
            record.time[k] = t
            true_position, true_velocity = self.world.joint_state()
            record.position[k] = true_position
            record.velocity[k] = true_velocity
            record.command[k] = self.step()
            assert self.last_reading is not None
            record.measured[k] = self.last_reading.position
            record.pressure_a[k] = self.last_reading.pressure_a
            record.pressure_b[k] = self.last_reading.pressure_b
            for j, loop in enumerate(self.loops):
                record.reference[k, j] = loop.last_reference.position
        return record
