"""`python -m cosim COMMAND ...`: the project's command line.

Each command group lives in its own module, which exposes `register(subparsers)` and
sets a `handler(namespace) -> exit code` default on its parsers. A new command (run,
sweep, ...) is added by listing it in COMMANDS. Exit codes and --debug: cosim.command.

Only the module of the command given is imported (the tuning tools alone pull in
python-control and scipy.signal, over a second of start-up); without a known command,
for the overall help or an error, all of them.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from cosim.command import finish_parsers, run_handler

COMMANDS = {"design": "cosim.design.cli", "run": "cosim.cli_run", "sweep": "cosim.tuning.cli_sweep",
            "tune": "cosim.tuning.cli_tune", "elbow-map": "cosim.tuning.cli_elbow_map",
            "crosscheck": "cosim.crosscheck.cli", "ssp": "cosim.ssp.cli", "replay": "cosim.cli_replay",
            "verify": "cosim.verify.cli"}


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    # No abbreviations: a misspelt option must fail, not silently match another one.
    parser = argparse.ArgumentParser(prog="python -m cosim", allow_abbrev=False,
                                     description="COCrIP co-simulation tools")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    args = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in args if not a.startswith("-")), None)
    for name in ([COMMANDS[command]] if command in COMMANDS else COMMANDS.values()):
        importlib.import_module(name).register(subparsers)
    finish_parsers(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    return run_handler(build_parser(argv).parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
