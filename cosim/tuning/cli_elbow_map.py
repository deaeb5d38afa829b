"""`python -m cosim elbow-map [--quick] [--json]`: the dynamic co-simulation and the
posture-solving quasi-static elbow passage over Rc x spring moment ratio x mu x crawl
speed, both elbow directions (cosim.tuning.elbow_map), run by the sweep machinery into a
resumable directory."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "results" / "elbow_map"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "elbow-map", help="pass or stall through 90 deg elbows: dynamic co-simulation vs quasi-static passage",
        description="Co-simulate the robot through 90 deg elbows (vertical to horizontal and back up) over "
                    "inner-wall radius x spring moment ratio (J2,3 : J1,4) x wall mu, at a creep speed, half of it "
                    "and the operating speed, with the posture-solving quasi-static elbow passage of the same "
                    "springs beside each point. Rerunning into the same --out resumes.")
    p.add_argument("--quick", action="store_true",
                   help="the 16-point map at 3 speeds (cosim/tuning/studies/elbow_map_quick.toml)")
    p.add_argument("--study", type=Path, default=None, help="another grid: a study file over elbow scenarios")
    p.add_argument("--json", action="store_true", help="print the map as one JSON object")
    p.add_argument("--out", type=Path, default=None, help="output directory (default results/elbow_map/<study name>)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: one per CPU)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None, help="run on this Dask scheduler instead")
    p.add_argument("--restart", action="store_true", help="start over in --out (the old journal is kept)")
    p.set_defaults(handler=main)


def main(ns: argparse.Namespace) -> int:
    from cosim.tuning.cli_sweep import interrupted
    from cosim.tuning.elbow_map import elbow_runner, load_study, points
    from cosim.tuning.study import StudyError
    from cosim.tuning.sweep import run_sweep

    if ns.workers is not None and ns.workers < 1:
        print(f"error: --workers must be >= 1, got {ns.workers}", file=sys.stderr)
        return 2
    try:
        study = load_study(ns.quick, ns.study)
        out = ns.out or DEFAULT_OUT / study.name
        res = run_sweep(study, out, workers=ns.workers, scheduler=ns.scheduler, restart=ns.restart,
                        runner=elbow_runner, progress=True)   # on stderr: the JSON on stdout stays clean
    except StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return interrupted()
    doc = points(res.rows, study)
    from cosim.master.results import write_json
    from cosim.tuning.sweep_plots import plot_elbow_map

    write_json(out / "elbow_map.json", doc)
    png = plot_elbow_map(doc, out / "elbow_map.png")
    if ns.json:
        print(json.dumps(doc, indent=2))
    else:
        print(report(doc, res, png))
    return 0 if doc["valid_points"] else 1


def report(doc: dict, res, png: Path) -> str:
    from cosim.tuning.elbow_map import _grid_key

    v = doc["speeds_m_per_s"]
    order = sorted({p["speed_m_per_s"] for p in doc["points"] if "error" not in p}, reverse=True)
    grid: dict[tuple, dict] = {}
    lines = []
    for p in doc["points"]:
        if "error" in p:
            lines.append(f"  point {p['point']} {p['scenario']}: ERROR {p['error'][:150]}")
            continue
        grid.setdefault(_grid_key(p), {"qs": p})[p["speed_m_per_s"]] = p["dynamic"]
    head = (f"{'direction':>9} {'Rc m':>7} {'ratio':>6} {'mu':>5} "
            + " ".join(f"{f'{s:g} m/s':>10}" for s in order) + f" {'quasi-static':>12} {'mu need':>8} {'stall at':>9}")
    rows = [head]
    for (d, rc, ratio, mu), cells in grid.items():
        qs = cells["qs"]
        need = "-" if qs["qs_mu_needed"] is None else f"{qs['qs_mu_needed']:.2f}"
        at = "-" if qs.get("qs_stall_s_m") is None else f"{qs['qs_stall_s_m']:.3f}"
        mark = "" if v["creep"] is None or cells.get(v["creep"]) == qs["quasi_static"] else "   <- disagree"
        rows.append(f"{d:>9} {rc:7.4f} {ratio:6.2f} {mu:5.2f} " + " ".join(f"{cells.get(s, '-'):>10}" for s in order)
                    + f" {qs['quasi_static']:>12} {need:>8} {at:>9}{mark}")

    def share(x: float | None) -> str:
        return "-" if x is None else f"{x:.2f}"

    rows += lines
    if v["creep"] is not None:
        rows.append(f"\nat the creep speed ({v['creep']:g} m/s) the two models agree on {share(doc['agreement'])} of "
                    f"{doc['valid_points']} valid points; halving it ({v['creep_check']:g} m/s) leaves "
                    f"{share(doc['creep_check'])} of {doc['creep_check_points']} outcomes as they were")
        rows.append(f"at the operating speed ({v['operating']:g} m/s) they agree on {share(doc['agreement_operating'])}"
                    " (what inertia adds)")
    else:
        rows.append(f"\nthe two models agree on {share(doc['agreement'])} of {doc['valid_points']} valid points "
                    "(no creep speed with its half in this map)")
    rows.append(f"{doc['invalid_points']} invalid, {doc['failed_points']} failed to run; "
                f"{res.ran} run now, {res.skipped} from the journal, {res.elapsed_s:.0f} s")
    rows.append(f"map: {png}\ntable: {res.out_dir / 'results.csv'}")
    return "\n".join(rows)
