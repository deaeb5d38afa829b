"""Tasks run in worker processes (or in this one, or on a Dask cluster), results as they
complete: the executor of the sweeps and of `cosim run` over several scenarios.

Ctrl-C reaches the whole process group; the workers ignore it and only the parent acts,
as on SIGTERM: the tasks not started are cancelled, the running ones are sent SIGTERM
(a run then stops as it would in the parent: its results up to then are kept and its
status.json says 'interrupted'), the results of those that had finished are still handed
out, then KeyboardInterrupt (or Terminated) goes on. A worker whose process server dies
(the parent was killed) gets SIGTERM too (Linux: PR_SET_PDEATHSIG), so none outlives it.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from cosim.master.signals import Terminated


def default_workers() -> int:
    """One worker per CPU this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def _quiet_worker() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _die_with_parent()


def _die_with_parent() -> None:
    """SIGTERM when the process that forked this one ends (Linux prctl; elsewhere nothing)."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


PR_SET_PDEATHSIG = 1        # linux/prctl.h


def _stop_running(ex: ProcessPoolExecutor) -> None:
    """SIGTERM to the pool's worker processes (the executor has no public list of them)."""
    for p in list((getattr(ex, "_processes", None) or {}).values()):
        if p.is_alive():
            with contextlib.suppress(OSError):
                os.kill(p.pid, signal.SIGTERM)


def _serial(fn: Callable, todo: Sequence[Any]) -> Iterator[Any]:
    for t in todo:
        yield fn(t)


def start_server(preload: Sequence[str]) -> None:
    """Start the process the workers fork from, with `preload` imported, now: it imports
    beside whatever this process does until the first workers are needed. Once started
    it keeps its modules: later preloads are not imported again."""
    import multiprocessing.forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(list(preload))
    multiprocessing.forkserver.ensure_running()


def _processes(fn: Callable, todo: Sequence[Any], workers: int, preload: Sequence[str]) -> Iterator[Any]:
    # forkserver: workers fork from a clean process (not from one with threads, such as a
    # test's Dask cluster or the progress bar), with the co-simulation already imported.
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(list(preload))
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_quiet_worker)
    futures = [ex.submit(fn, t) for t in todo]
    given = set()
    try:
        try:
            for f in as_completed(futures):
                given.add(f)
                yield f.result()
        except (KeyboardInterrupt, Terminated):
            for f in futures:
                f.cancel()
            _stop_running(ex)
            for f in futures:  # the ones that finished meanwhile: keep their results
                if f in given or f.cancelled():
                    continue
                try:
                    res = f.result()
                except BaseException:
                    continue
                given.add(f)
                yield res
            raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _dask(fn: Callable, todo: Sequence[Any], scheduler: Any) -> Iterator[Any]:
    from distributed import Client
    from distributed import as_completed as dask_completed

    own = isinstance(scheduler, str)
    client = Client(scheduler, timeout="20s") if own else scheduler
    futures: list = []
    try:
        futures = client.map(fn, todo, pure=False)
        for f in dask_completed(futures):
            yield f.result()
    finally:
        if futures:
            client.cancel([f for f in futures if not f.done()])
        if own:
            client.close()


def execute(fn: Callable, todo: Sequence[Any], *, workers: int = 1, scheduler: Any = None,
            preload: Sequence[str] = ("cosim.run",)) -> Iterator[Any]:
    """fn(task) for every task, results in completion order. fn must be a module-level
    function (workers import it); preload: modules the worker processes import first."""
    if scheduler is not None:
        return _dask(fn, todo, scheduler)
    if workers <= 1 or len(todo) <= 1:
        return _serial(fn, todo)
    return _processes(fn, todo, min(workers, len(todo)), preload)
