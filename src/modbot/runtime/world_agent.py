"""The world's agent: what the simulated physical robot tells and lets do, by request.

A module's computer asks it what its pins sense (``module``: the module's `ModuleReport`
from the true assembly, its catalogue type, its valve centre and its topics) — the
simulated stand-in for reading the orientation pins and the neighbour's id at start-up.
Tests and users ask it for the truth (``state``: true joint positions, end-stop counters,
watchdog trips, loop health), for a ``push`` (reactivity) and to ``cut`` or ``restore`` a
module's wires (a module that goes silent). Its presence token (every agent of a Zenoh
platform has one) is the world's presence on the network.

A lock-step world (`LockstepWorldServer`) is also the time master, and offers ``clock``
(where world time is), ``pause`` (answers once the world has stopped at a tick boundary,
with its whole physical state), ``run_until`` (run free to a world time, then pause) and
``resume`` (paced again). A real-time world refuses them, saying so.
"""

from __future__ import annotations

from typing import Any

from modbot.agents import Agent, native_skill
from modbot.agents.message import JSONValue
from modbot.runtime.errors import RuntimeSetupError
from modbot.runtime.lockstep_world import LockstepWorldServer
from modbot.runtime.world_server import WorldServer

#: How long ``pause`` waits for the world to reach a tick boundary.
PAUSE_TIMEOUT_S = 5.0


def world_agent_name(robot: str) -> str:
    """The local name of the world agent of robot ``robot`` (``world.<robot>``)."""
    return f"world.{robot}"


class WorldAgent(Agent):
    """Serves one `WorldServer`'s descriptions, truth and test hooks."""

    def __init__(self, name: str, server: WorldServer) -> None:
        super().__init__(name)
        self.server = server

    def _describe(self, module_id: str) -> dict[str, JSONValue]:
        wires = self.server.module(module_id)
        robot = self.server.robot
        reports = {r.id: r for r in robot.assembly.port_reports()}
        limits = robot.joint_limits[wires.joint]
        assert robot.assembly.base is not None and robot.assembly.effector is not None
        return {
            "robot": self.server.robot_name,
            "module_id": module_id,
            "joint": wires.joint,
            "type": robot.modules[wires.joint].type.name,
            "report": reports[module_id].model_dump(mode="json"),
            "base": robot.assembly.base.type,
            "effector": robot.assembly.effector.type,
            "valve_centre_v": float(self.server.world.valve_centres[wires.joint]),
            "limits": [float(limits[0]), float(limits[1])],
            "sensor_topic": wires.sensor_topic,
            "valve_topic": wires.valve_topic,
            "attached": wires.attached,
            "clock": self.clock_mode,
        }

    @property
    def clock_mode(self) -> str:
        """``lockstep`` when this world is the time master, else ``realtime``."""
        return "lockstep" if isinstance(self.server, LockstepWorldServer) else "realtime"

    def _master(self) -> LockstepWorldServer:
        if not isinstance(self.server, LockstepWorldServer):
            raise RuntimeSetupError(
                f"world {self.server.robot_name} runs in real time; start it with "
                "--clock lockstep to control its clock"
            )
        return self.server

    @native_skill(doc="What one module's pins sense, its type, valve centre and topics")
    def module(self, module_id: str) -> dict[str, JSONValue]:
        return self._describe(module_id)

    @native_skill(doc="Every module of the world, in chain order")
    def modules(self) -> list[JSONValue]:
        return [self._describe(module_id) for module_id in self.server.modules]

    @native_skill("state", doc="The truth: joint states, valves, end-stop counters, loop health")
    def true_state(self) -> dict[str, Any]:
        return self.server.state()

    @native_skill("clock", doc="Lock-step: tick, world time, paused, answer faults")
    def world_clock(self) -> dict[str, JSONValue]:
        return self._master().clock()

    @native_skill(doc="Lock-step: stop at the next tick boundary; the clock and world state")
    async def pause(self) -> dict[str, JSONValue]:
        master = self._master()
        master.request_pause()
        clock = await master.wait_paused(PAUSE_TIMEOUT_S)
        return {**clock, "snapshot": master.snapshot()}

    @native_skill(doc="Lock-step: run as fast as the modules answer until a world time")
    def run_until(self, until: float) -> dict[str, JSONValue]:
        return self._master().run_until(float(until))

    @native_skill("resume", doc="Lock-step: leave a pause, paced to real time again")
    def resume_clock(self) -> dict[str, JSONValue]:
        return self._master().resume()

    @native_skill(doc="Apply an external force along a module's joint for a while")
    def push(self, module_id: str, force: float, duration_s: float) -> bool:
        self.server.push(module_id, float(force), float(duration_s))
        return True

    @native_skill(doc="Cut a module's wires: no more sensor samples, its valve centred")
    def cut(self, module_id: str) -> bool:
        self.server.set_attached(module_id, False)
        return True

    @native_skill(doc="Restore a module's wires")
    def restore(self, module_id: str) -> bool:
        self.server.set_attached(module_id, True)
        return True
