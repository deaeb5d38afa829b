"""What the host's gait commands from the robot's place in the pipe, as geometry: the fold
angles that put each foldable module's submodules on the wall circle at its hinges, each
module's track speed in a bend, and where the hinges and modules sit behind M1's leading
end. The co-simulation's gait
(cosim.assembly.Gait) and the posture-solving passage (passage.py) both use these."""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .params import RobotParams


def link_axial(p: RobotParams) -> float:
    """Length of a link along a straight pipe (it spans the pipe in the zig-zag), m."""
    return math.sqrt(max(p.link_length ** 2 - (p.pipe_diameter - p.module_diameter) ** 2, 0.0))


def straight_length(p: RobotParams) -> float:
    """Length of the robot along a straight pipe (its zig-zag posture), m."""
    return 3 * p.module_length + 2 * link_axial(p)


def hinge_places(p: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """Arc length of every fold hinge behind M1's leading end in the straight zig-zag (m),
    and its module's wall side (+1: left, M1 and M3; -1: right, M2), in chain order."""
    lm, la, n = p.module_length, link_axial(p), p.submodules
    offsets = [i * (lm + la) + k * lm / n for i in range(3) for k in range(1, n)]
    sides = [1.0 if i != 1 else -1.0 for i in range(3) for _ in range(1, n)]
    return np.array(offsets), np.array(sides)


def wall_fold(curvature: np.ndarray, sides: np.ndarray, p: RobotParams) -> np.ndarray:
    """The fold angle that puts a hinge's two submodules' centres on the wall circle (paper:
    R_cin / R_cout) where the centre line's curvature is `curvature` (signed, 1/m), for a
    module on the wall `sides` (+1 left, -1 right); 0 where straight. The chain runs
    backwards along the pipe, so a left turn (curvature > 0) gives a negative joint angle
    (distal minus proximal body angle)."""
    c = np.asarray(curvature, dtype=float)
    l_sub = p.module_length / p.submodules
    half_gap = (p.pipe_diameter - p.module_diameter) / 2
    out = np.zeros(c.shape)
    bent = np.abs(c) > 1e-9
    if np.any(bent):
        radius = 1.0 / np.abs(c[bent]) - np.sign(c[bent]) * np.asarray(sides, dtype=float)[bent] * half_gap
        out[bent] = -np.sign(c[bent]) * 2.0 * _asin(np.minimum(1.0, l_sub / (2.0 * radius))).astype(float)
    return out


# libm's asin through Python's math: numpy's own on some CPUs (SVML on AVX-512) rounds
# differently, and the gait in C (cosim/c/gait.c) uses libm's
_asin = np.frompyfunc(math.asin, 1, 1)


def mean_curvature(heading: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The centre line's curvature averaged over [a, b] (its turn over the length, from the
    heading: the centre line's direction angle at a station), 1/m. Continuous in a and b:
    a few point samples of the piecewise-constant curvature would step as a sample crosses
    a bend's end, and a command that steps with the position it moves locks the robot
    into a limit cycle at the step when it creeps."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    span = b - a
    turn = np.asarray(heading(b), dtype=float) - np.asarray(heading(a), dtype=float)
    return np.divide(turn, span, out=np.zeros(np.broadcast(a, b).shape), where=span > 1e-12)


def wall_following_folds(heading: Callable[[np.ndarray], np.ndarray], s_lead: float, offsets: np.ndarray,
                         sides: np.ndarray, p: RobotParams, total_length: float) -> np.ndarray:
    """The gait's folds: each hinge's wall_fold at the curvature averaged over its two
    half-submodules (mean_curvature), the hinges `offsets` behind M1's leading end at s_lead."""
    l_sub = p.module_length / p.submodules
    s_h = s_lead - offsets
    a, b = (np.clip(s_h + d, 0.0, total_length) for d in (-l_sub / 2, l_sub / 2))
    return wall_fold(mean_curvature(heading, a, b), sides, p)


def module_places(p: RobotParams) -> np.ndarray:
    """Arc length of each module's centre behind M1's leading end in the straight zig-zag, m."""
    return np.array([i * (p.module_length + link_axial(p)) + p.module_length / 2 for i in range(3)])


MODULE_SIDES = np.array([1.0, -1.0, 1.0])      # each module's wall: left (M1, M3), right (M2)


def track_scales(heading: Callable[[np.ndarray], np.ndarray], diameter: Callable[[np.ndarray], np.ndarray],
                 s_lead: float, p: RobotParams, total_length: float) -> np.ndarray:
    """Track speed of each module over the crawl speed of the pipe's centre line.

    In a bend the robot turns about the bend's centre, so a track on the wall at distance
    D/2 from the centre line must run at (1 -/+ kappa D/2) times the centre line's speed
    (inner/outer wall) to roll without slipping, like the wheels of a differential drive in
    a curve; 1 in straight pipe. The curvature is averaged over the module (mean_curvature)."""
    s_m = s_lead - module_places(p)
    half = p.module_length / 2
    a, b = (np.clip(s_m + d, 0.0, total_length) for d in (-half, half))
    half_d = np.asarray(diameter(np.clip(s_m, 0.0, total_length))) / 2
    return 1.0 - mean_curvature(heading, a, b) * MODULE_SIDES * half_d
