"""The elbow map: does the robot get through a 90 deg elbow, in the dynamic co-simulation
and in the posture-solving quasi-static passage (cosim.design.passage), over inner-wall
radius x spring moment ratio (J2,3 : J1,4) x wall mu x crawl speed, for both elbow
directions?

The grid is a study (cosim/tuning/studies/elbow_map*.toml) run by the sweep machinery
(cosim.tuning.sweep: worker processes or Dask, journal, resume). Its runner is the full
co-simulation followed, in the same worker, by the quasi-static passage of the same elbow
with the same springs, hinge loops and mu (computed once per elbow and kept on disk, so
the speeds of a point share it); both answers land in the run's row.

Speed is a dimension of the map because a quasi-static model answers for a robot that
creeps: the creep speed is the speed whose half the map also runs, and the outcomes there
should not change when it is halved (`creep_check`); the fastest speed is the scenarios'
operating one, where inertia may carry the robot through or stall it. The agreement is the
one at the creep speed; the agreement at the operating speed is reported beside it. Each
run's duration and stop distance follow from its speed (the travel the robot needs, with
a fifth to spare), so a study sets neither.

Pass means the whole robot got through: M1's leading end travelled from its start past
the elbow's exit by the robot's length (its trailing end has left the arc). The dynamic
run passes when its travel reaches that within the run; the quasi-static passage passes
when at every position the tracks can carry the robot on with the friction they have. An
invalid run (it broke a physical invariant) is neither and is left out of the agreement.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from cosim.tuning.study import STUDY_DIR, Study, StudyError, load

QUICK_STUDY = STUDY_DIR / "elbow_map_quick.toml"
FULL_STUDY = STUDY_DIR / "elbow_map.toml"
OUTCOMES = ("pass", "stall")
# Distance between the quasi-static positions: a submodule is 47 mm long.
QS_STEP = 0.01
SPEED_PATH = "gait.speed_m_s"
# A run's stop distance is the travel the robot needs and this much more, m; its duration
# that distance at the crawl speed, a fifth more, and the speed ramps.
TRAVEL_MARGIN = 0.05
TIME_MARGIN = 1.2
SET_BY_SPEED = ("scenario.duration_s", "gait.stop_after_m")


@dataclass(frozen=True)
class ElbowCase:
    """The first 90 deg elbow of a scenario, as the quasi-static passage sees it."""

    inner_wall_radius: float        # inner-wall radius Rc, m
    direction: str            # cosim.design.elbow.DIRECTIONS
    side: str                 # wall of M1/M3: inner or outer of the turn
    required: float           # travel of M1's leading end for the whole robot to pass, m
    diameter: float
    mu: float
    elbow_start: float        # arc length of the elbow's entry along the pipe's centre line, m
    robot: Any = None         # RobotParams at the elbow's diameter (the scenario's robot)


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
    from cosim.assembly import straight_length, wall_side
    from cosim.pipe.segments import Elbow
    from cosim.pipe.spec import network_from_dict

    net = network_from_dict(scn.pipe, source=scn.pipe_source)
    elbow = next((p for p in net if isinstance(p.segment, Elbow)), None)
    if elbow is None:
        raise StudyError("the elbow map needs a scenario with an elbow segment ([[pipe.segment]] type = \"elbow\")")
    seg = cast(Elbow, elbow.segment)
    inner = (wall_side(scn) == "left") == (seg.angle > 0)
    D = float(seg.diameter)
    params = dataclasses.replace(scn.robot_params, pipe_diameter=D)
    required = elbow.s_end - scn.robot.start_s + straight_length(params)
    # Rc to the picometre: the network stores the centre-line radius, Rc + D/2.
    return ElbowCase(inner_wall_radius=round(float(seg.centreline_radius - D / 2), 12),
                     side="inner" if inner else "outer",
                     direction=_elbow_direction(elbow.direction_start, seg.angle), required=float(required),
                     diameter=D, mu=float(seg.mu), elbow_start=float(elbow.s_start), robot=params)


def quasi_static(case: ElbowCase, stiffness: tuple[float, ...], preload: tuple[float, ...], hinge: Any,
                 submodule_contacts: int = 1, contact_stiffness: float | None = None) -> dict[str, Any]:
    """The posture-solving passage of the case with these springs (N m/rad, rad) and hinge
    loops, and where along the pipe (centre-line station) it stalls or needs the most friction."""
    from cosim.design import RobotParams
    from cosim.design.chain import CONTACT_STIFFNESS
    from cosim.design.elbow import LEG
    from cosim.design.passage import elbow_free_passage

    params = case.robot or dataclasses.replace(RobotParams(), pipe_diameter=case.diameter)
    fp = elbow_free_passage(params, case.mu, case.inner_wall_radius, (stiffness, preload), direction=case.direction,
                            side=case.side, step=QS_STEP, hinge=hinge, submodule_contacts=submodule_contacts,
                            contact_stiffness=contact_stiffness or CONTACT_STIFFNESS)
    d = fp.to_dict()
    station = case.elbow_start - LEG     # the passage's stations from its first leg's start
    return {"quasi_static": "pass" if fp.passes() else "stall",
            "qs_mu_needed": d["mu_needed"], "qs_friction_use": d["max_friction_use"],
            "qs_stall_s_m": None if d["stall_s_m"] is None else d["stall_s_m"] + station,
            "qs_worst_s_m": d["worst_s_m"] + station, "qs_worst_lifted": d["worst_lifted"],
            "qs_worst_folds_deg": [math.degrees(v) for v in fp.hinge_angles[fp.worst_index()]],
            "qs_unsolved": d["unsolved_positions"], "qs_max_residual": d["max_residual"],
            "qs_max_hinge_torque_Nm": d["max_hinge_torque_Nm"],
            "qs_max_contact_residual_N": d["max_contact_residual_N"]}


# A submodule this far off its wall does not touch it (the contacts' static sink is 0.1 mm).
OFF_WALL_M = 1e-3


def dynamic_at(out_dir: Path, s: float) -> dict[str, Any]:
    """The dynamic run's contacts and folds where M1's leading end passed s (where the
    quasi-static passage stalls, else where it needs the most friction), beside the
    quasi-static posture there. A submodule is off its wall when all its contacts are
    ([robot] submodule_contacts)."""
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


def at_speed(scn: Any, case: ElbowCase) -> Any:
    """The scenario with its stop distance and duration set by its crawl speed."""
    g = scn.gait
    travel = case.required + TRAVEL_MARGIN
    scn = scn.replace("gait", stop_after_m=travel)
    return scn.replace("scenario", duration_s=g.start_s + TIME_MARGIN * travel / abs(g.speed_m_s) + 2 * g.ramp_s)


def elbow_runner(scn: Any, out_dir: Path) -> dict[str, Any]:
    """The sweep runner: the co-simulation at the scenario's speed, then the quasi-static
    passage of its elbow; both outcomes in summary["figures"] (columns of the sweep's table)."""
    from cosim.assembly import contact_stiffness, hinge_loop
    from cosim.tuning.sweep import cosimulate

    case = elbow_case(scn)
    summary = cosimulate(at_speed(scn, case), out_dir)
    k = tuple(v * 180 / math.pi for v in summary["springs"]["stiffness_Nm_per_deg"])
    q0 = tuple(math.radians(v) for v in summary["springs"]["preload_deg"])
    if summary.get("invalid"):
        dynamic = "invalid"
    else:
        dynamic = "pass" if summary["distance_m"] >= case.required else "stall"
    figures = {"dynamic": dynamic, "speed_m_per_s": scn.gait.speed_m_s, "direction": case.direction,
               "side": case.side, "Rc_m": case.inner_wall_radius, "required_m": case.required,
               **quasi_static(case, k, q0, hinge_loop(scn), scn.robot.submodule_contacts, contact_stiffness(scn))}
    where = figures["qs_stall_s_m"] if figures["qs_stall_s_m"] is not None else figures["qs_worst_s_m"]
    if summary["distance_m"] >= where - scn.robot.start_s:
        figures.update(dynamic_at(out_dir, where))
    return {**summary, "figures": figures}


def load_study(quick: bool = False, path: str | Path | None = None) -> Study:
    """The map's study; StudyError when one of its scenarios has no elbow the map can read
    (before anything runs)."""
    from cosim.tuning.study import scenario_with

    study = load(str(path) if path is not None else str(QUICK_STUDY if quick else FULL_STUDY))
    fixed = [t.path for t, _ in study.overrides if t.path in SET_BY_SPEED]
    if fixed:
        raise StudyError(f"{study.where}: [overrides] {', '.join(fixed)}: the elbow map sets each run's duration and "
                         "stop distance from its crawl speed; remove them")
    for ref in study.scenarios:
        try:
            elbow_case(scenario_with(ref, study.overrides))
        except StudyError as exc:
            raise StudyError(f"{study.where}: scenario {ref.label}: {exc}") from None
    return study


RATIO_PATH = "springs.moment_ratio"


def speeds(points: list[dict[str, Any]]) -> dict[str, float | None]:
    """The map's speeds: operating (the fastest), creep (the fastest whose half the map also
    runs) and its check (that half); None where the map has no such speed."""
    vs = sorted({p["speed_m_per_s"] for p in points if p.get("speed_m_per_s") is not None})
    creep = next((v for v in reversed(vs) if any(math.isclose(w, v / 2) for w in vs)), None)
    return {"operating": vs[-1] if vs else None, "creep": creep,
            "creep_check": None if creep is None else next(w for w in vs if math.isclose(w, creep / 2))}


def _agreement(pts: list[dict[str, Any]]) -> tuple[float | None, int]:
    valid = [p for p in pts if p.get("dynamic") in OUTCOMES]
    return (sum(p["dynamic"] == p["quasi_static"] for p in valid) / len(valid) if valid else None), len(valid)


def _grid_key(p: dict[str, Any]) -> tuple:
    return (p["direction"], p["Rc_m"], p["spring_ratio"], p["mu"])


def points(rows: list[dict[str, Any]], study: Study) -> dict[str, Any]:
    """The map's JSON: one point per run (each with its speed), the agreement of the two
    models at the creep speed and at the operating speed, and how many outcomes halving
    the creep speed leaves as they were."""
    rc_path = next((p.path for p in study.params if p.path.endswith("inner_wall_radius")), None)
    out = []
    for r in rows:
        if r.get("status") != "ok":
            out.append({"point": r["point"], "scenario": r["scenario"], "error": r.get("error", "")})
            continue
        out.append({"Rc_m": r.get("Rc_m", r.get(rc_path)),  # type: ignore[arg-type]  # None: no such key
                    "spring_ratio": r.get(RATIO_PATH, 1.0), "mu": r.get("pipe.mu"),
                    "speed_m_per_s": r.get("speed_m_per_s", r.get(SPEED_PATH)), "direction": r["direction"],
                    "dynamic": r["dynamic"], "quasi_static": r["quasi_static"], "distance_m": r.get("distance_m"),
                    "required_m": r["required_m"], "qs_mu_needed": r.get("qs_mu_needed"),
                    "scenario": r["scenario"], **({"invalid": r.get("invalid")} if r["dynamic"] == "invalid" else {}),
                    **{k: v for k, v in r.items() if k.startswith(("qs_", "dyn_"))}})
    ok = [p for p in out if "error" not in p]
    v = speeds(ok)
    at = {name: [p for p in ok if speed is not None and p["speed_m_per_s"] is not None
                 and math.isclose(p["speed_m_per_s"], speed)] for name, speed in v.items()}
    agreement, valid = _agreement(at["creep"] if v["creep"] is not None else ok)
    operating, _ = _agreement(at["operating"])
    half = {_grid_key(p): p["dynamic"] for p in at["creep_check"]}
    pairs = [(p["dynamic"], half[_grid_key(p)]) for p in at["creep"] if _grid_key(p) in half
             and p["dynamic"] in OUTCOMES and half[_grid_key(p)] in OUTCOMES]
    return {"points": out, "speeds_m_per_s": v, "agreement": agreement, "valid_points": valid,
            "agreement_operating": operating,
            "creep_check": sum(a == b for a, b in pairs) / len(pairs) if pairs else None,
            "creep_check_points": len(pairs),
            "invalid_points": sum(p.get("dynamic") == "invalid" for p in out),
            "failed_points": sum("error" in p for p in out)}
