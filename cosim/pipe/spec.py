"""Pipe network from a TOML-style dict. Every key is declared once as a cosim.schema Spec
(PIPE_KEYS, SEGMENT_KEYS by segment type, COMMON_KEYS), which validates it; a message
names the key, the segment and the allowed range. docs/scenarios.md is generated from
these declarations.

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
    type = "elbow"            # angle_deg (> 0 turns left), centreline_radius, diameter, mu
    angle_deg = -90.0
    centreline_radius = 0.0975  # m (or inner_wall_radius = centreline_radius - D/2)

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

import dataclasses
import math
import tomllib
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from cosim.schema import REQUIRED, Range, Spec, Where, unknown_keys, values

from .errors import PipeSpecError
from .network import DIAMETER_TOLERANCE, Network
from .segments import MU_MAX, Cone, Elbow, Segment, Straight

# A pipe run is at most this long: beyond it arc lengths lose their millimetres in a float,
# and 1e308 overflows.
MAX_LENGTH_M = 1e5


def _length(help: str, default: Any = REQUIRED) -> Spec:
    """A length or diameter in m, > 0 and at most MAX_LENGTH_M."""
    return Spec("number", default, Range(0.0, MAX_LENGTH_M, lo_open=True), unit="m", help=help)


def _mu(help: str, default: Any = REQUIRED) -> Spec:
    return Spec("number", default, Range(0.0, MU_MAX, lo_open=True), help=help)


# The [pipe] keys; `segment`, the array of [[pipe.segment]] tables, is no Spec kind and
# is read by network_from_dict.
PIPE_KEYS: dict[str, Spec] = {
    "start": Spec("numbers", [0.0, 0.0], size=2, items="x, y", unit="m", help="centre-line start point"),
    "direction_deg": Spec("number", 90.0, unit="deg", help="start direction; 0: +x, 90: vertically up"),
    "diameter": _length("default inner diameter of the segments that give none", None),
    "mu": _mu("default wall friction of the segments that give none", None),
}
# Keys a segment may take from the [pipe] defaults.
_DEFAULTED = ("diameter", "mu")
_DIAMETER = _length("inner diameter, here or in [pipe] as a default")
_SEGMENT_MU = _mu("wall friction coefficient, here or in [pipe] as a default")
# type -> its keys; COMMON_KEYS ('type' and 'name') are every type's.
SEGMENT_KEYS: dict[str, dict[str, Spec]] = {
    "straight": {"length": _length("length along the centre-line"), "diameter": _DIAMETER, "mu": _SEGMENT_MU},
    "reducer": {"length": _length("length of the conical transition"),
                "diameter_in": _length("inner diameter at the start"),
                "diameter_out": _length("inner diameter at the end"), "mu": _SEGMENT_MU},
    "elbow": {"angle_deg": Spec("number", REQUIRED, Range(-360.0, 360.0, lo_open=True, hi_open=True), unit="deg",
                                help="signed bend angle, not 0; > 0 turns left"),
              "centreline_radius": _length("radius of the centre line, >= diameter/2; or give inner_wall_radius"),
              "inner_wall_radius": Spec("number", None, Range(0.0), unit="m",
                                        help="radius of the inner wall, centreline_radius - diameter/2; instead "
                                             "of centreline_radius"),
              "diameter": _DIAMETER, "mu": _SEGMENT_MU},
}
SEGMENT_KEYS["cone"] = SEGMENT_KEYS["reducer"]
# Keys of earlier versions, and what took their place.
RENAMED = {"bend_radius": "centreline_radius (the centre line's radius; the inner wall's, which the design "
                          "tool's --inner-wall-radius takes, is inner_wall_radius = centreline_radius - diameter/2)"}
COMMON_KEYS: dict[str, Spec] = {
    "type": Spec("choice", REQUIRED, choices=tuple(sorted(SEGMENT_KEYS)), help="segment type"),
    "name": Spec("text", "", help="optional label"),
}


def _place(place: str) -> Where:
    return lambda key: f"{place}: {key}"


def _refuse_unknown(table: Mapping[str, Any], known: Mapping[str, Any] | tuple[str, ...], where: Where) -> None:
    """unknown_keys, and for a key of another segment type, whose it is."""
    for key in table:
        if key in RENAMED:
            raise PipeSpecError(f"{where(key)}: this key is now {RENAMED[key]}")
    try:
        unknown_keys(table, known, where, PipeSpecError)
    except PipeSpecError as exc:
        key = next(k for k in table if k not in known)
        owners = sorted(t for t, keys in SEGMENT_KEYS.items() if key in keys and t != "cone")
        hint = f"; {key!r} belongs to {' and '.join(owners)} segments" if owners else ""
        raise PipeSpecError(f"{exc}{hint}") from None


def _declared(kind: str, table: Mapping[str, Any], defaults: Mapping[str, float], place: str) -> dict[str, Spec]:
    """A segment's keys with the [pipe] defaults as their defaults; centreline_radius is
    not required where inner_wall_radius stands in for it."""
    out = {k: dataclasses.replace(s, default=defaults[k]) if k in defaults else s
           for k, s in SEGMENT_KEYS[kind].items()}
    if kind == "elbow" and "inner_wall_radius" in table:
        if "centreline_radius" in table:
            raise PipeSpecError(f"{place}: give either centreline_radius or inner_wall_radius (centreline_radius "
                                "- diameter/2), not both")
        out["centreline_radius"] = dataclasses.replace(out["centreline_radius"], default=None)
    return {**COMMON_KEYS, **out}


def _elbow(v: Mapping[str, Any]) -> Elbow:
    if v["angle_deg"] == 0:
        # The Spec's range cannot leave out one point: zero, no bend at all, is refused here.
        raise PipeSpecError(f"angle_deg = {v['angle_deg']:g} is not allowed: an elbow must turn "
                            f"(allowed: {SEGMENT_KEYS['elbow']['angle_deg'].range} deg except 0)")
    rc = v["centreline_radius"] if v["inner_wall_radius"] is None else v["inner_wall_radius"] + v["diameter"] / 2
    return Elbow(math.radians(v["angle_deg"]), rc, v["diameter"], v["mu"], v["name"])


_BUILD: dict[str, Callable[[Mapping[str, Any]], Segment]] = {
    "straight": lambda v: Straight(v["length"], v["diameter"], v["mu"], v["name"]),
    "reducer": lambda v: Cone(v["length"], v["diameter_in"], v["diameter_out"], v["mu"], v["name"]),
    "elbow": _elbow,
}
_BUILD["cone"] = _BUILD["reducer"]


def _segment(place: str, table: object, defaults: Mapping[str, float]) -> Segment:
    if not isinstance(table, Mapping):
        raise PipeSpecError(f"{place} must be a table of keys, got {table!r}")
    kind = values(table, {"type": COMMON_KEYS["type"]}, _place(place), PipeSpecError)["type"]
    place = f"{place} ({kind})"
    where = _place(place)
    _refuse_unknown(table, {**COMMON_KEYS, **SEGMENT_KEYS[kind]}, where)
    checked = values(table, _declared(kind, table, defaults, place), where, PipeSpecError)
    try:
        return _BUILD[kind](checked)
    except PipeSpecError as exc:   # the rules across keys (in Straight, Cone, Elbow) name no segment
        raise PipeSpecError(f"{place}: {exc}") from None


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
    where = _place(source)
    _refuse_unknown(data, (*PIPE_KEYS, "segment"), where)
    pipe = values(data, PIPE_KEYS, where, PipeSpecError)
    defaults = {k: pipe[k] for k in _DEFAULTED if pipe[k] is not None}
    tables = data.get("segment")
    table = source.rsplit(": ", 1)[-1]   # the TOML table's name, without the file it is in
    if tables is None:
        raise PipeSpecError(f"{source}: no segments; add at least one [[{table}.segment]] table")
    if not isinstance(tables, (list, tuple)) or not tables:
        raise PipeSpecError(f"{source}.segment must be a non-empty array of tables "
                            f"([[{table}.segment]]), got {tables!r}")
    segments = [_segment(f"{source}.segment[{i}]", t, defaults) for i, t in enumerate(tables)]
    try:
        return Network(segments, start=tuple(pipe["start"]), direction=math.radians(pipe["direction_deg"]),
                       diameter_tolerance=diameter_tolerance)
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
                                 "centreline_radius": seg.centreline_radius, "diameter": seg.diameter,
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
