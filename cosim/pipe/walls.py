"""Closest-point queries of points against the centre-line and both walls.

Every segment carries three curves: the centre-line (lateral offset 0), the left wall
(offset +D/2 along the left normal) and the right wall (offset -D/2). In a straight or a
cone each curve is a line segment (a cone's wall is tilted by atan(dD/ds / 2)); in an
elbow each is an arc about the bend centre (radius Rc, Rc -/+ D/2). The distance from a
point to a curve is the distance to the nearest point of that curve's piece in each
segment, clamped to the segment's extent, minimised over candidate segments. That makes
the clearance exact, also next to the kinks where a cone meets a straight, and
continuous (a distance function is 1-Lipschitz).

Clearance sign: positive inside the pipe. Where the closest wall point is a kink vertex,
the sign is taken from the piece's own inward normal at its end, which is right for kinks
below 90 deg (a cone wall always tilts less). The wall normal there is the direction
vertex -> point, so it turns continuously around a convex kink.

One arithmetic, whatever the machine: a query is written in real operations that IEEE 754
rounds exactly (+, -, *, /, sqrt, comparisons and selections) and libm's atan2, cos and
sin, never numpy's complex or transcendental loops, whose results depend on the CPU's
vector unit (fused multiply-adds, SVML). The compiled query (c/walls.c, the default) and
this module's numpy one, its reference, give the same bits (tests/test_pipe_walls.py).
A warm start looks at 5 candidate segments per point (the guess's segment and two each
side), the global search at all of them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .compiled_walls import CompiledWalls
    from .network import Network

WINDOW = np.arange(-2, 3)                   # candidate segments around the guess's one
_OUTER = np.abs(WINDOW) == 2                # window columns that cannot vouch for a minimum
# Curve rows: 0 centre-line, 1 left wall, 2 right wall.
_NL = np.array([1j, -1j, 1j])               # straight: left normal / inward normals, local
_SGC = np.array([-1.0, 1.0, -1.0])          # elbow: the same as multiples of sgn * radial
_TF = np.array([-1.0, 1.0, -1.0])[:, None]  # normal -> tangent along increasing s: (-tf ny, tf nx)
_TINY = 1e-12                               # m; closer than this the piece normal is used


@dataclass(slots=True)
class WallSide:
    """Closest point of one wall, per query point. Arrays (N,) or (N, 2), SI units."""

    clearance: np.ndarray   # distance from the point to this wall, > 0 inside the pipe
    normal: np.ndarray      # wall's inward unit normal at the closest wall point
    tangent: np.ndarray     # wall's unit tangent there, along increasing s
    point: np.ndarray       # the closest wall point
    s: np.ndarray           # centre-line arc length of that wall point
    segment: np.ndarray     # segment holding it
    mu: np.ndarray          # wall friction coefficient there
    curvature: np.ndarray   # signed curvature of this wall seen from inside the pipe, > 0 concave (1/m)


# A wall as one row per point (WallQuery.rows): point, normal, tangent, curvature, mu.
ROW_FIELDS = ("px", "py", "nx", "ny", "tx", "ty", "curvature", "mu")


@dataclass(slots=True)
class WallQuery:
    """Answer of Network.query for N points. Arrays (N,) or (N, 2), SI units."""

    s: np.ndarray           # closest centre-line arc length s*
    segment: np.ndarray     # segment holding s*
    offset: np.ndarray      # signed lateral offset of the point along normal(s*)
    distance: np.ndarray    # distance to the centre-line (= |offset| inside the network)
    point: np.ndarray       # centre-line point at s*
    tangent: np.ndarray     # centre-line unit tangent at s*
    normal: np.ndarray      # centre-line left unit normal at s*
    curvature: np.ndarray   # signed centre-line curvature at s* (1/m)
    diameter: np.ndarray    # inner diameter at s*
    left: WallSide          # wall on the +normal side
    right: WallSide         # wall on the -normal side
    fallback: np.ndarray    # True where the global search was used (bool)
    rows: tuple[np.ndarray, np.ndarray]   # left and right wall as (N, 8) rows of ROW_FIELDS


def side_curvatures(centre_curvature: np.ndarray, diameter: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Signed curvature of the left and of the right wall seen from inside the pipe (> 0
    concave) from the centre-line's: a left turn (c > 0) puts the bend centre on the left,
    so the left wall is the convex inner one, radius 1/c - D/2, the right wall the concave
    outer one."""
    c, half = np.asarray(centre_curvature), np.asarray(diameter) / 2
    return -c / (1 - c * half), c / (1 + c * half)


class WallTables:
    """Per-segment constants of the three curves, laid out for gathering by index."""

    def __init__(self, net: Network) -> None:
        m = len(net.segments)
        isarc, sgn, rc, length = net._isarc, net._sgn, net._rc, net._len
        t0 = np.exp(1j * net._th0)
        half = np.where(isarc, length / np.where(isarc, rc, 1.0), 0.0) / 2
        # An elbow's local frame is centred on the bend, x towards the middle of the arc,
        # so that atan2 returns the branch nearest the arc (any angle up to 360 deg).
        e_mid = -sgn * 1j * t0 * np.exp(1j * sgn * half)
        h0, h1 = net._d0 / 2, net._d1 / 2
        # Straight/cone curves in the local frame (origin: segment start, x along t0).
        lw = np.hypot(length, h1 - h0)
        dir_l = (length + 1j * (h1 - h0)) / lw
        dir_r = (length - 1j * (h1 - h0)) / lw
        ar = isarc[None, :]
        # In an elbow the line part must vanish: origin 0, direction 1, length 0.
        ow = np.where(ar, 0.0, np.stack([np.zeros(m), 1j * h0, -1j * h0]))
        cw = np.where(ar, 1.0, np.stack([np.ones(m), dir_l.conj(), dir_r.conj()]))
        lw3 = np.where(ar, 0.0, np.stack([length, lw, lw]))
        rw3 = np.where(ar, np.stack([rc, rc - sgn * h0, rc + sgn * h0]), 0.0)
        origin = np.where(isarc, net._cen, net._p0)
        frame = np.where(isarc, e_mid, t0)
        self.sc = np.vstack([origin, frame.conj(), ow, cw])          # (8, M) complex
        self.sr = np.vstack([half, lw3, rw3])                        # (7, M)
        # Per (curve, segment), flattened curve-major: index c * M + j.
        frame3 = np.stack([frame, np.where(isarc, e_mid, t0 * dir_l),
                           np.where(isarc, e_mid, t0 * dir_r)])
        nmul = np.where(ar, _SGC[:, None] * sgn, _NL[:, None])       # local piece normal
        self.pc = np.stack([frame3, nmul]).reshape(2, 3 * m)
        ratio = np.stack([np.ones(m), length / lw, length / lw])     # wall -> centre-line s
        per = [net._s0, sgn * rc, half * rc, net._mu, net._d0, net._dsl, net._kap]
        self.pr = np.vstack([ratio.reshape(-1)] + [np.tile(a, 3) for a in per])
        self.m = m
        self.window = np.minimum(np.maximum(np.arange(m)[:, None] + WINDOW, 0), m - 1)
        self.interior = np.ones(m, dtype=bool)
        self.interior[[0, -1]] = False
        self.dmax = np.maximum(net._d0, net._d1)
        self.joints = net._s0[1:].copy()
        self._curve = (np.arange(3) * m)[:, None]
        self._cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._all: dict[int, np.ndarray] = {}

        # The same tables in real rows for the kernels: the solve's (origin, frame, curve
        # origins and directions as re rows then im rows, then sr) and the finish's.
        self.solve_table = np.ascontiguousarray(np.vstack([self.sc.real, self.sc.imag, self.sr]))   # (23, M)
        self.finish_table = np.ascontiguousarray(np.vstack([self.pc.real, self.pc.imag, self.pr]))  # (12, 3M)
        self.compiled = _compiled(self)

    def __getstate__(self) -> dict:
        # the compiled query holds the tables' addresses: built again where unpickled
        return {k: v for k, v in vars(self).items() if k != "compiled"}

    def __setstate__(self, state: dict) -> None:
        vars(self).update(state)
        self.compiled = _compiled(self)

    def _all_idx(self, n: int) -> np.ndarray:
        if n not in self._all:
            self._all[n] = np.ascontiguousarray(np.broadcast_to(np.arange(self.m), (n, self.m)))
        return self._all[n]

    def query(self, points: np.ndarray, s_guess: np.ndarray | float | None = None) -> WallQuery:
        p, guess = self._inputs(points, s_guess)
        if self.compiled is not None:
            return self.compiled.query(p, guess)
        return self.reference_query(p, guess)

    def _inputs(self, points: np.ndarray, s_guess: np.ndarray | float | None) -> tuple[np.ndarray, np.ndarray | None]:
        """Points (N, 2) contiguous float64 and the guesses (N,) or None."""
        if (type(points) is np.ndarray and points.dtype == np.float64 and points.ndim == 2 and points.shape[1] == 2
                and points.flags.c_contiguous and type(s_guess) is np.ndarray and s_guess.dtype == np.float64
                and s_guess.shape == (points.shape[0],) and s_guess.flags.c_contiguous):
            return points, s_guess   # the robot's every query: nothing to convert
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts[None, :]
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got {np.shape(points)}")
        n = pts.shape[0]
        if s_guess is not None and np.ndim(s_guess) and np.shape(s_guess) != (n,):
            raise ValueError(f"s_guess must be a scalar or have shape ({n},), "
                             f"got {np.shape(s_guess)}")
        guess = None if s_guess is None else np.ascontiguousarray(np.broadcast_to(s_guess, (n,)), dtype=np.float64)
        return np.ascontiguousarray(pts), guess

    # ------------------------------------------------------------------ reference kernel
    def reference_query(self, p: np.ndarray, guess: np.ndarray | None) -> WallQuery:
        """The query in numpy (the reference of c/walls.c, and its stand-in without gcc)."""
        n = p.shape[0]
        px, py = p[:, 0], p[:, 1]
        if guess is None or self.m <= WINDOW.size:
            # A short network is searched whole: as cheap as a window, nothing to vouch for.
            fallback = np.full(n, guess is None)
            r = self._solve(px, py, self._all_idx(n))
        else:
            jg = np.searchsorted(self.joints, guess, side="right")
            r = self._solve(px, py, self.window.take(jg, axis=0))
            j, dist, kk = r[0], r[3], r[8]
            # The window cannot vouch for a minimum on its outer segments (the minimum
            # may continue beyond), nor for a point far outside the pipe.
            fallback = ((_OUTER.take(kk) & self.interior.take(j)).any(axis=0)
                        | (dist[0] > self.dmax.take(j[0])))
            if fallback.any():
                f = np.flatnonzero(fallback)
                for full, part in zip(r, self._solve(px[f], py[f], self._all_idx(f.size))):
                    full[..., f] = part
        return self._finish(px, py, r, fallback)

    def _solve(self, px: np.ndarray, py: np.ndarray, idx: np.ndarray) -> list[np.ndarray]:
        """Closest points of the three curves among candidate segments idx (n, K): per
        curve and point the segment, the point minus its foot (x, y, local axes), the
        distance, the line and elbow parameters, the elbow's radial unit, the column."""
        n, k = idx.shape
        g = self.solve_table.take(idx.reshape(-1), axis=1).reshape(23, n, k)
        dx, dy = px[:, None] - g[0], py[:, None] - g[8]
        zr, zi = dx * g[1] - dy * g[9], dx * g[9] + dy * g[1]          # point in each segment's frame
        h = g[16]
        bc = _clip(_ATAN2(zi, zr).astype(np.float64), -h, h)          # elbow angle
        ec, es = _COS(bc).astype(np.float64), _SIN(bc).astype(np.float64)   # radial unit at the foot
        ar, ai = zr - g[2:5], zi - g[10:13]                            # straight: along each curve
        qr, qi = ar * g[5:8] - ai * g[13:16], ar * g[13:16] + ai * g[5:8]
        uw = _clip(qr, 0.0, g[17:20])
        xr, xi = qr - (uw + g[20:23] * ec), qi - g[20:23] * es         # point minus foot
        d = np.sqrt(xr * xr + xi * xi)
        kk = d.argmin(axis=-1)                                         # (3, n)
        b2, b3 = self._bases(n, k)
        f2, f3 = b2 + kk, b3 + kk
        return [idx.take(f2), xr.take(f3), xi.take(f3), d.take(f3), uw.take(f3), bc.take(f2), ec.take(f2),
                es.take(f2), kk]

    def _bases(self, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        key = (n, k)
        if key not in self._cache:
            self._cache[key] = (np.arange(n)[None, :] * k,
                                (np.arange(3 * n) * k).reshape(3, n))
        return self._cache[key]

    def _finish(self, px: np.ndarray, py: np.ndarray, r: list[np.ndarray], fallback: np.ndarray) -> WallQuery:
        j, xr, xi, dist, uw, bc, ec, es, _ = r
        g = self.finish_table.take(j + self._curve, axis=1)            # (12, 3, n)
        fr, fi, mr, mi = g[0], g[2], g[1], g[3]                        # frame, piece-normal multiplier
        nr, ni = mr * ec - mi * es, mr * es + mi * ec                  # local normal of the piece
        dot = xr * nr + xi * ni
        side = np.copysign(1.0, dot)
        ok = dist > _TINY   # on a wall the direction is undefined: the piece normal
        scale = side / np.where(ok, dist, 1.0)
        ur, ui = np.where(ok, xr * scale, nr), np.where(ok, xi * scale, ni)
        # On a smooth piece unit equals the piece normal; at a kink vertex it is vertex -> point.
        ur[0], ui[0] = nr[0], ni[0]
        normal = np.stack([ur * fr - ui * fi, ur * fi + ui * fr], axis=-1)   # (3, n, 2)
        tangent = np.stack([-_TF * normal[..., 1], _TF * normal[..., 0]], axis=-1)
        foot = np.stack([px - (xr * fr - xi * fi), py - (xr * fi + xi * fr)], axis=-1)
        u = uw * g[4] + bc * g[6] + g[7]                               # arc length inside the segment
        s = g[5] + u
        clear = side * dist
        mu = g[8]
        diameter = g[9][0] + g[10][0] * u[0]
        kappa = side_curvatures(g[11][0], diameter)
        rows = tuple(np.concatenate([foot[c], normal[c], tangent[c], kappa[c - 1][:, None], mu[c][:, None]], axis=1)
                     for c in (1, 2))
        left, right = (WallSide(clear[c], r[:, 2:4], r[:, 4:6], r[:, 0:2], s[c], j[c], r[:, 7], r[:, 6])
                       for c, r in zip((1, 2), rows))
        return WallQuery(s[0], j[0], dot[0], dist[0], foot[0], tangent[0], normal[0], g[11][0], diameter, left, right,
                         fallback, (rows[0], rows[1]))


def _compiled(tables: WallTables) -> CompiledWalls | None:
    # imported here: compiled_walls builds on this module's classes
    from .compiled_walls import compiled_walls

    return compiled_walls(tables)


def _clip(x: np.ndarray, lo: np.ndarray | float, hi: np.ndarray | float) -> np.ndarray:
    """min(max(x, lo), hi) by comparison and selection, as c/walls.c writes it."""
    return np.where(x < lo, lo, np.where(x > hi, hi, x))


# libm's functions, element by element (numpy's own loops differ by CPU)
_ATAN2, _COS, _SIN = np.frompyfunc(math.atan2, 2, 1), np.frompyfunc(math.cos, 1, 1), np.frompyfunc(math.sin, 1, 1)
