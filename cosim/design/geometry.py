"""Posture of the robot in a straight pipe and in a circular bend (paper Section IV-A-2).

The robot is planar: every body lies in the plane of the zig-zag (the bend plane). The
chain is serial and ordered from M1 to M3:

    M1 (submodules 1.1..1.n) -J1- L1 -J2- M2 (2.1..2.n) -J3- L2 -J4- M3 (3.1..3.n)

with n - 1 fold hinges inside each module (n = 1: a rigid module, the paper's model of
the straight pipe). Every body's axis points along the chain (from the M1 end towards the
M3 end). M1 and M3 touch one wall (the inner wall in a bend), M2 the opposite one.
M1 leads: in a vertical pipe it is the top module.

Joint angle q_j = orientation of the distal body minus orientation of the proximal body
(counter-clockwise positive, wrapped to (-pi, pi]); q = 0 is a straight joint.

Each submodule is an omniball of diameter d (paper, after Tadakuma): a point contact with
the wall at distance d/2 from its centre, on the wall side; only the centres are placed
on the circles R_cin / R_cout, the submodule bodies are not checked for overlap.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from .errors import PostureError
from .params import RobotParams, check_straight_fit

SPRING_JOINTS = ("J1", "J2", "J3", "J4")


@dataclass(frozen=True, eq=False)
class Posture:
    """Bodies, joints and wall contacts of the robot in one posture (SI, radians).

    Arrays are read-only. Bodies are in chain order; joint k connects body k (proximal)
    and body k + 1 (distal).
    """

    kind: str                       # "straight" or "bend"
    body_names: tuple[str, ...]
    body_mass: np.ndarray           # (nb,) kg
    body_com: np.ndarray            # (nb, 2) centre of mass, m
    body_axis: np.ndarray           # (nb, 2) unit axis along the chain
    body_module: np.ndarray         # (nb,) module index 0..2, -1 for links
    joint_names: tuple[str, ...]
    joint_point: np.ndarray         # (nj,) x 2, joint position, m
    joint_angle: np.ndarray         # (nj,) q, rad
    joint_is_spring: np.ndarray     # (nj,) True for J1..J4, False for fold hinges
    contact_body: np.ndarray        # (nc,) index of the submodule body
    contact_module: np.ndarray      # (nc,) module index 0..2
    contact_point: np.ndarray       # (nc, 2) point on the wall, m
    contact_normal: np.ndarray      # (nc, 2) unit, force direction of N on the body
    contact_tangent: np.ndarray     # (nc, 2) unit, positive traction direction (travel)
    centre: np.ndarray              # (2,) bend centre (straight: origin of the pipe frame)
    pipe_diameter: float
    inner_wall_radius: float              # inner-wall radius Rc; inf for a straight pipe

    @property
    def spring_index(self) -> np.ndarray:
        return np.flatnonzero(self.joint_is_spring)

    @property
    def hinge_index(self) -> np.ndarray:
        return np.flatnonzero(~self.joint_is_spring)

    @property
    def spring_angles(self) -> np.ndarray:
        """Joint angles q of J1..J4, rad."""
        return self.joint_angle[self.spring_index]

    @property
    def hinge_angles(self) -> np.ndarray:
        return self.joint_angle[self.hinge_index]

    def rotated(self, angle: float) -> Posture:
        """The same posture rotated by `angle` about the bend centre (a copy)."""
        c, s = math.cos(angle), math.sin(angle)
        rot = np.array([[c, -s], [s, c]])

        def turn(p: np.ndarray) -> np.ndarray:
            return _frozen((p - self.centre) @ rot.T + self.centre)

        return Posture(
            kind=self.kind, body_names=self.body_names, body_mass=self.body_mass,
            body_com=turn(self.body_com), body_axis=_frozen(self.body_axis @ rot.T),
            body_module=self.body_module, joint_names=self.joint_names,
            joint_point=turn(self.joint_point), joint_angle=self.joint_angle,
            joint_is_spring=self.joint_is_spring, contact_body=self.contact_body,
            contact_module=self.contact_module, contact_point=turn(self.contact_point),
            contact_normal=_frozen(self.contact_normal @ rot.T),
            contact_tangent=_frozen(self.contact_tangent @ rot.T),
            centre=self.centre, pipe_diameter=self.pipe_diameter,
            inner_wall_radius=self.inner_wall_radius)


def _frozen(a: npt.ArrayLike) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def straight_link_angles(pipe_diameter: float, module_diameter: float,
                         link_length: float) -> tuple[float, float]:
    """Paper eq. (vert_theta): theta1 = pi - acos((D-d)/L1), theta2 = acos((D-d)/L2).

    theta_k is the angle of link k with the pipe cross-section (the horizontal in a
    vertical pipe); L1 = L2 = L. Raises PostureError when D <= d or L < D - d.
    """
    check_straight_fit(pipe_diameter, module_diameter, link_length)
    c = (pipe_diameter - module_diameter) / link_length
    return math.pi - math.acos(c), math.acos(c)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def _angle(v: np.ndarray) -> np.ndarray:
    return np.arctan2(v[..., 1], v[..., 0])


def _build(kind: str, params: RobotParams, n: int, modules: list[dict],
           links: list[tuple[np.ndarray, np.ndarray]], centre: np.ndarray,
           inner_wall_radius: float) -> Posture:
    """Assemble a Posture from per-module submodule data and link end points.

    modules[i] holds arrays for the n submodules of module i in chain order: "com",
    "axis", "contact", "normal", "tangent", and "ends" (n + 1 points: leading end,
    hinges, trailing end). links[k] = (proximal joint point, distal joint point).
    """
    names: list[str] = []
    mass, com, axis, bmod = [], [], [], []
    jnames, jpoint, jspring = [], [], []
    cbody, cmod, cpt, cnrm, ctan = [], [], [], [], []
    m_sub = params.module_mass / n
    for i, mod in enumerate(modules):
        for s in range(n):
            b = len(names)
            names.append(f"M{i + 1}" if n == 1 else f"M{i + 1}.{s + 1}")
            mass.append(m_sub)
            com.append(mod["com"][s])
            axis.append(mod["axis"][s])
            bmod.append(i)
            cbody.append(b)
            cmod.append(i)
            cpt.append(mod["contact"][s])
            cnrm.append(mod["normal"][s])
            ctan.append(mod["tangent"][s])
            if s < n - 1:  # fold hinge between submodule s and s + 1
                jnames.append(f"H{i + 1}.{s + 1}")
                jpoint.append(mod["ends"][s + 1])
                jspring.append(False)
        if i < 2:
            p, q = links[i]
            jnames.append(f"J{2 * i + 1}")
            jpoint.append(p)
            jspring.append(True)
            names.append(f"L{i + 1}")
            mass.append(params.link_mass)
            com.append((p + q) / 2)
            axis.append((q - p) / np.linalg.norm(q - p))
            bmod.append(-1)
            jnames.append(f"J{2 * i + 2}")
            jpoint.append(q)
            jspring.append(True)
    axis_arr = np.array(axis)
    ang = _angle(axis_arr)
    qj = _wrap(ang[1:] - ang[:-1])  # joint k between body k and k + 1
    return Posture(
        kind=kind, body_names=tuple(names), body_mass=_frozen(mass),
        body_com=_frozen(com), body_axis=_frozen(axis_arr),
        body_module=_frozen(bmod).astype(int), joint_names=tuple(jnames),
        joint_point=_frozen(jpoint), joint_angle=_frozen(qj),
        joint_is_spring=np.array(jspring, dtype=bool), contact_body=np.array(cbody),
        contact_module=np.array(cmod), contact_point=_frozen(cpt),
        contact_normal=_frozen(cnrm), contact_tangent=_frozen(ctan),
        centre=_frozen(centre), pipe_diameter=params.pipe_diameter,
        inner_wall_radius=inner_wall_radius)


def straight_posture(params: RobotParams, submodules: int = 1) -> Posture:
    """Zig-zag posture in a straight pipe, in the pipe frame.

    Frame: x across the pipe (wall of M1/M3 at x = 0, wall of M2 at x = D), y along the
    pipe axis in the travel direction (up in a vertical pipe). M1's leading end is at
    y = 0 and the chain runs towards -y. `submodules` = 1 is the paper's rigid module with
    one contact at its middle; > 1 splits each module into submodules joined by straight
    (q = 0) hinges, each with its own contact.
    """
    D, d, L, lm = (params.pipe_diameter, params.module_diameter, params.link_length,
                   params.module_length)
    _, theta2 = straight_link_angles(D, d, L)
    n = int(submodules)
    if n < 1:
        raise PostureError(f"submodules must be >= 1, got {submodules!r}")
    drop = L * math.sin(theta2)     # axial length of a link
    ls = lm / n
    x_axis = [d / 2, D - d / 2, d / 2]
    x_wall = [0.0, D, 0.0]
    inward = [1.0, -1.0, 1.0]
    down = np.array([0.0, -1.0])
    y_lead = [0.0, -(lm + drop), -2 * (lm + drop)]
    modules = []
    for i in range(3):
        ys = y_lead[i] - ls * (np.arange(n) + 0.5)
        modules.append({
            "com": np.c_[np.full(n, x_axis[i]), ys],
            "axis": np.tile(down, (n, 1)),
            "contact": np.c_[np.full(n, x_wall[i]), ys],
            "normal": np.tile([inward[i], 0.0], (n, 1)),
            "tangent": np.tile([0.0, 1.0], (n, 1)),
            "ends": np.c_[np.full(n + 1, x_axis[i]), y_lead[i] - ls * np.arange(n + 1)],
        })
    links = [(modules[0]["ends"][-1], modules[1]["ends"][0]),
             (modules[1]["ends"][-1], modules[2]["ends"][0])]
    return _build("straight", params, n, modules, links, np.zeros(2), math.inf)


def bend_geometry(params: RobotParams, inner_wall_radius: float,
                  submodules: int | None = None) -> dict[str, float]:
    """Radii and angular steps of the bend posture; raises PostureError when impossible.

    Returns R_cin, R_cout (circles of the submodule centres), the angular step between
    adjacent submodule centres on each (= the fold-hinge angle), the radius of the joint
    points, the angle gamma a link subtends and the robot's total angular span.
    """
    D, d, L, lm = (params.pipe_diameter, params.module_diameter, params.link_length,
                   params.module_length)
    check_straight_fit(D, d, L)
    n = params.submodules if submodules is None else int(submodules)
    if not (math.isfinite(inner_wall_radius) and inner_wall_radius > 0):
        raise PostureError(
            f"bend radius Rc (inner-wall radius) must be a finite number > 0, got {inner_wall_radius!r}")
    r_in = inner_wall_radius + d / 2                  # paper: R_cin = Rc + d/2
    r_out = inner_wall_radius + D - d / 2             # paper: R_cout = Rc + D - d/2
    ls = lm / n
    # Submodules tangent to their circle at their centres: adjacent centres are
    # 2 atan(ls / 2R) apart, which is also the relative rotation at the hinge.
    step_in = 2 * math.atan(ls / (2 * r_in))
    step_out = 2 * math.atan(ls / (2 * r_out))
    if n > 1 and step_in > params.hinge_limit * (1 + 1e-12):
        rc_min = ls / (2 * math.tan(params.hinge_limit / 2)) - d / 2
        raise PostureError(
            f"bend radius Rc = {inner_wall_radius:g} m is too small for the fold-hinge limit: "
            f"the inner modules would need {math.degrees(step_in):.3f} deg per hinge > "
            f"{math.degrees(params.hinge_limit):g} deg; use Rc >= {rc_min:.5f} m")
    rho_in = r_in / math.cos(step_in / 2)       # module end points (joint J1, J4)
    rho_out = r_out / math.cos(step_out / 2)    # module end points (joint J2, J3)
    if rho_out > inner_wall_radius + D or rho_in < inner_wall_radius:
        raise PostureError(
            f"bend radius Rc = {inner_wall_radius:g} m: the module end joints leave the pipe "
            "(submodules too long for the curvature); use a larger Rc or more submodules")
    if abs(rho_out - rho_in) > L:
        raise PostureError(
            f"link length L = {L:g} m cannot span the joints at radii {rho_in:.4f} m and "
            f"{rho_out:.4f} m in the bend (L < rho_out - rho_in); use a smaller pipe or "
            "longer links")
    cos_g = (rho_in ** 2 + rho_out ** 2 - L ** 2) / (2 * rho_in * rho_out)
    gamma = math.acos(min(1.0, cos_g))
    span = 2 * n * step_in + n * step_out + 2 * gamma
    if span >= 2 * math.pi:
        raise PostureError(
            f"bend radius Rc = {inner_wall_radius:g} m: the robot would wrap "
            f"{math.degrees(span):.0f} deg > 360 deg of the circular pipe and overlap "
            "itself; use a larger Rc")
    return {"r_in": r_in, "r_out": r_out, "step_in": step_in, "step_out": step_out,
            "rho_in": rho_in, "rho_out": rho_out, "gamma": gamma, "span": span,
            "submodules": n}


def bend_posture(params: RobotParams, inner_wall_radius: float,
                 submodules: int | None = None) -> Posture:
    """Posture in a circular bend with inner-wall radius `inner_wall_radius` (paper's Rc).

    Frame: bend centre at the origin; the pipe occupies radii [Rc, Rc + D]. M1 and M3
    touch the inner wall (centres on R_cin), M2 the outer wall (centres on R_cout). The
    robot's reference point, the centre of M2, is at polar angle 0 (phi = 0); M1 leads at
    larger polar angles, i.e. the robot travels counter-clockwise. Other positions phi
    along the circular pipe are `bend_posture(...).rotated(phi)`.
    """
    g = bend_geometry(params, inner_wall_radius, submodules)
    n = cast(int, g["submodules"])
    r_c = [g["r_in"], g["r_out"], g["r_in"]]
    step = [g["step_in"], g["step_out"], g["step_in"]]
    rho = [g["rho_in"], g["rho_out"], g["rho_in"]]
    half_out = n * g["step_out"] / 2
    half_in = n * g["step_in"] / 2
    psi_mid = [half_out + g["gamma"] + half_in, 0.0, -(half_out + g["gamma"] + half_in)]
    wall = [inner_wall_radius, inner_wall_radius + params.pipe_diameter, inner_wall_radius]
    modules = []
    for i in range(3):
        k = np.arange(n)
        psi = psi_mid[i] + ((n - 1) / 2 - k) * step[i]          # centres, leading first
        radial = np.c_[np.cos(psi), np.sin(psi)]
        along = np.c_[np.sin(psi), -np.cos(psi)]                # chain direction (cw)
        psi_ends = psi_mid[i] + (n / 2 - np.arange(n + 1)) * step[i]
        sign = 1.0 if i != 1 else -1.0     # inner wall pushes outwards, outer inwards
        modules.append({
            "com": r_c[i] * radial,
            "axis": along,
            "contact": wall[i] * radial,
            "normal": sign * radial,
            "tangent": -along,                                  # travel direction (ccw)
            "ends": rho[i] * np.c_[np.cos(psi_ends), np.sin(psi_ends)],
        })
    links = [(modules[0]["ends"][-1], modules[1]["ends"][0]),
             (modules[1]["ends"][-1], modules[2]["ends"][0])]
    return _build("bend", params, n, modules, links, np.zeros(2), float(inner_wall_radius))


def min_inner_wall_radius(params: RobotParams, submodules: int | None = None) -> float:
    """Smallest inner-wall radius Rc whose curvature the fold hinges can follow."""
    n = params.submodules if submodules is None else int(submodules)
    if n == 1:
        return 0.0
    ls = params.module_length / n
    return ls / (2 * math.tan(params.hinge_limit / 2)) - params.module_diameter / 2
