"""`python -m cosim crosscheck mujoco [--json]`: the quasi-static design and the planar
dynamics against a planar MuJoCo model of the robot (cosim.crosscheck.mujoco_check).
Exit codes: 0 the experiments ran (their answers are in the output, not in the code),
1 MuJoCo is missing or a model failed, 2 bad input.

`python -m cosim crosscheck substep SCENARIO... | --all`: the scenarios at the actuator
FMUs' RK4 substep against a fine one (cosim.crosscheck.substep). Exit codes: 0 every
scenario within the limit with the same verdicts, 1 not so, 2 bad input.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def _mu(text: str) -> float:
    """A wall mu as the pipe networks allow it (cosim.pipe.segments.check_mu)."""
    from cosim.pipe.errors import PipeSpecError
    from cosim.pipe.segments import check_mu

    try:
        return check_mu(float(text))
    except (ValueError, PipeSpecError) as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a friction coefficient: {exc}") from None


def _elbow_case(text: str) -> tuple[float, float]:
    rc, colon, mu = text.partition(":")
    try:
        radius = float(rc)
    except ValueError:
        radius = math.nan
    if not colon or not (math.isfinite(radius) and radius > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: expected RC:MU with Rc > 0 m, e.g. 0.06:0.7")
    return radius, _mu(mu)


def _positive(what: str):
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{text!r}: expected {what}, > 0")
        return value
    return parse


_seconds = _positive("a time step in seconds")


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser("crosscheck", help="cross-checks of the models: another engine (mujoco), a finer "
                                                     "solver step (substep)",
                                  description="Cross-checks of the project's models: with another multibody engine, "
                                              "or with a finer solver step in the actuator FMUs.")
    engines = group.add_subparsers(dest="engine", metavar="CHECK", required=True)
    _register_substep(engines)
    p = engines.add_parser(
        "mujoco", help="vertical hold and 90 deg elbow runs in MuJoCo against the quasi-static design",
        description="Build a planar MuJoCo model of the robot from the design parameters and the springs "
                    "of the co-simulation (equal sharing at mu 0.5), hold it in a vertical pipe and drive it "
                    "through vertical-to-horizontal elbows; compare with the quasi-static model.")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the tables")
    p.add_argument("--hold-mu", type=_mu, action="append", metavar="MU", dest="hold_mus",
                   help="wall mu of a vertical hold (repeatable; default 0.5 and 0.3)")
    p.add_argument("--elbow", type=_elbow_case, action="append", metavar="RC:MU", dest="elbows",
                   help="inner-wall radius [m] and mu of an elbow run (repeatable; default 0.06:0.7 0.06:0.9 "
                        "0.09:0.7 0.09:0.9)")
    p.add_argument("--no-threshold", action="store_true", help="skip the bisection for the mu at which the hold fails")
    p.add_argument("--no-fold-servo", action="store_true",
                   help="skip the hold with the fold hinges on the co-simulation's SEA servos")
    p.add_argument("--map-grid", action="store_true",
                   help="referee the quick elbow map: its 16 elbows (both directions, its spring ratios and mu) "
                        "at its creep speed, beside the posture-solving passage (minutes on 2 cores)")
    p.add_argument("--map", type=Path, metavar="FILE.json", default=None,
                   help="an elbow map's JSON (cosim elbow-map --json, or its elbow_map.json) to compare MuJoCo "
                        "with the co-simulation there too (implies --map-grid)")
    p.set_defaults(handler=main)


def _register_substep(engines: argparse._SubParsersAction) -> None:
    from cosim.assembly import FMU_SUBSTEP_S

    from .substep import FINE_RATIO, LIMIT

    p = engines.add_parser(
        "substep", help="scenarios at the actuator FMUs' RK4 substep against a fine one, output by output",
        description="Run each scenario at the actuator FMUs' RK4 substep and at a fine one and compare every "
                    "output of the actuators and of the robot: the largest deviation over the run against the "
                    "fine run's span, and every check's verdict. Exit code 0: every scenario within the limit "
                    "with the same verdicts; 1: not so; 2: bad input.")
    p.add_argument("scenarios", nargs="*", help="scenario names or .toml paths")
    p.add_argument("--all", action="store_true", help="every scenario in cosim/scenarios")
    p.add_argument("--substep", type=_seconds, default=FMU_SUBSTEP_S,
                   help=f"the RK4 substep under test, s (default {FMU_SUBSTEP_S:g}, the co-simulation's)")
    p.add_argument("--fine", type=_seconds, default=None,
                   help=f"the reference substep, s (default the substep / {FINE_RATIO})")
    p.add_argument("--limit", type=_positive("a fraction of the span"), default=LIMIT,
                   help=f"largest deviation allowed, as a fraction of each output's span (default {LIMIT:g})")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.set_defaults(handler=main_substep)


def main_substep(ns: argparse.Namespace) -> int:
    from cosim.assembly import MAX_SUBSTEPS
    from cosim.scenario import ScenarioError, all_scenarios, load

    from .substep import FINE_RATIO, substep_check, table

    names = all_scenarios() if ns.all else ns.scenarios
    fine = ns.fine if ns.fine is not None else ns.substep / FINE_RATIO
    if not names:
        print("error: name a scenario or use --all; scenarios: " + ", ".join(all_scenarios()), file=sys.stderr)
        return 2
    if fine >= ns.substep:
        print(f"error: --fine {fine:g} s must be below --substep {ns.substep:g} s", file=sys.stderr)
        return 2
    try:
        scenarios = [load(n) for n in names]
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for scn in scenarios:
        floor = scn.step_ns * 1e-9 / MAX_SUBSTEPS       # what a scenario's own solver_max_step may be
        if fine < floor:
            what = f"--fine {fine:g} s" if ns.fine is not None else f"--substep {ns.substep:g} s (its fine run a tenth)"
            print(f"error: {what}: over {MAX_SUBSTEPS:g} RK4 substeps per {scn.step_ns * 1e-6:g} ms step of "
                  f"{scn.name}; the fine step must be >= {floor:g} s", file=sys.stderr)
            return 2
    results = []
    for k, scn in enumerate(scenarios):
        print(f"[{k + 1}/{len(scenarios)}] {scn.name}", file=sys.stderr, flush=True)
        results.append(substep_check(scn, ns.substep, fine, ns.limit))
    print(json.dumps([r.to_dict() for r in results], indent=2) if ns.json else table(results))
    return 0 if all(r.converged for r in results) else 1


def _map_doc(path: Path | None) -> dict | None:
    """The elbow map's JSON, or None; a file that is not one is bad input (one line, exit 2)."""
    if path is None:
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"--map {path}: cannot read an elbow map's JSON: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("points"), list):
        raise ValueError(f"--map {path}: not an elbow map's JSON (no 'points' list; cosim elbow-map --json writes one)")
    return doc


def main(ns: argparse.Namespace) -> int:
    from .mujoco_check import ELBOW_CASES, HOLD_MUS, CrosscheckError, map_grid, run_all

    try:
        map_doc = _map_doc(ns.map)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        grid = (*map_grid(), map_doc) if ns.map_grid or ns.map is not None else None
        doc = run_all(hold_mus=tuple(ns.hold_mus or HOLD_MUS), elbow_cases=tuple(ns.elbows or ELBOW_CASES),
                      threshold=not ns.no_threshold, fold_servo_hold=not ns.no_fold_servo, referee_map=grid)
    except CrosscheckError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(doc, indent=2) if ns.json else report(doc))
    return 0


def _triple(values, scale: float = 1.0, fmt: str = "{:.3f}") -> str:
    return " / ".join("-" if v is None else fmt.format(v * scale) for v in values)


def _hold_rows(h: dict) -> list[str]:
    """The lines of one vertical hold."""
    m, qs = h["mujoco"], h["quasi_static"] or {}
    at = h["quasi_static_at_mujoco_split"] or {}
    none = [None] * 3
    use = _triple(m["friction_use"], 1, "{:.2f}")
    rows = [f"  mu {h['mu']:.2f}, fold hinges {h['fold_hinges']}: {'holds' if h['holds'] else 'SLIDES'}, "
            f"slide {h['slide_m'] * 1e3:.2f} mm in {h['time_s']:.2f} s, "
            f"deepest contact {h['max_penetration_m'] * 1e6:.1f} um",
            f"    normal N    MuJoCo {_triple(m['normal_N'])}   quasi-static (equal) "
            f"{_triple(qs.get('normal_N', none))}   at MuJoCo's split {_triple(at.get('normal_N', none))}",
            f"    traction N  MuJoCo {_triple(m['traction_N'])} (total {m['traction_total_N']:.3f}, split "
            f"{_triple(m['traction_share'], 100, '{:.1f}')} %)   quasi-static {_triple(qs.get('traction_N', none))}"]
    if not h["at_rest"]:
        rows.append(f"    not at rest ({h['final_speed_m_s']:+.3f} m/s): no static equilibrium to compare with; "
                    f"friction use F/(mu N) {use}")
    elif h["normal_rel_error"] is not None:
        rows.append(f"    normal error vs equal sharing {_triple(h['normal_rel_error'], 100, '{:+.2f}')} %, "
                    f"vs the quasi-static model at MuJoCo's split "
                    f"{_triple(h['normal_rel_error_at_split'], 100, '{:+.3f}')} %; friction use F/(mu N) {use}")
    return rows


def report(doc: dict) -> str:
    """The tables of a run_all record."""
    holds = doc["vertical_hold"] + ([doc["vertical_hold_fold_servo"]] if "vertical_hold_fold_servo" in doc else [])
    qs = next((h["quasi_static"] for h in holds if h["quasi_static"]), None)
    lines = [f"MuJoCo {doc['mujoco_version']} cross-check; springs: equal traction sharing at mu {doc['design_mu']:g}"]
    if qs:
        lines.append(f"quasi-static need of these springs: mu >= {qs['mu_needed_equal']:.3f} (equal sharing), "
                     f">= {qs['mu_needed_optimal']:.3f} (optimal sharing)")
    lines += ["", "vertical hold (modules M1 / M2 / M3)"] + [row for h in holds for row in _hold_rows(h)]
    thr = doc.get("hold_mu_threshold")
    if thr and thr["holds_at"] is not None:
        lines.append(f"  MuJoCo holds down to mu {thr['holds_at']:.3f} and slides at {thr['slides_at']:.3f}")
    head = ("Rc m", "mu", "outcome", "distance m", "needed m", "time s", "fold deg", "slip m")
    lines += ["", "elbow, vertical up to horizontal, M1/M3 on the inner wall",
              "  " + " ".join(f"{h:>10}" for h in head)]
    for e in doc["elbow_v2h"]:
        cells = (f"{e['inner_wall_radius_m']:.3f}", f"{e['mu']:.2f}", e["outcome"], f"{e['distance_m']:.3f}",
                 f"{e['required_m']:.3f}", f"{e['time_s']:.2f}", f"{e['max_fold_deg']:.1f}",
                 f"{e['max_wheel_slip_m']:.3f}")
        lines.append("  " + " ".join(f"{c:>10}" for c in cells))
    if "elbow_map" in doc:
        lines += _map_rows(doc["elbow_map"])
    return "\n".join(lines)


def _map_rows(m: dict) -> list[str]:
    """The referee's table: MuJoCo beside the posture-solving passage and the co-simulation."""
    def share(x: float | None, n: int) -> str:
        return "-" if x is None else f"{x:.2f} of {n}"

    head = ("direction", "Rc m", "ratio", "mu", "MuJoCo", "distance m", "passage", "co-sim")
    lines = ["", f"the elbow map's points at {m['speed_m_per_s']:g} m/s, M1/M3 on the inner wall",
             "  " + " ".join(f"{h:>10}" for h in head)]
    for r in m["runs"]:
        cells = (r["direction"], f"{r['inner_wall_radius_m']:.3f}", f"{r['spring_ratio']:.2f}", f"{r['mu']:.2f}",
                 r["mujoco"], f"{r['distance_m']:.3f}", r["quasi_static"], r["dynamic"] or "-")
        lines.append("  " + " ".join(f"{c:>10}" for c in cells))
    qs = share(m["agreement_quasi_static"], m["points_quasi_static"])
    lines.append(f"  MuJoCo agrees with the posture-solving passage on {qs} points, with the co-simulation on "
                 f"{share(m['agreement_dynamic'], m['points_dynamic'])}")
    return lines
