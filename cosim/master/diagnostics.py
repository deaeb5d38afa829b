"""What the master's errors say about a component: the inputs it was given (and where a
non-finite one came from), its own diagnostics, the output that went non-finite."""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .component import Component
from .errors import ComponentError, NonFiniteOutputError

# where a component's input ('comp.input') gets its value, in words
SourceOf = Callable[[str], str]


def inputs_of(c: Component, u: np.ndarray) -> dict[str, float]:
    return {p.name: float(v) for p, v in zip(c.inputs, u)}


def inputs_text(c: Component, u: np.ndarray, source_of: SourceOf) -> str:
    """'name = value [unit], ...', and for every non-finite input where it came from."""
    parts, notes = [], []
    for p, v in zip(c.inputs, u):
        parts.append(f"{p.name} = {float(v):.9g}" + (f" [{p.unit}]" if p.unit else ""))
        if not math.isfinite(v):
            notes.append(f"input '{p.name}' is {float(v)}, {source_of(f'{c.name}.{p.name}')}")
    text = ", ".join(parts) if parts else "(no inputs)"
    return text + ("; " + "; ".join(notes) if notes else "")


def master_error(t: int, exc: BaseException) -> ComponentError:
    return ComponentError(f"the master failed at t = {t / 1e9:.9g} s: {type(exc).__name__}: {exc}", time_s=t / 1e9)


def component_error(c: Component, u: np.ndarray, source_of: SourceOf, t: int, h: int, exc: BaseException,
                    phase: str) -> ComponentError:
    """A component failed in the step from t to t + h, or in another phase at t."""
    when = (f"in the step from t = {t / 1e9:.9g} s to {(t + h) / 1e9:.9g} s" if phase == "step"
            else f"during {phase} at t = {t / 1e9:.9g} s")
    msg = (f"component '{c.name}' failed {when}: {type(exc).__name__}: {exc}\n"
           f"  inputs given: {inputs_text(c, u, source_of)}")
    diag = c.diagnostics()
    if diag:
        msg += "\n  " + diag.replace("\n", "\n  ")
    return ComponentError(msg, component=c.name, time_s=t / 1e9, inputs=inputs_of(c, u))


def non_finite_output(c: Component, y: np.ndarray, u: np.ndarray, source_of: SourceOf, t: int, h: int,
                      initial: bool) -> NonFiniteOutputError | None:
    """The error for the component's first NaN/inf output, None when all are finite."""
    bad = np.flatnonzero(~np.isfinite(y))
    if not bad.size:
        return None
    p = c.outputs[int(bad[0])]
    others = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
    when = (f"at the start t = {t / 1e9:.9g} s" if initial else
            f"after the step from t = {t / 1e9:.9g} s to {(t + h) / 1e9:.9g} s")
    return NonFiniteOutputError(f"component '{c.name}' output '{p.name}' is {float(y[bad[0]])}{others} {when}\n"
                                f"  inputs given: {inputs_text(c, u, source_of)}",
                                component=c.name, time_s=(t + h) / 1e9, variable=p.name, inputs=inputs_of(c, u))
