"""`python -m cosim sweep STUDY.toml`: run a parameter study (cosim/tuning/studies/*.toml),
one co-simulation per (point, scenario), into a resumable table and its plots."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "sweep", help="parameter study over gains, limits, springs and mu (cosim/tuning/studies/*.toml)",
        description="Co-simulate every point of a study on each of its scenarios, in parallel; the table "
                    "(results.csv) has every check of every run. Rerunning into the same --out resumes.")
    p.add_argument("study", help="study file (.toml), or the name of a shipped study (small, large)")
    p.add_argument("--out", type=Path, default=None, help="output directory (default results/sweeps/<study name>)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per CPU; 1: run in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on this Dask distributed scheduler (e.g. tcp://host:8786) instead of local processes")
    p.add_argument("--restart", action="store_true",
                   help="start over in --out even if it holds another study's or this study's runs "
                        "(the old journal is kept as journal.old.jsonl)")
    p.add_argument("--retry-errors", action="store_true", help="rerun the runs recorded with status=error")
    p.add_argument("--keep-runs", action="store_true",
                   help="keep every run's time series in <out>/runs/<run>/ (a few MB each)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--bench", action="store_true",
                   help="measure runs per minute with 1 and 2 workers on this study (temporary directories)")
    p.set_defaults(handler=main)


def interrupted() -> int:
    """Ctrl-C during a sweep: what is kept and how to go on; exit code 130."""
    print("\ninterrupted: the finished runs are in the journal; rerun the same command to resume", file=sys.stderr)
    return 130


def _bench(study) -> int:
    from cosim.tuning.sweep import points_per_minute, tasks

    n = len(tasks(study))
    print(f"{study.name}: {n} co-simulations per sweep, run from scratch with 1 and 2 workers", flush=True)
    rates = points_per_minute(study, (1, 2))
    for w, r in rates.items():
        print(f"  {w} worker{'s' if w > 1 else ' '}: {r:7.1f} runs/min")
    print(f"  speed-up 2 vs 1 worker: {rates[2] / rates[1]:.2f}x")
    return 0


def main(ns: argparse.Namespace) -> int:
    from cosim.tuning import study as S
    from cosim.tuning.sweep import run_sweep

    try:
        st = S.load(ns.study)
    except S.StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if ns.workers is not None and ns.workers < 1:
        print(f"error: --workers must be >= 1, got {ns.workers}", file=sys.stderr)
        return 2
    if ns.bench:
        return _bench(st)
    if ns.scheduler and ns.workers:
        print("note: --workers is ignored with --scheduler (the Dask cluster has its own workers)")
    try:
        res = run_sweep(st, ns.out, workers=ns.workers, scheduler=ns.scheduler, restart=ns.restart,
                        retry_errors=ns.retry_errors, keep_runs=ns.keep_runs)
    except S.StudyError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return interrupted()
    except (OSError, RuntimeError) as exc:  # a dead worker process, an unreachable scheduler
        print(f"error: the sweep stopped: {type(exc).__name__}: {exc}\nThe finished runs are in the journal; "
              "rerun the same command to resume.", file=sys.stderr)
        return 1
    ok = [r for r in res.rows if r["status"] == "ok"]
    passed = sum(bool(r.get("all_passed")) for r in ok)
    invalid = sum(bool(r.get("invalid")) for r in ok)
    failing = len(ok) - passed - invalid           # every point is counted once below
    print(f"{st.name}: {len(res.rows)} runs ({res.ran} run now, {res.skipped} already in the journal) "
          f"in {res.elapsed_s:.1f} s; {passed} pass every check, {failing} fail a check, {invalid} invalid (broke "
          f"a physical invariant: failed designs), {len(res.errors)} failed to run")
    if res.rerun_models_changed:
        print(f"  {res.rerun_models_changed} of them rerun: the journal had them computed with other models "
              "(the FMUs or the robot model changed since)")
    for r in res.errors[:5]:
        print(f"  ERROR point {r['point']} {r['scenario']}: {r['error'][:200]}")
    if len(res.errors) > 5:
        print(f"  ... {len(res.errors) - 5} more (column 'error' of the table)")
    for t in res.tables:
        print(f"table: {t}")
    if not ns.no_plots:
        from cosim.tuning.sweep_plots import plot_sweep

        for name, what in plot_sweep(res.rows, st, res.out_dir).items():
            print(f"plot {name}: {what}" if isinstance(what, Path) else f"plot {name}: skipped, {what}")
    return 1 if res.rows and not ok else 0
