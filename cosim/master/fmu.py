"""FMUComponent: an FMI 2.0 Co-Simulation FMU behind the Component interface, over FMPy.

FMPy loads the library, instantiates and initializes. The per-step calls (fmi2SetReal
of all inputs, fmi2DoStep, fmi2GetReal of all outputs) go to the library's ctypes
function objects directly, with argtypes unset and every argument prebuilt (value
reference arrays, size_t counts, a c_double step size, and pointers to numpy buffers),
because FMPy's per-call argument conversion and status wrapper cost more than the
FMU's own work for a small actuator model. Status codes are checked here and raised as
fmpy.fmi1.FMICallException, as FMPy would.
"""
from __future__ import annotations

import hashlib
import itertools
import os
import shutil
import tempfile
import weakref
from collections import deque
from collections.abc import Mapping, Sequence
from ctypes import POINTER, byref, c_double, c_int, c_size_t, c_void_p
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import calloc, extract, free
from fmpy.fmi1 import FMICallException, printLogMessage
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2False,
    fmi2ValueReference,
)

from .component import PORT_TYPES, Component, Port, check_value, name_problem
from .errors import ComponentError, ConfigurationError, FMUTerminated, StepDiscarded, did_you_mean
from .fmu_file import load_model_description, out_of_range, platform_name, unit_of
from .simtime import ns_to_s

_P_DOUBLE = POINTER(c_double)
_STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]

# FMPy's native logger proxy (it formats the variadic message) keeps ONE Python logger
# for the whole process, so every instance logs through this dispatcher, which routes
# on componentEnvironment; unknown environments (plain FMPy instances) print as FMPy does.
_LOG_SINKS: dict[int, deque[tuple[int, str, str]]] = {}
_ENV_IDS = itertools.count(1)


def _dispatch_log(env, instance_name, status, category, message) -> None:
    sink = _LOG_SINKS.get(env or 0)
    if sink is None:
        printLogMessage(env, instance_name, status, category, message)
        return
    sink.append((int(status), (category or b"").decode("utf-8", "replace"),
                 (message or b"").decode("utf-8", "replace")))


_LOGGER = fmi2CallbackLoggerTYPE(_dispatch_log)
_ALLOC = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def _claim_logger(callbacks: fmi2CallbackFunctions | None = None) -> None:
    """Point FMPy's native proxy at the dispatcher (someone else may have re-pointed it)."""
    try:
        from fmpy.logging import addLoggerProxy
    except Exception:  # no proxy on this platform: messages arrive unformatted
        return
    if callbacks is None:
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = _LOGGER
    addLoggerProxy(byref(callbacks))


def _start(v) -> float:
    if v.start is None:
        return 0.0
    if isinstance(v.start, str) and v.start.strip().lower() in ("true", "false"):
        return float(v.start.strip().lower() == "true")
    try:
        return float(v.start)
    except ValueError:
        return 0.0


def _port(v, start: float) -> Port:
    """The Port of an FMU input or output (its Enumeration's items included)."""
    items: tuple[int, ...] = ()
    declared = ""
    if v.type == "Enumeration" and v.declaredType is not None:
        declared = v.declaredType.name or ""
        items = tuple(int(it.value) for it in v.declaredType.items)
    return Port(v.name, unit_of(v), start, v.description or "", v.type, declared, items)


# fmi2StatusKind values (fmi2FunctionTypes.h)
_LAST_SUCCESSFUL_TIME, _TERMINATED = 2, 3


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class _TypedPorts:
    """Where the ports of each FMI type sit in a component's input or output vector."""

    def __init__(self, variables):
        kinds = [v.type for v in variables]
        self.real = np.array([j for j, k in enumerate(kinds) if k == "Real"], dtype=np.intp)
        self.ints = np.array([j for j, k in enumerate(kinds) if k in ("Integer", "Enumeration")], dtype=np.intp)
        self.bools = np.array([j for j, k in enumerate(kinds) if k == "Boolean"], dtype=np.intp)
        self.int_vr = [variables[j].valueReference for j in self.ints]
        self.bool_vr = [variables[j].valueReference for j in self.bools]

    def as_ints(self, values: np.ndarray, ports: Sequence[Port]) -> list[int]:
        return [int(check_value(ports[j], float(values[j]))) for j in self.ints]

    def as_bools(self, values: np.ndarray, ports: Sequence[Port]) -> list[bool]:
        return [bool(check_value(ports[j], float(values[j]))) for j in self.bools]


class FMUComponent(Component):
    """One instance of an FMI 2.0 CS FMU.

    parameters: name -> value (Real, Integer, Enumeration, Boolean or String), set before
    initialization in every `setup`; unknown names, variables that are not parameters and
    values outside the type or min/max are rejected here, with a did-you-mean.
    Real, Integer, Enumeration and Boolean inputs and outputs are ports; String inputs
    keep their start value and String outputs are not exchanged (`string_ports`).
    """

    def __init__(self, name: str, fmu: str | Path, parameters: Mapping[str, float | int | bool | str] | None = None,
                 *, instance_name: str | None = None, debug_logging: bool = False):
        problem = name_problem(name)
        if problem:   # before the name makes a directory
            raise ConfigurationError(problem)
        self.fmu_path = Path(fmu).resolve()
        md = load_model_description(self.fmu_path, f"component '{name}'")
        self.model_description = md
        self.guid: str = md.guid
        ins = [v for v in md.modelVariables if v.causality == "input" and v.type in PORT_TYPES]
        outs = [v for v in md.modelVariables if v.causality == "output" and v.type in PORT_TYPES]
        # String inputs keep their start value and String outputs are not exchanged: the
        # master's signals are numbers. They are listed so that a connection names them.
        self.string_ports = [v.name for v in md.modelVariables
                             if v.causality in ("input", "output") and v.type == "String"]
        super().__init__(name, [_port(v, _start(v)) for v in ins], [_port(v, 0.0) for v in outs])
        self._variables = {v.name: v for v in md.modelVariables}
        self.parameters = self._check_parameters(dict(parameters or {}))
        self.can_rollback = bool(md.coSimulation.canGetAndSetFMUstate)
        self.fixed_step_only = not md.coSimulation.canHandleVariableCommunicationStepSize
        self.batchable = all(v.type == "Real" for v in ins + outs)
        self._initial_deps = self._read_initial_dependencies(ins, outs)
        self._instantiate(name, md, instance_name, debug_logging)
        self._initialized = False
        self._needs_reset = False       # set once initialized: a new setup must fmi2Reset first
        self._start_ns = 0
        self._failed = False
        self._closed = False
        self._states: list[c_void_p] = []
        self._prebuild_calls(ins, outs)

    def _instantiate(self, name: str, md: Any, instance_name: str | None, debug_logging: bool) -> None:
        """The FMU unpacked into its own directory and instantiated, with this instance's
        logger and allocator callbacks."""
        # FMU messages of this instance (the newest kept), shown when a call fails.
        self.log: deque[tuple[int, str, str]] = deque(maxlen=50)
        self._env = next(_ENV_IDS)
        _LOG_SINKS[self._env] = self.log
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = _LOGGER
        self._callbacks.allocateMemory = _ALLOC
        self._callbacks.freeMemory = _FREE
        self._callbacks.componentEnvironment = self._env
        _claim_logger(self._callbacks)

        self._tmp = Path(tempfile.mkdtemp(prefix=f"cosim-{name}-"))
        self._cleanup = weakref.finalize(self, shutil.rmtree, str(self._tmp), True)
        extract(str(self.fmu_path), unzipdir=str(self._tmp))
        cwd = os.getcwd()
        try:
            self.slave = FMU2Slave(guid=md.guid, unzipDirectory=str(self._tmp),
                                   modelIdentifier=md.coSimulation.modelIdentifier,
                                   instanceName=instance_name or name)
        except Exception as e:   # the shared library does not load (corrupt, another platform)
            os.chdir(cwd)        # FMPy changes into the binary's directory and, on this error, stays there
            raise ConfigurationError(f"component '{name}': {self.fmu_path}: its binary does not load on this "
                                     f"machine ({' '.join(str(e).split())[-300:]}): rebuild the FMU for "
                                     f"{platform_name()}") from None
        try:
            self.slave.instantiate(callbacks=self._callbacks, loggingOn=debug_logging)
        except Exception as e:
            raise ComponentError(f"component '{name}': fmi2Instantiate failed: {e}{self._log_text()}",
                                 component=name) from e

    def _prebuild_calls(self, ins: list, outs: list) -> None:
        """Prebuilt call arguments: the hot path converts nothing. They cover the Real
        ports; the others go through FMPy's typed calls (_set_inputs_typed, _get_outputs_typed)."""
        self._c = c_void_p(self.slave.component)
        real_in = [v for v in ins if v.type == "Real"]
        real_out = [v for v in outs if v.type == "Real"]
        self._typed_in = _TypedPorts(ins)
        self._typed_out = _TypedPorts(outs)
        self._n_in, self._n_out = len(real_in), len(real_out)
        self._n_in_c, self._n_out_c = c_size_t(self._n_in), c_size_t(self._n_out)
        self._vr_in = (fmi2ValueReference * max(1, self._n_in))(*[v.valueReference for v in real_in])
        self._vr_out = (fmi2ValueReference * max(1, self._n_out))(*[v.valueReference for v in real_out])
        self._u = np.zeros(self._n_in)
        self._y = np.zeros(self._n_out)
        self._u_ptr = self._u.ctypes.data_as(_P_DOUBLE)
        self._y_ptr = self._y.ctypes.data_as(_P_DOUBLE)
        self._u_bound: np.ndarray | None = None
        self._u_bound_ptr: Any = None      # a ctypes pointer to the bound inputs
        # what get_outputs returns (own buffer, or the bound one)
        self._y_out = self._y if self.batchable else np.zeros(len(self.outputs))
        self._y_out_ptr = self._y_ptr
        # The master may roll back (step-size control), so never promise otherwise.
        self._no_set_prior = c_int(fmi2False)
        self._h_ns = -1
        self._h_c = c_double(0.0)
        lib = self.slave.dll
        self._set_real = lib["fmi2SetReal"]   # fresh function objects: FMPy's keep their argtypes
        self._get_real = lib["fmi2GetReal"]
        self._do_step = lib["fmi2DoStep"]
        for f in (self._set_real, self._get_real, self._do_step):
            f.argtypes = None
            f.restype = c_int
        if not self.batchable:   # typed ports: the other methods, chosen once
            self.set_inputs = self._set_inputs_typed  # type: ignore[method-assign]
            self.get_outputs = self._get_outputs_typed  # type: ignore[method-assign]

    # -- parameters ---------------------------------------------------------------------
    def _check_parameters(self, params: dict[str, Any]) -> dict[str, Any]:
        by_name = {v.name: v for v in self.model_description.modelVariables}
        settable = [v.name for v in self.model_description.modelVariables if v.causality == "parameter"]
        problems, checked = [], {}
        for key, value in params.items():
            v = by_name.get(key)
            if v is None:
                problems.append(f"component '{self.name}': unknown parameter '{key}'"
                                + did_you_mean(key, settable, "parameter"))
                continue
            # A state's start value (initial="exact") may be set before initialization too.
            if v.causality != "parameter" and not (v.causality == "local" and v.initial == "exact"):
                hint = {"input": " (an input: connect it or give it a fixed input value)",
                        "calculatedParameter": " (it is calculated from other parameters)"}.get(v.causality, "")
                problems.append(f"component '{self.name}': '{key}' is not a parameter but {v.causality}{hint}")
                continue
            try:
                checked[key] = self._coerce(v, value)
            except (TypeError, ValueError) as e:
                problems.append(f"component '{self.name}': parameter '{key}': {e}")
        if problems:
            raise ConfigurationError(problems)
        return checked

    @staticmethod
    def _coerce(v, value):
        """A parameter value checked against the variable's type and min/max."""
        if v.type == "String":
            if not isinstance(value, str):
                raise TypeError(f"expected a string, got {value!r}")
            return value
        if v.type not in PORT_TYPES:
            raise TypeError(f"{v.type} parameters are not supported")
        x = check_value(_port(v, 0.0), value)
        why = out_of_range(v, x)
        if why is not None:
            raise ValueError(why)
        return x if v.type == "Real" else bool(x) if v.type == "Boolean" else int(x)

    def _apply_parameters(self) -> None:
        by_type: dict[str, tuple[list[int], list]] = {}
        for key, value in self.parameters.items():
            v = self._variables[key]
            vrs, vals = by_type.setdefault("Integer" if v.type == "Enumeration" else v.type, ([], []))
            vrs.append(v.valueReference)
            vals.append(value)
        setters = {"Real": self.slave.setReal, "Integer": self.slave.setInteger,
                   "Boolean": self.slave.setBoolean, "String": self.slave.setString}
        for kind, (vrs, vals) in by_type.items():
            setters[kind](vrs, vals)

    def _real_vrs(self, names: Sequence[str], tunable: bool) -> list[int]:
        by_name = {v.name: v for v in self.model_description.modelVariables}
        vrs, problems = [], []
        for n in names:
            v = by_name.get(n)
            if v is None or v.type != "Real":
                problems.append(f"component '{self.name}': no Real variable '{n}'"
                                + did_you_mean(n, [x.name for x in self.model_description.modelVariables
                                                   if x.type == "Real"], "variable"))
            elif tunable and not (v.causality == "parameter" and v.variability == "tunable"):
                problems.append(f"component '{self.name}': '{n}' is a {v.variability} {v.causality}, not a "
                                "tunable parameter: it cannot change during the run")
            else:
                vrs.append(v.valueReference)
        if problems:
            raise ConfigurationError(problems)
        return vrs

    def get_reals(self, names: Sequence[str]) -> list[float]:
        """Present values of Real variables by name (parameters included)."""
        return list(self.slave.getReal(self._real_vrs(names, tunable=False)))

    def set_tunable(self, values: Mapping[str, float]) -> None:
        """Set tunable Real parameters between steps (FMI 2.0 step mode); the FMU
        recomputes the parameters calculated from them."""
        vrs = self._real_vrs(list(values), tunable=True)
        self.slave.setReal(vrs, [float(self._coerce_real(k, x)) for k, x in values.items()])

    def _coerce_real(self, name: str, value: Any) -> float:
        v = next(x for x in self.model_description.modelVariables if x.name == name)
        try:
            return self._coerce(v, value)
        except (TypeError, ValueError) as e:
            raise ConfigurationError(f"component '{self.name}': parameter '{name}': {e}") from None

    # -- life cycle ---------------------------------------------------------------------
    def enter_initialization(self, start_time_ns: int) -> None:
        _claim_logger()
        try:
            if self._needs_reset:
                self.slave.reset()
            self._needs_reset = True
            self._apply_parameters()
            self.slave.setupExperiment(startTime=ns_to_s(start_time_ns))
            self.slave.enterInitializationMode()
        except FMICallException as e:
            self._failed = True
            raise ComponentError(f"component '{self.name}': initialization failed: {e}{self._log_text()}",
                                 component=self.name, time_s=ns_to_s(start_time_ns)) from e
        self._start_ns = start_time_ns

    def exit_initialization(self) -> None:
        try:
            self.slave.exitInitializationMode()
        except FMICallException as e:
            self._failed = True
            raise ComponentError(f"component '{self.name}': fmi2ExitInitializationMode failed: {e}"
                                 f"{self._log_text()}", component=self.name,
                                 time_s=ns_to_s(self._start_ns)) from e
        self._initialized = True
        self._failed = False
        self._h_ns = -1

    def setup(self, start_time_ns: int) -> None:
        self.enter_initialization(start_time_ns)
        self.exit_initialization()

    def initial_dependencies(self) -> list[tuple[int, ...]]:
        return list(self._initial_deps)

    def _read_initial_dependencies(self, ins, outs) -> list[tuple[int, ...]]:
        """Per output, the inputs its initial value depends on (ModelStructure
        InitialUnknowns). An output not listed there has initial="exact": it depends on
        nothing; a listed one without a dependencies attribute depends on every input."""
        position = {id(v): j for j, v in enumerate(ins)}
        listed = {id(u.variable): u.dependencies for u in self.model_description.initialUnknowns}
        deps: list[tuple[int, ...]] = []
        for v in outs:
            if id(v) not in listed:
                deps.append(())
            elif listed[id(v)] is None:
                deps.append(tuple(range(len(ins))))
            else:
                deps.append(tuple(sorted(position[id(d)] for d in listed[id(v)] if id(d) in position)))
        return deps

    def bind(self, inputs: np.ndarray, outputs: np.ndarray) -> None:
        for a, what in ((inputs, "inputs"), (outputs, "outputs")):
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"{what} buffer must be contiguous float64")
        if inputs.shape != (len(self.inputs),) or outputs.shape != (len(self.outputs),):
            raise ValueError(f"buffers of shape {inputs.shape}/{outputs.shape} do not fit "
                             f"{len(self.inputs)} inputs/{len(self.outputs)} outputs")
        self._u_bound, self._u_bound_ptr = inputs, inputs.ctypes.data_as(_P_DOUBLE)
        self._y_out, self._y_out_ptr = outputs, outputs.ctypes.data_as(_P_DOUBLE)

    def terminate(self) -> None:
        if self._initialized and not self._closed:
            try:
                self.slave.terminate()
            except FMICallException:
                if not self._failed:
                    raise
            self._initialized = False

    def close(self) -> None:
        if self._closed:
            return
        try:
            for s in self._states:
                self.slave.fmi2FreeFMUstate(self._c, byref(s))
            self._states.clear()
            self.slave.freeInstance()
        finally:
            self._closed = True
            _LOG_SINKS.pop(self._env, None)
            self._cleanup()

    # -- stepping (hot path) --------------------------------------------------------------
    def set_inputs(self, values: np.ndarray) -> None:
        if self._n_in == 0:
            return
        if values is self._u_bound:
            ptr = self._u_bound_ptr
        else:
            self._u[:] = values
            ptr = self._u_ptr
        status = self._set_real(self._c, self._vr_in, self._n_in_c, ptr)
        if status > 1:
            self._raise("fmi2SetReal", status)

    def step(self, t_ns: int, h_ns: int) -> None:
        if h_ns != self._h_ns:
            self._h_ns = h_ns
            self._h_c = c_double(h_ns / 1e9)
        status = self._do_step(self._c, c_double(t_ns / 1e9), self._h_c, self._no_set_prior)
        if status > 1:
            self._raise("fmi2DoStep", status)

    def get_outputs(self) -> np.ndarray:
        if self._n_out:
            status = self._get_real(self._c, self._vr_out, self._n_out_c, self._y_out_ptr)
            if status > 1:
                self._raise("fmi2GetReal", status)
        return self._y_out

    # -- Integer, Enumeration and Boolean ports (not on the hot path) ---------------------
    def _set_inputs_typed(self, values: np.ndarray) -> None:
        ports = self._typed_in
        if self._n_in:
            self._u[:] = values[ports.real]
            status = self._set_real(self._c, self._vr_in, self._n_in_c, self._u_ptr)
            if status > 1:
                self._raise("fmi2SetReal", status)
        if ports.ints.size:
            self.slave.setInteger(ports.int_vr, ports.as_ints(values, self.inputs))
        if ports.bools.size:
            self.slave.setBoolean(ports.bool_vr, ports.as_bools(values, self.inputs))

    def _get_outputs_typed(self) -> np.ndarray:
        ports, y = self._typed_out, self._y_out
        if self._n_out:
            status = self._get_real(self._c, self._vr_out, self._n_out_c, self._y_ptr)
            if status > 1:
                self._raise("fmi2GetReal", status)
            y[ports.real] = self._y
        if ports.ints.size:
            y[ports.ints] = self.slave.getInteger(ports.int_vr)
        if ports.bools.size:
            y[ports.bools] = [bool(b) for b in self.slave.getBoolean(ports.bool_vr)]
        return y

    def _raise(self, function: str, status: int):
        self._failed = True
        if function == "fmi2DoStep" and status == 2:
            self._discarded()
        raise FMICallException(function=function, status=status)

    def _discarded(self) -> None:
        """fmi2Discard from fmi2DoStep: the FMU either asks to end or could not take the step."""
        try:
            ended = bool(self.slave.getBooleanStatus(_TERMINATED))
        except FMICallException:
            ended = False
        if ended:
            try:
                t_end = float(self.slave.getRealStatus(_LAST_SUCCESSFUL_TIME))
            except FMICallException:
                t_end = None
            raise FMUTerminated(self.name, t_end)
        raise StepDiscarded("fmi2DoStep returned fmi2Discard: the FMU could not complete the step and does not "
                            "ask to end (fmi2Terminated is false); step control would retry it shorter")

    # -- rollback -----------------------------------------------------------------------
    def get_state(self, reuse: Any = None) -> c_void_p:
        # FMI 2.0: a non-NULL *FMUstate is overwritten in place instead of allocated.
        if reuse is not None and not any(s is reuse for s in self._states):
            raise ValueError(f"component '{self.name}': reuse is not a live state of this FMU")
        state = reuse if reuse is not None else c_void_p()
        self.slave.fmi2GetFMUstate(self._c, byref(state))
        if reuse is None:
            self._states.append(state)
        return state

    def set_state(self, state: c_void_p) -> None:
        self.slave.fmi2SetFMUstate(self._c, state)
        # FMI allows restarting from a stored state after fmi2Error.
        self._failed = False

    def free_state(self, state: c_void_p) -> None:
        self.slave.fmi2FreeFMUstate(self._c, byref(state))
        self._states = [s for s in self._states if s is not state]

    # -- description --------------------------------------------------------------------
    def diagnostics(self) -> str:
        """The FMU's recent warning/error messages, for error reports."""
        return self._log_text().strip()

    def _log_text(self) -> str:
        lines = [f"[{_STATUS[s] if 0 <= s < 6 else s}] {m}" for s, _, m in self.log if s >= 1]
        return ("\nFMU log:\n  " + "\n  ".join(lines[-5:])) if lines else ""

    def describe(self) -> dict[str, Any]:
        md = self.model_description
        return {"kind": "fmu", "fmu": str(self.fmu_path), "sha256": _sha256(self.fmu_path),
                "guid": md.guid, "model_name": md.modelName,
                "model_identifier": md.coSimulation.modelIdentifier,
                "generation_tool": md.generationTool, "generation_date": md.generationDateAndTime,
                "parameters": dict(self.parameters)}
