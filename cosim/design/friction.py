"""Friction limit of given springs (paper Section IV-B, V): mu_lim and the feasible minimum.

Two definitions, both with the spring moments fixed (default: the vertical design):
  paper     maximize the normal forces subject to equilibrium, F <= mu_cap N (the paper
            writes F_ij <= N_ij, mu_cap = 1) and the drive limit; mu_lim = max F_ij/N_ij
            at that solution.
  feasible  the smallest mu for which any equilibrium exists with the fixed springs and
            the drive limit (bisection on the feasibility LP); the quantity the paper's
            text describes ("a minimum mu ... the robot can climb ... without slipping").
The contacts are those of the foldable module (params.submodules per module, hinges
straight and held): with one contact per module the fixed-spring equilibrium has
7 equations for 6 contact forces, so the forces are fixed and both definitions merely
repeat the design point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InfeasibleError, ParameterError
from .lp import fixed_spring_lp, min_feasible_mu
from .model import Model, straight_gravity
from .params import DEFAULT_MU_CAP, RobotParams, check_mu
from .vertical import VERTICAL, VerticalDesign, _check_contacts, _floats, vertical_design


@dataclass(frozen=True)
class FrictionLimit:
    """Friction limit of fixed springs in a straight pipe. SI."""

    params: RobotParams
    design_mu: float                     # mu the springs were designed for
    joint_torques: tuple[float, ...]     # fixed spring moments J1..J4, N m
    contacts: int                        # contacts per module in the limit problem
    mu_cap: float
    ratios: tuple[float, ...]            # |sum F| / sum N per module, paper's solution
    contact_ratios: tuple[float, ...]    # |F|/N per contact (nan where N = 0)
    mu_lim: float                        # paper: max F_ij / N_ij
    normal_forces: tuple[float, ...]     # paper's solution, N
    friction_forces: tuple[float, ...]
    mu_min_feasible: float
    ratios_at_min: tuple[float, ...]     # per module at the feasible minimum
    normal_forces_at_min: tuple[float, ...]
    friction_forces_at_min: tuple[float, ...]

    def to_dict(self) -> dict:
        return {
            "case": "friction limit, straight pipe", "design_mu": self.design_mu,
            "pipe_diameter_m": self.params.pipe_diameter,
            "joint_torques_Nm": _floats(self.joint_torques),
            "contacts_per_module": self.contacts, "mu_cap": self.mu_cap,
            "ratios": _floats(self.ratios), "contact_ratios": _floats(self.contact_ratios),
            "mu_lim": self.mu_lim,
            "normal_forces_N": _floats(self.normal_forces),
            "friction_forces_N": _floats(self.friction_forces),
            "mu_min_feasible": self.mu_min_feasible,
            "ratios_at_mu_min": _floats(self.ratios_at_min),
            "normal_forces_at_mu_min_N": _floats(self.normal_forces_at_min),
            "friction_forces_at_mu_min_N": _floats(self.friction_forces_at_min),
        }


def _ratio(f: np.ndarray, n: np.ndarray, floor: float) -> np.ndarray:
    """|f| / n, nan where n carries (almost) no load."""
    out = np.full(np.shape(f), np.nan)
    loaded = n > floor
    out[loaded] = np.abs(f[loaded]) / n[loaded]
    return out


def friction_limit(params: RobotParams | None = None, mu: float = 0.7, *,
                   design: VerticalDesign | None = None, torques: object | None = None,
                   mu_cap: float = DEFAULT_MU_CAP, contacts: int | None = None,
                   inclination: float = VERTICAL) -> FrictionLimit:
    """Friction limit of the springs of `design` (default: vertical_design(params, mu)).

    `torques` (4 spring moments, N m) overrides the design, e.g. for springs given by
    stiffness and preload (springs.torque_from_stiffness with the straight posture).
    """
    params = RobotParams() if params is None else params
    mu = check_mu(mu)
    mu_cap = check_mu(mu_cap, "mu_cap")
    if torques is not None:
        tau = np.asarray(torques, dtype=float).ravel()
        if tau.shape != (4,) or not np.all(np.isfinite(tau)):
            raise ParameterError(f"torques must be 4 finite values (J1..J4), got {torques!r}")
        design_mu = math.nan
    else:
        if design is None:
            design = vertical_design(params, mu, inclination=inclination)
        tau = np.array(design.joint_torques)
        design_mu = design.mu
    n = params.submodules if contacts is None else _check_contacts(contacts)
    model = Model.straight(params, n)
    eq = model.eq
    b = eq.rhs(straight_gravity(params.gravity, inclination))
    paper = fixed_spring_lp(eq, b, tau, model.contacts, mu_cap, "max_normal")[0]
    if not paper.ok:
        raise InfeasibleError(
            f"paper's friction-limit problem has no solution with F <= {mu_cap:g} x N "
            f"({paper.status}): the springs cannot hold the robot within that cap")
    mu_min, at_min = min_feasible_mu(eq, b, tau, model.contacts, mu_hi=mu_cap)
    floor = 1e-9 * params.total_mass * params.gravity
    F, N = paper.x[eq.F], paper.x[eq.N]
    Fm, Nm = model.module_sums(F), model.module_sums(N)
    contact = _ratio(F, N, floor)
    F2, N2 = at_min.x[eq.F], at_min.x[eq.N]
    return FrictionLimit(
        params=params, design_mu=design_mu, joint_torques=tuple(map(float, tau)),
        contacts=n, mu_cap=mu_cap, ratios=tuple(map(float, _ratio(Fm, Nm, floor))),
        contact_ratios=tuple(map(float, contact)), mu_lim=float(np.nanmax(contact)),
        normal_forces=tuple(map(float, N)), friction_forces=tuple(map(float, F)),
        mu_min_feasible=float(mu_min),
        ratios_at_min=tuple(map(float, _ratio(model.module_sums(F2), model.module_sums(N2),
                                              floor))),
        normal_forces_at_min=tuple(map(float, N2)),
        friction_forces_at_min=tuple(map(float, F2)))
