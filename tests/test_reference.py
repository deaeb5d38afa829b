"""Self-tests of the reference integrator (tests/reference.py) and of the Modelica package's
physics, each against a closed-form result."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from reference import load_model, rk4_max_stable_step, simulate_reference
from scipy.linalg import expm

MO = Path(__file__).resolve().parents[1] / "modelica"
EX = "COCrIP.Examples."

# Defaults of COCrIP.Components.DCMotor / Drives.PartialCurrentControlledGearmotor.
R, L, KT, KE, J, B, TAU_C = 2.0, 1.0e-3, 0.010, 0.010, 5.0e-7, 8.0e-7, 1.2e-3
V = 12.0


def test_dc_motor_linear_step_matches_matrix_exponential():
    """Without Coulomb friction the free motor on a voltage step is linear: x(t) from expm."""
    t_end, dt = 0.05, 1e-3
    r = simulate_reference(MO, EX + "DCMotorNoLoad", t_end, parameters={"motor.tau_c": 0.0},
                           outputs=["i", "w"], dt_out=dt)
    A = np.array([[-R / L, -KE / L], [KT / J, -B / J]])
    b = np.array([V / L, 0.0])
    Ainv_b = np.linalg.solve(A, b)
    exact = np.array([(expm(A * t) - np.eye(2)) @ Ainv_b for t in r["time"]])
    np.testing.assert_allclose(r["i"], exact[:, 0], rtol=0, atol=1e-7 * 6.0)
    np.testing.assert_allclose(r["w"], exact[:, 1], rtol=0, atol=1e-7 * 1200.0)


def test_dc_motor_no_load_speed_with_coulomb_friction():
    r = simulate_reference(MO, EX + "DCMotorNoLoad", 0.3, outputs=["w", "i"], dt_out=1e-2)
    w_ss = (KT * V - R * TAU_C) / (KT * KE + R * B)  # tanh(w/w_c) = 1 at 1157 rad/s
    assert r["w"][-1] == pytest.approx(w_ss, rel=1e-8)
    assert r["i"][-1] == pytest.approx((B * w_ss + TAU_C) / KT, rel=1e-7)


def test_gearmotor_stall_torque():
    r = simulate_reference(MO, EX + "DCMotorStall", 1.5, outputs=["tau_lock", "i"], dt_out=1e-2)
    assert r["tau_lock"][-1] == pytest.approx(35 * KT * V / R, rel=1e-6)
    assert r["i"][-1] == pytest.approx(V / R, rel=1e-6)


def test_current_loop_step_is_first_order_at_the_design_bandwidth():
    w_cur = 2 * math.pi * 1000
    r = simulate_reference(MO, EX + "CurrentLoopStep", 2e-3, outputs=["i"], dt_out=2e-5)
    np.testing.assert_allclose(r["i"], 1.0 - np.exp(-w_cur * r["time"]), rtol=0, atol=1e-6)


def test_drive_no_load_speed_and_stall_limit():
    r = simulate_reference(MO, EX + "DriveNoLoad", 0.5, outputs=["w_out"], dt_out=1e-2)
    w_nl = (KT * V - R * TAU_C) / (KT * KE + R * B) / 35
    assert r["w_out"][-1] == pytest.approx(w_nl, rel=1e-7)

    r = simulate_reference(MO, EX + "DriveStall", 1.0,
                           outputs=["tau_lock", "tau_out", "saturated", "i",
                                    "drive.gear.flange_b.tau", "drive.motor.flange.tau"],
                           dt_out=1e-2)
    assert r["tau_lock"][-1] == pytest.approx(1.0, rel=1e-6)
    # Eliminated aliases, including negated ones, resolve to signed canonical variables.
    fm = load_model(MO, EX + "DriveStall")
    assert fm.resolve("drive.gear.flange_b.tau")[2] == -1.0
    np.testing.assert_allclose(r["drive.gear.flange_b.tau"], -r["tau_lock"], atol=1e-12)
    assert r["drive.motor.flange.tau"][-1] == pytest.approx(-1.0 / 35, rel=1e-6)
    assert r["tau_out"][-1] == pytest.approx(1.0, rel=1e-9)
    assert r["saturated"][-1] > 0.999
    assert r["i"][-1] == pytest.approx(1.0 / (KT * 35), rel=1e-9)


def test_parameter_override_propagates_to_dependent_parameters():
    """drive.i_max = tau_max/(k_t*ratio) must follow an override of drive.tau_max."""
    fm = load_model(MO, EX + "DriveStall")
    p = fm.parameter_values({"drive.tau_max": 0.5})
    names = fm.parameter_names
    assert p[names.index("drive.i_max")] == pytest.approx(0.5 / (KT * 35))
    assert p[names.index("drive.velLoop.i_lim")] == pytest.approx(0.5 / (KT * 35))
    r = simulate_reference(MO, EX + "DriveStall", 1.0, parameters={"drive.tau_max": 0.5},
                           outputs=["tau_lock"], dt_out=1e-2)
    assert r["tau_lock"][-1] == pytest.approx(0.5, rel=1e-6)
    with pytest.raises(KeyError):
        fm.parameter_values({"drive.no_such_parameter": 1.0})


def test_drive_speed_step_current_includes_gear_efficiency():
    r = simulate_reference(MO, EX + "DriveSpeedStep", 0.6, outputs=["w_out", "i"], dt_out=1e-2)
    assert r["w_out"][-1] == pytest.approx(20.0, rel=1e-7)
    w_m = 20.0 * 35
    i_ss = (B * w_m + TAU_C * math.tanh(w_m / 10.0) + 0.3 / (35 * 0.75)) / KT
    assert r["i"][-1] == pytest.approx(i_ss, rel=1e-6)


def test_sea_free_oscillation_matches_damped_oscillator():
    c, d, Jo = 6.0, 0.02, 5.0e-7 * 100**2
    wn = math.sqrt(c / Jo)
    zeta = d / (2 * math.sqrt(c * Jo))
    wd = wn * math.sqrt(1 - zeta**2)
    r = simulate_reference(MO, EX + "SEAFree", 0.5, outputs=["deflection"], dt_out=1e-3)
    t = r["time"]
    exact = 0.05 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    np.testing.assert_allclose(r["deflection"], exact, rtol=0, atol=1e-8)


def test_held_inputs_reproduce_the_example_with_the_same_signals():
    """HingeSEA with constant inputs equals Examples.SEAStep (same equations, inputs bound)."""
    ex = simulate_reference(MO, EX + "SEAStep", 0.2, outputs=["tau_spring", "deflection"],
                            dt_out=1e-3)
    act = simulate_reference(MO, "COCrIP.Actuators.HingeSEA", 0.2,
                             inputs={"tau_ref": lambda t: 0.5, "q": 0.0, "dq": 0.0},
                             outputs=["tau_spring", "deflection", "-deflection"], dt_out=1e-3)
    np.testing.assert_allclose(act["tau_spring"], ex["tau_spring"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(act["-deflection"], -act["deflection"], rtol=0, atol=0)


def test_sea_static_deflection_is_torque_over_stiffness():
    r = simulate_reference(MO, EX + "SEAStep", 1.5, outputs=["tau_spring", "deflection"],
                           dt_out=1e-2)
    assert r["tau_spring"][-1] == pytest.approx(0.5, rel=1e-5)
    assert r["deflection"][-1] == pytest.approx(0.5 / 6.0, rel=1e-5)


def test_sea_end_stop_equilibrium():
    r = simulate_reference(MO, EX + "SEAEndStop", 2.0, outputs=["q_out"], dt_out=1e-2)
    q_max = math.radians(35)
    assert r["q_out"][-1] == pytest.approx((1.0 * 1.0 + 200 * q_max) / (1.0 + 200), abs=1e-6)


@pytest.mark.parametrize("cls,n_states", [("DriveMotor", 4), ("HingeSEA", 6), ("RollMotor", 5)])
def test_actuator_structure_and_rk4_stability(cls, n_states):
    fm = load_model(MO, "COCrIP.Actuators." + cls)
    r = simulate_reference(MO, "COCrIP.Actuators." + cls, 0.01, dt_out=1e-3)
    assert set(r) == set(fm.output_names) | {"time"}
    assert fm.n_states == n_states
    assert fm.check_sequential() == []
    A, _ = fm.linearize()
    h = rk4_max_stable_step(np.linalg.eigvals(A))
    assert 2e-4 < h < 1e-3  # fastest mode: current loop (about -6.2e3 1/s)


def test_rk4_stability_bound():
    assert rk4_max_stable_step([-1.0]) == pytest.approx(2.785293563, rel=1e-6)
    assert rk4_max_stable_step([1j]) == pytest.approx(2.0 * math.sqrt(2.0), rel=1e-6)
