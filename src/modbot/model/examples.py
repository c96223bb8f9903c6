"""Where the example assemblies live, so the demo and the tests find them from anywhere.

The examples ship inside the package (``modbot/examples``: assemblies and the case-study
key points), so ``modbot demo`` works from any directory and from a plain ``pip install``;
the repository's top-level ``examples/`` is a link to the same folder.
"""

from __future__ import annotations

from pathlib import Path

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
