"""Command line: python -m fmus build CLASS... | build-all [--compiler pymoca|omc]."""
from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from . import build as B
from . import omc
from .errors import CompileError


def _report(results: list[B.BuildResult], dt: float) -> None:
    for r in results:
        print(f"  {'cached ' if r.cached else 'built  '} {r.fmu}  ({r.class_name})")
    n_built = sum(not r.cached for r in results)
    print(f"{len(results)} FMU(s), {n_built} compiled, {len(results) - n_built} cached, {dt:.2f} s")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m fmus",
                                 description="Compile Modelica classes to FMI 2.0 FMUs (CS + ME).")
    sub = ap.add_subparsers(dest="cmd", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--sources", type=Path, nargs="+", default=B.DEFAULT_SOURCES,
                        help="Modelica files or directories (default: modelica/COCrIP)")
    common.add_argument("-o", "--out-dir", type=Path, default=B.DEFAULT_OUT,
                        help="output directory (default: fmus/build)")
    common.add_argument("--force", action="store_true", help="rebuild even when the cache says unchanged")
    common.add_argument("--compiler", choices=("pymoca", "omc"), default="pymoca",
                        help="pymoca (built in) or omc (OpenModelica, if on PATH)")
    b = sub.add_parser("build", parents=[common], allow_abbrev=False, help="build the named classes")
    b.add_argument("classes", nargs="+", help="fully qualified class names, e.g. COCrIP.Actuators.DriveMotor")
    ba = sub.add_parser("build-all", parents=[common], allow_abbrev=False,
                        help="build every model in the actuator and example packages")
    ba.add_argument("--packages", nargs="+", default=B.DEFAULT_PACKAGES)
    return ap


class Terminated(BaseException):
    """SIGTERM, raised where the build is so that it stops gcc and removes its directories."""


def _terminated(_signum: int, _frame: object) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    t0 = time.perf_counter()
    signal.signal(signal.SIGTERM, _terminated)
    try:
        classes = args.classes if args.cmd == "build" else B.discover(args.packages, args.sources)
        if args.compiler == "omc":
            results = omc.build(classes, args.sources, args.out_dir)
        else:
            results = B.build(classes, args.sources, args.out_dir, force=args.force)
    except (CompileError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated) as exc:
        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted (Ctrl-C)"
        print(f"{how}: gcc stopped, no half-built FMU left; the FMUs built before are kept", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    _report(results, time.perf_counter() - t0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
