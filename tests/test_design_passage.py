"""The posture-solving quasi-static model (cosim.design.path, chain, passage): its walls
against the pipe network's, its equilibrium checked by an independent force and moment
balance, analytic cases in straight pipe, and the passage's verdicts."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from cosim.design import RobotParams
from cosim.design.chain import (
    CONTACT_SMOOTHING,
    CONTACT_STIFFNESS,
    HINGE_LOOP_STIFFNESS,
    HINGE_TORQUE_LIMIT,
    Chain,
    ChainStatics,
    HingeLoop,
)
from cosim.design.folds import hinge_places, wall_following_folds
from cosim.design.passage import LIFTED_M, elbow_free_passage, elbow_path, free_passage
from cosim.design.path import PipePath
from cosim.pipe import Elbow, Network, Straight

P = RobotParams()
# The scenarios' springs: the vertical design with equal sharing at mu 0.5 (N m/rad, rad).
K = np.array([0.010736520549279103, 0.006730137003892677, 0.005887940767184927, 0.008092250522682977]) * 180 / math.pi
Q0 = np.radians([0.0, -90.0, -90.0, 0.0])


def test_path_locates_points_as_the_pipe_network_does():
    """Station, offset from the centre line and tangent of points in a straight-elbow-straight
    pipe: the symbolic path (what the statics differentiate) against cosim.pipe's queries."""
    D, rm = 0.075, 0.0975
    for heading, turn in ((math.pi / 2, math.pi / 2), (0.0, math.pi / 2), (math.pi / 2, -math.pi / 2)):
        path = PipePath.elbow(D, 0.7, rm, turn, heading=heading)
        net = Network([Straight(0.7, D, 0.7), Elbow(turn, rm, D, 0.7), Straight(1.0, D, 0.7)], direction=heading)
        rng = np.random.default_rng(1)
        s = rng.uniform(0.05, net.total_length - 0.05, 400)
        pts = net.point(s) + rng.uniform(-D / 2, D / 2, (400, 1)) * net.normal(s)
        sym = ca.SX.sym("p", 2)
        st, y, t = path.locate((sym[0], sym[1]))
        f = ca.Function("f", [sym], [ca.vertcat(st, y, *t)])
        got = np.array([np.asarray(f(p)).ravel() for p in pts])
        q = net.query(pts)
        assert np.max(np.abs(got[:, 0] - q.s)) < 1e-9
        assert np.max(np.abs(got[:, 1] - q.offset)) < 1e-9
        assert np.max(np.abs(got[:, 2:] - q.tangent)) < 1e-9


def _solved(path: PipePath, s: float, mu: float, k: np.ndarray = K, folds: np.ndarray | None = None):
    ch = Chain(P)
    st = ChainStatics(ch, path)
    par = st.parameters(s, mu, (k, Q0), np.zeros(6) if folds is None else folds, HingeLoop(), P.traction_max)
    sol = st.solve(np.r_[ch.straight_coordinates(path, s), 0.0], par)
    assert sol.ok, sol.message
    return ch, st, sol


def _points(ch: Chain, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint points (nb, 2) and unit axes (nb, 2) of the chain, by plain forward kinematics."""
    th = q[2:]
    axes = np.c_[np.cos(th), np.sin(th)]
    pts = np.vstack([q[:2], q[:2] + np.cumsum(ch.length[:-1, None] * axes[:-1], axis=0)])
    return pts, axes


def test_equilibrium_balances_forces_and_moments_of_the_whole_robot():
    """An independent check of the generalized forces: at a solution in the elbow, the
    contact forces, gravity and nothing else sum to zero force and zero moment on the robot."""
    path = PipePath.elbow(0.075, 0.7, 0.09 + 0.0375, math.pi / 2, heading=math.pi / 2)
    offsets, sides = hinge_places(P)
    # M1's leading end 50 mm into the arc, its first hinge's submodules two thirds on it
    s = 0.75
    folds = wall_following_folds(path.heading, s, offsets, sides, P, path.total_length)
    ch = Chain(P)
    st = ChainStatics(ch, path)
    par = st.parameters(s, 0.9, (K, Q0), folds, HingeLoop(), P.traction_max)
    sol = st.relax(np.r_[ch.straight_coordinates(path, 0.74), 0.5], st.parameters(0.74, 0.9, (K, Q0), np.zeros(6),
                                                                              HingeLoop(), P.traction_max), par)
    assert sol.ok and abs(sol.hinge_angles[0]) > math.radians(5)       # it did fold
    pts, axes = _points(ch, sol.q)
    force, moment = np.zeros(2), 0.0
    R = P.module_diameter / 2
    for b in range(ch.nb):
        com = pts[b] + ch.length[b] / 2 * axes[b]
        fg = ch.mass[b] * P.gravity * np.array([0.0, -1.0])
        force += fg
        moment += com[0] * fg[1] - com[1] * fg[0]
    for c in range(ch.nc):
        b = ch.contact_body[c]
        C = pts[b] + ch.contact_offset[c] * axes[b]
        s_c, y_c, t_c = (np.asarray(v).ravel() for v in np.split(np.asarray(st.where(C)).ravel(), [1, 2]))
        left = np.array([-t_c[1], t_c[0]])
        for w, inward in enumerate((-left, left)):
            f = sol.normal[c, w] * inward + sol.traction[c, w] * t_c
            X = C - R * inward
            force += f
            moment += X[0] * f[1] - X[1] * f[0]
    weight = ch.mass.sum() * P.gravity
    assert np.max(np.abs(force)) < 1e-7 * weight
    assert abs(moment) < 1e-7 * weight * 1.0


def test_a_vertical_climb_needs_the_weight_in_traction_and_a_horizontal_crawl_none():
    """Straight pipe: the tracks push use mu N_own forward, which carries the whole weight
    climbing and nothing lying level, beside the braking of the opposite walls (which the
    robot does not touch: the smoothed law leaves them k eps^2 / 4g, 1e-5 N)."""
    for heading, needed in ((math.pi / 2, 1.0), (0.0, 0.0)):
        path = PipePath.elbow(0.075, 1.0, 0.2, math.pi / 2, heading=heading)
        ch, _, sol = _solved(path, 0.8, 0.7)
        own = np.where(ch.own_left, sol.normal[:, 0], sol.normal[:, 1])
        opposite = np.where(ch.own_left, sol.normal[:, 1], sol.normal[:, 0])
        assert np.all(opposite < 1e-4)
        traction = sol.use * 0.7 * own.sum()
        assert traction == pytest.approx(needed * ch.mass.sum() * P.gravity + 0.7 * opposite.sum(), abs=1e-9)


def test_the_clamping_folds_a_module_and_lifts_its_middle_submodule():
    """What the rigid statics cannot show and the co-simulation measures: the position loops
    (10 N m/rad) yield to the clamping by a few degrees, a module's middle submodule lifts off
    its wall and carries nothing."""
    path = PipePath.elbow(0.075, 1.0, 0.2, math.pi / 2, heading=math.pi / 2)
    ch, st, sol = _solved(path, 0.8, 0.7)
    assert 1.0 < np.max(np.degrees(np.abs(sol.hinge_angles))) < 6.0
    lifted = np.min(sol.gap, axis=1) > LIFTED_M
    assert lifted[4]                                      # M2's middle submodule
    assert np.all(sol.normal[lifted] < 1e-3)
    # the smoothed contact law is within k eps / 2 of the exact one
    assert sol.contact_residual <= CONTACT_STIFFNESS * CONTACT_SMOOTHING / 2 * 1.001


def test_hinge_loops_and_contacts_are_the_co_simulations():
    from cosim.assembly import fmu_default
    from cosim.robot.params import DynamicsParams

    assert (HINGE_LOOP_STIFFNESS, HINGE_TORQUE_LIMIT) == (fmu_default("HingeSEA", "K_p_pos"),
                                                           fmu_default("HingeSEA", "tau_max"))
    assert DynamicsParams().contact_stiffness == CONTACT_STIFFNESS


@pytest.mark.parametrize("mu, passes", [(0.9, True), (0.3, False)])
def test_a_gentle_elbow_with_stiff_middle_springs_passes_with_friction_and_not_without(mu, passes):
    k = K * np.array([1.0, 1.5, 1.5, 1.0])
    fp = elbow_free_passage(P, mu, 0.09, (tuple(k), tuple(Q0)), direction="v2h-up")
    assert fp.passes() is passes
    assert np.all(fp.residual[fp.ok] < 1e-7)
    if not passes:            # it stalls where the friction it needs is more than the wall's
        assert fp.use[fp.stall_index()] > 1


def test_a_sharp_elbow_stalls_where_the_co_simulation_does():
    """v2h, Rc 0.06 m, the scenario springs, mu 0.7: the creeping co-simulation stalls with M1's
    leading end at 1.05 m (tests/test_elbow_map.py), the passage within 2 cm of it."""
    path = PipePath.elbow(0.075, 0.7, 0.06 + 0.0375, math.pi / 2, heading=math.pi / 2)
    fp = free_passage(P, path, (K, Q0), 0.7, 0.6, 1.4)
    i = fp.stall_index()
    assert i is not None and fp.s[i] == pytest.approx(1.05, abs=0.02)
    assert not np.any(~fp.ok)
    assert fp.s[-1] == fp.s[i]          # the creeping robot gets no further: nor does the passage


def test_the_mirrored_elbow_is_the_other_wall():
    """side = outer: M1, M3 on the outer wall of a left turn, which is the mirror image of the
    inner one of a right turn: the path turns right, heading mirrored about the vertical."""
    a, b = elbow_path(P, 0.06, "h2v-up", "inner"), elbow_path(P, 0.06, "h2v-up", "outer")
    assert a.pieces[1].curvature > 0 > b.pieces[1].curvature
    assert b.pieces[0].heading == pytest.approx(math.pi)
