"""`cosim verify`: a robot and a route to springs, requirements and a verdict."""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.verify.requirements import Requirement
from cosim.verify.route import RouteError, parse_route

ROOT = Path(__file__).resolve().parents[1]


def verify(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim", "verify", *args], cwd=ROOT, capture_output=True, text=True)


def test_routes_are_read_as_their_names_say():
    up = parse_route("vertical", 0.1, 0.45)
    assert up.pipe["direction_deg"] == 90 and up.pipe["diameter"] == 0.1 and not up.elbow
    assert [math.degrees(a) for a in parse_route("inclined:30", 0.1, 0.4).straight_inclinations()] == \
        pytest.approx([30.0])
    e = parse_route("elbow:h2v:0.09", 0.075, 0.7)
    assert e.elbow and e.zigzag_side == "inner" and e.pipe["segment"][1] == \
        {"type": "elbow", "angle_deg": 90.0, "inner_wall_radius": 0.09}
    assert [round(math.degrees(a)) for a in e.straight_inclinations()] == [0, 90]
    for bad, needle in (("inclined:95", "-90 to 90"), ("inclined:up", "inclination in degrees"),
                        ("elbow:v2x:0.06", "elbow:v2h:INNER_RC"), ("elbow:v2h:-1", "> 0 m"),
                        ("spiral", "unknown route"), ("missing.toml", "no such file")):
        with pytest.raises(RouteError, match=needle):
            parse_route(bad, 0.1, 0.45)


def test_a_requirement_judges_the_worse_of_need_and_measured():
    r = Requirement("drive_torque", 0.088, 0.095, 0.1, "N m", "<=", "tau_max")
    assert r.passed and r.value == 0.095 and r.margin == pytest.approx(0.05)
    assert not Requirement("x", 0.09, 0.11, 0.1, "N m", "<=", "s").passed
    assert not Requirement("climbs", None, 0.4, 0.7, "m", ">=", "s").passed
    stall = Requirement("elbow_passage", math.inf, None, 0.45, "", "<=", "s")
    assert not stall.passed and stall.to_dict()["need"] is None and stall.margin is None


@pytest.mark.parametrize("args, needle", [
    (["--route", "vertical", "--pipe-diameter", "0.1", "--mu", "-1"], "--mu -1: allowed (0, 2]"),
    (["--route", "spiral", "--pipe-diameter", "0.1", "--mu", "0.5"], "unknown route"),
    (["no_robot.toml", "--route", "vertical", "--pipe-diameter", "0.1", "--mu", "0.5"], "no such config file"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle, tmp_path):
    out = verify(*args, "--out", str(tmp_path / "o"))
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(err) == 1 and needle in err[0], out.stderr
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_vertical_route_designs_cosimulates_and_passes(tmp_path):
    out = verify("--pipe-diameter", "0.1", "--mu", "0.45", "--route", "vertical", "--json", "--out", str(tmp_path))
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr
    doc = json.loads(out.stdout)
    assert doc["verdict"] == {"climbs": True, "first_failed": None,
                              "text": "the design climbs the route vertical: every requirement holds"}
    reqs = {r["name"]: r for r in doc["requirements"]}
    assert all(set(r) >= {"name", "need", "measured", "limit", "margin", "passed", "source"} for r in reqs.values())
    assert all(r["passed"] for r in reqs.values())
    for name in ("springs_hold_straight", "drive_torque", "no_slip (creep)", "no_slip (operating)",
                 "climbs (operating)", "can_bus_within_design (operating)", "DriveMotor.velocity_phase_margin"):
        assert name in reqs
    # the drives' need with their losses is the co-simulated steady torque within 10 %
    torque = reqs["drive_torque"]
    assert torque["need"] == pytest.approx(torque["measured"], rel=0.10)
    assert doc["springs"]["mu_needed_equal_sharing"] == pytest.approx(0.45 * 0.8, rel=1e-4)
    assert json.loads((tmp_path / "verify.json").read_text()) == doc


@pytest.mark.slow
def test_springs_verified_for_an_inclined_route_climb_a_scenario_written_by_hand(tmp_path):
    out = verify("--pipe-diameter", "0.1", "--mu", "0.45", "--route", "inclined:45", "--json", "--out",
                 str(tmp_path / "v"))
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr
    s = json.loads(out.stdout)["springs"]
    k = ", ".join(f"{x:.12g}" for x in s["stiffness_Nm_per_deg"])
    q = ", ".join(f"{x:.12g}" for x in s["preload_deg"])
    scn = tmp_path / "inclined45.toml"
    scn.write_text(f"""[scenario]
duration_s = 2.5
[pipe]
direction_deg = 45.0
diameter = 0.1
mu = 0.45
[[pipe.segment]]
type = "straight"
length = 2.0
[robot]
start_s = 0.6
[gait]
speed_m_s = 0.3
start_s = 0.5
ramp_s = 0.5
[springs]
stiffness_Nm_per_deg = [{k}]
preload_deg = [{q}]
""")
    run = subprocess.run([sys.executable, "-m", "cosim", "run", str(scn), "--out", str(tmp_path / "r"), "--no-plots"],
                         cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    checks = json.loads((tmp_path / "r" / "summary.json").read_text())["checks"]
    assert checks["no_slip"]["passed"] and checks["climbs"]["passed"]


@pytest.mark.slow
def test_a_sharp_elbow_fails_and_names_its_first_failed_requirement(tmp_path):
    out = verify("--pipe-diameter", "0.1", "--mu", "0.45", "--route", "elbow:v2h:0.06", "--out", str(tmp_path))
    assert out.returncode == 1, out.stderr
    doc = json.loads((tmp_path / "verify.json").read_text())
    # the SEAs at their folds: the passage's holding torque is what the creeping robot's SEAs deliver
    sea = next(r for r in doc["requirements"] if r["name"] == "sea_hinge_torque_elbow")
    assert sea["passed"] and sea["need"] == pytest.approx(sea["measured"], rel=0.10)
    last = out.stdout.strip().splitlines()[-1]
    assert last == "the design does not climb the route elbow:v2h:0.06: first failed requirement elbow_passage"
    assert any(line.startswith("FAIL  elbow_passage") and "stalls" in line for line in out.stdout.splitlines())


def test_the_documented_defaults_are_the_codes():
    from cosim.design.params import DEFAULT_CRAWL_SPEED, DEFAULT_DESIGN_MU
    from cosim.verify import CREEP_SPEED, DESIGN_MARGIN, SETTLE_S

    doc = " ".join((ROOT / "docs" / "verify.md").read_text().split())
    for text in (f"{100 * DESIGN_MARGIN:.0f} % less friction", f"creep speed {CREEP_SPEED:g} m/s",
                 f"settles for {SETTLE_S:g} s", f"design mu {DEFAULT_DESIGN_MU:g}",
                 f"crawl speed {DEFAULT_CRAWL_SPEED:g} m/s"):
        assert text in doc, text
