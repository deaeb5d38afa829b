"""A pipe of one diameter along a tangent-continuous centre line of straight pieces and
circular arcs, as symbolic (CasADi) functions of a point: where it lies along the pipe
(station s), how far left of the centre line (y), and the pipe's tangent there. The
posture-solving statics (chain.py) need the walls as differentiable functions of the
robot's coordinates; cosim.pipe answers the same questions numerically for the dynamic
model (a test compares the two).

Frame: planar, x horizontal, y up. Left is seen in the direction of travel (increasing s).
A point belongs to the first piece along the path whose far end it has not passed; the
first piece extends backwards and the last one forwards without end.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import ParameterError


@dataclass(frozen=True)
class Piece:
    """One piece of the centre line: a straight (curvature 0) or an arc of signed curvature
    (> 0 turns left), from `start` heading `heading` (rad), `length` m long."""

    start: tuple[float, float]
    heading: float
    length: float
    curvature: float = 0.0

    def end(self) -> tuple[tuple[float, float], float]:
        """End point and heading."""
        h, k, L = self.heading, self.curvature, self.length
        if k == 0:
            return (self.start[0] + L * math.cos(h), self.start[1] + L * math.sin(h)), h
        r = 1 / k
        h1 = h + k * L
        return (self.start[0] + r * (math.sin(h1) - math.sin(h)),
                self.start[1] - r * (math.cos(h1) - math.cos(h))), h1


@dataclass(frozen=True)
class Local:
    """A point's place along one piece (symbolic): station u from the piece's start, left
    offset y from the centre line, and the centre line's unit tangent there."""

    u: ca.SX
    y: ca.SX
    tangent: tuple[ca.SX, ca.SX]


def _local(piece: Piece, p: tuple[ca.SX, ca.SX]) -> Local:
    (x0, y0), h, k = piece.start, piece.heading, piece.curvature
    t = (math.cos(h), math.sin(h))
    n = (-t[1], t[0])
    dx, dy = p[0] - x0, p[1] - y0
    if k == 0:
        return Local(dx * t[0] + dy * t[1], dx * n[0] + dy * n[1], (ca.SX(t[0]), ca.SX(t[1])))
    r, sg = 1 / abs(k), math.copysign(1.0, k)
    cx, cy = x0 + sg * r * n[0], y0 + sg * r * n[1]          # centre on the turning side
    rx, ry = p[0] - cx, p[1] - cy
    # angle swept from the start radius in the turning direction, measured about the arc's
    # middle so that the branch cut lies behind the arc, away from any point in the pipe
    half = abs(k) * piece.length / 2
    a0 = math.atan2(-sg * n[1], -sg * n[0]) + sg * half       # direction of the middle radius
    m = (math.cos(a0), math.sin(a0))
    psi = half + sg * ca.atan2(m[0] * ry - m[1] * rx, m[0] * rx + m[1] * ry)
    dist = ca.sqrt(rx * rx + ry * ry)
    hd = h + sg * psi
    return Local(r * psi, sg * (r - dist), (ca.cos(hd), ca.sin(hd)))


@dataclass(frozen=True)
class PipePath:
    """Pieces end to end (checked tangent-continuous), pipe diameter D."""

    pieces: tuple[Piece, ...]
    diameter: float

    def __post_init__(self) -> None:
        if not self.pieces:
            raise ParameterError("a pipe path needs at least one piece")
        if not (math.isfinite(self.diameter) and self.diameter > 0):
            raise ParameterError(f"pipe diameter must be a finite number > 0 m, got {self.diameter!r}")
        for i, (a, b) in enumerate(zip(self.pieces, self.pieces[1:])):
            (pe, he) = a.end()
            gap = math.hypot(pe[0] - b.start[0], pe[1] - b.start[1])
            turn = abs((he - b.heading + math.pi) % (2 * math.pi) - math.pi)
            if gap > 1e-9 or turn > 1e-9:
                raise ParameterError(f"pipe path piece {i + 1} does not continue piece {i} "
                                     f"(gap {gap:.3g} m, kink {math.degrees(turn):.3g} deg)")
        for i, p in enumerate(self.pieces):
            if not (math.isfinite(p.length) and p.length > 0):
                raise ParameterError(f"pipe path piece {i}: length must be > 0 m, got {p.length!r}")
            if p.curvature and 1 / abs(p.curvature) < self.diameter / 2:
                raise ParameterError(f"pipe path piece {i}: centre-line radius {1 / abs(p.curvature):g} m is below "
                                     f"D/2 = {self.diameter / 2:g} m, the inner wall would fold")

    @classmethod
    def elbow(cls, diameter: float, leg: float, centreline_radius: float, angle: float, *,
              heading: float = math.pi / 2, exit_leg: float = 1.0,
              start: Sequence[float] = (0.0, 0.0)) -> PipePath:
        """A straight leg, an arc of signed angle (> 0: left) and centre-line radius, a
        straight leg."""
        first = Piece((float(start[0]), float(start[1])), heading, leg)
        p1, h1 = first.end()
        arc = Piece(p1, h1, abs(angle) * centreline_radius, math.copysign(1 / centreline_radius, angle))
        p2, h2 = arc.end()
        return cls((first, arc, Piece(p2, h2, exit_leg)), float(diameter))

    @property
    def starts(self) -> np.ndarray:
        """Station of every piece's start, m."""
        return np.concatenate([[0.0], np.cumsum([p.length for p in self.pieces])[:-1]])

    @property
    def total_length(self) -> float:
        return float(sum(p.length for p in self.pieces))

    def locate(self, p: tuple[ca.SX, ca.SX]) -> tuple[ca.SX, ca.SX, tuple[ca.SX, ca.SX]]:
        """(station s, left offset y, tangent) of a symbolic point."""
        locs = [_local(pc, p) for pc in self.pieces]
        s0 = self.starts
        s, y, tx, ty = (s0[-1] + locs[-1].u, locs[-1].y) + locs[-1].tangent
        for k in reversed(range(len(locs) - 1)):
            here = locs[k].u <= self.pieces[k].length
            s = ca.if_else(here, s0[k] + locs[k].u, s)
            y = ca.if_else(here, locs[k].y, y)
            tx = ca.if_else(here, locs[k].tangent[0], tx)
            ty = ca.if_else(here, locs[k].tangent[1], ty)
        return s, y, (tx, ty)

    def heading(self, s: np.ndarray | float) -> np.ndarray:
        """Centre-line direction angle at stations s (rad from +x, continuous along the path)."""
        s = np.asarray(s, dtype=float)
        k = np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, len(self.pieces) - 1)
        h0 = np.array([p.heading for p in self.pieces])
        kappa = np.array([p.curvature for p in self.pieces])
        return h0[k] + kappa[k] * (s - self.starts[k])

    def curvature(self, s: np.ndarray | float) -> np.ndarray:
        """Signed centre-line curvature at stations s (1/m)."""
        s = np.asarray(s, dtype=float)
        k = np.searchsorted(self.starts, s, side="right") - 1
        return np.array([p.curvature for p in self.pieces])[np.clip(k, 0, len(self.pieces) - 1)]

    def point(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        """Centre-line point and unit tangent at station s (numeric)."""
        k = int(np.clip(np.searchsorted(self.starts, s, side="right") - 1, 0, len(self.pieces) - 1))
        pc = self.pieces[k]
        u = s - float(self.starts[k])
        p, h = Piece(pc.start, pc.heading, u, pc.curvature).end() if u != 0 else (pc.start, pc.heading)
        return np.array(p), np.array([math.cos(h), math.sin(h)])
