"""A pipe network: segments placed end to end along a tangent-continuous centre-line.

Planar, in the vertical plane: x horizontal, y up (gravity along -y). Positions are
handled internally as complex numbers x + iy, which keeps the rotations of the elbow
geometry to one multiplication. The public functions take and return float arrays:
arc length s (m) in, points/vectors as (..., 2) arrays out.
"""
from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .errors import PipeSpecError
from .segments import Cone, Elbow, Segment, Straight
from .walls import WallQuery, WallTables

if TYPE_CHECKING:
    from .compiled_walls import CompiledWalls

# Diameters of consecutive segments may differ by this much (m) without a reducer:
# a rounding-level mismatch, far below any real step in a pipe.
DIAMETER_TOLERANCE = 1e-4


class Bounds(NamedTuple):
    """Axis-aligned box holding both walls (m)."""

    xmin: float
    ymin: float
    xmax: float
    ymax: float

    @property
    def width(self) -> float:
        return self.xmax - self.xmin

    @property
    def height(self) -> float:
        return self.ymax - self.ymin


@dataclass(frozen=True)
class PlacedSegment:
    """A segment with its place in the network (m, rad)."""

    index: int
    segment: Segment
    s_start: float
    s_end: float
    start: tuple[float, float]          # centre-line start point
    end: tuple[float, float]            # centre-line end point
    direction_start: float              # centre-line direction angle at the start
    direction_end: float
    centre: tuple[float, float] | None  # bend centre of an elbow, else None

    @property
    def length(self) -> float:
        return self.s_end - self.s_start


def _xy(z: complex) -> tuple[float, float]:
    return (float(z.real), float(z.imag))


def _as_xy(z: np.ndarray) -> np.ndarray:
    """complex array (...) -> float array (..., 2) (a copy-free view when contiguous)."""
    z = np.asarray(z, dtype=np.complex128)
    flat = np.ascontiguousarray(z.reshape(-1))      # 0-d too: a scalar s gives shape (2,)
    return flat.view(np.float64).reshape(z.shape + (2,))


class Network:
    """Segments placed from `start` (m) heading `direction` (rad; pi/2 = vertically up).

    Arc-length functions take s in [0, total_length] (scalar or array) and are
    vectorised; query() answers closest-wall questions for arrays of points.
    """

    def __init__(self, segments: Sequence[Segment], start: Sequence[float] = (0.0, 0.0),
                 direction: float = math.pi / 2,
                 diameter_tolerance: float = DIAMETER_TOLERANCE,
                 check_overlap: bool = True) -> None:
        segments = tuple(segments)
        if not segments:
            raise PipeSpecError("a pipe network needs at least one segment")
        for i, seg in enumerate(segments):
            if not isinstance(seg, (Straight, Cone, Elbow)):
                raise PipeSpecError(f"segment[{i}] is {type(seg).__name__}, "
                                    f"not a Straight, Cone/Reducer or Elbow")
        check_continuity(segments, diameter_tolerance)
        if len(start) != 2 or not all(math.isfinite(float(v)) for v in start):
            raise PipeSpecError(f"start must be two finite coordinates [x, y] in m, got {start!r}")
        if not math.isfinite(direction):
            raise PipeSpecError(f"direction must be a finite angle, got {direction!r}")
        self.segments: tuple[Segment, ...] = segments
        self.start = (float(start[0]), float(start[1]))
        self.direction = float(direction)
        self._place()
        if check_overlap:
            self._check_overlap()
        self._walls = WallTables(self)

    # ---------------------------------------------------------------- placement
    def _place(self) -> None:
        m = len(self.segments)
        self._s0 = np.zeros(m)
        self._len = np.zeros(m)
        self._isarc = np.zeros(m, dtype=bool)
        self._th0 = np.zeros(m)
        self._kap = np.zeros(m)
        self._sgn = np.zeros(m)
        self._rc = np.zeros(m)
        self._p0 = np.zeros(m, dtype=np.complex128)
        self._cen = np.zeros(m, dtype=np.complex128)
        self._d0 = np.zeros(m)
        self._d1 = np.zeros(m)
        self._mu = np.zeros(m)
        placed = []
        p = complex(*self.start)
        th = self.direction
        s = 0.0
        for i, seg in enumerate(self.segments):
            t0 = complex(math.cos(th), math.sin(th))
            length = seg.length
            self._s0[i], self._len[i], self._th0[i], self._p0[i] = s, length, th, p
            self._d0[i], self._d1[i], self._mu[i] = seg.diameter_in, seg.diameter_out, seg.mu
            if isinstance(seg, Elbow):
                sg = 1.0 if seg.angle > 0 else -1.0
                c = p + sg * seg.centreline_radius * 1j * t0      # centre on the turning side
                end = c + (p - c) * complex(math.cos(seg.angle), math.sin(seg.angle))
                self._isarc[i], self._sgn[i], self._rc[i] = True, sg, seg.centreline_radius
                self._kap[i] = sg / seg.centreline_radius
                self._cen[i] = c
                th_end = th + seg.angle
                centre = _xy(c)
            else:
                end = p + length * t0
                self._cen[i] = p
                th_end = th
                centre = None
            placed.append(PlacedSegment(i, seg, s, s + length, _xy(p), _xy(end), th, th_end,
                                        centre))
            p, th, s = end, th_end, s + length
        self._dsl = (self._d1 - self._d0) / self._len      # dD/ds, nonzero only in cones
        self._bounds_s = np.append(self._s0[1:], s)
        self.placed: tuple[PlacedSegment, ...] = tuple(placed)
        self._total = s
        self.end = _xy(p)
        self.direction_end = th

    def _check_overlap(self) -> None:
        """Reject a pipe that runs into itself (a loop, a long elbow onto its own inlet).

        A tube of radius D/2 around a centre-line is free of self-contact iff the
        centre-line's reach is >= D/2; then points more than pi D/2 apart along it are at
        least D apart in space. Checked on samples D_min/8 apart (misses only contacts
        shallower than that spacing).
        """
        dmin = float(min(self._d0.min(), self._d1.min()))
        dmax = float(max(self._d0.max(), self._d1.max()))
        if self._total <= math.pi * dmin / 2:
            return
        n = int(min(200_000, math.ceil(self._total / (dmin / 8)))) + 1
        s = np.linspace(0.0, self._total, n)
        pts = self.point(s)
        pairs = _close_pairs(pts, dmax * (1 - 1e-9))
        if not len(pairs):
            return
        a, b = pairs[:, 0], pairs[:, 1]
        da, db = self.diameter(s[a]), self.diameter(s[b])
        gap = np.linalg.norm(pts[a] - pts[b], axis=1) - (da + db) / 2
        far = np.abs(s[a] - s[b]) > math.pi * np.maximum(da, db) / 2
        bad = far & (gap < -1e-9)
        if bad.any():
            k = np.flatnonzero(bad)[np.argmin(gap[bad])]
            s1, s2 = sorted((float(s[a[k]]), float(s[b[k]])))
            i1, i2 = (int(v) for v in self.segment_index(np.array([s1, s2])))
            dist = float(np.linalg.norm(pts[a[k]] - pts[b[k]]))
            raise PipeSpecError(
                f"the pipe runs into itself: the centre-line at s = {s1:.4g} m "
                f"(segment[{i1}], {self.segments[i1].kind}) and at s = {s2:.4g} m "
                f"(segment[{i2}], {self.segments[i2].kind}) is {dist * 1e3:.1f} mm apart, "
                f"less than the {(da[k] + db[k]) / 2 * 1e3:.1f} mm the two pipes need")

    # ---------------------------------------------------------------- basic facts
    @property
    def total_length(self) -> float:
        """Centre-line length (m)."""
        return self._total

    @property
    def joints(self) -> np.ndarray:
        """Arc length of every joint between consecutive segments (m)."""
        return self._s0[1:].copy()

    def __len__(self) -> int:
        return len(self.segments)

    def __iter__(self) -> Iterator[PlacedSegment]:
        return iter(self.placed)

    def __repr__(self) -> str:
        return (f"Network({len(self)} segments, {self.total_length:.4g} m, start {self.start}, "
                f"direction {math.degrees(self.direction):g} deg)")

    @property
    def bounds(self) -> Bounds:
        """Exact bounding box of both walls (elbow extremes included)."""
        xs: list[float] = []
        ys: list[float] = []
        for ps in self.placed:
            seg = ps.segment
            if isinstance(seg, Elbow):
                assert ps.centre is not None   # every placed elbow has its centre
                c = complex(*ps.centre)
                a0 = math.atan2(ps.start[1] - c.imag, ps.start[0] - c.real)
                a1 = a0 + seg.angle
                lo, hi = min(a0, a1), max(a0, a1)
                angles = [a0, a1] + [k * math.pi / 2 for k in
                                     range(math.ceil(lo / (math.pi / 2)),
                                           math.floor(hi / (math.pi / 2)) + 1)]
                for r in (seg.centreline_radius - seg.diameter / 2, seg.centreline_radius + seg.diameter / 2):
                    for a in angles:
                        xs.append(c.real + r * math.cos(a))
                        ys.append(c.imag + r * math.sin(a))
            else:
                n = complex(-math.sin(ps.direction_start), math.cos(ps.direction_start))
                for p, d in ((ps.start, seg.diameter_in), (ps.end, seg.diameter_out)):
                    for side in (1, -1):
                        q = complex(*p) + side * d / 2 * n
                        xs.append(q.real)
                        ys.append(q.imag)
        return Bounds(min(xs), min(ys), max(xs), max(ys))

    # ---------------------------------------------------------------- arc length
    def _locate(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = np.asarray(s, dtype=np.float64)
        tol = 1e-9 * max(1.0, self._total)
        if s.size and (s.min() < -tol or s.max() > self._total + tol):
            bad = s.min() if s.min() < -tol else s.max()
            raise ValueError(f"arc length s = {bad:g} m is outside the pipe; "
                             f"allowed: 0 <= s <= total_length = {self._total:g} m")
        j = np.searchsorted(self._bounds_s[:-1], s, side="right")
        return s, j, s - self._s0[j]

    def segment_index(self, s: np.ndarray | float) -> np.ndarray:
        """Index of the segment holding s (a joint belongs to the segment it starts)."""
        return self._locate(s)[1]

    def direction_at(self, s: np.ndarray | float) -> np.ndarray:
        """Centre-line direction angle (rad, from +x, counter-clockwise)."""
        _, j, u = self._locate(s)
        return self._th0[j] + self._kap[j] * u

    def _point_c(self, j: np.ndarray, u: np.ndarray) -> np.ndarray:
        t0 = np.exp(1j * self._th0[j])
        line = self._p0[j] + u * t0
        arc = self._cen[j] + (self._p0[j] - self._cen[j]) * np.exp(1j * self._kap[j] * u)
        return np.where(self._isarc[j], arc, line)

    def point(self, s: np.ndarray | float) -> np.ndarray:
        """Centre-line point(s), shape s.shape + (2,) (m)."""
        _, j, u = self._locate(s)
        return _as_xy(self._point_c(j, u))

    def tangent(self, s: np.ndarray | float) -> np.ndarray:
        """Unit tangent along increasing s, shape s.shape + (2,)."""
        return _as_xy(np.exp(1j * self.direction_at(s)))

    def normal(self, s: np.ndarray | float) -> np.ndarray:
        """Left unit normal (tangent rotated +90 deg), shape s.shape + (2,)."""
        return _as_xy(1j * np.exp(1j * self.direction_at(s)))

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Signed centre-line curvature d(direction)/ds (1/m; > 0 turning left)."""
        return self._kap[self._locate(s)[1]]

    def diameter(self, s: np.ndarray | float) -> np.ndarray:
        """Inner diameter (m), linear along a reducer."""
        _, j, u = self._locate(s)
        return self._d0[j] + self._dsl[j] * u

    def diameter_slope(self, s: np.ndarray | float) -> np.ndarray:
        """dD/ds (nonzero only in reducers)."""
        return self._dsl[self._locate(s)[1]]

    def mu(self, s: np.ndarray | float) -> np.ndarray:
        """Wall friction coefficient."""
        return self._mu[self._locate(s)[1]]

    def wall_points(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) wall points at arc length s: point +/- D/2 normal (exact for
        every segment type, the cone's wall too)."""
        _, j, u = self._locate(s)
        p = self._point_c(j, u)
        h = 0.5 * (self._d0[j] + self._dsl[j] * u)
        n = 1j * np.exp(1j * (self._th0[j] + self._kap[j] * u))
        return _as_xy(p + h * n), _as_xy(p - h * n)

    def sample(self, ds: float | None = None) -> np.ndarray:
        """Arc lengths covering the network: every joint exactly, elbows finely enough
        for smooth curves, at most `ds` apart (default: 1/200 of the length)."""
        ds = self._total / 200 if ds is None else float(ds)
        if not ds > 0:
            raise ValueError(f"ds must be > 0, got {ds!r}")
        parts = []
        for ps in self.placed:
            n = max(1, math.ceil(ps.length / ds))
            if isinstance(ps.segment, Elbow):
                n = max(n, math.ceil(abs(ps.segment.angle) / math.radians(2)))
            parts.append(np.linspace(ps.s_start, ps.s_end, n + 1)[:-1])
        parts.append(np.array([self._total]))
        return np.concatenate(parts)

    # ---------------------------------------------------------------- wall queries
    def centre_line_tables(self) -> dict[str, np.ndarray]:
        """Per segment: where it starts (s0; bounds: where the next one starts), the centre
        line's heading there and curvature, the diameter there and its slope (for code
        that evaluates direction_at and diameter itself: the gait in C)."""
        return {"bounds": self._bounds_s, "s0": self._s0, "th0": self._th0, "kap": self._kap, "d0": self._d0,
                "dsl": self._dsl}

    @property
    def compiled_walls(self) -> CompiledWalls | None:
        """The compiled wall query (cosim/pipe/c/walls.c), None without a C compiler."""
        return self._walls.compiled

    def query(self, points: np.ndarray, s_guess: np.ndarray | float | None = None
              ) -> WallQuery:
        """Closest centre-line point and both walls for points (N, 2) (or one (2,)).

        s_guess (N,) or scalar: previous arc lengths of the same points. With it the
        search looks at the guess's segment and two neighbours on each side, and falls
        back to the global search only for points it cannot vouch for. See walls.py.
        """
        return self._walls.query(points, s_guess)


def check_continuity(segments: Sequence[Segment],
                     tolerance: float = DIAMETER_TOLERANCE) -> None:
    """Consecutive segments must meet with the same diameter (a reducer bridges a change)."""
    for i in range(1, len(segments)):
        prev, seg = segments[i - 1], segments[i]
        a, b = prev.diameter_out, seg.diameter_in
        if abs(a - b) > tolerance:
            key = "diameter_in" if isinstance(seg, Cone) else "diameter"
            raise PipeSpecError(
                f"segment[{i}] ({seg.kind}): {key} = {b:g} m does not match the diameter "
                f"{a:g} m at the end of segment[{i - 1}] ({prev.kind}); the difference "
                f"{abs(a - b) * 1e3:g} mm exceeds the tolerance {tolerance * 1e3:g} mm. "
                f"A diameter change needs a reducer: insert a segment with type = \"reducer\", "
                f"diameter_in = {a:g}, diameter_out = {b:g} between them")


BRUTE_FORCE_PAIRS = 4000   # samples up to which all pairs are compared (a pipe of 35 m at D 75 mm)


def _close_pairs(pts: np.ndarray, r: float) -> np.ndarray:
    """Index pairs (i < j) of points at most r apart, (k, 2). Up to BRUTE_FORCE_PAIRS
    points by comparing all pairs in blocks (no scipy import at start-up: scipy.spatial
    alone is half a second), beyond by scipy's k-d tree."""
    n = len(pts)
    if n > BRUTE_FORCE_PAIRS:
        from scipy.spatial import cKDTree

        return cKDTree(pts).query_pairs(r, output_type="ndarray")
    out = []
    for i0 in range(0, n, 512):
        block = pts[i0:i0 + 512]
        d2 = np.sum((block[:, None, :] - pts[None, :, :]) ** 2, axis=-1)
        i, j = np.nonzero(d2 <= r * r)
        keep = j > i + i0
        out.append(np.c_[i[keep] + i0, j[keep]])
    return np.concatenate(out) if out else np.empty((0, 2), dtype=np.intp)
