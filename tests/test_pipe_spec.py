"""[pipe] spec parsing and validation (cosim/pipe/spec.py)."""
from __future__ import annotations

import copy
import math
import tomllib

import pytest

from cosim.pipe import Cone, Elbow, PipeSpecError, Straight, load_network, network_from_dict, network_to_dict

TOML = """
[robot]                       # belongs to someone else: left alone
module_mass = 0.15

[pipe]
start = [0.0, 0.0]
direction_deg = 90
mu = 0.7

[[pipe.segment]]
type = "straight"
length = 1.0
diameter = 0.1

[[pipe.segment]]
type = "reducer"
length = 0.1
diameter_in = 0.1
diameter_out = 0.065

[[pipe.segment]]
type = "elbow"
angle_deg = -90
centreline_radius = 0.0925
diameter = 0.065

[[pipe.segment]]
type = "straight"
name = "glossy"
length = 0.5
diameter = 0.065
mu = 0.55
"""


def doc() -> dict:
    return tomllib.loads(TOML)


def error(data: dict) -> str:
    with pytest.raises(PipeSpecError) as info:
        network_from_dict(data)
    return str(info.value)


def test_toml_builds_the_network():
    net = network_from_dict(doc())
    assert [type(s) for s in net.segments] == [Straight, Cone, Elbow, Straight]
    assert net.segments[0] == Straight(1.0, 0.1, 0.7)          # mu from the [pipe] default
    assert net.segments[2].angle == pytest.approx(-math.pi / 2)
    assert net.segments[3].mu == 0.55 and net.segments[3].name == "glossy"
    assert net.direction == pytest.approx(math.pi / 2)
    assert net.total_length == pytest.approx(1.0 + 0.1 + 0.0925 * math.pi / 2 + 0.5)
    # The [pipe] table alone works too.
    assert network_from_dict(doc()["pipe"]).segments == net.segments


def test_load_network_from_file_and_round_trip(tmp_path):
    path = tmp_path / "scenario.toml"
    path.write_text(TOML)
    net = load_network(path)
    again = network_from_dict(network_to_dict(net))
    assert again.total_length == pytest.approx(net.total_length, rel=1e-15)
    assert again.end == pytest.approx(net.end, abs=1e-15)
    assert [s.kind for s in again.segments] == [s.kind for s in net.segments]
    with pytest.raises(PipeSpecError, match="no such file"):
        load_network(tmp_path / "missing.toml")
    (tmp_path / "bad.toml").write_text("[pipe\n")
    with pytest.raises(PipeSpecError, match="malformed TOML"):
        load_network(tmp_path / "bad.toml")


def test_inner_wall_radius_is_an_alternative_to_centreline_radius():
    d = doc()
    elbow = d["pipe"]["segment"][2]
    del elbow["centreline_radius"]
    elbow["inner_wall_radius"] = 0.06
    assert network_from_dict(d).segments[2].centreline_radius == pytest.approx(0.06 + 0.065 / 2)
    elbow["centreline_radius"] = 0.1
    assert "either centreline_radius" in error(d)


def _with(index: int, **changes) -> dict:
    d = copy.deepcopy(doc())
    seg = d["pipe"]["segment"][index]
    for key, value in changes.items():
        if value is None:
            seg.pop(key, None)
        else:
            seg[key] = value
    return d


def test_unknown_segment_type_suggests_the_right_one():
    msg = error(_with(2, type="elbw"))
    assert "pipe.segment[2]" in msg and "type = 'elbw' is not one of cone, elbow, reducer, straight" in msg
    assert "did you mean 'elbow'" in msg


def test_missing_type_and_missing_key():
    assert "pipe.segment[0]: type is required" in error(_with(0, type=None))
    msg = error(_with(1, diameter_out=None))
    assert ("pipe.segment[1] (reducer): diameter_out is required: a number in (0, 100000] m "
            "(inner diameter at the end)") in msg
    msg = error(_with(2, centreline_radius=None))
    assert "pipe.segment[2] (elbow): centreline_radius is required" in msg
    # mu missing on a segment and no [pipe] default: say where it may come from.
    d = doc()
    del d["pipe"]["mu"]
    msg = error(d)
    assert "pipe.segment[0] (straight): mu is required" in msg and "[pipe] as a default" in msg


def test_unknown_key_with_did_you_mean():
    d = _with(0, lenght=1.0)
    msg = error(d)
    assert "pipe.segment[0] (straight): lenght: unknown key" in msg
    assert "did you mean 'length'" in msg
    # A key of another segment type says whose it is; with no close match the valid keys are listed.
    msg = error(_with(0, angle_deg=30))
    assert "angle_deg: unknown key" in msg and "belongs to elbow segments" in msg
    assert "valid keys: 'diameter', 'length', 'mu', 'name', 'type'" in msg
    d = doc()
    d["pipe"]["diamter"] = 0.1
    msg = error(d)
    assert "pipe: diamter: unknown key" in msg and "did you mean 'diameter'" in msg


@pytest.mark.parametrize("index, key, value, expect", [
    (0, "length", 0.0, "length = 0.0 is outside the allowed range (0, 100000] m"),
    (0, "length", -1.0, "length = -1.0 is outside the allowed range (0, 100000] m"),
    (0, "diameter", -0.1, "diameter = -0.1 is outside the allowed range (0, 100000] m"),
    (1, "diameter_out", 0.0, "diameter_out = 0.0 is outside the allowed range (0, 100000] m"),
    (2, "centreline_radius", 0.0, "centreline_radius = 0.0 is outside the allowed range (0, 100000] m"),
    (3, "mu", 0.0, "mu = 0.0 is outside the allowed range (0, 2]"),
    (3, "mu", -0.3, "mu = -0.3 is outside the allowed range (0, 2]"),
    (3, "mu", 2.5, "mu = 2.5 is outside the allowed range (0, 2]"),
    (2, "angle_deg", 0, "angle_deg = 0 is not allowed: an elbow must turn (allowed: (-360, 360) deg except 0)"),
    (2, "angle_deg", 400, "angle_deg = 400 is outside the allowed range (-360, 360) deg"),
    (0, "length", "1 m", "length must be a number in (0, 100000] m, got '1 m'"),
    (0, "length", True, "length must be a number in (0, 100000] m, got True"),
])
def test_out_of_range_values_name_key_segment_and_range(index, key, value, expect):
    msg = error(_with(index, **{key: value}))
    assert msg.startswith(f"pipe.segment[{index}]"), msg
    assert expect in msg


def test_elbow_sharper_than_half_the_diameter_folds():
    msg = error(_with(2, centreline_radius=0.03))
    assert "pipe.segment[2] (elbow): centreline_radius = 0.03 m is smaller than diameter/2" in msg
    assert "inner wall would fold" in msg and "centreline_radius >= diameter/2 = 0.0325 m" in msg
    # Exactly D/2 is the sharpest legal elbow.
    network_from_dict(_with(2, centreline_radius=0.0325))


def test_diameter_step_needs_a_reducer():
    d = doc()
    del d["pipe"]["segment"][1]                     # 0.1 m straight straight into 0.065 m
    msg = error(d)
    assert "pipe.segment[1] (elbow): diameter = 0.065 m does not match" in msg
    assert "0.1 m at the end of pipe.segment[0]" in msg
    assert 'type = "reducer", diameter_in = 0.1, diameter_out = 0.065' in msg
    # Within the tolerance (0.1 mm) a mismatch is accepted as rounding.
    network_from_dict(_with(1, diameter_out=0.06505))
    assert "does not match" in error(_with(1, diameter_out=0.0655))


def test_pipe_level_errors():
    d = doc()
    d["pipe"]["start"] = [0.0]
    assert "pipe: start must be a list of 2 numbers (x, y), got [0.0]" in error(d)
    d = doc()
    d["pipe"]["direction_deg"] = "up"
    assert "pipe: direction_deg must be a number, got 'up'" in error(d)
    d = doc()
    del d["pipe"]["segment"]
    assert "no segments" in error(d)
    d = doc()
    d["pipe"]["segment"] = []
    assert "non-empty array of tables" in error(d)
    d = doc()
    d["pipe"]["mu"] = 3.0
    assert "pipe: mu = 3.0 is outside the allowed range (0, 2]" in error(d)


def test_self_overlapping_network_is_rejected():
    d = _with(2, angle_deg=-270, centreline_radius=0.04)
    d["pipe"]["segment"][3]["length"] = 1.0
    assert "runs into itself" in error(d)


def test_segment_constructors_validate_too():
    with pytest.raises(PipeSpecError, match="length = -1 m is out of range"):
        Straight(-1.0, 0.075, 0.7)
    with pytest.raises(PipeSpecError, match="0 < mu <= 2"):
        Cone(0.1, 0.1, 0.065, 0.0)
    with pytest.raises(PipeSpecError, match="inner wall would fold"):
        Elbow(math.pi / 2, 0.03, 0.075, 0.7)
    with pytest.raises(PipeSpecError, match=r"0 < \|angle\| < 360 deg"):
        Elbow(2 * math.pi, 0.1, 0.075, 0.7)


def test_documented_example_is_valid():
    import textwrap

    import cosim.pipe.spec as spec
    doc_ = spec.__doc__
    block = textwrap.dedent(doc_[doc_.index("    [pipe]"):doc_.index("Segments are numbered")])
    net = network_from_dict(tomllib.loads(block))
    assert [s.kind for s in net.segments] == ["straight", "elbow", "reducer", "straight"]
    assert net.diameter(net.total_length) == pytest.approx(0.065)
