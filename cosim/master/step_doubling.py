"""Step-size control by step doubling, with rollback (the master's loop under a
StepControl): each step of h is taken once and, from the saved states, as two halves;
the controlled outputs' difference is the error estimate. An accepted step keeps the
halves (their two rows are recorded); a rejected one restores the saved states and tries
a shorter step. The host runs at its own times, which end a step."""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from .errors import ComponentError
from .results import ResultWriter
from .signals import raise_if_stopped
from .stepcontrol import StepControl

if TYPE_CHECKING:
    from .master import Master


def run(m: Master, sc: StepControl, stop_ns: int, writer: ResultWriter | None, record_every: int,
        progress: Callable[[int], None] | None) -> None:
    """Step m to stop_ns under sc, recording every record_every-th accepted half step."""
    ncol = 0 if writer is None else len(writer.columns)
    rows = [np.empty(ncol), np.empty(ncol)]
    if m._saved is None:
        m._saved = [None] * len(m.components)
    while m._t < stop_ns:
        raise_if_stopped()
        t = m._t
        if m._host is not None and t >= m._host_next and t != m._host_last:
            m._call_host(t)
        end = stop_ns if m._host_period is None else min(stop_ns, m._host_next)
        planned = m._h_ctrl
        h = sc.fit(planned, end - t)
        if h < 2:  # too short to halve: take it as it is
            _record_step(m, t, h, writer, rows[0])
            m._t = t + h
            m.steps += 1
            continue
        err = _step_doubled(m, sc, t, h, writer, rows)
        accepted = err <= 1.0 or h <= sc.h_min_ns
        if accepted:
            _accept_halves(m, t, h, writer, rows, record_every)
            if progress is not None:
                progress(m._t)
        else:
            m.rejected_steps += 1
            _restore_saved(m)
        m._h_ctrl = sc.next_step(h, planned, err, accepted)


def _step_doubled(m: Master, sc: StepControl, t: int, h: int, writer: ResultWriter | None,
                  rows: list[np.ndarray]) -> float:
    """One step of h, then (from the saved states) two of h/2; the error estimate of
    the controlled outputs, infinite when the coarse or a half step failed. A failure
    of the halves at h_min fails the run, with their rows written."""
    assert m._saved is not None
    for j, c in enumerate(m.components):
        m._saved[j] = c.get_state(m._saved[j])
    np.copyto(m._saved_signals, m._signals)
    coarse, failure = None, None
    try:
        m._step(t, h, None)
        coarse = m._signals[sc.signal_index]
    except ComponentError as e:
        failure = e
    _restore_saved(m)
    h1 = h // 2
    done = 0
    try:
        m._step(t, h1, rows[0] if writer is not None else None)
        done = 1
        m._step(t + h1, h - h1, rows[1] if writer is not None else None)
        done = 2
    except ComponentError as e:
        if h <= sc.h_min_ns:
            if writer is not None:
                for r, tr in zip(rows[:done + 1], (t, t + h1)):
                    writer.append(tr, r)
            raise
        failure = e
    # no failure means the coarse step gave its outputs
    return sc.error(m._signals[sc.signal_index], coarse) if failure is None and coarse is not None \
        else math.inf


def _accept_halves(m: Master, t: int, h: int, writer: ResultWriter | None, rows: list[np.ndarray],
                   record_every: int) -> None:
    h1 = h // 2
    if writer is not None:
        for r, tr in ((rows[0], t), (rows[1], t + h1)):
            if m.steps % record_every == 0:
                writer.append(tr, r)
            m.steps += 1
    else:
        m.steps += 2
    m._t = t + h


def _restore_saved(m: Master) -> None:
    assert m._saved is not None   # the controlled loop saved every state before the step
    for c, s in zip(m.components, m._saved):
        c.set_state(s)
    np.copyto(m._signals, m._saved_signals)


def _record_step(m: Master, t: int, h: int, writer: ResultWriter | None, row: np.ndarray) -> None:
    if writer is None:
        m._step(t, h, None)
        return
    try:
        m._step(t, h, row)
    finally:
        writer.append(t, row)

# -- host controller ----------------------------------------------------------------
