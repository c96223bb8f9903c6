"""The coalition leader: the robot as one agent, formed from whichever modules are there.

It subscribes to the yellow pages of its robot's area. Whenever modules join, leave or
expire, it gathers their descriptions (registration properties: type and what each port
senses), rebuilds the `Assembly` from those port reports, recognises the structure, builds
the `Robot` model, tells each module the inertia it moves and its gains, and (re-)registers
the robot's composite skills — move, follow, home, stop, status — in its own area and in the
production-line area, with the geometry and workspace as skill parameters. Every change is
published as a `RobotStatus` on ``robot/<robot>/status``.

Tasks (follow, move, home) run one at a time: validate the key points → inverse kinematics →
splines → one `JointTrajectory` per module with a common start time (computed-torque
feed-forward from the model inside) sent with FIPA Request; progress is supervised through
the modules' telemetry. A module that goes silent or leaves during a task is lost: the
others are told to hold where they are, the task fails naming it, and nothing is commanded
beyond the joints' limits (each module also refuses trajectories that leave its travel).
When the module comes back, the robot re-configures and is ready again.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from modbot.agents import Agent, AgentId, CyclicBehaviour, ProtocolError, SkillSpec, native_skill
from modbot.agents.message import JSONValue
from modbot.agents.subscription import Subscription
from modbot.agents.topics import TopicSubscription
from modbot.errors import ModbotError
from modbot.mechatronic import names
from modbot.mechatronic.errors import TaskFailed
from modbot.mechatronic.resource import PROPERTY_REPORT
from modbot.mechatronic.tasks import TaskResponder, task_template
from modbot.mechatronic.telemetry import (
    DHEntry,
    JointResult,
    ModuleEntry,
    RobotState,
    RobotStatus,
    TaskState,
    TaskStatus,
)
from modbot.model import (
    Assembly,
    Catalogue,
    ModuleReport,
    Robot,
    load_catalogue,
    recognise_structure,
)
from modbot.model.summary import workspace_bounds
from modbot.motion import (
    CONTROLLER_KINDS,
    TrajectoryPlan,
    default_gains,
    plan_trajectory,
    validate_key_points,
)
from modbot.motion.joint_models import joint_models

_log = logging.getLogger(__name__)

TASK_ACTIONS = frozenset({"follow", "move", "home"})
#: Peak speed of the leader's own point-to-point moves, as a fraction of each joint's limit.
MOVE_SPEED_FRACTION = 0.2
MOVE_MIN_S = 0.5
WORKSPACE_SAMPLES = 256
_SUPERVISION_PERIOD_S = 0.02
_STATUS_PERIOD_S = 0.1


class LostModule(TaskFailed):
    """A module of the robot stopped answering (or left) while a task needed it."""


@dataclass
class _Member:
    """What the yellow pages say about one module's agents."""

    module_id: str
    resource: AgentId | None = None
    control: AgentId | None = None
    report: ModuleReport | None = None
    host: str = ""
    type: str = ""
    zero_position: float | None = None


class CoalitionLeader(Agent):
    """The robot ``robot``: recognises itself from its modules and runs tasks on them.

    ``base`` and ``effector`` are the catalogue types of the passive ends, which no module
    can sense. ``controller`` is the law the modules are configured with. ``lead_s`` is how
    long the joints hold the first point of a trajectory before it starts; ``settle_s`` how
    long after its end the final error is taken; ``telemetry_timeout_s`` how long a module
    may stay silent during a task before it counts as lost.
    """

    def __init__(
        self,
        robot: str = names.DEFAULT_ROBOT,
        *,
        line: str = names.DEFAULT_LINE,
        directory: str = names.YELLOW_PAGES,
        base: str = "base-floor",
        effector: str = "suction-flat",
        catalogue: Catalogue | None = None,
        controller: str = "ct",
        lease: float = 1.0,
        lead_s: float = 0.5,
        settle_s: float = 1.0,
        telemetry_timeout_s: float = 0.2,
        request_timeout_s: float = 1.0,
    ) -> None:
        super().__init__(names.leader_agent_name(robot))
        if controller not in CONTROLLER_KINDS:
            raise TaskFailed(
                f"robot {robot!r}: unknown controller {controller!r}; expected one of "
                f"{list(CONTROLLER_KINDS)}"
            )
        self.robot_name = robot
        self.area = names.robot_area(robot, line)
        self.line_area = names.line_area(line)
        self.directory = directory
        self.base = base
        self.effector = effector
        self.catalogue = catalogue if catalogue is not None else load_catalogue()
        self.controller_kind = controller
        self.lease = lease
        self.lead_s = lead_s
        self.settle_s = settle_s
        self.telemetry_timeout_s = telemetry_timeout_s
        self.request_timeout_s = request_timeout_s
        self.status_topic = names.robot_status_topic(robot)
        self.members: dict[str, _Member] = {}
        self.robot: Robot | None = None
        self.chain: tuple[str, ...] = ()
        self.robot_state: RobotState = "unconfigured"
        self.message = "waiting for modules"
        self.lost: dict[str, str] = {}
        self.configuration_ms: float | None = None
        self.configurations = 0
        self.task: TaskStatus | None = None
        self.latest: dict[str, dict[str, Any]] = {}
        self.last_seen: dict[str, float] = {}
        self._reports: tuple[ModuleReport, ...] = ()
        self._workspace: dict[str, Any] | None = None
        self._task_runner: asyncio.Task[Any] | None = None
        self._task_ids = itertools.count(1)
        self._membership: Subscription | None = None
        self._telemetry: TopicSubscription | None = None
        self._changed_at: float | None = None
        self._configuring = asyncio.Lock()
        self.add_behaviour(
            TaskResponder(
                {"follow": self.follow, "move": self.move, "home": self.home}, self._busy
            ),
            task_template(TASK_ACTIONS),
        )

    # -- start and stop ---------------------------------------------------------------------
    async def setup(self) -> None:
        await self._register()
        self._telemetry = self.platform.subscribe(
            names.telemetry_topic(self.robot_name), maxsize=4096
        )
        self.add_behaviour(_TelemetryReader(self._telemetry))
        self._membership = await self.yellow_pages(self.directory).subscribe(area=self.area)
        self.add_behaviour(_MembershipReader(self._membership))
        self._publish_status()

    async def takedown(self) -> None:
        if self._telemetry is not None:
            self._telemetry.close()
        if self._membership is not None:
            self._membership.cancel()

    # -- what the yellow pages say ----------------------------------------------------------
    def _apply_notice(self, notice: JSONValue) -> bool:
        """Update the member table from one membership notice; True if it mattered."""
        if not isinstance(notice, dict) or not isinstance(notice.get("registration"), dict):
            return False
        registration = notice["registration"]
        properties = registration.get("properties", {})
        role = properties.get("role")
        module_id = properties.get("module_id")
        if role not in (names.ROLE_RESOURCE, names.ROLE_CONTROL) or not isinstance(module_id, str):
            return False
        agent = AgentId(str(registration["agent"]))
        event = notice.get("event")
        member = self.members.setdefault(module_id, _Member(module_id))
        if event == "leave":
            if role == names.ROLE_RESOURCE:
                member.resource, member.report = None, None
            else:
                member.control = None
            reason = str(notice.get("reason", "left"))
            if module_id in self.chain:
                self.lost[module_id] = reason
            if member.resource is None and member.control is None:
                del self.members[module_id]
            return True
        if role == names.ROLE_RESOURCE:
            member.resource = agent
            member.host = str(properties.get("host", ""))
            member.type = str(properties.get("type", ""))
            try:
                member.report = ModuleReport.model_validate(properties.get(PROPERTY_REPORT))
            except ValueError as error:
                _log.warning("%s: module %s sent a bad report: %s", self.name, module_id, error)
                member.report = None
        else:
            member.control = agent
            zero = properties.get("zero_position")
            member.zero_position = float(zero) if isinstance(zero, int | float) else None
        if member.resource is not None and member.control is not None:
            self.lost.pop(module_id, None)
        return True

    async def _on_membership(self, notices: list[JSONValue]) -> None:
        if not any([self._apply_notice(n) for n in notices]):
            return
        if self._changed_at is None:
            self._changed_at = time.perf_counter()
        if self._task_running():
            # The task's supervision sees `self.lost`; re-configuration waits for its end.
            return
        await self.reconfigure()

    # -- self-configuration -----------------------------------------------------------------
    async def reconfigure(self) -> None:
        """Recognise the robot from the modules registered now; (re-)register its skills."""
        async with self._configuring:
            await self._reconfigure()

    async def _reconfigure(self) -> None:
        begun = self._changed_at if self._changed_at is not None else time.perf_counter()
        self._changed_at = None
        complete = [
            m.report for m in self.members.values()
            if m.resource is not None and m.control is not None and m.report is not None
            and m.module_id not in self.lost
        ]
        reports = tuple(sorted(complete, key=lambda r: r.id))
        if not reports:
            state: RobotState = "degraded" if self.lost else "unconfigured"
            await self._unconfigure(state, self._lost_message() or "waiting for modules")
            return
        if reports == self._reports and self.robot is not None:
            return
        try:
            assembly = Assembly.from_port_reports(
                reports, base=self.base, effector=self.effector, name=self.robot_name
            )
            robot = recognise_structure(assembly, self.catalogue)
        except ModbotError as error:
            state = "degraded" if self.lost else "configuring"
            reason = "; ".join(filter(None, [self._lost_message(), str(error)]))
            await self._unconfigure(state, reason)
            return
        try:
            await self._configure_modules(robot)
        except ProtocolError as error:
            await self._unconfigure("configuring", f"configuring the modules: {error}")
            return
        self.robot = robot
        self.chain = tuple(m.id for m in robot.modules)
        self._reports = reports
        self.lost.clear()
        bounds = workspace_bounds(robot, WORKSPACE_SAMPLES)
        self._workspace = {
            "lower": [float(v) for v in bounds.lower],
            "upper": [float(v) for v in bounds.upper],
            "max_reach": float(bounds.max_reach),
            "exact": bool(bounds.exact),
        }
        await self._register()
        self.configuration_ms = (time.perf_counter() - begun) * 1e3
        self.configurations += 1
        self.robot_state = "ready"
        self.message = f"{robot.geometry} robot of {robot.n} modules: {', '.join(self.chain)}"
        _log.info("%s: configured in %.2f ms: %s", self.name, self.configuration_ms, self.message)
        self._publish_status()

    async def _configure_modules(self, robot: Robot) -> None:
        """Tell each module the inertia it moves (H_ii at mid-travel) and its gains."""
        models = joint_models(robot)
        calls = []
        for j, module in enumerate(robot.modules):
            control = self.members[module.id].control
            assert control is not None
            gains = default_gains(self.controller_kind, models[j], j)
            calls.append(
                self.request(
                    control,
                    "set_controller",
                    {
                        "kind": self.controller_kind,
                        "gains": gains.as_dict(),
                        "inertia": float(models[j].inertia),
                    },
                    timeout=self.request_timeout_s,
                )
            )
        await asyncio.gather(*calls)

    def _lost_message(self) -> str:
        return ", ".join(f"module {m!r} lost ({why})" for m, why in sorted(self.lost.items()))

    async def _unconfigure(self, state: RobotState, message: str) -> None:
        """No robot now; ``self.chain`` keeps the last one so that lost modules are named."""
        was_configured = self.robot is not None
        self.robot = None
        self._reports = ()
        self._workspace = None
        changed = self.robot_state != state or self.message != message
        self.robot_state, self.message = state, message
        if was_configured:
            await self._register()
        if changed or was_configured:
            self._publish_status()

    async def _register(self) -> None:
        """Register the skills this robot offers now, in its own area and the line's."""
        robot = self.robot
        parameters: dict[str, JSONValue] = {"robot": self.robot_name}
        skills = ["status", "stop"]
        if robot is not None:
            parameters.update(
                geometry=robot.geometry,
                dof=robot.n,
                joint_types="".join(robot.joint_types),
                modules=list(self.chain),
            )
            if self._workspace is not None:
                parameters.update(
                    workspace_lower=self._workspace["lower"],
                    workspace_upper=self._workspace["upper"],
                    max_reach=self._workspace["max_reach"],
                )
            skills = ["move", "follow", "home", "stop", "status"]
        specs = [
            SkillSpec(name, "composite", parameters, _INPUTS[name], _DOCS[name]) for name in skills
        ]
        await self.yellow_pages(self.directory).register(
            [self.area, self.line_area],
            skills=specs,
            properties={"role": names.ROLE_LEADER, "robot": self.robot_name,
                        "configured": robot is not None},
            lease=self.lease,
        )

    # -- telemetry --------------------------------------------------------------------------
    def _on_sample(self, topic: str, value: JSONValue) -> None:
        if not isinstance(value, dict):
            return
        module_id = value.get("module_id")
        if isinstance(module_id, str):
            self.latest[module_id] = value
            self.last_seen[module_id] = self.clock.now()
            if self.lost.get(module_id) == "silent" and not self._task_running():
                del self.lost[module_id]
                self.spawn(self.reconfigure(), name="re-configure: a module speaks again")

    async def joint_positions(self) -> np.ndarray:
        """The configured joints' latest measured positions (base to tip).

        Right after configuration the first samples may still be on their way: wait for
        them up to the telemetry timeout.
        """
        deadline = self.clock.now() + self.telemetry_timeout_s
        while True:
            missing = [m for m in self.chain if m not in self.latest]
            if not missing:
                return np.array([float(self.latest[m]["position"]) for m in self.chain])
            if self.clock.now() >= deadline:
                raise TaskFailed(
                    f"robot {self.robot_name!r}: no telemetry from module(s) {missing} "
                    f"within {self.telemetry_timeout_s} s",
                    {"modules": missing},
                )
            await self.clock.sleep(_SUPERVISION_PERIOD_S / 4)

    # -- status -----------------------------------------------------------------------------
    def robot_status(self) -> RobotStatus:
        robot = self.robot
        chain = self.chain if robot is not None else ()
        modules = []
        for module_id in sorted(set(self.members) | set(self.lost)):
            member = self.members.get(module_id)
            state = (
                "lost" if module_id in self.lost
                else "active" if module_id in chain
                else "connected"
            )
            modules.append(
                ModuleEntry(
                    id=module_id,
                    type=member.type if member else "",
                    joint=chain.index(module_id) if module_id in chain else None,
                    state=state,
                    host=member.host if member else "",
                    agents=[
                        a.name for a in (member.resource, member.control) if a is not None
                    ] if member else [],
                )
            )
        return RobotStatus(
            robot=self.robot_name,
            state=self.robot_state,
            geometry=robot.geometry if robot else None,
            joint_types="".join(robot.joint_types) if robot else None,
            dh=[
                DHEntry(theta=row.theta, d=row.d, a=row.a, alpha=row.alpha, joint=row.joint)
                for row in (robot.dh if robot else ())
            ],
            joint_limits=[(float(lo), float(hi)) for lo, hi in robot.joint_limits] if robot else [],
            modules=modules,
            workspace=self._workspace,
            task=self.task,
            configuration_ms=self.configuration_ms,
            message=self.message,
            time=self.clock.now(),
        )

    def _publish_status(self) -> None:
        self.platform.publish(self.status_topic, self.robot_status().to_json())

    @native_skill(doc="The robot's state, model, modules and current task (RobotStatus JSON)")
    def status(self) -> dict[str, JSONValue]:
        return self.robot_status().to_json()

    @native_skill(doc="Stop the current task: every joint holds where it is")
    async def stop(self) -> dict[str, JSONValue]:
        stopped = None
        if self._task_runner is not None and not self._task_runner.done():
            stopped = self.task.id if self.task else None
            self._task_runner.cancel()
        await self._hold_all(self.chain)
        return {"stopped": stopped}

    # -- tasks ------------------------------------------------------------------------------
    def _task_running(self) -> bool:
        return self._task_runner is not None and not self._task_runner.done()

    def _busy(self, action: str) -> str | None:
        if self._task_running():
            current = self.task.id if self.task else "?"
            return f"busy: task {current} is running; call stop first"
        return None

    def _require_ready(self) -> Robot:
        if self.robot is None or self.robot_state not in ("ready", "moving"):
            raise TaskFailed(
                f"robot {self.robot_name!r} is not ready ({self.robot_state}): {self.message}",
                {"state": self.robot_state},
            )
        return self.robot

    async def follow(
        self,
        points: list[list[float]],
        times: list[float],
        spline: str = "clamped",
        controller: str | None = None,
        rescale: bool = False,
    ) -> dict[str, JSONValue]:
        """Follow key points (x, y, z) at the given knot times; per-joint results."""
        return await self._run_task("follow", self._follow(points, times, spline, controller,
                                                            rescale))

    async def move(
        self, x: float, y: float, z: float, duration: float | None = None
    ) -> dict[str, JSONValue]:
        """Move the tool point to (x, y, z) from where it is, rest to rest."""
        return await self._run_task("move", self._move_to(x, y, z, duration))

    async def home(self) -> dict[str, JSONValue]:
        """Move every joint to its module's zero position."""
        return await self._run_task("home", self._home())

    async def _run_task(self, action: str, work: Any) -> dict[str, JSONValue]:
        task_id = f"{self.robot_name}-{next(self._task_ids)}"
        self.task = TaskStatus(id=task_id, action=action, state="running", progress=0.0)
        self._task_runner = asyncio.current_task()
        self.robot_state = "moving" if self.robot_state == "ready" else self.robot_state
        self._publish_status()
        try:
            result: dict[str, JSONValue] = await work
        except asyncio.CancelledError:
            self._finish_task("stopped", "stopped on request")
            raise TaskFailed(f"task {task_id} was stopped on request") from None
        except TaskFailed as error:
            self._finish_task("failed", str(error), details=error.details)
            raise
        except ModbotError as error:
            self._finish_task("failed", str(error))
            raise TaskFailed(str(error)) from None
        finally:
            self._task_runner = None
        results = [JointResult.model_validate(r) for r in result.get("results", [])]
        self._finish_task("succeeded", "done", results)
        return {"task_id": task_id, **result}

    def _finish_task(
        self,
        state: TaskState,
        message: str,
        results: list[JointResult] | None = None,
        details: dict[str, Any] | None = None,
    ) -> None:
        if self.task is not None:
            self.task = TaskStatus(
                id=self.task.id,
                action=self.task.action,
                state=state,
                progress=1.0 if state == "succeeded" else self.task.progress,
                message=message,
                results=results or [],
                details=details or {},
            )
        if self.robot_state == "moving":
            self.robot_state = "ready" if self.robot is not None else self.robot_state
        self._publish_status()
        if self._changed_at is not None or self.lost:
            self.spawn(self.reconfigure(), name="re-configure after a task")

    async def _follow(
        self,
        points: list[list[float]],
        times: list[float],
        spline: str,
        controller: str | None,
        rescale: bool,
    ) -> dict[str, JSONValue]:
        robot = self._require_ready()
        key_points = np.asarray(points, dtype=float)
        if key_points.ndim != 2 or key_points.shape[1] != 3:
            raise TaskFailed(f"points must be rows of (x, y, z), got shape {key_points.shape}")
        self._refuse_outside(robot, key_points)
        if controller is not None and controller != self.controller_kind:
            if controller not in CONTROLLER_KINDS:
                raise TaskFailed(
                    f"unknown controller {controller!r}; expected one of {list(CONTROLLER_KINDS)}"
                )
            self.controller_kind = controller
            await self._configure_modules(robot)
        plan = plan_trajectory(
            robot, key_points, times=times, spline=spline, rescale=rescale  # type: ignore[arg-type]
        )
        approached = await self._approach(robot, plan.joint_points[0])
        start, results = await self._execute(plan, progress=(0.1 if approached else 0.0, 1.0))
        return {
            "start_time": start,
            "duration_s": plan.duration,
            "time_scale": plan.time_scale,
            "approach": approached,
            "results": results,
        }

    def _refuse_outside(self, robot: Robot, points: np.ndarray) -> None:
        """Fail naming every key point the robot cannot reach, and why.

        `validate_key_points` names the joints whose limits a point needs beyond; a point
        off the reachable set of a robot with fewer than three joints needs no joint beyond
        its limits and is reported with its distance to the nearest reachable point
        (``joint``/``module_id`` null, ``excess_m`` that distance).
        """
        rejected = [_jsonable(r.as_dict()) for r in validate_key_points(robot, points)]
        reasons = [r.describe() for r in validate_key_points(robot, points)]
        named = {int(r["index"]) for r in rejected}
        for index, point in enumerate(points):
            if index in named:
                continue
            containment = robot.contains(point)
            if not containment.inside:
                rejected.append(
                    {
                        "index": index,
                        "point": [float(c) for c in point],
                        "joint": None,
                        "module_id": None,
                        "value": None,
                        "limit": None,
                        "excess_m": float(containment.distance),
                    }
                )
                reasons.append(f"point {index}: {containment}")
        if rejected:
            raise TaskFailed(
                f"{len(rejected)} key point(s) outside the workspace of robot "
                f"{self.robot_name!r}: {'; '.join(reasons)}",
                {"rejected_points": rejected},
            )

    async def _move_to(
        self, x: float, y: float, z: float, duration: float | None
    ) -> dict[str, JSONValue]:
        robot = self._require_ready()
        target = np.array([x, y, z], dtype=float)
        self._refuse_outside(robot, target[None, :])
        q_now = await self.joint_positions()
        q_target = np.asarray(robot.ik(target, q0=q_now).q, dtype=float)
        plan = self._joint_move(robot, q_now, q_target, duration)
        start, results = await self._execute(plan, progress=(0.0, 1.0))
        return {"start_time": start, "duration_s": plan.duration, "results": results}

    async def _home(self) -> dict[str, JSONValue]:
        robot = self._require_ready()
        zeros = []
        for module_id in self.chain:
            zero = self.members[module_id].zero_position
            zeros.append(0.0 if zero is None else zero)
        plan = self._joint_move(robot, await self.joint_positions(), np.array(zeros), None)
        start, results = await self._execute(plan, progress=(0.0, 1.0))
        return {"start_time": start, "duration_s": plan.duration, "results": results}

    def _joint_move(
        self, robot: Robot, start: np.ndarray, end: np.ndarray, duration: float | None
    ) -> TrajectoryPlan:
        """A rest-to-rest joint-space move, timed from the joints' speed limits."""
        limits = np.asarray(robot.joint_limits, dtype=float)
        end = np.clip(end, limits[:, 0], limits[:, 1])
        start = np.clip(start, limits[:, 0], limits[:, 1])
        if duration is None:
            speed = MOVE_SPEED_FRACTION * np.asarray(robot.velocity_limits, dtype=float)
            duration = max(MOVE_MIN_S, float(np.max(1.5 * np.abs(end - start) / speed)))
        if not (math.isfinite(duration) and duration > 0):
            raise TaskFailed(f"move duration must be > 0 s, got {duration}")
        return plan_trajectory(
            robot, np.vstack([start, end]), times=[0.0, duration], space="joint",
            spline="clamped", rescale=True,
        )

    async def _approach(self, robot: Robot, first: np.ndarray) -> bool:
        """Bring the joints to a trajectory's first point if they are not there already."""
        q_now = await self.joint_positions()
        tolerance = np.where(np.array(robot.joint_types) == "P", 1e-3, 1e-2)
        if np.all(np.abs(q_now - first) <= tolerance):
            return False
        plan = self._joint_move(robot, q_now, first, None)
        await self._execute(plan, progress=(0.0, 0.1), settle_s=0.0)
        return True

    async def _execute(
        self, plan: TrajectoryPlan, *, progress: tuple[float, float], settle_s: float | None = None
    ) -> tuple[float, list[dict[str, JSONValue]]]:
        """Send every joint its trajectory with one start time, supervise, gather results.

        Returns the common start time (platform clock) and the per-joint results.
        """
        settle = self.settle_s if settle_s is None else settle_s
        task_id = self.task.id if self.task else ""
        chain = self.chain
        start = self.clock.now() + self.lead_s
        calls = [
            self._request_module(
                module_id,
                "follow",
                {"trajectory": trajectory.to_dict(), "start_time": start, "task_id": task_id},
            )
            for module_id, trajectory in zip(chain, plan.joints, strict=True)
        ]
        outcomes = await asyncio.gather(*calls, return_exceptions=True)
        for module_id, outcome in zip(chain, outcomes, strict=True):
            if isinstance(outcome, BaseException):
                await self._hold_all(chain)
                raise TaskFailed(
                    f"module {module_id!r} did not take its trajectory: {outcome}; the robot "
                    "holds its position",
                    {"module_id": module_id},
                ) from None
        end = start + plan.duration
        done_at = end + settle
        next_status = self.clock.now()
        while True:
            now = self.clock.now()
            lost = self._silent_modules(now) + [m for m in chain if m in self.lost]
            if lost:
                await self._abort(sorted(set(lost)))
            if now >= done_at:
                break
            fraction = min(max((now - start) / max(plan.duration, 1e-9), 0.0), 1.0)
            if now >= next_status and self.task is not None:
                low, high = progress
                self.task = self.task.model_copy(update={"progress": low + (high - low) * fraction})
                self._publish_status()
                next_status = now + _STATUS_PERIOD_S
            await self.clock.sleep(min(_SUPERVISION_PERIOD_S, max(done_at - now, 0.0)))
        return start, await self._results(task_id)

    def _silent_modules(self, now: float) -> list[str]:
        timeout = self.telemetry_timeout_s
        return [m for m in self.chain if now - self.last_seen.get(m, -math.inf) > timeout]

    async def _abort(self, lost: list[str]) -> None:
        for module_id in lost:
            self.lost.setdefault(module_id, "silent")
        others = [m for m in self.chain if m not in lost]
        held = await self._hold_all(others)
        self.robot_state = "degraded"
        reasons = ", ".join(f"{m} ({self.lost[m]})" for m in lost)
        raise LostModule(
            f"module {lost[0]!r} lost during the task: {reasons}; the other modules hold "
            f"their positions ({', '.join(others) or 'none'})",
            {"module_id": lost[0], "lost_modules": lost, "held": held},
        )

    async def _hold_all(self, modules: tuple[str, ...] | list[str]) -> dict[str, float]:
        """Tell each module to hold where it is now; returns the positions they hold."""
        calls = [self._request_module(m, "hold", {}) for m in modules]
        outcomes = await asyncio.gather(*calls, return_exceptions=True)
        return {
            m: float(o) for m, o in zip(modules, outcomes, strict=True)
            if isinstance(o, int | float)
        }

    async def _request_module(
        self, module_id: str, action: str, args: dict[str, JSONValue]
    ) -> JSONValue:
        member = self.members.get(module_id)
        if member is None or member.control is None:
            raise TaskFailed(f"module {module_id!r} has no control agent registered")
        return await self.request(member.control, action, args, timeout=self.request_timeout_s)

    async def _results(self, task_id: str) -> list[dict[str, JSONValue]]:
        statuses = await asyncio.gather(
            *(self._request_module(m, "status", {}) for m in self.chain)
        )
        results = []
        for j, (module_id, status) in enumerate(zip(self.chain, statuses, strict=True)):
            tracking = status.get("tracking") if isinstance(status, dict) else None
            if not isinstance(tracking, dict) or tracking.get("task_id") != task_id:
                raise TaskFailed(f"module {module_id!r} reports no tracking for task {task_id}")
            results.append(
                {
                    "joint": j,
                    "module_id": module_id,
                    "rms_error_m": float(tracking["rms_error_m"]),
                    "max_error_m": float(tracking["max_error_m"]),
                    "final_error_m": float(tracking["final_error_m"]),
                    "samples": int(tracking["samples"]),
                }
            )
        return results


def _plain(value: Any) -> JSONValue:
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value)
    return [_plain(v) for v in value]


def _jsonable(data: dict[str, Any]) -> dict[str, JSONValue]:
    """A dict of numbers, strings and sequences as plain JSON (numpy scalars converted)."""
    return {k: _plain(v) for k, v in data.items()}


_INPUTS: dict[str, dict[str, str]] = {
    "move": {"x": "float", "y": "float", "z": "float", "duration": "float?"},
    "follow": {"points": "list[list[float]]", "times": "list[float]", "spline": "str?",
               "controller": "str?", "rescale": "bool?"},
    "home": {},
    "stop": {},
    "status": {},
}
_DOCS: dict[str, str] = {
    "move": "Move the tool point to (x, y, z), rest to rest",
    "follow": "Follow key points at knot times (validate, IK, splines, per-joint control)",
    "home": "Move every joint to its module's zero position",
    "stop": "Stop the current task; every joint holds where it is",
    "status": "The robot's state, model, modules and task (RobotStatus JSON)",
}


class _MembershipReader(CyclicBehaviour):
    def __init__(self, subscription: Subscription) -> None:
        super().__init__("membership")
        self.subscription = subscription

    async def run(self) -> None:
        first = await self.subscription.get()
        if first is None:
            if self.subscription.ended:
                self.finish()
            return
        leader = self.agent
        assert isinstance(leader, CoalitionLeader)
        await leader._on_membership([first, *self.subscription.pending()])


class _TelemetryReader(CyclicBehaviour):
    def __init__(self, subscription: TopicSubscription) -> None:
        super().__init__("telemetry")
        self.subscription = subscription

    async def run(self) -> None:
        sample = await self.subscription.get()
        if sample is None:
            self.finish()
            return
        leader = self.agent
        assert isinstance(leader, CoalitionLeader)
        leader._on_sample(*sample)
        for topic, value in self.subscription.take_all():
            leader._on_sample(topic, value)
