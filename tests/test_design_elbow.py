"""Quasi-static elbow passage: its posture, the friction need and the passage springs."""
import json
import math

import numpy as np
import pytest

from cosim.__main__ import main
from cosim.design import ParameterError, PostureError, RobotParams
from cosim.design.elbow import DIRECTIONS, LEG, MU_TOL, elbow_passage, elbow_posture
from cosim.design.geometry import straight_posture
from cosim.design.lp import fixed_spring_lp, min_feasible_mu
from cosim.design.model import Model, straight_gravity
from cosim.design.springs import torque_from_stiffness
from cosim.design.vertical import vertical_design

P = RobotParams()
RC = 0.06


def _wall_distance(point, heading, inner_wall_radius):
    """Distance of a point from the elbow's centre line (straight leg, quarter arc, leg)."""
    t0 = np.array([math.cos(heading), math.sin(heading)])
    left = np.array([-t0[1], t0[0]])
    rm = inner_wall_radius + P.pipe_diameter / 2
    centre = LEG * t0 + rm * left
    r = point - centre
    a = math.atan2(float(left[1] * r[0] - left[0] * r[1]), float(-left @ r))
    if 0 <= a <= math.pi / 2:
        return abs(np.linalg.norm(r) - rm)
    along = float(np.dot(point, t0))
    if along <= LEG:                                  # first leg
        return abs(float(np.dot(point, left)))
    t1 = left                                         # second leg runs along the old "left"
    exit_point = centre + rm * t0
    return abs(float(np.dot(point - exit_point, np.array([-t1[1], t1[0]]))))


@pytest.mark.parametrize("direction", list(DIRECTIONS))
@pytest.mark.parametrize("side", ["inner", "outer"])
def test_posture_touches_the_walls_and_keeps_the_link_length(direction, side):
    for s in np.linspace(LEG - 0.02, LEG + 0.8, 9):
        post = elbow_posture(P, RC, float(s), direction=direction, side=side, leg=LEG)
        for c in post.contact_point:   # every contact on a wall: D/2 from the centre line
            assert _wall_distance(c, DIRECTIONS[direction], RC) == pytest.approx(P.pipe_diameter / 2, abs=1e-9)
        j = dict(zip(post.joint_names, post.joint_point))
        for a, b in (("J1", "J2"), ("J3", "J4")):
            assert np.linalg.norm(j[a] - j[b]) == pytest.approx(P.link_length, abs=1e-9)
        assert np.all(np.abs(post.hinge_angles) <= P.hinge_limit + 1e-9)


def test_straight_leg_is_the_straight_posture():
    # Before the arc the elbow posture is geometry.straight_posture moved into place.
    e = elbow_posture(P, RC, LEG - 0.01, direction="h2v-up")
    s = straight_posture(P, P.submodules)
    assert e.joint_angle == pytest.approx(s.joint_angle, abs=1e-9)
    rot = np.array([[0.0, 1.0], [-1.0, 0.0]])          # straight frame (+y travel) -> +x travel
    shift = e.body_com - s.body_com @ rot.T
    assert np.ptp(shift, axis=0) == pytest.approx([0.0, 0.0], abs=1e-9)


@pytest.fixture(scope="module")
def v2h():
    d = vertical_design(P, 0.7)
    return d, elbow_passage(P, 0.7, RC, direction="v2h-up", step=0.02, springs=(d.stiffness, d.preload))


def test_friction_need_in_the_first_leg_is_the_vertical_one(v2h):
    # In the vertical first leg the need equals the straight-pipe friction limit of the same
    # springs with three contacts per module, from the straight-pipe model.
    d, ep = v2h
    m = Model.straight(P, P.submodules)
    tau = torque_from_stiffness(np.array(d.stiffness), m.posture.spring_angles, np.array(d.preload))
    mu, _ = min_feasible_mu(m.eq, m.eq.rhs(straight_gravity(P.gravity, math.pi / 2)), tau, m.contacts)
    assert not ep.in_elbow[0]
    assert ep.mu_needed_springs[0] == pytest.approx(mu, abs=2e-4)


def test_passage_springs_hold_at_every_position(v2h):
    _, ep = v2h
    assert ep.passage is not None
    k, q0 = ep.passage
    assert np.all(k >= 0) and np.all(np.abs(q0) <= math.pi + 1e-12)
    g = P.gravity * np.array([0.0, -1.0])
    for s, q, tau in zip(ep.s[::3], ep.joint_angles[::3], ep.passage_torques[::3]):
        assert tau == pytest.approx(torque_from_stiffness(k, q, q0), abs=1e-9)
        m = Model.of(P, elbow_posture(P, RC, float(s), direction="v2h-up"))
        assert fixed_spring_lp(m.eq, m.eq.rhs(g), tau, m.contacts, 0.7 * (1 + 1e-6))[0].ok
    # one set for all positions costs at least each position's own optimum
    assert np.abs(ep.passage_torques).sum(axis=1).mean() >= np.abs(ep.torques).sum(axis=1).mean() - 1e-9


def test_outer_side_is_the_mirrored_robot():
    # M1/M3 on the outer wall is the robot rolled half a turn: in the straight leg its
    # joint angles, in the robot's own convention, are those of the inner side.
    d = vertical_design(P, 0.7)
    a, b = (elbow_passage(P, 0.7, RC, direction="v2h-up", side=side, step=0.04, springs=(d.stiffness, d.preload),
                          design=False) for side in ("inner", "outer"))
    assert a.joint_angles[0] == pytest.approx(b.joint_angles[0], abs=1e-12)
    assert a.mu_needed_springs[0] == pytest.approx(b.mu_needed_springs[0], abs=1e-9)
    assert a.torques[0] == pytest.approx(b.torques[0], abs=1e-9)


def test_the_paper_springs_stall_in_the_sharp_elbow(v2h):
    # The vertical springs hold in the first leg but need far more friction than the wall's
    # with M2 in the elbow: a stall, found inside the arc.
    _, ep = v2h
    i = int(np.argmax(ep.mu_needed_springs))
    assert ep.holds[0] and ep.mu_needed_springs[0] <= 0.7 + MU_TOL
    assert ep.in_elbow[i] and ep.mu_needed_springs[i] > 1.0 and not ep.holds[i]
    assert ep.passes() is False
    # the verdict at mu and the need (an upper bound to MU_TOL) agree, position by position
    assert np.all(ep.mu_needed_springs[ep.holds] <= 0.7 + MU_TOL)
    assert np.all(ep.mu_needed_springs[~ep.holds] > 0.7)


def test_bad_inputs_are_refused():
    with pytest.raises(ParameterError, match="step"):
        elbow_passage(P, step=0.0)
    with pytest.raises(ParameterError, match="direction"):
        elbow_posture(P, RC, 1.0, direction="sideways")
    with pytest.raises(PostureError, match=r"Rc >= 0\.05"):
        elbow_passage(P, 0.7, 0.03, step=0.04)


def test_cli_json_and_plot(capsys, tmp_path):
    png = tmp_path / "elbow.png"
    code = main(["design", "elbow", "--json", "--direction", "h2v-up", "--step", "0.04", "--plot", str(png)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and png.stat().st_size > 10_000
    (p,) = out["passages"]
    assert p["direction"] == "h2v-up" and len(p["s_m"]) == len(p["mu_needed_springs"]) == len(p["torques_Nm"])
    assert set(p["passage_springs"]) == {"stiffness_Nm_per_deg", "preload_deg", "torques_Nm"}
    assert isinstance(p["springs_pass"], bool)


def test_cli_bad_radius_is_one_line(capsys):
    assert main(["design", "elbow", "--inner-wall-radius", "0.03", "--step", "0.04"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Rc >=" in err[0]
