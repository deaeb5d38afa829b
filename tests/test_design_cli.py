"""`python -m cosim design ...`: JSON outputs, tables, config files and clear errors."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cosim.__main__ import main
from cosim.design import RobotParams, friction_limit, vertical_design

ROOT = Path(__file__).resolve().parents[1]


def run(capsys, *args):
    code = main(["design", *args])
    out, err = capsys.readouterr()
    return code, out, err


def run_json(capsys, *args):
    code, out, err = run(capsys, *args, "--json")
    assert code == 0, err
    return json.loads(out)


def test_vertical_json_keys_and_values(capsys):
    d = run_json(capsys, "vertical", "--pipe-diameter", "0.075", "--mu", "0.7")
    for key in ("theta1_deg", "theta2_deg", "joint_torques_Nm", "stiffness_Nm_per_deg",
                "preload_deg", "normal_forces_N", "friction_forces_N", "objective"):
        assert key in d
    assert len(d["joint_torques_Nm"]) == len(d["stiffness_Nm_per_deg"]) == 4
    # the command's default split is the co-simulation's drives' (equal), the API's the paper's LP
    assert d["traction_sharing"] == "equal" and d["inclination_deg"] == 90 and d["zigzag_side"] is None
    api = vertical_design(RobotParams(pipe_diameter=0.075), 0.7, sharing="equal")
    assert d["theta2_deg"] == pytest.approx(math.degrees(api.theta2))
    assert d["stiffness_Nm_per_deg"] == pytest.approx(
        [k * math.pi / 180 for k in api.stiffness])
    assert d["objective"] == pytest.approx(sum(abs(t) for t in d["joint_torques_Nm"]))


def test_bend_json_and_plot(capsys, tmp_path):
    png = tmp_path / "k.png"
    d = run_json(capsys, "bend", "--pipe-diameter", "0.075", "--inner-wall-radius", "0.07",
                 "--steps", "72", "--plot", str(png))
    assert len(d["phi_deg"]) == 72 and np.shape(d["stiffness_Nm_per_deg"]) == (72, 4)
    assert len(d["selected_stiffness_Nm_per_deg"]) == len(d["worst_phi_deg"]) == 4
    assert all(0 <= p <= 150 for p in d["worst_phi_deg"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_mu_lim_json(capsys):
    d = run_json(capsys, "mu-lim", "--pipe-diameter", "0.075", "--mu", "0.5")
    fl = friction_limit(RobotParams(), 0.5)
    assert d["mu_lim"] == pytest.approx(fl.mu_lim) == pytest.approx(0.5)
    assert len(d["paper_model"]["ratios"]) == 3 and d["paper_model"]["contacts_per_module"] == 1
    assert d["submodule_contacts"]["mu_lim"] == pytest.approx(fl.submodules.mu)
    assert d["max_normal_reading"]["mu"] == pytest.approx(1.0)     # the cap, under its own name
    printed = d["paper_printed_springs"]
    assert printed["mu_lim"] is None and printed["paper_model"]["equilibrium_residual"] > 1e-3
    assert 0.3 < printed["submodule_contacts"]["mu_lim"] < 0.7


def test_tables_without_json(capsys):
    code, out, _ = run(capsys, "vertical")
    assert code == 0 and "theta1 = 114.62 deg" in out and "k [N m/deg]" in out
    code, out, _ = run(capsys, "bend", "--steps", "36")
    assert code == 0 and "worst phi" in out
    code, out, _ = run(capsys, "mu-lim")
    assert code == 0 and "mu_lim (the paper's quantity" in out and "no equilibrium of the one-contact model" in out


def test_toml_config_and_command_line_precedence(capsys, tmp_path):
    cfg = tmp_path / "robot.toml"
    cfg.write_text("[robot]\npipe_diameter = 0.09\nmodule_mass = 0.2\n"
                   "[design]\nmu = 0.5\n")
    d = run_json(capsys, "vertical", "--config", str(cfg))
    assert d["mu"] == 0.5 and d["pipe_diameter_m"] == 0.09
    ref = vertical_design(RobotParams(pipe_diameter=0.09, module_mass=0.2), 0.5, sharing="equal")
    assert d["joint_torques_Nm"] == pytest.approx(ref.joint_torques)
    d = run_json(capsys, "vertical", "--config", str(cfg), "--mu", "0.8")
    assert d["mu"] == 0.8 and d["pipe_diameter_m"] == 0.09


@pytest.mark.parametrize("text, needle", [
    ("[robot\npipe_diameter = 0.09\n", "malformed TOML"),
    ("[design]\nmuu = 0.5\n", "[design] muu: unknown key (did you mean 'mu'?)"),
    ("[robots]\nmodule_mass = 1\n", "[robots]: unknown table (did you mean 'robot'?)"),
    ("[robot]\nmodule_mass = 'heavy'\n", "[robot] module_mass must be a number, got 'heavy'"),
])
def test_bad_config_file(capsys, tmp_path, text, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    code, out, err = run(capsys, "vertical", "--config", str(cfg))
    assert code == 2 and out == ""
    assert str(cfg) in err and needle in err and "Traceback" not in err


@pytest.mark.parametrize("args, needle", [
    (["--pipe-diameter", "0.05"], "D <= d"),
    (["--pipe-diameter", "0.2"], "L < D - d"),
    (["--module-mass", "-0.1"], "module_mass must be a finite number > 0"),
    (["--mu", "0"], "mu must be > 0"),
    (["--mu", "-1"], "mu must be > 0"),
])
def test_bad_parameters(capsys, args, needle):
    code, out, err = run(capsys, "vertical", *args)
    assert code == 2 and needle in err and err.startswith("error:")


def test_inner_wall_radius_too_small(capsys):
    code, _, err = run(capsys, "bend", "--inner-wall-radius", "0.03", "--steps", "8")
    assert code == 2 and "fold-hinge limit" in err and "Rc >=" in err


@pytest.mark.parametrize("option", ["--pipe-radius", "--pipe-diam"])
def test_unknown_option_is_a_usage_error(capsys, option):
    # abbreviations are off: a shortened option is unknown too, not a silent match
    with pytest.raises(SystemExit) as exc:
        main(["design", "vertical", option, "0.07"])
    assert exc.value.code == 2
    assert f"unrecognized arguments: {option}" in capsys.readouterr().err


def test_mu_below_the_limit_says_the_robot_slips(capsys):
    k = vertical_design(RobotParams(), 0.7).stiffness_per_deg
    ks = [f"{v:.12g}" for v in k]
    code, out, err = run(capsys, "vertical", "--mu", "0.5", "--stiffness", *ks, "--sharing", "optimal")
    assert code == 1 and out == ""
    assert "infeasible" in err and "the robot slips" in err and "mu >= 0.70" in err
    code, out, _ = run(capsys, "vertical", "--mu", "0.75", "--stiffness", *ks, "--sharing", "optimal")
    assert code == 0 and "the robot holds" in out


def test_subprocess_exit_codes_and_no_traceback():
    # One real process each way: what a user or the co-simulation sees.
    ok = subprocess.run([sys.executable, "-m", "cosim", "design", "vertical", "--json"],
                        cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and json.loads(ok.stdout)["theta1_deg"] > 90
    bad = subprocess.run([sys.executable, "-m", "cosim", "design", "vertical",
                          "--drive-torque-max", "0.001"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "Traceback" not in bad.stderr
    assert "drive limit" in bad.stderr


def test_bend_reports_its_sensitivity_to_the_inner_wall_radius(capsys, tmp_path):
    png = tmp_path / "rc.png"
    d = run_json(capsys, "bend", "--steps", "36", "--rc-sweep", "--rc-plot", str(png))
    rc = d["rc_sensitivity"]
    assert len(rc) == 11 and rc[0]["inner_wall_radius_m"] == pytest.approx(0.0375)
    assert rc[0]["selected_stiffness_Nm_per_deg"] is None and rc[-1]["wrap_deg"] > 90
    assert [q["elbow"] for q in d["quadrants"]][-1] == "horizontal -> vertical up"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, err = run(capsys, "bend", "--steps", "36", "--inner-wall-radius", "0.093")
    assert code == 0 and "warning: J1: deflection q0 - q" in err and "ill-conditioned" in err
