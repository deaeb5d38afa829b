"""The elbow map: does the robot get through a 90 deg elbow, in the dynamic co-simulation
and in the quasi-static elbow passage (cosim.design.elbow), over inner-wall radius x
spring moment ratio (J2,3 : J1,4) x wall mu, for both elbow directions?

The grid is a study (cosim/tuning/studies/elbow_map*.toml) run by the sweep machinery
(cosim.tuning.sweep: worker processes or Dask, journal, resume). Its runner is the full
co-simulation followed, in the same worker, by the quasi-static passage of the same elbow
with the same springs and mu; both answers land in the run's row.

Pass means the whole robot got through: M1's leading end travelled from its start past
the elbow's exit by the robot's length (its trailing end has left the arc). The dynamic
run passes when its travel reaches that within the scenario's time; the quasi-static
model passes when the springs hold (an equilibrium with no slip and the drive limit) at
every position of the passage. An invalid run (it broke a physical invariant) is neither
and is left out of the agreement.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from cosim.tuning.study import STUDY_DIR, Study, StudyError, load

if TYPE_CHECKING:
    import numpy as np

QUICK_STUDY = STUDY_DIR / "elbow_map_quick.toml"
FULL_STUDY = STUDY_DIR / "elbow_map.toml"
OUTCOMES = ("pass", "stall")
# Distance between the quasi-static positions: a submodule is 47 mm long.
QS_STEP = 0.01


@dataclass(frozen=True)
class ElbowCase:
    """The first 90 deg elbow of a scenario, as the quasi-static passage sees it."""

    bend_radius: float        # inner-wall radius Rc, m
    direction: str            # cosim.design.elbow.DIRECTIONS
    side: str                 # wall of M1/M3: inner or outer of the turn
    required: float           # travel of M1's leading end for the whole robot to pass, m
    diameter: float
    mu: float
    elbow_start: float        # arc length of the elbow's entry along the pipe's centre line, m


def _elbow_direction(heading_in: float, turn: float) -> str:
    """'v2h-up' etc. from the heading into the elbow (rad from +x) and its signed angle."""
    def axis(h: float) -> str | None:
        s, c = math.sin(h), math.cos(h)
        if abs(abs(s) - 1) < 1e-6:
            return "up" if s > 0 else "down"
        return "h" if abs(abs(c) - 1) < 1e-6 else None

    a, b = axis(heading_in), axis(heading_in + turn)
    if abs(abs(turn) - math.pi / 2) > 1e-6 or a is None or b is None:
        raise StudyError("the elbow map needs a 90 deg elbow between a vertical and a horizontal leg; "
                         f"this one turns {math.degrees(turn):g} deg from a heading of "
                         f"{math.degrees(heading_in):g} deg")
    return f"h2v-{b}" if a == "h" else f"v2h-{a}"


def elbow_case(scn: Any) -> ElbowCase:
    """The scenario's first elbow, its direction, M1/M3's wall and the travel to pass it."""
    from cosim.assembly import straight_length
    from cosim.design import RobotParams
    from cosim.pipe.segments import Elbow
    from cosim.pipe.spec import network_from_dict

    net = network_from_dict(scn.pipe, source=scn.pipe_source)
    elbow = next((p for p in net if isinstance(p.segment, Elbow)), None)
    if elbow is None:
        raise StudyError("the elbow map needs a scenario with an elbow segment ([[pipe.segment]] type = \"elbow\")")
    seg = cast(Elbow, elbow.segment)
    zig = scn.robot.zigzag_side
    left_turn = seg.angle > 0
    inner = zig == "inner" or (zig == "left") == left_turn
    D = float(seg.diameter)
    params = dataclasses.replace(RobotParams(), pipe_diameter=D)
    required = elbow.s_end - scn.robot.start_s + straight_length(params)
    # Rc to the picometre: the network stores the centre-line radius, Rc + D/2.
    return ElbowCase(bend_radius=round(float(seg.bend_radius - D / 2), 12), side="inner" if inner else "outer",
                     direction=_elbow_direction(elbow.direction_start, seg.angle), required=float(required),
                     diameter=D, mu=float(seg.mu), elbow_start=float(elbow.s_start))


def quasi_static(case: ElbowCase, stiffness: tuple[float, ...], preload: tuple[float, ...]) -> dict[str, Any]:
    """The quasi-static passage of the case with these springs (N m/rad, rad), and where
    along the pipe (centre-line arc length) its worst position lies."""
    from cosim.design import RobotParams
    from cosim.design.elbow import LEG, centre_line_station, elbow_passage

    params = dataclasses.replace(RobotParams(), pipe_diameter=case.diameter)
    ep = elbow_passage(params, case.mu, case.bend_radius, direction=case.direction, side=case.side,
                       step=QS_STEP, springs=(stiffness, preload), design=False)
    need, holds = cast("np.ndarray", ep.mu_needed_springs), cast("np.ndarray", ep.holds)     # springs given
    worst = int(need.argmax())
    station = centre_line_station(params, case.bend_radius, float(ep.s[worst]), case.side) - LEG
    return {"quasi_static": "pass" if ep.passes() else "stall",
            "qs_mu_needed": float(need[worst]) if math.isfinite(need[worst]) else None,
            "qs_worst_s_m": case.elbow_start + station,
            "qs_worst_folds_deg": [math.degrees(v) for v in ep.hinge_angles[worst]],
            "qs_positions_held": float(holds.mean())}


# A submodule this far off its wall does not touch it (the contacts' static sink is 0.1 mm).
OFF_WALL_M = 1e-3


def dynamic_at(out_dir: Path, s: float) -> dict[str, Any]:
    """The dynamic run's contacts and folds where M1's leading end passed s (the quasi-static
    worst position): what the robot did there that the fixed wall-following posture cannot.
    A submodule is off its wall when all its contacts are ([robot] submodule_contacts)."""
    from cosim.master.results import read_results, results_info

    names = list(results_info(out_dir)[1])
    subs = {f"M{m}.{k}": [c[:-len(".own.clearance")] for c in names if c.endswith(".own.clearance")
                          and c[len("robot."):].split(".own.")[0].split(".c")[0] == f"M{m}.{k}"]
            for m in (1, 2, 3) for k in (1, 2, 3)}
    folds = [f"robot.M{m}.H{h}.q" for m in (1, 2, 3) for h in (1, 2)]
    contacts = [c for cs in subs.values() for c in cs]
    d = read_results(out_dir, ["robot.ref.s", *(f"{c}.own.clearance" for c in contacts),
                               *(f"{c}.own.N" for c in contacts), *folds])
    i = int(abs(d["robot.ref.s"] - s).argmin())
    gap = {n: min(float(d[f"{c}.own.clearance"][i]) for c in cs) for n, cs in subs.items()}
    return {"dyn_off_wall": [n for n, g in gap.items() if g > OFF_WALL_M],
            "dyn_max_clearance_m": max(gap.values()),
            "dyn_module_normal_N": [sum(float(d[f"{c}.own.N"][i]) for n, cs in subs.items() if n[1] == str(m)
                                        for c in cs) for m in (1, 2, 3)],
            "dyn_folds_deg": [math.degrees(float(d[c][i])) for c in folds]}


def elbow_runner(scn: Any, out_dir: Path) -> dict[str, Any]:
    """The sweep runner: the co-simulation, then the quasi-static passage of its elbow; both
    outcomes in summary["figures"] (columns of the sweep's table)."""
    from cosim.tuning.sweep import cosimulate

    case = elbow_case(scn)
    summary = cosimulate(scn, out_dir)
    k = tuple(v * 180 / math.pi for v in summary["springs"]["stiffness_Nm_per_deg"])
    q0 = tuple(math.radians(v) for v in summary["springs"]["preload_deg"])
    if summary.get("invalid"):
        dynamic = "invalid"
    else:
        dynamic = "pass" if summary["distance_m"] >= case.required else "stall"
    figures = {"dynamic": dynamic, "direction": case.direction, "side": case.side, "Rc_m": case.bend_radius,
               "required_m": case.required, **quasi_static(case, k, q0)}
    if summary["distance_m"] >= figures["qs_worst_s_m"] - scn.robot.start_s:
        figures.update(dynamic_at(out_dir, figures["qs_worst_s_m"]))
    return {**summary, "figures": figures}


def load_study(quick: bool = False, path: str | Path | None = None) -> Study:
    """The map's study; StudyError when one of its scenarios has no elbow the map can read
    (before anything runs)."""
    from cosim.tuning.study import scenario_with

    study = load(str(path) if path is not None else str(QUICK_STUDY if quick else FULL_STUDY))
    for ref in study.scenarios:
        try:
            elbow_case(scenario_with(ref, study.overrides))
        except StudyError as exc:
            raise StudyError(f"{study.where}: scenario {ref.label}: {exc}") from None
    return study


RATIO_PATH = "springs.moment_ratio"


def points(rows: list[dict[str, Any]], study: Study) -> dict[str, Any]:
    """The map's JSON: one point per run, and the fraction of valid points where the two
    models agree."""
    rc_path = next((p.path for p in study.params if p.path.endswith("inner_wall_radius")), None)
    out = []
    for r in rows:
        if r.get("status") != "ok":
            out.append({"point": r["point"], "scenario": r["scenario"], "error": r.get("error", "")})
            continue
        out.append({"Rc_m": r.get("Rc_m", r.get(rc_path)),  # type: ignore[arg-type]  # None: no such key
                    "spring_ratio": r.get(RATIO_PATH, 1.0),
                    "mu": r.get("pipe.mu"), "direction": r["direction"], "dynamic": r["dynamic"],
                    "quasi_static": r["quasi_static"], "distance_m": r.get("distance_m"),
                    "required_m": r["required_m"], "qs_mu_needed": r.get("qs_mu_needed"),
                    "scenario": r["scenario"], **({"invalid": r.get("invalid")} if r["dynamic"] == "invalid" else {}),
                    **{k: v for k, v in r.items() if k.startswith(("qs_", "dyn_"))}})
    valid = [p for p in out if p.get("dynamic") in OUTCOMES]
    agree = sum(p["dynamic"] == p["quasi_static"] for p in valid)
    return {"points": out, "agreement": agree / len(valid) if valid else None, "valid_points": len(valid),
            "invalid_points": sum(p.get("dynamic") == "invalid" for p in out),
            "failed_points": sum("error" in p for p in out)}
