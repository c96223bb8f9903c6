"""modbot: plug-and-produce modular robot arms driven by mechatronic agents.

The public API is re-exported here; everything else is an implementation detail whose
names may change. `tests/test_public_api.py` pins this list.
"""

from modbot.errors import ModbotError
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
__version__ = "0.1.0"
