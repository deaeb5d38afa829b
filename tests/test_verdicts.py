"""Verdicts a designer can act on: runs that break physics are invalid, inputs that cannot
be physical are refused, exit codes tell the truth, checks measure what they say."""
from __future__ import annotations

import copy
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from master_helpers import cosim, vertical

from cosim import scenario as S
from cosim.assembly import build, straight_length
from cosim.design import RobotParams
from cosim.master import InvariantViolation, read_results

ROOT = Path(__file__).resolve().parents[1]
# -- runs that break physics -------------------------------------------------------------

def test_a_robot_sliding_out_of_the_bottom_is_invalid(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = cosim("run", str(vertical(tmp_path, "slide_out", mu=0.05, duration=5.0)), "--out", str(out), "--no-plots")
    assert proc.returncode == 1, proc.stderr
    assert "INVALID: left_pipe, M3 (trailing end)" in proc.stdout and f"{out}/summary.json" in proc.stdout
    status = json.loads((out / "status.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert status["status"] == "invalid" and status["invariant"]["invariant"] == "left_pipe"
    assert summary["verdict"] == "invalid" and summary["checks"] == {}
    # what can be judged before the violation is kept, with the springs' need and what to change
    judged = summary["checks_to_violation"]
    assert not judged["no_slip"]["passed"] and "climbs" not in judged
    qs = summary["quasi_static"]
    assert qs["predicts_slip"] and qs["pipe_mu"] == 0.05
    assert summary["remedy"].startswith("the robot slid out of the pipe's start: they need mu >= ")
    assert f"INVALID slide_out: left_pipe: {summary['remedy']}" in proc.stdout
    assert "checks failed before it: " in proc.stdout and "no_slip" in proc.stdout
    t_bad = summary["invalid"]["time_s"]
    # The results up to the violation are kept, and they agree: the trailing end, a robot
    # length below M1's leading end, has just reached the pipe's start (s = 0).
    data = read_results(out)
    assert data["time_s"][-1] == pytest.approx(t_bad - 1e-3) and t_bad < 1.0
    tail = data["robot.ref.s"][-1] - straight_length(RobotParams())
    assert abs(tail) < 2e-3


@pytest.mark.slow
def test_a_robot_climbing_past_the_top_is_invalid(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    s = run_scenario(S.load(vertical(tmp_path, "past_top", length=1.0, duration=2.0)), tmp_path / "o", tqdm=False)
    v = s["invalid"]
    assert s["verdict"] == "invalid" and v["invariant"] == "left_pipe" and v["body"] == "M1 (leading end)"
    assert "open end" in v["note"] and v["unit"] == "m" and v["limit"] == 0.0
    assert s["remedy"].startswith("the robot reached the pipe's open end: a longer last segment")
    # M1's leading end is at the top of the 1 m pipe at that time; the plots show the run
    assert read_results(tmp_path / "o")["robot.ref.s"][-1] == pytest.approx(1.0, abs=2e-3)
    assert (tmp_path / "o" / "robot_in_pipe.png").stat().st_size > 0


def _pushed(dx: float, vx: float = 0.0):
    """The vertical_acrylic robot moved dx towards the left wall (M1's and M3's; the pipe
    heads up, so that wall is at -x) at speed vx."""
    asm = build(S.load("vertical_acrylic"))
    robot = asm.robot.robot
    state = robot.get_state()
    nq = robot.layout.nq
    x = state["x"].copy()
    x[0] -= dx
    x[nq] = -vx
    state["x"] = x
    robot.set_state(state)
    robot.step(0, 1)          # 1 ns: the outputs of that state
    return asm.robot


@pytest.mark.parametrize("dx, vx, invariant", [(3e-3, 0.0, "wall_penetration"), (1.2e-3, 10.0, "contact_force")])
def test_a_contact_overrun_is_invalid(dx: float, vx: float, invariant: str) -> None:
    rip = _pushed(dx, vx)
    with pytest.raises(InvariantViolation) as info:
        rip.invariants.check(1)
    e = info.value
    assert e.invariant == invariant and e.value > e.limit and e.status == "invalid" and "wall" in e.body
    _pushed(0.0).invariants.check(1)     # the robot as placed breaks nothing


def test_an_invalid_point_of_a_sweep_is_a_failed_design_not_an_error() -> None:
    from cosim.tuning import sweep as W
    from cosim.tuning.study import ScenarioRef

    summary = {"scenario": "x", "verdict": "invalid", "checks": {}, "as_expected": {},
               "invalid": {"invariant": "left_pipe", "body": "M3 (trailing end)", "time_s": 0.2}}
    row = W.flatten(summary)
    assert row["verdict"] == "invalid" and row["invalid"] == "left_pipe"
    assert row["all_passed"] is False and row["as_expected"] is False
    path = S.SCENARIO_DIR / "vertical_acrylic.toml"
    ref = ScenarioRef("vertical_acrylic", path, tomllib.loads(path.read_text()), "sha")
    task = W.Task(0, ref, (), {}, "k", None)
    got = W.run_task(task, runner=lambda scn, out: summary)["row"]
    assert got["status"] == "ok" and got["invalid"] == "left_pipe"


# -- inputs that cannot be physical --------------------------------------------------------

def test_a_negative_torque_limit_is_refused_in_one_line(tmp_path: Path) -> None:
    p = vertical(tmp_path, "neg_tau", "[actuators.DriveMotor]\ntau_max = -1.0\n")
    proc = cosim("run", str(p), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert f"{p}: [actuators.DriveMotor] tau_max = -1 is outside the allowed range (0, inf) N.m" in line
    assert not (tmp_path / "o" / "results.h5").exists()


def test_the_fmus_declare_and_enforce_their_bounds() -> None:
    from fmpy import read_model_description, simulate_fmu

    fmus = ROOT / "fmus" / "build"
    md = {v.name: v for v in read_model_description(str(fmus / "DriveMotor.fmu")).modelVariables}
    assert 0 < float(md["tau_max"].min) < 1e-30 and md["tau_max"].max is None
    assert (float(md["eta"].min), float(md["eta"].max)) == (0.5, 1.0)
    sea = {v.name: v for v in read_model_description(str(fmus / "HingeSEA.fmu")).modelVariables}
    assert float(sea["K_p_pos"].min) > 0 and float(sea["K_d_pos"].min) == 0.0
    with pytest.raises(Exception, match="fmi2SetReal"):   # another tool setting it gets an error
        simulate_fmu(str(fmus / "DriveMotor.fmu"), stop_time=0.01, start_values={"tau_max": -1.0})


def test_a_stop_after_past_the_top_is_refused(tmp_path: Path) -> None:
    p = vertical(tmp_path, "too_far", "stop_after_m = 2.5\n", length=1.0)
    proc = cosim("run", str(p), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    line, = proc.stderr.strip().splitlines()
    assert f"{p}: [gait] stop_after_m = 2.5 m carries the robot past the pipe's end (s = 1 m)" in line
    assert "allowed: stop_after_m <= 0.35 m" in line        # 0.4 m left, the 0.05 m stop ramp


BASE = tomllib.loads((S.SCENARIO_DIR / "fault_lost_setpoints.toml").read_text())


def _refused(mutate, match: str, *, build_it: bool = False) -> None:
    doc = copy.deepcopy(BASE)
    mutate(doc)
    with pytest.raises(S.ScenarioError, match=match):
        scn = S.parse(doc, Path("x.toml"))
        if build_it:
            build(scn)


def test_inputs_that_cannot_be_physical_are_refused() -> None:
    _refused(lambda d: d["gait"].update(speed_m_s=-0.3),
             r"x.toml: \[gait\] speed_m_s = -0.3 runs the robot towards the pipe's start: allowed are speeds >= 0, "
             r"or < 0 with \[gait\] descend = true")
    _refused(lambda d: d["gait"].update(descend=True), r"a descent needs a speed < 0")
    _refused(lambda d: d["can"]["fault"][0].update(start_s=3.5, stop_s=3.8),
             r"x.toml: \[can\] fault #1 start_s = 3.5 s is not inside the run: it would never act; "
             r"allowed \[0, 3.5\) s")
    _refused(lambda d: d["can"].update(sdo=[{"at_s": 4.0, "drive": "M1L", "index": 0x6072, "value": 0.5}]),
             r"\[can\] sdo #1 at_s = 4 s is not inside the run")
    _refused(lambda d: d.update(springs={"stiffness_Nm_per_deg": [0.01, -0.01, 0.01, 0.01]}),
             r"stiffness_Nm_per_deg: -0.01 is outside the allowed range \[0, inf\)")
    _refused(lambda d: d.update(expect={"spring_torques_match_design": True}),
             r"\[expect\] spring_torques_match_design: this key is now 'contact_forces_match_design'")
    _refused(lambda d: d["gait"].update(fold_torque_Nm=0.3),
             r"x.toml: \[gait\] fold_torque_Nm: this key no longer exists: the SEAs fold the modules in position mode")
    _refused(lambda d: d["robot"].update(start_s=0.3),
             r"x.toml: \[robot\] start_s = 0.3 m: the robot does not fit there: .*leaves its tail outside the pipe",
             build_it=True)
    _refused(lambda d: d.update(actuators={"HingeSEA": {"K_p_pos": 0.0}}) or d["robot"].update(modules="foldable"),
             r"\[actuators.HingeSEA\] K_p_pos = 0 is outside the allowed range \(0, inf\) N.m/rad", build_it=True)
    _refused(lambda d: d.update(actuators={"DriveMotor": {"tau_mx": 0.5}}),
             r"\[actuators.DriveMotor\] tau_mx: DriveMotor has no such parameter \(did you mean 'tau_max'\?\)",
             build_it=True)


def test_a_descent_is_allowed_when_the_scenario_says_so(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    extra = "descend = true\nstop_after_m = 0.3\n"
    text = vertical(tmp_path, "d", extra, start=1.5, duration=1.5).read_text().replace("speed_m_s = 0.5",
                                                                                      "speed_m_s = -0.3")
    (tmp_path / "d.toml").write_text(text)
    s = run_scenario(S.load(tmp_path / "d.toml"), tmp_path / "o", tqdm=False, plots=False)
    climbs = s["checks"]["climbs"]
    assert climbs["passed"] and -0.4 < climbs["value"] < -0.27 and climbs["limit"] == pytest.approx(-0.27)
    with pytest.raises(S.ScenarioError, match=r"carries the robot past the pipe's start \(s = 0\)"):
        build(S.parse(tomllib.loads(text.replace("start_s = 1.5", "start_s = 0.7")), Path("d.toml")))


# -- exit codes ----------------------------------------------------------------------------

@pytest.mark.slow
def test_a_result_that_contradicts_expect_exits_1(tmp_path: Path) -> None:
    proc = cosim("run", "vertical_acrylic", "--out", str(tmp_path / "g"), "--no-plots")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    wrong = tmp_path / "wrong.toml"
    text = (S.SCENARIO_DIR / "vertical_acrylic.toml").read_text() + "[expect]\nno_slip = false\n"
    wrong.write_text(text)
    # an expected failure must say why
    proc = cosim("run", str(wrong), "--out", str(tmp_path / "w"), "--no-plots")
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1 and "[expect] why" in err[0] and "no_slip = false" in err[0]
    wrong.write_text(text + 'why = "a wrong expectation"\n')
    proc = cosim("run", str(wrong), "--out", str(tmp_path / "w"), "--no-plots")
    assert proc.returncode == 1
    assert "UNEXPECTED wrong: no_slip passed" in proc.stdout and "pass!" in proc.stdout
    row = next(line for line in proc.stdout.splitlines() if line.startswith("wrong "))
    assert row.endswith("holds  NOT as expected")
    last = proc.stdout.rstrip().splitlines()[-2:]
    assert last == ["0 of 1 scenarios as expected", "UNEXPECTED wrong: no_slip passed"]
    summary = json.loads((tmp_path / "w" / "summary.json").read_text())
    assert summary["verdict"] == "unexpected" and summary["unexpected"] == ["no_slip"]
    assert summary["design"] == {"holds": True, "failed": []}


@pytest.mark.slow
def test_the_table_names_the_cause_of_every_fail_and_why_it_was_expected(tmp_path: Path) -> None:
    proc = cosim("run", "vertical_slip", "--out", str(tmp_path / "s"), "--no-plots")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    row = next(line for line in out.splitlines() if line.startswith("vertical_slip "))
    assert row.endswith("fails  as expected")
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    failed = [n for n, c in summary["checks"].items() if not c["passed"]]
    assert summary["design"]["failed"] == failed and set(failed) == {"no_slip", "velocity_tracking", "climbs"}
    for n in failed:
        line = next(x for x in out.splitlines() if x.startswith(f"  vertical_slip {n} FAIL (expected): "))
        assert "the springs are short of friction" in line    # the check's own cause
    why = tomllib.loads((S.SCENARIO_DIR / "vertical_slip.toml").read_text())["expect"]["why"]
    assert f"  vertical_slip: expected to fail because {why}" in out
    assert out.rstrip().endswith("1 of 1 scenarios as expected")


def _replay(log: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim", "replay", str(log), "--scenario", "horizontal", *args],
                          capture_output=True, text=True, cwd=ROOT)


def test_a_replay_that_compared_nothing_exits_1(tmp_path: Path) -> None:
    lines = (ROOT / "can_bus" / "examples" / "horizontal_0p5s.log").read_text().splitlines()
    host = [ln for ln in lines if not 0x180 <= int(ln.split()[2].split("#")[0], 16) < 0x200]
    log = tmp_path / "host_only.log"
    log.write_text("\n".join(host) + "\n")
    proc = _replay(log)
    assert proc.returncode == 1
    assert "result: NOTHING COMPARED: the log holds no drive feedback (TPDO) frames" in proc.stdout
    # feedback there is, but all of it after the replayed 5 ms
    proc = _replay(ROOT / "can_bus" / "examples" / "horizontal_0p5s.log", "--duration", "0.005")
    assert proc.returncode == 1
    assert ("NOTHING COMPARED: none of the log's 441 feedback (TPDO) frames lies in the replayed time range"
            in proc.stdout)


# -- checks that measure what their names say ---------------------------------------------

def test_the_watchdog_check_is_never_passed_when_the_watchdog_is_off(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    doc = copy.deepcopy(BASE)
    doc["scenario"]["duration_s"] = 1.5
    doc["can"]["rpdo_timeout_ms"] = 0.0
    s = run_scenario(S.parse(doc, Path("off.toml")), tmp_path, tqdm=False, plots=False)
    w = s["checks"]["watchdog_stopped_drives"]
    assert w["passed"] is False and w["state"] == "not armed" and "watchdog_stopped_drives" in s["unexpected"]


@pytest.fixture(scope="module")
def shipped(tmp_path_factory) -> dict[str, dict]:
    from cosim.run import run_scenario

    out = tmp_path_factory.mktemp("shipped")
    return {n: {"summary": run_scenario(n, out / n, tqdm=False, plots=False), "dir": out / n}
            for n in ("vertical_acrylic", "vertical_slip")}


def test_vertical_acrylic_contact_forces_match_the_quasi_static_model(shipped) -> None:
    s = shipped["vertical_acrylic"]["summary"]
    assert s["verdict"] == "as expected"
    c = s["checks"]["contact_forces_match_design"]
    assert c["passed"] and c["value"] <= c["limit"] == 0.15 and c["unit"] == "relative"
    weight = RobotParams().total_mass * RobotParams().gravity
    assert sum(c["traction"]["dynamic_N"]) == pytest.approx(weight, rel=0.02)   # steady climb: traction = weight
    # the statics of the same robot with the run's tractions: the same normals (a second
    # computation of the same forces), and nothing to add to the run's tractions to hold it
    assert max(c["relative_error_normal"]) < 1e-3
    assert abs(c["traction"]["statics_added_use"]) < 1e-4
    # the design's even use of friction moves the normals by a few per cent
    assert c["dynamic_normal_N"] != pytest.approx(c["design_normal_N"], rel=0.01)
    assert c["dynamic_normal_N"] == pytest.approx(c["design_normal_N"], rel=0.06)
    assert 0 < c["friction_use"]["margin"] < 1 and c["friction_use"]["saturates"] is None
    torque = s["checks"]["drive_torque_within_saturation"]
    assert torque["passed"] and torque["value"] == 0.0 and 0.8 < torque["margin_fraction"] < 0.9
    assert all(r > 1 for r in torque["steady"]["ratio"])   # the drives' own losses come on top
    # counted, they are the steady torque within 10 % (the modules share the weight 31/39/30 %,
    # the need is for equal shares)
    assert torque["steady"]["ratio_with_losses"] == pytest.approx([1.0] * 6, abs=0.10)


def test_vertical_slip_reports_its_slip_in_metres(shipped) -> None:
    run = shipped["vertical_slip"]
    slip = run["summary"]["checks"]["no_slip"]
    assert not slip["passed"] and slip["unit"] == "m" and slip["value"] > 0.5 and slip["limit"] < 0.005
    # Independently: with every contact sliding, a track's slip speed is the robot's speed
    # along the pipe minus its track speed (the lower run moves backwards on the body).
    d = read_results(run["dir"])
    t = d["time_s"]
    rel = np.abs(d["robot.ref.v"] - d["drive_M1L.v_track"])
    active = t >= slip["from_s"]
    expected = float(np.sum((rel * np.diff(t, append=t[-1]))[active]))
    assert slip["tracks"]["M1.own"]["gross_slip_m"] == pytest.approx(expected, rel=0.02)


@pytest.mark.slow
def test_a_stopped_batch_still_prints_the_runs_that_completed(tmp_path: Path) -> None:
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", "vertical_slip", "horizontal", "--workers", "1",
                             "--no-plots", "--out", str(tmp_path)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith("[2/2]"):
            break
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert any(line.startswith("vertical_slip ") and line.endswith("as expected") for line in out.splitlines())
    assert not any(line.startswith("horizontal ") for line in out.splitlines())
    assert "1 of 2 scenarios as expected (1 without a summary: stopped, failed or not run)" in out
