"""One set of conventions across the design tool and the scenarios: the pipe's inclination
(0 horizontal, 90 climbing up), M1/M3's wall named upper or lower in both, the radii
named for what they are, and the same defaults. Springs carried from the design tool
into a scenario need there the mu they were designed for."""
from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from cosim import scenario as S
from cosim.design.config import Settings
from cosim.design.errors import ParameterError
from cosim.design.model import gravity_angle, pipe_inclination
from cosim.design.params import DEFAULT_DESIGN_MU, DEFAULT_SHARING

ROOT = Path(__file__).resolve().parents[1]


def design(*args: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "cosim", "design", "vertical", "--json", *args], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def scenario_text(d: dict, direction_deg: float, side: str, mu: float, modules: str = "rigid") -> str:
    k = ", ".join(f"{x:.12g}" for x in d["stiffness_Nm_per_deg"])
    q = ", ".join(f"{x:.12g}" for x in d["preload_deg"])
    return f"""[scenario]
duration_s = 2.5
[pipe]
direction_deg = {direction_deg}
diameter = {d["pipe_diameter_m"]}
mu = {mu}
[[pipe.segment]]
type = "straight"
length = 2.0
[robot]
start_s = 0.6
modules = "{modules}"
zigzag_side = "{side}"
[gait]
speed_m_s = 0.3
[can]
enabled = false
[springs]
stiffness_Nm_per_deg = [{k}]
preload_deg = [{q}]
"""


def needs(tmp_path: Path, text: str) -> dict:
    """What the scenario's summary says the springs need where the robot starts."""
    from cosim.assembly import build
    from cosim.run import quasi_static_slip

    path = tmp_path / "s.toml"
    path.write_text(text)
    q = quasi_static_slip(build(S.load(str(path))))
    assert q is not None
    return q


def test_the_inclination_and_the_side_are_one_convention():
    for inc_deg in (-90, -30, 0, 45, 90):
        for side in ("upper", "lower"):
            inc, back = pipe_inclination(gravity_angle(math.radians(inc_deg), side))
            assert math.degrees(inc) == pytest.approx(inc_deg, abs=1e-9)
            assert back == (None if abs(inc_deg) == 90 else side)
    with pytest.raises(ParameterError, match=r"\[-90, 90\] deg"):
        gravity_angle(math.radians(135), "upper")
    # the same defaults in the design tool and a scenario
    scn = S.parse({"scenario": {"duration_s": 1.0}, "pipe": {"segment": [{"type": "straight", "length": 1.0,
                                                                            "diameter": 0.075, "mu": 0.5}]}})
    assert Settings().zigzag_side == scn.robot.zigzag_side == "upper"
    assert Settings().mu == scn.springs.design_mu == DEFAULT_DESIGN_MU
    assert scn.springs.sharing == DEFAULT_SHARING == "equal"


@pytest.mark.parametrize("inclination_deg, side", [(45.0, "upper"), (45.0, "lower"), (20.0, "lower")])
def test_springs_from_the_design_tool_need_their_design_mu_in_the_scenario(tmp_path, inclination_deg, side):
    """Minimum-torque springs have no margin at their design mu: in a scenario of the same
    inclination and side their friction need is that mu; on the other side it differs."""
    d = design("--inclination-deg", str(inclination_deg), "--zigzag-side", side, "--mu", "0.45")
    assert d["inclination_deg"] == pytest.approx(inclination_deg) and d["zigzag_side"] == side
    same = needs(tmp_path, scenario_text(d, inclination_deg, side, 0.5))
    assert same["inclination_deg"] == pytest.approx(inclination_deg) and same["zigzag_side"] == side
    assert same["mu_needed_equal_sharing"] == pytest.approx(0.45, abs=1e-4)
    other = needs(tmp_path, scenario_text(d, inclination_deg, "lower" if side == "upper" else "upper", 0.5))
    need = other["mu_needed_equal_sharing"]                        # None: no mu holds them there
    assert need is None or abs(need - 0.45) > 0.05


def test_a_pipe_starting_leftward_has_its_upper_wall_on_the_right():
    from cosim.assembly import wall_side

    def side(direction_deg: float, zigzag: str) -> str:
        return wall_side(S.parse({"scenario": {"duration_s": 1.0}, "robot": {"zigzag_side": zigzag},
                                  "pipe": {"direction_deg": direction_deg, "segment": [
                                      {"type": "straight", "length": 1.0, "diameter": 0.075, "mu": 0.5}]}}))
    assert [side(45, "upper"), side(45, "lower"), side(135, "upper"), side(135, "lower")] == \
        ["left", "right", "right", "left"]
    assert side(135, "left") == "left"


@pytest.mark.slow
def test_springs_designed_for_an_inclined_pipe_climb_it_without_slipping(tmp_path):
    d = design("--inclination-deg", "45", "--mu", "0.45")       # the default side, as the scenario's
    path = tmp_path / "inclined45.toml"
    path.write_text(scenario_text(d, 45.0, "upper", 0.5, modules="foldable").replace('zigzag_side = "upper"\n', ""))
    out = subprocess.run([sys.executable, "-m", "cosim", "run", str(path), "--out", str(tmp_path / "r"), "--no-plots"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    checks = json.loads((tmp_path / "r" / "summary.json").read_text())["checks"]
    assert checks["no_slip"]["passed"] and checks["climbs"]["passed"]
    assert checks["no_slip"]["quasi_static"]["zigzag_side"] == "upper"


def test_the_old_radius_names_are_refused_with_what_replaced_them(tmp_path):
    text = (S.SCENARIO_DIR / "elbow90_v2h.toml").read_text().replace("inner_wall_radius = 0.060",
                                                                     "bend_radius = 0.0975")
    path = tmp_path / "old.toml"
    path.write_text(text)
    out = subprocess.run([sys.executable, "-m", "cosim", "run", str(path), "--out", str(tmp_path / "r")], cwd=ROOT,
                         capture_output=True, text=True)
    err = out.stderr.strip().splitlines()
    assert out.returncode == 2 and "bend_radius: this key is now centreline_radius" in err[-1]
    out = subprocess.run([sys.executable, "-m", "cosim", "design", "bend", "--bend-radius", "0.06"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 2 and "--bend-radius is now --inner-wall-radius" in out.stderr


def test_a_scenario_takes_the_design_tools_robot_file(tmp_path):
    (tmp_path / "heavy.toml").write_text("[robot]\nmodule_mass = 0.2\nlink_length = 0.07\n")
    text = (S.SCENARIO_DIR / "vertical_acrylic.toml").read_text().replace("[robot]\n", '[robot]\ndefinition = '
                                                                           '"heavy.toml"\n', 1)
    path = tmp_path / "heavy_climb.toml"
    path.write_text(text)
    scn = S.load(str(path))
    assert scn.robot_params.module_mass == 0.2 and scn.robot_params.link_length == 0.07
    from cosim.assembly import build
    asm = build(scn)
    assert asm.params.module_mass == 0.2 and asm.params.pipe_diameter == 0.075
    # the design tool reads the same file and designs the same springs
    d = design("--config", str(tmp_path / "heavy.toml"), "--mu", "0.5")
    assert [k * 180 / math.pi for k in d["stiffness_Nm_per_deg"]] == pytest.approx(asm.springs.stiffness)
    for body, needle in (("[robot]\nmodul_mass = 1\n", "unknown key (did you mean 'module_mass'?)"),
                         ("[robot]\nmodule_mass = 0.2\n[design]\nmu = 0.5\n", "a robot definition holds [robot] only")):
        (tmp_path / "heavy.toml").write_text(body)
        with pytest.raises(S.ScenarioError, match=re.escape(needle)):
            S.load(str(path))
