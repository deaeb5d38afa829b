"""Energy, slip and driven climbing of the dynamic robot model in a straight pipe."""
from __future__ import annotations

import numpy as np
import pytest

from cosim.design import RobotParams, check_springs, vertical_design
from cosim.robot import DynamicsParams, RobotComponent
from cosim.robot.contact import StraightPipe
from cosim.robot.run import inputs_vector, simulate

PARAMS = RobotParams()
DESIGN = vertical_design(PARAMS, mu=0.5)      # springs whose friction limit is mu = 0.5
MU_LIMIT = check_springs(PARAMS, 0.7, DESIGN.stiffness, preload=DESIGN.preload,
                         contacts=1).mu_min_feasible


def _robot(mu: float, kinds: str = "rigid", dyn: DynamicsParams | None = None,
           **kw) -> RobotComponent:
    comp = RobotComponent(DESIGN, PARAMS, dyn or DynamicsParams(), kinds=kinds,
                          walls=StraightPipe(PARAMS.pipe_diameter, mu), **kw)
    comp.setup(0)
    return comp


def test_energy_is_conserved_without_friction_damping_and_drives():
    """Frictionless walls, no damping: the robot falls 0.44 m in 0.3 s, clamped by its springs.

    Bound: |E(t) - E(0)| < 0.1 % of the kinetic energy gained (2.1 J), i.e. < 2.1 mJ.
    Symplectic Euler's energy error is O(dt) times the speed in free fall (about
    m g v dt / 2 = 1.4 mJ here) and halves with the substep (checked below); it does not
    accumulate in the stiff contact and spring oscillations.
    """
    dyn = DynamicsParams(contact_damping=0.0, joint_damping=0.0, hinge_damping=0.0,
                         misalign_damping=0.0, bristle_damping=0.0,
                         hinge_hold_stiffness=20.0)
    comp = _robot(0.0, "foldable", dyn)
    e0 = comp.energy()
    totals = [e0["total"]]
    for _ in range(6):
        simulate(comp, 0.05)
        totals.append(comp.energy()["total"])
    e1 = comp.energy()
    assert e1["kinetic"] > 2.0                                  # it really fell
    assert comp.output("ref.v") < -2.5
    err = max(abs(t - totals[0]) for t in totals)
    assert err < 1e-3 * e1["kinetic"]
    assert e1["contact"] > 0 and e1["springs"] > 0.3            # still clamped
    # first order in dt: half the substep, about half the error
    fine = _robot(0.0, "foldable", dyn.with_(substep=1e-4))
    simulate(fine, 0.3)
    err_fine = abs(fine.energy()["total"] - totals[0])
    assert 0.35 < err_fine / abs(totals[-1] - totals[0]) < 0.65


@pytest.mark.parametrize("kinds", ["rigid", "foldable"])
def test_slides_below_the_friction_limit_and_holds_above(kinds):
    assert MU_LIMIT == pytest.approx(0.5, abs=1e-3)
    dyn = DynamicsParams(hinge_hold_stiffness=50.0, hinge_hold_damping=0.02)
    # above the limit: holds, no sliding, no creep after settling
    hold = _robot(0.7, kinds, dyn)
    simulate(hold, 0.4)
    run = simulate(hold, 0.5)
    assert run.columns(".slide")[1].max() == 0
    assert abs(run["ref.y"][-1] - run["ref.y"][0]) < 1e-4
    # clearly below: slides down, and the sliding flags say so
    slip = _robot(0.3, kinds, dyn)
    run = simulate(slip, 0.4)
    assert run["ref.v"][-1] < -0.3
    assert run["ref.y"][-1] < -0.02
    own_slide = run.columns(".own.slide")[1][-100:]
    assert np.all(own_slide.max(axis=0)[own_slide.max(axis=0) > 0] == 1.0)
    n_loaded = (run.columns(".own.N")[1][-1] > 0).sum()
    assert (own_slide[-1] == 1.0).sum() == n_loaded            # every loaded contact slides
    F, N = run.columns(".own.F")[1][-1], run.columns(".own.N")[1][-1]
    np.testing.assert_allclose(np.abs(F), 0.3 * N, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kinds", ["rigid", "foldable"])
def test_driven_climb_at_half_a_metre_per_second(kinds):
    dyn = DynamicsParams(hinge_hold_stiffness=50.0, hinge_hold_damping=0.02)
    comp = _robot(0.7, kinds, dyn)
    simulate(comp, 0.3)                                         # settle in the pipe
    y0 = comp.output("ref.y")
    run = simulate(comp, 1.0, inputs=inputs_vector(comp, v_track=0.5))
    v = run["ref.v"][-300:]
    assert v.mean() == pytest.approx(0.5, rel=0.02)
    # The 0.5 m/s step of the tracks first spins them on the wall (the robot needs
    # ~0.1 s to accelerate), and the flags report it; then it climbs without slip.
    assert run.columns(".own.slide")[1][:50].max() > 0
    assert run.columns(".slide")[1][-500:].max() == 0
    assert run["ref.y"][-1] - run["ref.y"][-501] == pytest.approx(0.25, rel=0.01)
    assert run["ref.y"][-1] - y0 > 0.4
    # the drives carry the weight: sum of drive loads = weight * r (steady, no slip)
    _, loads = run.columns(".tau_load")
    drive = loads[-300:, [k for k, n in enumerate(run.columns(".tau_load")[0])
                          if ".left." in n or ".right." in n]]
    weight = PARAMS.total_mass * PARAMS.gravity
    assert drive.sum(axis=1).mean() == pytest.approx(weight * PARAMS.sprocket_radius, rel=0.02)
    assert np.all(drive[-1] > 0)                                # opposing positive rotation
