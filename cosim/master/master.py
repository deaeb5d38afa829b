"""The stepping loop: fixed-step Jacobi or Gauss-Seidel, optional step-size control.

One communication step from t to t + h:

  1. the host controller runs if one is due at t and writes its setpoints to the
     inputs it drives;
  2. jacobi: every input is gathered from the outputs at t (one numpy take), then every
     component is set, stepped and read; gauss-seidel: components in the declared order,
     each gathering its inputs just before it steps, so it sees the outputs its
     predecessors produced in this step;
  3. the outputs are checked for NaN/inf (one numpy sum per step; the detailed search
     that names the component and output runs only when the sum is not finite).

Time is integer ns on the grid t0 + k*h (a shorter last step ends exactly at the stop
time; with an FMU whose canHandleVariableCommunicationStepSize is false, a stop time off
the grid and step control are refused). Rows of the results hold, at t, the outputs at t and the inputs applied over the
step that starts at t; the last row holds the outputs at the stop time and the inputs
they would feed. When a step fails, its row (outputs at its start, inputs it was given)
is still written, unless record_every skips that step.

Initialization gives every connected input its source's value before any step, in the
dependency order of the connection graph and the components' InitialUnknowns (an
algebraic loop there is refused when the master is built). An FMU that asks to end
(fmi2Discard with fmi2Terminated) ends the run cleanly at its last successful time,
status 'terminated'; a step it discards otherwise is retried shorter under step control
and fails the run without it.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from . import diagnostics, recording, step_doubling
from .batch import BatchMemberError
from .component import Component
from .connections import Wiring
from .errors import (
    ComponentError,
    ConfigurationError,
    CosimError,
    DiskFullError,
    FMUTerminated,
    did_you_mean,
)
from .host import HostController, HostFunction, HostInputs, SignalView
from .kernel import Kernel
from .plan import PlanEntry, batched
from .progress import Notifier, ProgressCallback
from .recording import RunResult
from .results import FLUSH_S, ResultWriter, disk_full
from .signals import raise_if_stopped
from .stepcontrol import StepControl

ORDERS = ("jacobi", "gauss-seidel")
_NEVER = 2**62   # a time no run reaches (ns): when there is no host
_add_reduce = np.add.reduce


def _check_settings(step_ns: int, order: str, host: Any, host_period_ns: int | None,
                    step_control: StepControl | None, switches: Mapping[str, Any]) -> None:
    """The master's own settings (all problems at once)."""
    problems = [f"{name} must be True or False, got {v!r}" for name, v in switches.items() if not isinstance(v, bool)]
    if not isinstance(step_ns, int) or isinstance(step_ns, bool) or step_ns <= 0:
        problems.append(f"step_ns must be a positive integer number of nanoseconds, got {step_ns!r}")
    if order not in ORDERS:
        problems.append(f"unknown order '{order}'" + did_you_mean(order, ORDERS, "order"))
    if host is not None and not callable(host):
        problems.append("host must be callable as host(t_ns, outputs)")
    if host_period_ns is not None:
        if host is None:
            problems.append("host_period_ns given without a host")
        elif not isinstance(host_period_ns, int) or host_period_ns <= 0:
            problems.append(f"host_period_ns must be a positive integer, got {host_period_ns!r}")
        elif step_control is None and isinstance(step_ns, int) and step_ns > 0 and host_period_ns % step_ns:
            problems.append(f"host_period_ns {host_period_ns} is not a multiple of step_ns {step_ns}")
    if problems:
        raise ConfigurationError(problems)


@dataclass
class MasterState:
    """A snapshot of a whole co-simulation for Master.set_state."""

    time_ns: int
    signals: np.ndarray
    host_next_ns: int
    host_last_ns: int | None
    h_ns: int
    components: list[Any]


class Master:
    """Steps a set of components wired by connections.

    components: Component instances (FMUComponent, Python components, ...)
    connections: 'a.y -> b.u' strings or ('a.y', 'b.u') pairs, validated here
    step_ns: communication step (integer ns)
    order: 'jacobi' or 'gauss-seidel'; gauss_seidel_order lists component names
    fixed_inputs: 'comp.input' -> constant for unconnected inputs (else the start value)
    host: a host(t_ns, outputs) -> setpoints callable or a HostController; host_inputs
        lists the inputs it drives (validated before the run) and host_period_ns how
        often it runs (None: every step)
    step_control: a StepControl to vary the step with rollback (off by default)
    check_finite: stop on a NaN/inf output, naming the component and output
    batch_fmus, kernel: step consecutive FMUs in one C call (batch.py), and the whole loop
        in C where every entry can (kernel.py); both give the plain Python loop's bits
    """

    def __init__(self, components: Sequence[Component], connections: Iterable = (), *,
                 step_ns: int = 1_000_000, order: str = "jacobi",
                 gauss_seidel_order: Sequence[str] | None = None,
                 fixed_inputs: Mapping[str, float] | None = None,
                 host: HostFunction | HostController | None = None,
                 host_inputs: Sequence[str] | None = None, host_period_ns: int | None = None,
                 step_control: StepControl | None = None, check_finite: bool = True,
                 batch_fmus: bool = True, kernel: bool = True):
        if isinstance(host, HostController):
            if host_inputs is not None or host_period_ns is not None:
                raise ConfigurationError("give host_inputs/host_period_ns inside the HostController, not twice")
            host_inputs, host_period_ns, host = list(host.inputs), host.period_ns, host.function
        _check_settings(step_ns, order, host, host_period_ns, step_control,
                        {"check_finite": check_finite, "batch_fmus": batch_fmus, "kernel": kernel})
        self.wiring = Wiring(components, connections, fixed_inputs, host_inputs)
        self.components = self.wiring.components
        self.step_ns = step_ns
        self.order = order
        self._jacobi = order == "jacobi"
        self.check_finite = check_finite
        self._sequence = self._stepping_sequence(order, gauss_seidel_order)
        self.step_control = step_control
        self._fixed_step = [c.name for c in self.components if c.fixed_step_only]
        if step_control is not None:
            self._check_step_control(step_control)
        self._host = host
        self._host_period = host_period_ns
        self._host_inputs = HostInputs(self.wiring, declared=host_inputs is not None)
        self._lay_out_buffers()
        # The hot loop walks these entries: bound methods and buffers, nothing looked up.
        self._plan = [PlanEntry(i, self.components[i].set_inputs, self.components[i].step,
                                self.components[i].get_outputs, self._u_views[i], self._y_views[i], self._src[i])
                      for i in self._sequence]
        if batch_fmus:
            self._plan = batched(self._plan, self.components, self._signals, gauss_seidel=not self._jacobi)
        self._init_order = self.wiring.initialization_order()
        self._ended: FMUTerminated | None = None
        self._t0 = 0
        self._t = 0
        self._h_ctrl = 0                  # the step control's next step
        self._host_next = _NEVER          # when the host runs next
        self._host_last: int | None = None
        self._initialized = False
        self._saved: list[Any] | None = None
        self._saved_signals = np.empty_like(self._signals)
        self.steps = self.rejected_steps = self.component_steps = 0
        self._rec_y = self._rec_u = np.empty(0, dtype=np.intp)   # the recorded outputs and inputs
        self._use_kernel = kernel
        self._kernel: Kernel | Literal[False] | None = None if kernel else False   # built after the first step

    def _stepping_sequence(self, order: str, gauss_seidel_order: Sequence[str] | None) -> list[int]:
        """The components' indices in the order they step (gauss_seidel_order by name)."""
        names = [c.name for c in self.components]
        if gauss_seidel_order is None:
            return list(range(len(self.components)))
        if order != "gauss-seidel":
            raise ConfigurationError("gauss_seidel_order given but order is not 'gauss-seidel'")
        gs = list(gauss_seidel_order)
        bad = [n for n in gs if n not in names]
        if bad or sorted(gs) != sorted(names):
            missing = [n for n in names if n not in gs]
            raise ConfigurationError(
                [f"gauss_seidel_order: unknown component '{n}'" + did_you_mean(n, names, "component") for n in bad]
                + ([f"gauss_seidel_order must list every component once; missing {missing}"]
                   if missing or not bad else []))
        return [names.index(n) for n in gs]

    def _check_step_control(self, step_control: StepControl) -> None:
        no_rollback = [c.name for c in self.components if not c.can_rollback]
        if no_rollback:
            raise ConfigurationError(f"step control needs get/set state, which {', '.join(no_rollback)} cannot do")
        if self._fixed_step:
            raise ConfigurationError(f"step control varies the communication step, which "
                                     f"{', '.join(self._fixed_step)}"
                                     " cannot take (canHandleVariableCommunicationStepSize=\"false\"): run without "
                                     "step control")
        step_control.validate(self.wiring.output_index, self.step_ns)

    def _lay_out_buffers(self) -> None:
        """The signal vector (outputs, then the inputs' own slots), the input vector, and
        each component's views of them."""
        w = self.wiring
        self._signals = w.initial_signals.copy()
        self._U = np.zeros(w.n_inputs)
        self._y_all = self._signals[:w.n_outputs]
        self._u_views = [self._U[sl] for sl in w.in_slices]
        self._y_views = [self._signals[sl] for sl in w.out_slices]
        self._src_all = w.source_index
        self._src = [np.ascontiguousarray(w.source_index[sl]) for sl in w.in_slices]
        self._own_slots = np.arange(w.n_outputs, w.n_outputs + w.n_inputs, dtype=np.intp)
        self.outputs = SignalView(self._signals, self.components, w.out_slices, w.output_index)

    # -- introspection ------------------------------------------------------------------
    @property
    def unconnected_inputs(self) -> list[str]:
        """Inputs neither connected nor host-driven: they hold their fixed or start value."""
        return list(self.wiring.unconnected)

    @property
    def time_ns(self) -> int:
        return self._t

    def describe(self) -> dict[str, Any]:
        sc = self.step_control
        host = None
        if self._host is not None:
            f = self._host
            host = {"function": f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', type(f).__name__)}",
                    "inputs": list(self.wiring.host_inputs), "period_ns": self._host_period}
        return {"components": [{"name": c.name, **c.describe()} for c in self.components],
                **self.wiring.describe(), "step_ns": self.step_ns, "order": self.order,
                "sequence": [self.components[i].name for i in self._sequence],
                "host": host, "check_finite": self.check_finite,
                "step_control": None if sc is None else {
                    k: getattr(sc, k) for k in ("h_min_ns", "h_max_ns", "h_start_ns", "quantum_ns", "rtol",
                                                "atol", "outputs", "safety", "grow_max", "shrink_min")}}

    # -- life cycle ---------------------------------------------------------------------
    def initialize(self, start_time_ns: int = 0) -> None:
        """Set up every component at start_time_ns and read the initial outputs.

        Every component enters initialization mode with its inputs at their fixed or start
        values; then, in the order of the connection graph and of each component's
        initial_dependencies (an FMU's InitialUnknowns), every connected input is given
        the value its source has, and the outputs that depend on it are read again; then
        every component leaves initialization mode and its outputs are read."""
        if not isinstance(start_time_ns, int) or isinstance(start_time_ns, bool):
            raise ConfigurationError(f"start time must be an integer number of ns, got {start_time_ns!r}")
        self._free_saved()
        self._signals[:] = self.wiring.initial_signals
        self._signals.take(self._own_slots, out=self._U)
        for i, c in enumerate(self.components):
            self._initializing(i, start_time_ns, self._enter, c, i, start_time_ns)
        stale = [False] * len(self.components)
        for kind, i, index in self._init_order:
            if kind == "in":
                self._U[index] = self._signals[self._src_all[index]]
                stale[i] = True
            elif stale[i]:
                self._initializing(i, start_time_ns, self._exchange, i)
                stale[i] = False
        for i, c in enumerate(self.components):
            if stale[i]:
                self._initializing(i, start_time_ns, c.set_inputs, self._u_views[i])
            self._initializing(i, start_time_ns, c.exit_initialization)
            self._initializing(i, start_time_ns, self._read_outputs, i)
        self._t0 = self._t = start_time_ns
        self._h_ctrl = self.step_control.first_step_ns if self.step_control else 0
        self._host_next = start_time_ns if self._host is not None else _NEVER
        self._host_last = None
        self._ended = None
        self.steps = self.rejected_steps = self.component_steps = 0
        self._initialized = True
        self._kernel = None if self._use_kernel else False
        if self.check_finite:
            self._check_outputs(start_time_ns, 0, initial=True)

    def _enter(self, c: Component, i: int, start_time_ns: int) -> None:
        c.bind(self._u_views[i], self._y_views[i])
        c.enter_initialization(start_time_ns)
        self._exchange(i)

    def _exchange(self, i: int) -> None:
        self.components[i].set_inputs(self._u_views[i])
        self._read_outputs(i)

    def _read_outputs(self, i: int) -> None:
        y = self.components[i].get_outputs()
        if y is not self._y_views[i]:
            self._y_views[i][:] = y

    def _initializing(self, i: int, t: int, call: Callable, *args) -> None:
        try:
            call(*args)
        except CosimError:
            raise
        except Exception as e:
            raise self._component_error(i, t, 0, e, "initialization") from e

    def terminate(self) -> None:
        """Terminate every component (all of them, even if one fails) and free saved states."""
        self._free_saved()
        first: BaseException | None = None
        for c in self.components:
            try:
                c.terminate()
            except Exception as e:
                first = first or e
        self._initialized = False
        if first is not None:
            raise first

    def close(self) -> None:
        """Release every component (FMU instances, temporary files)."""
        for c in self.components:
            try:
                c.close()
            except Exception:
                pass

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc) -> None:
        try:
            if self._initialized:
                self.terminate()
        finally:
            self.close()

    def _free_saved(self) -> None:
        if self._saved is not None:
            for c, s in zip(self.components, self._saved):
                if s is not None:
                    c.free_state(s)
            self._saved = None

    # -- snapshots ----------------------------------------------------------------------
    def get_state(self) -> MasterState:
        """Snapshot of every component and of the master's signals (free with free_state)."""
        self._require_initialized()
        return MasterState(self._t, self._signals.copy(), self._host_next, self._host_last, self._h_ctrl,
                           [c.get_state() for c in self.components])

    def set_state(self, state: MasterState) -> None:
        self._require_initialized()
        for c, s in zip(self.components, state.components):
            c.set_state(s)
        self._signals[:] = state.signals
        self._t, self._host_next, self._host_last, self._h_ctrl = (
            state.time_ns, state.host_next_ns, state.host_last_ns, state.h_ns)

    def free_state(self, state: MasterState) -> None:
        for c, s in zip(self.components, state.components):
            c.free_state(s)
        state.components = []

    def _require_initialized(self) -> None:
        if not self._initialized:
            raise CosimError("the master is not initialized (call initialize() or run())")

    # -- stepping -----------------------------------------------------------------------
    def advance(self, stop_ns: int) -> int:
        """Step until stop_ns without recording; returns the time reached."""
        self._require_initialized()
        self._loop(stop_ns, None, 1, None)
        return self._t

    def _step(self, t: int, h: int, row: np.ndarray | None) -> None:
        """One communication step of every component from t to t + h (row: fill it)."""
        sig = self._signals
        i = -1
        try:
            if self._jacobi:
                sig.take(self._src_all, out=self._U, mode="wrap")
                if row is not None:
                    self._fill_row(row, outputs=True)
                for i, set_inputs, step, get_outputs, u, y, _ in self._plan:  # noqa: B007 (i: see except)
                    set_inputs(u)
                    step(t, h)
                    out = get_outputs()
                    if out is not y:
                        y[:] = out
            else:
                if row is not None:
                    sig.take(self._rec_y, out=row[:len(self._rec_y)], mode="wrap")
                for i, set_inputs, step, get_outputs, u, y, src in self._plan:  # noqa: B007 (i: see except)
                    sig.take(src, out=u, mode="wrap")
                    set_inputs(u)
                    step(t, h)
                    out = get_outputs()
                    if out is not y:
                        y[:] = out
                if row is not None:
                    self._fill_row(row, outputs=False)
        except Exception as e:
            self._step_failed(e, i, t, h, row)
        finally:
            self.component_steps += 1
        if self.check_finite and self._y_all.size:
            s = _add_reduce(self._y_all)  # a NaN/inf anywhere makes the sum non-finite
            if not -math.inf < s < math.inf:
                self._check_outputs(t, h)

    def _step_failed(self, e: Exception, i: int, t: int, h: int, row: np.ndarray | None) -> None:
        """Raise what the failure `e` of component i (-1: the master) in the step from t
        by h means, the step's row (if recorded) filled as far as the step got."""
        if isinstance(e, BatchMemberError):  # name the FMU that failed, not the batch
            i, e = e.index, e.error
        if row is not None and not self._jacobi:
            self._fill_row(row, outputs=False, failed_at=i)
        if isinstance(e, FMUTerminated):
            e.step_ns, e.index = (t, h), i
            raise e from None
        if isinstance(e, CosimError):
            raise e
        if disk_full(e):   # a component writing its own files (a CAN log) found the disk full
            name = self.components[i].name if i >= 0 else "the master"
            raise DiskFullError(f"the disk is full ({name} writing at t = {t / 1e9:.9g} s): {e}",
                                component=name, time_s=t / 1e9) from e
        raise self._component_error(i, t, h, e, "step") from e

    def _fill_row(self, row: np.ndarray, outputs: bool, failed_at: int | None = None) -> None:
        ny = len(self._rec_y)
        if outputs:
            self._signals.take(self._rec_y, out=row[:ny], mode="wrap")
        self._U.take(self._rec_u, out=row[ny:], mode="wrap")
        if failed_at is not None:
            # Gauss-Seidel: components after the failing one were never given inputs.
            pos = [e.comp_index for e in self._plan]
            unreached = pos[pos.index(failed_at) + 1:] if failed_at in pos else []
            idx = np.concatenate([np.arange(self.wiring.n_inputs)[self.wiring.in_slices[i]] for i in unreached]
                                 ) if unreached else np.empty(0, dtype=np.intp)
            cols = np.flatnonzero(np.isin(self._rec_u, idx))
            row[ny + cols] = math.nan

    def _loop(self, stop_ns: int, writer: ResultWriter | None, record_every: int,
              progress: Notifier | None) -> None:
        if stop_ns < self._t:
            raise ConfigurationError(f"stop time {stop_ns} ns is before the current time {self._t} ns")
        self._check_on_grid(stop_ns)
        if self.step_control is not None:
            step_doubling.run(self, self.step_control, stop_ns, writer, record_every, progress)
            return
        h, t0 = self.step_ns, self._t0
        host = self._host
        while self._t < stop_ns:
            raise_if_stopped()
            if self.steps and self._kernel is None:
                self._kernel = Kernel.for_master(self) or False
            if self._kernel:
                self._kernel.run(stop_ns, writer, record_every, progress)
                if self._t >= stop_ns:
                    break
            t = self._t
            k = (t - t0) // h
            t_next = min(t0 + (k + 1) * h, stop_ns)
            if host is not None and t >= self._host_next:
                self._call_host(t)
            if writer is not None and (k % record_every == 0):
                row = writer.next_row()
                try:
                    self._step(t, t_next - t, row)
                finally:
                    writer.commit(t)  # the failing step's row too: its inputs explain the failure
            else:
                self._step(t, t_next - t, None)
            self._t = t_next
            self.steps += 1
            if progress is not None:
                progress(t_next)

    def _check_on_grid(self, stop_ns: int) -> None:
        """A stop time off the grid t0 + k h needs a shorter last step, which an FMU that
        cannot handle a variable communication step size must not be given."""
        h, off = self.step_ns, (stop_ns - self._t0) % self.step_ns
        if off and self._fixed_step:
            below = stop_ns - off
            raise ConfigurationError(
                f"stop time {stop_ns / 1e9:.9g} s is not on the communication grid of {h / 1e9:.9g} s from "
                f"{self._t0 / 1e9:.9g} s, and {', '.join(self._fixed_step)} cannot take the shorter last step "
                f"(canHandleVariableCommunicationStepSize=\"false\"): stop at {below / 1e9:.9g} s or "
                f"{(below + h) / 1e9:.9g} s")

    def _call_host(self, t: int) -> None:
        self._host_last = t
        self._host_next = t + self._host_period if self._host_period is not None else t + 1
        assert self._host is not None   # called only when there is a host
        try:
            setpoints = self._host(t, self.outputs)
        except CosimError:
            raise
        except Exception as e:
            raise ComponentError(f"the host controller raised {type(e).__name__} at t = {t / 1e9:.9g} s: {e}",
                                 component="host", time_s=t / 1e9) from e
        if setpoints is not None:
            self._host_inputs.write(setpoints, self._signals, t)

    # -- errors -------------------------------------------------------------------------
    def _component_error(self, i: int, t: int, h: int, exc: BaseException, phase: str) -> ComponentError:
        if i < 0:
            return diagnostics.master_error(t, exc)
        return diagnostics.component_error(self.components[i], self._u_views[i], self._input_source, t, h, exc,
                                           phase)

    def _input_source(self, full: str) -> str:
        """Where an input's value comes from, in words (for an error message)."""
        src = self.wiring.driven_by.get(full)
        return (f"from output '{src}'" if src else
                "set by the host controller" if full in self._host_inputs else "its fixed value")

    def _check_outputs(self, t: int, h: int, initial: bool = False) -> None:
        for i in self._sequence:
            err = diagnostics.non_finite_output(self.components[i], self._y_views[i], self._u_views[i],
                                                self._input_source, t, h, initial)
            if err is not None:
                raise err

    # -- the run ------------------------------------------------------------------------
    def record_columns(self, record: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
        """The recorded column names and units (outputs first, then inputs)."""
        w = self.wiring
        if record is None:
            outs, ins = list(w.output_index), list(w.input_index)
        else:
            outs, ins, problems = [], [], []
            for n in record:
                if n in w.output_index:
                    outs.append(n)
                elif n in w.input_index:
                    ins.append(n)
                else:
                    problems.append(f"record: unknown output or input '{n}'"
                                    + did_you_mean(n, list(w.output_index) + list(w.input_index), "port"))
            if problems:
                raise ConfigurationError(problems)
        self._rec_y = np.array([w.output_index[n] for n in outs], dtype=np.intp)
        self._rec_u = np.array([w.input_index[n] for n in ins], dtype=np.intp)
        units = [w.output_ports[n].unit for n in outs] + [w.input_ports[n].unit for n in ins]
        return outs + ins, units

    def run(self, stop_time_ns: int, *, start_time_ns: int = 0, out_dir: str | Path | None = None,
            record: Sequence[str] | None = None, record_every: int = 1, flush_s: float = FLUSH_S,
            csv: bool = True, csv_every: int = 1, progress: ProgressCallback | None = None,
            progress_interval_ns: int | None = None, tqdm: bool = False,
            config: Mapping[str, Any] | None = None) -> RunResult:
        """Initialize, step from start to stop, record, terminate.

        out_dir: where results.h5/csv, config.json, versions.json and status.json go
        (None: keep the results in memory only). record: 'comp.port' names to record
        (None: every output and input), every record_every-th step; rows reach the files
        within flush_s of wall time; the CSV takes every csv_every-th recorded row (its
        formatting is the costly part). progress(t_ns, stop_ns) is called every
        progress_interval_ns of simulated time (default 1/200 of the run); tqdm=True
        shows a tqdm bar over simulated seconds. config: the scenario's own settings,
        saved in config.json beside the master's.
        Whatever ends the run (a CosimError, Ctrl-C, SIGTERM, a full disk), the rows up
        to then are on disk and status.json says how it ended (results.STATUSES) before
        the error propagates; a full disk raises DiskFullError.
        """
        return recording.run(self, stop_time_ns, start_time_ns=start_time_ns, out_dir=out_dir, record=record,
                             record_every=record_every, flush_s=flush_s, csv=csv, csv_every=csv_every,
                             progress=progress, progress_interval_ns=progress_interval_ns, tqdm=tqdm, config=config)

    def _end_early(self, ended: FMUTerminated) -> None:
        """An FMU asked to end in the step from t to t + h: the run ends at its last
        successful time (within the step), with its outputs read there; the others keep
        the outputs they last gave."""
        assert ended.step_ns is not None   # _step sets it before it lets the exception through
        t, h = ended.step_ns
        t_end = t + h if ended.time_s is None else min(max(round(ended.time_s * 1e9), t), t + h)
        try:
            self._read_outputs(ended.index)   # FMI 2.0 allows fmi2Get* after a discarded step
        except Exception:
            pass
        self._ended = ended
        if t_end > t:
            self.steps += 1
        self._t = t_end

    def _final_row(self, writer: ResultWriter) -> None:
        if writer.last_time_ns == self._t:
            return
        row = writer.next_row()
        ny = len(self._rec_y)
        self._signals.take(self._src_all, out=self._U, mode="wrap")
        self._signals.take(self._rec_y, out=row[:ny], mode="wrap")
        self._U.take(self._rec_u, out=row[ny:], mode="wrap")
        writer.commit(self._t)
