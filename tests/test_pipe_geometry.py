"""Pipe network placement and arc-length functions (cosim/pipe/network.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.pipe import Cone, Elbow, Network, PipeSpecError, Straight

D = 0.075


def mixed() -> Network:
    """Every segment kind, both turn directions, a cone on each side of an elbow."""
    return Network([Straight(0.3, 0.1, 0.7), Cone(0.1, 0.1, 0.065, 0.6),
                    Elbow(math.radians(120), 0.06, 0.065, 0.55),
                    Cone(0.05, 0.065, 0.08, 0.7), Elbow(-math.radians(45), 0.07, 0.08, 0.9),
                    Straight(0.2, 0.08, 0.7)], start=(0.1, -0.2), direction=math.radians(30))


def test_elbow_arc_length_is_angle_times_radius():
    for angle, rc in ((math.pi / 2, 0.1), (-math.pi / 4, 0.05), (math.radians(200), 0.04)):
        net = Network([Elbow(angle, rc, D, 0.7)], direction=0.0)
        assert net.total_length == pytest.approx(abs(angle) * rc, rel=1e-14)
        # Independent check: length of the traced polyline.
        pts = net.point(np.linspace(0, net.total_length, 20001))
        assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() == pytest.approx(
            abs(angle) * rc, rel=1e-8)
        # The tangent turns by exactly the elbow angle, at curvature sign(angle)/Rc.
        assert net.direction_end - net.direction == pytest.approx(angle, abs=1e-15)
        assert net.curvature(net.total_length / 2) == pytest.approx(math.copysign(1 / rc, angle))


def test_straight_and_elbow_positions_are_analytic():
    # Up 0.5 m, right-hand 90 deg elbow of Rc 0.1, then 0.3 m towards +x.
    net = Network([Straight(0.5, D, 0.7), Elbow(-math.pi / 2, 0.1, D, 0.7),
                   Straight(0.3, D, 0.7)], start=(1.0, 2.0), direction=math.pi / 2)
    assert net.placed[1].centre == pytest.approx((1.1, 2.5))
    assert net.end == pytest.approx((1.1 + 0.3, 2.6), abs=1e-15)
    s_mid = 0.5 + 0.1 * math.pi / 4
    assert net.point(s_mid) == pytest.approx(
        [1.1 - 0.1 * math.cos(math.pi / 4), 2.5 + 0.1 * math.sin(math.pi / 4)], abs=1e-15)
    assert net.tangent(s_mid) == pytest.approx([math.sqrt(0.5), math.sqrt(0.5)], abs=1e-15)
    # Left normal = tangent rotated +90 deg.
    assert net.normal(0.2) == pytest.approx([-1.0, 0.0], abs=1e-15)
    assert net.point(0.2) == pytest.approx([1.0, 2.2], abs=1e-15)


@pytest.mark.parametrize("fn", ["point", "tangent", "normal"])
def test_centre_line_is_tangent_continuous_across_joints(fn):
    net = mixed()
    eps = 1e-9
    for s in net.joints:
        a = getattr(net, fn)(s - eps)
        b = getattr(net, fn)(s + eps)
        # A kink would jump by O(angle); a continuous function moves O(eps / Rc).
        assert np.linalg.norm(a - b) < 1e-7, (fn, s)
    # Consecutive placed segments share end/start points and directions.
    for p, q in zip(net.placed, net.placed[1:]):
        assert p.end == pytest.approx(q.start, abs=1e-15)
        assert p.direction_end == pytest.approx(q.direction_start, abs=1e-15)


def test_tangent_is_derivative_of_point_and_unit():
    net = mixed()
    s = np.linspace(1e-4, net.total_length - 1e-4, 400)
    h = 1e-6
    deriv = (net.point(s + h) - net.point(s - h)) / (2 * h)
    t = net.tangent(s)
    n = net.normal(s)
    assert np.abs(deriv - t).max() < 1e-6
    assert np.linalg.norm(t, axis=1) == pytest.approx(np.ones(len(s)), abs=1e-15)
    assert np.abs((t * n).sum(axis=1)).max() < 1e-15
    assert t[:, 0] * n[:, 1] - t[:, 1] * n[:, 0] == pytest.approx(np.ones(len(s)))  # left


def test_diameter_linear_in_cone_and_mu_per_segment():
    net = Network([Straight(0.5, 0.1, 0.7), Cone(0.1, 0.1, 0.065, 0.55),
                   Straight(0.5, 0.065, 0.9)])
    assert net.diameter([0.2, 0.5, 0.525, 0.55, 0.6, 0.9]) == pytest.approx(
        [0.1, 0.1, 0.1 - 0.035 / 4, 0.0825, 0.065, 0.065])
    assert net.diameter_slope(0.55) == pytest.approx(-0.35)
    assert list(net.mu([0.1, 0.55, 1.0])) == [0.7, 0.55, 0.9]
    # A joint belongs to the segment that starts there.
    assert list(net.segment_index([0.0, 0.5, 0.6, 1.1])) == [0, 1, 2, 2]


def test_vectorised_arc_length_functions_match_scalar_calls():
    net = mixed()
    s = np.random.default_rng(3).uniform(0, net.total_length, 50)
    for fn in ("point", "tangent", "normal", "curvature", "diameter", "mu", "segment_index"):
        vec = getattr(net, fn)(s)
        loop = np.array([getattr(net, fn)(float(v)) for v in s])
        np.testing.assert_array_equal(vec, loop, err_msg=fn)
    assert net.point(s.reshape(5, 10)).shape == (5, 10, 2)
    assert net.point(0.1).shape == (2,)


def test_arc_length_outside_the_pipe_is_an_error():
    net = mixed()
    with pytest.raises(ValueError, match="outside the pipe"):
        net.point(net.total_length + 1e-3)
    with pytest.raises(ValueError, match="0 <= s <= total_length"):
        net.diameter(-0.01)


def test_bounds_hold_both_walls_exactly():
    net = mixed()
    b = net.bounds
    s = net.sample(1e-4)
    left, right = net.wall_points(s)
    walls = np.vstack([left, right])
    assert walls[:, 0].min() >= b.xmin - 1e-12 and walls[:, 0].max() <= b.xmax + 1e-12
    assert walls[:, 1].min() >= b.ymin - 1e-12 and walls[:, 1].max() <= b.ymax + 1e-12
    # Tight: the sampled walls reach the box to within the sampling error.
    assert walls[:, 0].min() - b.xmin < 1e-6 and b.ymax - walls[:, 1].max() < 1e-6
    # Vertical pipe: exactly +-D/2 wide and `length` tall.
    up = Network([Straight(1.0, D, 0.7)])
    assert tuple(up.bounds) == pytest.approx((-D / 2, 0.0, D / 2, 1.0))


def test_sample_contains_every_joint_and_both_ends():
    net = mixed()
    s = net.sample(0.05)
    assert s[0] == 0.0 and s[-1] == net.total_length
    for j in net.joints:
        assert np.min(np.abs(s - j)) == 0.0
    assert np.diff(s).max() <= 0.05 + 1e-12


def test_loops_are_rejected():
    # A 270 deg elbow brings the outlet straight back across the inlet.
    with pytest.raises(PipeSpecError, match="runs into itself"):
        Network([Straight(0.3, D, 0.7), Elbow(math.radians(270), 0.05, D, 0.7),
                 Straight(0.3, D, 0.7)])
    # The sharpest legal U-turn (Rc = D/2, legs sharing a wall line) is accepted.
    Network([Straight(0.3, D, 0.7), Elbow(math.pi, D / 2, D, 0.7), Straight(0.3, D, 0.7)])


def test_close_pairs_are_the_kd_trees() -> None:
    """The self-contact check's pair search (all pairs in blocks) finds what scipy's k-d
    tree finds, on points along a curve and scattered ones."""
    from scipy.spatial import cKDTree

    from cosim.pipe.network import _close_pairs

    rng = np.random.default_rng(3)
    for pts in (rng.uniform(0, 1, (1500, 2)), np.c_[np.cos(np.linspace(0, 20, 1200)), np.linspace(0, 1, 1200)]):
        ours = {tuple(p) for p in _close_pairs(pts, 0.03).tolist()}
        theirs = {tuple(p) for p in cKDTree(pts).query_pairs(0.03, output_type="ndarray").tolist()}
        assert ours == theirs and len(ours) > 100
