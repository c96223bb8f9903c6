"""Generated serial chains of any length, from the shipped catalogue's parts.

The scaling benchmark and tests need robots of 3 to 12 modules whose Jacobian has full
rank (min(n, 6)) away from isolated singularities. Repeating one module and one connector
does not give that: parallel rotary axes span no more than a planar arm, and linear modules
joined by plates only repeat three directions. `serial_chain` therefore alternates module
types (three rotary, one linear) and connectors (elbow brackets in both pin orientations,
then an arm), so consecutive joint axes keep turning out of each other's plane. This cycle
was chosen among the catalogue's module and connector cycles for the largest smallest
singular value of the Jacobian over random configurations of 3 to 12 modules (≈ 0.09).
"""

from __future__ import annotations

from modbot.errors import ModbotError
from modbot.model.assembly import Assembly

#: Module types, cycled along the chain (three rotary modules, then a linear one).
MODULE_CYCLE = ("rotary-dsm-32-270",) * 3 + ("linear-dgpil-32-300",)
#: (connector, orientation) joining consecutive modules, cycled along the chain.
CONNECTOR_CYCLE = (
    ("aux-2-elbow-100", 1),
    ("aux-2-elbow-100", 0),
    ("aux-2-arm-250", 0),
)
MAX_MODULES = 64


def serial_chain(modules: int, *, name: str | None = None) -> Assembly:
    """A floor-mounted serial chain of ``modules`` active modules ending in a gripper."""
    if isinstance(modules, bool) or not isinstance(modules, int) \
            or not 1 <= modules <= MAX_MODULES:
        raise ModbotError(
            f"a generated chain has 1 to {MAX_MODULES} modules (an integer), got {modules!r}"
        )
    ids = [f"m{index + 1}" for index in range(modules)]
    connections: list[dict[str, object]] = [
        {"from": "base", "to": ids[0], "connector": "aux-1-base"}
    ]
    for index in range(1, modules):
        connector, orientation = CONNECTOR_CYCLE[(index - 1) % len(CONNECTOR_CYCLE)]
        connections.append({"from": ids[index - 1], "to": ids[index], "connector": connector,
                            "orientation": orientation})
    connections.append({"from": ids[-1], "to": "effector", "connector": "aux-3-tool"})
    return Assembly.model_validate({
        "name": name or f"chain_{modules}",
        "description": f"generated serial chain of {modules} modules",
        "base": {"type": "base-floor"},
        "effector": {"type": "gripper-parallel"},
        "modules": [
            {"id": module_id, "type": MODULE_CYCLE[index % len(MODULE_CYCLE)]}
            for index, module_id in enumerate(ids)
        ],
        "connections": connections,
    })
