"""The robot model the dashboard checks key points against, recognised as the leader does.

The leader's RobotStatus carries the DH table and the limits but not the model itself, and
over Zenoh the dashboard has no leader object to ask. It has what the leader had, though:
every resource agent's yellow-pages registration holds its module's port report. So the
dashboard rebuilds the assembly from the reports of the modules the status calls active and
runs the same structure recognition (`modbot.model`), then checks that its DH table is the
one the leader published — a dashboard whose base or effector type differs from the
leader's says so instead of flagging points against the wrong workspace.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from modbot.errors import ModbotError
from modbot.mechatronic import names
from modbot.mechatronic.resource import PROPERTY_REPORT
from modbot.model import Assembly, Catalogue, ModuleReport, Robot, load_catalogue
from modbot.model.recognition import recognise_structure

logger = logging.getLogger(__name__)

#: The leader's default passive ends (no module can sense them).
DEFAULT_BASE = "base-floor"
DEFAULT_EFFECTOR = "suction-flat"
_DH_TOLERANCE = 1e-9


class ModelMismatch(ModbotError):
    """The model recognised here differs from the one the leader published."""


class RobotRecogniser:
    """Robot models from the modules' port reports, cached per set of reports."""

    def __init__(
        self,
        *,
        base: str = DEFAULT_BASE,
        effector: str = DEFAULT_EFFECTOR,
        catalogue: Catalogue | None = None,
    ) -> None:
        self.base = base
        self.effector = effector
        self.catalogue = catalogue if catalogue is not None else load_catalogue()
        self.problem = ""
        self._cache: dict[tuple[ModuleReport, ...], Robot] = {}

    def robot_for(
        self, status: dict[str, Any], agents: dict[str, dict[str, Any]]
    ) -> Robot | None:
        """The model of the robot ``status`` describes, or None (``problem`` says why)."""
        self.problem = ""
        if status.get("state") not in ("ready", "moving") or not status.get("dh"):
            self.problem = f"robot {status.get('robot')} is {status.get('state')}"
            return None
        active = [
            m["id"] for m in status.get("modules", [])
            if isinstance(m, dict) and m.get("state") == "active"
        ]
        reports = _reports(agents)
        missing = [module for module in active if module not in reports]
        if missing:
            self.problem = f"no port report yet from module(s) {', '.join(missing)}"
            return None
        key = tuple(sorted((reports[m] for m in active), key=lambda r: r.id))
        robot = self._cache.get(key)
        if robot is None:
            try:
                assembly = Assembly.from_port_reports(
                    key, base=self.base, effector=self.effector, name=str(status.get("robot"))
                )
                robot = recognise_structure(assembly, self.catalogue)
                _check_same(robot, status)
            except ModbotError as error:
                self.problem = str(error)
                logger.warning("dashboard: cannot derive the robot model: %s", error)
                return None
            self._cache[key] = robot
        return robot


def _reports(agents: dict[str, dict[str, Any]]) -> dict[str, ModuleReport]:
    found = {}
    for entry in agents.values():
        properties = entry.get("properties") or {}
        if entry.get("state") != "registered" or properties.get("role") != names.ROLE_RESOURCE:
            continue
        try:
            report = ModuleReport.model_validate(properties.get(PROPERTY_REPORT))
        except (ValueError, ModbotError):
            continue
        found[report.id] = report
    return found


def _check_same(robot: Robot, status: dict[str, Any]) -> None:
    published = status.get("dh", [])
    rows = [(r.theta, r.d, r.a, r.alpha) for r in robot.dh]
    theirs = [
        (float(r["theta"]), float(r["d"]), float(r["a"]), float(r["alpha"])) for r in published
    ]
    same = len(rows) == len(theirs) and all(
        math.isclose(a, b, abs_tol=_DH_TOLERANCE)
        for mine, other in zip(rows, theirs, strict=True)
        for a, b in zip(mine, other, strict=True)
    )
    if not same:
        raise ModelMismatch(
            f"robot {status.get('robot')}: the DH table recognised here ({rows}) differs from "
            f"the leader's ({theirs}); start the dashboard with the leader's base and effector "
            "types (--base, --effector)"
        )
