"""The run checks on data whose answer is known, and the gait's bend speeds."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import checks
from cosim import scenario as S
from cosim.assembly import build
from cosim.pipe import network_from_dict

ELBOW = {"direction_deg": 0.0, "diameter": 0.075, "mu": 0.7,
         "segment": [{"type": "straight", "length": 1.0},
                     {"type": "elbow", "angle_deg": 90.0, "inner_wall_radius": 0.06},
                     {"type": "straight", "length": 1.0}]}


def _track(slides: list[list[float]], normal: list[list[float]]) -> dict[str, np.ndarray]:
    """Data of one track (M1, own wall) with one column per contact."""
    d = {}
    for k, (s, n) in enumerate(zip(slides, normal), 1):
        d[f"robot.M1.c{k}.own.slide"] = np.array(s, float)
        d[f"robot.M1.c{k}.own.N"] = np.array(n, float)
    return d


def test_partial_slip_is_not_track_slip() -> None:
    t = np.arange(4) * 1e-3
    # Contact 3 slides in samples 1-2 while 1 and 2 hold: partial slip only.
    d = _track([[0, 0, 0, 0], [0, 0, 0, 0], [0, 1, 1, 0]], [[2, 2, 2, 2]] * 3)
    r = checks.no_slip(d, t)
    assert r["passed"] and r["slipping"] == []
    assert [p["contact"] for p in r["partial_slip"]] == ["M1.c3.own"]
    assert r["partial_slip"][0]["first_s"] == pytest.approx(1e-3)


def test_every_loaded_contact_sliding_is_track_slip() -> None:
    t = np.arange(4) * 1e-3
    # Sample 2: contacts 1 and 3 slide, contact 2 is off the wall (N below LOADED_N).
    d = _track([[0, 0, 1, 0], [0, 0, 0, 0], [0, 1, 1, 0]], [[2, 2, 2, 2], [2, 2, 0.01, 2], [2, 2, 2, 2]])
    r = checks.no_slip(d, t)
    assert not r["passed"]
    assert r["slipping"] == [{"track": "M1.own", "first_s": 2e-3, "last_s": 2e-3, "fraction": 0.25}]
    assert r["value"] == 0.25
    # Before from_s the model settles: not counted.
    assert checks.no_slip(d, t, from_s=3e-3)["passed"]


def test_unloaded_contacts_never_count() -> None:
    t = np.arange(3) * 1e-3
    d = _track([[1, 1, 1]], [[0.0, 0.0, 0.0]])
    assert checks.no_slip(d, t)["passed"]


def test_straight_window_excludes_the_bend() -> None:
    net = network_from_dict(ELBOW)
    arc = (0.06 + 0.075 / 2) * math.pi / 2
    s = np.array([0.5, 1.05, 1.0 + arc / 2, 1.0 + arc + 0.5, 1.0 + arc + 0.3])
    got = checks.straight_window(net, s, robot_length=0.4)
    # the robot spans [s - 0.4, s]: wholly straight only before the elbow or 0.4 m past it
    assert got.tolist() == [True, False, False, True, False]


def test_gait_speeds_the_outer_track_in_a_bend() -> None:
    doc = {"scenario": {"duration_s": 0.1}, "pipe": ELBOW, "robot": {"start_s": 0.6}}
    asm = build(S.parse(doc, None))
    gait = asm.gait
    assert np.allclose(gait.track_scale(0.6), 1.0)               # straight pipe
    # M1's centre 0.07 m behind its leading end: put it in the middle of the elbow.
    arc = (0.06 + 0.075 / 2) * math.pi / 2
    scale = gait.track_scale(1.0 + arc / 2 + 0.07)
    kappa = 1 / (0.06 + 0.075 / 2)                                # left turn
    assert scale[0] == pytest.approx(1 - kappa * 0.075 / 2, rel=1e-9)   # M1 on the inner (left) wall


def test_steady_window_takes_the_speed_as_the_bus_quantized_it() -> None:
    t = np.arange(400) * 1e-3
    v = np.where(t < 0.1, t / 0.1 * 0.33337, 0.33337)
    v_bus = np.round(v / 0.025 / 0.002) * 0.002 * 0.025     # 0.002 rad/s steps on a 25 mm sprocket
    ok = checks.steady_window(t, v_bus, 0.33337)
    assert not ok[t < 0.25].any() and ok[t >= 0.26].all()   # 0.15 s after the command reached the speed
    assert not checks.steady_window(t, v_bus, 0.34).any()    # a different speed is not steady crawling


def _stats(load: float = 0.36, rpdo_latency: float = 0.003, lost: int = 0, bad: int = 0) -> dict:
    return {"buses": [{"load": 0.2}, {"load": load}], "lost_frames": lost, "bad_frames": bad,
            "worst_latency_by_kind_s": {"SYNC": 5e-5, "RPDO1": rpdo_latency, "TPDO1": 0.002,
                                        "SDO_rx": 0.05}}  # SDOs are not cyclic: not judged


def test_can_bus_check_against_the_design() -> None:
    ok = checks.can_bus(_stats(), 0.01)
    assert ok["passed"] and ok["value"] == 0.36 and ok["worst_cyclic_latency_s"] == 0.003
    assert not checks.can_bus(_stats(load=0.71), 0.01)["passed"]          # above the 70 % headroom
    assert not checks.can_bus(_stats(rpdo_latency=0.011), 0.01)["passed"]  # later than one period
    assert not checks.can_bus(_stats(lost=1), 0.01)["passed"]
    assert not checks.can_bus(_stats(bad=2), 0.01)["passed"]
