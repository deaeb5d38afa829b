"""The paper's published numbers and its printed straight-pipe equations, for comparison.

Nothing here feeds the design; report.py sets these beside our results and the tests
use the printed equations (with the two corrections) as an independent derivation.
"""
from __future__ import annotations

import math

import numpy as np

from .params import RobotParams

# Section V, vertical climbing in a 75 mm pipe.
THETA1_DEG = 115.0
THETA2_DEG = 65.0
TORQUES_NM = (0.2359, 0.3683, 0.2760, 0.1310)
STIFFNESS_NM_PER_DEG = (0.0096, 0.0056, 0.0042, 0.0053)
PIPE_DIAMETER = 0.075
MU_ACRYLIC = 0.7        # Fig. 10 (a), (b)
MU_GLOSSY = 0.55        # Fig. 10 (c), (d): climbed in the experiment


def printed_equations(params: RobotParams, *, fix_mj2: bool, fix_mj3: bool
                      ) -> tuple[np.ndarray, np.ndarray]:
    """The paper's eqs. (f_x) ... (MJ4) as A y = b, y = [F1 F2 F3 N1 N2 N3 tau1..tau4].

    Signs as printed (the paper's torques are positive). fix_mj3 replaces the printed
    "N1 l1 - N1 l2/2" by "N1 l2 - N2 l2/2"; fix_mj2 flips the sign of the cos(theta1)
    terms of (MJ2): the horizontal lever arm of L1 is D - d = -L1 cos(theta1).
    """
    g = params.gravity
    wm, wl = params.module_mass * g, params.link_mass * g
    lm, d, L = params.module_length, params.module_diameter, params.link_length
    c = (params.pipe_diameter - d) / L
    th1, th2 = math.pi - math.acos(c), math.acos(c)
    c1, s1, c2, s2 = math.cos(th1), math.sin(th1), math.cos(th2), math.sin(th2)
    k = -1.0 if fix_mj2 else 1.0
    rows = [
        ([0, 0, 0, 1, -1, 1, 0, 0, 0, 0], 0.0),                                   # f_x
        ([1, 1, 1, 0, 0, 0, 0, 0, 0, 0], 3 * wm + 2 * wl),                        # f_y
        ([d / 2, 0, 0, lm / 2, 0, 0, -1, 0, 0, 0], 0.0),                          # MJ1
        ([k * L * c1, 0, 0, L * s1, 0, 0, 1, -1, 0, 0],
         k * (wm * L * c1 + wl * L / 2 * c1)),                                    # MJ2
        (([0, -d / 2, 0, lm, -lm / 2, 0, 0, 1, -1, 0]) if fix_mj3 else
         ([0, -d / 2, 0, lm - lm / 2, 0, 0, 0, 1, -1, 0]), 0.0),                  # MJ3
        ([-L * c2, -L * c2, 0, L * s2, -L * s2, 0, 0, 0, 1, -1],
         -(2 * wm + wl) * L * c2 - wl * L / 2 * c2),                              # MJ4
        ([0, 0, -d / 2, 0, 0, lm / 2, 0, 0, 0, -1], 0.0),                         # MJ4'
    ]
    return np.array([r for r, _ in rows], float), np.array([b for _, b in rows])


def printed_lp(params: RobotParams, mu: float, *, fix_mj2: bool, fix_mj3: bool
               ) -> np.ndarray:
    """min sum |tau| over the printed equations, |F| <= mu N: returns y (10,)."""
    from scipy.optimize import linprog

    A, b = printed_equations(params, fix_mj2=fix_mj2, fix_mj3=fix_mj3)
    A_eq = np.hstack([A, -A[:, 6:]])        # tau = p - n
    c = np.r_[np.zeros(6), np.ones(8)]
    A_ub = np.zeros((6, 14))
    for i in range(3):
        A_ub[i, i], A_ub[i, 3 + i] = 1, -mu
        A_ub[3 + i, i], A_ub[3 + i, 3 + i] = -1, -mu
    r = linprog(c, A_ub=A_ub, b_ub=np.zeros(6), A_eq=A_eq, b_eq=b,
                bounds=[(None, None)] * 3 + [(0, None)] * 11, method="highs")
    if r.status != 0:
        raise RuntimeError(f"printed-equation LP failed: {r.message}")
    y = r.x[:10].copy()
    y[6:] -= r.x[10:]
    return y
