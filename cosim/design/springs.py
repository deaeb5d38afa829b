"""Spring law and the preload (relaxed-angle) convention.

Spring law of every passive joint J1..J4, in the joint-angle convention of geometry.py:

    tau_j = k_j (q0_j - q_j)

tau_j is the spring's moment on the distal body (counter-clockwise positive), q_j the
joint angle in the posture, q0_j the relaxed angle ("theta_initial" of the paper's
eq. (spring)); the spring is preloaded by q0_j - q_j when the robot is in the pipe.

The paper does not state q0. Its vertical numbers fix it: k_j = tau_j / 24.6 deg at J1/J4
and tau_j / 65.4 deg at J2/J3, with theta2 = acos((D-d)/L) = 65.38 deg. In the pipe the
link stands 90 - 65.38 = 24.62 deg off the module axes (|q_j| = 24.62 deg at every joint),
so the paper's deflections are those of springs relaxed
    at J1, J4: with the link coaxial with M1 / M3 (q0 = 0, the straight robot), and
    at J2, J3: with the link perpendicular to M2 (q0 = -90 deg, the zig-zag side).
In the paper's absolute angles: J1 deflects theta1 - 90 deg, J2 180 deg - theta1,
J3 theta2 - 0, J4 90 deg - theta2. Both directions agree with the torques the
equilibrium needs in the vertical pipe: J1/J4 straighten the end joints, which presses
M1/M3 onto their wall; J2/J3 open the zig-zag at M2. PAPER_PRELOAD is that convention.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, cast

import numpy as np

from .errors import ParameterError

# Relaxed angles q0 of J1..J4 (rad) implied by the paper's vertical stiffness values.
PAPER_PRELOAD = (0.0, -math.pi / 2, -math.pi / 2, 0.0)

_MIN_DEFLECTION = math.radians(0.01)


def check_preload(preload: object | None) -> tuple[float, float, float, float]:
    """Validate relaxed angles (4 values, rad); None gives PAPER_PRELOAD."""
    if preload is None:
        return PAPER_PRELOAD
    try:
        q0 = tuple(float(v) for v in cast("Iterable[Any]", preload))  # non-iterables: TypeError
    except (TypeError, ValueError):
        raise ParameterError(f"preload must be 4 angles, got {preload!r}") from None
    if len(q0) != 4 or not all(math.isfinite(v) and abs(v) <= math.pi for v in q0):
        raise ParameterError("preload must be 4 relaxed joint angles within +-180 deg (J1..J4), got "
                             + ", ".join(f"{math.degrees(v):g}" for v in q0) + " deg")
    return q0


def check_stiffness(stiffness: object) -> np.ndarray:
    """Validate 4 torsion-spring stiffnesses (N m/rad): finite and >= 0."""
    try:
        k = np.array([float(v) for v in cast("Iterable[Any]", stiffness)], dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"stiffness must be 4 values (J1..J4), got {stiffness!r}") from None
    if k.shape != (4,) or not np.all(np.isfinite(k)) or np.any(k < 0):
        raise ParameterError("stiffness must be 4 finite values >= 0 (a torsion spring has k >= 0; J1..J4), got "
                             + ", ".join(f"{v * math.pi / 180:g}" for v in k) + " N m/deg")
    return k


def stiffness_from_torque(tau: np.ndarray, q: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """k = tau / (q0 - q), N m/rad, for torques of shape (..., 4).

    A negative k means the relaxed angle is on the wrong side of the posture: a spring
    with that preload pushes the joint the other way than the equilibrium needs.
    """
    defl = np.asarray(q0, float) - np.asarray(q, float)
    if np.any(np.abs(defl) < _MIN_DEFLECTION):
        j = int(np.argmin(np.abs(defl)))
        raise ParameterError(
            f"J{j + 1}: the relaxed angle equals the joint angle ({math.degrees(q[j]):.3f} deg),"
            " so no stiffness gives a torque; choose another preload")
    return np.asarray(tau, float) / defl


def torque_from_stiffness(k: np.ndarray, q: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """Spring moments tau = k (q0 - q) of J1..J4, N m."""
    return np.asarray(k, float) * (np.asarray(q0, float) - np.asarray(q, float))
