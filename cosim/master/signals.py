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
