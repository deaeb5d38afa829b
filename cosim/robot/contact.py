"""Local wall primitives, the exact clearance of a ball, and a straight-pipe wall provider.

A wall seen by one contact is a line or a circle given by a point p on it, its inward unit
normal n (from the wall into the pipe), its unit tangent t (the travel direction of the
pipe) and its signed curvature kappa: 0 for a straight wall, > 0 for a concave wall (the
outer wall of an elbow; the circle's centre lies on the inward side, radius 1/kappa),
< 0 for a convex one (the inner wall of an elbow). The caller (the pipe network) refreshes
these primitives once per communication step from the contact centres.

Clearance of a ball centre c, with a = (c - p).n and b = (c - p).t:

    g = (2 a - kappa (a^2 + b^2)) / (1 + sqrt((1 - kappa a)^2 + (kappa b)^2))

This is the exact distance from the circle (sign: > 0 inside the pipe) rewritten so that
it holds for either sign of kappa and reduces to g = a for kappa = 0 without a division
by zero; the denominator is >= 1. Its gradient, the contact normal, is
((1 - kappa a) n - kappa b t) / sqrt((1 - kappa a)^2 + (kappa b)^2), a unit vector.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .bodies import FRAME_FIELDS, WALL_FIELDS
from .errors import RobotInputError, RobotParameterError


@dataclass(frozen=True)
class WallPrimitive:
    """One local wall: point, inward normal, tangent (travel direction), curvature, mu."""

    point: tuple[float, float]
    normal: tuple[float, float]
    tangent: tuple[float, float]
    kappa: float = 0.0
    mu: float = 0.7

    def as_array(self) -> np.ndarray:
        return np.array([*self.point, *self.normal, *self.tangent, self.kappa, self.mu])


def clearance(centre: Any, wall: Any) -> tuple[Any, Any, Any]:
    """(g, normal, tangent) of a ball centre against a wall row [px py nx ny tx ty kappa mu].

    Works on floats/numpy and on casadi SX alike (only +, *, / and ** 0.5).
    """
    cx, cy = centre[0], centre[1]
    px, py, nx, ny, tx, ty, kap = (wall[k] for k in range(7))
    rx, ry = cx - px, cy - py
    a = rx * nx + ry * ny
    b = rx * tx + ry * ty
    one = 1 - kap * a
    kb = kap * b
    den = (one * one + kb * kb) ** 0.5
    g = (2 * a - kap * (a * a + b * b)) / (1 + den)
    ncx, ncy = (one * nx - kb * tx) / den, (one * ny - kb * ty) / den
    tcx, tcy = (kb * nx + one * tx) / den, (kb * ny + one * ty) / den
    return g, (ncx, ncy), (tcx, tcy)


def check_walls(walls: np.ndarray, nc: int) -> np.ndarray:
    """Validate a (nc, 2, 8) wall array (unit normal/tangent, orthogonal, mu >= 0)."""
    w = np.asarray(walls, dtype=float)
    if w.shape != (nc, 2, len(WALL_FIELDS)):
        raise RobotInputError(f"walls must have shape ({nc}, 2, {len(WALL_FIELDS)}) "
                              f"(contact, own/opp, {' '.join(WALL_FIELDS)}), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise RobotInputError("walls contain non-finite values")
    n, t = w[..., 2:4], w[..., 4:6]
    if (np.any(np.abs(np.linalg.norm(n, axis=-1) - 1) > 1e-6)
            or np.any(np.abs(np.linalg.norm(t, axis=-1) - 1) > 1e-6)
            or np.any(np.abs(np.sum(n * t, axis=-1)) > 1e-6)):
        raise RobotInputError("wall normals and tangents must be orthogonal unit vectors")
    if np.any(w[..., 7] < 0):
        raise RobotParameterError("wall friction coefficient mu must be >= 0")
    return w


class WallProvider(Protocol):
    """What the robot needs from a pipe: local walls near given points.

    sides[k] = +1 asks for the left wall, -1 for the right wall (as seen looking in the
    travel direction). Returns (n, 8) rows [px py nx ny tx ty kappa mu].
    """

    def local_walls(self, points: np.ndarray, sides: np.ndarray) -> np.ndarray: ...

    def frame(self, point: np.ndarray) -> np.ndarray:
        """[ox, oy, ax, ay, s0]: a point on the axis, the axis direction (travel) and the
        arc length at that point, for the reference-point diagnostics ref.s / ref.v."""
        ...


class StraightPipe:
    """A straight pipe of diameter D in the plane: the local walls are two lines.

    Default frame as cosim.design.straight_posture: the left wall (M1, M3) is x = 0, the
    right wall x = D, travel along +y; `origin` and `angle` (of the travel direction,
    rad; pi/2 is +y) move the pipe.
    """

    def __init__(self, diameter: float, mu: float = 0.7, *, origin: tuple[float, float] =
                 (0.0, 0.0), angle: float = math.pi / 2, mu_right: float | None = None):
        if not (math.isfinite(diameter) and diameter > 0):
            raise RobotParameterError(f"pipe diameter must be > 0, got {diameter!r}")
        for m in (mu, mu if mu_right is None else mu_right):
            if not (math.isfinite(m) and m >= 0):
                raise RobotParameterError(f"mu must be a finite number >= 0, got {m!r}")
        self.diameter = float(diameter)
        self.mu = (float(mu), float(mu if mu_right is None else mu_right))
        self.t = np.array([math.cos(angle), math.sin(angle)])
        self.left_normal = np.array([self.t[1], -self.t[0]])   # inward normal of left wall
        self.origin = np.asarray(origin, dtype=float)          # a point of the left wall
        self._rows = {
            1: np.array([*self.origin, *self.left_normal, *self.t, 0.0, self.mu[0]]),
            -1: np.array([*(self.origin + self.diameter * self.left_normal),
                          *(-self.left_normal), *self.t, 0.0, self.mu[1]]),
        }

    def local_walls(self, points: np.ndarray, sides: np.ndarray) -> np.ndarray:
        sides = np.asarray(sides)
        out = np.empty((len(sides), len(WALL_FIELDS)))
        out[sides > 0] = self._rows[1]
        out[sides <= 0] = self._rows[-1]
        return out

    def frame(self, point: np.ndarray | None = None) -> np.ndarray:
        centre = self.origin + self.diameter / 2 * self.left_normal
        return np.array([*centre, *self.t, 0.0])


def frame_array(frame: object) -> np.ndarray:
    f = np.asarray(frame, dtype=float).ravel()
    if f.shape != (len(FRAME_FIELDS),) or not np.all(np.isfinite(f)):
        raise RobotInputError(f"frame must be {len(FRAME_FIELDS)} finite values "
                              f"({' '.join(FRAME_FIELDS)}), got {frame!r}")
    if abs(np.hypot(f[2], f[3]) - 1) > 1e-6:
        raise RobotInputError("frame axis must be a unit vector")
    return f
