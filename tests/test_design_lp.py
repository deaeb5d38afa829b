"""Optimality of the spring LP by other solver paths, and its limits."""
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from cosim.design import InfeasibleError, RobotParams, vertical_design
from cosim.design.lp import spring_lp
from cosim.design.model import Model, bend_gravity, straight_gravity

P = RobotParams()


def abs_value_lp(model, b, mu, method):
    """The same problem written differently: s_j >= |tau_j| as rows, hinge columns kept."""
    eq = model.eq
    nc, ns, nh = eq.n_contacts, eq.n_springs, eq.n_hinges
    nx = eq.n_unknowns
    A_eq = np.hstack([eq.A, np.zeros((eq.A.shape[0], ns))])
    rows = []
    for c in range(nc):
        for sgn in (1, -1):
            r = np.zeros(nx + ns)
            r[c], r[nc + c] = sgn, -mu
            rows.append(r)
    for j in range(ns):
        for sgn in (1, -1):
            r = np.zeros(nx + ns)
            r[eq.tau.start + j], r[nx + j] = sgn, -1
            rows.append(r)
    for i in range(3):
        for sgn in (1, -1):
            r = np.zeros(nx + ns)
            r[:nc] = sgn * (model.posture.contact_module == i)
            rows.append(r)
    b_ub = np.r_[np.zeros(2 * nc + 2 * ns), np.full(6, model.params.traction_max)]
    cost = np.r_[np.zeros(nx), np.ones(ns)]
    bounds = [(None, None)] * nc + [(0, None)] * nc + [(None, None)] * (ns + nh) \
        + [(0, None)] * ns
    r = linprog(cost, A_ub=np.array(rows), b_ub=b_ub, A_eq=A_eq, b_eq=b, bounds=bounds,
                method=method)
    assert r.status == 0
    return r.fun


@pytest.mark.parametrize("case", ["straight1", "straight3", "bend"])
def test_second_solver_path_gives_the_same_objective(case):
    if case == "bend":
        m = Model.bend(P, 0.07)
        G = bend_gravity(P.gravity, np.radians([0.0, 37.0, 95.0, 200.0, 300.0]))
    else:
        m = Model.straight(P, int(case[-1]))
        G = np.array([straight_gravity(P.gravity, a) for a in (math.pi / 2, 0.4, -1.0)])
    B = m.eq.rhs(G)
    batch = spring_lp(m.eq, B, m.contacts, 0.7, method="highs-ds")
    for b, res in zip(B, batch):
        single = spring_lp(m.eq, b, m.contacts, 0.7, method="highs-ipm")[0]
        other = abs_value_lp(m, b, 0.7, "highs-ipm")
        assert res.objective == pytest.approx(single.objective, rel=1e-7, abs=1e-10)
        assert res.objective == pytest.approx(other, rel=1e-7, abs=1e-10)
        assert res.objective == pytest.approx(np.abs(res.x[m.eq.tau]).sum(), rel=1e-9)


def test_no_feasible_point_beats_the_optimum():
    # Vertices of the same feasible set reached with random objectives: none has a
    # smaller sum |tau| than the LP optimum.
    m = Model.straight(P, 1)
    b = m.eq.rhs(straight_gravity(P.gravity, math.pi / 2))
    best = spring_lp(m.eq, b, m.contacts, 0.7)[0].objective
    eq = m.eq
    nc, nx = eq.n_contacts, eq.n_unknowns
    rows, rhs = [], []
    for c in range(nc):
        for sgn in (1, -1):
            r = np.zeros(nx)
            r[c], r[nc + c] = sgn, -0.7
            rows.append(r)
            rhs.append(0.0)
    box = [(-20, 20)] * nc + [(0, 20)] * nc + [(-5, 5)] * eq.n_springs
    rng = np.random.default_rng(1)
    seen = 0
    for _ in range(200):
        r = linprog(rng.normal(size=nx), A_ub=np.array(rows), b_ub=rhs, A_eq=eq.A, b_eq=b,
                    bounds=box, method="highs")
        if r.status == 0:
            seen += 1
            assert np.abs(r.x[eq.tau]).sum() >= best - 1e-9
    assert seen > 100


def test_optimum_falls_strictly_as_mu_grows():
    obj = [vertical_design(P, mu).objective for mu in (0.3, 0.5, 0.7, 0.9, 1.2)]
    assert np.all(np.diff(obj) < -1e-6)


def test_drive_limit_below_the_weight_is_infeasible():
    # 3 modules x 2 drives x 0.003 N m / 0.025 m = 0.72 N of traction < 4.8 N weight
    weak = RobotParams(drive_torque_max=0.003)
    with pytest.raises(InfeasibleError, match=r"no quasi-static equilibrium.*drive limit"):
        vertical_design(weak, 0.7)
    # horizontal pipe needs no traction, so the same robot can be designed there
    assert vertical_design(weak, 0.7, inclination=0.0).objective >= 0


def test_traction_limit_is_per_module_as_documented():
    p = RobotParams()
    assert p.traction_max == pytest.approx(2 * p.drive_torque_max / (p.module_diameter / 2))
    d = vertical_design(p, 0.7)
    assert max(abs(t) for t in d.module_traction) <= p.traction_max
    # drive torque = module traction x sprocket radius / 2 motors
    assert d.drive_torque == pytest.approx(tuple(
        t * p.module_diameter / 2 / 2 for t in d.module_traction))
