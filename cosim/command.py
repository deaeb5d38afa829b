"""What every command line of the project does around its handler: --debug, and one
line instead of a traceback.

Exit codes: 0 success, 1 a failed or unexpected result (or an unexpected error),
2 bad input, 130 Ctrl-C, 143 SIGTERM.
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from cosim.master.signals import Terminated, ignore_more_interrupts, terminate_raises


class OutputError(ValueError):
    """An output path that cannot be written; the message names the option and why."""


def check_output_dir(out: Path | str, option: str = "--out") -> Path:
    """out as a writable directory (created with its parents if missing), or OutputError."""
    out = Path(out)
    where = f"{option} {out}"
    try:
        if out.exists() and not out.is_dir():
            raise OutputError(f"{where} is a file, not a directory: choose another {option}")
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise OutputError(f"{where} cannot be used: {exc.strerror or exc}") from None
    return out


def check_output_file(path: Path | str, option: str) -> Path:
    """path as a file that can be written (its directory created if missing), or OutputError;
    checked before the work that would fill it."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{option} {path} is a directory: give a file name")
    check_output_dir(path.parent, f"{option} {path}: its directory")
    return path


def finish_parsers(parser: argparse.ArgumentParser) -> None:
    """--debug on every command and sub-command (argparse wants options after the command),
    and no abbreviated options on any of them: a misspelt option must fail, not silently
    match another one (a sub-command's parser does not take its parent's allow_abbrev)."""
    parser.allow_abbrev = False
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
        return
    for p in subs[0].choices.values():
        finish_parsers(p)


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
    except OutputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        ignore_more_interrupts()
        print("terminated (SIGTERM): what was written so far is kept; a run's status.json says 'interrupted'",
              file=sys.stderr)
        return 128 + signal.SIGTERM
    except Exception as exc:
        if getattr(ns, "debug", False):
            raise
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"error: {type(exc).__name__}: {text} (--debug shows the traceback)", file=sys.stderr)
        return 1
