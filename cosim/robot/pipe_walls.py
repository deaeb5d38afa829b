"""The robot's view of a cosim.pipe Network: local wall primitives and placement.

The robot integrates against exact local walls (a line or a circle per contact and wall,
contact.py); this adapter answers them from the pipe network's wall queries and places
the quasi-static starting posture at an arc length of the network.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from cosim.design import Posture
from cosim.master.kernel import WallsContext
from cosim.pipe import Network, WallQuery
from cosim.pipe.compiled_walls import BYTES_PER_POINT, CompiledWalls
from cosim.pipe.walls import side_curvatures

from .bodies import WALL_FIELDS
from .errors import RobotParameterError


def wall_curvature(centre_curvature: np.ndarray, diameter: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Signed wall curvature seen from inside the pipe (> 0 concave) from the centre-line's.

    A left turn (centre-line curvature c > 0) puts the bend centre on the left: the left
    wall is the convex inner wall, radius 1/c - D/2; the right wall the concave outer one.
    """
    left, right = side_curvatures(centre_curvature, diameter)
    return np.where(side > 0, left, right)


class NetworkWalls:
    """WallProvider over a Network, with a warm start per contact.

    RobotComponent asks for the own walls and then the opposite walls of the same points;
    one pipe query answers both: its left and right wall rows are laid out once, and each
    request picks its side per contact.
    """

    def __init__(self, net: Network):
        self.net = net
        self._points: np.ndarray | None = None
        self._q: WallQuery | None = None
        empty = np.empty((0, len(WALL_FIELDS)))
        self._rows: tuple[np.ndarray, np.ndarray] = (empty, empty)  # (left, right), (N, WALL_FIELDS)
        self._s_guess: np.ndarray | None = None

    def _query(self, points: np.ndarray) -> None:
        if self._points is None or self._points.shape != points.shape or not np.array_equal(self._points, points):
            guess = self._s_guess if self._s_guess is not None and len(self._s_guess) == len(points) else None
            q = self._q = self.net.query(points, guess)
            self._s_guess = q.s
            self._points = points.copy()
            self._rows = q.rows   # the pipe's ROW_FIELDS are the robot's WALL_FIELDS (kappa: curvature)

    def local_walls(self, points: np.ndarray, sides: np.ndarray) -> np.ndarray:
        self._query(np.asarray(points, dtype=float))
        left, right = self._rows
        return np.where((np.asarray(sides) > 0)[:, None], left, right)

    def frame(self, point: np.ndarray) -> np.ndarray:
        """Axis point, direction and arc length for the reference-point diagnostics.

        Taken at the contact of the last wall query nearest to `point` (M1's leading end is
        a few cm from M1's first contact): exact in straight pipe, and in an elbow the
        linearized arc length is off by about d^3 / (6 R^2), micrometres. Saves a second
        pipe query per refresh."""
        p = np.asarray(point, dtype=float).reshape(2)
        if self._q is None:
            q, k = self.net.query(p.reshape(1, 2)), 0
        else:
            q = self._q
            k = int(np.argmin(np.sum((self._points - p) ** 2, axis=1)))
        out = np.empty(5)
        out[0:2], out[2:4], out[4] = q.point[k], q.tangent[k], q.s[k]
        return out

    # -- in the stepping kernel (cosim.master.kernel.WallsContext) -----------------------
    def kernel_context(self, centres: np.ndarray, sides: np.ndarray, walls: np.ndarray) -> WallsContext | None:
        """The kernel's refresh of these walls at the robot's contact centres (n, 2) into its
        walls array; None without the compiled query."""
        compiled = self.net.compiled_walls
        if compiled is None:
            return None
        n = len(centres)
        ctx = WallsContext()
        ctx.fn, ctx.tables = compiled.addresses()
        self._blocks = [np.empty(n * BYTES_PER_POINT, dtype=np.uint8) for _ in range(2)]
        self._last = np.zeros((n, 2))
        self._sides = np.ascontiguousarray(sides, dtype=np.int64)
        ctx.block[0], ctx.block[1] = (b.ctypes.data for b in self._blocks)
        ctx.n, ctx.centres, ctx.last, ctx.sides, ctx.walls = (n, centres.ctypes.data, self._last.ctypes.data,
                                                              self._sides.ctypes.data, walls.ctypes.data)
        return ctx

    def kernel_push(self, ctx: WallsContext) -> None:
        """The current query (if any) as the kernel's: it re-queries only points that moved."""
        q = self._q
        ctx.has_query = int(q is not None and self._points is not None and self._points.shape == self._last.shape)
        if q is not None and ctx.has_query:
            self._last[:] = self._points
            self._current = [np.ascontiguousarray(a) for a in (*q.rows, q.point, q.tangent, q.s)]
            ctx.rows[0], ctx.rows[1], ctx.point, ctx.tangent, ctx.s = (a.ctypes.data for a in self._current)
        ctx.queried = 0

    def kernel_pull(self, ctx: WallsContext) -> None:
        """The kernel's last query as this provider's."""
        if ctx.queried:
            q = self._q = CompiledWalls.result(self._blocks[ctx.last_block], ctx.n)
            self._rows, self._s_guess, self._points = q.rows, q.s, self._last.copy()
            ctx.queried = 0

    def arc_length(self, point: np.ndarray) -> float:
        return float(self.net.query(np.asarray(point, dtype=float).reshape(1, 2)).s[0])


def place_posture(posture: Posture, net: Network, s_lead: float) -> Posture:
    """Move a straight_posture (left wall x = 0, travel +y, M1's leading end at y = 0) so that
    M1's leading end sits at arc length s_lead of the network, which must be straight there."""
    total = net.total_length
    if not (0.0 <= s_lead <= total):
        raise RobotParameterError(f"robot start s = {s_lead:g} m is outside the pipe (0 .. {total:g} m)")
    length = float(np.max(posture.body_com[:, 1]) - np.min(posture.body_com[:, 1]))
    s_tail = s_lead - length - 0.1
    if s_tail < 0:
        raise RobotParameterError(f"robot start s = {s_lead:g} m leaves its tail outside the pipe: "
                                  f"start at s >= {length + 0.1:.2f} m")
    curv = net.curvature(np.linspace(max(s_tail, 0.0), s_lead, 50))
    if np.any(np.abs(curv) > 0):
        raise RobotParameterError(f"the robot must start in a straight stretch of the pipe; "
                                  f"s = {s_tail:.2f}..{s_lead:.2f} m crosses an elbow")
    D = float(net.diameter(s_lead))
    if abs(D - posture.pipe_diameter) > 1e-9:
        raise RobotParameterError(f"posture is for D = {posture.pipe_diameter:g} m but the pipe has "
                                  f"D = {D:g} m at s = {s_lead:g} m")
    t = net.tangent(s_lead)
    n = net.normal(s_lead)
    c = net.point(s_lead)
    rot = np.column_stack([-n, t])  # posture x -> -n (x grows to the right of travel), y -> t

    def pts(p: np.ndarray) -> np.ndarray:
        p = np.asarray(p, dtype=float)
        return (c + (p - [posture.pipe_diameter / 2, 0.0]) @ rot.T)

    def vec(v: np.ndarray) -> np.ndarray:
        return np.asarray(v, dtype=float) @ rot.T

    return dataclasses.replace(
        posture, body_com=pts(posture.body_com), body_axis=vec(posture.body_axis),
        joint_point=pts(posture.joint_point), contact_point=pts(posture.contact_point),
        contact_normal=vec(posture.contact_normal), contact_tangent=vec(posture.contact_tangent),
        centre=pts(posture.centre))
