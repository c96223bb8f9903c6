"""The robot model: module catalogue, assembly, structure recognition, kinematics, dynamics.

A plain library (no agents, no time, no I/O beyond reading catalogue and assembly files):

    robot = load("examples/cartesian_3dof.toml")
    robot.geometry, robot.dh, robot.fk(q), robot.ik(point), robot.mass_matrix(q)
"""

from modbot.model.assembly import (
    Assembly,
    BaseInstance,
    Connection,
    EffectorInstance,
    ModuleInstance,
    ModuleReport,
    PortReport,
    load_assembly,
)
from modbot.model.catalogue import (
    BaseType,
    Catalogue,
    ConnectorType,
    EffectorType,
    ModuleType,
    load_catalogue,
)
from modbot.model.chain import JointModule
from modbot.model.dh import DHRow
from modbot.model.errors import AssemblyError, CatalogueError, UnreachableError
from modbot.model.ik import Containment, IKResult, JointViolation
from modbot.model.links import LinkSpec, ToolSpec
from modbot.model.recognition import load, recognise_structure
from modbot.model.robot import Robot

__all__ = [
    "Assembly",
    "AssemblyError",
    "BaseInstance",
    "BaseType",
    "Catalogue",
    "CatalogueError",
    "Connection",
    "ConnectorType",
    "Containment",
    "DHRow",
    "EffectorInstance",
    "EffectorType",
    "IKResult",
    "JointModule",
    "JointViolation",
    "LinkSpec",
    "ModuleInstance",
    "ModuleReport",
    "ModuleType",
    "PortReport",
    "Robot",
    "ToolSpec",
    "UnreachableError",
    "load",
    "load_assembly",
    "load_catalogue",
    "recognise_structure",
]
