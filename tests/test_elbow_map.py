"""The elbow map: which elbow a scenario holds, the spring ratio it varies, and a small map
run through the sweep machinery with both models' answers and their agreement."""
import json
import math
import tomllib

import pytest

from cosim import scenario as S
from cosim.__main__ import main
from cosim.assembly import build, straight_length
from cosim.design import RobotParams
from cosim.tuning.elbow_map import TIME_MARGIN, TRAVEL_MARGIN, _elbow_direction, at_speed, elbow_case, points
from cosim.tuning.study import StudyError


def test_shipped_elbows_are_read_as_the_paper_names_them():
    v2h, h2v = S.load("elbow90_v2h"), S.load("elbow90_h2v")
    a, b = elbow_case(v2h), elbow_case(h2v)
    assert (a.direction, a.side, b.direction, b.side) == ("v2h-up", "inner", "h2v-up", "inner")
    assert a.inner_wall_radius == pytest.approx(0.06) and a.mu == pytest.approx(0.7)
    # the whole robot leaves the arc: from the start past the elbow's exit by its length
    arc = (0.06 + 0.075 / 2) * math.pi / 2
    assert a.required == pytest.approx(0.7 + arc - 0.6 + straight_length(RobotParams()))


@pytest.mark.parametrize("heading, turn, name", [(90, -90, "v2h-up"), (90, 90, "v2h-up"), (0, 90, "h2v-up"),
                                                  (180, -90, "h2v-up"), (-90, 90, "v2h-down"), (0, -90, "h2v-down")])
def test_direction_of_an_elbow(heading, turn, name):
    assert _elbow_direction(math.radians(heading), math.radians(turn)) == name


def test_other_elbows_are_refused():
    for heading, turn in ((90, 45), (45, 90)):
        with pytest.raises(StudyError, match="90 deg elbow between a vertical and a horizontal leg"):
            _elbow_direction(math.radians(heading), math.radians(turn))


def test_moment_ratio_scales_the_middle_springs_only():
    path = S.SCENARIO_DIR / "elbow90_v2h.toml"
    doc = tomllib.loads(path.read_text())
    base = build(S.parse(doc, path)).springs.stiffness
    k = build(S.parse({**doc, "springs": {"moment_ratio": 1.5}}, path)).springs.stiffness
    assert k[0] == base[0] and k[3] == base[3]
    assert k[1] == pytest.approx(1.5 * base[1]) and k[2] == pytest.approx(1.5 * base[2])
    with pytest.raises(S.ScenarioError, match="moment_ratio"):
        S.parse({**doc, "springs": {"moment_ratio": 0.0}}, path)


def test_each_run_lasts_as_long_as_its_speed_needs():
    scn = S.load("elbow90_v2h")
    case = elbow_case(scn)
    for v in (0.3, 0.0125):
        s = at_speed(scn.replace("gait", speed_m_s=v), case)
        assert s.gait.stop_after_m == pytest.approx(case.required + TRAVEL_MARGIN)
        assert s.duration_s == pytest.approx(TIME_MARGIN * (case.required + TRAVEL_MARGIN) / v + 2 * s.gait.ramp_s
                                             + s.gait.start_s)


def test_agreement_is_the_creep_speeds_and_halving_it_is_counted():
    base = {"status": "ok", "scenario": "x", "direction": "v2h-up", "required_m": 1.0, "springs.moment_ratio": 1.0,
            "pipe.mu": 0.7}
    rows, k = [], 0
    # four elbows; at 0.3 m/s all pass, at the creep speed two stall, at half of it three
    cases = [("pass", "pass", "pass", "pass"), ("pass", "stall", "stall", "stall"),
             ("pass", "stall", "stall", "pass"), ("pass", "pass", "stall", "pass")]
    for i, (fast, creep, half, qs) in enumerate(cases):
        for v, dyn in ((0.3, fast), (0.0125, creep), (0.00625, half)):
            rows.append({**base, "point": k, "Rc_m": 0.06 + 0.01 * i, "speed_m_per_s": v, "dynamic": dyn,
                         "quasi_static": qs})
            k += 1
    doc = points(rows, study=type("St", (), {"params": []})())
    assert doc["speeds_m_per_s"] == {"operating": 0.3, "creep": 0.0125, "creep_check": 0.00625}
    assert doc["agreement"] == 0.75 and doc["valid_points"] == 4
    assert doc["agreement_operating"] == 0.75
    assert doc["creep_check"] == 0.75 and doc["creep_check_points"] == 4
    assert all("speed_m_per_s" in p for p in doc["points"])


def test_a_map_study_may_not_fix_what_the_speed_sets(tmp_path, capsys):
    study = tmp_path / "fixed.toml"
    study.write_text('[study]\nscenarios = ["elbow90_v2h"]\n[overrides]\n"scenario.duration_s" = 4.5\n'
                     '[[param]]\npath = "pipe.mu"\nvalues = [0.7, 0.9]\n')
    assert main(["elbow-map", "--study", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "scenario.duration_s" in err[0] and "crawl speed" in err[0]


def test_agreement_counts_valid_points_only():
    row = {"status": "ok", "point": 0, "scenario": "x", "direction": "v2h-up", "required_m": 1.0,
           "Rc_m": 0.06, "pipe.mu": 0.7, "springs.moment_ratio": 1.0}
    rows = [{**row, "dynamic": "pass", "quasi_static": "pass"}, {**row, "dynamic": "pass", "quasi_static": "stall"},
            {**row, "dynamic": "invalid", "quasi_static": "stall"}, {"status": "error", "point": 3, "scenario": "x",
                                                                      "error": "boom"}]
    doc = points(rows, study=type("St", (), {"params": []})())
    assert doc["agreement"] == 0.5 and doc["valid_points"] == 2
    assert doc["invalid_points"] == 1 and doc["failed_points"] == 1


@pytest.mark.slow
def test_small_map_runs_through_the_sweep(tmp_path, capsys):
    study = tmp_path / "tiny.toml"
    study.write_text('''
[study]
scenarios = ["elbow90_v2h"]
[overrides]
"can.enabled" = false
[[param]]
path = "pipe.mu"
values = [0.7, 0.9]
''')
    out = tmp_path / "map"
    assert main(["elbow-map", "--study", str(study), "--out", str(out), "--json", "--workers", "2"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [p["mu"] for p in doc["points"]] == [0.7, 0.9]
    for p in doc["points"]:
        assert set(p) >= {"Rc_m", "spring_ratio", "mu", "direction", "dynamic", "quasi_static"}
        assert p["dynamic"] in ("pass", "stall") and p["quasi_static"] in ("pass", "stall")
        assert p["Rc_m"] == pytest.approx(0.06) and p["direction"] == "v2h-up"
        # the dynamic verdict is the travel against the distance the robot needs
        assert (p["dynamic"] == "pass") == (p["distance_m"] >= p["required_m"])
    agree = sum(p["dynamic"] == p["quasi_static"] for p in doc["points"]) / 2
    assert doc["agreement"] == agree
    # more friction never turns a pass into a stall
    assert not (doc["points"][0]["dynamic"] == "pass" and doc["points"][1]["dynamic"] == "stall")
    assert (out / "elbow_map.png").stat().st_size > 10_000
    assert json.loads((out / "elbow_map.json").read_text()) == doc
    # a rerun resumes from the journal: nothing runs again
    assert main(["elbow-map", "--study", str(study), "--out", str(out)]) == 0
    assert "0 run now, 2 from the journal" in capsys.readouterr().out


def test_submodules_can_touch_along_a_contact_line():
    from cosim.robot.bodies import Layout
    from cosim.robot.params import DynamicsParams, RobotParameterError

    lay = Layout.build("foldable", 3, submodule_contacts=2)
    assert lay.nc == 18 and lay.contact_names[:2] == ("M1.1.c1", "M1.1.c2")
    assert lay.contact_frac[:2] == (0.25, 0.75) and lay.contact_body[0] == lay.contact_body[1]
    # n submodules with c contacts touch where n c equal submodules of one contact would
    fine = Layout.build("foldable", 6)
    frac = [(lay.contact_body[i] % 4 + f) / 3 for i, f in enumerate(lay.contact_frac[:6])]
    assert frac == pytest.approx([(k + 0.5) / 6 for k in range(6)])
    assert fine.nc == lay.nc
    with pytest.raises(RobotParameterError, match="submodule_contacts"):
        DynamicsParams(submodule_contacts=0)
    path = S.SCENARIO_DIR / "elbow90_v2h.toml"
    doc = tomllib.loads(path.read_text())
    with pytest.raises(S.ScenarioError, match="submodule_contacts"):
        S.parse({**doc, "robot": {**doc["robot"], "submodule_contacts": 4}}, path)


@pytest.mark.slow
def test_a_contact_line_per_submodule_moves_both_models_alike(tmp_path):
    """elbow90_v2h at mu 0.9, creeping: whether the robot gets through depends on how a
    submodule touches its wall (one contact, or three along it), and the co-simulation and
    the posture-solving passage answer alike for each (docs/cosim.md)."""
    from cosim.tuning.elbow_map import elbow_runner

    path = S.SCENARIO_DIR / "elbow90_v2h.toml"
    doc = tomllib.loads(path.read_text())
    d = {**doc, "robot": {**doc["robot"], "submodule_contacts": 3}, "can": {"enabled": False},
         "pipe": {**doc["pipe"], "mu": 0.9}, "gait": {**doc["gait"], "speed_m_s": 0.0125}}
    line = elbow_runner(S.parse(d, path), tmp_path / "line")["figures"]
    one = elbow_runner(S.parse({**d, "robot": doc["robot"]}, path), tmp_path / "one")["figures"]
    # one contact: both stall (the creep-speed map's point); three: both get through, the
    # passage needing less friction than the wall's
    assert one["dynamic"] == one["quasi_static"] == "stall"
    assert line["dynamic"] == line["quasi_static"] == "pass" and line["qs_mu_needed"] < 0.9


def test_a_study_without_an_elbow_is_refused_before_it_runs(tmp_path, capsys):
    study = tmp_path / "straight.toml"
    study.write_text('[study]\nscenarios = ["vertical_acrylic"]\n[[param]]\npath = "pipe.mu"\nvalues = [0.7, 0.9]\n')
    assert main(["elbow-map", "--study", str(study), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "vertical_acrylic" in err[0] and "elbow segment" in err[0]
    assert not (tmp_path / "out").exists()
