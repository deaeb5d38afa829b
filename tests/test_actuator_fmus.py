"""The built FMUs compute the right physics.

1. Each actuator FMU, driven into saturation, matches an independent integration of the
   same flattened model (tests/reference.py: the implicit residual through IDAS, no
   explicit ODE) to a tight tolerance, and the difference shrinks like RK4's h^4.
2. Analytic cases, run through the FMUs: DC motor no-load speed and stall torque, drive
   torque saturation, SEA static deflection = torque / stiffness, SEA natural frequency,
   current-loop first-order step.
3. Each loop as its firmware is tested: driven into saturation and released, its sign and
   its steady value afterwards (a P loop returns to its P value, a PI loop unwinds).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import BUILD, ROOT, Loaded
from reference import simulate_reference

MO = ROOT / "modelica"

# Defaults of Components.DCMotor / Drives.PartialCurrentControlledGearmotor (modelica/README.md).
R, KT, KE, B, TAU_C, V = 2.0, 0.010, 0.010, 8.0e-7, 1.2e-3, 12.0


def run_cs(L: Loaded, t_end: float, dt: float, inputs=None, params=None, outputs=None, max_step=None):
    """Co-simulation loop: at each t_k set u(t_k), read outputs, doStep. Same sampling as the
    reference integrator (inputs held over [t_k, t_k+1), outputs at t_k with u(t_k))."""
    inputs = inputs or {}
    outputs = outputs or L.names("output")
    s = L.slave()
    for name, val in (params or {}).items():
        (s.setBoolean if isinstance(val, bool) else s.setReal)([L.vr[name]], [val])
    if max_step is not None:
        s.setReal([L.vr["solver_max_step"]], [max_step])
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    n = int(round(t_end / dt))
    in_vr = [L.vr[k] for k in inputs]
    out_vr = [L.vr[k] for k in outputs]
    rec = np.empty((n + 1, len(outputs)))
    for k in range(n + 1):
        t = k * dt
        if in_vr:
            s.setReal(in_vr, [f(t) if callable(f) else f for f in inputs.values()])
        rec[k] = s.getReal(out_vr)
        if k < n:
            s.doStep(t, dt)
    s.terminate()
    s.freeInstance()
    res = {name: rec[:, j] for j, name in enumerate(outputs)}
    res["time"] = np.arange(n + 1) * dt
    return res


@pytest.fixture
def fmu(load):
    def _get(name: str) -> Loaded:
        path = BUILD / f"{name}.fmu"
        assert path.exists(), f"{path} missing: run `make fmus`"
        return load(path)
    return _get


def step(t0: float, a: float, b: float):
    return lambda t: a if t < t0 else b


# Inputs that push each actuator through its current/torque limit (and the SEA into its end stop).
SATURATING = {
    "DriveMotor": ({"w_ref": step(0.02, 0.0, 20.0), "tau_load": step(0.25, 0.3, 1.3)}, 0.5),
    "HingeSEA": ({"tau_ref": step(0.01, 0.0, 1.2), "q_ref": 0.0,
                  "q": lambda t: 0.65 * math.sin(2 * math.pi * t),
                  "dq": lambda t: 0.65 * 2 * math.pi * math.cos(2 * math.pi * t)}, 0.5),
    "RollMotor": ({"phi_ref": step(0.01, 0.0, 1.0), "w_ref": 0.0, "tau_load": step(0.3, 0.2, 1.5)}, 0.6),
}


@pytest.mark.parametrize("name", sorted(SATURATING))
def test_actuator_matches_independent_integration_in_saturation(fmu, name: str) -> None:
    L = fmu(name)
    inputs, t_end = SATURATING[name]
    dt = 1e-3
    outs = L.names("output")
    # The SEA's end stop makes IDAS slow at rtol 1e-10; at 1e-8 its reference moves by at most
    # 7e-8 of an output's span (measured), 3000x below the 2e-4 asked of the FMU and below
    # the substep halving's effect, in a tenth of the time. The motors keep 1e-10: their
    # halving test needs it.
    tol = {"rtol": 1e-8, "atol": 1e-10} if name == "HingeSEA" else {}
    ref = simulate_reference(MO, f"COCrIP.Actuators.{name}", t_end, inputs=inputs, outputs=outs, dt_out=dt, **tol)
    errs = {}
    for h in (1e-4, 5e-5):
        got = run_cs(L, t_end, dt, inputs, outputs=outs, max_step=h)
        errs[h] = {o: np.max(np.abs(got[o] - ref[o])) for o in outs}
        for o in outs:
            span = max(np.ptp(ref[o]), 1e-12)
            assert errs[h][o] <= 2e-4 * span, (name, o, h, errs[h][o], span)
    # The saturation really happened (else the test would not exercise the limit).
    if "saturated" in outs:
        assert np.max(got["saturated"]) > 0.99
    if name == "HingeSEA":
        # Current limit i_max = tau_max/(k_t*ratio) = 1 A reached (the loop's transient may pass
        # it by a little), and the hinge went into its 35 deg end stop (stop torque >> spring).
        assert 0.99 < np.max(np.abs(got["i"])) < 1.02
        assert np.max(np.abs(got["tau_hinge"])) > 3 * np.max(np.abs(got["tau_spring"]))
    # Halving the RK4 substep shrinks the error. Not by RK4's full 16x: the kinks of the
    # continuous saturations (min/max) lower the order locally.
    main = "w_out" if name == "DriveMotor" else "tau_hinge" if name == "HingeSEA" else "phi"
    assert errs[5e-5][main] < 0.8 * errs[1e-4][main], (errs[1e-4][main], errs[5e-5][main])


def test_dc_motor_no_load_speed(fmu) -> None:
    r = run_cs(fmu("DCMotorNoLoad"), 0.3, 1e-3)
    w_ss = (KT * V - R * TAU_C) / (KT * KE + R * B)
    assert r["w"][-1] == pytest.approx(w_ss, rel=1e-7)
    assert r["i"][-1] == pytest.approx((B * w_ss + TAU_C) / KT, rel=1e-6)


def test_dc_motor_stall_torque(fmu) -> None:
    r = run_cs(fmu("DCMotorStall"), 1.5, 1e-3)
    assert r["tau_lock"][-1] == pytest.approx(35 * KT * V / R, rel=1e-6)


def test_drive_no_load_speed_after_losses(fmu) -> None:
    r = run_cs(fmu("DriveNoLoad"), 0.5, 1e-3)
    assert r["w_out"][-1] == pytest.approx((KT * V - R * TAU_C) / (KT * KE + R * B) / 35, rel=1e-6)


@pytest.mark.parametrize("tau_max", [1.0, 0.6])
def test_drive_torque_saturates_at_configured_limit(fmu, tau_max: float) -> None:
    r = run_cs(fmu("DriveStall"), 1.0, 1e-3, params={"drive.tau_max": tau_max})
    assert r["tau_lock"][-1] == pytest.approx(tau_max, rel=1e-5)
    assert r["tau_out"][-1] == pytest.approx(tau_max, rel=1e-9)
    assert r["saturated"][-1] > 0.999
    # The limit acts on the current reference; the current loop follows it with a transient
    # overshoot of its own (back-EMF disturbance), well under 1 %.
    assert np.max(r["tau_out"]) <= tau_max * 1.01


def test_drive_speed_step_tracks_crawl_speed(fmu) -> None:
    r = run_cs(fmu("DriveSpeedStep"), 0.6, 1e-3)
    assert r["v_track"][-1] == pytest.approx(0.5, rel=1e-6)  # Table I crawl speed on r = d/2
    w_m = 20.0 * 35
    i_ss = (B * w_m + TAU_C * math.tanh(w_m / 10.0) + 0.3 / (35 * 0.75)) / KT
    assert r["i"][-1] == pytest.approx(i_ss, rel=1e-5)


def test_sea_static_deflection_is_torque_over_stiffness(fmu) -> None:
    for tau, c in ((0.5, 6.0), (0.3, 4.0)):
        r = run_cs(fmu("SEAStep"), 1.5, 1e-3, params={"tau_set": tau, "sea.c_spring": c})
        assert r["tau_spring"][-1] == pytest.approx(tau, rel=1e-5)
        assert r["deflection"][-1] == pytest.approx(tau / c, rel=1e-5)


def test_sea_natural_frequency(fmu) -> None:
    r = run_cs(fmu("SEAFree"), 0.5, 1e-4)
    c, d, Jo = 6.0, 0.02, 5.0e-7 * 100**2
    wn = math.sqrt(c / Jo)
    zeta = d / (2 * math.sqrt(c * Jo))
    wd = wn * math.sqrt(1 - zeta**2)
    x, t = r["deflection"], r["time"]
    # Frequency from the zero crossings, independent of the amplitude fit.
    k = np.nonzero(np.sign(x[:-1]) != np.sign(x[1:]))[0]
    tz = t[k] - x[k] * (t[k + 1] - t[k]) / (x[k + 1] - x[k])
    w_meas = math.pi / np.mean(np.diff(tz))
    assert w_meas == pytest.approx(wd, rel=1e-4)
    exact = 0.05 * np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
    assert np.max(np.abs(x - exact)) < 1e-7


def test_current_loop_step_settles_as_gains_predict(fmu) -> None:
    r = run_cs(fmu("CurrentLoopStep"), 2e-3, 2e-5)
    w_cur = 2 * math.pi * 1000  # K_p = L*w_cur, K_i = R*w_cur: pole-zero cancellation -> 1st order
    assert np.max(np.abs(r["i"] - (1.0 - np.exp(-w_cur * r["time"])))) < 1e-5
    t98 = r["time"][np.argmax(r["i"] >= 0.98)]
    assert t98 == pytest.approx(-math.log(0.02) / w_cur, abs=2e-5)


# -- loops driven into saturation and released -------------------------------------------

HELD = {"q": 0.0, "dq": 0.0, "tau_ref": 0.0}     # the hinge held, the SEA in position mode


def test_p_position_loop_returns_to_its_p_value_after_saturation(fmu) -> None:
    """HingeSEA's position loop (K_i_pos = 0, K_p_pos = 10 N m/rad), hinge held: 0.35 rad
    asked for 1 s saturates it at its 1 N m limit; 0.02 rad then asks K_p e = 0.2 N m, and
    with no integral gain nothing may have been integrated meanwhile."""
    r = run_cs(fmu("HingeSEA"), 3.0, 1e-3, inputs={**HELD, "q_ref": step(1.0, 0.35, 0.02)},
               params={"positionControl": True}, outputs=["tau_hinge"])
    tau, t = r["tau_hinge"], r["time"]
    assert np.all(tau[(t > 0.5) & (t < 1.0)] > 0.95)                 # at the limit
    assert np.all(tau[t > 1.02] > 0)                                  # the right sign at once
    assert tau[-1] == pytest.approx(10 * 0.02, rel=0.02)


def test_pi_position_loop_unwinds_after_saturation(fmu) -> None:
    """The same loop with an integral gain: saturated at once by the 0.35 rad step, its
    integrator may only hold what it gathered unsaturated (nothing here), so with the error
    back at zero the torque returns to zero; then a small error is integrated as a PI loop
    must (K_i e t), unclamped below the limit."""
    ki = 5.0
    q_ref = lambda t: 0.35 if t < 1.0 else 0.0 if t < 2.0 else 0.01  # noqa: E731
    r = run_cs(fmu("HingeSEA"), 2.5, 1e-3, inputs={**HELD, "q_ref": q_ref},
               params={"positionControl": True, "K_i_pos": ki}, outputs=["tau_hinge"])
    tau, t = r["tau_hinge"], r["time"]
    assert np.all(tau[(t > 0.5) & (t < 1.0)] > 0.95)
    assert np.max(np.abs(tau[(t > 1.3) & (t < 2.0)])) < 0.02           # unwound: 2 % of the limit
    # 0.5 s after the 0.01 rad step: K_p e + K_i e t = 0.1 + 0.025 N m (the torque loop lags a little)
    assert tau[-1] == pytest.approx(10 * 0.01 + ki * 0.01 * 0.5, rel=0.03)


def test_pi_torque_loop_unwinds_to_its_setpoint(fmu) -> None:
    """HingeSEA's PI torque loop, hinge held: 3 N m asked (three times the current limit)
    for 1 s, then 0.3 N m: the spring torque settles on 0.3 N m, never on the wrong side."""
    r = run_cs(fmu("HingeSEA"), 2.0, 1e-3, inputs={"q": 0.0, "dq": 0.0, "q_ref": 0.0,
                                                    "tau_ref": step(1.0, 3.0, 0.3)},
               outputs=["tau_spring", "i"])
    tau, t = r["tau_spring"], r["time"]
    assert np.max(np.abs(r["i"])) < 1.02                               # the 1 A limit held
    assert np.all(tau[t > 1.0] > 0)
    assert tau[-1] == pytest.approx(0.3, rel=1e-3)
    assert np.max(np.abs(tau[t > 1.2] - 0.3)) < 0.02 * 0.3             # settled within 0.2 s


def test_pi_velocity_loop_recovers_its_speed_after_a_stall(fmu) -> None:
    """DriveMotor's PI velocity loop at 20 rad/s stalled by 1.5 N m (above its 1 N m limit)
    for 0.5 s, then loaded with 0.3 N m. Its integrator stops at the current limit (with the
    default T_t = K_p/K_i the stop lies where the unlimited output exceeds the limit by the
    proportional part), so the drive never brakes after the release and is back within 2 %
    of its speed 0.12 s later."""
    r = run_cs(fmu("DriveMotor"), 1.5, 1e-3, inputs={"w_ref": 20.0, "tau_load": step(0.5, 1.5, 0.3)},
               outputs=["w_out", "saturated", "tau_out", "velLoop.x", "velLoop.i_lim"])
    w, t = r["w_out"], r["time"]
    stalled = (t > 0.1) & (t < 0.5)
    assert np.all(r["saturated"][stalled] > 0.99) and np.all(w[stalled] < 0)     # at the limit, pushed back
    assert np.max(r["velLoop.x"]) <= r["velLoop.i_lim"][0] * (1 + 1e-9)
    assert np.all(r["tau_out"][t > 0.5] > 0)
    assert np.max(np.abs(w[t > 0.62] - 20.0)) < 0.02 * 20.0
    assert w[-1] == pytest.approx(20.0, rel=1e-6)
