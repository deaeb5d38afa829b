"""Linear programs of the design: the spring LP and the friction-limit problems.

All problems share the equilibrium A x = b of statics.assemble and the contact model:
    |F_c| <= mu N_c, N_c >= 0                      (no slip, paper eq. noslip)
    |sum of F_c over module i| <= traction_max     (drive saturation, eq. motortorque)
The fold-hinge moments tau_h are free (the hinge actuators hold the fold angles). Each
hinge appears in one equation only (its sub-chain moment), so those rows and the tau_h
columns are left out of the LP and tau_h is read back from its row afterwards.

Batches (a bend sweep) are solved as one block-diagonal LP: the blocks are independent,
so minimizing the sum minimizes each block, and HiGHS solves one sparse problem much
faster than hundreds of small calls.

scipy is imported where a problem is solved: a co-simulation whose quasi-static answers
come from the cache (cosim.design.cache) never loads it, 0.6 s of start-up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import InfeasibleError
from .statics import Equilibrium

# For the bisection on mu: HiGHS's default 1e-7 feasibility tolerance would blur the
# friction limit at the 1e-6 level (forces are a few newtons).
TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}

# Upper end of every search on mu: no wall grips this well, so a friction need above it
# means that no friction is enough (the drive limit or the geometry rules it out).
MU_HI = 10.0

_STATUS = {0: "optimal", 1: "iteration limit", 2: "infeasible", 3: "unbounded",
           4: "numerical difficulties"}


@dataclass(frozen=True, eq=False)
class Contacts:
    """What the LP needs of the contacts: their module and the friction/motor limits."""

    module: np.ndarray       # (nc,) module index of each contact
    n_modules: int
    traction_max: float      # N per module


@dataclass(frozen=True, eq=False)
class LPResult:
    status: str               # "optimal", "infeasible", "unbounded", ...
    x: np.ndarray | None      # full unknown vector of statics (F, N, tau, tau_h)
    objective: float
    message: str

    @property
    def ok(self) -> bool:
        return self.status == "optimal"


class _Reduced:
    """The equilibrium without the hinge rows/columns, for the LP."""

    def __init__(self, eq: Equilibrium):
        self.eq = eq
        A = eq.A
        hinge_cols = np.arange(eq.n_unknowns)[eq.tau_h]
        # A hinge's row is the only one with a nonzero in its column.
        self.hinge_rows = np.array([int(np.flatnonzero(A[:, c])[0]) for c in hinge_cols],
                                   dtype=int)
        self.rows = np.setdiff1d(np.arange(A.shape[0]), self.hinge_rows)
        self.A = A[np.ix_(self.rows, np.arange(eq.tau.stop))]   # columns F, N, tau

    def full_x(self, z_fnt: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Complete (F, N, tau) with the hinge moments: A_row x - tau_h = b_row."""
        eq = self.eq
        x = np.zeros(eq.n_unknowns)
        x[:eq.tau.stop] = z_fnt
        r = eq.A[self.hinge_rows, :eq.tau.stop] @ z_fnt - b[self.hinge_rows]
        x[eq.tau_h] = r  # coefficient of tau_h in its row is -1
        return x


def _friction_rows(nc: int, mu: float, contacts: Contacts, nv: int
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Rows of |F| <= mu N and |module traction| <= traction_max over [F, N, ...]."""
    eye = np.eye(nc)
    S = np.zeros((contacts.n_modules, nc))
    S[contacts.module, np.arange(nc)] = 1.0
    rows = np.zeros((2 * nc + 2 * contacts.n_modules, nv))
    F, N = slice(0, nc), slice(nc, 2 * nc)
    rows[:nc, F], rows[:nc, N] = eye, -mu * eye
    rows[nc:2 * nc, F], rows[nc:2 * nc, N] = -eye, -mu * eye
    rows[2 * nc:2 * nc + contacts.n_modules, F] = S
    rows[2 * nc + contacts.n_modules:, F] = -S
    rhs = np.r_[np.zeros(2 * nc), np.full(2 * contacts.n_modules, contacts.traction_max)]
    return rows, rhs


def _solve(c: np.ndarray, A_ub: np.ndarray, b_ub: np.ndarray, A_eq: np.ndarray,
           b_eq: np.ndarray, bounds: list, method: str, options: dict | None = None
           ) -> list:
    """Solve one LP per row of b_ub/b_eq (shared matrices) as a block-diagonal LP.

    Returns one scipy result-like tuple (status, x, fun, message) per block.
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    k = b_eq.shape[0]
    nv = len(c)
    if k == 1:
        r = linprog(c, A_ub=A_ub, b_ub=b_ub[0], A_eq=A_eq, b_eq=b_eq[0], bounds=bounds,
                    method=method, options=options)
        return [(r.status, r.x, r.fun, r.message)]
    eye = sp.identity(k, format="csr")
    r = linprog(np.tile(c, k), A_ub=sp.kron(eye, sp.csr_matrix(A_ub), format="csr"),
                b_ub=b_ub.ravel(), A_eq=sp.kron(eye, sp.csr_matrix(A_eq), format="csr"),
                b_eq=b_eq.ravel(), bounds=bounds * k, method=method, options=options)
    if r.status == 0:
        X = r.x.reshape(k, nv)
        return [(0, X[i], float(c @ X[i]), r.message) for i in range(k)]
    # Some block failed: find out which ones, one by one.
    return [_solve(c, A_ub, b_ub[i:i + 1], A_eq, b_eq[i:i + 1], bounds, method, options)[0]
            for i in range(k)]


def _elastic(A_ub: np.ndarray, b_ub: np.ndarray, A_eq: np.ndarray, b_eq: np.ndarray,
             bounds: list, method: str, tol: float = 1e-8) -> list:
    """Feasibility of many right-hand sides in one always-feasible LP.

    The equalities get slacks s+ - s- with cost 1 (phase one of the simplex method): a
    block is feasible iff its slacks vanish. One failing block then does not force a
    block-by-block re-solve.
    """
    m, nv = A_eq.shape
    A_e = np.hstack([A_eq, np.eye(m), -np.eye(m)])
    A_u = np.hstack([A_ub, np.zeros((A_ub.shape[0], 2 * m))])
    c = np.r_[np.zeros(nv), np.ones(2 * m)]
    k = b_eq.shape[0]
    sols = _solve(c, A_u, np.tile(b_ub, (k, 1)), A_e, b_eq,
                  list(bounds) + [(0, None)] * (2 * m), method)
    out = []
    for status, z, fun, msg in sols:
        scale = 1.0 + np.abs(z[:nv]).max() if status == 0 else 1.0
        if status == 0 and fun <= tol * scale:
            out.append((0, z[:nv], 0.0, msg))
        else:
            out.append((2, None, float("nan"), f"infeasible (slack {fun:.3g})"))
    return out


SHARING = ("optimal", "equal")


def _equal_share_rows(contacts: Contacts, nv: int) -> np.ndarray:
    """Rows of (traction of module i) - (traction of module i+1) = 0 over [F, ...]."""
    nc = len(contacts.module)
    S = np.zeros((contacts.n_modules, nc))
    S[contacts.module, np.arange(nc)] = 1.0
    rows = np.zeros((contacts.n_modules - 1, nv))
    rows[:, :nc] = S[:-1] - S[1:]
    return rows


def spring_lp(eq: Equilibrium, b: np.ndarray, contacts: Contacts, mu: float,
              method: str = "highs", sharing: str = "optimal") -> list[LPResult]:
    """Paper eq. (spring_opti): min sum_j |tau_j| s.t. equilibrium, no slip, motor limit.

    `b` is (m,) or (k, m) for a batch; returns one LPResult per right-hand side.
    |tau_j| is linearized as tau_j = p_j - n_j with p, n >= 0 and cost p + n (at the
    optimum one of the two is zero).

    sharing = "optimal" is the paper's problem: the LP picks how the modules share the
    traction. "equal" adds that every module carries the same traction, which is what
    identical velocity-controlled drives do on a statically indeterminate robot (the
    split follows their equal servo and track compliance, not the friction margins; see
    docs/quasistatic.md): springs that hold then hold for the split the drives make.
    """
    _check_sharing(sharing)
    red = _Reduced(eq)
    B = np.atleast_2d(np.asarray(b, dtype=float))
    nc, ns = eq.n_contacts, eq.n_springs
    nv = 2 * nc + 2 * ns
    Ar = red.A
    A_eq = np.hstack([Ar[:, :2 * nc], Ar[:, 2 * nc:], -Ar[:, 2 * nc:]])
    c = np.r_[np.zeros(2 * nc), np.ones(2 * ns)]
    A_ub, b_ub = _friction_rows(nc, mu, contacts, nv)
    bounds = [(None, None)] * nc + [(0, None)] * (nc + 2 * ns)
    B_eq = B[:, red.rows]
    if sharing == "equal":
        share = _equal_share_rows(contacts, nv)
        A_eq = np.vstack([A_eq, share])
        B_eq = np.hstack([B_eq, np.zeros((len(B), len(share)))])
    sols = _solve(c, A_ub, np.tile(b_ub, (len(B), 1)), A_eq, B_eq, bounds, method)
    out = []
    for (status, z, fun, msg), bi in zip(sols, B):
        if status != 0:
            out.append(LPResult(_STATUS.get(status, str(status)), None, float("nan"), msg))
            continue
        fnt = np.r_[z[:2 * nc], z[2 * nc:2 * nc + ns] - z[2 * nc + ns:]]
        out.append(LPResult("optimal", red.full_x(fnt, bi), float(fun), msg))
    return out


def _check_sharing(sharing: str) -> None:
    if sharing not in SHARING:
        raise ValueError(f"traction sharing must be one of {', '.join(SHARING)}, got {sharing!r}")


def fixed_spring_lp(eq: Equilibrium, b: np.ndarray, tau: np.ndarray, contacts: Contacts,
                    mu: float, objective: str = "feasibility",
                    method: str = "highs", options: dict | None = None,
                    sharing: str = "optimal") -> list[LPResult]:
    """Equilibrium with the spring moments fixed to `tau` (one row per problem or shared).

    objective: "feasibility" (any point) or "max_normal" (maximize sum N, the paper's
    eq. fric_opti with its sum N^2 replaced by the linear sum N: maximizing a convex
    function is not a convex problem, and both push the normal forces up).
    sharing: as in spring_lp ("equal": every module carries the same traction).
    """
    _check_sharing(sharing)
    red = _Reduced(eq)
    B = np.atleast_2d(np.asarray(b, dtype=float))
    T = np.broadcast_to(np.atleast_2d(np.asarray(tau, dtype=float)), (len(B), eq.n_springs))
    nc = eq.n_contacts
    Ar = red.A
    A_eq = Ar[:, :2 * nc]
    b_eq = B[:, red.rows] - T @ Ar[:, 2 * nc:].T
    if objective == "max_normal":
        c = np.r_[np.zeros(nc), -np.ones(nc)]
    elif objective == "feasibility":
        c = np.zeros(2 * nc)
    else:
        raise ValueError(f"unknown objective {objective!r}")
    A_ub, b_ub = _friction_rows(nc, mu, contacts, 2 * nc)
    bounds = [(None, None)] * nc + [(0, None)] * nc
    if sharing == "equal":
        share = _equal_share_rows(contacts, 2 * nc)
        A_eq = np.vstack([A_eq, share])
        b_eq = np.hstack([b_eq, np.zeros((len(B), len(share)))])
    if objective == "feasibility" and len(B) > 1:
        sols = _elastic(A_ub, b_ub, A_eq, b_eq, bounds, method)
    else:
        sols = _solve(c, A_ub, np.tile(b_ub, (len(B), 1)), A_eq, b_eq, bounds, method,
                      options)
    out = []
    for (status, z, fun, msg), bi, ti in zip(sols, B, T):
        if status != 0:
            out.append(LPResult(_STATUS.get(status, str(status)), None, float("nan"), msg))
            continue
        out.append(LPResult("optimal", red.full_x(np.r_[z, ti], bi), float(fun), msg))
    return out


def min_feasible_mu(eq: Equilibrium, b: np.ndarray, tau: np.ndarray, contacts: Contacts,
                    mu_hi: float = MU_HI, rtol: float = 1e-9,
                    sharing: str = "optimal") -> tuple[float, LPResult]:
    """Smallest mu for which the fixed-spring equilibrium is feasible, by bisection.

    Feasibility is monotone in mu (the friction cones only grow), so bisection on the
    feasibility LP brackets the limit to `rtol`. Returns (mu, the feasible LP at mu).
    Raises InfeasibleError if even mu_hi is not enough (motor limit or geometry).
    """
    def feasible(mu: float) -> LPResult:
        return fixed_spring_lp(eq, b, tau, contacts, mu, "feasibility", options=TIGHT,
                               sharing=sharing)[0]

    top = feasible(mu_hi)
    if not top.ok:
        raise InfeasibleError(
            f"the fixed springs cannot hold the robot even with mu = {mu_hi:g} "
            f"({top.status}); the drive limit or the spring torques rule it out")
    lo, hi, best = 0.0, mu_hi, top
    while hi - lo > rtol * max(hi, 1e-12):
        mid = 0.5 * (lo + hi)
        r = feasible(mid)
        if r.ok:
            hi, best = mid, r
        else:
            lo = mid
    return hi, best


def robust_spring_lp(eq: Equilibrium, B: np.ndarray, contacts: Contacts, mu: float,
                     method: str = "highs") -> tuple[LPResult, np.ndarray | None]:
    """One set of spring moments that holds the robot for every right-hand side in B.

    min sum_j |tau_j| s.t. for each row b_i of B there are contact forces x_i with
    equilibrium, no slip and the drive limit, all with the same tau. This is the
    selection the paper's max-over-phi rule stands in for. Returns (result with the
    shared tau in x[eq.tau] and the first block's forces, all blocks' full x (k, n)).
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    red = _Reduced(eq)
    B = np.atleast_2d(np.asarray(B, dtype=float))
    k = len(B)
    nc, ns = eq.n_contacts, eq.n_springs
    Ar = red.A
    A_fn, A_t = Ar[:, :2 * nc], Ar[:, 2 * nc:]
    ub1, bub1 = _friction_rows(nc, mu, contacts, 2 * nc)
    eye = sp.identity(k, format="csr")
    A_eq = sp.hstack([sp.csr_matrix(np.tile(A_t, (k, 1))), sp.csr_matrix(np.tile(-A_t, (k, 1))),
                      sp.kron(eye, sp.csr_matrix(A_fn))], format="csr")
    A_ub = sp.hstack([sp.csr_matrix((k * ub1.shape[0], 2 * ns)),
                      sp.kron(eye, sp.csr_matrix(ub1))], format="csr")
    c = np.r_[np.ones(2 * ns), np.zeros(k * 2 * nc)]
    bounds = [(0, None)] * (2 * ns) + ([(None, None)] * nc + [(0, None)] * nc) * k
    r = linprog(c, A_ub=A_ub, b_ub=np.tile(bub1, k), A_eq=A_eq, b_eq=B[:, red.rows].ravel(),
                bounds=bounds, method=method)
    if r.status != 0:
        return LPResult(_STATUS.get(r.status, str(r.status)), None, float("nan"),
                        r.message), None
    tau = r.x[:ns] - r.x[ns:2 * ns]
    FN = r.x[2 * ns:].reshape(k, 2 * nc)
    X = np.array([red.full_x(np.r_[FN[i], tau], B[i]) for i in range(k)])
    return LPResult("optimal", X[0], float(r.fun), r.message), X


def passage_spring_lp(eqs: list[Equilibrium], B: npt.ArrayLike, Q: npt.ArrayLike,
                      contacts: list[Contacts], mu: float, method: str = "highs"
                      ) -> tuple[np.ndarray, np.ndarray]:
    """One spring set (k, c = k q0) that holds the robot at every posture i.

    Posture i has its own equilibrium eqs[i], right-hand side B[i] and spring angles
    Q[i]; its spring moments tau_i = k (q0 - Q[i]) = c - k Q[i] are linear in (k, c).
    min mean_i sum_j |tau_ij| s.t. k >= 0, |q0| <= pi (as |c| <= pi k) and, per
    posture, contact forces with equilibrium, no slip and the drive limit. Returns
    (k in N m/rad, c in N m); raises InfeasibleError if no spring set holds everywhere.
    """
    import scipy.sparse as sp
    from scipy.optimize import linprog

    reds = [_Reduced(e) for e in eqs]
    m = len(reds)
    nc, ns = eqs[0].n_contacts, eqs[0].n_springs
    nz = 2 * nc + ns                                     # per posture: F, N, |tau| bound
    eq_k, eq_c, eq_z, b_eq, ub_k, ub_c, ub_z, b_ub = [], [], [], [], [], [], [], []
    for red, b, q, con in zip(reds, np.atleast_2d(B), np.atleast_2d(Q), contacts):
        A_fn, A_t = red.A[:, :2 * nc], red.A[:, 2 * nc:]
        eq_k.append(-A_t * q[None, :])
        eq_c.append(A_t)
        eq_z.append(np.hstack([A_fn, np.zeros((len(A_fn), ns))]))
        b_eq.append(b[red.rows])
        fr, fr_rhs = _friction_rows(nc, mu, con, 2 * nc)
        eye = np.eye(ns)
        # c - q k - t <= 0 and -(c - q k) - t <= 0: t bounds |tau|.
        ub_k.append(np.vstack([np.zeros((len(fr), ns)), -np.diag(q), np.diag(q)]))
        ub_c.append(np.vstack([np.zeros((len(fr), ns)), eye, -eye]))
        ub_z.append(np.vstack([np.hstack([fr, np.zeros((len(fr), ns))]),
                               np.hstack([np.zeros((2 * ns, 2 * nc)), np.vstack([-eye, -eye])])]))
        b_ub.append(np.r_[fr_rhs, np.zeros(2 * ns)])
    eye = np.eye(ns)
    A_eq = sp.hstack([sp.csr_matrix(np.vstack(eq_k)), sp.csr_matrix(np.vstack(eq_c)),
                      sp.block_diag(eq_z, format="csr")], format="csr")
    preload = sp.hstack([sp.csr_matrix(np.vstack([-np.pi * eye, -np.pi * eye])),
                         sp.csr_matrix(np.vstack([eye, -eye])), sp.csr_matrix((2 * ns, m * nz))])
    A_ub = sp.vstack([sp.hstack([sp.csr_matrix(np.vstack(ub_k)), sp.csr_matrix(np.vstack(ub_c)),
                                 sp.block_diag(ub_z, format="csr")]), preload], format="csr")
    cost = np.r_[np.zeros(2 * ns), np.tile(np.r_[np.zeros(2 * nc), np.ones(ns)], m) / m]
    bounds = ([(0, None)] * ns + [(None, None)] * ns
              + ([(None, None)] * nc + [(0, None)] * (nc + ns)) * m)
    r = linprog(cost, A_ub=A_ub, b_ub=np.r_[np.concatenate(b_ub), np.zeros(2 * ns)], A_eq=A_eq,
                b_eq=np.concatenate(b_eq), bounds=bounds, method=method)
    if r.status != 0:
        raise InfeasibleError(f"no single spring set holds the robot at every position at mu = {mu:g} "
                              f"({_STATUS.get(r.status, r.status)})")
    return r.x[:ns], r.x[ns:2 * ns]
