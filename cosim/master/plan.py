"""The stepping loop's plan: per component (in stepping order) the calls and buffers of
its part of a step; consecutive FMUs batched into one C call (batch.py)."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from .component import Component


def _noop(_values) -> None:
    pass


class PlanEntry(NamedTuple):
    """One component's part of a step (or a batch of FMUs, under its first one's index):
    what the stepping loop calls and the buffers it uses, unpacked as a tuple there."""

    comp_index: int                 # the component's index in the master
    set_inputs: Callable[[np.ndarray], None]
    step: Callable[[int, int], None]
    get_outputs: Callable[[], np.ndarray]
    u: np.ndarray
    y: np.ndarray
    src: np.ndarray


def batched(plan: list[PlanEntry], components: Sequence[Component], signals: np.ndarray, *,
            gauss_seidel: bool) -> list[PlanEntry]:
    """Consecutive FMU components of the plan stepped by one C call (batch.py).

    The batch entry gathers, sets, steps and gets inside C, so its own set/get slots
    are no-ops on empty buffers."""
    from .batch import FMUBatch, library
    from .fmu import FMUComponent

    lib = library()
    if lib is None:
        return plan
    out: list[PlanEntry] = []
    run: list[PlanEntry] = []
    empty = np.empty(0)
    empty_src = np.empty(0, dtype=np.intp)

    def flush() -> None:
        if len(run) < 2:
            out.extend(run)
        else:
            members = [(e.comp_index, components[e.comp_index], e.u, e.y, e.src if gauss_seidel else None)
                       for e in run]
            batch = FMUBatch(lib, members, signals)
            out.append(PlanEntry(run[0].comp_index, _noop, batch.step, lambda: empty, empty, empty, empty_src))
        run.clear()

    for entry in plan:
        comp = components[entry.comp_index]
        if type(comp) is FMUComponent and comp.batchable:
            run.append(entry)
        else:
            flush()
            out.append(entry)
    flush()
    return out
