"""Structure recognition (R-SC-1): from an assembly to a `Robot`.

Order the chain from the base and resolve every part's type, compose the fixed frames with
the joint motions into links, derive the DH table from them, classify the geometry, and
prepare the kinematics (closed-form solver where the geometry has one) and dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from modbot.model import kernels
from modbot.model.assembly import Assembly, load_assembly
from modbot.model.catalogue import Catalogue, load_catalogue
from modbot.model.chain import resolve_chain
from modbot.model.closed_form import closed_form_solver
from modbot.model.dh import axis_lines, derive_dh, zero_frames
from modbot.model.errors import AssemblyError
from modbot.model.ik import ChainKinematics, restart_table
from modbot.model.links import build_links
from modbot.model.robot import Robot
from modbot.model.structure import classify

RESTARTS = 128


def recognise_structure(assembly: Assembly, catalogue: Catalogue) -> Robot:
    chain = resolve_chain(assembly, catalogue)
    links, tool = build_links(chain)
    dh_model = derive_dh(links, tool.parent_to_tool)
    frames = zero_frames(links)
    tool_pose = frames[-1] @ tool.parent_to_tool
    lines = axis_lines(links)
    joint_types = [link.joint for link in links]
    geometry = classify(joint_types, [direction for _, direction in lines])
    lower = np.array([link.limits[0] for link in links])
    upper = np.array([link.limits[1] for link in links])
    kinematics = ChainKinematics(
        placements=np.ascontiguousarray(np.stack([link.parent_to_joint for link in links])),
        kinds=np.array(
            [kernels.PRISMATIC if j == "P" else kernels.REVOLUTE for j in joint_types],
            dtype=np.int64,
        ),
        tool=np.ascontiguousarray(tool.parent_to_tool),
        lower=lower,
        upper=upper,
        module_ids=tuple(link.module_id for link in links),
        solver=closed_form_solver(geometry, lines, tool_pose[:3, 3]),
        restarts=restart_table(lower, upper, RESTARTS),
        middle=0.5 * (lower + upper),
    )
    return Robot(
        assembly=assembly,
        chain=chain,
        links=links,
        tool_link=tool,
        dh_model=dh_model,
        geometry=geometry,
        kinematics=kinematics,
    )


def load(
    path: str | Path,
    catalogue: Catalogue | None = None,
    *,
    type_files: Sequence[str | Path] = (),
) -> Robot:
    """Read, validate and recognise an assembly file.

    ``catalogue=None`` uses the shipped catalogue plus ``type_files`` and any files the
    assembly lists under ``types = [...]`` (paths relative to the assembly file). An explicit
    catalogue is used as given.
    """
    assembly = load_assembly(path)
    if catalogue is None:
        catalogue = load_catalogue(*type_files, *assembly.types)
    try:
        return recognise_structure(assembly, catalogue)
    except AssemblyError as error:  # name the file, as the assembly's own checks do
        raise AssemblyError(f"{path}: {error}") from None
