"""`python -m cosim ssp export SCENARIO -o FILE.ssp` and `python -m cosim ssp import FILE.ssp`.

export: the scenario's system as SSP 1.0 (cosim.ssp.export). import: run an SSP file in
our master (cosim.ssp.importer), results in --out as for any run.
Exit codes: 0 written / completed, 1 the run failed, 2 bad input.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from cosim.command import check_output_file


def register(subparsers: argparse._SubParsersAction) -> None:
    group = subparsers.add_parser("ssp", help="export a scenario as SSP 1.0, or run an SSP file in the master",
                                  description="System Structure and Parameterization (SSP 1.0) files.")
    sub = group.add_subparsers(dest="ssp_command", metavar="ACTION", required=True)
    ex = sub.add_parser("export", help="write a scenario's system (robot, gait and actuator FMUs) as an .ssp",
                        description="Write SystemStructure.ssd, the FMUs (the robot-in-pipe model and the gait "
                                    "built as FMUs) and one .ssv parameter set per component. Straight pipes only.")
    ex.add_argument("scenario", help="a shipped scenario's name or a scenario .toml file")
    ex.add_argument("-o", "--output", required=True, metavar="FILE.ssp", help="the .ssp file to write")
    ex.set_defaults(handler=export_main)
    im = sub.add_parser("import", help="run an .ssp file in the co-simulation master",
                        description="Load an SSP 1.0 file of FMU components and run it in the master (Jacobi, "
                                    "the SSD's experiment and OSP step size unless given).")
    im.add_argument("ssp", type=Path, help="the .ssp file")
    im.add_argument("--out", type=Path, required=True, help="directory for the run's results")
    im.add_argument("--stop", type=float, metavar="S", help="stop time [s] (default: the SSD's stopTime)")
    im.add_argument("--step-ms", type=float, metavar="MS", help="communication step [ms] (default: the SSD's)")
    im.set_defaults(handler=import_main)


def export_main(ns: argparse.Namespace) -> int:
    from cosim.scenario import ScenarioError, load

    from .export import export_ssp

    out = check_output_file(ns.output, "-o")
    if out.suffix != ".ssp":
        print(f"error: -o {out}: an SSP file's name ends in .ssp (libcosim reads no other)", file=sys.stderr)
        return 2
    try:
        export_ssp(load(ns.scenario), out)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


def import_main(ns: argparse.Namespace) -> int:
    from cosim.master import CosimError
    from cosim.master.simtime import seconds_to_ns
    from cosim.run_dir import check_run_output, run_dir

    from .importer import SspError, load_ssp

    out = check_run_output(ns.out)
    for option, value in (("--stop", ns.stop), ("--step-ms", ns.step_ms)):
        if value is not None and not (math.isfinite(value) and value > 0):
            print(f"error: {option} {value:g}: must be a positive finite number", file=sys.stderr)
            return 2
    with tempfile.TemporaryDirectory(prefix="cosim-ssp-") as work:
        try:
            system = load_ssp(ns.ssp, work)
            stop = ns.stop if ns.stop is not None else system.stop_s
            if stop is None:
                raise SspError(f"{ns.ssp}: no stop time: its DefaultExperiment has no stopTime; give --stop")
            if stop <= system.start_s:
                raise SspError(f"{ns.ssp}: stop time {stop:g} s is not after its startTime {system.start_s:g} s")
            sim = system.master(None if ns.step_ms is None else ns.step_ms * 1e-3)
        except (SspError, CosimError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        try:
            with run_dir(out), sim:
                result = sim.run(seconds_to_ns(stop), start_time_ns=seconds_to_ns(system.start_s), out_dir=out)
        except CosimError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
    print(f"{result.status} at t = {result.time_ns / 1e9:g} s; results in {out}")
    return 0
