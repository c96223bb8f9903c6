"""Where the example assemblies live, so the demo and the tests find them from anywhere.

The examples ship inside the package (``modbot/examples``: assemblies and the case-study
key points), so ``modbot demo`` works from any directory and from a plain ``pip install``;
the repository's top-level ``examples/`` is a link to the same folder.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

from modbot.errors import ModbotError

EXAMPLES = ("cartesian_3dof", "cylindrical_3dof", "scara_3dof", "arm_6dof")


def examples_directory() -> Path:
    directory = Path(__file__).resolve().parent.parent / "examples"
    if not (directory / f"{EXAMPLES[0]}.toml").is_file():
        raise ModbotError(f"the example assemblies are missing from the installation: {directory}")
    return directory


def example_path(name: str) -> Path:
    """The path of a shipped example assembly, by name (with or without ``.toml``)."""
    stem = name.removesuffix(".toml")
    if stem not in EXAMPLES:
        raise ModbotError(f"unknown example '{name}'; examples: {', '.join(EXAMPLES)}")
    return examples_directory() / f"{stem}.toml"


_CHAIN_MODULES = ("rotary-dsm-32-270", "linear-dgpil-32-300")
_CHAIN_LINKS = ("aux-2-elbow-100", "aux-2-link", "aux-2-arm-200")


def chain_assembly(count: int, name: str | None = None) -> dict[str, Any]:
    """An assembly document of ``count`` modules in series, built from shipped types.

    For scaling measurements and tests of long chains: rotary and linear modules alternate
    (two rotary, one linear), joined by elbow brackets, plates and arms in turn with their
    orientations alternating, so consecutive axes differ and the chain has no repeating
    symmetry that would make its Jacobian lose rank. Write it with any TOML writer, or give
    it to `modbot.model.Assembly.model_validate`.
    """
    if count < 1:
        raise ModbotError(f"a chain needs at least one module, got {count}")
    ids = [f"m{i}" for i in range(count)]
    modules = [{"id": m, "type": _CHAIN_MODULES[int(i % 3 == 2)]} for i, m in enumerate(ids)]
    ends = ["base", *ids, "effector"]
    connections = []
    for i, (start, end) in enumerate(itertools.pairwise(ends)):
        if start == "base":
            connector = "aux-1-base"
        elif end == "effector":
            connector = "aux-3-tool"
        else:
            connector = _CHAIN_LINKS[i % len(_CHAIN_LINKS)]
        connections.append({"from": start, "to": end, "connector": connector,
                            "orientation": (i // len(_CHAIN_LINKS)) % 2})
    return {
        "name": name or f"chain_{count}",
        "base": {"type": "base-floor"},
        "effector": {"type": "suction-flat"},
        "modules": modules,
        "connections": connections,
    }
