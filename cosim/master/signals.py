"""Signals during a run: SIGTERM as an exception, and no signal while files are written.

A run's loop may be stopped by Ctrl-C (KeyboardInterrupt) or SIGTERM (Terminated); its
finalization (the last rows, the status) must not be. `deferred()` holds SIGINT and
SIGTERM back while a block runs and delivers them after it, so a second Ctrl-C during
the clean-up of the first one stops the program only once everything is on disk.
Both act only in the main thread, where Python runs signal handlers.
"""
from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_HELD = {signal.SIGINT, signal.SIGTERM}


class Terminated(BaseException):
    """SIGTERM arrived (like KeyboardInterrupt, not an Exception: nothing swallows it)."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated(f"terminated by signal {signal.Signals(signum).name}")


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block SIGTERM raises Terminated (if the process keeps the default
    SIGTERM action; a handler someone installed is left alone)."""
    if not _main_thread() or signal.getsignal(signal.SIGTERM) is not signal.SIG_DFL:
        yield
        return
    signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


@contextmanager
def deferred(discard: bool = False) -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block has finished; with discard (the run is
    already stopping on one) those that came meanwhile are dropped, not delivered."""
    if not _main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        handlers = {s: signal.signal(s, signal.SIG_IGN) for s in _HELD} if discard else {}
        signal.pthread_sigmask(signal.SIG_SETMASK, old)   # an ignored pending signal is dropped here
        for s, h in handlers.items():
            signal.signal(s, h)


def ignore_more_interrupts() -> None:
    """The program is stopping on a Ctrl-C or SIGTERM: the next ones change nothing."""
    if _main_thread():
        for s in _HELD:
            signal.signal(s, signal.SIG_IGN)
