"""Spring design in a straight pipe (the paper's vertical case) and fixed-spring checks."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from .errors import InfeasibleError, ParameterError
from .geometry import straight_link_angles
from .lp import MU_HI, fixed_spring_lp, min_feasible_mu, spring_lp
from .model import Model, inclination_record, straight_gravity
from .params import RobotParams, check_mu
from .springs import check_preload, check_stiffness, stiffness_from_torque, torque_from_stiffness

VERTICAL = math.pi / 2


def _deg(values: npt.ArrayLike) -> list[float]:
    return [math.degrees(v) for v in np.ravel(values)]


def _floats(values: npt.ArrayLike) -> list[float]:
    return [float(v) for v in np.ravel(values)]


def _check_contacts(contacts: int) -> int:
    if not (isinstance(contacts, (int, np.integer)) and contacts >= 1):
        raise ParameterError(f"contacts per module must be an integer >= 1, got {contacts!r}")
    return int(contacts)


@dataclass(frozen=True)
class VerticalDesign:
    """Minimum-torque springs for a straight pipe (paper Section IV-A, V). SI, radians.

    joint_torques are the spring moments on the distal bodies (counter-clockwise in the
    straight-pipe frame of geometry.straight_posture); stiffness and preload follow
    tau = k (q0 - q) with q = joint_angles, q0 = preload (springs.py).
    """

    params: RobotParams
    mu: float
    inclination: float
    contacts: int                                 # contacts per module in the model
    theta1: float                                 # paper eq. vert_theta, rad
    theta2: float
    joint_angles: tuple[float, ...]               # q of J1..J4, rad
    joint_torques: tuple[float, ...]              # tau of J1..J4, N m
    preload: tuple[float, ...]                    # relaxed angles q0, rad
    stiffness: tuple[float, ...]                  # N m/rad
    contact_names: tuple[str, ...]
    normal_forces: tuple[float, ...]              # N per contact
    friction_forces: tuple[float, ...]            # traction per contact, N (+ = travel)
    hinge_torques: tuple[float, ...]              # fold hinges (contacts > 1), N m
    module_traction: tuple[float, ...]            # per module, N
    drive_torque: tuple[float, ...]               # per drive motor of each module, N m
    objective: float                              # sum |tau_j|, N m
    sharing: str = "optimal"                      # traction split, lp.spring_lp

    @property
    def stiffness_per_deg(self) -> tuple[float, ...]:
        return tuple(k * math.pi / 180 for k in self.stiffness)

    def to_dict(self) -> dict:
        """JSON-ready record with user units (deg, N m/deg) named by suffix."""
        return {
            "case": "straight", "mu": self.mu, "traction_sharing": self.sharing,
            "pipe_diameter_m": self.params.pipe_diameter,
            **inclination_record(self.inclination),
            "contacts_per_module": self.contacts,
            "theta1_deg": math.degrees(self.theta1),
            "theta2_deg": math.degrees(self.theta2),
            "joint_angles_deg": _deg(self.joint_angles),
            "joint_torques_Nm": _floats(self.joint_torques),
            "stiffness_Nm_per_deg": _floats(self.stiffness_per_deg),
            "preload_deg": _deg(self.preload),
            "deflection_deg": _deg(np.subtract(self.preload, self.joint_angles)),
            "contacts": list(self.contact_names),
            "normal_forces_N": _floats(self.normal_forces),
            "friction_forces_N": _floats(self.friction_forces),
            "hinge_torques_Nm": _floats(self.hinge_torques),
            "module_traction_N": _floats(self.module_traction),
            "drive_torque_Nm": _floats(self.drive_torque),
            "objective": self.objective,
        }


def _contact_names(model: Model) -> tuple[str, ...]:
    p = model.posture
    return tuple(p.body_names[b] for b in p.contact_body)


def vertical_design(params: RobotParams | None = None, mu: float = 0.7, *,
                    inclination: float = VERTICAL, contacts: int = 1,
                    preload: object | None = None, method: str = "highs",
                    sharing: str = "optimal") -> VerticalDesign:
    """Solve the spring LP in a straight pipe and derive stiffness and preload.

    contacts = 1 is the paper's model (one contact in the middle of each module); more
    split each module into that many submodules with straight, held fold hinges;
    inclination in rad (pi/2: vertical climb, see model.straight_gravity); preload = 4
    relaxed angles (rad), None for the paper's convention (springs.PAPER_PRELOAD);
    sharing: "optimal" (the paper's LP picks the traction split) or "equal" (every module
    carries the same traction, lp.spring_lp).
    Raises InfeasibleError when no equilibrium exists (e.g. drive limit too low).
    """
    params = RobotParams() if params is None else params
    mu = check_mu(mu)
    q0 = check_preload(preload)
    model = Model.straight(params, _check_contacts(contacts))
    g = straight_gravity(params.gravity, inclination)
    b = model.eq.rhs(g)
    res = spring_lp(model.eq, b, model.contacts, mu, method=method, sharing=sharing)[0]
    if not res.ok:
        raise InfeasibleError(
            f"no quasi-static equilibrium in the straight pipe with mu = {mu:g} and the "
            f"drive limit {params.traction_max:g} N per module, {sharing} traction sharing "
            f"({res.status}); "
            f"the robot weighs {params.total_mass * params.gravity:.3f} N")
    return _design_record(model, cast(np.ndarray, res.x), mu, inclination, q0, sharing)


def _design_record(model: Model, x: np.ndarray, mu: float, inclination: float,
                   q0: tuple[float, ...], sharing: str = "optimal") -> VerticalDesign:
    eq, params, post = model.eq, model.params, model.posture
    theta1, theta2 = straight_link_angles(params.pipe_diameter, params.module_diameter,
                                          params.link_length)
    q = post.spring_angles
    tau = x[eq.tau]
    traction = model.module_sums(x[eq.F])
    return VerticalDesign(
        params=params, mu=mu, inclination=float(inclination),
        contacts=len(post.contact_body) // 3, theta1=theta1, theta2=theta2,
        joint_angles=tuple(map(float, q)), joint_torques=tuple(map(float, tau)),
        preload=tuple(map(float, q0)),
        stiffness=tuple(map(float, stiffness_from_torque(tau, q, np.array(q0)))),
        contact_names=_contact_names(model),
        normal_forces=tuple(map(float, x[eq.N])),
        friction_forces=tuple(map(float, x[eq.F])),
        hinge_torques=tuple(map(float, x[eq.tau_h])),
        module_traction=tuple(map(float, traction)),
        drive_torque=tuple(map(float, traction * params.sprocket_radius
                               / params.drives_per_module)),
        objective=float(np.abs(tau).sum()), sharing=sharing)


def spring_moments(params: RobotParams, stiffness: object, preload: object) -> np.ndarray:
    """Moments (N m) of springs k (N m/rad) relaxed at `preload` (rad) in the straight-pipe
    posture of params.pipe_diameter: tau = k (q0 - q(D))."""
    q = Model.straight(params, 1).posture.spring_angles
    return torque_from_stiffness(check_stiffness(stiffness), q, np.array(check_preload(preload)))


@dataclass(frozen=True)
class SpringCheck:
    """Equilibrium of the robot with given springs at one mu.

    The forces are one feasible point (the fixed-spring equilibrium is not unique when
    the modules have several contacts); mu_min_feasible is the smallest mu that holds.
    """

    mu: float
    joint_torques: tuple[float, ...]
    contact_names: tuple[str, ...]
    normal_forces: tuple[float, ...]
    friction_forces: tuple[float, ...]
    hinge_torques: tuple[float, ...]
    mu_min_feasible: float

    def to_dict(self) -> dict:
        return {"case": "straight, fixed springs", "mu": self.mu,
                "joint_torques_Nm": _floats(self.joint_torques),
                "contacts": list(self.contact_names),
                "normal_forces_N": _floats(self.normal_forces),
                "friction_forces_N": _floats(self.friction_forces),
                "hinge_torques_Nm": _floats(self.hinge_torques),
                "mu_min_feasible": self.mu_min_feasible}


def _fixed_spring_problem(params: RobotParams, stiffness: object, preload: object | None,
                          inclination: float, contacts: int | None
                          ) -> tuple[Model, np.ndarray, np.ndarray]:
    q0 = np.array(check_preload(preload))
    k = check_stiffness(stiffness)
    n = params.submodules if contacts is None else _check_contacts(contacts)
    model = Model.straight(params, n)
    tau = torque_from_stiffness(k, model.posture.spring_angles, q0)
    return model, model.eq.rhs(straight_gravity(params.gravity, inclination)), tau


def _mu_needed(model: Model, b: np.ndarray, tau: np.ndarray, mu_hi: float, sharing: str,
               rtol: float = 1e-9) -> float:
    try:
        return float(min_feasible_mu(model.eq, b, tau, model.contacts, mu_hi=mu_hi, rtol=rtol,
                                     sharing=sharing)[0])
    except InfeasibleError:
        return math.inf


def friction_needed(params: RobotParams, stiffness: object, preload: object | None = None, *,
                    inclination: float = VERTICAL, contacts: int | None = None,
                    sharing: str = "optimal", mu_hi: float = 10.0, rtol: float = 1e-9) -> float:
    """Smallest wall mu at which springs k (N m/rad) relaxed at `preload` hold the robot
    in a straight pipe (inf if none up to mu_hi), to relative tolerance rtol; contacts and
    sharing as check_springs."""
    model, b, tau = _fixed_spring_problem(params, stiffness, preload, inclination, contacts)
    return _mu_needed(model, b, tau, mu_hi, sharing, rtol)


def check_springs(params: RobotParams | None, mu: float, stiffness: object, *,
                  preload: object | None = None, inclination: float = VERTICAL,
                  contacts: int | None = None, sharing: str = "optimal") -> SpringCheck:
    """Can springs (k in N m/rad, relaxed angles `preload`) hold the robot at `mu`?

    The contact model defaults to the foldable module's submodules (params.submodules,
    hinges straight and held): one contact per module would leave the contact forces
    over-determined once the springs are fixed (7 equations, 6 forces). sharing:
    "optimal" (any traction split) or "equal" (every module the same traction). Raises
    InfeasibleError, naming the smallest mu that would do, when the robot slips.
    """
    params = RobotParams() if params is None else params
    mu = check_mu(mu)
    model, b, tau = _fixed_spring_problem(params, stiffness, preload, inclination, contacts)
    res = fixed_spring_lp(model.eq, b, tau, model.contacts, mu, "feasibility", sharing=sharing)[0]
    mu_min = _mu_needed(model, b, tau, max(10.0, 2 * mu), sharing)
    if not res.ok:
        hint = (f"these springs need mu >= {mu_min:.4f}" if math.isfinite(mu_min) else
                "no mu makes these springs hold the robot (stiffen them or change the preload)")
        raise InfeasibleError(
            f"the robot slips: with these springs no equilibrium exists at mu = {mu:g} "
            f"with {sharing} traction sharing ({res.status}); {hint}")
    x = cast(np.ndarray, res.x)
    return SpringCheck(mu=mu, joint_torques=tuple(map(float, tau)),
                       contact_names=_contact_names(model),
                       normal_forces=tuple(map(float, x[model.eq.N])),
                       friction_forces=tuple(map(float, x[model.eq.F])),
                       hinge_torques=tuple(map(float, x[model.eq.tau_h])),
                       mu_min_feasible=float(mu_min))


@dataclass(frozen=True)
class ModuleForces:
    """Per-module sums of the contact forces of the fixed-spring equilibrium (N).

    With a free centre of pressure on every module (several contacts per module) and a
    fixed traction split, the straight-pipe statics are determinate: 7 balances and 2
    sharing rows for 3 x (N, F, moment). `unique` records that the LP's extreme points
    agree, i.e. the sums do not depend on which feasible point the solver returned.
    """

    normal: tuple[float, ...]
    traction: tuple[float, ...]
    drive_torque: tuple[float, ...]               # per drive motor of each module, N m
    unique: bool


def module_forces(params: RobotParams, stiffness: object, preload: object | None = None, *,
                  inclination: float = VERTICAL, contacts: int | None = None,
                  sharing: str = "equal") -> ModuleForces | None:
    """Module normal and traction forces with springs k (N m/rad) relaxed at `preload` in a
    straight pipe: what the statics require, whatever the wall's mu (the friction cones
    are left open), within the drive limit. None when no equilibrium exists."""
    model, b, tau = _fixed_spring_problem(params, stiffness, preload, inclination, contacts)
    lows = [fixed_spring_lp(model.eq, b, tau, model.contacts, MU_HI, obj, sharing=sharing)[0]
            for obj in ("feasibility", "max_normal")]
    if not all(r.ok for r in lows):
        return None
    N, F = (np.array([model.module_sums(cast(np.ndarray, r.x)[sl]) for r in lows])
            for sl in (model.eq.N, model.eq.F))
    scale = 1e-6 * (1.0 + np.abs(N).max())
    unique = bool(np.abs(N[0] - N[1]).max() <= scale and np.abs(F[0] - F[1]).max() <= scale)
    return ModuleForces(normal=tuple(map(float, N[0])), traction=tuple(map(float, F[0])),
                        drive_torque=tuple(float(f) * params.sprocket_radius / params.drives_per_module
                                           for f in F[0]),
                        unique=unique)
