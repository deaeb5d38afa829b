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


def _track(speeds: list[list[float]], normal: list[list[float]]) -> dict[str, np.ndarray]:
    """Data of one track (M1, own wall) with one column per contact: gross slip
    velocities (m/s) and normal forces (N)."""
    d = {}
    for k, (v, n) in enumerate(zip(speeds, normal), 1):
        d[f"robot.M1.c{k}.own.v_slip"] = np.array(v, float)
        d[f"robot.M1.c{k}.own.N"] = np.array(n, float)
        d[f"robot.M1.c{k}.own.slide"] = (np.array(v, float) != 0).astype(float)
    return d


def _no_slip(d, t, from_s=0.0, limit_m=1e-3):
    return checks.no_slip(d, t, from_s, limit_m, "test")


def test_partial_slip_is_not_track_slip() -> None:
    t = np.arange(4) * 1e-3
    # Contact 3 slides at 0.1 m/s in samples 1-2 while 1 and 2 hold: partial slip only.
    d = _track([[0, 0, 0, 0], [0, 0, 0, 0], [0, 0.1, 0.1, 0]], [[2, 2, 2, 2]] * 3)
    r = _no_slip(d, t)
    assert r["passed"] and r["value"] == 0.0 and r["tracks"]["M1.own"]["gross_slip_m"] == 0.0
    assert [p["contact"] for p in r["partial_slip"]] == ["M1.c3.own"]
    assert r["partial_slip"][0]["slip_m"] == pytest.approx(2e-4)       # 0.1 m/s for 2 ms
    assert r["tracks"]["M1.own"]["bristle_saturated_fraction"] == 0.5  # the flag alone would say "slips"


def test_a_track_slips_at_the_speed_its_loaded_contacts_share() -> None:
    t = np.arange(5) * 1e-3
    # Samples 1-3: contacts 1 and 3 slide backwards (0.5 and 0.6 m/s); contact 2 is off the
    # wall (N below LOADED_N), so it does not hold the track.
    d = _track([[0, -0.5, -0.5, -0.5, 0], [0, 0, 0, 0, 0], [0, -0.6, -0.6, -0.6, 0]],
               [[2] * 5, [0.01] * 5, [2] * 5])
    r = _no_slip(d, t, limit_m=1e-3)
    track = r["tracks"]["M1.own"]
    assert track["gross_slip_m"] == pytest.approx(1.5e-3) and track["net_slip_m"] == pytest.approx(-1.5e-3)
    assert track["peak_slip_speed_m_s"] == pytest.approx(0.5)
    assert not r["passed"] and r["value"] == pytest.approx(1.5e-3) and r["unit"] == "m" and r["limit"] == 1e-3
    assert r["partial_slip"] == [{"contact": "M1.c3.own", "slip_m": pytest.approx(3e-4)}]
    # Before from_s the model settles: not counted.
    assert _no_slip(d, t, from_s=4e-3)["value"] == 0.0


def test_contacts_sliding_opposite_ways_do_not_move_the_track() -> None:
    t = np.arange(3) * 1e-3
    d = _track([[0.2, 0.2, 0.2], [-0.2, -0.2, -0.2]], [[2] * 3, [2] * 3])
    assert _no_slip(d, t)["tracks"]["M1.own"]["gross_slip_m"] == 0.0


def test_unloaded_contacts_never_count() -> None:
    t = np.arange(3) * 1e-3
    d = _track([[1, 1, 1]], [[0.0, 0.0, 0.0]])
    r = _no_slip(d, t)
    assert r["passed"] and r["value"] == 0.0 and r["partial_slip"] == []


def _drives(tau: np.ndarray, sat: np.ndarray) -> dict[str, np.ndarray]:
    return {f"drive_M{i}{s}.{k}": v for i in (1, 2, 3) for s in "LR" for k, v in (("tau_out", tau), ("saturated", sat))}


def test_drive_torque_fails_on_saturation_held_too_long_not_on_a_short_one() -> None:
    t = np.arange(1001) * 1e-3
    tau = np.full(t.size, 0.2)
    window = t > 0.5
    k = np.arange(t.size)
    for spell, ok in ((0.05, True), (0.2, False)):
        sat = ((k >= 100) & (k < 100 + round(spell * 1e3))).astype(float)
        r = checks.drive_torque(_drives(np.where(sat > 0, 1.0, tau), sat), t, window, 1.0,
                                np.full((t.size, 6), 0.05), saturation_max_s=0.1)
        assert r["passed"] == ok and r["value"] == pytest.approx(spell) and r["unit"] == "s"
        assert r["peak_Nm"] == 1.0 and r["margin_Nm"] == 0.0
        assert r["time_saturated_s"]["drive_M1L"] == pytest.approx(spell)
    assert r["steady"]["ratio"] == pytest.approx([4.0] * 6)      # 0.2 N m against 0.05 N m
    over = checks.drive_torque(_drives(np.full(t.size, 1.2), np.zeros(t.size)), t, window, 1.0, None, 0.1)
    assert not over["passed"] and over["value"] == 0.0           # the limit did not hold


def test_hinge_margin_and_time_on_the_stop() -> None:
    t = np.arange(101) * 1e-3      # the last row is the end of the run: it lasts no time
    q = np.where(t >= 0.09, math.radians(35.2), math.radians(20.0))
    r = checks.hinge_limits({"robot.M1.H1.q": q, "robot.M1.H2.q": -q / 2}, t, math.radians(35.0))
    assert not r["passed"] and r["hinge"] == "M1.H1"
    assert r["margin_deg"] == pytest.approx(-0.2) and r["time_on_stop_s"] == pytest.approx(0.01)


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
