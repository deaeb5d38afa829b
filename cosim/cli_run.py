"""`python -m cosim run SCENARIO... | --all`: co-simulate scenarios, print a summary table."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim.master import CosimError
from cosim.scenario import ScenarioError, all_scenarios


def register(subparsers) -> None:
    p = subparsers.add_parser("run", help="run co-simulation scenarios (cosim/scenarios/*.toml)",
                              description="Run scenarios into results/<scenario>/ and print their checks.")
    p.add_argument("scenarios", nargs="*", help="scenario names or .toml paths")
    p.add_argument("--all", action="store_true", help="every scenario in cosim/scenarios")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (one scenario) or parent directory (several); default results/")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--keep-going", action="store_true",
                   help="exit 0 even if a scenario could not run to its end (it is listed as ERROR)")
    p.set_defaults(handler=main)


def table(summaries: list[dict]) -> str:
    names: list[str] = []  # the union of every run's checks, in first-seen order
    for s in summaries:
        names += [n for n in s["checks"] if n not in names]
    short = {"drive_torque_within_saturation": "torque", "no_slip": "no_slip", "hinge_within_limits": "hinge",
             "spring_torques_match_design": "springs", "velocity_tracking": "speed", "climbs": "distance",
             "can_bus_within_design": "bus",
             "watchdog_stopped_drives": "watchdog", "robot_holds_on_springs": "holds",
             "host_saw_missing_heartbeat": "heartbeat", "bad_frames_rejected": "badframes"}
    w = max([20] + [len(s["scenario"]) for s in summaries])
    head = f"{'scenario':<{w}} {'dist[m]':>8} {'RTF':>6}  " + " ".join(f"{short.get(n, n):>9}" for n in names)
    lines = [head, "-" * len(head)]
    for s in summaries:
        cells = []
        for n in names:
            if n not in s["checks"]:
                cells.append(f"{'-':>9}")
                continue
            ok = s["checks"][n]["passed"]
            mark = ("pass" if ok else "FAIL") + ("" if s["as_expected"].get(n, True) else "!")
            cells.append(f"{mark:>9}")
        lines.append(f"{s['scenario']:<{w}} {s['distance_m']:>8.3f} {s['real_time_factor']:>6.1f}  " + " ".join(cells))
    lines.append("'!': not what the scenario expects (its [expect] table); details in results/<scenario>/summary.json")
    return "\n".join(lines)


def main(ns: argparse.Namespace) -> int:
    from cosim.run import RESULTS, run_scenario

    names = all_scenarios() if ns.all else ns.scenarios
    if not names:
        print("error: name a scenario or use --all; scenarios: " + ", ".join(all_scenarios()), file=sys.stderr)
        return 2
    summaries, failed, bad = [], [], []
    for k, name in enumerate(names, 1):
        print(f"[{k}/{len(names)}] {name}", flush=True)
        stem = Path(name).stem
        out = (ns.out if len(names) == 1 else (ns.out or RESULTS) / stem) if ns.out else RESULTS / stem
        try:
            summaries.append(run_scenario(name, out, plots=not ns.no_plots))
        except (ScenarioError, ValueError) as exc:  # the scenario is wrong: nothing ran
            print(f"error: {exc}", file=sys.stderr)
            bad.append(name)
        except CosimError as exc:  # it ran and failed on the way; results up to then are kept
            print(f"error: {name}: {exc}", file=sys.stderr)
            failed.append((name, str(exc).splitlines()[0]))
    if summaries:
        print()
        print(table(summaries))
    for name, why in failed:
        print(f"ERROR {name}: did not run to its end: {why}")
    if bad:
        return 2
    return 1 if failed and not ns.keep_going else 0
