"""`python -m cosim run SCENARIO... | --all`: co-simulate scenarios, print a summary table.

Exit code: 0 when every scenario ran to its end and every check came out as its
[expect] table says; 1 when one did not (a check other than expected, an invalid run, a
run that failed on the way, a plot that could not be drawn); 2 for bad input (nothing of
that scenario ran).
"""
from __future__ import annotations

import argparse
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from cosim.checks import MODEL_CHECKS, NOT_APPLICABLE
from cosim.command import OutputError
from cosim.master import CosimError, Terminated
from cosim.master.signals import terminate_raises
from cosim.plot_job import PlotJob
from cosim.run_dir import PLOT_FILES
from cosim.scenario import ScenarioError, all_scenarios
from cosim.workers import default_workers, execute, start_server

# Table columns: short name -> check name (printed as a legend under the table).
COLUMNS = {"drive_torque_within_saturation": "torque", "no_slip": "slip", "hinge_within_limits": "hinge",
           "contact_forces_match_design": "forces", "velocity_tracking": "speed", "climbs": "distance",
           "can_bus_within_design": "bus", "watchdog_stopped_drives": "watchdog",
           "robot_holds_on_springs": "holds", "host_saw_missing_heartbeat": "heartbeat",
           "bad_frames_rejected": "badframes"}


# what the plots' worker processes import before they fork (the runs' workers fork from the same process)
PLOT_PRELOAD = ("cosim.run", "cosim.run_plots")


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run co-simulation scenarios (cosim/scenarios/*.toml)",
                              description="Run scenarios into results/<scenario>/ and print their checks. "
                                          "Exit code 0: every check as the scenario's [expect] says; 1: not so, "
                                          "or a run was invalid or failed; 2: bad input.")
    p.add_argument("scenarios", nargs="*", help="scenario names or .toml paths")
    p.add_argument("--all", action="store_true", help="every scenario in cosim/scenarios")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (one scenario) or parent directory (several); default results/")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--workers", type=int, default=None,
                   help="scenarios run at once in worker processes (default: one per CPU; 1: one after the other "
                        "in this process, with a progress bar)")
    p.add_argument("--keep-going", action="store_true",
                   help="run every scenario even after one came out other than expected (the exit code still "
                        "says so)")
    p.set_defaults(handler=main)


def table(summaries: list[dict], dirs: list[Path], total: int | None = None, report: Path | None = None) -> str:
    """The checks of every run, one row per scenario with its design verdict and whether it
    came out as expected; below it the legend, the cause of every FAIL and how many of the
    `total` scenarios (default: the rows) came out as expected."""
    names: list[str] = []  # the union of every run's checks, in first-seen order
    for s in summaries:
        names += [n for n in s["checks"] if n not in names]
    w = max([20] + [len(s["scenario"]) for s in summaries])
    head = (f"{'scenario':<{w}} {'dist[m]':>8} {'RTF':>6}  " + " ".join(f"{COLUMNS.get(n, n):>9}" for n in names)
            + f"  {'design':>6}  verdict")
    lines = [head, "-" * len(head)]
    for s in summaries:
        row = f"{s['scenario']:<{w}} {s['distance_m']:>8.3f} {s['real_time_factor']:>6.1f}  "
        if s.get("verdict") == "invalid":
            v = s["invalid"]
            lines.append(row + f"INVALID: {v['invariant']}, {v['body']} at t = {v['time_s']:.4g} s "
                               f"({v['value']:.3g} {v['unit']}, limit {v['limit']:.3g} {v['unit']}): NOT as expected")
            continue
        cells = [f"{_cell(s, n):>9}" for n in names]
        design = "holds" if s["design"]["holds"] else "fails"
        lines.append(row + " ".join(cells) + f"  {design:>6}  {_verdict(s)}")
    legend = ", ".join(f"{COLUMNS.get(n, n)} = {n}" + (" (a model check)" if n in MODEL_CHECKS else "")
                       for n in names)
    lines += ["", f"Columns: {legend}." if names else "",
              "dist: travel along the pipe (m). RTF: real-time factor, simulated time / wall time of the run's "
              "stepping. design: whether every design check passed (model checks, which compare the dynamics "
              "with the quasi-static model, do not decide it). verdict: whether every check came out as the "
              "scenario's [expect] table says.",
              "'!': not what the scenario expects. UNARMED: a watchdog check whose watchdog was switched off. "
              "INVALID: the run broke a physical invariant (cosim/invariants.py) and has no checks.",
              "Details: " + _details(dirs) + ("" if report is None else f"; report: {report}")]
    lines += _causes(summaries)
    n_ok = sum(s.get("verdict") == "as expected" for s in summaries)
    total = len(summaries) if total is None else total
    short = total - len(summaries)
    missing = f" ({short} without a summary: stopped, failed or not run)" if short > 0 else ""
    lines += ["", f"{n_ok} of {total} scenarios as expected{missing}"]
    return "\n".join(lines)


def _cell(s: dict, name: str) -> str:
    if name not in s["checks"]:
        return "-"
    c = s["checks"][name]
    if c.get("state") == NOT_APPLICABLE:
        return "-"
    mark = "pass" if c["passed"] else ("UNARMED" if c.get("state") == "not armed" else "FAIL")
    return mark + ("" if s["as_expected"].get(name, True) else "!")


def _verdict(s: dict) -> str:
    return "as expected" if s.get("verdict") == "as expected" else "NOT as expected"


def _causes(summaries: list[dict]) -> list[str]:
    """One line per failed check: its cause (the check's own), and per scenario whose
    failures were expected the reason its scenario file gives ([expect] why)."""
    out = []
    for s in summaries:
        if s.get("verdict") == "invalid":
            judged = s.get("checks_to_violation", {})
            bad = ", ".join(n for n, c in judged.items() if not c["passed"]) or "none"
            out.append(f"  {s['scenario']} INVALID ({s['invalid']['invariant']}): {s.get('remedy', '')}; checks "
                       f"failed before it: {bad} (summary.json checks_to_violation)")
            continue
        failed = [(n, c) for n, c in s["checks"].items() if not c["passed"]]
        for n, c in failed:
            flag = "expected" if s["as_expected"].get(n, True) else "NOT expected"
            out.append(f"  {s['scenario']} {n} FAIL ({flag}): {_cause(c)}")
        if failed and s.get("expected_failures_why"):
            out.append(f"  {s['scenario']}: expected to fail because {s['expected_failures_why']}")
    return ["", "Why each FAIL (or INVALID) failed:", *out] if out else []


def _cause(c: dict) -> str:
    """A failed check's cause: its own words, else its value against its limit."""
    if c.get("cause"):
        return str(c["cause"])
    value, limit, unit = c.get("value"), c.get("limit"), c.get("unit", "")
    fmt = (lambda x: f"{x:.4g}" if isinstance(x, float) else str(x))  # noqa: E731
    return f"{fmt(value)} {unit} against the limit {fmt(limit)} {unit} ({c.get('limit_source', '')})".replace("  ", " ")


def _details(dirs: list[Path], file: str = "summary.json") -> str:
    """Where each run's file is: one pattern when the runs share a parent."""
    parents = {d.parent for d in dirs}
    if len(dirs) > 1 and len(parents) == 1:
        return f"{parents.pop()}/<scenario>/{file} ({', '.join(d.name for d in dirs)})"
    return ", ".join(f"{d}/{file}" for d in dirs)


def out_dir(ns: argparse.Namespace, name: str, several: bool) -> Path:
    from cosim.run import RESULTS

    stem = Path(name).stem
    if ns.out is None:
        return RESULTS / stem
    return ns.out / stem if several else ns.out


@dataclass(frozen=True)
class RunTask:
    """One scenario to run: its place in the list, its name or path, where its results go,
    and whether it draws plots and (in this process only) a progress bar."""

    index: int
    name: str
    out: Path
    plots: bool
    progress_bar: bool


def run_one(task: RunTask) -> dict:
    """One scenario (in this process or a worker) up to its verdict: its summary and its
    plots to draw, or what went wrong as text ('bad': the scenario is wrong, nothing ran;
    'error': it failed on the way, its results up to then are kept)."""
    from cosim.run import simulate

    res: dict = {"task": task}
    try:
        with terminate_raises():     # in a worker too: SIGTERM stops the run as in the parent
            res["summary"], job = simulate(task.name, task.out, tqdm=task.progress_bar)
            if task.plots:
                res["plots"] = job
    except (ScenarioError, ValueError) as exc:
        res["bad"] = str(exc)
    except CosimError as exc:
        res["error"] = str(exc)
    return res


@dataclass(frozen=True)
class PlotTask:
    """Some of one run's plots (cosim.run_plots.PLOTS names), drawn after every verdict."""

    job: PlotJob
    only: tuple[str, ...]


def plot_one(task: PlotTask) -> dict:
    """Draw a PlotTask (in this process or a worker): {'task', and 'error' when it could
    not be drawn: its run's directory taken by another writer meanwhile, or a plot that
    failed, which does not stop the others}."""
    from cosim.run import draw_plots

    with terminate_raises():
        try:
            draw_plots(task.job, task.only)
        except OutputError as exc:
            return {"task": task, "error": str(exc)}
        except Exception as exc:     # a plot's own defect: the run's results and verdict stand
            return {"task": task, "error": f"{', '.join(task.only)} failed: {type(exc).__name__}: {exc}"}
    return {"task": task}


def main(ns: argparse.Namespace) -> int:
    names = all_scenarios() if ns.all else ns.scenarios
    if not names:
        print("error: name a scenario or use --all; scenarios: " + ", ".join(all_scenarios()), file=sys.stderr)
        return 2
    if ns.out is not None and not ns.out.parent.is_dir():
        why = "is a file, not a directory" if ns.out.parent.exists() else "does not exist (create it first)"
        print(f"error: --out {ns.out}: its parent directory {ns.out.parent} {why}", file=sys.stderr)
        return 2
    if ns.workers is not None and ns.workers < 1:
        print(f"error: --workers {ns.workers}: give 1 or more", file=sys.stderr)
        return 2
    workers = min(ns.workers or default_workers(), len(names))
    tasks = [RunTask(k, name, out_dir(ns, name, len(names) > 1), not ns.no_plots, workers == 1)
             for k, name in enumerate(names)]
    seen: dict[Path, str] = {}
    for t in tasks:
        if t.out in seen:
            print(f"error: {seen[t.out]} and {t.name} would both write {t.out}: give one of them another file name, "
                  "or run them apart with --out", file=sys.stderr)
            return 2
        seen[t.out] = t.name
    plot_workers = min(ns.workers or default_workers(), len(PLOT_FILES) * len(tasks))
    if plot_workers > 1 and not ns.no_plots:   # the plots' workers get matplotlib while the runs step
        start_server(PLOT_PRELOAD)
    results: dict[int, dict] = {}
    try:
        failed = _run_tasks(tasks, workers, ns.keep_going, results)
    except (KeyboardInterrupt, Terminated):
        _print_table(results, len(tasks))       # a stopped batch still shows what completed
        raise
    _print_table(results, len(tasks))           # the verdict, before the pictures
    failed += _draw_plots(results, len(tasks), plot_workers)
    for line in failed:
        print(line)
    if any("bad" in r for r in results.values()):
        return 2
    return 1 if failed else 0


def _pages(results: dict[int, dict], total: int) -> Path | None:
    """The HTML pages of the runs that have a summary: each run's report.html, and the
    batch's index.html where its runs share a parent directory; returns the one to open."""
    runs = [results[k] for k in sorted(results) if "summary" in results[k]]
    if not runs:
        return None
    summaries, dirs = [r["summary"] for r in runs], [r["task"].out for r in runs]
    from cosim.html_report import write_index, write_run_page

    parents = {d.parent for d in dirs}
    if total > 1 and len(parents) == 1:
        return write_index(summaries, dirs, parents.pop())
    pages = [write_run_page(s, d) for s, d in zip(summaries, dirs)]   # each run's page in its own directory
    return pages[0] if len(pages) == 1 else None


def _print_table(results: dict[int, dict], total: int) -> None:
    """The table of the runs that have a summary, with their HTML pages."""
    runs = [results[k] for k in sorted(results) if "summary" in results[k]]
    if not runs:
        return
    report = _pages(results, total)
    print()
    print(table([r["summary"] for r in runs], [r["task"].out for r in runs], total, report), flush=True)


def _draw_plots(results: dict[int, dict], total: int, workers: int) -> list[str]:
    """Every run's plots, after the table: one task per plot, in worker processes when there
    are several, then the HTML pages again, now showing them; the lines of the plots that
    failed. Stopped, a run whose plots are not all drawn is marked 'interrupted', as a run
    stopped while drawing them is."""
    todo = [PlotTask(r["plots"], (name,)) for k in sorted(results) if "plots" in (r := results[k])
            for name in PLOT_FILES]
    if not todo:
        return []
    errors: list[str] = []
    left = Counter(t.job.out for t in todo)          # plots still to draw, per run directory
    print(f"drawing {len(todo)} plots of {len(left)} run{'s' if len(left) > 1 else ''}", flush=True)
    try:
        for res in execute(plot_one, todo, workers=min(workers, len(todo)), preload=PLOT_PRELOAD):
            left[res["task"].job.out] -= 1
            if "error" in res:
                print(f"error: plots of {res['task'].job.title}: {res['error']}", file=sys.stderr)
                errors.append(f"ERROR {res['task'].job.title}: a plot was not drawn: {res['error']}")
    except (KeyboardInterrupt, Terminated):
        from cosim.run import stopped_after_the_run

        cut = [d for d, n in left.items() if n > 0]
        for d in cut:
            stopped_after_the_run(d)
        print(f"\nstopped while drawing the plots: {_details(cut, '*.png')} not all drawn (see status.json)",
              file=sys.stderr)
        raise
    finally:
        _pages(results, total)
    print("plots: " + _details(list(left), "*.png"), flush=True)
    return errors


def _run_tasks(tasks: list[RunTask], workers: int, keep_going: bool, results: dict[int, dict]) -> list[str]:
    """The lines of the runs not as expected; every task's result goes into `results` by
    its index as it ends. Progress '[k/n] name': before each run in this process, as each
    one ends in workers."""
    n, serial = len(tasks), workers == 1
    failed: list[str] = []
    running = tasks[0] if serial else None
    try:
        if running is not None:
            print(f"[1/{n}] {running.name}", flush=True)
        for res in execute(run_one, tasks, workers=workers):
            task = res["task"]
            results[task.index] = res
            failed += _failures(res)
            done = len(results)
            if not serial:
                print(f"[{done}/{n}] {task.name}", flush=True)
            if failed and not keep_going and done < n:
                print(f"stopping after {task.name}: not as expected (--keep-going runs the rest)", file=sys.stderr)
                break
            if serial and done < n:
                running = tasks[done]
                print(f"[{done + 1}/{n}] {running.name}", flush=True)
    except (KeyboardInterrupt, Terminated):
        if running is not None:
            print(f"\n{running.name} stopped: its results so far are in {running.out} (see status.json)",
                  file=sys.stderr)
        else:
            print("\nstopped: the runs that had started finished; their results are kept", file=sys.stderr)
        raise
    return failed


def _failures(res: dict) -> list[str]:
    """The lines the end of the output gives a run that did not come out as expected
    (and the error message of a scenario that could not run)."""
    name = res["task"].name
    if "bad" in res:
        print(f"error: {res['bad']}", file=sys.stderr)
        return []
    if "error" in res:
        print(f"error: {name}: {res['error']}", file=sys.stderr)
        return [f"ERROR {name}: did not run to its end: {res['error'].splitlines()[0]}"]
    summary = res["summary"]
    label = summary["scenario"]
    if summary["verdict"] == "invalid":
        return [f"INVALID {label}: {summary['invalid']['invariant']}: {summary.get('remedy', '')}"]
    if summary["verdict"] != "as expected":
        return [f"UNEXPECTED {label}: " + ", ".join(
            f"{n} {'passed' if summary['checks'][n]['passed'] else 'failed'}" for n in summary["unexpected"])]
    return []
