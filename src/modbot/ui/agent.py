"""The dashboard agent: the web page's member of the platform.

It is an ordinary agent (the thesis's user interface runs on the PC next to the leader and
the yellow pages, Fig. 5.12): it follows the yellow pages' membership notices (which agents
exist, their skills, areas and hosts, and which were lost), the robot's status topic and
the modules' telemetry topics, and it asks the leader and the modules' controllers to act
on the user's behalf with ordinary FIPA requests. What it learns goes to the `Hub` (live,
to every browser) and the `DashboardState` (whole, to a browser that connects).
"""

from __future__ import annotations

import asyncio
import logging
import math
from typing import Any

from modbot.agents import Agent, ProtocolError
from modbot.agents.message import AclMessage, JSONValue
from modbot.agents.topics import TopicSubscription
from modbot.mechatronic import names
from modbot.model import Robot
from modbot.model.summary import describe
from modbot.ui.hub import Hub
from modbot.ui.recogniser import RobotRecogniser
from modbot.ui.sniffer import MessageLog
from modbot.ui.state import DashboardState

logger = logging.getLogger(__name__)

_RETRY_S = 0.5
_SURVEY_PERIOD_S = 3.0
_SURVEY_TIMEOUT_S = 1.5
_SHORT_TIMEOUT_S = 3.0
#: How long a follow may take beyond its last knot time before we give up waiting.
_RUN_MARGIN_S = 30.0


class DashboardAgent(Agent):
    """Watches one robot (and the whole yellow pages) and acts for the user."""

    def __init__(
        self,
        name: str,
        *,
        robot: str,
        directory: str,
        hub: Hub,
        recogniser: RobotRecogniser,
        flush_period: float = 0.01,
    ) -> None:
        super().__init__(name)
        self.robot = robot
        self.directory = directory
        self.hub = hub
        self.recogniser = recogniser
        self.flush_period = flush_period
        self.view = DashboardState()
        self.messages = MessageLog()
        self.models: dict[str, Robot] = {}
        self.current_run: asyncio.Task[Any] | None = None
        self._flush_handle: asyncio.Handle | None = None
        self._topics: list[TopicSubscription] = []

    @property
    def leader(self) -> str:
        return self.resolve(names.leader_agent_name(self.robot))

    def resolve(self, name: str) -> str:
        """The full name (``local@platform``) of a registered agent known by its local name.

        Names the contract gives without a platform part are looked up among the yellow
        pages' members; a full name, or one nobody registered yet, is used as given.
        """
        if "@" in name:
            return name
        for entry in self.view.agents.values():
            if entry["local"] == name and entry["state"] == "registered":
                return str(entry["name"])
        return name

    # -- start and stop ------------------------------------------------------------------------
    async def setup(self) -> None:
        platform = self.platform
        telemetry = platform.subscribe(names.telemetry_topic(self.robot, "*"), maxsize=4096)
        status = platform.subscribe(names.robot_status_topic(self.robot), maxsize=64)
        self._topics = [telemetry, status]
        self.spawn(self._pump_telemetry(telemetry), name="telemetry")
        self.spawn(self._pump_status(status), name="robot status")
        self.spawn(self._watch_membership(), name="membership")
        self.spawn(self._first_status(), name="first status")
        self.spawn(self._survey_platforms(), name="platform survey")
        if platform.tap is not None:
            platform.tap.listen(self._on_tap)

    async def takedown(self) -> None:
        for subscription in self._topics:
            subscription.close()
        if self._flush_handle is not None:
            self._flush_handle.cancel()
        tap = self._platform.tap if self._platform is not None else None
        if tap is not None:
            tap.unlisten(self._on_tap)

    # -- what the platform tells us ------------------------------------------------------------
    async def _pump_telemetry(self, subscription: TopicSubscription) -> None:
        while True:
            first = await subscription.get()
            if first is None:
                return
            for _, value in (first, *subscription.take_all()):
                if isinstance(value, dict):
                    self.hub.telemetry(value)
            self._schedule_flush()

    async def _pump_status(self, subscription: TopicSubscription) -> None:
        while True:
            sample = await subscription.get()
            if sample is None:
                return
            if isinstance(sample[1], dict):
                self.on_status(sample[1])

    async def _first_status(self) -> None:
        """Ask the leader for its status until it answers (it may start after us)."""
        while self.robot not in self.view.robots:
            try:
                status = await self.request(self.leader, "status", {}, timeout=_SHORT_TIMEOUT_S)
            except ProtocolError as error:
                logger.info("dashboard: leader %s not answering yet: %s", self.leader, error)
                await self.clock.sleep(_RETRY_S)
                continue
            if isinstance(status, dict):
                self.on_status(status)
            return

    async def _survey_platforms(self) -> None:
        """Every few seconds, ask each known platform's ``ams`` which agents it hosts.

        The yellow pages list the agents that offer skills; a platform also hosts the
        yellow pages themselves, distribution agents, this dashboard. Hosts are this
        platform, the hosts the registrations name, the modules' hosts, every platform
        whose ``ams`` was seen talking (lease renewals) in the sequence view, and over Zenoh
        every platform whose ``ams`` holds a liveliness token (``remote_agents``).
        """
        while True:
            present: set[str] = getattr(self.platform.transport, "remote_agents", set())
            hosts = {self.platform.name} | self.view.hosts() | self.messages.platforms() | {
                name[len("ams@"):] for name in present if name.startswith("ams@")
            }
            for host in sorted(hosts):
                try:
                    described = await self.request(
                        f"ams@{host}", "describe", {}, timeout=_SURVEY_TIMEOUT_S
                    )
                except ProtocolError as error:
                    changed = self.view.on_platform(host, None, str(error))
                else:
                    changed = self.view.on_platform(host, described, "")
                if changed:
                    self.hub.event("platforms", platforms=self.view.platforms)
            await self.clock.sleep(_SURVEY_PERIOD_S)

    async def _watch_membership(self) -> None:
        """Follow the yellow pages' membership notices; resubscribe if they go away."""
        client = self.yellow_pages(self.directory)
        while True:
            try:
                subscription = await client.subscribe(timeout=_SHORT_TIMEOUT_S)
            except ProtocolError as error:
                logger.info("dashboard: yellow pages %s not answering: %s", self.directory, error)
                await self.clock.sleep(_RETRY_S)
                continue
            while True:
                notice = await subscription.get()
                if notice is None:
                    break
                if isinstance(notice, dict):
                    entry = self.view.on_membership(notice, self.clock.now())
                    if entry is not None:
                        self.hub.event("agent", agent=entry, areas=self.view.areas())
                        self._derive_if_missing()
            await self.clock.sleep(_RETRY_S)

    def on_status(self, status: dict[str, Any]) -> None:
        """Apply a RobotStatus: re-derive the model when the structure changed."""
        robot = str(status.get("robot", self.robot))
        changed = self.view.on_status(status, self.clock.now())
        if changed or robot not in self.models:
            changed = self._derive(robot, status) or changed
        self.hub.event(
            "status",
            status=status,
            model=self.view.models.get(robot) if changed else None,
            model_problem=self.recogniser.problem,
            changed=changed,
            history=list(self.view.history) if changed else None,
        )

    def _derive(self, robot: str, status: dict[str, Any]) -> bool:
        """(Re-)recognise the robot's model; True if it changed."""
        model = self.recogniser.robot_for(status, self.view.agents)
        before = self.models.get(robot)
        if model is None:
            self.models.pop(robot, None)
            self.view.models.pop(robot, None)
        elif model is not before:
            self.models[robot] = model
            self.view.models[robot] = describe(model)
        return model is not before

    def _derive_if_missing(self) -> None:
        status = self.view.robots.get(self.robot)
        missing = status is not None and self.robot not in self.models
        if missing and status is not None and self._derive(self.robot, status):
            self.on_status(status)

    def _on_tap(self, record: Any) -> None:
        self.observe_message(record.time, record.message)

    def observe_message(self, time: float, message: AclMessage) -> None:
        """Show one ACL message in the sequence view (from a tap or a sniffer)."""
        entry = self.messages.add(time, message)
        if entry is not None:
            self.hub.message(entry)
            self._schedule_flush()

    def _schedule_flush(self) -> None:
        """Flush on a fixed grid of ``flush_period``: one frame per period while data flows."""
        if self._flush_handle is None:
            period = self.flush_period
            due = (math.floor(self.clock.now() / period) + 1) * period
            self._flush_handle = self.clock.call_at(due, self._flush)

    def _flush(self) -> None:
        self._flush_handle = None
        self.hub.flush()

    # -- what the user asks for ----------------------------------------------------------------
    def model(self) -> Robot | None:
        """The robot model derived from the leader's latest status, if configured."""
        return self.models.get(self.robot)

    def start_run(self, content: dict[str, JSONValue], duration: float) -> None:
        """Ask the leader to follow the key points; the outcome arrives as ``run`` events."""
        if self.current_run is not None and not self.current_run.done():
            raise ProtocolError("a task is already running: stop it first")
        self.current_run = self.spawn(self._run(content, duration), name="run")

    async def _run(self, content: dict[str, JSONValue], duration: float) -> None:
        self.hub.event("run", state="sent", request=content)
        try:
            result = await self.request(
                self.leader, "follow", content, timeout=duration + _RUN_MARGIN_S
            )
        except ProtocolError as error:
            reason = getattr(error, "reason", str(error))
            self.hub.event("run", state="failed", reason=str(reason), message=str(error))
            return
        self.view.runs[self.robot] = {"state": "finished", "results": result}
        self.hub.event("run", state="finished", results=result)

    async def ask_leader(self, action: str, args: dict[str, JSONValue] | None = None) -> Any:
        """A short request to the leader (stop, home, status)."""
        return await self.request(self.leader, action, args or {}, timeout=_SHORT_TIMEOUT_S)

    async def ask_module(
        self, module_id: str, action: str, args: dict[str, JSONValue] | None = None
    ) -> Any:
        """A short request to a module's controller (status, set_gains, set_controller)."""
        target = self.resolve(names.control_agent_name(module_id, self.robot))
        return await self.request(target, action, args or {}, timeout=_SHORT_TIMEOUT_S)
