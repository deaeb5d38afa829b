"""At rest in a vertical pipe the dynamic model agrees with the quasi-static model.

Springs: cosim.design.vertical_design(RobotParams(), mu=0.5), i.e. springs with margin,
tested at mu = 0.7 (the mu = 0.7 design sits exactly on its friction limit, so it would
test the limit, not the statics).

What is compared, and why:
* Rigid modules, one contact each (the paper's model): with the spring moments fixed the
  quasi-static equations are 7 equations for 6 contact forces, so the normal forces are
  determined; cosim.design.check_springs(contacts=1) gives them. Compared: N per contact
  and the 4 spring moments (5 %). The friction force per contact is also determined but
  ill-conditioned: F_1 = (tau_1 - N_1 l/2) / (d/2) is a small difference of two large
  moments, so a 0.1 % change of the posture moves it by several percent; only its sum
  (= the weight) is compared.
* Foldable modules with hinges held by stiff torque inputs: the hinge moments are unknown
  reactions, so the normal forces are statically indeterminate (13 equations, 24
  unknowns; no single N, nor a module's sum of N, lies in the row space of the
  equations). Compared: the spring moments (5 %), that the dynamic contact and hinge
  forces satisfy the quasi-static equations A x = b of cosim.design at the design
  posture (residual < 2 % of the weight scale), the friction cone, and sum F = weight.
"""
from __future__ import annotations

import numpy as np
import pytest

from cosim.design import RobotParams, check_springs, vertical_design
from cosim.design.model import Model
from cosim.robot import DynamicsParams, RobotComponent
from cosim.robot.contact import StraightPipe
from cosim.robot.run import hinge_hold, simulate

PARAMS = RobotParams()
MU = 0.7
DESIGN = vertical_design(PARAMS, mu=0.5)
WEIGHT = PARAMS.total_mass * PARAMS.gravity


def _settle(kinds: str, dyn: DynamicsParams, controller=None, duration: float = 0.6):
    comp = RobotComponent(DESIGN, PARAMS, dyn, kinds=kinds,
                          walls=StraightPipe(PARAMS.pipe_diameter, MU))
    comp.setup(0)
    run = simulate(comp, duration, controller=controller)
    return comp, run


def _last(run, names):
    return np.array([run[n][-1] for n in names])


def test_rigid_modules_match_quasi_static_normal_forces_and_torques():
    comp, run = _settle("rigid", DynamicsParams())
    qs = check_springs(PARAMS, MU, DESIGN.stiffness, preload=DESIGN.preload, contacts=1)
    N = _last(run, [f"M{i}.own.N" for i in (1, 2, 3)])
    F = _last(run, [f"M{i}.own.F" for i in (1, 2, 3)])
    tau = _last(run, [f"J{j}.tau" for j in (1, 2, 3, 4)])
    np.testing.assert_allclose(N, qs.normal_forces, rtol=0.05)
    np.testing.assert_allclose(tau, qs.joint_torques, rtol=0.05)
    assert F.sum() == pytest.approx(WEIGHT, rel=1e-3)
    # at rest: no sliding, opposite walls untouched, reference point still
    assert max(run[f"M{i}.own.slide"][-100:].max() for i in (1, 2, 3)) == 0
    assert min(run[f"M{i}.opp.clearance"][-1] for i in (1, 2, 3)) > 0.02
    assert abs(run["ref.y"][-1] - run["ref.y"][-200]) < 1e-5


def test_foldable_modules_with_held_hinges_satisfy_the_quasi_static_equations():
    k, c = 50.0, 0.05              # stiff hinge hold through the tau_hinge inputs
    dyn = DynamicsParams(hinge_coupling_stiffness=k, hinge_coupling_damping=c)
    comp = RobotComponent(DESIGN, PARAMS, dyn, kinds="foldable",
                          walls=StraightPipe(PARAMS.pipe_diameter, MU))
    comp.setup(0)
    run = simulate(comp, 0.6, controller=hinge_hold(comp, k, c))
    model = Model.straight(PARAMS, PARAMS.submodules)
    post, eq = model.posture, model.eq
    names = [post.body_names[b] for b in post.contact_body]
    assert names == list(comp.layout.contact_names)
    N = _last(run, [f"{n}.own.N" for n in names])
    F = _last(run, [f"{n}.own.F" for n in names])
    tau = _last(run, [f"J{j}.tau" for j in (1, 2, 3, 4)])
    # Hinge moments on the distal submodule: the held SEA torque (phi = 0: in plane).
    hinge_names = [f"M{i}.H{s}" for i in (1, 2, 3) for s in (1, 2)]
    q = _last(run, [f"{h}.q" for h in hinge_names])
    dq = _last(run, [f"{h}.dq" for h in hinge_names])
    tau_h = -k * q - c * dq
    qs = check_springs(PARAMS, MU, DESIGN.stiffness, preload=DESIGN.preload)
    np.testing.assert_allclose(tau, qs.joint_torques, rtol=0.05)
    x = np.r_[F, N, tau, tau_h]
    b = eq.rhs(np.array([0.0, -PARAMS.gravity]))
    scale = np.r_[WEIGHT, WEIGHT, WEIGHT * PARAMS.module_length,
                  np.full(len(b) - 3, WEIGHT * PARAMS.module_length)]
    assert np.max(np.abs(eq.A @ x - b) / scale) < 0.02
    assert F.sum() == pytest.approx(WEIGHT, rel=1e-3)
    assert np.all(np.abs(F) <= MU * N + 1e-12)
    assert N.sum() > 0.5 * sum(qs.normal_forces)     # clamped, not hanging on one contact
    slides = run.columns(".slide")[1][-100:]
    assert slides.max() == 0
