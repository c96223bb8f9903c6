"""Where the example assemblies live, so the demo and the tests find them from anywhere.

The examples are the repository's ``examples/*.toml``. They are found beside the source tree
(editable installs, a checkout) or under the current directory.
"""

from __future__ import annotations

from pathlib import Path

from modbot.errors import ModbotError

EXAMPLES = ("cartesian_3dof", "cylindrical_3dof", "scara_3dof", "arm_6dof")


def examples_directory() -> Path:
    candidates = [Path(__file__).resolve().parents[3] / "examples", Path.cwd() / "examples"]
    for candidate in candidates:
        if (candidate / f"{EXAMPLES[0]}.toml").is_file():
            return candidate
    searched = ", ".join(str(c) for c in candidates)
    raise ModbotError(f"cannot find the example assemblies; looked in {searched}")


def example_path(name: str) -> Path:
    """The path of a shipped example assembly, by name (with or without ``.toml``)."""
    stem = name.removesuffix(".toml")
    if stem not in EXAMPLES:
        raise ModbotError(f"unknown example '{name}'; examples: {', '.join(EXAMPLES)}")
    return examples_directory() / f"{stem}.toml"
