"""The drives' control loops, cut out of the actuator FMUs' linearizations.

Each loop is named '<actuator>.<loop>' (DriveMotor.velocity, HingeSEA.position, ...).
The FMU is linearized at the loop's operating point with the controller outputs as extra
outputs; outer loops are opened at their controller output so that an inner loop's
reference becomes an input (the current loops are analysed with the velocity or torque
loop open, as a cascade is tuned); the loop itself is cut at its controller output,
which gives L(s) there, and the closed loop T(s) from the reference to the controlled
output is read off the model before the cut.

Operating points: the drive at crawl speed with the climb's drive torque; the SEA
holding the bend's largest hinge torque at its fold angle (position loop: on the hinge
load, cosim's gains); the roll moving at half its speed limit (current and velocity loop)
or holding (position loop). Parameters: the FMU's defaults, for HingeSEA the values
cosim/assembly.py sets, then the caller's overrides.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np
from fmpy import read_model_description

from cosim.assembly import HINGE_SEA_COSIM  # what the co-simulation sets on every HingeSEA
from cosim.suggest import did_you_mean

from .analytic import AnalyticLoop, analytic_loop
from .design_point import DesignPoint
from .linearize import (
    FmuModel,
    HingeLoad,
    LinearModel,
    SaturatedError,
    TuningError,
    check_parameters,
    close_hinge,
    fmu_path,
    hinge_steady_state,
    linearize,
    open_loop,
    steady_state,
)
from .margins import ClosedLoop, Margins, closed_loop, frequency_response, margins

# HINGE_SEA_COSIM: the robot carries the hinge end stop; the gains are the FMU's defaults.


@dataclass(frozen=True)
class Cut:
    signal: str      # controller output where the loop is cut
    inject: str      # state or input that reaches the model only through `signal`


@dataclass(frozen=True)
class LoopSpec:
    actuator: str
    loop: str
    summary: str
    reference: str                     # input of the (outer-loop-opened) model
    output: str                        # controlled variable
    cut: Cut
    inputs: Callable[[FmuModel, DesignPoint], dict[str, float]]
    operating_point: str               # words, for the report
    parameters: Mapping[str, float | bool] = field(default_factory=dict)
    opened: tuple[Cut, ...] = ()
    hinge_load: bool = False
    free: tuple[str, ...] = ()         # states allowed to drift at the operating point (angles)

    @property
    def key(self) -> str:
        return f"{self.actuator}.{self.loop}"


def _drive_crawl(m: FmuModel, dp: DesignPoint) -> dict[str, float]:
    return {"w_ref": dp.crawl_speed / m.start_value("r_sprocket"), "tau_load": dp.drive_torque}


def _sea_hold(m: FmuModel, dp: DesignPoint) -> dict[str, float]:
    k = dp.worst_hinge
    return {"tau_ref": dp.hinge_torques[k], "q": abs(dp.hinge_angles[k]), "dq": 0.0}


def _roll_moving(m: FmuModel, dp: DesignPoint) -> dict[str, float]:
    # Not at w_max itself: there the speed limiter's corner halves its slope. Above about
    # 0.3 rad/s (30 rad/s at the motor) friction has saturated and the model no longer
    # depends on the speed.
    return {"w_ref": 0.5 * m.start_value("w_max"), "tau_load": 0.0}


def _roll_hold(m: FmuModel, dp: DesignPoint) -> dict[str, float]:
    return {"phi_ref": 0.0, "w_ref": 0.0, "tau_load": 0.0}


_SEA_TORQUE_MODE = {**HINGE_SEA_COSIM, "positionControl": False}
_DRIVE_OP = "crawl speed (w_ref = v/r_sprocket), load = the climb's drive torque"
_SEA_OP = "hinge held at the fold angle of the most loaded bend hinge, holding its torque"
_ROLL_MOVING = "velocity mode at half the speed limit w_max, no load"

LOOPS: tuple[LoopSpec, ...] = (
    LoopSpec("DriveMotor", "current", "PI current loop, velocity loop open", "velLoop.i_ref:in", "i",
             Cut("curLoop.v", "curLoop.x"), _drive_crawl, _DRIVE_OP, opened=(Cut("velLoop.i_ref", "velLoop.x"),)),
    LoopSpec("DriveMotor", "velocity", "PI velocity loop (cyclic synchronous velocity)", "w_ref", "w_out",
             Cut("velLoop.i_ref", "velLoop.x"), _drive_crawl, _DRIVE_OP),
    LoopSpec("HingeSEA", "current", "PI current loop, torque loop open", "torqueLoop.i_ref:in", "i",
             Cut("curLoop.v", "curLoop.x"), _sea_hold, _SEA_OP, _SEA_TORQUE_MODE,
             opened=(Cut("torqueLoop.i_ref", "torqueLoop.x"),)),
    LoopSpec("HingeSEA", "torque", "spring-torque loop (torque mode, hinge held)", "tau_ref", "tau_spring",
             Cut("torqueLoop.i_ref", "torqueLoop.x"), _sea_hold, _SEA_OP, _SEA_TORQUE_MODE),
    LoopSpec("HingeSEA", "position", "position loop on the hinge load (cosim's mode and gains)", "q_ref", "hinge.q",
             Cut("posLoop.tau", "posLoop.x"), lambda m, dp: {"tau_ref": 0.0},
             "hinge load at the fold angle of the most loaded bend hinge, wall moment = its torque",
             {**HINGE_SEA_COSIM, "positionControl": True}, hinge_load=True),
    LoopSpec("RollMotor", "current", "PI current loop, velocity loop open", "velLoop.i_ref:in", "i",
             Cut("curLoop.v", "curLoop.x"), _roll_moving, _ROLL_MOVING, {"positionControl": False},
             opened=(Cut("velLoop.i_ref", "velLoop.x"),), free=("angle.phi",)),
    LoopSpec("RollMotor", "velocity", "PI velocity loop (velocity mode)", "w_ref", "w",
             Cut("velLoop.i_ref", "velLoop.x"), _roll_moving, _ROLL_MOVING, {"positionControl": False},
             free=("angle.phi",)),
    LoopSpec("RollMotor", "position", "P position loop with speed feedforward (position mode)", "phi_ref", "phi",
             Cut("posLoop.w_cmd", "w_ref"), _roll_hold, "holding at phi_ref = 0, no load", {"positionControl": True}),
)


def loop_names() -> list[str]:
    return [s.key for s in LOOPS]


def find_loop(name: str) -> LoopSpec:
    for s in LOOPS:
        if s.key == name:
            return s
    raise TuningError(f"unknown loop '{name}'" + did_you_mean(name, loop_names(), "loop"))


@dataclass(frozen=True)
class FmuLoop:
    spec: LoopSpec
    fmu: Path
    applied: dict[str, float | bool]    # parameters set on the instance (mode, cosim values, overrides)
    parameters: dict[str, float]        # every parameter's value (calculated ones included)
    model: LinearModel                  # the FMU (+ load) linearization, outer loops opened
    L: control.StateSpace
    T: control.StateSpace
    operating_point: dict[str, float]   # states, inputs and outputs at the operating point

    @property
    def w_motor(self) -> float:
        return self.operating_point["motor.w"]

    @property
    def tau_b(self) -> float:
        """Torque on the gearbox's driven flange (sets the gear-loss slope)."""
        if self.spec.actuator == "HingeSEA":
            return -self.operating_point["tau_spring"]
        return -self.operating_point["tau_load"]


HINGE_LOAD = HingeLoad()      # the default hinge (frozen: safe to share)


def fmu_loop(spec: LoopSpec, dp: DesignPoint, overrides: Mapping[str, float | bool] | None = None, *,
             fmu_dir: Path | None = None, load: HingeLoad = HINGE_LOAD) -> FmuLoop:
    """The loop's L and T from the FMU's linearization (directional derivatives)."""
    params = {**spec.parameters, **(overrides or {})}
    path = fmu_path(spec.actuator, fmu_dir)
    with FmuModel(path, params) as m:
        signals = [spec.cut.signal] + [c.signal for c in spec.opened]
        outs = list(dict.fromkeys(([] if spec.hinge_load else [spec.output]) + signals + m.outputs))
        if spec.hinge_load:
            k = dp.worst_hinge
            x, u = hinge_steady_state(m, spec.inputs(m, dp), abs(dp.hinge_angles[k]), -dp.hinge_torques[k], load)
            fm = linearize(m, x, u, list(dict.fromkeys([*outs, "tau_hinge"])))
            lin = close_hinge(fm, outs, -dp.hinge_torques[k], load)
        else:
            u = m.input_vector(spec.inputs(m, dp))
            x = steady_state(m, u, free=spec.free)
            lin = linearize(m, x, u, outs)
        values = {v.name: m.start_value(v.name) for v in m.md.modelVariables
                  if v.causality in ("parameter", "calculatedParameter") and v.type in ("Real", "Boolean")}
        # Every Real variable at the operating point (controller internals included), and the load's.
        real = [v.name for v in m.md.modelVariables if v.type == "Real" and v.variability == "continuous"]
        op = dict(zip(real, map(float, m.values(real, x, u))))
    op.update(zip(lin.states, map(float, lin.x0)))
    op.update(zip(lin.inputs, map(float, lin.u0)))
    try:
        for c in spec.opened:
            lin = open_loop(lin, c.signal, c.inject)
        T = lin.ss([spec.reference], [spec.output])
        cut = open_loop(lin, spec.cut.signal, spec.cut.inject)
    except SaturatedError as exc:
        at = ", ".join(f"{n} = {op[n]:.4g}" for n in m.inputs)
        raise SaturatedError(f"{spec.key}: a controller output is on its limit at the operating point ({at}): "
                             f"the loop is open there and has no linear model; the actuator cannot hold this "
                             f"point within its torque or voltage limit ({exc})") from None
    L = -cut.ss([spec.cut.signal + ":in"], [spec.cut.signal])
    return FmuLoop(spec, path, params, values, lin, L, T, op)


def analytic(fl: FmuLoop, load: HingeLoad = HINGE_LOAD) -> AnalyticLoop:
    """The same loop built by hand (analytic.py) at the FMU loop's parameters and operating point."""
    return analytic_loop(fl.spec.actuator, fl.spec.loop, fl.parameters, fl.w_motor, fl.tau_b, load)


def max_relative_gap(a: control.StateSpace, b: control.StateSpace, w: np.ndarray) -> float:
    """max over w of |a(jw) - b(jw)| / |b(jw)|: how far two transfer functions differ."""
    ha, hb = frequency_response(a, w), frequency_response(b, w)
    return float(np.max(np.abs(ha - hb) / np.abs(hb)))


@dataclass(frozen=True)
class LoopResult:
    fmu: FmuLoop
    margins: Margins
    closed: ClosedLoop
    can_delay: float
    analytic_gap: float     # max relative difference of L, FMU vs analytic, 0.1 rad/s .. 100 kHz

    @property
    def key(self) -> str:
        return self.fmu.spec.key

    @property
    def phase_margin_can_deg(self) -> float:
        return self.margins.phase_margin_with_delay_deg(self.can_delay)


def analyse(spec: LoopSpec, dp: DesignPoint, overrides: Mapping[str, float | bool] | None = None, *,
            fmu_dir: Path | None = None) -> LoopResult:
    fl = fmu_loop(spec, dp, overrides, fmu_dir=fmu_dir)
    an = analytic(fl)
    w = np.logspace(-1, np.log10(2 * np.pi * 1e5), 300)
    return LoopResult(fl, margins(fl.L), closed_loop(fl.T), dp.can_delay, max_relative_gap(fl.L, an.L, w))


def analyse_all(dp: DesignPoint, names: Sequence[str] | None = None,
                overrides: Mapping[str, Mapping[str, float | bool]] | None = None, *,
                fmu_dir: Path | None = None) -> list[LoopResult]:
    """Every loop (or the named ones); overrides: actuator -> parameter -> value."""
    specs = [find_loop(n) for n in names] if names else list(LOOPS)
    overrides = overrides or {}
    for act, params in overrides.items():     # fail before any loop runs
        check_parameters(read_model_description(str(fmu_path(act, fmu_dir))), dict(params), act)
    return [analyse(s, dp, overrides.get(s.actuator), fmu_dir=fmu_dir) for s in specs]
