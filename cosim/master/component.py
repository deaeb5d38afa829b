"""The one interface the master steps: FMUs, Python models and (later) the CAN network.

It copies FMI 2.0 Co-Simulation semantics:

    enter_initialization(t0)  fmi2SetupExperiment + fmi2EnterInitializationMode
    exit_initialization()     fmi2ExitInitializationMode
    setup(t0)          both at once (what a component used on its own needs)
    set_inputs(u)      fmi2Set{Real,Integer,Boolean} of every input, in one call per type
    step(t, h)         fmi2DoStep(t, h): advance from t to t + h with the inputs held
    get_outputs()      fmi2Get{Real,Integer,Boolean} of every output
    get_state(reuse)   fmi2GetFMUstate (reuse: overwrite an earlier state, as FMI allows)
    set_state(s)       fmi2SetFMUstate
    free_state(s)      fmi2FreeFMUstate
    terminate()        fmi2Terminate; close() then releases everything (fmi2FreeInstance)

Time is an integer number of nanoseconds. A component must give the same outputs for
the same sequence of calls (no wall clock, no threads, no global random state), so that
runs are bit-identical. Inputs and outputs are float64 arrays ordered as `inputs` and
`outputs`; `step` sees the inputs of the last `set_inputs` as constant over the step.
Integer, Enumeration and Boolean ports travel in the same float64 arrays (every int32
is exact in a float64; a Boolean is 0.0 or 1.0); a Port's `type` says which it is, and
connections join ports of the same type only.

Between enter_ and exit_initialization the master sets inputs and reads outputs in the
order `initial_dependencies` allows, so that an output computed from an input at
initialization sees the value its source gives, not the input's start value.
"""
from __future__ import annotations

import abc
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.numbers import is_finite, is_number

#: The FMI 2.0 types a port may have (String ports are not exchanged: see fmu.py).
PORT_TYPES = ("Real", "Integer", "Enumeration", "Boolean")
_INT32 = (-2**31, 2**31 - 1)


def name_problem(name: Any) -> str | None:
    """Why a component name cannot be used, or None: it prefixes its ports ('name.port')
    and names its working directory, so it has no dots, slashes or white space."""
    if not isinstance(name, str) or not name or any(c in "./\\" or c.isspace() for c in name):
        return f"component name {name!r} must be non-empty, without dots, slashes or spaces"
    return None


@dataclass(frozen=True)
class Port:
    """One input or output: name, SI unit string ('' if dimensionless/unknown), start
    value (what an unconnected input holds), a description, its FMI type, and for an
    Enumeration the name of its declared type and the values of its items."""

    name: str
    unit: str = ""
    start: float = 0.0
    description: str = ""
    type: str = "Real"
    declared_type: str = ""
    items: tuple[int, ...] = ()

    def type_text(self) -> str:
        return f"Enumeration {self.declared_type}" if self.type == "Enumeration" and self.declared_type else self.type


def check_value(port: Port, value: Any) -> float:
    """`value` as a port of this type carries it (a float64), or TypeError/ValueError
    saying what the type allows."""
    if port.type == "Real":
        if not is_number(value):
            raise TypeError(f"expected a number [{port.unit or '1'}], got {value!r}")
        if not math.isfinite(float(value)):
            raise ValueError(f"must be a finite number [{port.unit or '1'}], got {value!r}")
        return float(value)
    if port.type == "Boolean":
        if not isinstance(value, (bool, np.bool_)) and value not in (0, 1):
            raise TypeError(f"expected true or false (a Boolean), got {value!r}")
        return float(bool(value))
    if not is_finite(value) or int(value) != value:
        raise TypeError(f"expected an integer (an {port.type_text()}), got {value!r}")
    if not _INT32[0] <= int(value) <= _INT32[1]:
        raise ValueError(f"{int(value)} does not fit an {port.type} (32-bit)")
    if port.items and int(value) not in port.items:
        raise ValueError(f"{int(value)} is not an item of {port.type_text()} (allowed: "
                         f"{', '.join(map(str, port.items))})")
    return float(int(value))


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
    #: True if the master may step it inside a C batch (an FMU with Real ports only).
    batchable: bool = False

    def __init__(self, name: str, inputs: list[Port], outputs: list[Port]):
        self.name = name
        self.inputs: list[Port] = list(inputs)
        self.outputs: list[Port] = list(outputs)

    # -- life cycle ---------------------------------------------------------------------
    @abc.abstractmethod
    def setup(self, start_time_ns: int) -> None:
        """Initialize (or re-initialize, for a second run) at start_time_ns."""

    def enter_initialization(self, start_time_ns: int) -> None:
        """The first half of `setup`: after it the master sets inputs and reads outputs in
        dependency order, then calls exit_initialization. Default: all of `setup`."""
        self.setup(start_time_ns)

    def exit_initialization(self) -> None:
        """Leave initialization: stepping may start. Default: nothing."""

    def initial_dependencies(self) -> list[tuple[int, ...]]:
        """For each output, the indices of the inputs its value depends on during
        initialization. Default: none (outputs follow from the initial state alone)."""
        return [()] * len(self.outputs)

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
        for method in ("setup", "set_inputs", "step", "get_outputs", "set_state", "terminate"):
            setattr(self, method, getattr(obj, method))
        for optional in ("bind", "close", "free_state", "diagnostics"):
            if callable(getattr(obj, optional, None)):
                setattr(self, optional, getattr(obj, optional))
        self.can_rollback = bool(getattr(obj, "can_rollback", True))

    # class-level definitions satisfy the ABC; the instance attributes above shadow them
    def setup(self, start_time_ns: int) -> None: ...
    def set_inputs(self, values: np.ndarray) -> None: ...
    def step(self, t_ns: int, h_ns: int) -> None: ...
    def get_outputs(self) -> np.ndarray: raise NotImplementedError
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
