"""Scenario files: validation errors that say what is wrong, every shipped scenario
assembles into a valid co-simulation, and a short run is deterministic."""
from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from cosim import scenario as S
from cosim.assembly import build
from cosim.master import Master, read_results

BASE = tomllib.loads((S.SCENARIO_DIR / "vertical_acrylic.toml").read_text())


def _bad(mutate) -> str:
    doc = copy.deepcopy(BASE)
    mutate(doc)
    with pytest.raises(S.ScenarioError) as info:
        S.parse(doc, Path("x.toml"))
    return str(info.value)


def test_unknown_key_gets_did_you_mean() -> None:
    msg = _bad(lambda d: d["gait"].update(sped_m_s=0.4))
    assert "x.toml: [gait] sped_m_s: unknown key (did you mean 'speed_m_s'?)" == msg


def test_out_of_range_and_wrong_type() -> None:
    assert "outside the allowed range [0.01, 20]" in _bad(lambda d: d["scenario"].update(step_ms=50))
    assert "must be a number" in _bad(lambda d: d["gait"].update(speed_m_s="fast"))
    assert "not one of rigid, foldable" in _bad(lambda d: d["robot"].update(modules="soft"))


def test_a_pipe_error_names_the_file_and_the_segment() -> None:
    from cosim.pipe import PipeSpecError

    doc = copy.deepcopy(BASE)
    doc["pipe"]["segment"][0]["lenght"] = doc["pipe"]["segment"][0].pop("length")
    with pytest.raises(PipeSpecError) as info:
        build(S.parse(doc, Path("x.toml")))
    msg = "x.toml: pipe.segment[0] (straight): lenght: unknown key (did you mean 'length'?)"
    assert str(info.value).startswith(msg)


def test_unknown_section_missing_duration_and_pipe() -> None:
    assert "unknown section [gate] (did you mean 'gait'?)" in _bad(lambda d: d.update(gate={}))
    assert "duration_s is required" in _bad(lambda d: d["scenario"].pop("duration_s"))
    assert "the [pipe] table is required" in _bad(lambda d: d.pop("pipe"))


def test_malformed_toml_and_unknown_scenario(tmp_path: Path) -> None:
    f = tmp_path / "broken.toml"
    f.write_text("[scenario\nduration_s = 1")
    with pytest.raises(S.ScenarioError, match="not valid TOML"):
        S.load(f)
    with pytest.raises(S.ScenarioError, match="did you mean 'vertical_slip'"):
        S.load("vertical_slp")


def test_non_physical_geometry_is_rejected() -> None:
    doc = copy.deepcopy(BASE)
    doc["pipe"]["diameter"] = 0.045  # smaller than the 50 mm modules
    with pytest.raises(ValueError, match="must exceed the module diameter"):
        build(S.parse(doc, Path("x.toml")))


@pytest.mark.parametrize("name", S.all_scenarios())
def test_shipped_scenarios_assemble(name: str) -> None:
    asm = build(S.load(name))
    with Master(asm.components, asm.connections, fixed_inputs=asm.fixed_inputs, host=asm.host) as m:
        assert m.unconnected_inputs == [] or all(i in asm.fixed_inputs for i in m.unconnected_inputs)
    assert len(asm.drive_names) == 6 and len(asm.roll_names) == 3


def test_short_run_is_bit_identical(tmp_path: Path) -> None:
    from cosim.run import run_scenario

    doc = copy.deepcopy(BASE)
    doc["scenario"]["duration_s"] = 0.3
    runs = []
    for k in range(2):
        s = run_scenario(S.parse(doc, Path("short.toml")), tmp_path / str(k), tqdm=False, plots=False)
        runs.append(read_results(tmp_path / str(k)))
        assert s["sim_time_s"] == pytest.approx(0.3)
    for key in runs[0]:
        assert runs[0][key].tobytes() == runs[1][key].tobytes(), key


def test_mirrored_pipe_is_the_mirror_image() -> None:
    from cosim.assembly import mirrored_pipe, wants_mirror
    from cosim.pipe import network_from_dict

    scn = S.load("elbow90_v2h")
    a = network_from_dict(scn.pipe)
    b = network_from_dict(mirrored_pipe(scn.pipe))
    s = np.linspace(0, a.total_length, 50)
    pa, pb = a.point(s), b.point(s)
    np.testing.assert_allclose(pb[:, 0], -pa[:, 0], atol=1e-12)
    np.testing.assert_allclose(pb[:, 1], pa[:, 1], atol=1e-12)
    np.testing.assert_allclose(b.curvature(s), -a.curvature(s), atol=1e-12)
    assert wants_mirror(scn)                       # right turn, M1/M3 to the inner wall
    assert not wants_mirror(S.load("elbow90_h2v"))  # left turn: already on the inner wall


def test_fmu_substep_of_the_cosimulation_is_accurate(tmp_path: Path) -> None:
    """The actuator FMUs' RK4 substep used in the scenarios against a 2.5x finer one."""
    from cosim.assembly import FMU_SUBSTEP_S
    from cosim.run import run_scenario

    runs = {}
    for h in (FMU_SUBSTEP_S, 1e-4):
        doc = copy.deepcopy(BASE)
        doc["scenario"]["duration_s"] = 0.8
        doc["actuators"] = {k: {"solver_max_step": h} for k in ("DriveMotor", "RollMotor")}
        run_scenario(S.parse(doc, Path("h.toml")), tmp_path / str(h), tqdm=False, plots=False)
        runs[h] = read_results(tmp_path / str(h))
    a, b = runs[FMU_SUBSTEP_S], runs[1e-4]
    for key in ("drive_M1L.tau_out", "drive_M2L.i", "robot.M2.c2.own.N", "robot.ref.s"):
        span = np.ptp(b[key])
        assert np.max(np.abs(a[key] - b[key])) <= 5e-3 * span, key


def test_cli_rejects_a_bad_scenario_without_traceback(tmp_path: Path) -> None:
    import subprocess
    import sys

    bad = tmp_path / "bad.toml"
    bad.write_text((S.SCENARIO_DIR / "horizontal.toml").read_text().replace("speed_m_s", "sped_m_s"))
    for arg, text in ((str(bad), "[gait] sped_m_s: unknown key (did you mean 'speed_m_s'?)"),
                      ("vertical_acrylc", "did you mean 'vertical_acrylic'?")):
        proc = subprocess.run([sys.executable, "-m", "cosim", "run", arg, "--out", str(tmp_path / "o")],
                              capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        assert text in proc.stderr and "Traceback" not in proc.stderr


def test_scenario_over_the_can_bus(tmp_path: Path) -> None:
    """With [can] enabled every setpoint reaches the FMUs through the emulated bus: the
    robot climbs as without it (the host then acts one control cycle later), the bus load
    is as predicted, and the frame log decodes with the DBC."""
    import subprocess
    import sys

    from cosim.run import run_scenario

    runs = {}
    for can in (False, True):
        doc = copy.deepcopy(BASE)
        doc["scenario"]["duration_s"] = 1.0
        doc["can"] = {"enabled": can}
        runs[can] = run_scenario(S.parse(doc, Path("c.toml")), tmp_path / str(can), tqdm=False, plots=False)
    assert runs[True]["distance_m"] == pytest.approx(runs[False]["distance_m"], rel=0.05)
    bus = runs[True]["can"]["buses"][0]
    assert bus["load"] == pytest.approx(bus["load_predicted"], rel=0.03) and bus["lost_frames"] == 0
    log = tmp_path / "True" / "can.log"
    lines = log.read_text().splitlines()
    tpdo = [ln for ln in lines if " can0 18" in ln][:5]
    proc = subprocess.run([sys.executable, "-m", "cantools", "decode", "can_bus/cocrip.dbc"],
                          input="\n".join(tpdo), capture_output=True, text=True,
                          cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == 0 and proc.stdout.count("TPDO1_") == len(tpdo), proc.stdout


def _glossy(sharing: str, duration: float = 1.0) -> S.Scenario:
    doc = tomllib.loads((S.SCENARIO_DIR / "vertical_glossy.toml").read_text())
    doc["scenario"]["duration_s"] = duration
    doc["springs"] = {"sharing": sharing}
    return S.parse(doc, Path(f"glossy_{sharing}.toml"))


@pytest.mark.parametrize("sharing", ["equal", "optimal"])
def test_slip_on_glossy_paper_is_what_the_quasi_static_model_predicts(sharing: str, tmp_path: Path) -> None:
    """Two models, one answer: the dynamic run slips exactly when the fixed-spring LP with
    equal traction sharing needs more friction than the wall has."""
    from cosim.run import run_scenario

    s = run_scenario(_glossy(sharing), tmp_path, tqdm=False, plots=False)
    slip = s["checks"]["no_slip"]
    qs = slip["quasi_static"]
    assert qs["pipe_mu"] == 0.55 and qs["predicts_slip"] == (sharing == "optimal")
    assert slip["passed"] == (not qs["predicts_slip"])


def test_identical_drives_share_the_weight_about_equally(tmp_path: Path) -> None:
    """At rest (before the gait starts) each module carries about a third of the traction:
    the assumption behind the equal-sharing spring design (within +-20 % of a third)."""
    from cosim.run import run_scenario

    run_scenario(_glossy("equal", 0.1), tmp_path, tqdm=False, plots=False)
    d = read_results(tmp_path)
    last = slice(-20, None)    # the last 20 ms before crawling starts
    F = np.array([sum(np.mean(d[f"robot.M{i}.c{k}.own.F"][last]) for k in (1, 2, 3)) for i in (1, 2, 3)])
    share = F / F.sum()
    assert np.all(np.abs(share - 1 / 3) < 1 / 15), share


def test_traffic_logs_on_request_hold_the_same_frames(tmp_path: Path) -> None:
    import can

    from cosim.run import run_scenario

    doc = copy.deepcopy(BASE)
    doc["scenario"]["duration_s"] = 0.1
    doc["can"] = {"logs": ["asc", "blf"]}
    run_scenario(S.parse(doc, Path("logs.toml")), tmp_path, tqdm=False, plots=False)
    frames = {ext: [(m.arbitration_id, bytes(m.data)) for m in can.LogReader(tmp_path / f"can.{ext}")]
              for ext in ("log", "asc", "blf")}
    assert len(frames["log"]) > 100
    assert frames["asc"] == frames["log"] and frames["blf"] == frames["log"]
    bad = copy.deepcopy(BASE)
    bad["can"] = {"logs": ["csv"]}
    with pytest.raises(S.ScenarioError, match="'csv' is not one of asc, blf"):
        S.parse(bad, Path("x.toml"))


def test_interpolating_drives_remove_the_setpoint_staircase_ringing(tmp_path: Path) -> None:
    """The 100 Hz velocity staircase of the ramp rings through the contacts; drives that
    ramp to each setpoint over the control period (CiA 402 interpolation) remove most of it,
    and climb the same."""
    from cosim.run import run_scenario

    ptp, dist = {}, {}
    for interp in (False, True):
        doc = copy.deepcopy(BASE)
        doc["scenario"]["duration_s"] = 0.5
        doc["can"] = {"interpolate": interp}
        s = run_scenario(S.parse(doc, Path("i.toml")), tmp_path / str(interp), tqdm=False, plots=False)
        d = read_results(tmp_path / str(interp))
        ramp = (d["time_s"] > 0.2) & (d["time_s"] < 0.45)
        ptp[interp] = float(np.ptp(d["robot.M1.c1.own.N"][ramp]))
        dist[interp] = s["distance_m"]
    assert ptp[False] > 0.05                     # the ringing is there (N about 1 N) ...
    assert ptp[True] < ptp[False] / 4            # ... and interpolation takes most of it out
    assert dist[True] == pytest.approx(dist[False], abs=0.01)   # one control period of lag at most


def test_declared_connections_replace_the_assembly_wiring_and_are_checked() -> None:
    doc = copy.deepcopy(BASE)
    doc["connections"] = ["drive_M1L.v_track -> robot.M1.right.v_track"]  # one drive moves both tracks
    asm = build(S.parse(doc, Path("c.toml")))
    feeding = [src for src, dst in asm.connections if dst == "robot.M1.right.v_track"]
    assert feeding == ["drive_M1L.v_track"]
    with Master(asm.components, asm.connections, fixed_inputs=asm.fixed_inputs, host=asm.host) as m:
        assert m.wiring is not None
    for bad, message in (("drive_M1L.w_out -> drive_M1R.tau_load", "unit mismatch"),
                         ("drive_M1L.w_ot -> robot.M1.left.v_track", "did you mean 'w_out'"),
                         ("drive_M1L.w_out => robot.M1.left.v_track", "must read")):
        doc["connections"] = [bad]
        with pytest.raises(S.ScenarioError, match=message):
            build(S.parse(doc, Path("c.toml")))


def test_the_scenario_format_document_is_generated_from_the_schema() -> None:
    """docs/scenarios.md is what the definitions give (`python -m cosim.scenario_docs`), and
    it names every key the loader knows, with its unit."""
    from cosim import scenario_docs

    text = scenario_docs.markdown()
    assert scenario_docs.OUT.read_text() == text, "run: python -m cosim.scenario_docs"
    for section, keys in S.SCHEMA.items():
        block = text.split(f"\n## [{section}]\n", 1)[1].split("\n## ", 1)[0]
        for name, key in keys.items():
            row = next(line for line in block.splitlines() if line.startswith(f"| `{name}` |"))
            assert f"| {key.unit or '-'} |" in row, row
    assert "| `tau_max` |" in text and "| `delay_us` |" in text and "| `centreline_radius` |" in text


def test_contact_stiffness_reaches_the_robot_and_its_statics() -> None:
    """[robot] contact_stiffness: the robot model's contacts, and the statics the contact
    forces are checked against (a stiffer wall sinks the clamped contacts less)."""
    from cosim.run import crawl_reference

    doc = copy.deepcopy(BASE)
    doc["robot"]["contact_stiffness"] = 5.0e5
    stiff = build(S.parse(doc, Path("stiff.toml")))
    assert stiff.robot.robot.dyn.contact_stiffness == 5.0e5
    pipe = (0.075, math.pi / 2, 0.7)
    soft = crawl_reference(build(S.parse(copy.deepcopy(BASE), Path("soft.toml"))))(pipe, None)
    hard = crawl_reference(stiff)(pipe, None)
    assert soft.ok and hard.ok
    # the forces hardly move (the clamping is set by the springs), the contacts sink less
    assert hard.module_normal == pytest.approx(soft.module_normal, rel=0.02)
    doc["robot"]["contact_stiffness"] = 1.0
    with pytest.raises(S.ScenarioError, match="contact_stiffness"):
        S.parse(doc, Path("bad.toml"))
