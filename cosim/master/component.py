"""The one interface the master steps: FMUs, Python models and (later) the CAN network.

It copies FMI 2.0 Co-Simulation semantics:

    setup(t0)          fmi2SetupExperiment + fmi2Enter/ExitInitializationMode
    set_inputs(u)      fmi2SetReal of every input, in one call
    step(t, h)         fmi2DoStep(t, h): advance from t to t + h with the inputs held
    get_outputs()      fmi2GetReal of every output, in one call
    get_state(reuse)   fmi2GetFMUstate (reuse: overwrite an earlier state, as FMI allows)
    set_state(s)       fmi2SetFMUstate
    free_state(s)      fmi2FreeFMUstate
    terminate()        fmi2Terminate; close() then releases everything (fmi2FreeInstance)

Time is an integer number of nanoseconds. A component must give the same outputs for
the same sequence of calls (no wall clock, no threads, no global random state), so that
runs are bit-identical. Inputs and outputs are float64 arrays ordered as `inputs` and
`outputs`; `step` sees the inputs of the last `set_inputs` as constant over the step.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Port:
    """One real-valued input or output: name, SI unit string ('' if dimensionless/unknown),
    start value (what an unconnected input holds) and a description."""

    name: str
    unit: str = ""
    start: float = 0.0
    description: str = ""


class Component(abc.ABC):
    """Base class of everything the master steps.

    Subclasses set `name`, `inputs` and `outputs` in __init__ (call super().__init__) and
    implement the abstract methods. `bind` is optional: the master calls it once before
    the run with its own buffers for this component's inputs and outputs; a component may
    then read `set_inputs`' argument without copying (it is always that same array) and
    write its outputs straight into the output buffer and return it from `get_outputs`,
    which saves one copy per step.
    """

    #: True if get_state/set_state work; the master's step-size control needs it.
    can_rollback: bool = True
    #: True if it takes only the communication step it was started with (an FMU with
    #: canHandleVariableCommunicationStepSize="false"): no step control, no short last step.
    fixed_step_only: bool = False

    def __init__(self, name: str, inputs: list[Port], outputs: list[Port]):
        self.name = name
        self.inputs: list[Port] = list(inputs)
        self.outputs: list[Port] = list(outputs)

    # -- life cycle ---------------------------------------------------------------------
    @abc.abstractmethod
    def setup(self, start_time_ns: int) -> None:
        """Initialize (or re-initialize, for a second run) at start_time_ns."""

    def bind(self, inputs: np.ndarray, outputs: np.ndarray) -> None:
        """Master-owned buffers for the inputs/outputs of this component (optional)."""

    @abc.abstractmethod
    def terminate(self) -> None:
        """End the simulation; `setup` may start a new one afterwards."""

    def close(self) -> None:
        """Release every resource (libraries, temporary files). Default: nothing."""

    # -- stepping -----------------------------------------------------------------------
    @abc.abstractmethod
    def set_inputs(self, values: np.ndarray) -> None:
        """All inputs at once, in `inputs` order (float64, length len(inputs))."""

    @abc.abstractmethod
    def step(self, t_ns: int, h_ns: int) -> None:
        """Advance from t_ns (the component's current time) to t_ns + h_ns."""

    @abc.abstractmethod
    def get_outputs(self) -> np.ndarray:
        """All outputs at once, in `outputs` order, in a preallocated buffer that the
        next call overwrites."""

    # -- rollback -----------------------------------------------------------------------
    @abc.abstractmethod
    def get_state(self, reuse: Any = None) -> Any:
        """A snapshot of the complete state. If `reuse` is a snapshot this component
        returned earlier, it may be overwritten and returned (no allocation)."""

    @abc.abstractmethod
    def set_state(self, state: Any) -> None:
        """Restore a snapshot from get_state (the component's time included)."""

    def free_state(self, state: Any) -> None:
        """Release a snapshot. Default: nothing (Python objects are garbage collected)."""

    # -- description --------------------------------------------------------------------
    def diagnostics(self) -> str:
        """Extra text for an error report (e.g. an FMU's last log messages). Default: ''."""
        return ""

    def describe(self) -> dict[str, Any]:
        """What the run's config/versions files record about this component."""
        cls = type(self)
        return {"kind": "python", "class": f"{cls.__module__}.{cls.__qualname__}"}

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r}: {len(self.inputs)} in, {len(self.outputs)} out>"


_REQUIRED = ("setup", "set_inputs", "step", "get_outputs", "get_state", "set_state", "terminate")


def as_port(p: Any) -> Port:
    """A Port from a Port, a (name, unit[, start[, description]]) tuple or a name."""
    if isinstance(p, Port):
        return p
    if isinstance(p, str):
        return Port(p)
    if isinstance(p, (tuple, list)) and p and isinstance(p[0], str):
        return Port(*p)
    name, unit = getattr(p, "name", None), getattr(p, "unit", "")
    if isinstance(name, str):
        return Port(name, unit or "", float(getattr(p, "start", 0.0) or 0.0), getattr(p, "description", "") or "")
    raise TypeError(f"cannot read a port from {p!r}")


class _Adapted(Component):
    """A duck-typed component (same methods, ports as (name, unit) tuples, get_state
    without `reuse`) behind the Component interface. The stepping methods are the
    wrapped object's own bound methods, so the adapter costs nothing per step."""

    def __init__(self, obj: Any):
        super().__init__(obj.name, [as_port(p) for p in obj.inputs], [as_port(p) for p in obj.outputs])
        self.wrapped = obj
        self.setup = obj.setup
        self.set_inputs = obj.set_inputs
        self.step = obj.step
        self.get_outputs = obj.get_outputs
        self.set_state = obj.set_state
        self.terminate = obj.terminate
        for optional in ("bind", "close", "free_state", "diagnostics"):
            if callable(getattr(obj, optional, None)):
                setattr(self, optional, getattr(obj, optional))
        self.can_rollback = bool(getattr(obj, "can_rollback", True))

    # class-level definitions satisfy the ABC; the instance attributes above shadow them
    def setup(self, start_time_ns: int) -> None: ...
    def set_inputs(self, values: np.ndarray) -> None: ...
    def step(self, t_ns: int, h_ns: int) -> None: ...
    def get_outputs(self) -> np.ndarray: ...
    def set_state(self, state: Any) -> None: ...
    def terminate(self) -> None: ...

    def get_state(self, reuse: Any = None) -> Any:
        return self.wrapped.get_state()

    def describe(self) -> dict[str, Any]:
        if callable(getattr(self.wrapped, "describe", None)):
            return self.wrapped.describe()
        cls = type(self.wrapped)
        return {"kind": "python", "class": f"{cls.__module__}.{cls.__qualname__}"}


def as_component(obj: Any) -> Component:
    """`obj` itself if it is a Component, else an adapter over an object that has `name`,
    `inputs`, `outputs` and the Component methods (raises TypeError naming what is missing)."""
    if isinstance(obj, Component):
        return obj
    missing = [m for m in _REQUIRED if not callable(getattr(obj, m, None))]
    missing += [a for a in ("name", "inputs", "outputs") if not hasattr(obj, a)]
    if missing:
        raise TypeError(f"{obj!r} is not a component: it lacks {', '.join(missing)}")
    return _Adapted(obj)
