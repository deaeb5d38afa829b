"""Signals during a run: SIGTERM as an exception, and no signal while files are written.

A run's loop may be stopped by Ctrl-C (KeyboardInterrupt) or SIGTERM (Terminated); its
finalization (the last rows, the status) must not be. `deferred()` holds SIGINT and
SIGTERM back while a block runs and delivers them after it, so a second Ctrl-C during
the clean-up of the first one stops the program only once everything is on disk.
Both act only in the main thread, where Python runs signal handlers.

A handler's exception raised where Python cannot pass it on (a weakref callback, a
__del__: "Exception ignored in ...") would be lost, and the run would go on; so the
handlers of a run also keep the stop, and the stepping loops raise it between steps
(`raise_if_stopped`).
"""
from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_HELD = {signal.SIGINT, signal.SIGTERM}


class Terminated(BaseException):
    """SIGTERM arrived (like KeyboardInterrupt, not an Exception: nothing swallows it)."""


_stopped: BaseException | None = None    # the stop a handler of the run raised


def _stop(exc: BaseException) -> None:
    global _stopped
    _stopped = exc
    raise exc


def _raise_terminated(signum, frame) -> None:
    _stop(Terminated(f"terminated by signal {signal.Signals(signum).name}"))


def _raise_interrupt(signum, frame) -> None:
    _stop(KeyboardInterrupt())


def raise_if_stopped() -> None:
    """Raise the stop (Ctrl-C, SIGTERM) a handler raised where it was lost, if one was."""
    if _stopped is not None:
        raise _stopped


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def terminate_raises() -> Iterator[None]:
    """Within the block SIGTERM raises Terminated and Ctrl-C KeyboardInterrupt, each kept
    for raise_if_stopped (where the process keeps the default action of the signal; a
    handler someone installed is left alone)."""
    global _stopped
    _stopped = None
    restore = []
    if _main_thread():
        for sig, default, handler in ((signal.SIGTERM, signal.SIG_DFL, _raise_terminated),
                                      (signal.SIGINT, signal.default_int_handler, _raise_interrupt)):
            if signal.getsignal(sig) is default:
                signal.signal(sig, handler)
                restore.append((sig, default))
    try:
        yield
    finally:
        for sig, default in restore:
            signal.signal(sig, default)
        _stopped = None


@contextmanager
def deferred(discard: bool = False) -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block has finished; with discard (the run is
    already stopping on one) those that came meanwhile are dropped, not delivered.

    Masking them is not enough: a process-directed signal goes to any thread that does not
    mask it (OpenBLAS's, h5py's), and Python then runs the handler in the main thread. So
    the block's handlers only note a signal, and the first one noted is delivered after it."""
    if not _main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in _HELD}
    settable = all(h is not None for h in previous.values())   # handlers Python can put back
    active = [s for s in _HELD if previous[s] is not signal.SIG_IGN] if settable else []   # an ignored one stays so
    held: list[signal.Signals] = []
    for s in active:
        signal.signal(s, lambda signum, frame: held.append(signal.Signals(signum)))
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _HELD)
    try:
        yield
    finally:
        if discard:
            for s in active:
                signal.signal(s, signal.SIG_IGN)
        signal.pthread_sigmask(signal.SIG_SETMASK, old)   # one pending here is noted, or dropped
        for s in active:
            signal.signal(s, previous[s])
        if held and not discard:
            _deliver(held[0], previous[held[0]])


def _deliver(signum: int, handler: Any) -> None:
    """A signal held back, as the handler it came past would have taken it."""
    if callable(handler):
        handler(signum, None)
    elif handler == signal.SIG_DFL:
        signal.raise_signal(signum)


def ignore_more_interrupts() -> None:
    """The program is stopping on a Ctrl-C or SIGTERM: the next ones change nothing."""
    if _main_thread():
        for s in _HELD:
            signal.signal(s, signal.SIG_IGN)
