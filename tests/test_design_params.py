"""Input validation of the API: each bad input names what is wrong."""
import math

import pytest

from cosim.design import ConfigError, ParameterError, PostureError, RobotParams
from cosim.design.config import build_settings, read_toml
from cosim.design.springs import check_preload, stiffness_from_torque


def test_table_one_defaults():
    p = RobotParams()
    assert (p.module_mass, p.link_mass, p.module_length, p.module_diameter, p.link_length,
            p.drive_torque_max) == (0.150, 0.020, 0.14, 0.050, 0.060, 1.0)
    assert 0.065 <= p.pipe_diameter <= 0.1
    assert p.total_mass == pytest.approx(0.49)
    assert p.hinge_limit == pytest.approx(math.radians(35)) and p.submodules == 3


@pytest.mark.parametrize("kw, needle", [
    ({"module_mass": -0.15}, "module_mass must be a finite number > 0"),
    ({"link_mass": -0.02}, "link_mass must be >= 0"),
    ({"module_length": 0.0}, "module_length must be a finite number > 0"),
    ({"gravity": float("nan")}, "gravity must be a finite number > 0"),
    ({"submodules": 0}, "submodules must be an integer >= 1"),
    ({"hinge_limit": math.radians(95)}, "hinge_limit must be in (0, 90) deg"),
    ({"drive_radius": -0.01}, "drive_radius must be > 0"),
    # a bool is not a number (True would read as 1)
    ({"module_mass": True}, "module_mass must be a finite number > 0, got True"),
    ({"submodules": True}, "submodules must be an integer >= 1, got True"),
    ({"drives_per_module": True}, "drives_per_module must be an integer >= 1, got True"),
    ({"drive_radius": True}, "drive_radius must be > 0"),
])
def test_bad_robot_parameters(kw, needle):
    with pytest.raises(ParameterError) as exc:
        RobotParams(**kw)
    assert needle in str(exc.value)


def test_posture_conditions_are_named():
    with pytest.raises(PostureError, match=r"D <= d.*use a larger pipe"):
        RobotParams(pipe_diameter=0.05)
    with pytest.raises(PostureError, match=r"L < D - d"):
        RobotParams(link_length=0.02)


def test_preload_and_stiffness_validation():
    with pytest.raises(ParameterError, match="4 relaxed joint angles"):
        check_preload([0.0, 1.0])
    with pytest.raises(ParameterError, match="relaxed angle equals the joint angle"):
        stiffness_from_torque([0.1] * 4, [0.2, 0.0, 0.0, 0.0], [0.2, 1.0, 1.0, 1.0])


def test_config_errors_name_the_file(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: no such config file"):
        read_toml(tmp_path / "nope.toml")
    f = tmp_path / "a.toml"
    f.write_text("[design]\nselect_phi_deg = [0, 150, 200]\n")
    with pytest.raises(ConfigError, match=r"a\.toml: \[design\] select_phi_deg must be a list of 2 numbers "
                                          r"\(lo, hi\), got \[0, 150, 200\]"):
        read_toml(f)
    f.write_text("[robot]\nmodule_mass = -1.0\n")
    with pytest.raises(ParameterError, match=r"module_mass must be a finite number > 0"):
        build_settings(read_toml(f), source=str(f))


def test_config_keys_are_checked_against_their_declarations(tmp_path):
    f = tmp_path / "k.toml"
    f.write_text("[design]\nsteps = 90.0\n")   # an integer-valued float reads as the integer
    steps = read_toml(f)["design"]["steps"]
    assert steps == 90 and isinstance(steps, int)
    f.write_text("[design]\nsteps = 1\n")
    with pytest.raises(ConfigError, match=r"k\.toml: \[design\] steps = 1 is outside the allowed range \[2, inf\)"):
        read_toml(f)
    f.write_text("[design]\nsteps = 90.5\n")
    with pytest.raises(ConfigError, match=r"k\.toml: \[design\] steps must be a whole number in \[2, inf\), got 90\.5"):
        read_toml(f)


def test_config_units_are_converted(tmp_path):
    f = tmp_path / "u.toml"
    f.write_text("[robot]\nhinge_limit_deg = 30\n[design]\ninclination_deg = 45\n"
                 "preload_deg = [0, -80, -80, 0]\nsteps = 90\n")
    s = build_settings(read_toml(f))
    assert s.robot.hinge_limit == pytest.approx(math.radians(30))
    assert s.inclination == pytest.approx(math.pi / 4)
    assert s.preload == pytest.approx((0, -math.radians(80), -math.radians(80), 0))
    assert s.steps == 90
