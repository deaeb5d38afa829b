"""The elbow passage with the posture as an unknown (chain.py), beside the paper's
fixed-posture passage (elbow.py).

At each position of M1's leading end along the pipe's centre line the chain's posture and
contact forces are solved together, with the fold hinges held by their SEAs' position
loops about the gait's wall-following fold (folds.py), continuing from the previous
position's solution. The verdict is one of progress: at creep speed the robot passes when,
at every position, its tracks can carry it on with the friction they have (use <= 1:
chain.py), a forward traction surplus at full friction; the first position where they
cannot is where it stalls.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .cache import disk_cached
from .chain import CONTACT_STIFFNESS, LOADED_N, Chain, ChainStatics, HingeLoop, Solution
from .elbow import DIRECTIONS, LEG, SIDES
from .errors import ParameterError
from .folds import hinge_places, straight_length, track_scales, wall_following_folds
from .params import RobotParams, check_mu
from .path import Piece, PipePath

# A contact this far off its wall does not touch it (the clamping sinks it 0.1 mm).
LIFTED_M = 1.0e-3
# Newton's answer for the next position is the robot moving on smoothly when no joint
# folds more than this beyond the prediction (rad) and the friction use changes by no more.
SMOOTH_FOLD = math.radians(8.0)
SMOOTH_USE = 0.2


@dataclass(frozen=True)
class FreePassage:
    """The passage, per position s (M1's leading end, centre-line station, m)."""

    params: RobotParams
    mu: float
    s: np.ndarray                   # (n,)
    ok: np.ndarray                  # (n,) the equilibrium converged
    q: np.ndarray                   # (n, nq) the chain's coordinates (chain.py)
    use: np.ndarray                 # (n,) fraction of the own-wall friction needed (nan: not solved)
    surplus: np.ndarray             # (n,) forward traction left at full friction, N
    normal: np.ndarray              # (n, nc, 2) N on the left / right wall
    gap: np.ndarray                 # (n, nc, 2) m
    hinge_angles: np.ndarray        # (n, nh) rad
    hinge_commands: np.ndarray      # (n, nh) rad, the gait's folds
    hinge_torques: np.ndarray       # (n, nh) N m
    residual: np.ndarray            # (n,) equilibrium residual
    contact_residual: np.ndarray    # (n,) N
    drive_limited: np.ndarray       # (n,) bool
    contact_names: tuple[str, ...]
    s_to: float                     # the last position planned (s stops at a stall)
    messages: tuple[str, ...]       # (n,) why a position is unsolved or short of friction
    scrub: np.ndarray               # (n, 3) slip each module's track is forced into on the way to s, m

    def passes(self) -> bool:
        """Every position solved, with the friction the motion needs at hand."""
        return bool(self.stall_index() is None and self.s[-1] == self.s_to)

    def stall_index(self) -> int | None:
        """The first position where the friction is short (or unsolved), None when it passes."""
        bad = np.flatnonzero(~self.ok | ~(self.use <= 1))
        return int(bad[0]) if bad.size else None

    def worst_index(self) -> int:
        """The position that needs the most friction (an unsolved one first)."""
        if not np.all(self.ok):
            return int(np.flatnonzero(~self.ok)[0])
        return int(np.nanargmax(self.use))

    def lifted(self, i: int) -> list[str]:
        """Contacts off both walls at position i."""
        return [n for n, g in zip(self.contact_names, self.gap[i]) if np.min(g) > LIFTED_M]

    def to_dict(self) -> dict:
        def fin(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        w, stall = self.worst_index(), self.stall_index()
        return {"model": "posture-solving (free chain)", "mu": self.mu, "passes": self.passes(),
                "stall_s_m": None if stall is None else float(self.s[stall]),
                "stall_why": None if stall is None else self.messages[stall] or "friction short (use > 1)",
                "worst_s_m": float(self.s[w]), "max_friction_use": fin(self.use[w]),
                "mu_needed": fin(self.use[w] * self.mu), "worst_lifted": self.lifted(w),
                "unsolved_positions": int(np.count_nonzero(~self.ok)),
                "max_hinge_torque_Nm": fin(float(np.nanmax(np.abs(self.hinge_torques[self.ok])))) if self.ok.any()
                else None,
                "max_residual": fin(float(np.nanmax(self.residual))),
                "max_contact_residual_N": fin(float(np.nanmax(self.contact_residual))),
                "s_m": self.s.tolist(), "friction_use": [fin(v) for v in self.use],
                "surplus_N": [fin(v) for v in self.surplus],
                "hinge_angles_deg": np.degrees(self.hinge_angles).tolist(),
                "hinge_commands_deg": np.degrees(self.hinge_commands).tolist(),
                "lifted": [self.lifted(i) for i in range(len(self.s))]}


def forced_slip(statics: ChainStatics, s: np.ndarray, sols: list[Solution]) -> np.ndarray:
    """(n, 3): the gross slip each module's track must make from one position to the next
    (0 at the first; after a position not reached, nothing), with one track speed per module
    (the gait's: folds.track_scales) while its loaded own-wall contacts move along the wall
    as the passage's postures have them move (the body point at the wall: its centre along
    the wall's tangent, and its rolling, d/2 times the body's turn).

    A track slips when all its loaded contacts slide the same way, by the least of their
    mismatches (as cosim.checks.NoSlip measures it). How fast the robot goes is not set by
    kinematics: the robot's speed that forces the least slip over the three tracks is taken,
    so this is what no speed avoids: the scrubbing the geometry and the postures force."""
    ch, path, params = statics.chain, statics.path, statics.chain.params
    out = np.zeros((len(s), 3))
    R = params.module_diameter / 2
    speeds = np.linspace(0.5, 2.0, 151)                 # robot speed over the crawl command
    for i in range(1, len(s)):
        a, b = sols[i - 1], sols[i]
        if not (a.ok and b.ok and a.use <= 1 and b.use <= 1):
            break
        ca_, tha = _contact_points(ch, a.q)
        cb, thb = _contact_points(ch, b.q)
        tangent = np.array([np.asarray(statics.where(c)).ravel()[2:] for c in ca_])
        moved = np.sum((cb - ca_) * tangent, axis=1) + np.where(ch.own_left, -R, R) * (thb - tha)
        own = np.where(ch.own_left, a.normal[:, 0], a.normal[:, 1]) > LOADED_N
        track = track_scales(path.heading, lambda x: np.full(np.shape(x), path.diameter), float(s[i - 1]), params,
                             path.total_length) * (s[i] - s[i - 1])
        best = None
        for v in speeds:
            f = np.zeros(3)
            for m in range(3):
                miss = moved[own & (ch.contact_module == m)] - track[m] / v
                if miss.size and (np.all(miss > 0) or np.all(miss < 0)):
                    f[m] = np.min(np.abs(miss))
            if best is None or f.sum() < best.sum():
                best = f
        out[i] = best
    return out


def _contact_points(ch: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Contact ball centres (nc, 2) and their bodies' angles (nc,)."""
    th = q[2:ch.nq]
    axes = np.c_[np.cos(th), np.sin(th)]
    pts = np.vstack([q[:2], q[:2] + np.cumsum(ch.length[:-1, None] * axes[:-1], axis=0)])
    b = ch.contact_body
    return pts[b] + ch.contact_offset[:, None] * axes[b], th[b]


def contact_names(chain: Chain) -> tuple[str, ...]:
    """The contacts' names, as the co-simulation's robot names them (cosim.robot.bodies)."""
    n, k = chain.params.submodules, chain.submodule_contacts
    return tuple(f"M{i + 1}" + (f".{j + 1}" if n > 1 else "") + (f".c{c + 1}" if k > 1 else "")
                 for i in range(3) for j in range(n) for c in range(k))


def free_passage(params: RobotParams, path: PipePath, springs: tuple[np.ndarray, np.ndarray], mu: float,
                 s_from: float, s_to: float, *, step: float = 0.01, hinge: HingeLoop | None = None,
                 submodule_contacts: int = 1, contact_stiffness: float = CONTACT_STIFFNESS,
                 traction_max: float | None = None) -> FreePassage:
    """The passage from s_from towards s_to (M1's leading end, centre-line station, m), up
    to and with the first position where it stalls (the creeping robot gets no further);
    the robot must lie in the first straight piece at s_from. springs: (k in N m/rad, q0 in
    rad) in the robot's convention (M1, M3 on the left wall of travel)."""
    mu = check_mu(mu)
    hinge = hinge or HingeLoop()
    if not (math.isfinite(step) and step > 0):
        raise ParameterError(f"step must be a length > 0 m, got {step!r}")
    behind = s_from - straight_length(params)
    if behind < 0 or s_from > path.pieces[0].length or path.pieces[0].curvature != 0:
        raise ParameterError(f"the robot must start in the first straight piece: M1's leading end at {s_from:g} m "
                             f"and its trailing end at {behind:g} m, the piece is 0 .. "
                             f"{path.pieces[0].length:g} m")
    chain = Chain(params, submodule_contacts)
    statics = ChainStatics(chain, path, contact_stiffness=contact_stiffness)
    offsets, sides = hinge_places(params)
    t_max = params.traction_max if traction_max is None else traction_max
    k, q0 = (np.asarray(v, dtype=float) for v in springs)

    def par(s: float) -> tuple[np.ndarray, np.ndarray]:
        folds = wall_following_folds(path.heading, s, offsets, sides, params, path.total_length)
        return statics.parameters(s, mu, (k, q0), folds, hinge, t_max), folds

    s_all = np.arange(s_from, s_to + 1e-9, step)
    guess = np.r_[chain.straight_coordinates(path, s_from), 0.0]
    sols: list[Solution] = []
    commands = []
    (last, last_folds), last_s = par(s_from), s_from
    for s in s_all:
        p, folds = par(float(s))
        predicted = statics.refolded(statics.transported(guess, float(s) - last_s), folds - last_folds)
        sol = _continue(statics, guess, predicted, last, p)
        commands.append(folds)
        sols.append(sol)
        if not (sol.ok and sol.use <= 1):
            break
        guess, last, last_folds, last_s = np.r_[sol.q, sol.use], p, folds, float(s)
    s_done = s_all[:len(sols)]
    return _collect(chain, mu, s_done, sols, commands, float(s_all[-1]), forced_slip(statics, s_done, sols))


def _continue(statics: ChainStatics, previous: np.ndarray, predicted: np.ndarray, p0: np.ndarray,
              p1: np.ndarray) -> Solution:
    """The equilibrium for p1 that the robot reaches from `previous` (the one for p0).

    Newton from the predicted posture, taken when it lands next to the prediction (the
    robot moved on smoothly). Otherwise the robot has to get there through a change of
    posture (a contact letting go, a module swinging about its hinges), which the
    relaxation follows with the tracks holding the robot only as far as their friction
    allows (ChainStatics.relax): a snap that the friction cannot hold slides it back, and
    the position is one where the friction is short."""
    sol = statics.solve(predicted, p1)
    nq = statics.chain.nq
    if sol.ok and np.max(np.abs(np.diff(sol.q[2:]) - np.diff(predicted[2:nq]))) <= SMOOTH_FOLD \
            and abs(sol.use - previous[-1]) <= SMOOTH_USE:      # no joint folded beyond the prediction
        return sol
    moved = statics.relax(previous, p0, p1)
    if moved.ok or not sol.ok:
        return moved if moved.ok else statics.solve_ipopt(predicted, p1)
    return sol


def _collect(chain: Chain, mu: float, s: np.ndarray, sols: list[Solution], commands: list,
             s_to: float, scrub: np.ndarray) -> FreePassage:
    def stack(attr: str) -> np.ndarray:
        return np.array([getattr(x, attr) for x in sols])

    ok = stack("ok")
    use = np.where(ok, stack("use"), np.nan)
    normal = stack("normal")
    own = normal[:, :, 0] * chain.own_left + normal[:, :, 1] * ~chain.own_left
    surplus = (1 - use) * mu * own.sum(axis=1)
    return FreePassage(params=chain.params, mu=mu, s=s, ok=ok, q=stack("q"), use=use, surplus=surplus, normal=normal,
                       gap=stack("gap"), hinge_angles=stack("hinge_angles"),
                       hinge_commands=np.array(commands), hinge_torques=stack("hinge_torques"),
                       residual=stack("residual"), contact_residual=stack("contact_residual"),
                       drive_limited=stack("drive_limited"), contact_names=contact_names(chain), s_to=s_to,
                       messages=tuple(x.message for x in sols), scrub=scrub)


def elbow_path(params: RobotParams, inner_wall_radius: float, direction: str, side: str, leg: float = LEG) -> PipePath:
    """The elbow of elbow.py (a leg, a left turn of 90 deg with inner-wall radius Rc, a leg)
    as the chain sees it: M1 and M3 on the left wall of travel. With side = "outer" the
    robot rides the other wall, which is the mirrored elbow (about the vertical, which keeps
    gravity): it turns right."""
    if direction not in DIRECTIONS:
        raise ParameterError(f"direction must be one of {', '.join(DIRECTIONS)}, got {direction!r}")
    if side not in SIDES:
        raise ParameterError(f"side must be one of {', '.join(SIDES)}, got {side!r}")
    if not (math.isfinite(inner_wall_radius) and inner_wall_radius > 0):
        raise ParameterError(f"the inner-wall radius must be a finite number > 0 m, got {inner_wall_radius!r}")
    heading, turn = DIRECTIONS[direction], math.pi / 2
    if side == "outer":
        heading, turn = math.pi - heading, -turn
    D = params.pipe_diameter
    return PipePath.elbow(D, leg, inner_wall_radius + D / 2, turn, heading=heading)


@disk_cached
def elbow_free_passage(params: RobotParams, mu: float, inner_wall_radius: float, springs: tuple[tuple[float, ...],
                       tuple[float, ...]], *, direction: str = "v2h-up", side: str = "inner", step: float = 0.01,
                       hinge: HingeLoop | None = None, submodule_contacts: int = 1,
                       contact_stiffness: float = CONTACT_STIFFNESS) -> FreePassage:
    """The posture-solving passage of elbow.py's elbow, from M1's leading end 2 cm before the
    arc (the whole robot in the first leg) to the whole robot 2 cm past it; s is M1's
    leading end along the centre line from the first leg's start. springs: (k in N m/rad,
    q0 in rad), the robot's convention. Kept on disk (cache.py)."""
    path = elbow_path(params, inner_wall_radius, direction, side)
    arc = path.pieces[1].length
    return free_passage(params, path, (np.asarray(springs[0]), np.asarray(springs[1])), mu, LEG - 0.02,
                        LEG + arc + straight_length(params) + 0.02, step=step, hinge=hinge,
                        submodule_contacts=submodule_contacts, contact_stiffness=contact_stiffness)


@dataclass(frozen=True)
class Crawl:
    """The robot crawling steadily in straight pipe, posture and forces solved together."""

    ok: bool
    use: float                      # fraction of the own-wall friction the climb needs
    module_normal: np.ndarray       # (3,) own-wall normal force of M1..M3, N
    normal: np.ndarray              # (nc, 2) per contact, left / right wall, N
    hinge_angles: np.ndarray        # (nh,) rad
    lifted: tuple[str, ...]         # contacts off both walls
    residual: float
    message: str


@disk_cached
def straight_crawl(params: RobotParams, springs: tuple[tuple[float, ...], tuple[float, ...]], mu: float,
                   heading: float, *, modules: str = "foldable", contacts: int = 1, hinge: HingeLoop | None = None,
                   contact_stiffness: float = CONTACT_STIFFNESS, split: tuple[float, ...] | None = None) -> Crawl:
    """Steady crawling in a straight pipe heading `heading` (rad from the horizontal, travel
    direction): the free chain's statics with the robot's own build (foldable modules with
    their hinge loops, or rigid ones with `contacts` contacts each). split: the tracks'
    traction per own-wall contact (N, in contact order), to which the statics adds the same
    share of every contact's friction that balances the robot (use; 0 when the split holds
    it as it is): how velocity-controlled tracks split the traction is not fixed by
    statics, and its moments about the hinges move the normals. The reference the
    co-simulation's contact forces are compared with (cosim.checks)."""
    mu = check_mu(mu)
    p = params if modules == "foldable" else dataclasses.replace(params, submodules=1)
    chain = Chain(p, contacts)
    path = PipePath((Piece((0.0, 0.0), float(heading), 2.0),), p.pipe_diameter)
    statics = ChainStatics(chain, path, contact_stiffness=contact_stiffness)
    par = statics.parameters(1.0, mu, (np.asarray(springs[0]), np.asarray(springs[1])),
                             np.zeros(len(chain.hinges)), hinge or HingeLoop(), p.traction_max,
                             None if split is None else np.asarray(split, dtype=float))
    start = np.r_[chain.straight_coordinates(path, 1.0), 0.0]
    sol = statics.solve(start, par)
    if not sol.ok:           # far from the wall-following start (a wide pipe): IPOPT's line search
        sol = statics.solve_ipopt(start, par)
    own = np.where(chain.own_left, sol.normal[:, 0], sol.normal[:, 1])
    names = contact_names(chain)
    module_normal = np.array([own[chain.contact_module == m].sum() for m in range(3)])
    return Crawl(ok=sol.ok, use=sol.use, module_normal=module_normal, normal=sol.normal, hinge_angles=sol.hinge_angles,
                 lifted=tuple(n for n, g in zip(names, sol.gap) if np.min(g) > LIFTED_M), residual=sol.residual,
                 message=sol.message)
