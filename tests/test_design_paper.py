"""Our equilibrium against the paper's printed equations, the preload convention, report."""
import math

import numpy as np
import pytest

from cosim.design import PAPER_PRELOAD, RobotParams, paper, vertical_design
from cosim.design.config import Settings
from cosim.design.report import build_report

P = RobotParams()


@pytest.mark.parametrize("D", [0.065, 0.075, 0.1])
@pytest.mark.parametrize("mu", [0.5, 0.7])
def test_corrected_printed_equations_give_our_design(D, mu):
    p = RobotParams(pipe_diameter=D)
    d = vertical_design(p, mu)
    y = paper.printed_lp(p, mu, fix_mj2=True, fix_mj3=True)
    # the paper's torques are positive where ours (mirrored frame) are negative
    assert y[6:] == pytest.approx(-np.array(d.joint_torques), abs=1e-9)
    assert y[3:6] == pytest.approx(d.normal_forces, abs=1e-9)
    assert y[:3] == pytest.approx(d.friction_forces, abs=1e-9)


def test_printed_equations_as_printed_do_not():
    d = vertical_design(P, 0.7)
    A, b = paper.printed_equations(P, fix_mj2=False, fix_mj3=False)
    y = np.r_[d.friction_forces, d.normal_forces, -np.array(d.joint_torques)]
    res = A @ y - b
    # fx, fy, MJ1, MJ4 and MJ4' hold; MJ2 and MJ3 (the two errors) do not
    assert np.abs(res[[0, 1, 2, 5, 6]]).max() < 1e-12
    assert abs(res[3]) > 1e-3 and abs(res[4]) > 1e-3


@pytest.mark.parametrize("inclination_deg", [90, 30, -60])
def test_explicit_equation_list_of_quasistatic_md(inclination_deg):
    # docs/quasistatic.md, section 3, written out by hand for any gravity direction
    beta = math.radians(inclination_deg)
    d = vertical_design(P, 0.7, inclination=beta)
    gx, gy = -P.gravity * math.cos(beta), -P.gravity * math.sin(beta)
    F1, F2, F3 = d.friction_forces
    N1, N2, N3 = d.normal_forces
    t1, t2, t3, t4 = (-t for t in d.joint_torques)
    mm, ml, lm, dm, L = P.module_mass, P.link_mass, P.module_length, P.module_diameter, \
        P.link_length
    a = P.pipe_diameter - dm
    h = math.sqrt(L ** 2 - a ** 2)
    eqs = [
        N1 - N2 + N3 + (3 * mm + 2 * ml) * gx,
        F1 + F2 + F3 + (3 * mm + 2 * ml) * gy,
        F1 * dm / 2 + N1 * lm / 2 + mm * gx * lm / 2 - t1,
        a * F1 + h * N1 + a * mm * gy + h * mm * gx + a / 2 * ml * gy + h / 2 * ml * gx
        + t1 - t2,
        -F2 * dm / 2 + N1 * lm - N2 * lm / 2 + (1.5 * mm + ml) * lm * gx + t2 - t3,
        -a * (F1 + F2) + h * (N1 - N2) - a * (2 * mm + ml) * gy - a / 2 * ml * gy
        + h * (2 * mm + ml) * gx + h / 2 * ml * gx + t3 - t4,
        N3 * lm / 2 - F3 * dm / 2 + mm * gx * lm / 2 - t4,
    ]
    assert np.abs(eqs).max() < 1e-10


def test_paper_stiffness_implies_the_documented_deflections():
    theta2 = math.degrees(math.acos((0.075 - 0.05) / 0.06))
    defl = np.array(paper.TORQUES_NM) / np.array(paper.STIFFNESS_NM_PER_DEG)
    # two-digit stiffness values: agree to about 1 %
    assert defl == pytest.approx([90 - theta2, theta2, theta2, 90 - theta2], rel=0.012)
    # and our convention reproduces those deflections exactly
    d = vertical_design(P, 0.7)
    ours = np.degrees(np.abs(np.array(PAPER_PRELOAD) - np.array(d.joint_angles)))
    assert ours == pytest.approx([90 - theta2, theta2, theta2, 90 - theta2])
    assert all(k > 0 for k in d.stiffness)      # the preload pushes the needed way


@pytest.mark.slow
def test_report_has_every_paper_number_and_is_deterministic():
    s = Settings(steps=24)
    text = build_report(s)
    assert text == build_report(s)
    for value in ("0.2359", "0.3683", "0.2760", "0.1310", "0.0096", "0.0056", "0.0042",
                  "0.0053", "| 115 |", "| 65 |"):
        assert value in text
    for heading in ("## 1. Vertical", "## 2. Circular pipe", "## 3. Friction limit",
                    "withheld"):
        assert heading in text


@pytest.mark.slow
def test_the_design_mu_nearest_the_printed_torques_is_a_least_squares_minimum():
    """Minimum-torque springs hold down to their design mu: the design mu that reproduces
    the paper's printed torques best is where the two designs compare (report section 1)."""
    from cosim.design import paper
    from cosim.design.report import FIT_STEP, _design_mu_dependence

    fit = _design_mu_dependence(RobotParams(), 0.7)["fit"]
    printed = np.array(paper.TORQUES_NM)

    def misfit(mu: float) -> float:
        return float(np.sum((np.abs(vertical_design(RobotParams(), mu).joint_torques) / printed - 1) ** 2))

    best = fit["mu"]
    assert misfit(best) < misfit(best - FIT_STEP) and misfit(best) < misfit(best + FIT_STEP)
    at_walls = np.abs(vertical_design(RobotParams(), 0.7).joint_torques) / printed - 1
    assert max(abs(d) for d in fit["deviation"]) / 100 < 0.5 * np.max(np.abs(at_walls))   # per cent
