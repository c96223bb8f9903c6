"""The simulated physical robot as a real-time participant of a distributed platform.

`WorldServer` owns a `SimulatedWorld` and steps it in a `PeriodicLoop` thread at 1 kHz
(absolute deadlines, SCHED_FIFO where permitted), so world time follows the wall clock.
After every step it publishes each attached module's `JointReading` on the module's sensor
topic and it applies the newest valve command each module published on its valve topic.
Those are the two wires between a module's computer and its joint; the world agent
(`modbot.runtime.world_agent`) adds what only a simulation offers (the truth, pushes,
pulling a module off).

Threads: the loop thread steps the world; valve commands are applied by the valve
subscriptions' listeners, on the transport's receiving thread (Zenoh's) — not on the event
loop, which 3,000 commands a second would wake as often. They meet under one lock (held
for one step, ≈30 µs). Samples go out through a coalesced hand-off of the newest batch to
the event loop, so a busy event loop drops stale samples instead of queueing them; on a
transport whose publish may be called from any thread (Zenoh's), ``start(...,
publish_from_loop_thread=True)`` publishes each batch from the loop thread at once instead.

Safety as the hardware would have it: each valve has a watchdog — a module whose commands
stop for ``valve_timeout_s`` (its process died, its link broke) gets its valve centred, so a
dead module's joint is held by the trapped air instead of running to a stop on its last
command. Watchdog trips are counted.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import threading
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from modbot.drivers.driver import JointReading
from modbot.drivers.remote import RemoteDriverError, reading_to_json, valve_from_json
from modbot.mechatronic.names import world_sensor_topic, world_valve_topic
from modbot.mechatronic.periodic import PeriodicLoop
from modbot.runtime.errors import RuntimeSetupError
from modbot.world import SensorReading, SimulatedWorld, WorldConfigurationError

if TYPE_CHECKING:
    from modbot.agents.message import JSONValue
    from modbot.agents.platform import Platform
    from modbot.agents.topics import TopicSubscription
    from modbot.model import Robot

_log = logging.getLogger(__name__)

#: The longest stretch of world time one tick integrates after the loop fell behind; a longer
#: stall of the world process (descheduled, swapped out) lets world time slip instead of
#: integrating the stall open-loop in one go — physics that no real robot would have had.
MAX_CATCH_UP_S = 0.02


@dataclass
class _ModuleWires:
    """The two topics of one module and the state of its valve watchdog."""

    module_id: str
    joint: int
    sensor_topic: str
    valve_topic: str
    attached: bool = True
    last_command: float | None = None  # time.monotonic() of the newest valve command
    watchdog_tripped: bool = False
    sequence: int = 0
    commands: int = 0
    rejected: list[str] = field(default_factory=list)


class WorldServer:
    """A `SimulatedWorld` stepped in real time, wired to its modules by platform topics.

    The mismatch knobs (``payload_kg``, ``friction_scale``) and ``noise_seed`` are the
    world's own (`SimulatedWorld`); ``period_s`` is the step and publication period.
    """

    def __init__(
        self,
        robot: Robot,
        robot_name: str,
        *,
        payload_kg: float = 0.0,
        friction_scale: float = 1.0,
        noise_seed: int | None = None,
        period_s: float = 1e-3,
        valve_timeout_s: float = 0.1,
        realtime_priority: int | None = 50,
    ) -> None:
        if not valve_timeout_s > 0:
            raise RuntimeSetupError(f"world: valve_timeout_s={valve_timeout_s} must be > 0")
        self.robot = robot
        self.robot_name = robot_name
        self.world = SimulatedWorld(
            robot, payload_kg=payload_kg, friction_scale=friction_scale, noise_seed=noise_seed
        )
        self.world.reset()
        self.period_s = period_s
        self.valve_timeout_s = valve_timeout_s
        self.modules = {
            module.id: _ModuleWires(
                module.id,
                joint,
                world_sensor_topic(robot_name, module.id),
                world_valve_topic(robot_name, module.id),
            )
            for joint, module in enumerate(robot.modules)
        }
        self._centres = self.world.valve_centres
        self._lock = threading.Lock()
        self._loop = PeriodicLoop(
            self._tick, period_s, name=f"world {robot_name}", realtime_priority=realtime_priority
        )
        self._event_loop: asyncio.AbstractEventLoop | None = None
        self._platform: Platform | None = None
        self._direct = False
        self._subscriptions: list[TopicSubscription] = []
        self._epoch_offset = 0.0
        self._last_deadline: float | None = None
        self._batch: tuple[int, list[tuple[str, dict[str, JSONValue]]]] = (0, [])
        self._published_batch = 0
        self._flush_pending = False
        self._flush_lock = threading.Lock()
        self.watchdog_trips = 0
        self.slipped_s = 0.0
        self.published = 0

    # -- lifecycle (event-loop side) --------------------------------------------------------
    async def start(self, platform: Platform, *, publish_from_loop_thread: bool = False) -> None:
        """Listen to every module's valve topic and start stepping the world in real time."""
        self._platform = platform
        self._event_loop = asyncio.get_running_loop()
        self._direct = publish_from_loop_thread
        reading = self.world.read_sensors()
        for wires in self.modules.values():  # declares each publisher from the event loop
            platform.publish(wires.sensor_topic, self._sample(wires, reading, time.time()))
        for wires in self.modules.values():
            subscription = platform.subscribe(wires.valve_topic, maxsize=1)
            subscription.listen(functools.partial(self._on_valve, wires))
            self._subscriptions.append(subscription)
        self._epoch_offset = time.time() - time.monotonic()
        self._loop.start()

    async def stop(self) -> None:
        """Stop stepping (the valves are centred) and stop listening."""
        if self._loop.running:
            await asyncio.to_thread(self._loop.stop)
        with self._lock:
            for wires in self.modules.values():
                self.world.set_valve(wires.joint, float(self._centres[wires.joint]))
        for subscription in self._subscriptions:
            subscription.close()
        self._subscriptions.clear()

    @property
    def running(self) -> bool:
        return self._loop.running

    def _on_valve(self, wires: _ModuleWires, topic: str, value: JSONValue) -> None:
        """One valve command, on the transport's receiving thread: apply it at once."""
        try:
            self.command_valve(wires, valve_from_json(value, wires.valve_topic))
        except (RemoteDriverError, WorldConfigurationError) as error:
            wires.rejected.append(str(error))
            del wires.rejected[:-10]
            _log.warning("world %s: %s", self.robot_name, error)

    def command_valve(self, wires: _ModuleWires, volts: float) -> None:
        """Apply a module's valve command (from any thread) and feed its valve watchdog."""
        with self._lock:
            if wires.attached:
                self.world.set_valve(wires.joint, volts)
                wires.last_command = time.monotonic()
                wires.commands += 1

    def read_joint(self, wires: _ModuleWires) -> JointReading:
        """A module's newest sensor sample (any thread), timed in world seconds."""
        with self._lock:
            reading = self.world.read_sensors()
        j = wires.joint
        return JointReading(
            time=float(reading.time),
            position=float(reading.position[j]),
            pressure_a=float(reading.pressure_a[j]),
            pressure_b=float(reading.pressure_b[j]),
            acceleration=float(reading.acceleration[j]),
        )

    # -- the real-time step (loop thread) ---------------------------------------------------
    def _tick(self, deadline: float) -> None:
        last = self._last_deadline if self._last_deadline is not None else deadline - self.period_s
        self._last_deadline = deadline
        periods = max(1, round((deadline - last) / self.period_s))
        if periods * self.period_s > MAX_CATCH_UP_S:
            allowed = round(MAX_CATCH_UP_S / self.period_s)
            self.slipped_s += (periods - allowed) * self.period_s
            periods = allowed
        now = time.monotonic()
        with self._lock:
            for wires in self.modules.values():
                silent = wires.last_command is not None and now - wires.last_command > (
                    self.valve_timeout_s
                )
                if silent and not wires.watchdog_tripped:
                    self.world.set_valve(wires.joint, float(self._centres[wires.joint]))
                    wires.watchdog_tripped = True
                    self.watchdog_trips += 1
                    _log.warning(
                        "world %s: module %s sent no valve command for %.0f ms: valve centred",
                        self.robot_name,
                        wires.module_id,
                        (now - wires.last_command) * 1e3 if wires.last_command else 0.0,
                    )
                elif not silent:
                    wires.watchdog_tripped = False
            self.world.step(duration_s=periods * self.period_s)
            reading = self.world.read_sensors()
        stamp = deadline + self._epoch_offset
        batch = [
            (wires.sensor_topic, self._sample(wires, reading, stamp))
            for wires in self.modules.values()
            if wires.attached
        ]
        if self._direct and self._platform is not None:
            for topic, sample in batch:
                self._platform.publish(topic, sample)
            self.published += 1
        else:
            self._hand_off(batch)

    @staticmethod
    def _sample(wires: _ModuleWires, reading: SensorReading, stamp: float) -> dict[str, JSONValue]:
        j = wires.joint
        wires.sequence += 1
        sample = JointReading(
            time=stamp,
            position=float(reading.position[j]),
            pressure_a=float(reading.pressure_a[j]),
            pressure_b=float(reading.pressure_b[j]),
            acceleration=float(reading.acceleration[j]),
        )
        return reading_to_json(sample, wires.sequence)

    def _hand_off(self, batch: list[tuple[str, dict[str, JSONValue]]]) -> None:
        loop = self._event_loop
        if loop is None:
            return
        with self._flush_lock:
            self._batch = (self._batch[0] + 1, batch)
            if self._flush_pending:
                return
            self._flush_pending = True
        try:
            loop.call_soon_threadsafe(self._flush)
        except RuntimeError:  # the event loop closed: the process is shutting down
            self._flush_pending = False

    def _flush(self) -> None:
        with self._flush_lock:
            self._flush_pending = False
            number, batch = self._batch
        platform = self._platform
        if platform is None or number == self._published_batch:
            return
        self._published_batch = number
        for topic, sample in batch:
            platform.publish(topic, sample)
        self.published += 1

    # -- what only a simulation offers (called from the event loop) -------------------------
    def module(self, module_id: str) -> _ModuleWires:
        """The wiring of module ``module_id`` (raises `RuntimeSetupError` naming the ids)."""
        wires = self.modules.get(module_id)
        if wires is None:
            raise RuntimeSetupError(
                f"world {self.robot_name}: no module {module_id!r}; it has {sorted(self.modules)}"
            )
        return wires

    def push(self, module_id: str, force: float, duration_s: float) -> None:
        """Apply an external force along a module's joint (e.g. 50 N for 0.2 s)."""
        wires = self.module(module_id)
        with self._lock:
            self.world.push(wires.joint, force, duration_s)

    def set_attached(self, module_id: str, attached: bool) -> None:
        """Cut (or restore) a module's wires: its sensors stop being published, its valve is
        centred and no longer listens. The joint stays in the mechanism, held by its air."""
        wires = self.module(module_id)
        with self._lock:
            wires.attached = attached
            wires.last_command = None
            wires.watchdog_tripped = False
            self.world.set_valve(wires.joint, float(self._centres[wires.joint]))

    def state(self) -> dict[str, Any]:
        """The truth for evaluation: joint states, valves, end-stop counters, loop health."""
        with self._lock:
            q, qd = self.world.joint_state()
            volts = self.world.valve_commands
            hits = self.world.end_stop_hits.copy()
            cushions = self.world.cushion_entries.copy()
            impact = self.world.max_impact_speed.copy()
            world_time = self.world.time
        limits = self.world.limits
        return {
            "robot": self.robot_name,
            "world_time": float(world_time),
            "time": time.time(),
            "modules": [
                {
                    "id": wires.module_id,
                    "joint": wires.joint,
                    "attached": wires.attached,
                    "position": float(q[wires.joint]),
                    "velocity": float(qd[wires.joint]),
                    "limits": [float(limits[wires.joint, 0]), float(limits[wires.joint, 1])],
                    "valve_v": float(volts[wires.joint]),
                    "valve_commands": wires.commands,
                    "watchdog_tripped": wires.watchdog_tripped,
                    "end_stop_hits": int(hits[wires.joint]),
                    "cushion_entries": int(cushions[wires.joint]),
                    "max_impact_speed": float(impact[wires.joint]),
                    "rejected_commands": list(wires.rejected),
                }
                for wires in self.modules.values()
            ],
            "watchdog_trips": self.watchdog_trips,
            "slipped_s": self.slipped_s,
            "published_batches": self.published,
            "loop": self._loop.statistics().as_dict(),
            "loop_error": None if self._loop.error is None else repr(self._loop.error),
        }

    def positions(self) -> np.ndarray:
        """The true joint positions now (a copy)."""
        with self._lock:
            return self.world.joint_state()[0].copy()
