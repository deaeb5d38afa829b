"""`python -m cosim COMMAND ...`: the project's command line.

Each command group lives in its own module, which exposes `register(subparsers)` and
sets a `handler(namespace) -> exit code` default on its parsers. A new command (run,
sweep, ...) is added by listing its module in COMMAND_MODULES. Exit codes and --debug:
cosim.command.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from cosim.command import add_debug, run_handler

COMMAND_MODULES = ("cosim.design.cli", "cosim.cli_run", "cosim.tuning.cli_sweep", "cosim.tuning.cli_tune",
                   "cosim.tuning.cli_elbow_map", "cosim.crosscheck.cli")


def build_parser() -> argparse.ArgumentParser:
    # No abbreviations: a misspelt option must fail, not silently match another one.
    parser = argparse.ArgumentParser(prog="python -m cosim", allow_abbrev=False,
                                     description="COCrIP co-simulation tools")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    add_debug(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    return run_handler(build_parser().parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
