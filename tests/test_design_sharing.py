"""Equal traction sharing in the spring LP and the fixed-spring friction need.

Identical velocity-controlled drives share a statically indeterminate robot's traction
about equally; the paper's LP lets the optimizer pick the split. These tests check the
added constraint on its own terms and against the unconstrained problem.
"""
import math

import numpy as np
import pytest

from cosim.design import RobotParams, vertical_design
from cosim.design.lp import spring_lp
from cosim.design.model import Model, straight_gravity
from cosim.design.vertical import VERTICAL, check_springs, friction_needed

P = RobotParams()


@pytest.mark.parametrize("contacts", [1, 3])
def test_equal_sharing_lp_is_an_equilibrium_with_equal_module_traction(contacts: int) -> None:
    model = Model.straight(P, contacts)
    b = model.eq.rhs(straight_gravity(P.gravity, VERTICAL))
    r = spring_lp(model.eq, b, model.contacts, 0.5, sharing="equal")[0]
    assert r.ok
    assert np.max(np.abs(model.eq.A @ r.x - b)) < 1e-9
    traction = model.module_sums(r.x[model.eq.F])
    assert np.ptp(traction) < 1e-9
    # The three modules carry the whole weight between them (vertical: along the axis).
    assert traction.sum() == pytest.approx(P.total_mass * P.gravity, rel=1e-9)
    F, N = r.x[model.eq.F], r.x[model.eq.N]
    assert np.all(np.abs(F) <= 0.5 * N + 1e-9)


@pytest.mark.parametrize("contacts", [1, 3])
def test_equal_sharing_costs_more_spring_torque(contacts: int) -> None:
    # A restriction of the same LP: its optimum cannot be lower.
    opt = vertical_design(P, 0.5, contacts=contacts)
    eq = vertical_design(P, 0.5, contacts=contacts, sharing="equal")
    assert eq.objective >= opt.objective - 1e-12
    assert eq.objective > 1.05 * opt.objective      # and here it binds
    assert eq.sharing == "equal" and eq.to_dict()["traction_sharing"] == "equal"


def test_springs_hold_exactly_at_the_mu_and_split_they_were_designed_for() -> None:
    d = vertical_design(P, 0.5, sharing="equal")
    need = friction_needed(P, d.stiffness, d.preload, sharing="equal")
    assert need == pytest.approx(0.5, abs=1e-6)
    # Without the sharing constraint the same springs hold with less friction.
    assert friction_needed(P, d.stiffness, d.preload) < need - 0.05


def test_paper_lp_springs_need_more_friction_when_the_drives_share_equally() -> None:
    d = vertical_design(P, 0.5)                 # the paper's problem: optimal split
    assert friction_needed(P, d.stiffness, d.preload) == pytest.approx(0.5, abs=1e-6)
    need_equal = friction_needed(P, d.stiffness, d.preload, sharing="equal")
    assert 0.6 < need_equal < 0.75              # above glossy paper's 0.55
    with pytest.raises(Exception, match="equal traction sharing.*need mu >= 0.7"):
        check_springs(P, 0.55, d.stiffness, preload=d.preload, sharing="equal")


def test_friction_needed_is_inf_when_no_mu_holds() -> None:
    # Without springs only the links' wedging presses the modules on the wall: that
    # needs mu > 2 here, so a search up to mu = 1 finds nothing.
    assert math.isinf(friction_needed(P, [0.0, 0.0, 0.0, 0.0], mu_hi=1.0))
    assert friction_needed(P, [0.0, 0.0, 0.0, 0.0], mu_hi=5.0) > 2.0


def test_unknown_sharing_is_rejected() -> None:
    with pytest.raises(ValueError, match="traction sharing must be one of optimal, equal"):
        vertical_design(P, 0.5, sharing="fair")
