"""Pipe network from a TOML-style dict, with validation that names key, segment and range.

Layout (SI units; angles only in keys ending in _deg):

    [pipe]
    start = [0.0, 0.0]        # m, centre-line start point (default [0, 0])
    direction_deg = 90.0      # start direction: 0 = +x horizontal, 90 = vertically up
    diameter = 0.075          # optional default inner diameter of the segments, m
    mu = 0.7                  # optional default wall friction of the segments

    [[pipe.segment]]
    type = "straight"         # length, diameter, mu
    length = 0.5

    [[pipe.segment]]
    type = "elbow"            # angle_deg (> 0 turns left), bend_radius, diameter, mu
    angle_deg = -90.0
    bend_radius = 0.0975      # m, centre-line radius Rc (or inner_wall_radius = Rc - D/2)

    [[pipe.segment]]
    type = "reducer"          # alias "cone": length, diameter_in, diameter_out, mu
    length = 0.1
    diameter_in = 0.075
    diameter_out = 0.065

    [[pipe.segment]]
    type = "straight"
    length = 0.5
    diameter = 0.065
    mu = 0.55                 # glossy paper on this stretch

Segments are numbered from 0 in messages, as in the TOML array: pipe.segment[2] is the
third [[pipe.segment]] table.
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cosim.numbers import is_finite
from cosim.suggest import did_you_mean

from .errors import PipeSpecError
from .network import DIAMETER_TOLERANCE, Network
from .segments import MU_MAX, Cone, Elbow, Segment, Straight

PIPE_KEYS = {
    "start": "[x, y] centre-line start point in m",
    "direction_deg": "start direction in deg (0 = +x, 90 = vertically up)",
    "diameter": "default inner diameter of the segments in m (> 0)",
    "mu": f"default wall friction of the segments (0 < mu <= {MU_MAX:g})",
    "segment": "the segments, an array of [[pipe.segment]] tables",
}
_DIAM = "inner diameter in m (> 0)"
_MU = f"wall friction coefficient (0 < mu <= {MU_MAX:g})"
# type -> {key: what it is and its range}; 'type' and 'name' are common to all.
SEGMENT_KEYS: dict[str, dict[str, str]] = {
    "straight": {"length": "length in m (> 0)", "diameter": _DIAM, "mu": _MU},
    "reducer": {"length": "length of the conical transition in m (> 0)",
                "diameter_in": "inner diameter at the start in m (> 0)",
                "diameter_out": "inner diameter at the end in m (> 0)", "mu": _MU},
    "elbow": {"angle_deg": "signed bend angle in deg (> 0 turns left; 0 < |angle_deg| < 360)",
              "bend_radius": "centre-line bend radius Rc in m (>= diameter/2)",
              "inner_wall_radius": "inner-wall radius Rc - D/2 in m (>= 0), instead of "
                                   "bend_radius",
              "diameter": _DIAM, "mu": _MU},
}
SEGMENT_KEYS["cone"] = SEGMENT_KEYS["reducer"]
COMMON_KEYS = {"type": "segment type", "name": "optional label"}
# Keys a segment may take from the [pipe] defaults.
_DEFAULTED = ("diameter", "mu")


def _did_you_mean(key: str, known: list[str]) -> str:
    return did_you_mean(key, known, n=1, list_when_none=False)


def _number(where: str, key: str, value: object, what: str) -> float:
    if not is_finite(value):
        raise PipeSpecError(f"{where}: {key} must be a finite number ({what}), got {value!r}")
    return float(value)


def _unknown_key(where: str, key: str, known: list[str], kind: str | None = None) -> PipeSpecError:
    other = ""
    if kind is not None:
        owners = sorted(t for t, keys in SEGMENT_KEYS.items() if key in keys and t != "cone")
        if owners:
            other = f"; {key!r} belongs to {' and '.join(owners)} segments"
    return PipeSpecError(f"{where}: unknown key {key!r}{_did_you_mean(key, known)}{other}; "
                         f"allowed keys: {', '.join(sorted(known))}")


def _segment(where: str, table: object, defaults: Mapping[str, float]) -> Segment:
    if not isinstance(table, Mapping):
        raise PipeSpecError(f"{where} must be a table of keys, got {table!r}")
    kind = table.get("type")
    types = sorted(SEGMENT_KEYS)
    if kind is None:
        raise PipeSpecError(f"{where}: missing key 'type'; allowed types: {', '.join(types)}")
    if kind not in SEGMENT_KEYS:
        hint = _did_you_mean(str(kind), types)
        raise PipeSpecError(f"{where}: unknown segment type {kind!r}{hint}; "
                            f"allowed types: {', '.join(types)}")
    keys = SEGMENT_KEYS[kind]
    where = f"{where} ({kind})"
    known = sorted(set(keys) | set(COMMON_KEYS))
    for key in table:
        if key not in known:
            raise _unknown_key(where, key, known, kind)
    values: dict[str, Any] = {k: defaults[k] for k in _DEFAULTED if k in keys and k in defaults}
    values.update({k: v for k, v in table.items() if k not in COMMON_KEYS})
    if kind == "elbow":
        if "bend_radius" in values and "inner_wall_radius" in values:
            raise PipeSpecError(f"{where}: give either bend_radius (centre-line radius Rc) or "
                                f"inner_wall_radius (Rc - D/2), not both")
        required: tuple[str, ...]
        if "bend_radius" not in values and "inner_wall_radius" in values:
            required = ("angle_deg", "inner_wall_radius", "diameter", "mu")
        else:
            required = ("angle_deg", "bend_radius", "diameter", "mu")
    else:
        required = tuple(keys)
    for key in required:
        if key not in values:
            also = " (or in [pipe] as a default)" if key in _DEFAULTED else ""
            raise PipeSpecError(f"{where}: missing key {key!r}: {keys[key]}{also}")
    num = {k: _number(where, k, values[k], keys[k]) for k in required}
    name = table.get("name", "")
    if not isinstance(name, str):
        raise PipeSpecError(f"{where}: name must be a string, got {name!r}")
    try:
        if kind == "straight":
            return Straight(num["length"], num["diameter"], num["mu"], name)
        if kind in ("reducer", "cone"):
            return Cone(num["length"], num["diameter_in"], num["diameter_out"], num["mu"], name)
        angle = num["angle_deg"]
        if not 0 < abs(angle) < 360:
            raise PipeSpecError(f"angle_deg = {angle:g} is out of range; "
                                f"allowed: 0 < |angle_deg| < 360")
        if "inner_wall_radius" in num:
            r_in = num["inner_wall_radius"]
            if r_in < 0:
                raise PipeSpecError(f"inner_wall_radius = {r_in:g} m is out of range; "
                                    f"allowed: inner_wall_radius >= 0 m")
            rc = r_in + num["diameter"] / 2
        else:
            rc = num["bend_radius"]
        return Elbow(math.radians(angle), rc, num["diameter"], num["mu"], name)
    except PipeSpecError as exc:
        raise PipeSpecError(f"{where}: {exc}") from None


def network_from_dict(data: Mapping[str, Any], source: str = "pipe",
                      diameter_tolerance: float = DIAMETER_TOLERANCE) -> Network:
    """Network from a parsed TOML document (its [pipe] table is used, other tables are
    left to their owners) or from the [pipe] table itself."""
    if not isinstance(data, Mapping):
        raise PipeSpecError(f"{source} must be a table, got {type(data).__name__}")
    if isinstance(data.get("pipe"), Mapping):
        data = data["pipe"]
    elif "pipe" in data:
        raise PipeSpecError(f"{source}: [pipe] must be a table of keys")
    known = sorted(PIPE_KEYS)
    for key in data:
        if key not in PIPE_KEYS:
            raise _unknown_key(source, key, known)
    start = data.get("start", [0.0, 0.0])
    if (not isinstance(start, (list, tuple)) or len(start) != 2
            or not all(is_finite(v) for v in start)):
        raise PipeSpecError(f"{source}: start must be [x, y], two finite numbers in m, "
                            f"got {start!r}")
    direction = _number(source, "direction_deg", data.get("direction_deg", 90.0),
                        PIPE_KEYS["direction_deg"])
    defaults: dict[str, float] = {}
    if "diameter" in data:
        d = _number(source, "diameter", data["diameter"], PIPE_KEYS["diameter"])
        if not d > 0:
            raise PipeSpecError(f"{source}: diameter = {d:g} m is out of range; "
                                f"allowed: diameter > 0 m")
        defaults["diameter"] = d
    if "mu" in data:
        mu = _number(source, "mu", data["mu"], PIPE_KEYS["mu"])
        if not 0 < mu <= MU_MAX:
            raise PipeSpecError(f"{source}: mu = {mu:g} is out of range; "
                                f"allowed: 0 < mu <= {MU_MAX:g}")
        defaults["mu"] = mu
    tables = data.get("segment")
    if tables is None:
        raise PipeSpecError(f"{source}: no segments; add at least one [[{source}.segment]] table")
    if not isinstance(tables, (list, tuple)) or not tables:
        raise PipeSpecError(f"{source}.segment must be a non-empty array of tables "
                            f"([[{source}.segment]]), got {tables!r}")
    segments = [_segment(f"{source}.segment[{i}]", t, defaults) for i, t in enumerate(tables)]
    try:
        return Network(segments, start=(float(start[0]), float(start[1])),
                       direction=math.radians(direction), diameter_tolerance=diameter_tolerance)
    except PipeSpecError as exc:
        msg = str(exc).replace("segment[", f"{source}.segment[")
        if not str(exc).startswith("segment["):
            msg = f"{source}: {msg}"
        raise PipeSpecError(msg) from None


def load_network(path: str | Path) -> Network:
    """Network from the [pipe] table of a TOML file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            doc = tomllib.load(fh)
    except FileNotFoundError:
        raise PipeSpecError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise PipeSpecError(f"{path}: malformed TOML: {exc}") from None
    if "pipe" not in doc:
        raise PipeSpecError(f"{path}: no [pipe] table")
    return network_from_dict(doc, source=f"{path}: pipe")


def network_to_dict(net: Network) -> dict[str, Any]:
    """The [pipe] table that rebuilds `net` (for saving a run's configuration)."""
    segs: list[dict[str, Any]] = []
    for seg in net.segments:
        if isinstance(seg, Elbow):
            d: dict[str, Any] = {"type": "elbow", "angle_deg": math.degrees(seg.angle),
                                 "bend_radius": seg.bend_radius, "diameter": seg.diameter,
                                 "mu": seg.mu}
        elif isinstance(seg, Cone):
            d = {"type": "reducer", "length": seg.length, "diameter_in": seg.diameter_in,
                 "diameter_out": seg.diameter_out, "mu": seg.mu}
        else:
            d = {"type": "straight", "length": seg.length, "diameter": seg.diameter,
                 "mu": seg.mu}
        if seg.name:
            d["name"] = seg.name
        segs.append(d)
    return {"start": list(net.start), "direction_deg": math.degrees(net.direction),
            "segment": segs}
