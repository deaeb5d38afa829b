"""Every body balances at the LP solutions, checked without statics.assemble.

Each body's three balances are written here from the geometry: weight at the centre of
mass, contact forces at the wall points, joint moments and unknown joint forces, which
are fitted by least squares. A vanishing residual means the LP's forces and moments
balance every body; a wrong sign or lever arm in the assembly would leave a residual.
"""
import math

import numpy as np
import pytest

from cosim.design import RobotParams
from cosim.design.lp import spring_lp
from cosim.design.model import Model, bend_gravity, straight_gravity
from cosim.design.statics import joint_forces

P = RobotParams()
TOL = 1e-9


def body_residuals(post, F, N, tau_joint, gravity):
    """(max force residual, max moment residual, joint forces) over all bodies."""
    nb, nj = len(post.body_names), len(post.joint_names)
    g = np.asarray(gravity, float)
    M = np.zeros((3 * nb, 2 * nj))
    ext = np.zeros(3 * nb)
    for b in range(nb):
        c = post.body_com[b]
        ext[3 * b:3 * b + 2] += post.body_mass[b] * g
        for k in np.flatnonzero(post.contact_body == b):
            f = N[k] * post.contact_normal[k] + F[k] * post.contact_tangent[k]
            r = post.contact_point[k] - c
            ext[3 * b:3 * b + 2] += f
            ext[3 * b + 2] += r[0] * f[1] - r[1] * f[0]
    for j in range(nj):
        # serial chain: joint j joins body j (proximal, gets -R, -tau) and j + 1 (distal)
        for b, sign in ((j + 1, 1.0), (j, -1.0)):
            r = post.joint_point[j] - post.body_com[b]
            M[3 * b, 2 * j] += sign
            M[3 * b + 1, 2 * j + 1] += sign
            M[3 * b + 2, 2 * j] += -sign * r[1]
            M[3 * b + 2, 2 * j + 1] += sign * r[0]
            ext[3 * b + 2] += sign * tau_joint[j]
    R, *_ = np.linalg.lstsq(M, -ext, rcond=None)
    res = (M @ R + ext).reshape(nb, 3)
    return np.abs(res[:, :2]).max(), np.abs(res[:, 2]).max(), R.reshape(nj, 2)


def all_joint_moments(model, x):
    post, eq = model.posture, model.eq
    out = np.zeros(len(post.joint_names))
    out[post.spring_index] = x[eq.tau]
    out[post.hinge_index] = x[eq.tau_h]
    return out


def check(model, x, g):
    eq = model.eq
    fres, mres, R = body_residuals(model.posture, x[eq.F], x[eq.N],
                                   all_joint_moments(model, x), g)
    assert fres <= TOL and mres <= TOL, (fres, mres)
    return R


@pytest.mark.parametrize("contacts", [1, 3])
@pytest.mark.parametrize("inclination_deg", [90, 45, 0, -90, 180])
def test_straight_pipe_bodies_balance(contacts, inclination_deg):
    m = Model.straight(P, contacts)
    g = straight_gravity(P.gravity, math.radians(inclination_deg))
    r = spring_lp(m.eq, m.eq.rhs(g), m.contacts, 0.7)[0]
    assert r.ok
    R = check(m, r.x, g)
    # joint forces recovered by the package agree with the fitted ones
    assert joint_forces(m.posture, m.eq, r.x, g) == pytest.approx(R, abs=1e-9)
    # the constraints of the LP hold
    F, N = r.x[m.eq.F], r.x[m.eq.N]
    assert np.all(N >= -1e-12) and np.all(np.abs(F) <= 0.7 * N + 1e-9)


@pytest.mark.parametrize("rc", [0.06, 0.15])
def test_bend_bodies_balance_at_every_tenth_position(rc):
    m = Model.bend(P, rc)
    phi = np.radians(np.arange(0, 360, 10.0))
    G = bend_gravity(P.gravity, phi)
    for r, g in zip(spring_lp(m.eq, m.eq.rhs(G), m.contacts, 0.7), G):
        assert r.ok
        check(m, r.x, g)


def test_residual_check_detects_a_wrong_moment():
    # The check must be able to fail: perturb one spring moment of a valid solution.
    m = Model.straight(P, 1)
    g = straight_gravity(P.gravity, math.pi / 2)
    x = spring_lp(m.eq, m.eq.rhs(g), m.contacts, 0.7)[0].x.copy()
    x[m.eq.tau.start + 1] += 1e-3
    fres, mres, _ = body_residuals(m.posture, x[m.eq.F], x[m.eq.N],
                                   all_joint_moments(m, x), g)
    assert max(fres, mres) > 1e-5


def test_gravity_enters_b_linearly():
    m = Model.bend(P, 0.08)
    g1, g2 = np.array([0.3, -9.0]), np.array([-4.0, 1.5])
    assert m.eq.rhs(g1 + 2 * g2) == pytest.approx(m.eq.rhs(g1) + 2 * m.eq.rhs(g2))
