"""The requirements `cosim verify` judges: each with what the design needs, what the
co-simulation measured, the limit and where it comes from, the margin and the verdict."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

# The loops the drives close in their firmware (the host sends their setpoints over the
# bus): their margins are requirements. The "with bus delay" figures of `tune loops` are
# for loops the host would close over CAN, which none does (docs/tuning.md).
PHASE_MARGIN_DEG = 45.0
GAIN_MARGIN_DB = 6.0
MARGIN_SOURCE = ("the usual servo design rule for a loop closed in the drive: phase margin >= 45 deg, gain "
                 "margin >= 6 dB")


@dataclass(frozen=True)
class Requirement:
    name: str
    need: float | None          # what the quasi-static design or the loop analysis says it takes
    measured: float | None      # what the co-simulation measured (None: not measured)
    limit: float
    unit: str
    relation: str               # "<=": need and measured must stay at or below the limit; ">=": above
    source: str                 # where the limit comes from

    @property
    def value(self) -> float | None:
        """The figure judged: the worse of need and measured."""
        vals = [v for v in (self.need, self.measured) if v is not None]
        if not vals:
            return None
        return max(vals) if self.relation == "<=" else min(vals)

    @property
    def passed(self) -> bool:
        v = self.value
        if v is None or not math.isfinite(v):
            return v is not None and (v < 0 if self.relation == "<=" else v > 0)
        return v <= self.limit if self.relation == "<=" else v >= self.limit

    @property
    def margin(self) -> float | None:
        """How far the judged figure is inside the limit, as a fraction of the limit."""
        v = self.value
        if v is None or not math.isfinite(v) or self.limit == 0:
            return None
        return (self.limit - v) / abs(self.limit) if self.relation == "<=" else (v - self.limit) / abs(self.limit)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: an infinite need or margin (no mu holds, no phase crossover) as null,
        which the source explains."""
        d = {**asdict(self), "margin": self.margin, "passed": self.passed}
        return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in d.items()}



def line(r: dict[str, Any]) -> str:
    """One requirement (its to_dict) as the line `verify` prints."""
    def num(x: float | None) -> str:
        return "none" if x is None else f"{x:.4g}"
    figures = ", ".join(f"{k} {num(r[k])}" for k in ("need", "measured") if r[k] is not None) or "need none"
    margin = "" if r["margin"] is None else f", margin {100 * r['margin']:.0f} %"
    unit = f" {r['unit']}" if r["unit"] else ""
    return (f"{'PASS' if r['passed'] else 'FAIL'}  {r['name']}: {figures}{unit} {r['relation']} {num(r['limit'])}{unit}"
            f"{margin}  [{r['source']}]")


def from_check(name: str, check: dict[str, Any] | None, tag: str) -> Requirement | None:
    """A co-simulation check as a measured requirement (None: the run has no such check)."""
    if check is None or check.get("value") is None or check.get("limit") is None:
        return None
    return Requirement(f"{name} ({tag})", None, float(check["value"]), float(check["limit"]), check.get("unit", ""),
                       ">=" if name == "climbs" else "<=", str(check.get("limit_source", "")))


def loop_margins(loops: list[dict[str, Any]]) -> list[Requirement]:
    """Phase and gain margins of every loop the drives close (tune loops' analysis); a
    loop whose phase never crosses -180 deg has an unbounded gain margin and no such line."""
    out = []
    for lp in loops:
        m = lp["margins"]
        gm = m.get("gain_margin_db")
        unbounded = "" if gm is not None else "; its gain margin is unbounded (the phase never crosses -180 deg)"
        out.append(Requirement(f"{lp['loop']}_phase_margin", m["phase_margin_deg"], None, PHASE_MARGIN_DEG, "deg",
                               ">=", MARGIN_SOURCE + unbounded))
        if gm is not None:
            out.append(Requirement(f"{lp['loop']}_gain_margin", gm, None, GAIN_MARGIN_DB, "dB", ">=", MARGIN_SOURCE))
    return out
