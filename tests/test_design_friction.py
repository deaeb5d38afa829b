"""Friction limit: the paper's mu_lim, the feasible minimum, and slipping below it."""

import numpy as np
import pytest

from cosim.design import (
    PAPER_PRELOAD,
    InfeasibleError,
    ParameterError,
    RobotParams,
    check_springs,
    friction_limit,
    paper,
    vertical_design,
)
from cosim.design.friction import paper_springs_limit
from cosim.design.geometry import straight_posture

P = RobotParams()


@pytest.fixture(scope="module")
def design():
    return vertical_design(P, 0.7)


@pytest.fixture(scope="module")
def limit(design):
    return friction_limit(P, 0.7, design=design)


def test_minimum_torque_springs_have_no_friction_margin(limit, design):
    # the paper's quantity in its own model, and with the foldable module's contacts
    assert limit.mu_lim == pytest.approx(design.mu, rel=1e-6)
    assert limit.paper_model.contacts == 1 and limit.submodules.contacts == 3
    assert limit.submodules.mu == pytest.approx(design.mu, rel=1e-6)


@pytest.mark.parametrize("mu", [0.45, 1.0])
@pytest.mark.parametrize("D", [0.075, 0.1])
def test_feasible_minimum_follows_the_design_mu_in_the_same_model(mu, D):
    p = RobotParams(pipe_diameter=D)
    d = vertical_design(p, mu, contacts=3)
    assert friction_limit(p, mu, design=d).submodules.mu == pytest.approx(mu, rel=1e-6)


def test_more_contacts_than_designed_for_can_leave_a_margin():
    # designed with one contact, checked with the foldable module's three (D = 0.1 m)
    p = RobotParams(pipe_diameter=0.1)
    fl = friction_limit(p, 0.7)
    assert fl.submodules.mu < 0.7 - 1e-3 and fl.mu_lim == pytest.approx(0.7, rel=1e-6)


def test_the_literal_fric_opti_reading_sits_on_its_cap(limit):
    assert limit.max_normal_mu == pytest.approx(limit.mu_cap, rel=1e-6)
    assert all(r <= limit.mu_cap + 1e-9 for r in limit.max_normal_ratios)
    # it maximizes the normal forces: more than the equilibrium at the friction limit
    assert sum(limit.max_normal_forces) > sum(limit.submodules.normal_forces) - 1e-9


def test_single_contact_forces_are_fixed_by_the_springs(limit, design):
    at = limit.paper_model
    assert at.normal_forces == pytest.approx(design.normal_forces, abs=1e-7)
    assert at.ratios == pytest.approx([0.7, 0.7, 0.7], abs=1e-7)
    # the module tractions carry the weight, each far below its drives' limit
    weight = P.total_mass * P.gravity
    assert sum(at.traction) == pytest.approx(weight, rel=1e-6)
    assert at.drive_use == pytest.approx([abs(f) / P.traction_max for f in at.traction])


def test_the_drive_limit_is_a_constraint_of_mu_lim(design):
    # drives that cannot carry a module's share of the weight: no mu holds the robot
    weak = RobotParams(drive_torque_max=0.015)          # 1.2 N per module < weight / 3
    assert weak.traction_max < P.total_mass * P.gravity / 3
    fl = friction_limit(weak, torques=design.joint_torques)
    assert fl.mu_lim is None and fl.submodules.mu is None


def test_the_paper_printed_moments_are_no_equilibrium_of_its_model_but_hold_with_three_contacts():
    fl = paper_springs_limit(P)
    assert fl.mu_lim is None and fl.paper_model.residual > 1e-3      # far above the rounding
    assert 0.3 < fl.submodules.mu < 0.7
    # bisection brackets the limit: a little above holds, a little below does not
    k = check_springs_from_torques(-np.array(paper.TORQUES_NM))
    check_springs(P, fl.submodules.mu * 1.001, k)
    with pytest.raises(InfeasibleError):
        check_springs(P, fl.submodules.mu * 0.99, k)


def check_springs_from_torques(tau):
    q = straight_posture(P).spring_angles
    return np.asarray(tau) / (np.asarray(PAPER_PRELOAD) - q)


def test_below_the_friction_limit_the_robot_slips(design):
    k = np.array(design.stiffness)
    ok = check_springs(P, 0.7 * 1.0001, k)
    assert ok.mu_min_feasible == pytest.approx(0.7, rel=1e-5)
    with pytest.raises(InfeasibleError, match=r"the robot slips.*mu = 0\.5.*need mu >= 0\.700"):
        check_springs(P, 0.5, k)


def test_bad_friction_inputs():
    with pytest.raises(ParameterError, match=r"mu must be > 0"):
        vertical_design(P, 0.0)
    with pytest.raises(ParameterError, match=r"mu must be > 0"):
        friction_limit(P, -0.2)
    with pytest.raises(ParameterError, match=r"mu_cap must be > 0"):
        friction_limit(P, 0.7, mu_cap=0)
    with pytest.raises(ParameterError, match="stiffness must be 4"):
        check_springs(P, 0.7, [0.1, 0.2])
