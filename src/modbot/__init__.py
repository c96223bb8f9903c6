"""modbot: plug-and-produce modular robot arms driven by mechatronic agents.

The public API is re-exported here; everything else is an implementation detail whose
names may change. `tests/test_public_api.py` pins this list.

The robot-model names are imported on first use (PEP 562): importing a subpackage such as
`modbot.agents` — the generic agent runtime, which knows nothing about robots — must not
pay half a second for numba, pinocchio and the model's kernels.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

from modbot.errors import ModbotError

if TYPE_CHECKING:
    from modbot.model import (
        Assembly,
        AssemblyError,
        Catalogue,
        CatalogueError,
        Robot,
        UnreachableError,
        load,
        load_assembly,
        load_catalogue,
        recognise_structure,
    )

__all__ = [
    "Assembly",
    "AssemblyError",
    "Catalogue",
    "CatalogueError",
    "ModbotError",
    "Robot",
    "UnreachableError",
    "load",
    "load_assembly",
    "load_catalogue",
    "recognise_structure",
]

try:
    # The one version source is pyproject.toml; an installed package carries it.
    __version__ = version("modbot")
except PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"

_FROM_MODEL = frozenset(__all__) - {"ModbotError"}


def __getattr__(name: str) -> Any:
    if name in _FROM_MODEL:
        value = getattr(importlib.import_module("modbot.model"), name)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'modbot' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
