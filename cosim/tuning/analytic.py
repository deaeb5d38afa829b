"""The drives' loops built by hand from the Modelica equations (modelica/COCrIP) and the
FMU's parameter values: linearized gearmotor, PI current loop, PI velocity loop, SEA torque
loop, position loops, hinge load, as python-control blocks joined by signal name.

This is the independent half of the loop cross-check: loops.py cuts the FMU's own
Jacobian, this module never looks at it; both use the same parameters and the same
operating point (motor speed and transmitted torque set the friction and gear-loss
slopes). Derived gains follow the formulas in the .mo files (K_p_vel = J_out w_vel /
(k_t ratio), ...), recomputed here from the base parameters.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import control
import numpy as np

from .linearize import HingeLoad, TuningError


@dataclass(frozen=True)
class Gearmotor:
    """Linearized DC motor + massless lossy gearbox at motor speed w (rad/s) with the
    driven-side torque tau_b = gear.flange_b.tau (N m) (Components.DCMotor, Gearbox)."""

    R: float
    L: float
    k_t: float
    k_e: float
    J_m: float          # rotor + J_load / ratio^2
    ratio: float
    damping: float      # d(friction + gear loss)/dw at the motor, N m s/rad
    torque_gain: float  # d(torque on the rotor)/d tau_b

    @classmethod
    def at(cls, p: Mapping[str, float], w: float, tau_b: float) -> Gearmotor:
        N, eta = p["ratio"], p["eta"]
        sech2 = lambda z: 1.0 / math.cosh(z) ** 2   # noqa: E731
        # Coulomb friction tau_c tanh(w/w_c) and gear loss (1/eta - 1)|tau_b|/N tanh(w/w_eps):
        # their slopes act as viscous damping and as a change of the torque ratio.
        damping = (p["b_rotor"] + p["tau_coulomb"] / p["w_coulomb"] * sech2(w / p["w_coulomb"])
                   + (1 / eta - 1) * abs(tau_b) / N * sech2(w / p["w_eps_gear"]) / p["w_eps_gear"])
        torque_gain = 1 / N - (1 / eta - 1) * np.sign(tau_b) / N * math.tanh(w / p["w_eps_gear"])
        return cls(p["R_a"], p["L_a"], p["k_t"], p["k_e"], p["J_rotor"] + p["J_load"] / N**2, N, damping, torque_gain)

    def free(self, with_angle: bool = False) -> control.StateSpace:
        """Load torque held (DriveMotor, RollMotor): input v; outputs i, w_out [, phi]."""
        A = [[-self.R / self.L, -self.k_e / self.L], [self.k_t / self.J_m, -self.damping / self.J_m]]
        B = [[1 / self.L], [0.0]]
        C = [[1.0, 0.0], [0.0, 1 / self.ratio]]
        outputs = ["i", "w_out"]
        states = ["i", "w_m"]
        if with_angle:
            A = [row + [0.0] for row in A] + [[0.0, 1 / self.ratio, 0.0]]
            B = B + [[0.0]]
            C = [row + [0.0] for row in C] + [[0.0, 0.0, 1.0]]
            outputs.append("phi")
            states.append("phi")
        return control.ss(A, B, C, np.zeros((len(C), 1)), inputs=["v"], outputs=outputs, states=states,
                          name="gearmotor")

    def spring(self, c: float, d: float) -> control.StateSpace:
        """Series spring to the hinge (HingeSEA): inputs v, q, dq; outputs i, tau_s, w_rel.
        tau_s = c (phi_a - q) + d (w/N - dq) acts back on the gear as tau_b = -tau_s."""
        N, g = self.ratio, self.torque_gain
        A = [[-self.R / self.L, -self.k_e / self.L, 0.0],
             [self.k_t / self.J_m, (-self.damping - g * d / N) / self.J_m, -g * c / self.J_m],
             [0.0, 1 / N, 0.0]]
        B = [[1 / self.L, 0.0, 0.0], [0.0, g * c / self.J_m, g * d / self.J_m], [0.0, 0.0, 0.0]]
        C = [[1.0, 0.0, 0.0], [0.0, d / N, c], [0.0, 1 / N, 0.0]]
        D = [[0.0, 0.0, 0.0], [0.0, -c, -d], [0.0, 0.0, -1.0]]
        return control.ss(A, B, C, D, inputs=["v", "q", "dq"], outputs=["i", "tau_s", "w_rel"],
                          states=["i", "w_m", "phi_a"], name="gearmotor")


def _pi(name: str, kp: float, ki: float, error: str, out: str) -> control.StateSpace:
    return control.ss([[0.0]], [[ki]], [[1.0]], [[kp]], inputs=[error], outputs=[out], states=[f"{name}_x"], name=name)


def _error(name: str, ref: str, meas: str, out: str) -> control.StateSpace:
    return control.summing_junction(inputs=[ref, "-" + meas], output=out, name=name)


def _current_loop(p: Mapping[str, float], v: str) -> list[control.StateSpace]:
    w_c = p["w_cur"]        # Drives.CurrentLoop: K_p = L w_c, K_i = R w_c (zero cancels the R-L pole)
    return [_error("err_i", "i_ref", "i", "e_i"), _pi("curLoop", p["L_a"] * w_c, p["R_a"] * w_c, "e_i", v)]


def _velocity_loop(p: Mapping[str, float], ref: str, i_ref: str) -> list[control.StateSpace]:
    J_out = p["J_rotor"] * p["ratio"] ** 2 + p["J_load"]
    kp = J_out * p["w_vel"] / (p["k_t"] * p["ratio"])
    return [_error("err_w", ref, "w_out", "e_w"), _pi("velLoop", kp, kp * p["w_vel"] / 4, "e_w", i_ref)]


def _torque_loop(p: Mapping[str, float], ref: str, i_ref: str) -> control.StateSpace:
    """Drives.TorqueLoop: i_ref = (tau_ref + K_p e + x - B w_rel) / k_tau, x' = K_i e."""
    k_tau = p["k_t"] * p["ratio"]
    kp, ki, B = p["K_p_tau"], p["K_i_tau"], p["B_tau"]
    return control.ss([[0.0]], [[ki, -ki, 0.0]], [[1 / k_tau]], [[(1 + kp) / k_tau, -kp / k_tau, -B / k_tau]],
                      inputs=[ref, "tau_s", "w_rel"], outputs=[i_ref], states=["torqueLoop_x"], name="torqueLoop")


def _position_torque_loop(p: Mapping[str, float], out: str) -> control.StateSpace:
    """Drives.PositionTorqueLoop: tau = K_p e + x - K_d dq, x' = K_i e, e = q_ref - q."""
    kp, ki, kd = p["K_p_pos"], p["K_i_pos"], p["K_d_pos"]
    return control.ss([[0.0]], [[ki, -ki, 0.0]], [[1.0]], [[kp, -kp, -kd]],
                      inputs=["q_ref", "q", "dq"], outputs=[out], states=["posLoop_x"], name="posLoop")


def _hinge(load: HingeLoad) -> control.StateSpace:
    """J q'' = tau_s - b dq + tau_ext (the end stop is inactive inside the hinge limit)."""
    return control.ss([[0.0, 1.0], [0.0, -load.b / load.J]], [[0.0, 0.0], [1 / load.J, 1 / load.J]],
                      np.eye(2), np.zeros((2, 2)), inputs=["tau_s", "tau_ext"], outputs=["q", "dq"],
                      states=["q", "dq"], name="hinge")


def _join(blocks: list, inputs: list[str], outputs: list[str]) -> control.StateSpace:
    # Inputs left unconnected (the held hinge's q, dq; references outside inputs) are 0.
    return control.interconnect(blocks, inplist=inputs, outlist=outputs, check_unused=False)


@dataclass(frozen=True)
class AnalyticLoop:
    L: control.StateSpace     # loop transfer at the same cut as loops.py
    T: control.StateSpace     # reference -> controlled output


def analytic_loop(actuator: str, loop: str, p: Mapping[str, float], w_motor: float, tau_b: float,
                  load: HingeLoad | None = None) -> AnalyticLoop:
    """L and T of one loop; p: the FMU's parameter values (base parameters suffice),
    w_motor, tau_b: the operating point (motor speed, gear.flange_b.tau)."""
    gm = Gearmotor.at(p, w_motor, tau_b)
    key = (actuator, loop)
    if actuator in ("DriveMotor", "RollMotor"):
        mech = gm.free(with_angle=loop == "position")
        if loop == "current":
            cut = _current_loop(p, "v_ret")
            closed = _current_loop(p, "v")
            return AnalyticLoop(-_join([mech] + cut, ["v"], ["v_ret"]), _join([mech] + closed, ["i_ref"], ["i"]))
        if loop == "velocity":
            cur = _current_loop(p, "v")
            return AnalyticLoop(-_join([mech] + cur + _velocity_loop(p, "w_ref", "i_ref_ret"),
                                       ["i_ref"], ["i_ref_ret"]),
                                _join([mech] + cur + _velocity_loop(p, "w_ref", "i_ref"), ["w_ref"], ["w_out"]))
        if key == ("RollMotor", "position"):
            inner = [mech] + _current_loop(p, "v") + _velocity_loop(p, "w_cmd", "i_ref")
            pos = lambda out: control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),   # noqa: E731
                                         [[p["K_p_pos"], -p["K_p_pos"]]], inputs=["phi_ref", "phi"],
                                         outputs=[out], name="posLoop")
            return AnalyticLoop(-_join(inner + [pos("w_cmd_ret")], ["w_cmd"], ["w_cmd_ret"]),
                                _join(inner + [pos("w_cmd")], ["phi_ref"], ["phi"]))
    elif actuator == "HingeSEA":
        mech = gm.spring(p["c_spring"], p["d_spring"])
        if loop == "current":
            return AnalyticLoop(-_join([mech] + _current_loop(p, "v_ret"), ["v"], ["v_ret"]),
                                _join([mech] + _current_loop(p, "v"), ["i_ref"], ["i"]))
        if loop == "torque":
            inner = [mech] + _current_loop(p, "v")
            return AnalyticLoop(-_join(inner + [_torque_loop(p, "tau_ref", "i_ref_ret")], ["i_ref"], ["i_ref_ret"]),
                                _join(inner + [_torque_loop(p, "tau_ref", "i_ref")], ["tau_ref"], ["tau_s"]))
        if loop == "position":
            inner = [mech, _hinge(load or HingeLoad())] + _current_loop(p, "v") + [_torque_loop(p, "tau_cmd", "i_ref")]
            return AnalyticLoop(-_join(inner + [_position_torque_loop(p, "tau_cmd_ret")], ["tau_cmd"], ["tau_cmd_ret"]),
                                _join(inner + [_position_torque_loop(p, "tau_cmd")], ["q_ref"], ["q"]))
    raise TuningError(f"no analytic model for the {actuator} {loop} loop")
