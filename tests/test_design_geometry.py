"""Posture geometry: the paper's straight-pipe angles, bend circles, hinge limits, errors."""
import math

import numpy as np
import pytest

from cosim.design import PostureError, RobotParams, bend_posture, straight_posture
from cosim.design.geometry import bend_geometry, min_inner_wall_radius, straight_link_angles

P = RobotParams()


@pytest.mark.parametrize("D", [0.065, 0.075, 0.09, 0.1])
def test_straight_posture_matches_paper_formula(D):
    p = RobotParams(pipe_diameter=D)
    t1, t2 = straight_link_angles(D, p.module_diameter, p.link_length)
    c = (D - p.module_diameter) / p.link_length
    assert t1 == pytest.approx(math.pi - math.acos(c)) and t2 == pytest.approx(math.acos(c))
    post = straight_posture(p)
    # Every link has length L and spans D - d across the pipe.
    J = post.joint_point[post.spring_index]
    for a, b in ((0, 1), (2, 3)):
        v = J[b] - J[a]
        assert np.linalg.norm(v) == pytest.approx(p.link_length)
        assert abs(v[0]) == pytest.approx(D - p.module_diameter)
        # angle with the cross-section is theta2 (L2) or pi - theta2 (L1)
        assert math.atan2(abs(v[1]), abs(v[0])) == pytest.approx(t2)
    # Joint angles: the link stands pi/2 - theta2 off the module axes at every joint.
    assert np.abs(post.spring_angles) == pytest.approx(np.full(4, math.pi / 2 - t2))
    # Contacts on the walls, d/2 from the submodule centres.
    for b, pt in zip(post.contact_body, post.contact_point):
        assert pt[0] in (pytest.approx(0.0), pytest.approx(D))
        assert np.linalg.norm(pt - post.body_com[b]) == pytest.approx(p.module_diameter / 2)


@pytest.mark.parametrize("rc", [0.05, 0.06, 0.1, 0.3])
def test_bend_centres_on_their_circles_and_hinges_within_limits(rc):
    post = bend_posture(P, rc)
    r_in, r_out = rc + P.module_diameter / 2, rc + P.pipe_diameter - P.module_diameter / 2
    for b, m in enumerate(post.body_module):
        if m < 0:
            continue
        r = np.linalg.norm(post.body_com[b])
        assert r == pytest.approx(r_out if m == 1 else r_in, rel=1e-12)
        # submodule axis is the tangent (paper: theta_ij = atan2(y, x) - pi/2)
        ang = math.atan2(post.body_com[b][1], post.body_com[b][0]) - math.pi / 2
        assert post.body_axis[b] == pytest.approx([math.cos(ang), math.sin(ang)])
    # contacts on the walls
    wall = np.linalg.norm(post.contact_point, axis=1)
    expect = np.where(post.contact_module == 1, rc + P.pipe_diameter, rc)
    assert wall == pytest.approx(expect)
    # the hinge angle equals the step between centres and respects the limit
    hinge = np.abs(post.hinge_angles)
    assert np.all(hinge <= P.hinge_limit + 1e-12)
    g = bend_geometry(P, rc)
    assert sorted(set(np.round(hinge, 12))) == sorted({round(g["step_in"], 12),
                                                       round(g["step_out"], 12)})
    # links keep their length
    J = post.joint_point[post.spring_index]
    assert np.linalg.norm(J[1] - J[0]) == pytest.approx(P.link_length)
    assert np.linalg.norm(J[3] - J[2]) == pytest.approx(P.link_length)
    # submodule ends meet at the hinges: centre + ls/2 along the axis is the next joint
    ls = P.module_length / P.submodules
    for k, name in enumerate(post.joint_names):
        if name.startswith("H"):
            end = post.body_com[k] + ls / 2 * post.body_axis[k]
            start = post.body_com[k + 1] - ls / 2 * post.body_axis[k + 1]
            assert end == pytest.approx(post.joint_point[k], abs=1e-12)
            assert start == pytest.approx(post.joint_point[k], abs=1e-12)


def test_large_inner_wall_radius_tends_to_the_straight_posture():
    q_straight = straight_posture(P).spring_angles
    q_bend = bend_posture(P, 1e4).spring_angles
    assert q_bend == pytest.approx(q_straight, abs=1e-4)


def test_rotation_keeps_the_shape():
    a, b = bend_posture(P, 0.08), bend_posture(P, 0.08).rotated(1.234)
    assert np.linalg.norm(b.body_com, axis=1) == pytest.approx(np.linalg.norm(a.body_com, axis=1))
    assert b.joint_angle == pytest.approx(a.joint_angle)


def test_pipe_not_wider_than_module_is_rejected():
    with pytest.raises(PostureError, match=r"D <= d"):
        straight_link_angles(0.05, 0.05, 0.06)
    with pytest.raises(PostureError, match=r"D <= d"):
        RobotParams(pipe_diameter=0.04)


def test_link_shorter_than_gap_is_rejected():
    with pytest.raises(PostureError, match=r"L < D - d"):
        RobotParams(pipe_diameter=0.12)


def test_inner_wall_radius_below_hinge_limit_is_rejected_with_the_needed_radius():
    # short links keep the robot from wrapping the whole circle at the hinge limit
    p = RobotParams(link_length=0.03, pipe_diameter=0.07)
    rc_min = min_inner_wall_radius(p)
    assert rc_min == pytest.approx(p.module_length / 3 / (2 * math.tan(math.radians(17.5)))
                                   - p.module_diameter / 2)
    post = bend_posture(p, rc_min * 1.001)
    assert np.abs(post.hinge_angles).max() == pytest.approx(p.hinge_limit, rel=2e-3)
    with pytest.raises(PostureError, match=r"too small for the fold-hinge limit.*Rc >= 0\.0490"):
        bend_posture(p, rc_min * 0.95)
    with pytest.raises(PostureError, match="bend radius"):
        bend_posture(p, -0.1)


def test_robot_longer_than_the_circle_is_rejected():
    # Table I robot at the hinge limit would wrap more than the full circle
    with pytest.raises(PostureError, match=r"wrap .* > 360 deg"):
        bend_posture(P, min_inner_wall_radius(P) * 1.001)
