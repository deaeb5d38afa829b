"""Statics of the robot as a free chain in a pipe: posture and contact forces solved together.

The fixed-posture models (geometry.py, elbow.py) put every submodule on its wall and ask
whether forces exist that hold it there. Here the posture is an unknown, as in the
dynamic model (cosim.robot): M1 (n submodules) -J1- L1 -J2- M2 -J3- L2 -J4- M3, every body
with its own angle, the fold hinges held by their SEAs' position loops, the passive springs
J1..J4, gravity, and wall contacts that may lift.

Coordinates q: M1's leading end P0 (x, y), then the absolute angle of every body; body b's
axis e_b points along the chain (away from M1's end), P_b+1 = P_b + len_b e_b, joint angle =
distal minus proximal body angle (the convention of geometry.py and cosim.robot).

Contacts: each submodule carries `submodule_contacts` omniballs of radius d/2 on its axis,
each facing both walls. The normal force follows the compliant contact law of the dynamic
model, N >= 0 complementary to g + N/k_n >= 0 (g: the ball's gap to the wall; rigid as
k_n -> inf), solved through its smoothing N = k_n (sqrt(g^2 + eps^2) - g) / 2, which differs
from the exact law by at most k_n eps / 2 (reported with each solution).

The question asked at each position s is the one of a robot crawling at creep speed, a
quasi-static motion: no acceleration, and each track's run on the opposite wall (touched by
the track's return run, which moves the other way) sliding, so braking with mu N. What the
own-wall contacts must push is statically indeterminate; every one of them is taken to use
the same fraction `use` of its friction (F = use mu N), the drives' torque limit capping a
module's tractions. The posture and `use` are the unknowns: 13 equilibrium equations and
the station of M1's leading end (what the gait's folds follow) fix the 13 coordinates and
`use`. use <= 1: the tracks can
carry the robot on, with a surplus of (1 - use) mu N forward at full friction; use > 1: the
friction is short there and the robot stalls (or slides back). A solution's residuals are
those of the equilibrium (N, N m), of the station (m) and of the contact law.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .errors import ParameterError, PostureError
from .params import RobotParams
from .path import PipePath

# The dynamic model's contact stiffness (cosim.robot.DynamicsParams takes its default from
# here): 5 N of clamping force sinks 0.1 mm.
CONTACT_STIFFNESS = 5.0e4
# The chassis stopper of a fold hinge beyond its limit (paper Sec. II-A), N m/rad.
HINGE_STOP_STIFFNESS = 200.0
# HingeSEA's position loop in the co-simulation (its Modelica defaults, which a test
# compares with the FMU's): stiffness about the commanded fold, N m/rad, and torque limit.
HINGE_LOOP_STIFFNESS = 10.0
HINGE_TORQUE_LIMIT = 1.0
# A contact carrying less than this is effectively off the wall (the model's own noise
# floor, far below the newtons of clamping): its slip says nothing about its track's.
LOADED_N = 0.05
# Pseudo-transient continuation (ChainStatics.relax): mobility of M1's leading end (m/N) and
# of the body angles (rad/(N m)), and the force that moving the station may take, N.
RELAX_MOBILITY = (1e-4, 0.1)
RELAX_FORCE = 1.0
RELAX_RAMP_STEP = 0.05     # largest share of the parameters' change in one implicit step
RELAX_RAMP_H = 3.0         # largest step while they change (the motion stays overdamped)
RELAX_TRACK_M = 1e-3       # station error at which the relaxing tracks use 76 % of their friction
# Smoothing of the contact law, m: a contact just at its wall carries k_n eps / 2 = 0.125 N,
# one 0.1 mm off 3 mN, and a clamped one (2 N, 40 um sunk) 0.4 % more than the exact law.
CONTACT_SMOOTHING = 5.0e-6


@dataclass(frozen=True)
class HingeLoop:
    """The fold hinges' SEAs as their position loops: tau = clip(K (q_ref - q), +-limit)."""

    stiffness: float = HINGE_LOOP_STIFFNESS
    torque_limit: float = HINGE_TORQUE_LIMIT

    def __post_init__(self) -> None:
        for name in ("stiffness", "torque_limit"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ParameterError(f"hinge loop {name} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class Chain:
    """The chain's bodies, joints and contacts (from Table I), in chain order."""

    params: RobotParams
    submodule_contacts: int = 1
    length: np.ndarray = field(init=False)
    mass: np.ndarray = field(init=False)
    module: np.ndarray = field(init=False)          # module index, -1 for a link
    hinges: tuple[int, ...] = field(init=False)     # joint index of each fold hinge
    springs: tuple[int, ...] = field(init=False)    # joint index of J1..J4
    contact_body: np.ndarray = field(init=False)
    contact_offset: np.ndarray = field(init=False)  # from the body's proximal end, m

    def __post_init__(self) -> None:
        p, n = self.params, self.params.submodules
        if not (isinstance(self.submodule_contacts, int) and 1 <= self.submodule_contacts <= 5):
            raise ParameterError(f"submodule_contacts must be an integer in [1, 5], got {self.submodule_contacts!r}")
        length: list[float] = []
        mass: list[float] = []
        module: list[int] = []
        cbody: list[int] = []
        coff: list[float] = []
        for i in range(3):
            for _ in range(n):
                for k in range(self.submodule_contacts):
                    cbody.append(len(length))
                    coff.append(p.module_length / n * (k + 0.5) / self.submodule_contacts)
                length.append(p.module_length / n)
                mass.append(p.module_mass / n)
                module.append(i)
            if i < 2:
                length.append(p.link_length)
                mass.append(p.link_mass)
                module.append(-1)
        joint_is_spring = [module[j] < 0 or module[j + 1] < 0 for j in range(len(length) - 1)]
        set_ = object.__setattr__
        set_(self, "length", np.array(length))
        set_(self, "mass", np.array(mass))
        set_(self, "module", np.array(module))
        set_(self, "hinges", tuple(j for j, sp in enumerate(joint_is_spring) if not sp))
        set_(self, "springs", tuple(j for j, sp in enumerate(joint_is_spring) if sp))
        set_(self, "contact_body", np.array(cbody))
        set_(self, "contact_offset", np.array(coff))

    @property
    def nb(self) -> int:
        return len(self.length)

    @property
    def nq(self) -> int:
        return 2 + self.nb

    @property
    def nc(self) -> int:
        return len(self.contact_body)

    @property
    def contact_module(self) -> np.ndarray:
        return self.module[self.contact_body]

    @property
    def own_left(self) -> np.ndarray:
        """True where a contact's own wall (its module's, in the zig-zag) is the left one: M1, M3."""
        return self.contact_module != 1

    def straight_coordinates(self, path: PipePath, s: float) -> np.ndarray:
        """q of the zig-zag in straight pipe with M1's leading end at station s (M1, M3 on
        the left wall): exact where the whole robot lies in one straight piece."""
        p = self.params
        h = (path.diameter - p.module_diameter) / 2
        axial = math.sqrt(max(p.link_length ** 2 - (2 * h) ** 2, 0.0))
        c, t = path.point(s)
        heading = math.atan2(t[1], t[0])
        theta, side = [], [1.0, -1.0, 1.0]
        for b in range(self.nb):
            m = self.module[b]
            if m >= 0:
                theta.append(heading + math.pi)
            else:
                i = int(self.module[b - 1])
                theta.append(heading + math.pi + math.atan2(-(side[i + 1] - side[i]) * h, axial))
        p0 = c + h * np.array([-t[1], t[0]])
        return np.concatenate([p0, theta])


def _solve(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    try:
        return np.linalg.solve(A, b)
    except np.linalg.LinAlgError:
        return None


@dataclass(frozen=True)
class Solution:
    """One solved position."""

    ok: bool
    q: np.ndarray                 # coordinates
    use: float                    # fraction of the own-wall friction the motion needs (> 1: short)
    normal: np.ndarray            # (nc, 2) N on the left, right wall, N
    traction: np.ndarray          # (nc, 2) F along the pipe (> 0 forward), N
    gap: np.ndarray               # (nc, 2) ball to wall, m (< 0: sunk in)
    station: np.ndarray           # (nc,) station of each contact, m
    hinge_angles: np.ndarray      # (nh,) rad
    hinge_torques: np.ndarray     # (nh,) N m
    spring_angles: np.ndarray     # (4,) rad
    residual: float               # largest equilibrium / station residual (N, N m, m)
    contact_residual: float       # largest |min(N, g + N/k_n)| of the exact law, N
    drive_limited: bool           # a module's drives at their torque limit
    message: str = ""
    slid: float = 0.0             # m the robot rests behind the position (friction short: use inf)


class ChainStatics:
    """The equilibrium equations of a chain in a path, compiled once and solved per
    position (module docstring)."""

    PARAMS = ("s", "mu", "k", "q0", "q_ref", "hinge_k", "hinge_limit", "traction_max", "given", "split")

    def __init__(self, chain: Chain, path: PipePath, *, contact_stiffness: float = CONTACT_STIFFNESS,
                 smoothing: float = CONTACT_SMOOTHING, stop_stiffness: float = HINGE_STOP_STIFFNESS,
                 gravity_direction: tuple[float, float] = (0.0, -1.0)):
        if not (math.isfinite(contact_stiffness) and contact_stiffness > 0):
            raise ParameterError(f"contact stiffness must be a finite number > 0 N/m, got {contact_stiffness!r}")
        if chain.params.module_diameter >= path.diameter:
            raise PostureError(f"module diameter {chain.params.module_diameter:g} m does not fit the "
                               f"{path.diameter:g} m pipe")
        self.chain, self.path = chain, path
        self.k_n, self.eps, self.k_stop = float(contact_stiffness), float(smoothing), float(stop_stiffness)
        self.gravity = chain.params.gravity * np.asarray(gravity_direction, dtype=float)
        nh = len(chain.hinges)
        sizes = {"s": 1, "mu": 1, "k": 4, "q0": 4, "q_ref": nh, "hinge_k": 1, "hinge_limit": 1, "traction_max": 1,
                 "given": 1, "split": chain.nc}
        self._slices, k = {}, 0
        for name in self.PARAMS:
            self._slices[name] = slice(k, k + sizes[name])
            k += sizes[name]
        self.np = k
        self._build()

    # -- symbolic model ------------------------------------------------------------------
    def _build(self) -> None:
        ch, path = self.chain, self.path
        nq, nb = ch.nq, ch.nb
        x = ca.SX.sym("x", nq + 1)
        par = ca.SX.sym("p", self.np)
        P = {n: par[sl] for n, sl in self._slices.items()}
        q, use = x[:nq], x[nq]
        th = [q[2 + b] for b in range(nb)]
        e = [(ca.cos(t), ca.sin(t)) for t in th]
        pts = [(q[0], q[1])]
        for b in range(nb - 1):
            pts.append((pts[-1][0] + ch.length[b] * e[b][0], pts[-1][1] + ch.length[b] * e[b][1]))
        Q = ca.SX.zeros(nq)

        def force_at(b: int, point, f) -> None:
            """Generalized force of f applied at a point of body b."""
            nonlocal Q
            J = ca.jacobian(ca.vertcat(*point), q)
            Q += ca.mtimes(J.T, ca.vertcat(*f))
            # the point moves with body b: its jacobian above is that of the material point

        for b in range(nb):           # gravity at each centre of mass
            com = (pts[b][0] + ch.length[b] / 2 * e[b][0], pts[b][1] + ch.length[b] / 2 * e[b][1])
            m = float(ch.mass[b])
            force_at(b, com, (m * self.gravity[0], m * self.gravity[1]))
        # contacts
        R, D = ch.params.module_diameter / 2, path.diameter
        mu = P["mu"][0]
        N_all, F_all, g_all, st_all, mods = [], [], [], [], []
        for c in range(ch.nc):
            b = int(ch.contact_body[c])
            o = float(ch.contact_offset[c])
            C = (pts[b][0] + o * e[b][0], pts[b][1] + o * e[b][1])
            st, y, t = path.locate(C)
            nl = (-t[1], t[0])                           # towards the left wall
            for w, (gap, inward) in enumerate(((D / 2 - y - R, (-nl[0], -nl[1])), (D / 2 + y - R, nl))):
                N = self.k_n * (ca.sqrt(gap * gap + self.eps ** 2) - gap) / 2
                own = (w == 0) == bool(ch.own_left[c])
                N_all.append(N)
                g_all.append(gap)
                mods.append((int(ch.contact_module[c]), own, b, C, inward, t))
            st_all.append(st)
        # the tracks: every own-wall contact pushes with use mu N (given = 1: on top of a given
        # traction per contact), capped where a module's drives reach their torque limit;
        # every opposite-wall one brakes with mu N
        given, split = P["given"][0], P["split"]
        pushed = [given * split[k // 2] + use * mu * N for k, N in enumerate(N_all)]
        scale = []
        for m in range(3):
            asked = sum(f for f, md in zip(pushed, mods) if md[0] == m and md[1])
            scale.append(ca.fmin(1, P["traction_max"][0] / ca.fmax(ca.fabs(asked), 1e-12)))
        for N, f_own, (m, own, b, C, inward, t) in zip(N_all, pushed, mods):
            F = f_own * scale[m] if own else -mu * N
            f = (N * inward[0] + F * t[0], N * inward[1] + F * t[1])
            X = (C[0] - R * inward[0], C[1] - R * inward[1])      # on the ball, at the wall
            force_at(b, C, f)
            Q[2 + b] += (X[0] - C[0]) * f[1] - (X[1] - C[1]) * f[0]
            F_all.append(F)
        # joints: J1..J4 springs, fold hinges as their SEAs' position loops, the hinge stop
        joint_q = [th[j + 1] - th[j] for j in range(nb - 1)]
        for n, j in enumerate(ch.springs):
            tau = P["k"][n] * (P["q0"][n] - joint_q[j])
            Q[2 + j + 1] += tau
            Q[2 + j] -= tau
        q_lim = ch.params.hinge_limit
        tau_h = []
        for n, j in enumerate(ch.hinges):
            qh = joint_q[j]
            lim = P["hinge_limit"][0]
            loop = ca.fmin(lim, ca.fmax(-lim, P["hinge_k"][0] * (P["q_ref"][n] - qh)))
            tau = loop - self.k_stop * (ca.fmax(0, qh - q_lim) - ca.fmax(0, -qh - q_lim))
            Q[2 + j + 1] += tau
            Q[2 + j] -= tau
            tau_h.append(tau)
        pt = ca.SX.sym("pt", 2)
        where = path.locate((pt[0], pt[1]))
        self.where = ca.Function("path_where", [pt], [ca.vertcat(where[0], where[1], *where[2])])
        s_lead, _, _ = path.locate(pts[0])
        res = ca.vertcat(Q, s_lead - P["s"][0])
        self.residual = ca.Function("chain_residual", [x, par], [res])
        self.outputs = ca.Function("chain_outputs", [x, par], [
            ca.vertcat(*N_all), ca.vertcat(*F_all), ca.vertcat(*g_all), ca.vertcat(*st_all),
            ca.vertcat(*[joint_q[j] for j in ch.hinges]), ca.vertcat(*tau_h),
            ca.vertcat(*[joint_q[j] for j in ch.springs]), ca.vertcat(*scale)])
        self.linearized = ca.Function("chain_linearized", [x, par], [res, ca.jacobian(res, x)])
        self.lead_station = ca.Function("chain_lead_station", [x], [s_lead])
        # a Newton step into a non-finite region is a failed solve, reported by its residual
        opts = {"abstol": 1e-10, "max_iter": 60, "error_on_fail": False, "show_eval_warnings": False}
        self._solver = ca.rootfinder("chain_statics", "newton", self.residual, opts)
        # IPOPT on the same square system: its line search and restoration phase reach roots
        # that Newton's full steps jump past (a contact letting go within a step)
        nlp = {"x": x, "p": par, "f": 0, "g": res}
        self._ipopt = ca.nlpsol("chain_statics_ipopt", "ipopt", nlp, {
            "print_time": False, "error_on_fail": False, "show_eval_warnings": False,
            "ipopt": {"print_level": 0, "sb": "yes", "max_iter": 300, "tol": 1e-10, "constr_viol_tol": 1e-10}})

    # -- numeric -------------------------------------------------------------------------
    def refolded(self, x: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """x with each fold hinge turned by dq (rad), the shorter side of the chain turning
        about the hinge (a predictor for a jump of the gait's folds: the position loops
        follow their commands)."""
        ch = self.chain
        q = np.asarray(x, dtype=float).copy()
        for j, d in zip(ch.hinges, dq):
            if d == 0:
                continue
            th = q[2:ch.nq]
            pts = np.cumsum(np.vstack([q[:2], ch.length[:-1, None] * np.c_[np.cos(th[:-1]), np.sin(th[:-1])]]),
                            axis=0)
            if j + 1 <= ch.nb / 2:           # front side: bodies 0..j turn by -d about joint j
                c, s = math.cos(-d), math.sin(-d)
                r = q[:2] - pts[j + 1]
                q[:2] = pts[j + 1] + np.array([c * r[0] - s * r[1], s * r[0] + c * r[1]])
                q[2:2 + j + 1] -= d
            else:                            # rear side: bodies j+1.. turn by +d
                q[2 + j + 1:ch.nq] += d
        return q

    def transported(self, x: np.ndarray, ds: float) -> np.ndarray:
        """x carried ds further along the pipe: M1's leading end keeps its offset from the
        centre line, every body turns with the pipe's heading at its own place (a predictor
        for the next position: exact in straight pipe)."""
        ch = self.chain
        q = np.asarray(x, dtype=float)
        th = q[2:ch.nq]
        pts = np.cumsum(np.vstack([q[:2], (ch.length[:-1, None] * np.c_[np.cos(th[:-1]), np.sin(th[:-1])])]), axis=0)

        def heading(s: float) -> float:
            t = self.path.point(s)[1]
            return math.atan2(t[1], t[0])

        turn = []
        for b in range(ch.nb):
            s_b = float(np.asarray(self.where(pts[b])).ravel()[0])
            turn.append((heading(s_b + ds) - heading(s_b) + math.pi) % (2 * math.pi) - math.pi)
        s0, y0 = (float(v) for v in np.asarray(self.where(q[:2])).ravel()[:2])
        c, t = self.path.point(s0 + ds)
        p0 = c + y0 * np.array([-t[1], t[0]])
        return np.r_[p0, th + np.array(turn), q[ch.nq:]]

    def parameters(self, s: float, mu: float, springs: tuple[np.ndarray, np.ndarray], q_ref: np.ndarray,
                   hinge: HingeLoop, traction_max: float, split: np.ndarray | None = None) -> np.ndarray:
        """The parameter vector; split: own-wall traction per contact (N) the tracks push with,
        use then being the same share of every contact's friction on top of it (0 when the
        split holds the robot as it is)."""
        out = np.zeros(self.np)
        values = {"s": s, "mu": mu, "k": springs[0], "q0": springs[1], "q_ref": q_ref,
                  "hinge_k": hinge.stiffness, "hinge_limit": hinge.torque_limit, "traction_max": traction_max,
                  "given": 0.0 if split is None else 1.0,
                  "split": np.zeros(self.chain.nc) if split is None else split}
        for name, sl in self._slices.items():
            out[sl] = np.ravel(np.asarray(values[name], dtype=float))
        return out

    def solve(self, guess: np.ndarray, par: np.ndarray) -> Solution:
        """Newton from `guess` ([q; use]); ok when every residual is at its tolerance."""
        return self.solution(np.asarray(self._solver(guess, par)).ravel(), par)

    def solve_ipopt(self, guess: np.ndarray, par: np.ndarray) -> Solution:
        """IPOPT from `guess`, then Newton from where it ends."""
        x = np.asarray(self._ipopt(x0=guess, p=par, lbg=0, ubg=0)["x"]).ravel()
        polished = self.solve(x, par)
        return polished if polished.ok else self.solution(x, par)

    def relax(self, guess: np.ndarray, p0: np.ndarray, p1: np.ndarray) -> Solution:
        """The equilibrium for p1 reached from `guess` (the equilibrium for p0) by
        pseudo-transient continuation: implicit Euler steps of an overdamped motion,
        x' = M Q(x) (M: a mobility per coordinate), while the parameters (the station, the
        gait's folds) move from p0 to p1, then with the step growing as the motion settles.
        It follows the robot through a snap (a contact letting go, a module swinging off
        its wall), where Newton from the old posture finds no root; at rest, Newton on the
        exact equations finishes from there.

        The tracks hold the station as a speed-controlled drive would, with a traction that
        grows with the station's error from where it was and stops at the friction
        (_track_use): a robot that cannot be held slides back, and rests behind the
        position (use inf, Solution.slid). Where that relaxation fails numerically, the
        station is held exactly instead, with `use` free."""
        sol = self._relax(guess, p0, p1, tracks=True)
        if sol.ok:
            return sol
        held = self._relax(guess, p0, p1, tracks=False)
        return held if held.ok else sol

    def _relax(self, guess: np.ndarray, p0: np.ndarray, p1: np.ndarray, tracks: bool,
               steps: int = 800) -> Solution:
        nq = self.chain.nq
        mob = np.r_[np.full(2, RELAX_MOBILITY[0]), np.full(nq - 2, RELAX_MOBILITY[1])]
        ds = abs(float(p1[self._slices["s"]][0] - p0[self._slices["s"]][0]))
        ramp = max(ds, 1e-3) / (RELAX_MOBILITY[0] * RELAX_FORCE)       # pseudo-time of the move
        x, w, h = np.asarray(guess, dtype=float).copy(), 0.0, 1.0
        u0 = math.atanh(min(max(float(x[nq]), -0.99), 0.99))           # where the tracks were
        for _ in range(steps):
            w_next = min(1.0, w + min(h / ramp, RELAX_RAMP_STEP))
            moved = self._implicit_step(x, (1 - w_next) * p0 + w_next * p1, mob, h, u0 if tracks else None)
            if moved is None:
                h /= 2
                if h < 1e-6:
                    break
                continue
            step, x, w = np.max(np.abs(moved[:nq] - x[:nq])), moved, w_next
            h = min(h * 1.5, 1e6 if w >= 1.0 else RELAX_RAMP_H)
            if w >= 1.0 and not tracks and h >= 1e2:
                sol = self.solve(x, p1)
                if sol.ok:
                    return sol
            elif w >= 1.0 and step < 1e-9:
                break
        sol = self.solve(x, p1)
        if sol.ok or not tracks or abs(x[nq]) < 0.999 or w < 1.0:
            return sol
        # at rest with the tracks at full friction, behind the position: the friction is short
        # here (the robot slides back until its tracks hold it), so use > 1
        rest = p1.copy()
        i = self._slices["s"].start
        slid = float(np.asarray(self.residual(x, p1)).ravel()[-1])
        rest[i] += slid
        held = self.solution(x, rest)
        return replace(held, use=math.copysign(math.inf, x[nq]), slid=-slid,
                       message=f"friction short: the tracks at full friction hold the robot {-slid * 1e3:.1f} mm "
                               "behind this position") if held.ok else sol

    def _track_use(self, q: np.ndarray, par: np.ndarray, u0: float) -> tuple[float, float]:
        """The tracks' friction use at q while relaxing, tanh(u0 + station error / RELAX_TRACK_M),
        and its slope against the error."""
        err = float(par[self._slices["s"]][0]) - float(self.lead_station(np.r_[q, 0.0]))
        u = math.tanh(u0 + err / RELAX_TRACK_M)
        return u, (1 - u * u) / RELAX_TRACK_M

    def _implicit_step(self, x0: np.ndarray, par: np.ndarray, mob: np.ndarray, h: float,
                       u0: float | None) -> np.ndarray | None:
        """One implicit Euler step of length h of the relaxation, by Newton ([q; use]; None
        when it does not converge). u0 None: the station held, use unknown; else the tracks'
        law gives use."""
        nq = self.chain.nq
        x = x0.copy()
        dq = np.full(nq, np.inf)
        for _ in range(8):
            if u0 is not None:
                x[nq], du = self._track_use(x[:nq], par, u0)
            r_dm, J_dm = self.linearized(x, par)
            r, J = np.asarray(r_dm).ravel(), np.asarray(J_dm)
            F = r.copy()
            F[:nq] = (x[:nq] - x0[:nq]) / h - mob * r[:nq]
            JF = -mob[:, None] * J[:nq]
            JF[:, :nq] += np.eye(nq) / h
            if u0 is None:           # [q; use] against [motion; station]
                step = _solve(np.vstack([JF, J[nq]]), -F)
            else:                    # q alone, use following the station's error (row nq of J)
                step = _solve(JF[:, :nq] - np.outer(JF[:, nq], du * J[nq, :nq]), -F[:nq])
                step = None if step is None else np.r_[step, 0.0]
            if step is None or not np.all(np.isfinite(step)):
                return None
            x = x + step
            dq = step[:nq]
            if np.max(np.abs(dq)) < 1e-10:
                break
        if np.max(np.abs(dq)) > 1e-7:
            return None
        if u0 is not None:
            x[nq] = self._track_use(x[:nq], par, u0)[0]
        return x

    def solution(self, x: np.ndarray, par: np.ndarray) -> Solution:
        ch = self.chain
        res = np.asarray(self.residual(x, par)).ravel()
        N, F, g, st, qh, th, qs, scale = (np.asarray(v).ravel() for v in self.outputs(x, par))
        exact = np.abs(np.minimum(N, g + N / self.k_n))
        worst = float(np.max(np.abs(res))) if np.all(np.isfinite(res)) else math.inf
        ok = bool(np.all(np.isfinite(x)) and worst < 1e-7)
        return Solution(ok=ok, q=x[:ch.nq].copy(), use=float(x[ch.nq]), normal=N.reshape(-1, 2),
                        traction=F.reshape(-1, 2), gap=g.reshape(-1, 2), station=st, hinge_angles=qh,
                        hinge_torques=th, spring_angles=qs, residual=worst, contact_residual=float(exact.max()),
                        drive_limited=bool(np.any(scale < 1 - 1e-9)),
                        message="" if ok else f"equilibrium residual {worst:.3g} after Newton")
