"""A pipe route for `cosim verify`: a named one (vertical, horizontal, inclined:DEG,
elbow:v2h|h2v:INNER_RC) or a TOML file whose [pipe] table is a scenario's, as the
scenario's [pipe] table with the pipe's diameter and mu."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cosim.design.model import gravity_angle

STRAIGHT_LENGTH = 2.0          # m, a straight route; the robot starts 0.6 m in
ELBOW_LEGS = (0.7, 1.0)        # m, the straights before and after an elbow (as the shipped elbows)
START_S = 0.6                  # m, M1's leading end at the start
NAMED = ("vertical", "horizontal", "inclined:DEG", "elbow:v2h:INNER_RC", "elbow:h2v:INNER_RC")


class RouteError(ValueError):
    """A route that cannot be read; the message says what is allowed."""


@dataclass(frozen=True)
class Route:
    name: str
    pipe: dict[str, Any]                 # a scenario's [pipe] table
    zigzag_side: str                     # the scenario's [robot] zigzag_side
    elbow: bool                          # the route has an elbow (the map's runner judges it)

    def straight_inclinations(self) -> list[float]:
        """The inclination (rad above the horizontal) of every straight segment."""
        heading = math.radians(float(self.pipe.get("direction_deg", 90.0)))
        out = []
        for seg in self.pipe["segment"]:
            if seg["type"] == "straight":
                out.append(math.asin(max(-1.0, min(1.0, math.sin(heading)))))
            heading += math.radians(float(seg.get("angle_deg", 0.0)))
        return out

    def design_angles(self) -> list[float]:
        """The design frame's angle (model.gravity_angle) of every straight segment, M1/M3
        on the upper wall as the route's robot rides (inner: the side of the elbow's inner
        wall changes nothing in a vertical leg, and a horizontal leg after it is the upper)."""
        return [gravity_angle(a, "upper") for a in self.straight_inclinations()]


def parse_route(text: str, diameter: float, mu: float) -> Route:
    """The Route a --route value names."""
    pipe = {"diameter": diameter, "mu": mu}
    head, _, rest = text.partition(":")
    if head in ("vertical", "horizontal") and not rest:
        return Route(text, {**pipe, "direction_deg": 90.0 if head == "vertical" else 0.0,
                            "segment": [{"type": "straight", "length": STRAIGHT_LENGTH}]}, "upper", False)
    if head == "inclined":
        deg = _number(rest, text, "an inclination in degrees, -90 to 90 (inclined:45)")
        if not -90 <= deg <= 90:
            raise RouteError(f"--route {text}: the inclination must be -90 to 90 deg (0 horizontal, 90 up)")
        return Route(text, {**pipe, "direction_deg": deg,
                            "segment": [{"type": "straight", "length": STRAIGHT_LENGTH}]}, "upper", False)
    if head == "elbow":
        kind, _, rc = rest.partition(":")
        if kind not in ("v2h", "h2v"):
            raise RouteError(f"--route {text}: an elbow is elbow:v2h:INNER_RC or elbow:h2v:INNER_RC (v2h: climb, "
                             "then horizontal; INNER_RC the inner wall's radius in m)")
        r = _number(rc, text, "the inner wall's radius in m (elbow:v2h:0.06)")
        if r <= 0:
            raise RouteError(f"--route {text}: the inner wall's radius must be > 0 m")
        up = kind == "v2h"
        return Route(text, {**pipe, "direction_deg": 90.0 if up else 0.0, "segment": [
            {"type": "straight", "length": ELBOW_LEGS[0]},
            {"type": "elbow", "angle_deg": -90.0 if up else 90.0, "inner_wall_radius": r},
            {"type": "straight", "length": ELBOW_LEGS[1]}]}, "inner", True)
    path = Path(text)
    if path.suffix == ".toml":
        return _route_file(path, pipe)
    raise RouteError(f"--route {text}: unknown route; allowed: {', '.join(NAMED)}, or a .toml file with a [pipe] "
                     "table of segments (docs/scenarios.md)")


def _number(text: str, route: str, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise RouteError(f"--route {route}: give {what}") from None
    if not math.isfinite(x):
        raise RouteError(f"--route {route}: give {what}")
    return x


def _route_file(path: Path, pipe: dict[str, Any]) -> Route:
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RouteError(f"--route {path}: no such file") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise RouteError(f"--route {path}: cannot be read as TOML: {exc}") from None
    table = doc.get("pipe")
    if not isinstance(table, dict) or not isinstance(table.get("segment"), list) or not table["segment"]:
        raise RouteError(f"{path}: a route file has a [pipe] table with [[pipe.segment]] tables, as a scenario's")
    zig = doc.get("robot", {}).get("zigzag_side", "upper") if isinstance(doc.get("robot"), dict) else "upper"
    merged = {**pipe, **table}
    elbow = any(isinstance(s, dict) and s.get("type") == "elbow" for s in table["segment"])
    return Route(path.stem, merged, zig, elbow)
