"""Parameters of the planar robot-in-pipe dynamics (contact, friction, damping, roll).

Geometry and masses come from cosim.design.RobotParams (paper Table I); this module adds
what the quasi-static model does not need. SI units and radians throughout.

Structural choices (module kinds, contacts per rigid module, substeps per compiled block)
change the generated code and are part of the cache key; every other value is a numeric
input of the compiled function, so changing it does not recompile.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from cosim.design import RobotParams
from cosim.design.chain import CONTACT_STIFFNESS, HINGE_STOP_STIFFNESS
from cosim.numbers import is_finite, is_whole

from .errors import RobotParameterError

MODULE_KINDS = ("rigid", "foldable")


@dataclass(frozen=True)
class DynamicsParams:
    """Everything of the dynamic model that Table I does not give. SI units.

    Defaults and why:
      contact_stiffness   5e4 N/m: 5 N of clamping force (more than any module carries in
                          the vertical design) penetrates 0.1 mm, well under 1 mm; the
                          contact frequency sqrt(k/m_sub) = 1000 rad/s is 0.2 rad per 2e-4 s
                          substep, comfortably inside the symplectic-Euler limit of 2.
      contact_damping     40 N s/m: damping ratio about 0.4 on a 50 g submodule.
      damping_depth       2e-5 m: the normal damping fades in linearly over the first
                          20 um of penetration, so N is continuous at first touch.
      bristle_stiffness   2e4 N/m: 0.1 mm of elastic bristle deflection at 2 N traction.
      bristle_damping     20 N s/m: damping ratio about 0.3 of the bristle mode.
      joint_damping       5e-3 N m s/rad at J1..J4: light structural damping; at the
                          rates of a 0.5 m/s crawl it is a few percent of the spring moments.
      hinge_damping       1e-3 N m s/rad: bearing damping of a fold hinge (the SEA FMU
                          adds its own spring damping through tau_hinge).
      hinge_hold_stiffness, hinge_hold_damping  0: an optional spring-damper inside the
                          model that holds each hinge at q = 0, for runs without SEA FMUs.
      hinge_coupling_stiffness, hinge_coupling_damping  0: the local slope
                          -d tau_hinge/d q_h, -d tau_hinge/d dq_h of the connected SEA
                          (its c_spring, d_spring: 6 N m/rad, 0.02 N m s/rad). Inside a
                          communication step the held tau_hinge is extrapolated with it,
                          tau_hinge - k (q_h - q_h,start) - c (dq_h - dq_h,start), which
                          is exact at the step start and keeps a stiff hinge coupling
                          stable; 0 is the plain zero-order hold.
      misalign_stiffness  50 N m/rad: resists in-plane folding of a module whose roll
                          selects another plane (times sin(psi)^2); 1 N m at 1.1 deg.
      misalign_damping    0.02 N m s/rad, times sin(psi)^2 as well.
      hinge_stop_stiffness  200 N m/rad: the chassis stopper beyond the hinge limit
                          (RobotParams.hinge_limit, 35 deg): 1 N m at 0.29 deg; it lives
                          in the robot model because it is part of the module's structure,
                          and inside the robot's substeps it is stable where the same
                          stiffness coupled through a 1 ms step is not.
      hinge_stop_damping  0.1 N m s/rad: about half the critical damping of the stop on
                          a submodule's inertia, faded in over the first 0.2 deg.
      roll_damping        1e-4 N m s/rad: viscous roll bearing/lug friction.
      rolling_resistance  5e-4 m: lever arm of the normal force against rolling the
                          omniball lugs sideways (rolling-resistance coefficient 0.02 on
                          d/2 = 25 mm).
      roll_speed_eps      0.05 rad/s: tanh smoothing of the rolling resistance sign.
      roll_inertia        None -> solid cylinder m_m d^2 / 8 per module.
      substep             2e-4 s: maximum substep (stiffest mode, the bristle on a
                          submodule's effective tangential mass, ~1100 rad/s: omega dt =
                          0.22 against the symplectic-Euler limit 2); halving it changes
                          the results little (tests/test_robot_integrator.py).
      substeps            5: substeps per compiled block (one 1 ms communication step).
      rigid_contacts      1: omniball contacts of a rigid module (1 = the paper's model,
                          one contact at the module middle; n = n equally spaced).
      submodule_contacts  1: contacts of each submodule of a foldable module (1 = one
                          omniball at its middle; n = n equally spaced along it).
      gravity_direction   (0, -1): unit vector; magnitude is RobotParams.gravity.
    """

    contact_stiffness: float = CONTACT_STIFFNESS
    contact_damping: float = 40.0
    damping_depth: float = 2.0e-5
    bristle_stiffness: float = 2.0e4
    bristle_damping: float = 20.0
    joint_damping: float = 5.0e-3
    hinge_damping: float = 1.0e-3
    hinge_hold_stiffness: float = 0.0
    hinge_hold_damping: float = 0.0
    hinge_coupling_stiffness: float = 0.0
    hinge_coupling_damping: float = 0.0
    misalign_stiffness: float = 50.0
    misalign_damping: float = 0.02
    hinge_stop_stiffness: float = HINGE_STOP_STIFFNESS
    hinge_stop_damping: float = 0.1
    roll_damping: float = 1.0e-4
    rolling_resistance: float = 5.0e-4
    roll_speed_eps: float = 0.05
    roll_inertia: float | None = None
    substep: float = 2.0e-4
    substeps: int = 5
    rigid_contacts: int = 1
    submodule_contacts: int = 1
    gravity_direction: tuple[float, float] = (0.0, -1.0)

    def __post_init__(self) -> None:
        positive = ("contact_stiffness", "damping_depth", "bristle_stiffness", "substep",
                    "roll_speed_eps")
        for name in positive:
            v = getattr(self, name)
            if not (is_finite(v) and v > 0):
                raise RobotParameterError(f"{name} must be a finite number > 0, got {v!r}")
        nonneg = ("contact_damping", "bristle_damping", "joint_damping", "hinge_damping",
                  "hinge_stop_stiffness", "hinge_stop_damping",
                  "hinge_hold_stiffness", "hinge_hold_damping", "hinge_coupling_stiffness",
                  "hinge_coupling_damping", "misalign_stiffness",
                  "misalign_damping", "roll_damping", "rolling_resistance")
        for name in nonneg:
            v = getattr(self, name)
            if not (is_finite(v) and v >= 0):
                raise RobotParameterError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.roll_inertia is not None and not (is_finite(self.roll_inertia) and self.roll_inertia > 0):
            raise RobotParameterError(
                f"roll_inertia must be > 0 (or None for a solid cylinder), got {self.roll_inertia!r}")
        for name in ("substeps", "rigid_contacts", "submodule_contacts"):
            v = getattr(self, name)
            if not (is_whole(v) and v >= 1):
                raise RobotParameterError(f"{name} must be an integer >= 1, got {v!r}")
        g = np.asarray(self.gravity_direction, dtype=float)
        if g.shape != (2,) or not np.all(np.isfinite(g)) or abs(np.hypot(*g) - 1) > 1e-9:
            raise RobotParameterError(
                f"gravity_direction must be a unit 2-vector, got {self.gravity_direction!r}")

    def with_(self, **changes: Any) -> DynamicsParams:
        return replace(self, **changes)


@dataclass(frozen=True)
class Springs:
    """Passive torsion springs J1..J4: tau_j = k_j (q0_j - q_j) (cosim.design convention)."""

    stiffness: tuple[float, ...]      # N m/rad, J1..J4
    preload: tuple[float, ...]        # relaxed angles q0, rad, J1..J4

    def __post_init__(self) -> None:
        k = np.asarray(self.stiffness, dtype=float).ravel()
        q0 = np.asarray(self.preload, dtype=float).ravel()
        if k.shape != (4,) or not np.all(np.isfinite(k)):
            raise RobotParameterError(f"spring stiffness must be 4 finite values (J1..J4), "
                                      f"got {self.stiffness!r}")
        if np.any(k < 0):
            j = int(np.argmin(k))
            raise RobotParameterError(
                f"spring stiffness of J{j + 1} is negative ({k[j]:g} N m/rad): a torsion spring "
                "cannot have k < 0; check the sign of the preload (relaxed angle) instead")
        if q0.shape != (4,) or not np.all(np.isfinite(q0)) or np.any(np.abs(q0) > math.pi):
            raise RobotParameterError(
                f"spring preload must be 4 relaxed angles within +-pi rad, got {self.preload!r}")
        object.__setattr__(self, "stiffness", tuple(map(float, k)))
        object.__setattr__(self, "preload", tuple(map(float, q0)))

    @classmethod
    def from_design(cls, design: object) -> Springs:
        """From a cosim.design VerticalDesign (or anything with stiffness and preload)."""
        return cls(tuple(design.stiffness), tuple(design.preload))  # type: ignore[attr-defined]


def check_geometry(robot: RobotParams) -> None:
    """Reject geometry the dynamic model cannot run with (clear messages)."""
    d, D = robot.module_diameter, robot.pipe_diameter
    if d >= D:
        raise RobotParameterError(
            f"module diameter d = {d:g} m must be smaller than the pipe diameter D = {D:g} m "
            "(d >= D: the omniballs do not fit in the pipe)")
    if robot.link_length < D - d:
        raise RobotParameterError(
            f"link length L = {robot.link_length:g} m < D - d = {D - d:g} m: the links cannot "
            "span the pipe, no zig-zag posture exists")


def check_kinds(kinds: Any) -> tuple[str, str, str]:
    if isinstance(kinds, str):
        kinds = (kinds,) * 3
    ks = tuple(kinds)
    if len(ks) != 3 or any(k not in MODULE_KINDS for k in ks):
        raise RobotParameterError(
            f"module kinds must be 3 of {MODULE_KINDS} (or one for all), got {kinds!r}")
    return ks[0], ks[1], ks[2]


DYNAMICS_FIELDS = tuple(f.name for f in fields(DynamicsParams))
