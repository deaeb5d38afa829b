"""Quasi-static passage of a real 90 deg elbow: a straight leg, a quarter circle, a
straight leg (the designer's question beyond the paper's 360 deg circle, sweep.py).

Geometry. The pipe turns left (counter-clockwise) with inner-wall radius Rc. M1 and M3
ride on one wall (`side`: the inner wall of the turn, the paper's minimum-energy
posture, or the outer one), M2 on the other. Each submodule's centre lies on its
wall's offset curve (d/2 inside the wall), its axis along that curve's tangent at the
centre, consecutive centres a submodule length apart along the curve; the fold hinges
sit between them and bend with the wall, as the SEAs hold them. The links fix how far
apart the modules are: each module's leading end is placed where the link from the
module before it has its length L (a root along the wall). In straight pipe this is
geometry.straight_posture exactly.

Position. s is the arc length of M1's leading end along its wall's offset curve,
counted from the start of the first leg; the robot enters the elbow as s grows.

Per position the spring LP (lp.spring_lp) gives the smallest spring moments at mu (the
paper's objective, sum |tau|); free spring moments hold the robot at any mu > 0 by
squeezing harder, so a friction need exists only for given springs: the smallest mu
with an equilibrium at that position. A spring design for the whole passage is one set of
stiffness k and relaxed angles q0 that holds at every position: tau_j = k_j (q0_j -
q_j(s)) is linear in k_j and c_j = k_j q0_j, so it is one LP in (k, c) with the contact
forces of every position (lp.passage_spring_lp).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from .errors import InfeasibleError, ParameterError, PostureError
from .geometry import Posture, _build
from .lp import MU_HI, TIGHT, fixed_spring_lp, passage_spring_lp, spring_lp
from .model import Model
from .params import RobotParams, check_mu
from .springs import check_preload, check_stiffness, torque_from_stiffness

# The four elbows as the heading of the first leg (rad); every one turns left by 90 deg.
DIRECTIONS = {"v2h-up": math.pi / 2, "h2v-up": 0.0, "v2h-down": -math.pi / 2, "h2v-down": math.pi}
SIDES = ("inner", "outer")
LEG = 1.0              # first leg's centre-line length, m: the whole robot fits before the arc
GRAVITY_DIRECTION = np.array([0.0, -1.0])


@dataclass(frozen=True)
class _Track:
    """A straight-arc-straight curve: the offset of one wall by d/2 into the pipe."""

    start: np.ndarray        # point at u = 0
    heading: float           # of the first leg, rad
    leg: float               # length of the first leg on this curve
    radius: float            # of the arc (> 0: turns left)
    angle: float             # of the arc, rad

    @property
    def arc(self) -> float:
        return self.radius * self.angle

    def heading_at(self, u: float) -> float:
        return self.heading + min(max(u - self.leg, 0.0), self.arc) / self.radius

    def point(self, u: float) -> np.ndarray:
        t0 = np.array([math.cos(self.heading), math.sin(self.heading)])
        if u <= self.leg:
            return self.start + u * t0
        n0 = np.array([-t0[1], t0[0]])
        centre = self.start + self.leg * t0 + self.radius * n0
        a = min(u - self.leg, self.arc) / self.radius
        p = centre + self.radius * np.array([math.sin(self.heading + a), -math.cos(self.heading + a)])
        if u <= self.leg + self.arc:
            return p
        h = self.heading + self.angle
        return p + (u - self.leg - self.arc) * np.array([math.cos(h), math.sin(h)])

    def across(self, u: float, other: _Track) -> float:
        """Arc length on this curve at the cross-section of `other`'s arc length u."""
        if u <= other.leg:
            return u
        if u <= other.leg + other.arc:
            return self.leg + (u - other.leg) / other.radius * self.radius
        return u - other.arc + self.arc

    def tangent(self, u: float) -> np.ndarray:
        h = self.heading_at(u)
        return np.array([math.cos(h), math.sin(h)])


def _tracks(params: RobotParams, inner_wall_radius: float, heading: float, leg: float, side: str
            ) -> tuple[_Track, _Track]:
    """Offset curves of the M1/M3 wall and the M2 wall for an elbow whose first leg has
    centre-line length `leg` and starts at the origin."""
    D, d = params.pipe_diameter, params.module_diameter
    off = (D - d) / 2                                  # centre line to a submodule centre
    t0 = np.array([math.cos(heading), math.sin(heading)])
    left = np.array([-t0[1], t0[0]])                   # towards the inner wall of a left turn
    rm = inner_wall_radius + D / 2                           # centre-line radius
    inner = _Track(off * left, heading, leg, rm - off, math.pi / 2)
    outer = _Track(-off * left, heading, leg, rm + off, math.pi / 2)
    return (inner, outer) if side == "inner" else (outer, inner)


def _module(params: RobotParams, track: _Track, lead: float, n: int, inward: np.ndarray | float
            ) -> dict:
    """Submodule centres, axes, contacts and ends of a module whose leading end sits at
    arc length `lead` of its track; inward = +1 if the wall is on the track's left."""
    ls = params.module_length / n
    u = lead - ls * (np.arange(n) + 0.5)
    com = np.array([track.point(x) for x in u])
    tan = np.array([track.tangent(x) for x in u])     # travel direction
    left = np.c_[-tan[:, 1], tan[:, 0]]
    to_wall = left * inward                           # from the centre towards its wall
    ends = np.vstack([com[0] + ls / 2 * tan[0],
                      (com[:-1] - ls / 2 * tan[:-1] + com[1:] + ls / 2 * tan[1:]) / 2,
                      com[-1] - ls / 2 * tan[-1]])
    return {"com": com, "axis": -tan, "contact": com + params.module_diameter / 2 * to_wall,
            "normal": -to_wall, "tangent": tan, "ends": ends}


def _lead_behind(params: RobotParams, track: _Track, joint: np.ndarray, start: float, n: int,
                 inward: float) -> float:
    """Arc length of the next module's leading end such that the link from `joint` to it
    has length L. `start` is the joint's own cross-section on `track`: there the link
    would only span the pipe (D - d < L); far enough back it is longer than L (in a
    tight arc more than L back, as the wall curves away), and the root in between is
    found by bisection."""
    L = params.link_length

    def gap(u: float) -> float:
        return float(np.linalg.norm(_module(params, track, u, n, inward)["ends"][0] - joint)) - L

    hi = start
    lo = next((start - k * L for k in (1, 2, 3) if gap(start - k * L) > 0), start)
    if not gap(lo) > 0 > gap(hi):
        raise PostureError("no link placement: the link cannot span the pipe at this position")
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    return (lo + hi) / 2


def elbow_posture(params: RobotParams, inner_wall_radius: float, s: float, *, direction: str = "v2h-up",
                  side: str = "inner", leg: float = LEG, submodules: int | None = None) -> Posture:
    """The robot in the elbow with M1's leading end at arc length s of its wall's curve."""
    if direction not in DIRECTIONS:
        raise ParameterError(f"direction must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    if side not in SIDES:
        raise ParameterError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    n = params.submodules if submodules is None else int(submodules)
    a, b = _tracks(params, inner_wall_radius, DIRECTIONS[direction], leg, side)
    inward = 1.0 if side == "inner" else -1.0         # M1/M3's wall on the left of travel
    lm = params.module_length
    m1 = _module(params, a, s, n, inward)
    u2 = _lead_behind(params, b, m1["ends"][-1], b.across(s - lm, a), n, -inward)
    m2 = _module(params, b, u2, n, -inward)
    u3 = _lead_behind(params, a, m2["ends"][-1], a.across(u2 - lm, b), n, inward)
    m3 = _module(params, a, u3, n, inward)
    mods = [m1, m2, m3]
    if n > 1:
        _check_hinges(params, mods)
    links = [(m1["ends"][-1], m2["ends"][0]), (m2["ends"][-1], m3["ends"][0])]
    return _build("elbow", params, n, mods, links, np.zeros(2), float(inner_wall_radius))


def _check_hinges(params: RobotParams, mods: list[dict]) -> None:
    for i, m in enumerate(mods):
        ang = np.arctan2(m["axis"][:, 1], m["axis"][:, 0])
        fold = np.abs((np.diff(ang) + math.pi) % (2 * math.pi) - math.pi)
        if np.any(fold > params.hinge_limit * (1 + 1e-9)):
            # Centres a submodule length apart on the inner arc R_cin = Rc + d/2 fold by ls / R_cin.
            rc_min = params.module_length / params.submodules / params.hinge_limit - params.module_diameter / 2
            raise PostureError(f"M{i + 1}'s fold hinges would need {math.degrees(fold.max()):.1f} deg in this "
                               f"elbow, beyond their {math.degrees(params.hinge_limit):g} deg limit; "
                               f"use an inner-wall radius Rc >= {rc_min:.4f} m")


@dataclass(frozen=True)
class ElbowPassage:
    """The quasi-static passage of one elbow. Arrays over the positions s (m)."""

    params: RobotParams
    direction: str
    side: str
    inner_wall_radius: float
    mu: float
    s: np.ndarray                            # (n,) M1's leading end along its wall curve, m
    in_elbow: np.ndarray                     # (n,) bool: some submodule centre on the arc
    joint_angles: np.ndarray                 # (n, 4) q of J1..J4, rad
    hinge_angles: np.ndarray                 # (n, 3 (submodules - 1)) fold hinges, module by module, rad
    torques: np.ndarray                      # (n, 4) smallest spring moments at mu (nan: none)
    springs: tuple[np.ndarray, np.ndarray] | None          # given (k, q0), N m/rad, rad
    mu_needed_springs: np.ndarray | None     # (n,) with the given springs, to MU_TOL above (inf: none)
    holds: np.ndarray | None                 # (n,) bool: the given springs hold at mu itself
    passage: tuple[np.ndarray, np.ndarray] | None          # (k, q0) holding at every position
    passage_torques: np.ndarray | None       # (n, 4) its moments

    def to_dict(self) -> dict:
        per_deg = math.pi / 180

        def fin(a: npt.ArrayLike) -> list[float | None]:
            return [None if not math.isfinite(v) else float(v) for v in np.ravel(a)]

        out = {"case": "elbow passage", "direction": self.direction, "side": self.side,
               "inner_wall_radius_m": self.inner_wall_radius, "mu": self.mu,
               "pipe_diameter_m": self.params.pipe_diameter,
               "s_m": self.s.tolist(), "in_elbow": self.in_elbow.tolist(),
               "joint_angles_deg": np.degrees(self.joint_angles).tolist(),
               "torques_Nm": [fin(r) for r in self.torques],
               "sum_abs_torque_Nm": fin(np.abs(self.torques).sum(axis=1)),
               "max_abs_torque_Nm": fin(np.nanmax(np.abs(self.torques), axis=0))}
        if self.springs is not None:       # set together with mu_needed_springs and holds
            need, holds = cast(np.ndarray, self.mu_needed_springs), cast(np.ndarray, self.holds)
            out.update({"springs_stiffness_Nm_per_deg": (self.springs[0] * per_deg).tolist(),
                        "springs_preload_deg": np.degrees(self.springs[1]).tolist(),
                        "mu_needed_springs": fin(need),
                        "max_mu_needed_springs": _worst(need),
                        "holds": holds.tolist(), "springs_pass": self.passes()})
        out["passage_springs"] = None if self.passage is None else {
            "stiffness_Nm_per_deg": (self.passage[0] * per_deg).tolist(),
            "preload_deg": np.degrees(self.passage[1]).tolist(),
            "torques_Nm": cast(np.ndarray, self.passage_torques).tolist()}
        return out

    def passes(self) -> bool | None:
        """Whether the given springs hold at every position at the wall's mu."""
        return None if self.holds is None else bool(np.all(self.holds))


def _worst(a: np.ndarray) -> float | None:
    v = float(np.max(a))
    return v if math.isfinite(v) else None


def centre_line_station(params: RobotParams, inner_wall_radius: float, s: float, side: str = "inner",
                        leg: float = LEG) -> float:
    """Arc length along the pipe's centre line at the cross-section of M1's leading end at s
    (what a pipe network measures), for an elbow whose first leg is `leg` long."""
    a, _ = _tracks(params, inner_wall_radius, 0.0, leg, side)
    centre = _Track(np.zeros(2), 0.0, leg, inner_wall_radius + params.pipe_diameter / 2, math.pi / 2)
    return centre.across(s, a)


def positions(params: RobotParams, inner_wall_radius: float, leg: float, step: float) -> np.ndarray:
    """M1's leading end from the whole robot in the first leg to the whole robot past the arc."""
    length = 3 * params.module_length + 2 * params.link_length
    arc = (inner_wall_radius + params.pipe_diameter / 2) * math.pi / 2
    return np.arange(leg - 0.02, leg + arc + length + 0.02 + 1e-9, step)


MU_TOL = 1e-4         # resolution of the friction need


def _bisect_mu(feasible, hi: float = MU_HI, tol: float = MU_TOL) -> float:
    """Smallest mu (to tol) at which feasible(mu) holds; inf if not even at hi."""
    if not feasible(hi):
        return math.inf
    lo = 0.0
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def elbow_passage(params: RobotParams | None = None, mu: float = 0.7, inner_wall_radius: float = 0.06, *,
                  direction: str = "v2h-up", side: str = "inner", step: float = 0.01,
                  springs: tuple[object, object] | None = None, design: bool = True) -> ElbowPassage:
    """Quasi-static analysis along the elbow (module docstring). springs: (k in N m/rad,
    q0 in rad) to evaluate; design: also solve one spring set for the whole passage.

    Angles and moments are reported in the robot's own convention, that of
    geometry.straight_posture (M1 and M3 on the wall to the left of travel). With
    side = "outer" the robot is rolled half a turn about its axis: in the plane it is
    mirrored, so its joint angles and moments change sign (sign below)."""
    params = RobotParams() if params is None else params
    mu = check_mu(mu)
    ls = params.module_length / params.submodules
    if not (math.isfinite(step) and 0 < step <= ls):
        raise ParameterError(f"step must be a length in (0, {ls:.4g}] m (a submodule's length: every submodule "
                             f"must be seen entering the arc), got {step!r}")
    if not (math.isfinite(inner_wall_radius) and inner_wall_radius > 0):
        raise ParameterError(f"the inner-wall radius must be a finite number > 0 m, got {inner_wall_radius!r}")
    sign = 1.0 if side == "inner" else -1.0
    s_all = positions(params, inner_wall_radius, LEG, step)
    models, inside = [], []
    for s in s_all:
        post = elbow_posture(params, inner_wall_radius, float(s), direction=direction, side=side, leg=LEG)
        models.append(Model.of(params, post))
        inside.append(any(_on_arc(params, inner_wall_radius, DIRECTIONS[direction], LEG, c) for c in post.body_com))
    q_plane = np.array([m.posture.spring_angles for m in models])
    folds = sign * np.array([m.posture.hinge_angles for m in models])
    g = params.gravity * GRAVITY_DIRECTION
    bs = [m.eq.rhs(g) for m in models]
    torques = np.full((len(s_all), 4), np.nan)
    for i, (m, b) in enumerate(zip(models, bs)):
        r = spring_lp(m.eq, b, m.contacts, mu)[0]
        if r.ok:
            torques[i] = sign * cast(np.ndarray, r.x)[m.eq.tau]
    given = need = holds = None
    if springs is not None:
        given = (check_stiffness(springs[0]), np.array(check_preload(springs[1])))
        k, q0_plane = given[0], sign * given[1]

        def feasible(i: int, x: float) -> bool:
            tau = torque_from_stiffness(k, q_plane[i], q0_plane)
            return fixed_spring_lp(models[i].eq, bs[i], tau, models[i].contacts, x, options=TIGHT)[0].ok

        holds = np.array([feasible(i, mu) for i in range(len(models))])
        need = np.array([_bisect_mu(lambda x, i=i: feasible(i, x)) for i in range(len(models))])
    passage = passage_tau = None
    if design:
        try:
            kp, cp = passage_spring_lp([m.eq for m in models], bs, q_plane, [m.contacts for m in models], mu)
        except InfeasibleError:
            pass
        else:
            q0p = np.divide(cp, kp, out=np.zeros_like(cp), where=kp > 1e-12)
            passage = (kp, sign * q0p)
            passage_tau = sign * torque_from_stiffness(kp[None, :], q_plane, q0p[None, :])
    return ElbowPassage(params, direction, side, float(inner_wall_radius), mu, s_all, np.array(inside),
                        sign * q_plane, folds, torques, given, need, holds, passage, passage_tau)


def _on_arc(params: RobotParams, inner_wall_radius: float, heading: float, leg: float,
            point: np.ndarray) -> bool:
    """Whether a point lies in the arc's quarter sector (between its two end radii)."""
    t0 = np.array([math.cos(heading), math.sin(heading)])
    left = np.array([-t0[1], t0[0]])
    centre = leg * t0 + (inner_wall_radius + params.pipe_diameter / 2) * left
    r = np.asarray(point) - centre
    a = math.atan2(float(left[1] * r[0] - left[0] * r[1]), float(-left @ r))   # from the entry radius
    return 0.0 <= a <= math.pi / 2
