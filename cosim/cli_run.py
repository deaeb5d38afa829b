"""`python -m cosim run SCENARIO... | --all`: co-simulate scenarios, print a summary table.

Exit code: 0 when every scenario ran to its end and every check came out as its
[expect] table says; 1 when one did not (a check other than expected, an invalid run, a
run that failed on the way); 2 for bad input (nothing of that scenario ran).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.master import CosimError, Terminated
from cosim.scenario import ScenarioError, all_scenarios

# Table columns: short name -> check name (printed as a legend under the table).
COLUMNS = {"drive_torque_within_saturation": "torque", "no_slip": "slip", "hinge_within_limits": "hinge",
           "contact_forces_match_design": "forces", "velocity_tracking": "speed", "climbs": "distance",
           "can_bus_within_design": "bus", "watchdog_stopped_drives": "watchdog",
           "robot_holds_on_springs": "holds", "host_saw_missing_heartbeat": "heartbeat",
           "bad_frames_rejected": "badframes"}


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
    p.add_argument("--keep-going", action="store_true",
                   help="run every scenario even after one came out other than expected (the exit code still "
                        "says so)")
    p.set_defaults(handler=main)


def table(summaries: list[dict], dirs: list[Path]) -> str:
    """The checks of every run, one row per scenario, with a legend and the run directories."""
    names: list[str] = []  # the union of every run's checks, in first-seen order
    for s in summaries:
        names += [n for n in s["checks"] if n not in names]
    w = max([20] + [len(s["scenario"]) for s in summaries])
    head = f"{'scenario':<{w}} {'dist[m]':>8} {'RTF':>6}  " + " ".join(f"{COLUMNS.get(n, n):>9}" for n in names)
    lines = [head, "-" * len(head)]
    for s in summaries:
        row = f"{s['scenario']:<{w}} {s['distance_m']:>8.3f} {s['real_time_factor']:>6.1f}  "
        if s.get("verdict") == "invalid":
            v = s["invalid"]
            lines.append(row + f"INVALID: {v['invariant']}, {v['body']} at t = {v['time_s']:.4g} s "
                               f"({v['value']:.3g} {v['unit']}, limit {v['limit']:.3g} {v['unit']})")
            continue
        cells = []
        for n in names:
            if n not in s["checks"]:
                cells.append(f"{'-':>9}")
                continue
            c = s["checks"][n]
            mark = "pass" if c["passed"] else ("UNARMED" if c.get("state") == "not armed" else "FAIL")
            cells.append(f"{mark + ('' if s['as_expected'].get(n, True) else '!'):>9}")
        lines.append(row + " ".join(cells))
    legend = ", ".join(f"{COLUMNS.get(n, n)} = {n}" for n in names)
    lines += ["", f"Columns: {legend}." if names else "",
              "dist: travel along the pipe (m). RTF: real-time factor, simulated time / wall time of the run's "
              "stepping.",
              "'!': not what the scenario expects (its [expect] table). UNARMED: a watchdog check whose watchdog "
              "was switched off. INVALID: the run broke a physical invariant (cosim/invariants.py) and has no "
              "checks.",
              "Details: " + _details(dirs)]
    return "\n".join(line for line in lines if line is not None)


def _details(dirs: list[Path]) -> str:
    """Where each run's summary.json is: one pattern when the runs share a parent."""
    parents = {d.parent for d in dirs}
    if len(dirs) > 1 and len(parents) == 1:
        return f"{parents.pop()}/<scenario>/summary.json ({', '.join(d.name for d in dirs)})"
    return ", ".join(f"{d}/summary.json" for d in dirs)


def out_dir(ns: argparse.Namespace, name: str, several: bool) -> Path:
    from cosim.run import RESULTS

    stem = Path(name).stem
    if ns.out is None:
        return RESULTS / stem
    return ns.out / stem if several else ns.out


def main(ns: argparse.Namespace) -> int:
    from cosim.run import run_scenario

    names = all_scenarios() if ns.all else ns.scenarios
    if not names:
        print("error: name a scenario or use --all; scenarios: " + ", ".join(all_scenarios()), file=sys.stderr)
        return 2
    if ns.out is not None and not ns.out.parent.is_dir():
        print(f"error: --out {ns.out}: its parent directory {ns.out.parent} does not exist (create it first)",
              file=sys.stderr)
        return 2
    summaries, dirs, failed, bad = [], [], [], []
    for k, name in enumerate(names, 1):
        print(f"[{k}/{len(names)}] {name}", flush=True)
        out = out_dir(ns, name, len(names) > 1)
        try:
            summary = run_scenario(name, out, plots=not ns.no_plots)
        except (ScenarioError, ValueError) as exc:  # the scenario is wrong: nothing ran
            print(f"error: {exc}", file=sys.stderr)
            bad.append(name)
            continue
        except CosimError as exc:  # it ran and failed on the way; results up to then are kept
            print(f"error: {name}: {exc}", file=sys.stderr)
            failed.append(f"ERROR {name}: did not run to its end: {str(exc).splitlines()[0]}")
        except (KeyboardInterrupt, Terminated):
            print(f"\n{name} stopped: its results so far are in {out} (see status.json)", file=sys.stderr)
            raise
        else:
            summaries.append(summary)
            dirs.append(out)
            label = summary["scenario"]
            if summary["verdict"] == "invalid":
                failed.append(f"INVALID {label}: {summary['invalid']['invariant']} (no checks)")
            elif summary["verdict"] != "as expected":
                failed.append(f"UNEXPECTED {label}: " + ", ".join(
                    f"{n} {'passed' if summary['checks'][n]['passed'] else 'failed'}" for n in summary["unexpected"]))
        if failed and not ns.keep_going and k < len(names):
            print(f"stopping after {name}: not as expected (--keep-going runs the rest)", file=sys.stderr)
            break
    if summaries:
        print()
        print(table(summaries, dirs))
    for line in failed:
        print(line)
    if bad:
        return 2
    return 1 if failed else 0
