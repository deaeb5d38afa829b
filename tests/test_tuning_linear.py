"""Linear analysis of the actuator loops (cosim/tuning): the FMU's directional derivatives
against finite differences and a hand-derived entry; margins of textbook loops against
hand computations; every loop cut from the FMU against the same loop built by hand; the
linear step against the FMU's own nonlinear step; requirements derived from the design;
bad input rejected with a clear message."""
from __future__ import annotations

import dataclasses
import json
import math

import control
import numpy as np
import pytest
from conftest import BUILD

from cosim.__main__ import main as cosim_main
from cosim.design import RobotParams, bend_sweep, vertical_design
from cosim.tuning import analytic as AN
from cosim.tuning.crosscheck import STEP_SIZE, step_check
from cosim.tuning.design_point import design_point
from cosim.tuning.linearize import FmuModel, SaturatedError, TuningError, fmu_path, linearize, steady_state
from cosim.tuning.loops import LOOPS, analyse, analytic, find_loop, fmu_loop, max_relative_gap
from cosim.tuning.margins import closed_loop, margins
from cosim.tuning.requirements import derive, drive_requirements, sea_requirements

W = np.logspace(-1, math.log10(2 * math.pi * 1e5), 200)   # 0.1 rad/s .. 100 kHz


@pytest.fixture(scope="module")
def dp():
    # A coarse bend sweep keeps the file fast; the design numbers it gives are checked below.
    return design_point(bend_steps=36)


@pytest.fixture(scope="module")
def loops(dp):
    return {s.key: fmu_loop(s, dp, fmu_dir=BUILD) for s in LOOPS}


# -- linearization -------------------------------------------------------------------------
@pytest.mark.parametrize("key", ["DriveMotor.velocity", "HingeSEA.torque", "RollMotor.position"])
def test_directional_derivatives_match_finite_differences(dp, key: str) -> None:
    spec = find_loop(key)
    with FmuModel(fmu_path(spec.actuator, BUILD), spec.parameters) as m:
        u = m.input_vector(spec.inputs(m, dp))
        x = steady_state(m, u, free=spec.free)
        outs = m.outputs + [spec.cut.signal]
        dd = linearize(m, x, u, outs)
        fd = linearize(m, x, u, outs, method="fd")
    for name in "ABCD":
        a, b = getattr(dd, name), getattr(fd, name)
        # Row-wise relative: der(motor.i) has entries of 1e4 1/s, der(velLoop.x) of 0.1.
        scale = np.maximum(np.abs(a).max(axis=1, keepdims=True), 1e-12)
        assert np.max(np.abs(a - b) / scale) < 1e-6, (key, name, a, b)
    assert np.linalg.matrix_rank(dd.A) >= len(dd.states) - 1     # not an empty model


def test_jacobian_entry_by_hand(dp) -> None:
    """der(motor.i) = (v - R i - k_e w)/L with v = K_p (i_ref - i) + x, K_p = L w_cur:
    d der(i)/d i = -(R + L w_cur)/L = -(2 + 6.283)/1e-3 = -8283.2 1/s; d der(i)/d curLoop.x = 1/L."""
    with FmuModel(fmu_path("DriveMotor", BUILD)) as m:
        u = m.input_vector({"w_ref": 20.0, "tau_load": 0.03})
        lin = linearize(m, steady_state(m, u), u, ["w_out"])
    i, xc = lin.states.index("motor.i"), lin.states.index("curLoop.x")
    assert lin.A[i, i] == pytest.approx(-(2.0 + 1e-3 * 2 * math.pi * 1000) / 1e-3, rel=1e-12)
    assert lin.A[i, xc] == pytest.approx(1 / 1e-3, rel=1e-12)
    assert lin.output_value("w_out") == pytest.approx(20.0, abs=1e-9)


# -- margins of textbook loops ------------------------------------------------------------
def test_margins_of_K_over_s_s_plus_1() -> None:
    """L = 2/(s(s+1)). |L(jw)| = 1: w^2 (w^2 + 1) = 4 -> w^2 = (sqrt(17) - 1)/2, w_c = 1.24962;
    phase -90 - atan(w_c) = -141.332 deg -> PM = 38.668 deg; the phase never reaches -180: GM none.
    |S|^2 = u(1+u)/((2-u)^2 + u), u = w^2; d/du = 0 -> u^2 - 2u - 1 = 0, u = 1 + sqrt(2):
    Ms = sqrt((u + u^2)/(u^2 - 3u + 4)) = 1.78537 at w = 1.55377.
    T = 2/(s^2 + s + 2): |T|^2 = 1/2 -> u^2 - 3u - 4 = 0, u = 4: bandwidth 2 rad/s;
    zeta = 1/(2 sqrt 2): overshoot exp(-pi zeta/sqrt(1 - zeta^2)) = 30.50 %."""
    L = control.ss(control.tf([2.0], [1.0, 1.0, 0.0]))
    m = margins(L)
    wc = math.sqrt((math.sqrt(17) - 1) / 2)
    assert m.crossover == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180 - 90 - math.degrees(math.atan(wc)), abs=1e-7)
    assert math.isinf(m.gain_margin) and math.isnan(m.phase_crossover)
    u = 1 + math.sqrt(2)
    assert m.sensitivity_peak == pytest.approx(math.sqrt((u + u * u) / (u * u - 3 * u + 4)), rel=1e-7)
    assert m.sensitivity_peak_freq == pytest.approx(math.sqrt(u), rel=1e-4)
    assert m.delay_margin == pytest.approx(math.radians(m.phase_margin_deg) / wc, rel=1e-9)
    cl = closed_loop(control.feedback(L, 1))
    assert cl.stable and cl.bandwidth == pytest.approx(2.0, rel=2e-3)
    zeta = 1 / (2 * math.sqrt(2))
    assert cl.overshoot_pct == pytest.approx(100 * math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=0.05)


def test_margins_of_K_over_s_plus_1_cubed() -> None:
    """L = 2/(s+1)^3. Phase -180: 3 atan(w) = 180 deg -> w = tan 60 = sqrt(3), |L| = 2/(1+3)^1.5 = 1/4:
    GM = 4 = 12.041 dB. |L| = 1: (1 + w^2)^1.5 = 2 -> w_c = sqrt(2^(2/3) - 1) = 0.76642,
    PM = 180 - 3 atan(w_c) = 67.58 deg."""
    L = control.ss(control.tf([2.0], [1.0, 3.0, 3.0, 1.0]))
    m = margins(L)
    assert m.gain_margin == pytest.approx(4.0, rel=1e-9)
    assert m.gain_margin_db == pytest.approx(20 * math.log10(4), rel=1e-9)
    assert m.phase_crossover == pytest.approx(math.sqrt(3), rel=1e-9)
    wc = math.sqrt(2 ** (2 / 3) - 1)
    assert m.crossover == pytest.approx(wc, rel=1e-9)
    assert m.phase_margin_deg == pytest.approx(180 - 3 * math.degrees(math.atan(wc)), abs=1e-7)
    # The same loop with a 0.2 s delay (6th-order Pade): PM drops by w_c * 0.2 s, |L| stays.
    delayed = margins(L * control.ss(control.tf(*control.pade(0.2, 6))))
    assert delayed.phase_margin_deg == pytest.approx(m.phase_margin_with_delay_deg(0.2), abs=1e-3)


# -- the FMU's loops against the hand-built ones ------------------------------------------
@pytest.mark.parametrize("key", [s.key for s in LOOPS])
def test_fmu_loop_matches_analytic_loop(loops, key: str) -> None:
    fl = loops[key]
    an = analytic(fl)
    assert max_relative_gap(fl.L, an.L, W) < 1e-6
    assert max_relative_gap(fl.T, an.T, W) < 1e-5


@pytest.mark.parametrize("key", ["DriveMotor.velocity", "HingeSEA.position", "RollMotor.position"])
def test_margins_agree_with_python_control(loops, key: str) -> None:
    L = loops[key].L
    m = margins(L)
    gm, pm, _, _, wgc, _ = control.stability_margins(L)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert m.crossover == pytest.approx(wgc, rel=1e-6)
    assert m.gain_margin == pytest.approx(gm, rel=1e-6)


def test_analytic_comparison_detects_a_gain_change(loops) -> None:
    """The comparison above can fail: 5 % more velocity-loop bandwidth in the hand model."""
    fl = loops["DriveMotor.velocity"]
    p = {**fl.parameters, "w_vel": 1.05 * fl.parameters["w_vel"]}
    other = AN.analytic_loop("DriveMotor", "velocity", p, fl.w_motor, fl.tau_b)
    assert max_relative_gap(fl.L, other.L, W) > 0.05


def test_drive_velocity_loop_is_the_designed_one(loops) -> None:
    """DriveMotor.mo: K_p_vel puts the crossover at w_vel = 188.5 rad/s on the inertia J_out,
    the PI zero a factor 4 below: a crossover near w_vel and PM near 90 - atan(1/4) = 76 deg
    (friction and the 1 kHz current loop move both a little)."""
    m = margins(loops["DriveMotor.velocity"].L)
    assert m.crossover == pytest.approx(188.5, rel=0.03)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(0.25)), abs=3)


# -- linear step against the FMU's own --------------------------------------------------------
@pytest.mark.parametrize("key", sorted(STEP_SIZE))
def test_linear_step_matches_fmu_step(loops, key: str) -> None:
    c = step_check(loops[key])
    assert c.passed, f"{key}: {100 * c.relative_error:.3f} % of the final value"
    assert c.final == pytest.approx(STEP_SIZE[key][0], rel=1e-6)     # DC gain 1: the loops have integral action
    assert abs(c.fmu[-1] - c.final) < 0.02 * abs(c.final)


def test_step_check_detects_a_wrong_model(loops, dp) -> None:
    """The FMU (default gains) against the linear loop of another velocity gain fails."""
    fl = loops["DriveMotor.velocity"]
    other = fmu_loop(find_loop("DriveMotor.velocity"), dp, {"w_vel": 120.0}, fmu_dir=BUILD)
    assert not step_check(dataclasses.replace(fl, T=other.T), duration=0.1).passed


# -- requirements from the design ---------------------------------------------------------
def test_design_point_comes_from_the_design(dp) -> None:
    p = RobotParams()
    assert dp.drive_torque == max(abs(t) for t in vertical_design(p, 0.5, sharing="equal").drive_torque)
    bend = bend_sweep(p, 0.5, steps=36, check=False)
    straight = vertical_design(p, 0.5, contacts=p.submodules)
    assert dp.hinge_torques == pytest.approx(np.maximum(np.abs(straight.hinge_torques),
                                                        np.abs(bend.hinge_torques).max(axis=0)))
    assert dp.fold_time == pytest.approx(p.module_length / p.submodules / 0.5)
    assert dp.can_delay == pytest.approx(0.015)


def test_drive_torque_requirement(dp, loops) -> None:
    """At crawl speed the drive must give the climb's drive torque plus friction and gear loss
    (modelica/README.md, DriveSpeedStep): tau_out = N (b w_m + tau_c tanh(w_m/w_c)) + tau_L/eta;
    the limit is the supply-limited k_t N (V - k_e N w)/R = 0.875 N m (below tau_max = 1)."""
    r = analyse(find_loop("DriveMotor.velocity"), dp, fmu_dir=BUILD)
    reqs = {q.name: q for q in drive_requirements(r, dp)}
    q = reqs["drive_torque_at_crawl_speed"]
    N, w_m = 35.0, 35.0 * 20.0
    assert q.value == pytest.approx(N * (8e-7 * w_m + 1.2e-3 * math.tanh(w_m / 10)) + dp.drive_torque / 0.75, rel=1e-9)
    assert q.limit == pytest.approx(0.01 * N * (12 - 0.01 * N * 20) / 2.0)
    assert q.passed
    # A heavier climb (mu lower, D larger) asks for a different drive torque: the value follows it.
    dp2 = design_point(0.09, 0.3, bend_steps=36)
    r2 = analyse(find_loop("DriveMotor.velocity"), dp2, fmu_dir=BUILD)
    q2 = {x.name: x for x in drive_requirements(r2, dp2)}["drive_torque_at_crawl_speed"]
    assert q2.value - q.value == pytest.approx((dp2.drive_torque - dp.drive_torque) / 0.75, rel=1e-6)
    # Bus requirement: phase margin minus w_c * 15 ms, against 30 deg.
    bus = reqs["drive_velocity_phase_margin_with_bus_delay"]
    assert bus.value == pytest.approx(r.margins.phase_margin_deg - math.degrees(r.margins.crossover * 0.015))
    assert bus.passed == (bus.value >= 30)


def test_sea_requirements(dp) -> None:
    r = analyse(find_loop("HingeSEA.position"), dp, fmu_dir=BUILD)
    reqs = {q.name: q for q in sea_requirements(r, dp)}
    assert reqs["sea_hinge_torque"].value == pytest.approx(max(dp.hinge_torques))
    assert reqs["sea_hinge_torque"].limit == 1.0
    # P position loop (K_p_pos = 10 N m/rad) behind an integrating torque loop: static
    # compliance 1/K_p_pos.
    q = reqs["sea_hinge_angle_under_wall_moment"]
    reach = max(abs(a) + 0.1 * t for a, t in zip(dp.hinge_angles, dp.hinge_torques))
    assert q.value == pytest.approx(math.degrees(reach), rel=1e-6)
    assert q.limit == pytest.approx(35.0)
    assert reqs["sea_position_settling_time"].limit == pytest.approx(dp.fold_time)
    assert reqs["sea_position_settling_time"].value == r.closed.settling_time
    # The FMU's default position gain (1 N m/rad) would let the wall moment fold a hinge past 35 deg.
    soft = analyse(find_loop("HingeSEA.position"), dp, {"K_p_pos": 1.0}, fmu_dir=BUILD)
    assert not {q.name: q for q in sea_requirements(soft, dp)}["sea_hinge_angle_under_wall_moment"].passed


def test_derive_names_every_source(dp, loops) -> None:
    results = [analyse(find_loop(k), dp, fmu_dir=BUILD) for k in ("DriveMotor.velocity", "RollMotor.position")]
    reqs = derive(results, dp)
    assert [q.loop for q in reqs].count("RollMotor.position") == 1
    for q in reqs:
        assert q.source and "limit" in q.source and math.isfinite(q.value)


# -- bad input and the command line -------------------------------------------------------------
def test_bad_input_rejected() -> None:
    with pytest.raises(TuningError, match=r"unknown loop 'DriveMotor\.velocty' \(did you mean 'DriveMotor\.velocity'"):
        find_loop("DriveMotor.velocty")
    with pytest.raises(TuningError, match=r"unknown parameter 'w_vell' \(did you mean 'w_vel'"):
        FmuModel(fmu_path("DriveMotor", BUILD), {"w_vell": 100.0})
    with pytest.raises(TuningError, match="calculated from other parameters"):
        FmuModel(fmu_path("DriveMotor", BUILD), {"K_p_vel": 0.3})
    with pytest.raises(TuningError, match=r"unknown actuator 'DriveMoter' \(did you mean 'DriveMotor'"):
        fmu_path("DriveMoter", BUILD)
    with FmuModel(fmu_path("RollMotor", BUILD)) as m:
        with pytest.raises(TuningError, match=r"unknown input 'phiref' \(did you mean 'phi_ref'"):
            m.input_vector({"phiref": 1.0})
        with pytest.raises(TuningError, match="unknown variable 'angle.ph'"):
            m.vr("angle.ph")


def test_saturated_operating_point_is_named(dp) -> None:
    with pytest.raises(SaturatedError, match=r"DriveMotor\.velocity: a controller output is on its limit"):
        fmu_loop(find_loop("DriveMotor.velocity"), dp, {"tau_max": 0.05}, fmu_dir=BUILD)


def test_cli_errors_exit_2(tmp_path, capsys) -> None:
    cases = [
        (["--loop", "RollMotor.positon"], "did you mean 'RollMotor.position'"),
        (["--set", "RollMotor.K_p_poss=3"], "unknown parameter 'K_p_poss'"),
        (["--set", "RollMotor=3"], "expected ACTUATOR.PARAMETER=VALUE"),
        (["--fmu-dir", str(tmp_path)], "make fmus"),
    ]
    for args, message in cases:
        assert cosim_main(["tune", "loops", "--out", str(tmp_path / "out"), "--no-plots", *args]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and message in err, err
        assert "Traceback" not in err


def test_cli_writes_report(tmp_path, capsys) -> None:
    out = tmp_path / "tuning"
    code = cosim_main(["tune", "loops", "--out", str(out), "--json", "--loop", "RollMotor.position",
                       "--set", "RollMotor.K_p_pos=6.0"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc == json.loads((out / "loops.json").read_text())
    (loop,) = doc["loops"]
    assert loop["loop"] == "RollMotor.position" and loop["parameters_set"]["K_p_pos"] == 6.0
    assert loop["margins"]["crossover"] < 8.0          # a softer loop than the default 12.57 1/s
    assert loop["fmu_step_check"]["passed"]
    assert [q["name"] for q in doc["requirements"]] == ["roll_position_phase_margin_with_bus_delay"]
    md = (out / "loops.md").read_text()
    assert "## RollMotor" in md and "## Requirements" in md and "roll_position_phase_margin_with_bus_delay" in md
    for name in loop["plots"]:
        assert (out / name).stat().st_size > 10_000
