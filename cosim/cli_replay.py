"""`python -m cosim replay LOG --scenario S`: a recorded CAN log's host frames replayed
against a scenario, the drives' feedback compared (cosim.replay, can_bus.replay).

Exit codes: 0 feedback within tolerance, 1 differences beyond tolerance, recorded feedback
the model did not produce, or no recorded feedback to compare, 2 bad input.
"""
from __future__ import annotations

import argparse
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", allow_abbrev=False, help="replay a log's host frames against a scenario",
                       description="Feed the host controller's recorded frames (NMT, SYNC, RPDOs, SDO "
                                   "requests) from LOG into a co-simulation of SCENARIO (CAN enabled) at "
                                   "their recorded times and compare the drives' recorded TPDO feedback "
                                   "with the model's, per DBC signal. Exit 0 within tolerance, 1 on "
                                   "differences, 2 on bad input. Time origin (simulation time 0) unless "
                                   "--offset is given: timestamps that are simulation times (the .log and "
                                   ".blf files the co-simulation writes) are taken as they are; with "
                                   "wall-clock timestamps (a bench recording, from 1990 on as Unix time) "
                                   "or a first frame ending before its own time on the wire after 0 (an "
                                   ".asc file, whose times python-can keeps relative to its first frame) "
                                   "the first frame is taken to start at 0, as a co-simulation run's first "
                                   "frames do.")
    p.add_argument("log", metavar="LOG", help="recorded traffic, format by extension: .log (candump -l), "
                                             ".asc (Vector ASCII) or .blf (Vector binary)")
    p.add_argument("--scenario", required=True, help="scenario name (cosim/scenarios) or .toml path")
    p.add_argument("--out", metavar="DIR", help="write replay.json, the model's can.log and the run's results here")
    p.add_argument("--tolerance", nargs="+", metavar="TOL",
                   help="NUMBER for every signal, or PATTERN=NUMBER (glob on 'TPDO1_M1L.VelocityActual' or "
                        "'VelocityActual'), in the signal's unit (default: one DBC resolution step)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="simulated time (default: to the end of the log, at most the scenario's duration)")
    p.add_argument("--offset", type=float, default=None, metavar="S",
                   help="subtracted from the log's timestamps as python-can reads them (.log: as recorded; "
                        ".asc: relative to its first frame; .blf: wall-clock times as recorded, others "
                        "relative to the first frame's millisecond), overriding the time origin rule above "
                        "(needed for an .asc or .blf excerpt that does not begin with the run's first frame)")
    p.set_defaults(handler=main)


def main(ns: argparse.Namespace) -> int:
    from can_bus.replay import ReplayError, format_report

    from .replay import replay
    from .run_dir import check_run_output

    if ns.out is not None:
        check_run_output(ns.out)   # an unwritable or foreign --out is refused before the run (exit 2)
    try:
        result = replay(ns.log, ns.scenario, out_dir=ns.out, tolerance=ns.tolerance,
                        duration_s=ns.duration, offset_s=ns.offset)
    except ReplayError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_report(result.report))
    if ns.out is not None:
        print(f"report: {ns.out}/replay.json")
    return 0 if result.ok else 1
