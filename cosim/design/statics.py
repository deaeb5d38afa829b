"""Quasi-static equilibrium of the robot as A x = b (derivation: docs/quasistatic.md).

Unknowns x = [F (nc), N (nc), tau (4 springs J1..J4), tau_h (fold hinges)]:
    F_c   traction of contact c along its tangent (travel direction positive),
    N_c   normal force of contact c along its inward normal (>= 0 in the LP),
    tau_j moment of joint j on its distal body, counter-clockwise positive; the proximal
          body receives -tau_j.
The joint forces are eliminated rather than carried as unknowns: the equations are
    rows 0, 1  force balance of the whole robot (x, y),
    row 2      moment balance of the whole robot about the bend centre / frame origin,
    row 3 + k  moment balance about joint k of the sub-chain proximal to it (bodies
               0..k); joint k's force passes through the point and drops out.
These are equivalent to the 3 balances of every body (the joint forces follow from the
bodies' force balances one after the other, see joint_forces). Gravity enters only b,
linearly: b = Gx g_x + Gy g_y, so one A serves every direction of gravity.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Posture


def cross(r: np.ndarray, f: np.ndarray) -> np.ndarray:
    """z-component of r x f for arrays of 2-vectors (last axis)."""
    return r[..., 0] * f[..., 1] - r[..., 1] * f[..., 0]


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A x = Gx g_x + Gy g_y for one posture; column blocks given by the slices."""

    A: np.ndarray
    Gx: np.ndarray
    Gy: np.ndarray
    row_names: tuple[str, ...]
    n_contacts: int
    n_springs: int
    n_hinges: int

    @property
    def F(self) -> slice:
        return slice(0, self.n_contacts)

    @property
    def N(self) -> slice:
        return slice(self.n_contacts, 2 * self.n_contacts)

    @property
    def tau(self) -> slice:
        s = 2 * self.n_contacts
        return slice(s, s + self.n_springs)

    @property
    def tau_h(self) -> slice:
        s = 2 * self.n_contacts + self.n_springs
        return slice(s, s + self.n_hinges)

    @property
    def n_unknowns(self) -> int:
        return self.A.shape[1]

    def rhs(self, gravity: np.ndarray) -> np.ndarray:
        """b for gravity vectors of shape (2,) -> (m,), or (k, 2) -> (k, m)."""
        g = np.asarray(gravity, dtype=float)
        return g[..., 0, None] * self.Gx + g[..., 1, None] * self.Gy


def assemble(posture: Posture) -> Equilibrium:
    """Equilibrium equations of `posture` (see module docstring)."""
    nb = len(posture.body_names)
    nj = len(posture.joint_names)
    nc = len(posture.contact_body)
    spring = posture.spring_index
    hinge = posture.hinge_index
    col_of_joint = np.empty(nj, dtype=int)
    col_of_joint[spring] = 2 * nc + np.arange(len(spring))
    col_of_joint[hinge] = 2 * nc + len(spring) + np.arange(len(hinge))
    m = 3 + nj
    A = np.zeros((m, 2 * nc + nj))
    p, n, t = posture.contact_point, posture.contact_normal, posture.contact_tangent
    A[0, :nc], A[0, nc:2 * nc] = t[:, 0], n[:, 0]
    A[1, :nc], A[1, nc:2 * nc] = t[:, 1], n[:, 1]
    origin = posture.centre
    A[2, :nc], A[2, nc:2 * nc] = cross(p - origin, t), cross(p - origin, n)
    # Sub-chain k = bodies 0..k: contact c belongs to it when its body index <= k.
    inside = posture.contact_body[None, :] <= np.arange(nj)[:, None]        # (nj, nc)
    r = p[None, :, :] - posture.joint_point[:, None, :]                      # (nj, nc, 2)
    A[3:, :nc] = np.where(inside, cross(r, t[None]), 0.0)
    A[3:, nc:2 * nc] = np.where(inside, cross(r, n[None]), 0.0)
    A[3 + np.arange(nj), col_of_joint] = -1.0    # the spring acts -tau_k on body k
    # Gravity m_b g at the centre of mass; moved to the right-hand side.
    mass, com = posture.body_mass, posture.body_com
    Gx, Gy = np.zeros(m), np.zeros(m)
    Gx[0] = Gy[1] = -mass.sum()
    # (com - o) x g = rx g_y - ry g_x
    rc = com - origin
    Gx[2], Gy[2] = (mass * rc[:, 1]).sum(), -(mass * rc[:, 0]).sum()
    below = np.arange(nb)[None, :] <= np.arange(nj)[:, None]                 # (nj, nb)
    rj = com[None, :, :] - posture.joint_point[:, None, :]                   # (nj, nb, 2)
    Gx[3:] = (below * mass * rj[..., 1]).sum(axis=1)
    Gy[3:] = -(below * mass * rj[..., 0]).sum(axis=1)
    A.setflags(write=False)
    names = ("force x", "force y", "moment about origin") + tuple(
        f"moment about {j} of bodies {posture.body_names[0]}..{posture.body_names[k]}"
        for k, j in enumerate(posture.joint_names))
    return Equilibrium(A=A, Gx=Gx, Gy=Gy, row_names=names, n_contacts=nc,
                       n_springs=len(spring), n_hinges=len(hinge))


def joint_forces(posture: Posture, eq: Equilibrium, x: np.ndarray,
                 gravity: np.ndarray) -> np.ndarray:
    """Force of each joint on its distal body, (nj, 2), from the bodies' force balances.

    Body 0's balance gives joint 0's force on it, hence (reaction) on body 1, and so on
    along the chain.
    """
    nc = eq.n_contacts
    F, N = x[eq.F], x[eq.N]
    ext = np.zeros((len(posture.body_names), 2))
    ext += posture.body_mass[:, None] * np.asarray(gravity, float)[None, :]
    contact = F[:, None] * posture.contact_tangent + N[:, None] * posture.contact_normal
    np.add.at(ext, posture.contact_body, contact[:nc])
    # Force from joint k on body k is -R_k; balance of bodies 0..k: sum ext = R_k.
    return np.cumsum(ext, axis=0)[:-1]

