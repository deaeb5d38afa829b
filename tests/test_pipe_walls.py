"""Point-to-wall queries (cosim/pipe/walls.py): analytic cases, exactness, continuity,
vectorisation and warm start."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from cosim.pipe import Cone, Elbow, Network, PipeSpecError, Straight, reducer_network

D = 0.075
RNG = np.random.default_rng(20240607)


def mixed() -> Network:
    """Every segment kind, both turn directions, cones next to elbows and straights."""
    return Network([Straight(0.3, 0.1, 0.7), Cone(0.1, 0.1, 0.065, 0.6),
                    Elbow(math.radians(120), 0.06, 0.065, 0.55),
                    Cone(0.05, 0.065, 0.08, 0.7), Elbow(-math.radians(45), 0.07, 0.08, 0.9),
                    Straight(0.2, 0.08, 0.7)], start=(0.1, -0.2), direction=math.radians(30))


def serpentine(turns: int = 12) -> Network:
    """A long network, so that a warm start searches a window, not everything."""
    segs = []
    for i in range(turns):
        segs += [Straight(0.15, D, 0.7), Elbow((-1) ** i * math.pi / 2, 0.06, D, 0.7)]
    segs += [Cone(0.05, D, 0.065, 0.6), Straight(0.1, 0.065, 0.6)]
    return Network(segs, direction=0.0)


def inside_points(net: Network, n: int, fill: float = 0.98) -> tuple[np.ndarray, np.ndarray]:
    s = RNG.uniform(0, net.total_length, n)
    lateral = RNG.uniform(-0.5, 0.5, n) * fill * net.diameter(s)
    return net.point(s) + lateral[:, None] * net.normal(s), s


def fields(q) -> dict[str, np.ndarray]:
    out = {k: getattr(q, k) for k in ("s", "segment", "offset", "distance", "point", "tangent",
                                      "normal", "curvature", "diameter")}
    for side in ("left", "right"):
        w = getattr(q, side)
        for k in ("clearance", "normal", "tangent", "point", "s", "segment", "mu", "curvature"):
            out[f"{side}.{k}"] = getattr(w, k)
    out["rows"] = np.stack(q.rows, axis=1)   # (N, 2, 8): per point its left and right row
    return out


# ------------------------------------------------------------------ analytic cases
def test_straight_vertical_analytic():
    net = Network([Straight(1.0, D, 0.7)], start=(0.0, 0.0), direction=math.pi / 2)
    x = RNG.uniform(-0.03, 0.03, 40)
    y = RNG.uniform(0.05, 0.95, 40)
    q = net.query(np.c_[x, y])
    assert q.s == pytest.approx(y, abs=1e-15)
    assert q.offset == pytest.approx(-x, abs=1e-15)        # left normal of "up" is -x
    assert q.left.clearance == pytest.approx(D / 2 + x, abs=1e-15)
    assert q.right.clearance == pytest.approx(D / 2 - x, abs=1e-15)
    assert q.left.normal == pytest.approx(np.tile([1.0, 0.0], (40, 1)), abs=1e-15)
    assert q.right.normal == pytest.approx(np.tile([-1.0, 0.0], (40, 1)), abs=1e-15)
    assert q.left.tangent == pytest.approx(np.tile([0.0, 1.0], (40, 1)), abs=1e-15)
    assert q.left.point == pytest.approx(np.c_[np.full(40, -D / 2), y], abs=1e-15)
    assert q.right.point == pytest.approx(np.c_[np.full(40, D / 2), y], abs=1e-15)
    assert np.all(q.left.mu == 0.7) and np.all(q.curvature == 0.0)


def test_points_outside_the_wall_have_negative_clearance():
    net = Network([Straight(1.0, D, 0.7)], direction=0.0)       # along +x
    q = net.query(np.array([[0.5, D / 2 + 0.001], [0.5, -D / 2 - 0.0004]]))
    assert q.left.clearance[0] == pytest.approx(-0.001, abs=1e-15)
    assert q.right.clearance[1] == pytest.approx(-0.0004, abs=1e-15)
    # The inward normal still points into the pipe.
    assert q.left.normal[0] == pytest.approx([0.0, -1.0])
    assert q.right.normal[1] == pytest.approx([0.0, 1.0])


def test_cone_wall_is_tilted():
    h0, h1, length = 0.05, 0.0325, 0.1
    net = Network([Cone(length, 2 * h0, 2 * h1, 0.7)], direction=0.0)   # along +x
    x = RNG.uniform(0.02, 0.08, 30)
    y = RNG.uniform(-0.025, 0.025, 30)
    p = np.c_[x, y]
    q = net.query(p)
    lw = math.hypot(length, h1 - h0)
    w = np.array([length, h1 - h0]) / lw                       # left wall direction
    n_left = np.array([w[1], -w[0]])                           # rotated -90 deg: inward
    expected = (p - [0.0, h0]) @ n_left
    assert q.left.clearance == pytest.approx(expected, abs=1e-15)
    assert q.left.normal == pytest.approx(np.tile(n_left, (30, 1)), abs=1e-15)
    assert q.left.tangent == pytest.approx(np.tile(w, (30, 1)), abs=1e-15)
    w_r = np.array([length, h0 - h1]) / lw
    n_right = np.array([-w_r[1], w_r[0]])
    assert q.right.clearance == pytest.approx((p - [0.0, -h0]) @ n_right, abs=1e-15)
    assert q.right.normal == pytest.approx(np.tile(n_right, (30, 1)), abs=1e-15)
    # On the centre-line the perpendicular clearance is D/2 cos(atan(dD/ds / 2)), not D/2.
    s = np.array([0.03, 0.05, 0.07])
    qc = net.query(net.point(s))
    half_angle = math.atan((h1 - h0) / length)
    assert qc.offset == pytest.approx(np.zeros(3), abs=1e-15)
    assert qc.left.clearance == pytest.approx(net.diameter(s) / 2 * math.cos(half_angle),
                                              abs=1e-15)
    assert qc.right.clearance == pytest.approx(qc.left.clearance, abs=1e-15)


@pytest.mark.parametrize("turn", [+1, -1])
def test_elbow_distances_to_bend_centre(turn):
    rc, angle = 0.1, turn * math.pi / 2
    net = Network([Elbow(angle, rc, D, 0.7)], start=(0.0, 0.0), direction=0.0)
    c = np.array(net.placed[0].centre)
    assert c == pytest.approx([0.0, turn * rc])
    beta = RNG.uniform(0.05, math.pi / 2 - 0.05, 40)
    r = RNG.uniform(rc - 0.03, rc + 0.03, 40)
    radial0 = -turn * np.array([0.0, 1.0])                     # centre -> start point
    # Rotate the start radial by turn * beta about the centre.
    cb, sb = np.cos(turn * beta), np.sin(turn * beta)
    radial = np.c_[radial0[0] * cb - radial0[1] * sb, radial0[0] * sb + radial0[1] * cb]
    p = c + r[:, None] * radial
    q = net.query(p)
    assert q.s == pytest.approx(rc * beta, abs=1e-15)
    inner, outer = r - (rc - D / 2), (rc + D / 2) - r
    left, right = (inner, outer) if turn > 0 else (outer, inner)
    assert q.left.clearance == pytest.approx(left, abs=1e-15)
    assert q.right.clearance == pytest.approx(right, abs=1e-15)
    assert q.offset == pytest.approx(turn * (rc - r), abs=1e-15)
    # Inward normals are radial: away from the centre on the inner wall, towards it on
    # the outer wall.
    out = (p - c) / r[:, None]
    assert q.left.normal == pytest.approx(turn * out, abs=1e-14)
    assert q.right.normal == pytest.approx(-turn * out, abs=1e-14)
    assert q.curvature == pytest.approx(np.full(40, turn / rc))


def test_centre_line_points_have_offset_zero_and_half_diameter_clearance():
    net = mixed()
    s = np.concatenate([np.linspace(ps.s_start, ps.s_end, 9)[1:-1] for ps in net
                        if not isinstance(ps.segment, Cone)])
    q = net.query(net.point(s), s)
    assert q.offset == pytest.approx(np.zeros_like(s), abs=1e-15)
    assert q.s == pytest.approx(s, abs=1e-14)
    assert q.left.clearance == pytest.approx(net.diameter(s) / 2, abs=1e-15)
    assert q.right.clearance == pytest.approx(net.diameter(s) / 2, abs=1e-15)


def test_points_on_the_walls_have_zero_clearance():
    net = mixed()
    s = np.linspace(0, net.total_length, 301)
    left, right = net.wall_points(s)
    ql, qr = net.query(left, s), net.query(right, s)
    assert np.abs(ql.left.clearance).max() < 1e-15 * 10
    assert np.abs(qr.right.clearance).max() < 1e-15 * 10
    assert ql.left.point == pytest.approx(left, abs=1e-15)
    # On a wall the normal is still a unit vector into the pipe.
    assert np.linalg.norm(ql.left.normal, axis=1) == pytest.approx(np.ones(301))
    assert (ql.left.normal * ql.normal).sum(axis=1).max() < 0      # against +normal side


# ------------------------------------------------------------------ exactness
def test_clearances_equal_brute_force_distance_to_the_walls():
    """Dense samples of the walls bound the exact distance from above, within half the
    sample spacing; this covers kinks, cone/elbow joints and both turn directions."""
    for net in (mixed(), reducer_network(cone_length=0.02), serpentine(3)):
        p, _ = inside_points(net, 400)
        q = net.query(p)
        s = np.linspace(0, net.total_length, 200_001)
        ds = s[1] - s[0]
        for side, (wall, clear) in zip(("left", "right"), zip(net.wall_points(s),
                                       (q.left.clearance, q.right.clearance))):
            brute, _ = cKDTree(wall).query(p)
            gap = brute - clear
            assert gap.min() > -1e-12, side          # never farther than a real wall point
            assert gap.max() < ds, side
        brute_c, k = cKDTree(net.point(s)).query(p)
        assert np.all(brute_c - q.distance > -1e-12) and np.all(brute_c - q.distance < ds)
        assert np.abs(s[k] - q.s).max() < 0.01      # same place along the pipe


def test_normals_are_unit_inward_and_consistent():
    net = mixed()
    p, _ = inside_points(net, 300)
    q = net.query(p)
    for w in (q.left, q.right):
        assert np.linalg.norm(w.normal, axis=1) == pytest.approx(np.ones(300), abs=1e-14)
        assert np.linalg.norm(w.tangent, axis=1) == pytest.approx(np.ones(300), abs=1e-14)
        assert np.abs((w.normal * w.tangent).sum(axis=1)).max() < 1e-14
        assert (w.tangent * q.tangent).sum(axis=1).min() > 0.5      # along increasing s
        # Point = wall point + clearance * inward normal.
        assert p == pytest.approx(w.point + w.clearance[:, None] * w.normal, abs=1e-14)
        assert w.clearance.min() > 0
        # A small step from the wall point along the normal goes into the pipe by that much.
        step = 1e-5
        inner = net.query(w.point + step * w.normal)
        got = inner.left.clearance if w is q.left else inner.right.clearance
        assert got == pytest.approx(np.full(300, step), abs=1e-9)


def test_convex_kink_vertex_is_the_closest_wall_point():
    # Where the cone ends the wall turns away from the inside: a convex corner.
    net = reducer_network(D1=0.1, D2=0.065, first_length=0.5, cone_length=0.1,
                          second_length=0.5, direction_deg=0.0)
    v = np.array([0.6, 0.0325])
    w = np.array([0.1, 0.0325 - 0.05])
    n_cone = np.array([w[1], -w[0]]) / np.linalg.norm(w)
    bis = (n_cone + [0.0, -1.0]) / np.linalg.norm(n_cone + [0.0, -1.0])
    q = net.query(v + 0.01 * bis)
    assert q.left.clearance[0] == pytest.approx(0.01, abs=1e-15)
    assert q.left.point[0] == pytest.approx(v, abs=1e-15)
    assert q.left.normal[0] == pytest.approx(bis, abs=1e-14)


def _segment_distance(p: np.ndarray, a: list[float], b: list[float]) -> np.ndarray:
    a, b = np.asarray(a), np.asarray(b)
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1)


def test_concave_kink_takes_the_nearer_wall():
    # Where the cone starts the wall turns inwards: a concave corner. The clearance is the
    # smaller of the distances to the straight wall piece and to the cone wall piece;
    # points a little before the joint are already closer to the cone wall.
    net = reducer_network(D1=0.1, D2=0.065, first_length=0.5, cone_length=0.1,
                          second_length=0.5, direction_deg=0.0)
    x = np.linspace(0.495, 0.505, 101)
    for y in (0.045, 0.04, 0.0):
        p = np.c_[x, np.full_like(x, y)]
        q = net.query(p)
        expected = np.minimum(_segment_distance(p, [0.0, 0.05], [0.5, 0.05]),
                              _segment_distance(p, [0.5, 0.05], [0.6, 0.0325]))
        assert q.left.clearance == pytest.approx(expected, abs=1e-15)
        before = (x < 0.5) & (expected < 0.05 - y - 1e-6)
        assert before.any() and np.all(q.left.segment[before] == 1)


# ------------------------------------------------------------------ joints, continuity
def test_results_are_continuous_across_joints():
    for net in (mixed(), serpentine(2)):
        for sj in net.joints:
            s = sj + np.linspace(-2e-3, 2e-3, 401)
            h = s[1] - s[0]
            for lateral in (-0.02, 0.0, 0.015):
                p = net.point(s) + lateral * net.normal(s)
                q = net.query(p)
                step = np.linalg.norm(np.diff(p, axis=0), axis=1).max()
                for w in (q.left, q.right):
                    # A distance function is 1-Lipschitz.
                    assert np.abs(np.diff(w.clearance)).max() <= step * (1 + 1e-9) + 1e-15
                assert np.abs(np.diff(q.s)).max() < 3 * h
                assert np.abs(np.diff(q.offset)).max() < 1e-9 + 3 * h * abs(lateral)
                assert np.abs(np.diff(q.tangent, axis=0)).max() < 100 * h


def test_points_near_joints_get_the_segment_of_their_closest_point():
    net = mixed()
    s = np.concatenate([sj + np.linspace(-1e-3, 1e-3, 21) for sj in net.joints])
    p = net.point(s) + 0.01 * net.normal(s)
    q = net.query(p, s)
    assert q.s == pytest.approx(s, abs=1e-13)
    s0 = np.array([ps.s_start for ps in net])[q.segment]
    s1 = np.array([ps.s_end for ps in net])[q.segment]
    assert np.all((q.s >= s0 - 1e-15) & (q.s <= s1 + 1e-15))
    assert q.point == pytest.approx(net.point(q.s), abs=1e-14)
    assert q.tangent == pytest.approx(net.tangent(q.s), abs=1e-12)
    assert q.diameter == pytest.approx(net.diameter(q.s), abs=1e-15)


def test_points_beyond_the_open_ends_clamp_to_the_ends():
    net = Network([Straight(1.0, D, 0.7)], direction=0.0)       # along +x, open ends
    p = np.array([[-0.02, 0.01], [1.03, -0.004]])
    q = net.query(p)
    assert q.s == pytest.approx([0.0, 1.0])
    assert q.offset == pytest.approx([0.01, -0.004], abs=1e-15)  # lateral part only
    assert q.distance == pytest.approx(np.hypot([0.02, 0.03], [0.01, 0.004]))
    # The centre-line frame is the end's, not the direction to the point.
    assert q.normal == pytest.approx(np.array([[0.0, 1.0], [0.0, 1.0]]), abs=1e-15)
    assert q.tangent == pytest.approx(np.array([[1.0, 0.0], [1.0, 0.0]]), abs=1e-15)
    # The walls end at the rim: the closest wall point is the rim corner.
    assert q.left.point == pytest.approx(np.array([[0.0, D / 2], [1.0, D / 2]]), abs=1e-15)
    assert q.left.clearance == pytest.approx(np.hypot([0.02, 0.03], [D / 2 - 0.01,
                                                                      D / 2 + 0.004]))


def test_wall_friction_comes_from_the_wall_segment():
    net = Network([Straight(0.5, D, 0.7), Straight(0.3, D, 0.55), Straight(0.5, D, 0.7)])
    q = net.query(np.array([[0.0, 0.2], [0.01, 0.6], [-0.01, 1.1]]), [0.2, 0.6, 1.1])
    assert list(q.left.mu) == [0.7, 0.55, 0.7]
    assert list(q.right.segment) == [0, 1, 2]


# ------------------------------------------------------------------ vectorisation, warm start
def test_vectorised_equals_scalar_loop():
    net = serpentine(4)
    p, s = inside_points(net, 60)
    for guess in (None, s):
        vec = fields(net.query(p, guess))
        for i in range(len(p)):
            one = fields(net.query(p[i], None if guess is None else guess[i]))
            for key, value in vec.items():
                np.testing.assert_allclose(one[key][0], value[i], rtol=1e-13, atol=1e-15,
                                           err_msg=key)


def test_warm_start_equals_global_search():
    net = serpentine(12)
    p, s = inside_points(net, 400)
    guess = np.clip(s + RNG.uniform(-0.03, 0.03, s.size), 0, net.total_length)
    warm = net.query(p, guess)
    cold = net.query(p)
    assert cold.fallback.all()
    assert warm.fallback.mean() < 0.1          # the window answered almost every point
    for key, value in fields(cold).items():
        np.testing.assert_allclose(fields(warm)[key], value, rtol=0, atol=1e-15, err_msg=key)


def test_poor_guess_falls_back_to_the_global_search():
    net = serpentine(12)
    p, s = inside_points(net, 50)
    far = s > 1.0
    bad = net.query(p, np.zeros_like(s))        # every guess at the inlet
    cold = net.query(p)
    assert bad.fallback[far].all()
    for key, value in fields(cold).items():
        np.testing.assert_allclose(fields(bad)[key], value, rtol=0, atol=1e-15, err_msg=key)


def test_query_input_shapes():
    net = mixed()
    assert net.query([0.1, 0.0]).s.shape == (1,)
    assert net.query(np.zeros((3, 2)), 0.1).s.shape == (3,)      # scalar guess broadcasts
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        net.query(np.zeros((3, 3)))
    for small_or_long in (reducer_network(), serpentine(4)):   # searched whole, windowed
        with pytest.raises(ValueError, match="s_guess"):
            small_or_long.query(np.zeros((3, 2)), np.zeros(2))


# ------------------------------------------------------------------ the compiled query
def random_network(seed: int) -> Network:
    """Straights, cones and elbows of random sizes and turns, diameters continuous (drawn
    again where the pipe would run into itself)."""
    rng = np.random.default_rng(seed)
    while True:
        try:
            return _random_segments(rng)
        except PipeSpecError:
            continue


def _random_segments(rng: np.random.Generator) -> Network:
    d, segs = rng.uniform(0.05, 0.1), []
    for _ in range(int(rng.integers(1, 14))):
        kind = rng.choice(["straight", "cone", "elbow"])
        mu = float(rng.uniform(0.3, 0.9))
        if kind == "straight":
            segs.append(Straight(float(rng.uniform(0.02, 0.4)), d, mu))
        elif kind == "cone":
            d1 = float(np.clip(d * rng.uniform(0.7, 1.3), 0.04, 0.12))
            segs.append(Cone(float(rng.uniform(0.03, 0.2)), d, d1, mu))
            d = d1
        else:
            segs.append(Elbow(float(rng.choice([-1, 1]) * rng.uniform(0.1, 2.6)), float(rng.uniform(1.0, 3.0) * d),
                              d, mu))
    return Network(segs, start=tuple(rng.uniform(-1, 1, 2)), direction=float(rng.uniform(-math.pi, math.pi)))


def both(net: Network, points, guess) -> tuple[dict, dict]:
    t = net._walls
    args = t._inputs(points, guess)
    return fields(t.reference_query(*args)), fields(t.compiled.query(*args))


@pytest.mark.skipif(mixed()._walls.compiled is None, reason="no C compiler for cosim/pipe/c/walls.c")
@pytest.mark.parametrize("seed", range(16))
def test_the_compiled_query_gives_the_references_bits(seed):
    """c/walls.c against walls.py's numpy query: random networks, points inside, on and
    far outside the walls, good, poor and missing guesses."""
    net = random_network(seed)
    rng = np.random.default_rng(seed)
    s = rng.uniform(-0.05, net.total_length + 0.05, 300)
    lateral = rng.choice([0.0, 0.5, -0.5, 0.3, 3.0], s.size) * net.diameter(np.clip(s, 0, net.total_length))
    lateral += rng.normal(0, 0.01, s.size) * (rng.random(s.size) < 0.7)
    lateral += rng.choice([0.0, 1e-10, -1e-10, 1e-13], s.size)   # about the 1e-12 m of "on the wall"
    sc = np.clip(s, 0, net.total_length)
    points = net.point(sc) + lateral[:, None] * net.normal(sc)
    for guess in (None, sc, sc + rng.normal(0, 0.1, s.size), float(rng.uniform(0, net.total_length)),
                  np.where(rng.random(s.size) < 0.1, np.nan, sc)):
        ref, fast = both(net, points, guess)
        for key in ref:
            assert ref[key].tobytes() == fast[key].tobytes(), key
        assert np.array_equal(net._walls.reference_query(*net._walls._inputs(points, guess)).fallback,
                              net.query(points, guess).fallback)


def test_without_a_compiler_the_reference_answers(monkeypatch):
    from cosim.pipe import compiled_walls

    monkeypatch.setattr(compiled_walls, "_LIB", False)
    net = mixed()
    assert net._walls.compiled is None
    p, s = inside_points(net, 50)
    monkeypatch.undo()
    q_ref = fields(net.query(p, s))
    q_c = fields(mixed().query(p, s))
    for key in q_ref:
        assert q_ref[key].tobytes() == q_c[key].tobytes(), key


def test_a_network_pickles_with_its_compiled_query():
    """A run's plots go to worker processes with the network: pickled, the copy builds
    its own compiled query and answers the same."""
    import pickle

    net = mixed()
    copy = pickle.loads(pickle.dumps(net))
    assert (copy._walls.compiled is None) == (net._walls.compiled is None)
    p, s = inside_points(net, 20)
    a, b = fields(net.query(p, s)), fields(copy.query(p, s))
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key


def test_a_wall_row_is_the_robots_wall_row():
    """NetworkWalls hands the query's rows to the robot as they are: the same fields in
    the same order (the robot calls the curvature kappa)."""
    from cosim.pipe.walls import ROW_FIELDS
    from cosim.robot.bodies import WALL_FIELDS

    assert WALL_FIELDS == tuple("kappa" if f == "curvature" else f for f in ROW_FIELDS)
    q = mixed().query(inside_points(mixed(), 10)[0])
    for w, rows in zip((q.left, q.right), q.rows):
        assert np.array_equal(rows, np.column_stack([w.point, w.normal, w.tangent, w.curvature, w.mu]))
