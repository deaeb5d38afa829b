"""The robot's 15 CAN drive nodes: name, kind and node ID.

Node IDs are configuration; DEFAULT_NODES is the layout the committed DBC is generated
for. The kind fixes what a drive's PDOs carry (see can_bus.dbc).
"""
from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass

from cosim.numbers import whole_in


class DriveKind(enum.Enum):
    CRAWLER = "crawler"  # track drive, cyclic synchronous velocity on the sprocket
    SEA = "sea"          # hinge series elastic actuator, cyclic synchronous torque (position optional)
    ROLL = "roll"        # module roll motor, cyclic synchronous velocity (position optional)


# Order = node-ID order of the defaults; also the order `--nodes N` takes the first N from.
DEFAULT_NODES: dict[str, int] = {
    "M1L": 1, "M1R": 2, "M2L": 3, "M2R": 4, "M3L": 5, "M3R": 6,
    "M1H1": 7, "M1H2": 8, "M2H1": 9, "M2H2": 10, "M3H1": 11, "M3H2": 12,
    "M1": 13, "M2": 14, "M3": 15,
}

# CANopen node IDs are 1..127 (0 addresses all nodes in NMT).
NODE_ID_MIN, NODE_ID_MAX = 1, 127


def kind_of(name: str) -> DriveKind:
    """The kind a drive name denotes: M<i>L/R crawler, M<i>H<k> hinge SEA, M<i> roll."""
    if name in ("M1L", "M1R", "M2L", "M2R", "M3L", "M3R"):
        return DriveKind.CRAWLER
    if name in ("M1H1", "M1H2", "M2H1", "M2H2", "M3H1", "M3H2"):
        return DriveKind.SEA
    if name in ("M1", "M2", "M3"):
        return DriveKind.ROLL
    raise ValueError(f"unknown drive {name!r} (known: {', '.join(DEFAULT_NODES)})")


@dataclass(frozen=True)
class Drive:
    name: str
    kind: DriveKind
    node_id: int


def drives(nodes: Mapping[str, int] | None = None) -> list[Drive]:
    """The drives of a node-ID mapping (default DEFAULT_NODES), sorted by node ID.

    Raises ValueError on an unknown name, an ID outside 1..127 or a duplicate ID."""
    nodes = DEFAULT_NODES if nodes is None else nodes
    out: list[Drive] = []
    seen: dict[int, str] = {}
    for name, nid in nodes.items():
        kind = kind_of(name)
        if not whole_in(nid, NODE_ID_MIN, NODE_ID_MAX):
            raise ValueError(f"drive {name}: node ID {nid!r} is not an integer in {NODE_ID_MIN}..{NODE_ID_MAX}")
        if nid in seen:
            raise ValueError(f"drives {seen[nid]} and {name} share node ID {nid}")
        seen[nid] = name
        out.append(Drive(name, kind, nid))
    return sorted(out, key=lambda d: d.node_id)
