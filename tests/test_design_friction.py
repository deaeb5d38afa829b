"""Friction limit: the paper's mu_lim, the feasible minimum, and slipping below it."""

import numpy as np
import pytest

from cosim.design import (InfeasibleError, PAPER_PRELOAD, ParameterError, RobotParams,
                          check_springs, friction_limit, vertical_design)
from cosim.design import paper
from cosim.design.geometry import straight_posture

P = RobotParams()


@pytest.fixture(scope="module")
def design():
    return vertical_design(P, 0.7)


@pytest.fixture(scope="module")
def limit(design):
    return friction_limit(P, 0.7, design=design)


def test_minimum_torque_springs_have_no_friction_margin(limit, design):
    assert limit.mu_min_feasible == pytest.approx(design.mu, rel=1e-6)


@pytest.mark.parametrize("mu", [0.45, 1.0])
@pytest.mark.parametrize("D", [0.075, 0.1])
def test_feasible_minimum_follows_the_design_mu_in_the_same_model(mu, D):
    p = RobotParams(pipe_diameter=D)
    d = vertical_design(p, mu, contacts=3)
    assert friction_limit(p, mu, design=d, contacts=3).mu_min_feasible == pytest.approx(
        mu, rel=1e-6)


def test_more_contacts_than_designed_for_can_leave_a_margin():
    # designed with one contact, checked with the foldable module's three (D = 0.1 m)
    p = RobotParams(pipe_diameter=0.1)
    assert friction_limit(p, 0.7).mu_min_feasible < 0.7 - 1e-3


def test_paper_mu_lim_sits_on_the_cap_with_three_contacts(limit):
    assert limit.contacts == 3
    assert limit.mu_lim == pytest.approx(limit.mu_cap, rel=1e-6)
    assert all(r <= limit.mu_cap + 1e-9 for r in limit.ratios)
    # the paper's solution is an equilibrium with more normal force than the design's
    assert sum(limit.normal_forces) > sum(limit.normal_forces_at_min) - 1e-9


def test_single_contact_forces_are_fixed_by_the_springs(design):
    fl = friction_limit(P, 0.7, design=design, contacts=1)
    assert fl.normal_forces == pytest.approx(design.normal_forces, abs=1e-7)
    assert fl.ratios == pytest.approx([0.7, 0.7, 0.7], abs=1e-7)
    assert fl.mu_lim == pytest.approx(fl.mu_min_feasible, rel=1e-6)


def test_stiffer_springs_give_a_margin():
    fl = friction_limit(P, torques=-np.array(paper.TORQUES_NM))
    assert 0.3 < fl.mu_min_feasible < 0.7
    # bisection brackets the limit: a little above holds, a little below does not
    k = check_springs_from_torques(-np.array(paper.TORQUES_NM))
    check_springs(P, fl.mu_min_feasible * 1.001, k)
    with pytest.raises(InfeasibleError):
        check_springs(P, fl.mu_min_feasible * 0.99, k)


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
