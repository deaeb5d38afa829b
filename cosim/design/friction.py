"""Friction limit of given springs (paper Section IV-B, V).

The paper defines mu_lim in words: "a minimum mu of the surface, on which this robot can
climb with the spring stiffness values obtained from (spring_opti), without slipping",
with the drive saturation torques as a constraint. That is computed here: with the
spring moments fixed, the smallest mu for which an equilibrium exists with |F| <= mu N
at every contact and every module's traction within its drives' limit (bisection on
the feasibility LP, lp.min_feasible_mu).

It is computed in two contact models:
  one contact per module   the paper's design model (an omniball in the middle of each
                           module). With the springs fixed its 7 balances leave the 6
                           contact forces determined: springs from the same LP hold down
                           to their design mu exactly, and other springs (the paper's
                           printed values) are usually no equilibrium of it at all.
  submodule contacts       the foldable module's contacts (params.submodules per module,
                           hinges straight and held): a free centre of pressure on every
                           module, well posed for any springs.

The paper's formula, eq. (fric_opti), reads it differently: maximize the normal forces
subject to equilibrium and F <= N, then mu_lim = max F/N at that solution. With one
contact that repeats the design point; with several it puts contacts on the cap F = N and
reports the cap. It is kept as `max_normal_reading`, not as mu_lim.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from . import paper
from .errors import InfeasibleError, ParameterError
from .lp import MU_HI, fixed_spring_lp, min_feasible_mu
from .model import Model, straight_gravity
from .params import DEFAULT_MU_CAP, RobotParams, check_mu
from .vertical import VERTICAL, VerticalDesign, _check_contacts, _floats, vertical_design

PAPER_CONTACTS = 1     # the paper's design model: one contact per module


@dataclass(frozen=True)
class LimitPoint:
    """The smallest mu at which fixed springs hold in one contact model, and the module
    forces there (None where no equilibrium exists up to MU_HI)."""

    contacts: int                            # per module
    mu: float | None
    ratios: tuple[float, ...] = ()           # per module |sum F| / sum N at mu
    normal_forces: tuple[float, ...] = ()    # per module, N
    traction: tuple[float, ...] = ()         # per module, N (+ = travel)
    drive_use: tuple[float, ...] = ()        # |traction| / the drives' limit, per module
    residual: float | None = None            # no equilibrium: least-squares residual of the balances

    def to_dict(self) -> dict:
        return {"contacts_per_module": self.contacts, "mu_lim": self.mu, "ratios": _floats(self.ratios),
                "normal_forces_N": _floats(self.normal_forces), "traction_N": _floats(self.traction),
                "drive_use": _floats(self.drive_use),
                **({"equilibrium_residual": self.residual} if self.residual is not None else {})}


@dataclass(frozen=True)
class FrictionLimit:
    """Friction limit of fixed springs in a straight pipe. SI.

    mu_lim is the paper's quantity in its design model (one contact per module);
    `submodules` the same with the foldable module's contacts; `max_normal_*` the
    literal reading of the paper's eq. (fric_opti) (module docstring)."""

    params: RobotParams
    design_mu: float                     # mu the springs were designed for (nan: given springs)
    joint_torques: tuple[float, ...]     # fixed spring moments J1..J4, N m
    paper_model: LimitPoint              # one contact per module
    submodules: LimitPoint               # params.submodules contacts per module
    mu_cap: float                        # the cap of the max-normal reading
    max_normal_mu: float                 # max F_ij / N_ij at its solution (submodule contacts; nan: none)
    max_normal_ratios: tuple[float, ...]  # per module there
    max_normal_forces: tuple[float, ...]  # per contact, N

    @property
    def mu_lim(self) -> float | None:
        return self.paper_model.mu

    def to_dict(self) -> dict:
        return {
            "case": "friction limit, straight pipe", "design_mu": self.design_mu,
            "pipe_diameter_m": self.params.pipe_diameter, "joint_torques_Nm": _floats(self.joint_torques),
            "traction_max_N": self.params.traction_max,
            "mu_lim": self.mu_lim,
            "mu_lim_definition": "smallest mu at which these springs hold the robot without slipping, every "
                                 "module within its drives' limit, in the paper's design model (one contact "
                                 "per module)",
            "paper_model": self.paper_model.to_dict(), "submodule_contacts": self.submodules.to_dict(),
            "max_normal_reading": {
                "mu": self.max_normal_mu, "mu_cap": self.mu_cap, "ratios": _floats(self.max_normal_ratios),
                "normal_forces_N": _floats(self.max_normal_forces),
                "note": "eq. (fric_opti) read literally: maximize the normal forces with F <= mu_cap N and take "
                        "max F/N; with several contacts per module it reports the cap"},
        }


def _ratio(f: np.ndarray, n: np.ndarray, floor: float) -> np.ndarray:
    """|f| / n, nan where n carries (almost) no load."""
    out = np.full(np.shape(f), np.nan)
    loaded = n > floor
    out[loaded] = np.abs(f[loaded]) / n[loaded]
    return out


def _problem(params: RobotParams, contacts: int, inclination: float) -> tuple[Model, np.ndarray]:
    model = Model.straight(params, contacts)
    return model, model.eq.rhs(straight_gravity(params.gravity, inclination))


def limit_point(params: RobotParams, tau: np.ndarray, contacts: int, inclination: float = VERTICAL
                ) -> LimitPoint:
    """The smallest mu at which springs with moments tau hold, with `contacts` per module."""
    model, b = _problem(params, contacts, inclination)
    eq = model.eq
    try:
        mu, res = min_feasible_mu(eq, b, tau, model.contacts, mu_hi=MU_HI)
    except InfeasibleError:
        A = eq.A[:, :eq.tau.start]
        y, *_ = np.linalg.lstsq(A, b - eq.A[:, eq.tau] @ tau, rcond=None)
        return LimitPoint(contacts, None, residual=float(np.abs(A @ y - (b - eq.A[:, eq.tau] @ tau)).max()))
    x = cast(np.ndarray, res.x)           # min_feasible_mu returns a feasible LP
    F, N = model.module_sums(x[eq.F]), model.module_sums(x[eq.N])
    floor = 1e-9 * params.total_mass * params.gravity
    return LimitPoint(contacts, float(mu), tuple(map(float, _ratio(F, N, floor))), tuple(map(float, N)),
                      tuple(map(float, F)), tuple(float(abs(f)) / params.traction_max for f in F))


def friction_limit(params: RobotParams | None = None, mu: float = 0.7, *,
                   design: VerticalDesign | None = None, torques: object | None = None,
                   mu_cap: float = DEFAULT_MU_CAP, inclination: float = VERTICAL) -> FrictionLimit:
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
    n = _check_contacts(params.submodules)
    model, b = _problem(params, n, inclination)
    literal = fixed_spring_lp(model.eq, b, tau, model.contacts, mu_cap, "max_normal")[0]
    eq = model.eq
    floor = 1e-9 * params.total_mass * params.gravity
    if literal.ok:     # else the springs do not hold even with F <= mu_cap N
        x = cast(np.ndarray, literal.x)
        F, N = x[eq.F], x[eq.N]
        reading = (float(np.nanmax(_ratio(F, N, floor))),
                   tuple(map(float, _ratio(model.module_sums(F), model.module_sums(N), floor))), tuple(map(float, N)))
    else:
        reading = (math.nan, (), ())
    return FrictionLimit(
        params=params, design_mu=design_mu, joint_torques=tuple(map(float, tau)),
        paper_model=limit_point(params, tau, PAPER_CONTACTS, inclination),
        submodules=limit_point(params, tau, n, inclination), mu_cap=mu_cap,
        max_normal_mu=reading[0], max_normal_ratios=reading[1], max_normal_forces=reading[2])


def paper_springs_limit(params: RobotParams | None = None, mu_cap: float = DEFAULT_MU_CAP) -> FrictionLimit:
    """The friction limit of the spring moments the paper prints (Section V, rounded to
    0.1 mN m; its positive moments are our negative ones)."""
    return friction_limit(params, torques=-np.array(paper.TORQUES_NM), mu_cap=mu_cap)
