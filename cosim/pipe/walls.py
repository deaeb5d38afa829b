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

Speed: positions are complex numbers, and one call is about 50 numpy operations on
(curve, point, candidate) arrays whatever the number of points; a warm start looks at 5
candidate segments per point (the guess's segment and two each side), the global search
at all of them.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .network import Network

WINDOW = np.arange(-2, 3)                   # candidate segments around the guess's one
_OUTER = np.abs(WINDOW) == 2                # window columns that cannot vouch for a minimum
# Curve rows: 0 centre-line, 1 left wall, 2 right wall.
_NL = np.array([1j, -1j, 1j])               # straight: left normal / inward normals, local
_SGC = np.array([-1.0, 1.0, -1.0])          # elbow: the same as multiples of sgn * radial
_TF = np.array([-1j, 1j, -1j])[:, None]     # normal -> tangent along increasing s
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

    def _bases(self, n: int, k: int) -> tuple[np.ndarray, np.ndarray]:
        key = (n, k)
        if key not in self._cache:
            self._cache[key] = (np.arange(n)[None, :] * k,
                                (np.arange(3 * n) * k).reshape(3, n))
        return self._cache[key]

    def _all_idx(self, n: int) -> np.ndarray:
        if n not in self._all:
            self._all[n] = np.ascontiguousarray(np.broadcast_to(np.arange(self.m), (n, self.m)))
        return self._all[n]

    # ------------------------------------------------------------------ kernel
    def _solve(self, p: np.ndarray, idx: np.ndarray) -> list[np.ndarray]:
        """Closest points of the three curves among candidate segments idx (n, K)."""
        n, k = idx.shape
        flat = idx.reshape(-1)
        gc = self.sc.take(flat, axis=1).reshape(8, n, k)
        gr = self.sr.take(flat, axis=1).reshape(7, n, k)
        z = (p[:, None] - gc[0]) * gc[1]                  # point in each segment's frame
        h = gr[0]
        bc = np.minimum(np.maximum(np.arctan2(z.imag, z.real), -h), h)  # elbow angle
        e = np.exp(1j * bc)                               # radial unit at the elbow foot
        q = (z - gc[2:5]) * gc[5:8]                       # straight: along each curve
        uw = np.minimum(np.maximum(q.real, 0.0), gr[1:4])
        diff = q - (uw + gr[4:7] * e)                     # point minus foot, local axes
        d = np.abs(diff)
        kk = d.argmin(axis=-1)                            # (3, n)
        b2, b3 = self._bases(n, k)
        f2, f3 = b2 + kk, b3 + kk
        return [idx.take(f2), diff.take(f3), d.take(f3), uw.take(f3), bc.take(f2),
                e.take(f2), kk]

    def query(self, points: np.ndarray, s_guess: np.ndarray | float | None = None
              ) -> WallQuery:
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim == 1:
            pts = pts[None, :]
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise ValueError(f"points must have shape (N, 2), got {np.shape(points)}")
        if not pts.flags.c_contiguous:
            pts = np.ascontiguousarray(pts)
        p = pts.view(np.complex128)[:, 0]
        n = p.shape[0]
        if s_guess is not None and np.ndim(s_guess) and np.shape(s_guess) != (n,):
            raise ValueError(f"s_guess must be a scalar or have shape ({n},), "
                             f"got {np.shape(s_guess)}")
        if s_guess is None or self.m <= WINDOW.size:
            # A short network is searched whole: as cheap as a window, nothing to vouch for.
            fallback = np.full(n, s_guess is None)
            r = self._solve(p, self._all_idx(n))
        else:
            jg = np.searchsorted(self.joints, s_guess, side="right")
            if jg.ndim == 0:
                jg = np.full(n, jg)
            r = self._solve(p, self.window.take(jg, axis=0))
            j, dist, kk = r[0], r[2], r[6]
            # The window cannot vouch for a minimum on its outer segments (the minimum
            # may continue beyond), nor for a point far outside the pipe.
            fallback = ((_OUTER.take(kk) & self.interior.take(j)).any(axis=0)
                        | (dist[0] > self.dmax.take(j[0])))
            if fallback.any():
                f = np.flatnonzero(fallback)
                for full, part in zip(r, self._solve(p[f], self._all_idx(f.size))):
                    full[..., f] = part
        return self._finish(p, r, fallback)

    def _finish(self, p: np.ndarray, r: list[np.ndarray], fallback: np.ndarray) -> WallQuery:
        j, diff, dist, uw, bc, e, _ = r
        j3 = j + self._curve
        gc = self.pc.take(j3, axis=1)
        gr = self.pr.take(j3, axis=1)
        frame = gc[0]
        nloc = gc[1] * e                                   # local normal of the piece
        dot = (diff * nloc.conj()).real
        side = np.copysign(1.0, dot)
        if dist.min() > _TINY:
            unit = diff * (side / dist)
        else:   # a point on a wall: the piece normal (the direction is undefined)
            ok = dist > _TINY
            unit = np.where(ok, side * diff / np.where(ok, dist, 1.0), nloc)
        # On a smooth piece unit equals nloc; at a kink vertex it is vertex -> point.
        unit[0] = nloc[0]
        normal = unit * frame
        tangent = _TF * normal
        foot = p - diff * frame
        u = uw * gr[0] + bc * gr[2] + gr[3]               # arc length inside the segment
        s = gr[1] + u
        n = p.shape[0]
        nrm = normal.view(np.float64).reshape(3, n, 2)
        tan = tangent.view(np.float64).reshape(3, n, 2)
        ft = foot.view(np.float64).reshape(3, n, 2)
        clear = side * dist
        mu = gr[4]
        j0 = j[0]
        left = WallSide(clear[1], nrm[1], tan[1], ft[1], s[1], j[1], mu[1])
        right = WallSide(clear[2], nrm[2], tan[2], ft[2], s[2], j[2], mu[2])
        return WallQuery(s[0], j0, dot[0], dist[0], ft[0], tan[0], nrm[0], gr[7][0],
                         gr[5][0] + gr[6][0] * u[0], left, right, fallback)
