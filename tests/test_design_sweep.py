"""Bend sweep: the paper's selection rule, symmetry, and the fixed-spring checks."""
import math

import numpy as np
import pytest

from cosim.design import ParameterError, RobotParams, bend_sweep
from cosim.design.lp import fixed_spring_lp, spring_lp
from cosim.design.model import Model, bend_gravity
from cosim.design.springs import torque_from_stiffness
from cosim.design.sweep import _intervals

P = RobotParams()


@pytest.fixture(scope="module")
def sweep():
    return bend_sweep(P, 0.7, 0.06, steps=360)


def test_shapes_and_selection_rule(sweep):
    n = 360
    assert sweep.phi.shape == (n,) and sweep.stiffness.shape == (n, 4)
    assert np.degrees(sweep.phi[[0, 1, -1]]) == pytest.approx([0, 1, 359])
    inside = np.degrees(sweep.phi) <= 150 + 1e-9
    assert sweep.selected_stiffness == pytest.approx(sweep.stiffness[inside].max(axis=0))
    for j in range(4):
        i = int(np.argmin(np.abs(sweep.phi - sweep.worst_phi[j])))
        assert inside[i] and sweep.stiffness[i, j] == pytest.approx(sweep.selected_stiffness[j])
    # k = tau / (q0 - q) with the sweep's own angles
    assert sweep.stiffness == pytest.approx(
        sweep.joint_torques / (sweep.preload - sweep.joint_angles))


def test_sweep_matches_single_lps(sweep):
    m = Model.bend(P, 0.06)
    for i in (0, 77, 181, 300):
        b = m.eq.rhs(bend_gravity(P.gravity, sweep.phi[i]))
        r = spring_lp(m.eq, b, m.contacts, 0.7, method="highs-ipm")[0]
        assert r.objective == pytest.approx(sweep.objective[i], rel=1e-7, abs=1e-10)


def test_mirror_symmetry_of_the_loop(sweep):
    # Mirroring the loop about its vertical axis maps phi -> 180 - phi and reverses the
    # (symmetric) chain, so the minimum total spring moment is the same.
    deg = np.round(np.degrees(sweep.phi)).astype(int)
    mirror = (180 - deg) % 360
    assert sweep.objective == pytest.approx(sweep.objective[np.searchsorted(deg, mirror)],
                                            rel=1e-7, abs=1e-10)


def test_robust_springs_hold_everywhere_in_the_range(sweep):
    assert sweep.robust_torques is not None
    m = Model.bend(P, 0.06)
    inside = np.degrees(sweep.phi) <= 150 + 1e-9
    B = m.eq.rhs(bend_gravity(P.gravity, sweep.phi[inside]))
    # one problem at a time (not the batch path used inside the sweep)
    for b in B[::10]:
        assert fixed_spring_lp(m.eq, b, sweep.robust_torques, m.contacts, 0.7)[0].ok
    # and it costs at least the worst single-position optimum
    assert np.abs(sweep.robust_torques).sum() >= sweep.objective[inside].max() - 1e-9


def test_holds_flags_agree_with_single_checks(sweep):
    m = Model.bend(P, 0.06)
    tau = torque_from_stiffness(sweep.selected_stiffness, sweep.joint_angles, sweep.preload)
    for i in (0, 2, 90, 270):
        b = m.eq.rhs(bend_gravity(P.gravity, sweep.phi[i]))
        assert fixed_spring_lp(m.eq, b, tau, m.contacts, 0.7)[0].ok == bool(sweep.holds[i])
    # at a position the springs were not selected for, the LP's own optimum holds
    b = m.eq.rhs(bend_gravity(P.gravity, sweep.phi[2]))
    own = spring_lp(m.eq, b, m.contacts, 0.7)[0].x[m.eq.tau]
    assert fixed_spring_lp(m.eq, b, own, m.contacts, 0.7)[0].ok


def test_exceed_ranges_are_where_k_passes_the_selection(sweep):
    for j, ranges in enumerate(sweep.exceed_ranges()):
        over = sweep.stiffness[:, j] > sweep.selected_stiffness[j] + 1e-12
        flagged = np.zeros_like(over)
        for a, b in ranges:
            sel = (sweep.phi >= a - 1e-12) & (sweep.phi <= b + 1e-12) if a <= b else \
                (sweep.phi >= a - 1e-12) | (sweep.phi <= b + 1e-12)
            flagged |= sel
        assert np.array_equal(over, flagged)


def test_intervals_wrap_through_zero():
    phi = np.radians(np.arange(0, 360, 10.0))
    mask = np.zeros(36, bool)
    mask[[0, 1, 2, 20, 34, 35]] = True
    got = [(round(math.degrees(a)), round(math.degrees(b))) for a, b in _intervals(phi, mask)]
    assert got == [(340, 20), (200, 200)]


def test_bad_sweep_inputs():
    with pytest.raises(ParameterError, match="steps must be an integer >= 2"):
        bend_sweep(P, 0.7, 0.06, steps=1)
    with pytest.raises(ParameterError, match="select range"):
        bend_sweep(P, 0.7, 0.06, steps=8, select_range=(2.0, 1.0))
    with pytest.raises(ParameterError, match="mu must be > 0"):
        bend_sweep(P, 0.0, 0.06, steps=8)


def test_quadrants_are_the_elbows_of_the_travel_direction():
    """Independently of the table: travelling counter-clockwise, the direction of travel
    at M2's polar angle phi is (-sin phi, cos phi); a quadrant is the elbow from its
    start direction to its end direction."""
    from cosim.design.sweep import QUADRANTS, elbow_of

    def way(phi_deg: float) -> str:
        t = np.array([-math.sin(math.radians(phi_deg)), math.cos(math.radians(phi_deg))])
        return {(0, 1): "vertical up", (0, -1): "vertical down"}.get(tuple(np.round(t).astype(int)), "horizontal")

    for lo, hi, name in QUADRANTS:
        assert name == f"{way(lo)} -> {way(hi)}"
        assert elbow_of(math.radians((lo + hi) / 2)) == name
    # the paper's selection range 0..150 deg leaves out the elbow it says its springs fail
    assert all(elbow_of(math.radians(p)) != "horizontal -> vertical up" for p in range(0, 151))


def test_the_selection_warns_where_its_divisor_vanishes():
    from cosim.design.sweep import ILL_DEFLECTION

    near = bend_sweep(P, 0.7, 0.093, steps=36, check=False)    # q of J1, J4 near their relaxed 0 (0.0905 m)
    assert near.ill_conditioned() == ["J1", "J4"]
    assert all(abs(near.deflection[j]) < ILL_DEFLECTION for j in (0, 3))
    assert "ill-conditioned" in near.warnings()[0]
    assert bend_sweep(P, 0.7, 0.06, steps=36, check=False).ill_conditioned() == []


def test_rc_sensitivity_covers_half_to_three_diameters():
    from cosim.design.sweep import rc_radii, rc_sensitivity

    pts = rc_sensitivity(P, 0.7, steps=36)
    assert [p.inner_wall_radius for p in pts] == pytest.approx(list(rc_radii(P)))
    assert pts[0].inner_wall_radius == pytest.approx(0.5 * P.pipe_diameter)
    assert pts[-1].inner_wall_radius == pytest.approx(3 * P.pipe_diameter)
    assert pts[0].selected_stiffness is None and "hinge limit" in pts[0].note   # 0.0375 m: too tight
    spans = [p.wrap for p in pts if p.wrap is not None]
    assert all(a > b for a, b in zip(spans, spans[1:])) and spans[-1] > math.pi / 2   # never one elbow
    assert any(p.ill_conditioned for p in pts)
