"""What every command line of the project does around its handler: --debug, and one
line instead of a traceback.

Exit codes: 0 success, 1 a failed or unexpected result (or an unexpected error),
2 bad input, 130 Ctrl-C, 143 SIGTERM.
"""
from __future__ import annotations

import argparse
import signal
import sys

from cosim.master.signals import Terminated, ignore_more_interrupts, terminate_raises


def add_debug(parser: argparse.ArgumentParser) -> None:
    """--debug on every command and sub-command (argparse wants options after the command)."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
        return
    for p in subs[0].choices.values():
        add_debug(p)


def run_handler(ns: argparse.Namespace) -> int:
    """ns.handler(ns) with Ctrl-C, SIGTERM and unexpected errors turned into a message and
    an exit code (the traceback only with --debug)."""
    try:
        with terminate_raises():
            return int(ns.handler(ns))
    except KeyboardInterrupt:
        ignore_more_interrupts()
        print("\ninterrupted (Ctrl-C): what was written so far is kept; a run's status.json says "
              "'interrupted'", file=sys.stderr)
        return 128 + signal.SIGINT
    except Terminated:
        ignore_more_interrupts()
        print("terminated (SIGTERM): what was written so far is kept; a run's status.json says 'terminated'",
              file=sys.stderr)
        return 128 + signal.SIGTERM
    except Exception as exc:
        if getattr(ns, "debug", False):
            raise
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"error: {type(exc).__name__}: {text} (--debug shows the traceback)", file=sys.stderr)
        return 1
