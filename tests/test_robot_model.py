"""Wall geometry, integrator convergence, roll-then-fold coupling, ports and snapshots."""
from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.design import RobotParams, straight_posture, vertical_design
from cosim.robot import DynamicsParams, RobotComponent
from cosim.robot.bodies import coordinates_from_posture
from cosim.robot.contact import StraightPipe, clearance
from cosim.robot.run import inputs_vector, simulate

PARAMS = RobotParams()
DESIGN = vertical_design(PARAMS, mu=0.5)


@pytest.mark.parametrize("kappa", [0.0, 1 / 0.06, -1 / 0.06, 1 / 0.1375])
def test_clearance_is_the_exact_distance_to_a_line_or_circle(kappa):
    rng = np.random.default_rng(1)
    ang = 0.7
    n = np.array([math.cos(ang), math.sin(ang)])
    t = np.array([-n[1], n[0]])
    p = np.array([0.3, -0.2])
    wall = np.r_[p, n, t, kappa, 0.7]
    for _ in range(50):
        c = p + rng.uniform(-0.03, 0.03) * t + rng.uniform(-0.01, 0.04) * n
        g, nc, tc = clearance(c, wall)
        if kappa == 0:
            exact = (c - p) @ n
        else:
            centre = p + n / kappa
            exact = math.copysign(1, kappa) * (1 / abs(kappa) - np.linalg.norm(c - centre))
        assert g == pytest.approx(exact, abs=1e-14)
        h = 1e-7                                    # the normal is the gradient of g
        grad = [(clearance(c + h * e, wall)[0] - clearance(c - h * e, wall)[0]) / (2 * h)
                for e in np.eye(2)]
        np.testing.assert_allclose(nc, grad, atol=1e-7)
        assert np.hypot(*nc) == pytest.approx(1) and abs(np.dot(nc, tc)) < 1e-14


def test_halving_the_substep_changes_the_result_little():
    runs = []
    for dt in (2e-4, 1e-4):
        dyn = DynamicsParams(substep=dt, hinge_hold_stiffness=50.0, hinge_hold_damping=0.02)
        comp = RobotComponent(DESIGN, PARAMS, dyn, kinds="foldable")
        comp.setup(0)
        simulate(comp, 0.3)
        runs.append(simulate(comp, 0.3, inputs=inputs_vector(comp, v_track=0.5)))
    a, b = runs
    N_a, N_b = a.columns(".own.N")[1][-1], b.columns(".own.N")[1][-1]
    assert np.abs(N_a - N_b).max() < 0.01 * N_a.max()
    assert abs(a["ref.y"][-1] - b["ref.y"][-1]) < 2e-4
    for j in (1, 2, 3, 4):
        assert a[f"J{j}.tau"][-1] == pytest.approx(b[f"J{j}.tau"][-1], rel=2e-3)


def test_roll_selects_the_folding_plane():
    """A hinge torque folds an aligned module; rolled by 90 deg the module stays straight."""
    folds = {}
    for phi in (0.0, math.pi / 2, math.pi):
        comp = RobotComponent(DESIGN, PARAMS, kinds="foldable")
        comp.setup(0)
        u = inputs_vector(comp, {"M2.H1.tau_hinge": 0.2, "M2.roll.phi": phi})
        # 5 ms: the free fold before the module reaches its stop or the wall, where the
        # direction is set by the hinge torque alone.
        simulate(comp, 0.005, inputs=u)
        th = comp.state[2:comp.layout.nq]
        j = comp.layout.joint_names.index("M2.H1")
        folds[phi] = (th[j + 1] - th[j], comp.output("M2.H1.q"))
    q0, qh0 = folds[0.0]
    assert q0 > 0.02 and qh0 == pytest.approx(q0)                # folds, SEA sees it
    assert abs(folds[math.pi / 2][0]) < 0.05 * q0                # misaligned: stiff
    assert folds[math.pi / 2][1] == pytest.approx(0.0, abs=1e-12)
    assert folds[math.pi][0] < -0.02                             # reversed hinge axis
    assert folds[math.pi][1] > 0.02                              # SEA angle positive again


def test_roll_load_opposes_rotation_and_grows_with_clamping():
    comp = RobotComponent(DESIGN, PARAMS, kinds="rigid")
    comp.setup(0)
    simulate(comp, 0.2)
    base = inputs_vector(comp)
    run = simulate(comp, 0.05, inputs=inputs_vector(comp, {"M2.roll.w": 1.0}))
    assert run["M2.roll.tau_load"][-1] > 0 and run["M1.roll.tau_load"][-1] == 0
    n2 = run["M2.own.N"][-1]
    dyn = comp.dyn
    expect = dyn.roll_damping + dyn.rolling_resistance * n2 * math.tanh(1 / dyn.roll_speed_eps)
    assert run["M2.roll.tau_load"][-1] == pytest.approx(expect, rel=1e-6)
    # spin-up: the module's own roll inertia loads the motor in the step it accelerates
    comp.set_inputs(base)
    comp.step(comp.time_ns, 1_000_000)
    assert comp.output("M2.roll.tau_load") < 0                   # decelerating
    i_roll = PARAMS.module_mass * PARAMS.module_diameter ** 2 / 8
    assert comp.output("M2.roll.tau_load") == pytest.approx(-i_roll * 1.0 / 1e-3, rel=1e-6)


def test_ports_initial_state_and_snapshot():
    comp = RobotComponent(DESIGN, PARAMS, kinds="foldable")
    names = comp.input_names
    assert names[:6] == ["M1.left.v_track", "M1.right.v_track", "M1.H1.tau_hinge",
                         "M1.H2.tau_hinge", "M1.roll.phi", "M1.roll.w"]
    assert len(names) == 18 and len(set(names)) == 18
    assert dict(comp.inputs)["M3.H2.tau_hinge"] == "N.m"
    outs = dict(comp.outputs)
    assert outs["M2.right.tau_load"] == "N.m" and outs["M1.H2.dq"] == "rad/s"
    assert outs["M3.3.opp.clearance"] == "m" and outs["J4.tau"] == "N.m"
    assert comp.layout.nb == 11 and comp.layout.nq == 13 and comp.layout.nc == 9
    post = straight_posture(PARAMS, 3)
    np.testing.assert_allclose(comp.contact_centres(), post.body_com[post.contact_body],
                               atol=1e-15)
    snap = comp.body_poses()
    np.testing.assert_allclose(snap["contacts"], comp.contact_centres(), atol=1e-15)
    np.testing.assert_allclose(np.diff(coordinates_from_posture(comp.layout, PARAMS, post)[2:]),
                               post.joint_angle, atol=1e-12)
    comp.setup(0)
    assert comp.output("J1.tau") == pytest.approx(DESIGN.joint_torques[0], rel=1e-9)
    assert comp.output("M1.1.own.clearance") == pytest.approx(0.0, abs=1e-15)
    assert comp.output("M2.2.opp.clearance") == pytest.approx(
        PARAMS.pipe_diameter - PARAMS.module_diameter, abs=1e-14)
    pipe = StraightPipe(PARAMS.pipe_diameter, 0.7)
    assert pipe.local_walls(np.zeros((2, 2)), np.array([1, -1]))[1, 0] == PARAMS.pipe_diameter


def test_hinge_stops_at_its_limit():
    """A hinge torque that would fold a free module far past 35 deg is held by the
    chassis stopper at the hinge limit (within the stop's compliance)."""
    comp = RobotComponent(DESIGN, PARAMS, kinds="foldable")
    comp.setup(0)
    run = simulate(comp, 0.2, inputs=inputs_vector(comp, {"M2.H1.tau_hinge": 0.2}))
    q = run["M2.H1.q"]
    limit = PARAMS.hinge_limit
    assert np.max(q) > limit                      # it reaches the stop ...
    assert np.max(q) < limit + 0.05               # impact overshoot of a compliant stop (~1 deg)
    # at rest: stop deflection ~ torque / stop stiffness (plus the module's own reactions)
    assert 0 < q[-1] - limit < 2 * 0.2 / comp.dyn.hinge_stop_stiffness
