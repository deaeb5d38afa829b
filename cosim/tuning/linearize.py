"""Linear models of the actuator FMUs at an operating point.

An FMU is instantiated for Model Exchange through FMPy; the operating point is a steady
state (a Co-Simulation run settles the nonlinear model, Newton on der(x) = 0 with the
FMU's Jacobian polishes it). A = d(der x)/dx, B = d(der x)/du, C = dy/dx, D = dy/du come
from fmi2GetDirectionalDerivative, or from central finite differences of fmi2GetDerivatives
and fmi2GetReal as a cross-check. Outputs may be any Real variable, also a local one such
as a controller output (velLoop.i_ref): the loops are cut at those (loops.py).

SI units throughout; names are the FMU's variable names.
"""
from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from ctypes import POINTER, c_double
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TypeAlias, cast

import control
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave

from cosim.assembly import FMU_DIR
from cosim.suggest import did_you_mean

ACTUATORS = ("DriveMotor", "HingeSEA", "RollMotor")
_P_DOUBLE = POINTER(c_double)
Vector: TypeAlias = "Sequence[float] | np.ndarray"   # states or inputs, in the FMU's order


class TuningError(ValueError):
    """A wrong input to the tuning tools (unknown FMU, variable, loop; missing FMU)."""


class SaturatedError(TuningError):
    """A controller output sits on its limit at the operating point: the loop is open there."""


def fmu_path(actuator: str, fmu_dir: Path | None = None) -> Path:
    """The built FMU of an actuator class, with a hint when it is missing."""
    if actuator not in ACTUATORS:
        raise TuningError(f"unknown actuator '{actuator}'" + did_you_mean(actuator, ACTUATORS, "actuator"))
    p = Path(fmu_dir or FMU_DIR) / f"{actuator}.fmu"
    if not p.is_file():
        raise TuningError(f"{p} is missing: build the actuator FMUs first (make fmus)")
    return p


def control_name(name: str) -> str:
    """python-control forbids '.' in signal names: motor.i -> motor_i."""
    return name.replace(".", "_")


def check_parameters(md, params: dict[str, float | bool], fmu: str) -> dict[str, float | bool]:
    """Reject names that are not settable parameters of the FMU (with a did-you-mean) and
    values of the wrong kind."""
    var = {v.name: v for v in md.modelVariables}
    settable = [v.name for v in md.modelVariables if v.causality == "parameter"]
    problems = []
    for key, value in params.items():
        v = var.get(key)
        if v is None:
            problems.append(f"{fmu}: unknown parameter '{key}'" + did_you_mean(key, settable, "parameter"))
        elif v.causality != "parameter":
            hint = " (it is calculated from other parameters)" if v.causality == "calculatedParameter" else ""
            problems.append(f"{fmu}: '{key}' is not a parameter but {v.causality}{hint}")
        elif v.type == "Boolean" and value not in (True, False, 0, 1):
            problems.append(f"{fmu}: parameter '{key}' expects true or false, got {value!r}")
        elif v.type == "Real" and (isinstance(value, bool) or not np.isfinite(float(value))):
            problems.append(f"{fmu}: parameter '{key}' expects a finite number, got {value!r}")
    if problems:
        raise TuningError("; ".join(problems))
    return params


class FmuModel:
    """One FMU instantiated for Model Exchange (evaluations, Jacobians) at given parameters.

    parameters: name -> value of FMU parameters (Real or Boolean), applied before
    initialization; unknown names and non-parameters are rejected with a did-you-mean.
    """

    def __init__(self, path: str | Path, parameters: Mapping[str, float | bool] | None = None):
        self.path = Path(path)
        self.name = self.path.stem
        self.md = read_model_description(str(self.path))
        if self.md.modelExchange is None:
            raise TuningError(f"{self.path.name} does not support Model Exchange")
        self.var = {v.name: v for v in self.md.modelVariables}
        self.states = [d.variable.derivative.name for d in self.md.derivatives]
        self.derivative_names = [d.variable.name for d in self.md.derivatives]
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.parameters = check_parameters(self.md, dict(parameters or {}), self.name)
        self._tmp = Path(tempfile.mkdtemp(prefix=f"tuning-{self.name}-"))
        extract(str(self.path), unzipdir=str(self._tmp))
        self._me: FMU2Model | None = None
        self._vr_x = [self.var[n].valueReference for n in self.states]
        self._vr_dx = [self.var[n].valueReference for n in self.derivative_names]
        self._vr_u = [self.var[n].valueReference for n in self.inputs]
        self._x = np.zeros(len(self.states))
        self._dx = np.zeros(len(self.states))
        self._start()

    # -- set-up ---------------------------------------------------------------------------
    def _apply_parameters(self, inst) -> None:
        for key, value in self.parameters.items():
            v = self.var[key]
            if v.type == "Boolean":
                inst.setBoolean([v.valueReference], [bool(value)])
            else:
                inst.setReal([v.valueReference], [float(value)])

    def _start(self) -> None:
        me = FMU2Model(guid=self.md.guid, unzipDirectory=str(self._tmp),
                       modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName=self.name)
        me.instantiate()
        self._apply_parameters(me)
        me.setupExperiment(startTime=0.0)
        me.enterInitializationMode()
        me.exitInitializationMode()
        me.enterContinuousTimeMode()
        me.setTime(0.0)
        self._me = me

    @property
    def _fmu(self) -> FMU2Model:
        """The Model Exchange instance (set from _start until close)."""
        return cast(FMU2Model, self._me)

    def close(self) -> None:
        if self._me is not None:
            self._me.terminate()
            self._me.freeInstance()
            self._me = None
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> FmuModel:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- values ---------------------------------------------------------------------------
    def vr(self, name: str) -> int:
        v = self.var.get(name)
        if v is None:
            raise TuningError(f"{self.name}: unknown variable '{name}'"
                              + did_you_mean(name, self.var, "variable", list_when_none=False))
        if v.type != "Real":
            raise TuningError(f"{self.name}: '{name}' is {v.type}, not Real")
        return v.valueReference

    def start_value(self, name: str) -> float:
        """A parameter's value for this instance: the override, else its start value
        (calculated parameters read back from the FMU)."""
        if name in self.parameters:
            return float(self.parameters[name])
        v = self.var[name]
        if v.type == "Boolean":
            return float(self._fmu.getBoolean([v.valueReference])[0])
        return float(self._fmu.getReal([self.vr(name)])[0])

    def set_point(self, x: Vector, u: Vector) -> None:
        self._x[:] = x
        self._fmu.setContinuousStates(self._x.ctypes.data_as(_P_DOUBLE), len(self._x))
        if self._vr_u:
            self._fmu.setReal(self._vr_u, [float(v) for v in u])

    def derivatives(self, x: Vector, u: Vector) -> np.ndarray:
        self.set_point(x, u)
        self._fmu.getDerivatives(self._dx.ctypes.data_as(_P_DOUBLE), len(self._dx))
        return self._dx.copy()

    def values(self, names: Sequence[str], x: Vector, u: Vector) -> np.ndarray:
        vrs = [self.vr(n) for n in names]
        self.set_point(x, u)
        return np.array(self._fmu.getReal(vrs)) if vrs else np.zeros(0)

    def jacobian(self, unknowns: Sequence[int], x: Vector, u: Vector) -> np.ndarray:
        """d(unknowns)/d[x, u] from fmi2GetDirectionalDerivative, one seed per known."""
        self.set_point(x, u)
        knowns = self._vr_x + self._vr_u
        J = np.zeros((len(unknowns), len(knowns)))
        for j, k in enumerate(knowns):
            J[:, j] = self._fmu.getDirectionalDerivative(list(unknowns), [k], [1.0])
        return J

    def settle(self, u: Vector, duration: float, x0: Mapping[str, float] | None = None) -> np.ndarray:
        """States after a Co-Simulation run of `duration` with the inputs held at u."""
        cs = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self._tmp),
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name + "-settle")
        cs.instantiate()
        try:
            self._apply_parameters(cs)
            for name, value in (x0 or {}).items():
                cs.setReal([self.vr(name)], [float(value)])
            cs.setupExperiment(startTime=0.0)
            cs.enterInitializationMode()
            if self._vr_u:
                cs.setReal(self._vr_u, [float(v) for v in u])
            cs.exitInitializationMode()
            cs.doStep(0.0, float(duration))
            return np.array(cs.getReal(self._vr_x))
        finally:
            cs.terminate()
            cs.freeInstance()

    def simulate(self, x0: Vector, inputs: Callable[[float], Sequence[float]], duration: float,
                 dt: float, record: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Co-Simulation from the states x0 with inputs(t) held over each step of dt:
        (times, values of `record` at each step start)."""
        vrs = [self.vr(n) for n in record]
        cs = FMU2Slave(guid=self.md.guid, unzipDirectory=str(self._tmp),
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=self.name + "-run")
        cs.instantiate()
        try:
            self._apply_parameters(cs)
            cs.setReal(self._vr_x, [float(v) for v in x0])
            cs.setupExperiment(startTime=0.0)
            cs.enterInitializationMode()
            cs.exitInitializationMode()
            n = int(round(duration / dt))
            t = np.arange(n + 1) * dt
            out = np.empty((n + 1, len(vrs)))
            for k in range(n + 1):
                if self._vr_u:
                    cs.setReal(self._vr_u, [float(v) for v in inputs(t[k])])
                out[k] = cs.getReal(vrs)
                if k < n:
                    cs.doStep(t[k], dt)
            return t, out
        finally:
            cs.terminate()
            cs.freeInstance()

    def input_vector(self, inputs: Mapping[str, float]) -> np.ndarray:
        unknown = [k for k in inputs if k not in self.inputs]
        if unknown:
            raise TuningError(f"{self.name}: unknown input '{unknown[0]}'"
                              + did_you_mean(unknown[0], self.inputs, "input"))
        return np.array([float(inputs.get(n, float(self.var[n].start or 0.0))) for n in self.inputs])


@dataclass(frozen=True)
class LinearModel:
    """dx = A x + B u, y = C x + D u in deviations from the operating point (x0, u0, y0)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x0: np.ndarray = field(repr=False)
    u0: np.ndarray = field(repr=False)
    y0: np.ndarray = field(repr=False)

    def index(self, kind: str, name: str) -> int:
        names = getattr(self, kind)
        if name not in names:
            raise TuningError(f"{self.name}: unknown {kind[:-1]} '{name}'" + did_you_mean(name, names, kind[:-1]))
        return names.index(name)

    def ss(self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None,
           prune: bool = True) -> control.StateSpace:
        """The model (or the named inputs -> outputs of it) as a named control.StateSpace;
        prune drops states that nothing drives or that drive nothing (exactly)."""
        iu = [self.index("inputs", n) for n in (inputs or self.inputs)]
        iy = [self.index("outputs", n) for n in (outputs or self.outputs)]
        A, B, C, D = self.A, self.B[:, iu], self.C[iy], self.D[np.ix_(iy, iu)]
        keep = _live_states(A, B, C) if prune else np.arange(len(self.states))
        return control.ss(A[np.ix_(keep, keep)], B[keep], C[:, keep], D,
                          states=[self.states[k] for k in keep],
                          inputs=[control_name(self.inputs[k]) for k in iu],
                          outputs=[control_name(self.outputs[k]) for k in iy], name=self.name)

    def output_value(self, name: str) -> float:
        return float(self.y0[self.index("outputs", name)])

    def state_value(self, name: str) -> float:
        return float(self.x0[self.index("states", name)])


def _live_states(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Indices of states to keep: repeatedly drop a state that no other state and no input
    drives (its deviation stays 0), or that drives no other state and no output (nothing
    sees it). Both are exact, structural zeros; e.g. the integrator of a P loop (K_i = 0)
    or the integrator of a loop that was opened."""
    keep = list(range(A.shape[0]))
    changed = True
    while changed:
        changed = False
        for k in list(keep):
            others = [j for j in keep if j != k]
            undriven = not np.any(A[k, others]) and not np.any(B[k])
            unseen = not np.any(A[others, k]) and not np.any(C[:, k])
            if undriven or unseen:
                keep.remove(k)
                changed = True
    return np.array(keep, dtype=int)


def steady_state(model: FmuModel, u: np.ndarray, *, free: Sequence[str] = (), settle_s: float = 3.0,
                 x0: Mapping[str, float] | None = None, tol: float = 1e-10) -> np.ndarray:
    """States where der(x) = 0 for the inputs u, except the `free` states (angles that
    integrate a constant speed), whose derivative may stay non-zero.

    A Co-Simulation run from rest settles through saturations, then Newton with the FMU's
    Jacobian polishes (least squares: a state that nothing drives, such as the integrator
    of a P loop, keeps its value)."""
    x = model.settle(u, settle_s, x0)
    rows = [i for i, n in enumerate(model.states) if n not in free]
    dx_vr = [model._vr_dx[i] for i in rows]
    scale = 1.0
    for _ in range(30):
        f = model.derivatives(x, u)[rows]
        scale = max(scale, float(np.max(np.abs(f), initial=0.0)))
        if np.max(np.abs(f), initial=0.0) <= tol * scale:
            return x
        J = model.jacobian(dx_vr, x, u)[:, rows]
        # A state whose derivative is identically zero keeps its value (P loop: K_i = 0).
        live = [k for k in range(len(rows)) if np.any(J[k])]
        step = np.linalg.lstsq(J[np.ix_(live, live)], -f[live], rcond=None)[0]
        x[[rows[k] for k in live]] += step
    f = model.derivatives(x, u)[rows]
    raise TuningError(f"{model.name}: no steady state for inputs "
                      + ", ".join(f"{n} = {v:g}" for n, v in zip(model.inputs, u))
                      + f" (largest |der(x)| = {np.max(np.abs(f)):.3g} after Newton)")


def linearize(model: FmuModel, x: np.ndarray, u: np.ndarray, outputs: Sequence[str], *,
              method: str = "directional", rel_step: float = 1e-6) -> LinearModel:
    """A, B, C, D at (x, u): `directional` (the FMU's own derivatives, exact structural
    zeros) or `fd` (central finite differences, steps rel_step * max(|value|, 1); a
    cross-check only: its rounding noise hides the zeros LinearModel.ss prunes by)."""
    for n in outputs:
        model.vr(n)
    nx = len(model.states)
    if method == "directional":
        J = model.jacobian(model._vr_dx + [model.vr(n) for n in outputs], x, u)
    elif method == "fd":
        J = _finite_differences(model, x, u, outputs, rel_step)
    else:
        raise TuningError(f"unknown linearization method '{method}'"
                          + did_you_mean(method, ("directional", "fd"), "method"))
    y0 = model.values(outputs, x, u)
    return LinearModel(model.name, J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:],
                       tuple(model.states), tuple(model.inputs), tuple(outputs),
                       np.array(x, float), np.array(u, float), y0)


def _finite_differences(model: FmuModel, x: np.ndarray, u: np.ndarray, outputs: Sequence[str],
                        rel_step: float) -> np.ndarray:
    z0 = np.concatenate([x, u])
    nx = len(x)
    J = np.zeros((nx + len(outputs), len(z0)))
    for j in range(len(z0)):
        # Step relative to the value, with a floor of the variable's own scale (currents of
        # 1 A and speeds of 100 rad/s get comparable relative resolution).
        h = rel_step * max(abs(z0[j]), 1.0)
        cols = []
        for sign in (+1.0, -1.0):
            z = z0.copy()
            z[j] += sign * h
            cols.append(np.concatenate([model.derivatives(z[:nx], z[nx:]), model.values(outputs, z[:nx], z[nx:])]))
        J[:, j] = (cols[0] - cols[1]) / (2 * h)
    return J


@dataclass(frozen=True)
class HingeLoad:
    """The hinge the SEA drives, as the robot model carries it: J q'' = tau_hinge - b dq +
    tau_ext (tau_ext: the clamping moment of the pipe wall on the fold). Defaults as in
    modelica/COCrIP/Examples/SEAPositionStep.mo (half module, 0.075 kg over 0.07 m; the
    robot's hinge bearing damping, cosim/robot/params.py hinge_damping)."""

    J: float = 1.2e-4
    b: float = 1.0e-3
    states: tuple[str, str] = ("hinge.q", "hinge.dq")
    external: str = "hinge.tau_ext"


def hinge_steady_state(model: FmuModel, u_fmu: Mapping[str, float], q_ref: float, tau_ext: float,
                       load: HingeLoad = HingeLoad()) -> tuple[np.ndarray, np.ndarray]:
    """HingeSEA in position mode on its hinge load with the wall moment tau_ext: the FMU's
    states and inputs (q, dq = the load's) where FMU and load are at rest."""
    iq, idq = model.inputs.index("q"), model.inputs.index("dq")
    u = model.input_vector({**u_fmu, "q_ref": q_ref, "q": q_ref, "dq": 0.0})
    x = model.settle(u, 3.0)
    nx = len(x)
    z = np.concatenate([x, [q_ref, 0.0]])      # [FMU states, q, dq]
    vr_tau = model.vr("tau_hinge")
    for _ in range(40):
        u[iq], u[idq] = z[nx], z[nx + 1]
        tau = model.values(["tau_hinge"], z[:nx], u)[0]
        f = np.concatenate([model.derivatives(z[:nx], u), [z[nx + 1], (tau - load.b * z[nx + 1] + tau_ext) / load.J]])
        if np.max(np.abs(f)) < 1e-9:
            return z[:nx], u
        J = model.jacobian(model._vr_dx + [vr_tau], z[:nx], u)
        A, B, Ct, Dt = J[:nx, :nx], J[:nx, nx:], J[nx:, :nx], J[nx:, nx:]
        Jz = np.zeros((nx + 2, nx + 2))
        Jz[:nx, :nx], Jz[:nx, nx], Jz[:nx, nx + 1] = A, B[:, iq], B[:, idq]
        Jz[nx, nx + 1] = 1.0
        Jz[nx + 1, :nx] = Ct[0] / load.J
        Jz[nx + 1, nx] = Dt[0, iq] / load.J
        Jz[nx + 1, nx + 1] = (Dt[0, idq] - load.b) / load.J
        live = [k for k in range(nx + 2) if np.any(Jz[k])]
        z[live] += np.linalg.lstsq(Jz[np.ix_(live, live)], -f[live], rcond=None)[0]
    raise TuningError(f"{model.name}: no steady state on the hinge load (q_ref = {q_ref:g} rad, "
                      f"tau_ext = {tau_ext:g} N m)")


def close_hinge(fm: LinearModel, lin_outputs: Sequence[str], tau_ext: float,
                load: HingeLoad = HingeLoad()) -> LinearModel:
    """FMU linearization (outputs lin_outputs and tau_hinge, at a hinge_steady_state) plus
    the load: the load's states q, dq drive the FMU inputs q, dq. Inputs of the result: the
    FMU's others and the wall moment; outputs: lin_outputs and the load states."""
    iq, idq = fm.inputs.index("q"), fm.inputs.index("dq")
    it = fm.outputs.index("tau_hinge")
    keep_u = [k for k in range(len(fm.inputs)) if k not in (iq, idq)]
    keep_y = [fm.outputs.index(n) for n in lin_outputs]
    nx = len(fm.states)
    # Load rows: q' = dq; dq' = (tau_hinge(x, u, q, dq) - b dq + tau_ext) / J.
    A = np.zeros((nx + 2, nx + 2))
    A[:nx, :nx] = fm.A
    A[:nx, nx], A[:nx, nx + 1] = fm.B[:, iq], fm.B[:, idq]
    A[nx, nx + 1] = 1.0
    A[nx + 1, :nx] = fm.C[it] / load.J
    A[nx + 1, nx] = fm.D[it, iq] / load.J
    A[nx + 1, nx + 1] = (fm.D[it, idq] - load.b) / load.J
    B = np.zeros((nx + 2, len(keep_u) + 1))
    B[:nx, :-1] = fm.B[:, keep_u]
    B[nx + 1, :-1] = fm.D[it, keep_u] / load.J
    B[nx + 1, -1] = 1.0 / load.J
    C = np.zeros((len(keep_y) + 2, nx + 2))
    C[:len(keep_y), :nx] = fm.C[keep_y]
    C[:len(keep_y), nx] = fm.D[keep_y, iq]
    C[:len(keep_y), nx + 1] = fm.D[keep_y, idq]
    C[len(keep_y), nx] = C[len(keep_y) + 1, nx + 1] = 1.0
    D = np.zeros((len(keep_y) + 2, len(keep_u) + 1))
    D[:len(keep_y), :-1] = fm.D[np.ix_(keep_y, keep_u)]
    q0 = fm.u0[[iq, idq]]
    return LinearModel(fm.name, A, B, C, D, fm.states + load.states,
                       tuple(fm.inputs[k] for k in keep_u) + (load.external,),
                       tuple(lin_outputs) + load.states,
                       np.concatenate([fm.x0, q0]), np.concatenate([fm.u0[keep_u], [tau_ext]]),
                       np.concatenate([fm.y0[keep_y], q0]))


def open_loop(sys: LinearModel, signal: str, inject: str) -> LinearModel:
    """Cut the model at the controller output `signal` (an output row of sys).

    `inject` is a state or input that reaches the rest of the model only through
    `signal` (the controller's integrator, or a feedforward input added to it): its column
    divided by d signal / d inject is how `signal` enters the dynamics and the outputs.
    The result has a new input f"{signal}:in" that replaces `signal` everywhere, and the
    output `signal` keeps returning what the controller computes from states and inputs:
    the loop transfer at the cut is L = -(signal <- signal:in)."""
    i = sys.index("outputs", signal)
    k_x, k_u = sys.C[i].copy(), sys.D[i].copy()
    if inject in sys.states:
        c = sys.states.index(inject)
        gain = k_x[c]
        col_A, col_C = sys.A[:, c], sys.C[:, c]
    elif inject in sys.inputs:
        c = sys.inputs.index(inject)
        gain = k_u[c]
        col_A, col_C = sys.B[:, c], sys.D[:, c]
    else:
        raise TuningError(f"{sys.name}: '{inject}' is neither a state nor an input"
                          + did_you_mean(inject, sys.states + sys.inputs, "state or input"))
    if gain == 0.0:
        raise SaturatedError(f"{sys.name}: '{inject}' does not reach '{signal}' (d {signal} / d {inject} = 0 "
                             "at this operating point: saturated, or the wrong pair)")
    b = col_A / gain
    d = col_C / gain
    d[i] = 0.0                     # the controller computes `signal` from measurements only
    A = sys.A - np.outer(b, k_x)
    B = sys.B - np.outer(b, k_u)
    C = sys.C - np.outer(d, k_x)
    D = sys.D - np.outer(d, k_u)
    C[i], D[i] = k_x, k_u          # the return: the controller law itself
    # Exactly zero by construction (rounding of b*gain would leave 1e-17).
    if inject in sys.states:
        A[:, c] = 0.0
        C[np.arange(len(C)) != i, c] = 0.0
    else:
        B[:, c] = 0.0
        D[np.arange(len(D)) != i, c] = 0.0
    return replace(sys, A=A, B=np.column_stack([B, b]), C=C, D=np.column_stack([D, d]),
                   inputs=sys.inputs + (f"{signal}:in",),
                   u0=np.append(sys.u0, sys.y0[i]))
