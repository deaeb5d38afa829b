"""A run's directory: what a run writes there, which directories a run may write into,
and one writer at a time.

A run writes only into a new or empty directory, or into an earlier run's (a directory
whose status.json a run wrote), whose files it first removes (RUN_FILES: never another
file). A directory that holds anything else is refused: the user's files are not ours.
While a run writes, it holds an exclusive lock on the directory (LOCK_NAME, flock): a
second writer is refused at once instead of mixing two runs' results.
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
from collections.abc import Iterator
from pathlib import Path

from cosim.command import OutputError, check_output_dir

PLOT_FILES = ("robot_in_pipe.png", "robot_snapshots.png", "position_speed.png", "contact_forces.png",
              "actuators.png")
RUN_FILES = ("results.h5", "results.csv", "results.npz", "config.json", "versions.json", "status.json",
             "summary.json", "report.html", "can.log", "can.asc", "can.blf", "replay.json", *PLOT_FILES)
LOCK_NAME = ".cosim-run.lock"
STATUSES = ("running", "completed", "terminated", "failed", "invalid", "interrupted", "disk_full")


def is_run_dir(out: Path) -> bool:
    """Whether a run wrote this directory (its status.json says how the run ended)."""
    try:
        status = json.loads((out / "status.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(status, dict) and status.get("status") in STATUSES


# What a run writes before its status.json (the lock, the CAN logs it streams): all a
# directory of a run cut off that early can hold.
BEFORE_STATUS = (LOCK_NAME, "can.log", "can.asc", "can.blf")


def _ours(name: str) -> bool:
    return name in RUN_FILES or name == LOCK_NAME or _partial(name)


def _partial(name: str) -> bool:
    return name.startswith(".") and name.endswith(".part")


def check_run_dir(out: Path) -> None:
    """Refuse a directory a run must not write into (OutputError): one that holds files
    that are not an earlier run's."""
    if not out.is_dir() or is_run_dir(out):       # an earlier run's: only its files go
        return
    # a directory without a run's status.json is ours only if it holds what a run writes
    # before it (a config.json alone may be anybody's)
    foreign = sorted(p.name for p in out.iterdir() if p.name not in BEFORE_STATUS and not _partial(p.name))
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise OutputError(f"output directory {out} holds files that are not a run's ({shown}): a run writes only into "
                          "a new or empty directory or an earlier run's; choose another --out")


def check_run_output(out: Path | str, option: str = "--out") -> Path:
    """An --out a run may write, checked before the work (OutputError): writable, and
    new, empty or an earlier run's; run_dir then holds it for the run."""
    out = check_output_dir(out, option)
    check_run_dir(out)
    return out


@contextlib.contextmanager
def run_dir(out: Path) -> Iterator[Path]:
    """out made ready for a run and held for it: created if needed, refused if it holds
    others' files or another run is writing it, an earlier run's files removed."""
    check_output_dir(out, "output directory")
    check_run_dir(out)
    with held(out):
        _clear(out)
        yield out


@contextlib.contextmanager
def held(out: Path, *, shared: bool = False) -> Iterator[Path]:
    """out held by this writer (its files as they are), refused (OutputError) while
    another one holds it. shared: one of several writers of distinct files (the plots of
    a run, drawn after its verdict in several processes), refused only while a run holds it."""
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            raise OutputError(f"output directory {out} is being written by another run: wait for it to end, or "
                              "choose another --out") from None
        yield out
    finally:
        os.close(fd)                    # releases the lock


def _clear(out: Path) -> None:
    try:
        for p in out.iterdir():
            if p.is_file() and _ours(p.name) and p.name != LOCK_NAME:
                p.unlink()
    except OSError as exc:
        raise OutputError(f"output directory {out} cannot be used: {exc.strerror or exc}") from None
