"""Symbolic (CasADi SX) equations of motion and the one-communication-step Function.

Equations: M(q) dv/dt = Q(q, v, z, u, walls) - h(q, v), with q the reference point and
absolute body angles (bodies.py). M is assembled in closed form from the constant factors
S_j, C_jk (bodies.mass_coefficients) and cos(th_j - th_k); h holds the velocity-product
terms -sum_j C_kj w_j^2 sin(th_j - th_k); Q collects gravity, joint springs and dampers,
hinge torques, contact forces (J^T f, accumulated per body and swept back along the
chain). M dv = rhs is solved by an unrolled LDL^T factorization (M is symmetric positive
definite), so no linear-solver call remains in the generated code.

Integrator: semi-implicit (symplectic) Euler with a fixed substep dt = h / substeps:
    forces at (q_n, v_n, z_n);  v_{n+1} = v_n + dt M^-1 (Q - h);  q_{n+1} = q_n + dt v_{n+1}
The bristle deflection is advanced with the same dt inside the force law (below).
Symplectic Euler is explicit (cheap), has bounded energy error for the stiff contact and
bristle springs, and is stable for omega dt < 2; with the defaults the
stiffest mode (bristle on the effective tangential mass of a submodule, about 1100 rad/s)
gives omega dt = 0.11 at dt = 1e-4 s.

Contact law per contact and wall (contact.py for the geometry):
    delta = d/2 - g (penetration), ddelta = -v_c . n_c
    N = max(0, k_n delta + c_n min(1, max(delta, 0)/depth) ddelta)     (0 without contact)
    slip velocity v_s = (velocity of the track surface at the contact point) . t_c, where
    the track surface moves at the body point velocity plus sigma v_track (e_b . t_c) t_c
    (sigma = +1 on the module's own wall, where the lower track run touches; -1 on the
    opposite wall, touched by the upper run, which moves the other way).
    Elasto-plastic bristle (Dupont-type, sharp saturation, i.e. a return mapping):
        z* = z + dt v_s;  z_max = mu N / k_b;  z' = clip(z*, -z_max, z_max)
        F = -clip(k_b z' + c_b v_s, -mu N, mu N)        (force on the robot along t_c)
        sliding  <=>  |z*| > z_max and N > 0
        gross slip of the substep: z* - z' while N > 0 (the part of the motion the
        bristle cannot take up elastically; zero in stick and off the wall)
    In stick the bristle is a spring anchored to the wall: a load below mu N moves the
    contact only by its elastic deflection (true static friction, no creep).
Drive load: the friction force does work on the track surface; per module
    tau_load(module) = -r sum_c,walls sigma F (e_b . t_c),  each of its 2 drives half.
    Positive tau_load opposes positive drive rotation (DriveMotor FMU convention).
Hinges of foldable modules: roll angle phi of the module selects the folding plane.
    in-plane hinge torque = tau_hinge cos(phi) - (k_mis q + c_mis dq) sin(phi)^2
                            - k_hold q - (c_hold + c_hinge) dq
    (q, dq: in-plane fold angle and rate). The hinge angle seen by the SEA is
    q_h = cos(phi) q (virtual work: tau_plane dq = tau_hinge dq_h), dq_h its derivative.
    At phi = pi the hinge axis is reversed in the plane (cos = -1). Roll does not change
    which track run faces which wall: the paper's robot rolls as a whole about the pipe
    axis, so each module's lower run stays on its own wall.
Roll load per module (RollMotor convention, positive opposes positive rotation):
    tau_roll = I_roll (w - w_prev)/h + c_roll w + e_rr (sum of the module's N) tanh(w/w_eps)
    (the module's own roll inertia, a viscous term and a smooth rolling resistance).
Outputs of a block are the mean over its substeps of loads and contact forces, the
fraction of substeps in which each bristle was saturated ('slide'), the gross slip
velocity (the block's summed gross slip over its duration, 'v_slip'), and end-of-step
kinematics (hinge angles and rates, clearances, spring angles and torques, reference
point).
"""
from __future__ import annotations

from typing import Any

import casadi as ca

from .bodies import FRAME_FIELDS, WALL_FIELDS, Layout, param_layout, upper_index
from .contact import clearance

NW = len(WALL_FIELDS)


class _Syms:
    """Named views of the symbolic input vectors."""

    def __init__(self, layout: Layout, u: ca.SX, walls: ca.SX, p: ca.SX):
        self.layout = layout
        idx = layout.input_index()
        self.v_track = [(u[int(idx["drive"][i, 0])] + u[int(idx["drive"][i, 1])]) / 2
                        for i in range(3)]
        self.tau_hinge = [u[int(k)] for k in idx["hinge"]]
        self.phi = [u[int(k)] for k in idx["phi"]]
        self.w = [u[int(k)] for k in idx["w"]]
        self.walls = walls
        pl = param_layout(layout)
        self.P = {name: p[sl] for name, sl in pl.slices.items()}
        nfr = 2 * layout.nc * NW
        self.frame = [walls[nfr + k] for k in range(len(FRAME_FIELDS))]
        self.cphi = [ca.cos(ph) for ph in self.phi]
        self.sphi = [ca.sin(ph) for ph in self.phi]

    def wall(self, c: int, slot: int) -> list[ca.SX]:
        base = (2 * c + slot) * NW
        return [self.walls[base + k] for k in range(NW)]

    def scalar(self, name: str) -> ca.SX:
        return self.P[name][0]


def _kinematics(layout: Layout, s: _Syms, q: ca.SX, v: ca.SX) -> dict:
    """Joint points, their velocities, axis directions of every body."""
    nb = layout.nb
    length = s.P["length"]
    th, om = [q[2 + b] for b in range(nb)], [v[2 + b] for b in range(nb)]
    cth, sth = [ca.cos(t) for t in th], [ca.sin(t) for t in th]
    P = [(q[0], q[1])]
    V = [(v[0], v[1])]
    for b in range(nb - 1):
        lb = length[b]
        P.append((P[-1][0] + lb * cth[b], P[-1][1] + lb * sth[b]))
        V.append((V[-1][0] - lb * om[b] * sth[b], V[-1][1] + lb * om[b] * cth[b]))
    return {"th": th, "om": om, "c": cth, "s": sth, "P": P, "V": V}


def _contact_centre(layout: Layout, s: _Syms, kin: dict, c: int) -> tuple:
    b = layout.contact_body[c]
    o = s.P["offset"][c]
    P, V, ct, st, om = kin["P"][b], kin["V"][b], kin["c"][b], kin["s"][b], kin["om"][b]
    C = (P[0] + o * ct, P[1] + o * st)
    Vc = (V[0] - o * om * st, V[1] + o * om * ct)
    return C, Vc


def _hinge_plane(s: _Syms, layout: Layout, k: int, kin: dict) -> tuple:
    """In-plane fold angle/rate of hinge k and the cos/sin of its module's roll."""
    j = layout.hinge_joints[k]
    m = layout.joint_module[j]
    qp = kin["th"][j + 1] - kin["th"][j]
    dqp = kin["om"][j + 1] - kin["om"][j]
    return qp, dqp, s.cphi[m], s.sphi[m], m


def _ldl_solve(M: list[list[ca.SX]], rhs: list[ca.SX]) -> list[ca.SX]:
    """Solve M x = rhs for symmetric positive definite M by an unrolled LDL^T."""
    n = len(rhs)
    L: list[list[Any]] = [[None] * n for _ in range(n)]
    D: list[Any] = [None] * n
    for j in range(n):
        dj = M[j][j]
        for k in range(j):
            dj = dj - L[j][k] * L[j][k] * D[k]
        D[j] = dj
        inv = 1 / dj
        for i in range(j + 1, n):
            lij = M[i][j]
            for k in range(j):
                lij = lij - L[i][k] * L[j][k] * D[k]
            L[i][j] = lij * inv
    y = list(rhs)
    for i in range(n):
        for k in range(i):
            y[i] = y[i] - L[i][k] * y[k]
    x = [y[i] / D[i] for i in range(n)]
    for i in reversed(range(n)):
        for k in range(i + 1, n):
            x[i] = x[i] - L[k][i] * x[k]
    return x


def _mass_matrix(layout: Layout, s: _Syms, kin: dict) -> list[list[ca.SX]]:
    nb, nq = layout.nb, layout.nq
    S, Cp, inertia = s.P["S"], s.P["C"], s.P["inertia"]
    iu = upper_index(nb)
    c, sn = kin["c"], kin["s"]
    mtot = ca.sum1(s.P["mass"])
    M = [[ca.SX(0)] * nq for _ in range(nq)]
    M[0][0] = M[1][1] = mtot
    for j in range(nb):
        # d com / d th_j = a perp(e_j), perp(e_j) = (-sin, cos)
        M[0][2 + j] = M[2 + j][0] = -S[j] * sn[j]
        M[1][2 + j] = M[2 + j][1] = S[j] * c[j]
        M[2 + j][2 + j] = Cp[int(iu[j, j])] + inertia[j]
        for k in range(j + 1, nb):
            val = Cp[int(iu[j, k])] * (c[j] * c[k] + sn[j] * sn[k])
            M[2 + j][2 + k] = M[2 + k][2 + j] = val
    return M


def _bias(layout: Layout, s: _Syms, kin: dict) -> list[ca.SX]:
    """Velocity-product terms h (M dv/dt + h = Q)."""
    nb = layout.nb
    S, Cp = s.P["S"], s.P["C"]
    iu = upper_index(nb)
    c, sn, om = kin["c"], kin["s"], kin["om"]
    w2 = [o * o for o in om]
    hx = -sum(S[j] * w2[j] * c[j] for j in range(nb))
    hy = -sum(S[j] * w2[j] * sn[j] for j in range(nb))
    h = [hx, hy] + [ca.SX(0)] * nb
    for k in range(nb):
        acc = ca.SX(0)
        for j in range(nb):
            if j == k:
                continue
            sjk = sn[j] * c[k] - c[j] * sn[k]          # sin(th_j - th_k)
            acc = acc - Cp[int(iu[k, j])] * w2[j] * sjk
        h[2 + k] = acc
    return h


STOP_FADE = 3.5e-3  # rad (0.2 deg)


def _joint_torques(layout: Layout, s: _Syms, kin: dict,
                   start: tuple[list, list] | None = None) -> tuple[list, list, list]:
    """Moment of every joint on its distal body; spring torques; hinge outputs.

    start = (q_h, dq_h) of every hinge at the beginning of the block: the coupling
    stiffness/damping extrapolate the held tau_hinge input with the SEA's own local
    slope (an interface Jacobian), which keeps stiff hinge couplings stable.
    """
    th, om = kin["th"], kin["om"]
    tau = [ca.SX(0)] * len(layout.joint_names)
    spring_tau = []
    for n, j in enumerate(layout.spring_joints):
        qj, dqj = th[j + 1] - th[j], om[j + 1] - om[j]
        ts = s.P["k_spring"][n] * (s.P["q0"][n] - qj)
        spring_tau.append((qj, ts))
        tau[j] = ts - s.P["c_spring"][n] * dqj
    hinge_out = []
    k_mis, c_mis = s.scalar("k_mis"), s.scalar("c_mis")
    k_hold, c_hold = s.scalar("k_hold"), s.scalar("c_hold")
    k_cpl, c_cpl = s.scalar("k_couple"), s.scalar("c_couple")
    q_stop, k_stop, c_stop = s.scalar("q_stop"), s.scalar("k_stop"), s.scalar("c_stop")
    for k, j in enumerate(layout.hinge_joints):
        qp, dqp, cp, sp, m = _hinge_plane(s, layout, k, kin)
        s2 = sp * sp
        qh, dqh = cp * qp, cp * dqp - sp * s.w[m] * qp
        t_sea = s.tau_hinge[k]
        if start is not None:
            t_sea = t_sea - k_cpl * (qh - start[0][k]) - c_cpl * (dqh - start[1][k])
        # The chassis stopper at +-q_stop (paper: the slider assembly limits the hinge):
        # a stiff spring, its damping faded in over the first STOP_FADE of penetration so
        # the torque is continuous at first touch (and bounded: stable in the substeps).
        pen = ca.fmax(0, qp - q_stop) - ca.fmax(0, -qp - q_stop)
        t_stop = -k_stop * pen - c_stop * ca.fmin(1, ca.fabs(pen) / STOP_FADE) * dqp
        tau[j] = (t_sea * cp - (k_mis * qp + c_mis * dqp) * s2 - k_hold * qp
                  - (c_hold + s.P["c_hinge"][k]) * dqp + t_stop)
        hinge_out.append((qh, dqh))
    return tau, spring_tau, hinge_out


def _contacts(layout: Layout, s: _Syms, kin: dict, z: ca.SX, dt: ca.SX) -> dict:
    """Forces of every contact and wall, the new bristle states, loads, diagnostics."""
    nb = layout.nb
    R, k_n, c_n, depth = s.scalar("radius"), s.scalar("k_n"), s.scalar("c_n"), s.scalar("depth")
    k_b, c_b, r_sp = s.scalar("k_b"), s.scalar("c_b"), s.scalar("sprocket")
    fb = [[ca.SX(0), ca.SX(0)] for _ in range(nb)]      # force per body
    mb = [ca.SX(0) for _ in range(nb)]                  # moment about the body's P_b
    z_new, N_all, F_all, slide_all, slip_all = [], [], [], [], []
    drive = [ca.SX(0)] * 3
    for c in range(layout.nc):
        b, m = layout.contact_body[c], layout.contact_module[c]
        C, Vc = _contact_centre(layout, s, kin, c)
        om, eb = kin["om"][b], (kin["c"][b], kin["s"][b])
        Pb = kin["P"][b]
        for slot, sigma in ((0, 1.0), (1, -1.0)):
            wall = s.wall(c, slot)
            mu = wall[7]
            g, (ncx, ncy), (tcx, tcy) = clearance(C, wall)
            delta = R - g
            ddelta = -(Vc[0] * ncx + Vc[1] * ncy)
            N = ca.fmax(0, k_n * delta + c_n * ca.fmin(1, ca.fmax(delta, 0) / depth) * ddelta)
            Xx, Xy = C[0] - R * ncx, C[1] - R * ncy            # contact point on the ball
            vx, vy = Vc[0] + om * R * ncy, Vc[1] - om * R * ncx  # body point velocity
            et = eb[0] * tcx + eb[1] * tcy
            vs = vx * tcx + vy * tcy + sigma * s.v_track[m] * et
            zi = z[2 * c + slot]
            fmax = mu * N
            zmax = fmax / k_b
            zp = zi + dt * vs
            zn = ca.fmin(zmax, ca.fmax(-zmax, zp))
            F = -ca.fmin(fmax, ca.fmax(-fmax, k_b * zn + c_b * vs))
            slide = (ca.fabs(zp) > zmax) * (N > 0)
            fx, fy = N * ncx + F * tcx, N * ncy + F * tcy
            fb[b][0] += fx
            fb[b][1] += fy
            mb[b] += (Xx - Pb[0]) * fy - (Xy - Pb[1]) * fx
            drive[m] = drive[m] - r_sp * sigma * F * et
            z_new.append(zn)
            N_all.append(N)
            F_all.append(F)
            slide_all.append(slide)
            slip_all.append((zp - zn) * (N > 0))
    return {"fb": fb, "mb": mb, "z": z_new, "N": N_all, "F": F_all, "slide": slide_all,
            "slip": slip_all, "drive": drive}


def substep_function(layout: Layout) -> ca.Function:
    """f(xa, par) -> xa_next: one symplectic-Euler substep with output accumulators.

    xa = [x (nx); acc (drive 3, N 2nc, F 2nc, slide 2nc, gross slip 2nc)],
    par = [u; walls; p; dt; q_h and dq_h of the hinges at the block start].
    """
    nq, nb, nc = layout.nq, layout.nb, layout.nc
    pl = param_layout(layout)
    nacc = 3 + 8 * nc
    nh = layout.nh
    xa = ca.SX.sym("xa", layout.nx + nacc)
    par = ca.SX.sym("par", layout.nu + layout.nw + pl.size + 1 + 2 * nh)
    u = par[:layout.nu]
    walls = par[layout.nu:layout.nu + layout.nw]
    k0 = layout.nu + layout.nw + pl.size
    p = par[layout.nu + layout.nw:k0]
    dt = par[k0]
    start = ([par[k0 + 1 + k] for k in range(nh)], [par[k0 + 1 + nh + k] for k in range(nh)])
    s = _Syms(layout, u, walls, p)
    sl = layout.state_slices()
    q, v, z = xa[sl["q"]], xa[sl["v"]], xa[sl["z"]]
    kin = _kinematics(layout, s, q, v)
    con = _contacts(layout, s, kin, z, dt)
    tau, _, _ = _joint_torques(layout, s, kin, start)
    # Per-body loads: gravity at the centre of mass, contacts, joint moments.
    g = s.P["gravity"]
    mass, length = s.P["mass"], s.P["length"]
    fb, mb = con["fb"], con["mb"]
    for b in range(nb):
        fx, fy = mass[b] * g[0], mass[b] * g[1]
        fb[b][0] += fx
        fb[b][1] += fy
        half = length[b] / 2
        mb[b] += half * (kin["c"][b] * fy - kin["s"][b] * fx)
    for j, t in enumerate(tau):           # joint j: body j (proximal) -> j + 1 (distal)
        mb[j + 1] += t
        mb[j] -= t
    # Generalized forces: Q_th_k = mb_k + len_k perp(e_k) . (sum of forces on bodies > k)
    Q = [ca.SX(0)] * nq
    sx, sy = ca.SX(0), ca.SX(0)
    for k in reversed(range(nb)):
        Q[2 + k] = mb[k] + length[k] * (-kin["s"][k] * sx + kin["c"][k] * sy)
        sx, sy = sx + fb[k][0], sy + fb[k][1]
    Q[0], Q[1] = sx, sy
    M = _mass_matrix(layout, s, kin)
    h = _bias(layout, s, kin)
    acc = _ldl_solve(M, [Q[i] - h[i] for i in range(nq)])
    v_new = [v[i] + dt * acc[i] for i in range(nq)]
    q_new = [q[i] + dt * v_new[i] for i in range(nq)]
    a0 = layout.nx
    old = xa[a0:]
    accum = (con["drive"] + con["N"] + con["F"] + con["slide"] + con["slip"])
    xa_next = ca.vertcat(*q_new, *v_new, *con["z"], xa[sl["wprev"]],
                         *[old[k] + accum[k] for k in range(nacc)])
    return ca.Function("robot_substep", [xa, par], [xa_next], ["xa", "par"], ["xa_next"])


def output_function(layout: Layout) -> ca.Function:
    """f(x0, x1, acc, u, walls, p, h) -> (y, centres): component outputs of a block."""
    nq, nc = layout.nq, layout.nc
    pl = param_layout(layout)
    nacc = 3 + 8 * nc
    x0 = ca.SX.sym("x0", layout.nx)
    x1 = ca.SX.sym("x1", layout.nx)
    acc = ca.SX.sym("acc", nacc)
    u = ca.SX.sym("u", layout.nu)
    walls = ca.SX.sym("walls", layout.nw)
    p = ca.SX.sym("p", pl.size)
    hblk = ca.SX.sym("h")
    s = _Syms(layout, u, walls, p)
    sl = layout.state_slices()
    kin = _kinematics(layout, s, x1[sl["q"]], x1[sl["v"]])
    _, spring_tau, hinge_out = _joint_torques(layout, s, kin)
    n = layout.substeps
    drive = [acc[i] / n for i in range(3)]
    Nm = [acc[3 + k] / n for k in range(2 * nc)]
    Fm = [acc[3 + 2 * nc + k] / n for k in range(2 * nc)]
    Sm = [acc[3 + 4 * nc + k] / n for k in range(2 * nc)]
    Vs = [ca.if_else(hblk > 0, acc[3 + 6 * nc + k] / ca.fmax(hblk, 1e-300), 0) for k in range(2 * nc)]
    wprev = x0[sl["wprev"]]
    i_roll = s.P["roll_inertia"]
    c_roll, e_rr, w_eps = s.scalar("c_roll"), s.scalar("e_rr"), s.scalar("w_eps")
    roll = []
    for i in range(3):
        n_mod = sum(Nm[2 * c + w] for c in range(nc) if layout.contact_module[c] == i
                    for w in (0, 1))
        inertial = ca.if_else(hblk > 0, i_roll[i] * (s.w[i] - wprev[i]) / ca.fmax(hblk, 1e-300), 0)
        roll.append(inertial + c_roll * s.w[i] + e_rr * n_mod * ca.tanh(s.w[i] / w_eps))
    y = []
    for i in range(3):
        y += [drive[i] / 2, drive[i] / 2]      # each drive carries half the traction
        for k, j in enumerate(layout.hinge_joints):
            if layout.joint_module[j] == i:
                y += list(hinge_out[k])
        y.append(roll[i])
    fr = s.frame
    p0x, p0y, v0x, v0y = x1[0], x1[1], x1[nq], x1[nq + 1]
    y += [p0x, p0y, v0x, v0y,
          fr[4] + (p0x - fr[0]) * fr[2] + (p0y - fr[1]) * fr[3], v0x * fr[2] + v0y * fr[3]]
    R = s.scalar("radius")
    centres = []
    for c in range(nc):
        C, _ = _contact_centre(layout, s, kin, c)
        centres += [C[0], C[1]]
        for slot in (0, 1):
            g, _, _ = clearance(C, s.wall(c, slot))
            k = 2 * c + slot
            y += [Nm[k], Fm[k], Sm[k], g - R, Vs[k]]
    for qj, tj in spring_tau:
        y += [qj, tj]
    assert len(y) == layout.ny
    return ca.Function("robot_outputs", [x0, x1, acc, u, walls, p, hblk],
                       [ca.vertcat(*y), ca.vertcat(*centres)],
                       ["x0", "x1", "acc", "u", "walls", "p", "h"], ["y", "centres"])


def _state_symbols(layout: Layout) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX, _Syms]:
    """Symbols (x, u, walls, p) of a state-only function, with their named views."""
    x = ca.SX.sym("x", layout.nx)
    u = ca.SX.sym("u", layout.nu)
    walls = ca.SX.sym("walls", layout.nw)
    p = ca.SX.sym("p", param_layout(layout).size)
    return x, u, walls, p, _Syms(layout, u, walls, p)


def hinge_start_function(layout: Layout) -> ca.Function:
    """(x, u, walls, p) -> [q_h; dq_h] of every hinge, as the SEAs saw them."""
    x, u, walls, p, s = _state_symbols(layout)
    sl = layout.state_slices()
    _, _, hinge = _joint_torques(layout, s, _kinematics(layout, s, x[sl["q"]], x[sl["v"]]))
    out = [qh for qh, _ in hinge] + [dqh for _, dqh in hinge]
    return ca.Function("robot_hinge_start", [x, u, walls, p], [ca.vertcat(*out)])


def block_function(layout: Layout, name: str = "robot_block") -> ca.Function:
    """F(x, u, walls, p, h) -> (x_next, y, centres): one block of `substeps` substeps.

    The substeps run through Function.mapaccum (a loop in the generated C code), the
    substep length is h / substeps; h = 0 evaluates the outputs at x without moving.
    """
    pl = param_layout(layout)
    nacc = 3 + 8 * layout.nc
    sub = substep_function(layout)
    out = output_function(layout)
    loop = sub.mapaccum("robot_loop", layout.substeps)
    X = ca.MX.sym("x", layout.nx)
    U = ca.MX.sym("u", layout.nu)
    Wv = ca.MX.sym("walls", layout.nw)
    Pv = ca.MX.sym("p", pl.size)
    H = ca.MX.sym("h")
    par = ca.vertcat(U, Wv, Pv, H / layout.substeps, hinge_start_function(layout)(X, U, Wv, Pv))
    xa = loop(ca.vertcat(X, ca.MX.zeros(nacc)), par)[:, -1]
    x1 = xa[:layout.nx]
    acc = xa[layout.nx:]
    y, centres = out(X, x1, acc, U, Wv, Pv, H)
    sl = layout.state_slices()
    idx = layout.input_index()
    w_in = ca.vertcat(*[U[int(k)] for k in idx["w"]])
    x_next = ca.vertcat(x1[:sl["wprev"].start], w_in)
    return ca.Function(name, [X, U, Wv, Pv, H], [x_next, y, centres],
                       ["x", "u", "walls", "p", "h"], ["x_next", "y", "centres"])


def energy_function(layout: Layout) -> ca.Function:
    """E(x, u, walls, p) -> [kinetic, gravity, springs, contact, bristle, hinge] (J).

    Potentials of the conservative forces of the model: gravity (-m g . com), joint
    springs 1/2 k (q - q0)^2, normal contact 1/2 k_n delta^2 (delta > 0), bristles
    1/2 k_b z^2, hinge hold and misalignment springs 1/2 (k_hold + k_mis sin^2 phi) q^2.
    """
    nb = layout.nb
    x, u, walls, p, s = _state_symbols(layout)
    sl = layout.state_slices()
    q, v, z = x[sl["q"]], x[sl["v"]], x[sl["z"]]
    kin = _kinematics(layout, s, q, v)
    M = ca.vertcat(*[ca.horzcat(*row) for row in _mass_matrix(layout, s, kin)])
    kinetic = 0.5 * ca.mtimes([v.T, M, v])
    g, mass, length = s.P["gravity"], s.P["mass"], s.P["length"]
    grav = 0
    for b in range(nb):
        cx = kin["P"][b][0] + length[b] / 2 * kin["c"][b]
        cy = kin["P"][b][1] + length[b] / 2 * kin["s"][b]
        grav -= mass[b] * (g[0] * cx + g[1] * cy)
    spring = 0
    for n, j in enumerate(layout.spring_joints):
        qj = kin["th"][j + 1] - kin["th"][j]
        spring += 0.5 * s.P["k_spring"][n] * (qj - s.P["q0"][n]) ** 2
    hinge = 0
    for k in range(layout.nh):
        qp, _, _, sp, _ = _hinge_plane(s, layout, k, kin)
        hinge += 0.5 * (s.scalar("k_hold") + s.scalar("k_mis") * sp * sp) * qp * qp
        pen = ca.fmax(0, qp - s.scalar("q_stop")) - ca.fmax(0, -qp - s.scalar("q_stop"))
        hinge += 0.5 * s.scalar("k_stop") * pen * pen
    contact = 0
    R = s.scalar("radius")
    for c in range(layout.nc):
        C, _ = _contact_centre(layout, s, kin, c)
        for slot in (0, 1):
            g_c, _, _ = clearance(C, s.wall(c, slot))
            contact += 0.5 * s.scalar("k_n") * ca.fmax(R - g_c, 0) ** 2
    bristle = 0.5 * s.scalar("k_b") * ca.sumsqr(z)
    return ca.Function("robot_energy", [x, u, walls, p],
                       [ca.vertcat(kinetic, grav, spring, contact, bristle, hinge)],
                       ["x", "u", "walls", "p"], ["E"])
