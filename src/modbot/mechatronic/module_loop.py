"""One module's control cycle: sense → estimate → control → actuate, plus its telemetry.

`ModuleLoop.tick(t)` is the only code that runs at 1 kHz, in both runners (lock-step
simulated time and a real-time thread). It reads the module's own sensors through its
resource agent's driver, evaluates the current command (hold a position, or follow a joint
trajectory timed on the platform clock), steps the joint controller (its state estimator
included) and commands the valve.

The agents on asyncio never touch the loop's state: they build a new immutable
`LoopCommand` and swap it in with one attribute assignment (atomic in Python), and the loop
picks it up at its next tick — a new controller is started from the current position
there, new gains are applied there. So a controller is only ever stepped by one thread.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Literal

from modbot.drivers.driver import SensorGap
from modbot.mechatronic.hardware import GuardedDriver
from modbot.mechatronic.telemetry import LoopState, TelemetrySample
from modbot.motion import Gains, JointController, JointMeasurement, JointReference, JointTrajectory

Mode = Literal["hold", "follow", "stopped"]


@dataclass(frozen=True, slots=True)
class LoopCommand:
    """What the loop must do from its next tick on (replaced whole, never mutated).

    ``start_time`` is the platform time at which the trajectory's first knot is due; before
    it the joint holds the trajectory's first point, after its end the last one.
    """

    mode: Mode
    controller: JointController
    hold: JointReference
    trajectory: JointTrajectory | None = None
    start_time: float = 0.0
    gains: Gains | None = None
    task_id: str = ""
    serial: int = 0

    def next(self, **changes: object) -> LoopCommand:
        """This command with ``changes`` and the next serial number."""
        return replace(self, serial=self.serial + 1, **changes)  # type: ignore[arg-type]

    @property
    def end_time(self) -> float:
        """Platform time at which the trajectory ends (start time when holding)."""
        if self.trajectory is None:
            return self.start_time
        return self.start_time + self.trajectory.end_time - self.trajectory.start_time


@dataclass(frozen=True)
class Tracking:
    """Position − reference of one trajectory, as the module measured it (m or rad).

    RMS and max are taken over the trajectory's window; ``final_error_m`` is the latest
    error, so read after the settling time it is the error the joint settled to.
    """

    rms_error_m: float
    max_error_m: float
    final_error_m: float
    samples: int
    task_id: str

    def as_dict(self) -> dict[str, float | int | str]:
        return {
            "rms_error_m": self.rms_error_m,
            "max_error_m": self.max_error_m,
            "final_error_m": self.final_error_m,
            "samples": self.samples,
            "task_id": self.task_id,
        }


@dataclass(frozen=True, slots=True)
class LoopSnapshot:
    """The loop's latest tick, for status answers (replaced whole every tick)."""

    t: float
    position: float
    velocity: float
    reference: float
    valve_v: float
    state: LoopState


class ModuleLoop:
    """The 1 kHz cycle of one module's joint, through its resource agent's guarded driver.

    While the module is stopped (its command says so, or its resource agent latched the
    stop) the controller is not stepped, so nothing winds up; it restarts from the measured
    position when control resumes. ``publish(sample)`` is called every ``telemetry_every``
    ticks from the loop's thread (the owner hops to its event loop if that is another one).
    """

    def __init__(
        self,
        driver: GuardedDriver,
        command: LoopCommand,
        *,
        robot: str,
        module_id: str,
        period_s: float,
        telemetry_every: int,
        publish: Callable[[TelemetrySample], None] | None = None,
    ) -> None:
        self.driver = driver
        self._command = command
        self.robot = robot
        self.module_id = module_id
        self.period_s = period_s
        self.telemetry_every = max(1, telemetry_every)
        self._publish = publish
        self._controller = command.controller
        self._applied_gains: Gains | None = command.gains
        self._serial = command.serial
        self._started = False
        self._was_stopped = False
        self._ticks = 0
        self._sum_square = 0.0
        self._max_error = 0.0
        self._samples = 0
        self._tracked: JointTrajectory | None = None
        self._task_id = ""
        self.snapshot: LoopSnapshot | None = None
        self.tracking: Tracking | None = None
        #: The driver's `SensorGap` while one lasts (ticks then skip control), else None.
        self.sensor_gap: SensorGap | None = None

    # -- the hand-over from asyncio ---------------------------------------------------------
    @property
    def command(self) -> LoopCommand:
        return self._command

    def set_command(self, command: LoopCommand) -> None:
        """Swap in a new command: one atomic assignment, taken up at the next tick."""
        self._command = command

    @property
    def controller(self) -> JointController:
        """The controller the loop is stepping now."""
        return self._controller

    # -- the cycle --------------------------------------------------------------------------
    def tick(self, t: float) -> None:
        command = self._command
        try:
            reading = self.driver.read_sensors()
        except SensorGap as gap:  # the driver centred the valve; hold, restart when it ends
            self.sensor_gap = gap
            self._was_stopped = True
            return
        if self.sensor_gap is not None:  # the gap ended: hold where the joint is found now
            self.sensor_gap = None
            command = command.next(
                mode="stopped" if command.mode == "stopped" else "hold",
                trajectory=None,
                hold=JointReference(reading.position),
            )
            self._command = command
        if command.serial != self._serial or not self._started:
            self._take_up(command, reading.position)
        controller = self._controller
        stopped = command.mode == "stopped" or self.driver.stopped
        if stopped:
            self.driver.stop()
            reference = JointReference(reading.position)
            volts = controller.model.actuator.valve.command_centre_v
            state: LoopState = "stopped"
        else:
            if self._was_stopped:
                controller.reset(reading.position)
            reference = self._reference(command, t)
            measurement = JointMeasurement(
                reading.position, reading.pressure_a, reading.pressure_b, reading.acceleration
            )
            volts = controller.step(reference, measurement, self.period_s)
            self.driver.set_valve(volts)
            following = command.mode == "follow" and t <= command.end_time + 1e-9
            state = "following" if following else "holding"
            self._track(command, t, reading.position - reference.position)
        self._was_stopped = stopped
        velocity = controller.estimator.velocity
        self.snapshot = LoopSnapshot(
            t, reading.position, velocity, reference.position, volts, state
        )
        self._ticks += 1
        if self._publish is not None and self._ticks % self.telemetry_every == 0:
            self._publish(
                TelemetrySample(
                    robot=self.robot,
                    module_id=self.module_id,
                    t=t,
                    reference=reference.position,
                    position=reading.position,
                    error=reading.position - reference.position,
                    velocity_estimate=velocity,
                    pressure_a=reading.pressure_a,
                    pressure_b=reading.pressure_b,
                    valve_v=volts,
                    controller=controller.kind,
                    state=state,
                )
            )

    def _take_up(self, command: LoopCommand, position: float) -> None:
        if command.controller is not self._controller or not self._started:
            command.controller.reset(position)
            self._controller = command.controller
        if command.gains is not None and command.gains is not self._applied_gains:
            self._controller.set_gains(command.gains)
            self._applied_gains = command.gains
        self._serial = command.serial
        self._started = True

    @staticmethod
    def _reference(command: LoopCommand, t: float) -> JointReference:
        trajectory = command.trajectory
        if command.mode != "follow" or trajectory is None:
            return command.hold
        return trajectory.evaluate(t - command.start_time + trajectory.start_time)

    def _track(self, command: LoopCommand, t: float, error: float) -> None:
        trajectory = command.trajectory if command.mode == "follow" else None
        if trajectory is not None and trajectory is not self._tracked:
            self._tracked = trajectory
            self._task_id = command.task_id
            self._sum_square = 0.0
            self._max_error = 0.0
            self._samples = 0
        if trajectory is not None and command.start_time - 1e-9 <= t <= command.end_time + 1e-9:
            self._sum_square += error * error
            self._max_error = max(self._max_error, abs(error))
            self._samples += 1
        if self._tracked is not None:
            samples = self._samples
            self.tracking = Tracking(
                rms_error_m=math.sqrt(self._sum_square / samples) if samples else 0.0,
                max_error_m=self._max_error,
                final_error_m=abs(error),
                samples=samples,
                task_id=self._task_id,
            )
