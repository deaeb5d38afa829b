"""Spring design along the paper's 360 deg circular pipe (Section V, Fig. 9a).

The robot lies in the bend plane, M1/M3 on the inner wall, M2 on the outer wall, and
sits at position phi = polar angle of M2's centre about the bend centre, counted
counter-clockwise from the horizontal; it travels counter-clockwise (M1 leading) and
gravity points down. phi = 0: M2 on the right of the loop, climbing; 90 deg: at the top,
M2 hanging from the outer wall; 180 deg: descending; 270 deg: at the bottom. Every phi
has the same posture (rotated), so the sweep shares one A and only b changes with phi.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from .cache import disk_cached
from .errors import InfeasibleError, ParameterError
from .lp import fixed_spring_lp, robust_spring_lp, spring_lp
from .model import Model, bend_gravity
from .params import DEFAULT_INNER_WALL_RADIUS, DEFAULT_SELECT_PHI, DEFAULT_STEPS, RobotParams, check_mu
from .springs import check_preload, stiffness_from_torque, torque_from_stiffness

# The quadrants of the circular pipe as 90 deg elbows (the robot travels counter-
# clockwise, M1 leading, on the inner wall of a left turn): at phi = 0 it climbs, at 90
# deg it runs horizontally at the top, at 180 it descends, at 270 it runs at the bottom.
# The paper selects its springs over phi = 0..150 deg and finds that they fail the
# horizontal-to-vertically-upward elbow: the quadrant 270..360 deg, outside that range.
QUADRANTS = ((0.0, 90.0, "vertical up -> horizontal"), (90.0, 180.0, "horizontal -> vertical down"),
             (180.0, 270.0, "vertical down -> horizontal"), (270.0, 360.0, "horizontal -> vertical up"))
# k = tau / (q0 - q): below this deflection a 0.1 deg error in the posture changes k by
# more than 5 %, and the selected stiffness says more about q0 than about the robot.
ILL_DEFLECTION = math.radians(2.0)


def elbow_of(phi: float) -> str:
    """The 90 deg elbow a position phi (rad) of the circular pipe stands for (QUADRANTS)."""
    deg = math.degrees(phi) % 360.0
    return next(name for lo, hi, name in QUADRANTS if lo <= deg < hi)


@dataclass(frozen=True, eq=False)
class BendSweep:
    """Minimum-torque springs at every phi of the circular pipe. SI, radians.

    stiffness[i, j] = joint_torques[i, j] / (preload[j] - joint_angles[j]); negative
    where the spring with that relaxed angle would push the wrong way. selected_stiffness
    is the paper's rule: the largest k_j(phi) for phi in select_range; worst_phi is where
    it occurs. holds[i]: the selected springs admit an equilibrium at phi[i] and mu.
    robust_torques: the smallest fixed spring moments (sum |tau|) that admit an
    equilibrium at every phi in select_range at once (lp.robust_spring_lp).
    """

    params: RobotParams
    mu: float
    inner_wall_radius: float
    phi: np.ndarray                      # (n,)
    joint_angles: np.ndarray             # (4,) q, the same at every phi
    hinge_angles: np.ndarray             # (6,) fold-hinge angles
    preload: np.ndarray                  # (4,) relaxed angles q0
    joint_torques: np.ndarray            # (n, 4) N m
    hinge_torques: np.ndarray            # (n, 6) N m
    normal_forces: np.ndarray            # (n, nc) N
    friction_forces: np.ndarray          # (n, nc) N
    objective: np.ndarray                # (n,) sum |tau_j|, N m
    stiffness: np.ndarray                # (n, 4) N m/rad
    select_range: tuple[float, float]
    selected_stiffness: np.ndarray       # (4,) N m/rad
    worst_phi: np.ndarray                # (4,) rad
    holds: np.ndarray | None             # (n,) bool, None if not checked
    robust_torques: np.ndarray | None    # (4,) one spring set valid over select_range
    robust_stiffness: np.ndarray | None  # (4,) N m/rad for robust_torques

    def exceed_ranges(self) -> list[list[tuple[float, float]]]:
        """Per joint, the phi intervals (rad) where k_j(phi) exceeds the selected value."""
        out = []
        for j in range(4):
            sel = self.selected_stiffness[j]
            over = self.stiffness[:, j] > sel + 1e-9 * abs(sel)
            out.append(_intervals(self.phi, over))
        return out

    def steepest(self) -> list[tuple[float, float]]:
        """Per joint, (phi, dtau/dphi in N m/rad) of the steepest change of tau_j.

        Measured on the torque, not on k, so that a small deflection q0 - q (which
        scales k up) does not pass for a sudden change.
        """
        dphi = 2 * math.pi / len(self.phi)
        out = []
        for j in range(4):
            t = self.joint_torques[:, j]
            slope = (np.r_[t[1:], t[0]] - t) / dphi        # the circle closes
            i = int(np.argmax(np.abs(slope)))
            out.append((float(self.phi[i] + dphi / 2), float(slope[i])))
        return out

    @property
    def deflection(self) -> np.ndarray:
        """(4,) q0 - q of J1..J4 in the bend posture, rad (the divisor of k = tau / (q0 - q))."""
        return self.preload - self.joint_angles

    def ill_conditioned(self) -> list[str]:
        """Joints whose deflection is below ILL_DEFLECTION: their selected k is unreliable."""
        return [f"J{j + 1}" for j in range(4) if abs(self.deflection[j]) < ILL_DEFLECTION]

    def warnings(self) -> list[str]:
        return [f"{j}: deflection q0 - q = {math.degrees(self.deflection[int(j[1]) - 1]):.2f} deg at Rc = "
                f"{self.inner_wall_radius:g} m, below {math.degrees(ILL_DEFLECTION):g} deg: k = tau / (q0 - q) is "
                f"ill-conditioned there (selected k = {self.selected_stiffness[int(j[1]) - 1] * math.pi / 180:.4g} "
                "N m/deg); the relaxed angle, not the robot, sets it" for j in self.ill_conditioned()]

    def failing_ranges(self) -> list[tuple[float, float]]:
        """phi intervals (rad) where the selected springs cannot hold the robot."""
        return [] if self.holds is None else _intervals(self.phi, ~self.holds)

    def to_dict(self) -> dict:
        per_deg = math.pi / 180

        def deg(a: np.ndarray) -> np.ndarray:
            return np.round(np.degrees(a), 9)      # 359.0, not 358.99999999999994

        def ranges(r: list[tuple[float, float]]) -> list[list[float]]:
            return [[round(math.degrees(a), 9), round(math.degrees(b), 9)] for a, b in r]

        return {
            "case": "bend", "mu": self.mu, "inner_wall_radius_m": self.inner_wall_radius,
            "pipe_diameter_m": self.params.pipe_diameter,
            "phi_deg": deg(self.phi).tolist(),
            "joint_angles_deg": deg(self.joint_angles).tolist(),
            "hinge_angles_deg": deg(self.hinge_angles).tolist(),
            "preload_deg": deg(self.preload).tolist(),
            "joint_torques_Nm": self.joint_torques.tolist(),
            "stiffness_Nm_per_deg": (self.stiffness * per_deg).tolist(),
            "objective": self.objective.tolist(),
            "select_phi_deg": [math.degrees(v) for v in self.select_range],
            "selected_stiffness_Nm_per_deg": (self.selected_stiffness * per_deg).tolist(),
            "worst_phi_deg": deg(self.worst_phi).tolist(),
            "exceeds_selection_phi_deg": [ranges(r) for r in self.exceed_ranges()],
            "selected_springs_hold": None if self.holds is None else self.holds.tolist(),
            "selected_springs_fail_phi_deg": ranges(self.failing_ranges()),
            "robust_joint_torques_Nm": None if self.robust_torques is None
            else self.robust_torques.tolist(),
            "robust_stiffness_Nm_per_deg": None if self.robust_stiffness is None
            else (self.robust_stiffness * per_deg).tolist(),
            "deflection_deg": deg(self.deflection).tolist(),
            "ill_conditioned_joints": self.ill_conditioned(), "warnings": self.warnings(),
            "quadrants": [{"phi_deg": [lo, hi], "elbow": name} for lo, hi, name in QUADRANTS],
            "worst_phi_elbow": [elbow_of(p) for p in self.worst_phi],
        }


def _intervals(phi: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of True in mask as (first phi, last phi), wrapping at 360 deg."""
    mask = np.asarray(mask, bool)
    if not mask.any():
        return []
    if mask.all():
        return [(float(phi[0]), float(phi[-1]))]
    idx = np.flatnonzero(mask)
    runs, start = [], idx[0]
    for a, b in zip(idx[:-1], idx[1:]):
        if b != a + 1:
            runs.append((start, a))
            start = b
    runs.append((start, idx[-1]))
    full_circle = math.isclose(phi[-1] + (phi[1] - phi[0]) - phi[0], 2 * math.pi)
    if full_circle and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == len(phi) - 1:
        runs = [(runs[-1][0], runs[0][1])] + runs[1:-1]   # run across 360 -> 0
    return [(float(phi[a]), float(phi[b])) for a, b in runs]


def bend_sweep(params: RobotParams | None = None, mu: float = 0.7,
               inner_wall_radius: float = DEFAULT_INNER_WALL_RADIUS, *, steps: int = DEFAULT_STEPS,
               select_range: tuple[float, float] = DEFAULT_SELECT_PHI,
               preload: object | None = None, check: bool = True,
               method: str = "highs") -> BendSweep:
    """Spring LP at `steps` positions phi = 2 pi i / steps of the circular pipe.

    inner_wall_radius is the inner-wall radius Rc (m); select_range (rad) the phi interval of
    the paper's selection rule; check=True also tests the selected springs at every phi.
    """
    params = RobotParams() if params is None else params
    mu = check_mu(mu)
    q0 = check_preload(preload)
    if not (isinstance(steps, (int, np.integer)) and steps >= 2):
        raise ParameterError(f"steps must be an integer >= 2, got {steps!r}")
    lo, hi = (float(v) for v in select_range)
    if not (0 <= lo <= hi <= 2 * math.pi):
        raise ParameterError(
            f"select range must satisfy 0 <= lo <= hi <= 360 deg, got "
            f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg")
    return _bend_sweep(params, mu, float(inner_wall_radius), int(steps), (lo, hi), q0, bool(check), str(method))


@disk_cached      # a few hundred LPs per sweep, the same ones on every `make cosim`
def _bend_sweep(params: RobotParams, mu: float, inner_wall_radius: float, steps: int,
                select_range: tuple[float, float], preload: tuple[float, ...], check: bool,
                method: str) -> BendSweep:
    """bend_sweep of checked arguments, each of which repr()s exactly (the cache's key)."""
    q0 = np.array(preload)
    lo, hi = select_range
    model = Model.bend(params, inner_wall_radius)
    eq = model.eq
    phi = 2 * math.pi * np.arange(steps) / steps
    B = eq.rhs(bend_gravity(params.gravity, phi))
    results = spring_lp(eq, B, model.contacts, mu, method=method)
    bad = [i for i, r in enumerate(results) if not r.ok]
    if bad:
        raise InfeasibleError(
            f"no equilibrium in the bend at phi = {math.degrees(phi[bad[0]]):g} deg "
            f"({results[bad[0]].status}) with mu = {mu:g} and the drive limit "
            f"{params.traction_max:g} N per module")
    X = np.array([r.x for r in results])
    tau = X[:, eq.tau]
    q = model.posture.spring_angles
    k = stiffness_from_torque(tau, q, q0)
    tol = 1e-9
    inside = (phi >= lo - tol) & (phi <= hi + tol)
    if not inside.any():
        raise ParameterError(
            f"no sweep position falls in the select range [{math.degrees(lo):g}, "
            f"{math.degrees(hi):g}] deg; use more steps or a wider range")
    k_in = np.where(inside[:, None], k, -np.inf)
    worst = np.argmax(k_in, axis=0)
    selected = k[worst, np.arange(4)]
    holds = robust = robust_k = None
    if check:
        tau_sel = torque_from_stiffness(selected, q, q0)
        holds = np.array([r.ok for r in fixed_spring_lp(eq, B, tau_sel, model.contacts, mu)])
        res, _ = robust_spring_lp(eq, B[inside], model.contacts, mu, method=method)
        if res.ok:
            robust = cast(np.ndarray, res.x)[eq.tau]
            robust_k = stiffness_from_torque(robust, q, q0)
    return BendSweep(
        params=params, mu=mu, inner_wall_radius=float(inner_wall_radius), phi=phi,
        joint_angles=np.array(q), hinge_angles=np.array(model.posture.hinge_angles),
        preload=q0, joint_torques=tau, hinge_torques=X[:, eq.tau_h],
        normal_forces=X[:, eq.N], friction_forces=X[:, eq.F],
        objective=np.abs(tau).sum(axis=1), stiffness=k, select_range=(lo, hi),
        selected_stiffness=selected, worst_phi=phi[worst], holds=holds,
        robust_torques=robust, robust_stiffness=robust_k)


@dataclass(frozen=True)
class RcPoint:
    """The paper's selection at one inner-wall radius Rc (None where no posture exists)."""

    inner_wall_radius: float
    wrap: float | None                        # angle of the circle the robot spans, rad
    selected_stiffness: np.ndarray | None     # (4,) N m/rad
    deflection: np.ndarray | None             # (4,) q0 - q, rad
    ill_conditioned: tuple[str, ...] = ()
    note: str = ""

    def to_dict(self) -> dict:
        per_deg = math.pi / 180
        return {"inner_wall_radius_m": self.inner_wall_radius,
                "wrap_deg": None if self.wrap is None else math.degrees(self.wrap),
                "selected_stiffness_Nm_per_deg": None if self.selected_stiffness is None
                else (self.selected_stiffness * per_deg).tolist(),
                "deflection_deg": None if self.deflection is None else np.degrees(self.deflection).tolist(),
                "ill_conditioned_joints": list(self.ill_conditioned), "note": self.note}


def rc_radii(params: RobotParams, count: int = 11) -> np.ndarray:
    """Inner-wall radii from 0.5 D to 3 D: the range over which to show what Rc does."""
    return np.linspace(0.5, 3.0, count) * params.pipe_diameter


def rc_sensitivity(params: RobotParams | None = None, mu: float = 0.7, radii: object | None = None, *,
                   steps: int = DEFAULT_STEPS, select_range: tuple[float, float] = DEFAULT_SELECT_PHI,
                   preload: object | None = None) -> list[RcPoint]:
    """The paper's selected springs over the inner-wall radius, which the paper does not
    state: one bend sweep per radius (rc_radii by default)."""
    from .errors import PostureError
    from .geometry import bend_geometry

    params = RobotParams() if params is None else params
    out = []
    for rc in (rc_radii(params) if radii is None else np.asarray(radii, float)):
        try:
            wrap = bend_geometry(params, float(rc))["span"]
            sw = bend_sweep(params, mu, float(rc), steps=steps, select_range=select_range, preload=preload,
                            check=False)
        except (PostureError, InfeasibleError) as exc:
            out.append(RcPoint(float(rc), None, None, None, note=str(exc)))
            continue
        out.append(RcPoint(float(rc), wrap, sw.selected_stiffness, sw.deflection, tuple(sw.ill_conditioned()),
                           "; ".join(sw.warnings())))
    return out
