"""Self-configuration: from the modules' port reports to a robot, its settings and skills.

The leader's re-configuration is the sequence `recognise` → `module_settings` (sent to each
control agent) → `workspace_summary` → `skill_offer` (registered in the yellow pages). Each
step here is a pure function of the reports and the model, so it can be read and tested
without agents; the leader (`modbot.mechatronic.leader.agent`) does the messaging.
"""

from __future__ import annotations

from typing import Any

from modbot.agents import SkillSpec
from modbot.agents.message import JSONValue
from modbot.mechatronic import names
from modbot.model import Assembly, Catalogue, ModuleReport, Robot, recognise_structure
from modbot.model.summary import workspace_bounds
from modbot.motion import default_gains
from modbot.motion.joint_models import joint_models

#: Samples of the joint space from which the workspace bounds are estimated.
WORKSPACE_SAMPLES = 256

SKILL_INPUTS: dict[str, dict[str, str]] = {
    "move": {"x": "float", "y": "float", "z": "float", "duration": "float?"},
    "follow": {"points": "list[list[float]]", "times": "list[float]", "spline": "str?",
               "controller": "str?", "rescale": "bool?"},
    "home": {},
    "stop": {},
    "status": {},
}
SKILL_DOCS: dict[str, str] = {
    "move": "Move the tool point to (x, y, z), rest to rest",
    "follow": "Follow key points at knot times (validate, IK, splines, per-joint control)",
    "home": "Move every joint to its module's zero position",
    "stop": "Stop the current task; every joint holds where it is",
    "status": "The robot's state, model, modules and task (RobotStatus JSON)",
}


def recognise(
    reports: tuple[ModuleReport, ...],
    *,
    base: str,
    effector: str,
    name: str,
    catalogue: Catalogue,
) -> Robot:
    """The robot the port reports describe, between the passive ``base`` and ``effector``.

    Raises the model's `ModbotError` when the reports do not form one recognisable chain.
    """
    assembly = Assembly.from_port_reports(reports, base=base, effector=effector, name=name)
    return recognise_structure(assembly, catalogue)


def module_settings(robot: Robot, controller: str) -> list[dict[str, JSONValue]]:
    """Per joint (base to tip), the ``set_controller`` arguments for its control agent.

    Each module is told the law ``controller``, its default gains and the inertia it moves
    (H_ii at mid-travel), which only the whole robot's model knows.
    """
    models = joint_models(robot)
    settings: list[dict[str, JSONValue]] = []
    for j in range(robot.n):
        gains = default_gains(controller, models[j], j)
        settings.append(
            {"kind": controller, "gains": gains.as_dict(), "inertia": float(models[j].inertia)}
        )
    return settings


def workspace_summary(robot: Robot, samples: int = WORKSPACE_SAMPLES) -> dict[str, Any]:
    """The robot's workspace bounds as JSON: ``lower``, ``upper``, ``max_reach``, ``exact``."""
    bounds = workspace_bounds(robot, samples)
    return {
        "lower": [float(v) for v in bounds.lower],
        "upper": [float(v) for v in bounds.upper],
        "max_reach": float(bounds.max_reach),
        "exact": bool(bounds.exact),
    }


def skill_offer(
    robot_name: str,
    robot: Robot | None,
    chain: tuple[str, ...],
    workspace: dict[str, Any] | None,
) -> tuple[list[SkillSpec], dict[str, JSONValue]]:
    """The composite skills and registration properties the robot offers now.

    Unconfigured, a robot only offers ``status`` and ``stop``; configured, also the tasks,
    with its geometry, joints, modules and workspace as skill parameters.
    """
    parameters: dict[str, JSONValue] = {"robot": robot_name}
    skills = ["status", "stop"]
    if robot is not None:
        parameters.update(
            geometry=robot.geometry,
            dof=robot.n,
            joint_types="".join(robot.joint_types),
            modules=list(chain),
        )
        if workspace is not None:
            parameters.update(
                workspace_lower=workspace["lower"],
                workspace_upper=workspace["upper"],
                max_reach=workspace["max_reach"],
            )
        skills = ["move", "follow", "home", "stop", "status"]
    specs = [
        SkillSpec(name, "composite", parameters, SKILL_INPUTS[name], SKILL_DOCS[name])
        for name in skills
    ]
    properties: dict[str, JSONValue] = {
        "role": names.ROLE_LEADER, "robot": robot_name, "configured": robot is not None,
    }
    return specs, properties
