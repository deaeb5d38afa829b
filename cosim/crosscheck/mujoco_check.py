"""The robot in MuJoCo: a second multibody engine against the quasi-static design and the
planar dynamics.

The chain M1 -J1- L1 -J2- M2 -J3- L2 -J4- M3 is written as MJCF from the project's own
parameters (cosim.design.RobotParams) and straight-pipe posture
(cosim.design.straight_posture), each module split into its submodules. Everything lies in
the x-y plane: the root body (submodule M1.1, its frame at M1's leading end) moves on two
slides and a hinge about z and every other joint is a hinge about z, so nothing can leave
the plane. Gravity is (0, -g, 0); the pipe frame is straight_posture's (x across the pipe,
M1/M3 on the wall x = 0, y up the pipe).

Modelling choices and why:
  - Every submodule carries a wheel of radius d/2 at its centre on a hinge, driven by a
    velocity actuator (the crawler track seen as a wheel touching the wall). Only wheels
    collide, and only with walls: one contact per submodule, as in the project's models.
  - J1..J4 are hinge springs with `ref` = the posture's joint angle, so that MuJoCo's
    joint coordinate is the project's q (distal body angle minus proximal), and
    `springref` = q0: MuJoCo's spring force -k (q - springref) is then tau = k (q0 - q)
    (cosim.design.springs); tests/test_crosscheck_mujoco.py checks the sign on one hinge.
  - Fold hinges are welded for the straight-pipe statics (the quasi-static model holds
    them straight), or position servos with the co-simulation's SEA gains and the 35 deg
    stop (the elbow, where the gait folds them onto the wall circles).
  - Walls are thin boxes: two long ones in straight pipe, faces tangent to the arcs in an
    elbow. Elliptic friction cones with the no-slip solver make friction hard (stick up
    to mu N), like the quasi-static model's cones; MuJoCo's pyramidal cones still let a
    loaded contact creep with the no-slip solver on. The normal compliance is MuJoCo's.
"""
from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Any

import numpy as np

from cosim.assembly import DEFAULT_DESIGN_MU, fmu_default, straight_length
from cosim.design import RobotParams, module_forces, straight_posture, torque_from_stiffness, vertical_design
from cosim.design.geometry import Posture
from cosim.design.model import Model, straight_gravity
from cosim.design.vertical import VERTICAL, friction_needed
from cosim.invariants import MAX_PENETRATION_M
from cosim.robot.params import DynamicsParams


class CrosscheckError(RuntimeError):
    """The MuJoCo cross-check cannot run (mujoco missing, a model that does not compile)."""


def require_mujoco():
    try:
        import mujoco
    except ImportError as exc:
        raise CrosscheckError(f"the MuJoCo cross-check needs the `mujoco` package ({exc}); "
                              "it is pinned in requirements.txt: python -m pip install -r requirements.txt") from None
    return mujoco


# Time step, and MuJoCo's contact time constant at 8 steps (MuJoCo wants >= 2): the wheels
# sink about 4 um under the module loads of the vertical design.
TIMESTEP = 2.5e-4
CONTACT_SOLREF = (2.0e-3, 1.0)
NOSLIP_ITERATIONS = 50
# Of each submodule's mass, the part that turns with its wheel (track and sprockets); the
# statics see the submodule's whole mass at its centre.
WHEEL_MASS_FRACTION = 0.2


def drive_inertia() -> float:
    """The drive's inertia at the sprocket, J_rotor ratio^2 + J_load (the DriveMotor FMU's
    defaults: 5e-7 kg m^2 x 35^2 + 2.5e-5 kg m^2); a module's two drives are shared by its
    wheels as MuJoCo armature of the wheel joints."""
    return fmu_default("DriveMotor", "J_rotor") * fmu_default("DriveMotor", "ratio") ** 2 \
        + fmu_default("DriveMotor", "J_load")


# Velocity-servo gain of one wheel. MuJoCo's velocity actuator is proportional only, where
# the drive's PI loop holds a load at zero speed; a servo without integral action holds
# only by turning, so the gain is 12x the drive's proportional gain (J_out w_vel, 0.08 N m
# s/rad per wheel): at the vertical design's 13 mN m per wheel the hold creeps 0.3 mm/s.
WHEEL_KV = 1.0
# The gait's speed ramp (cosim.scenario defaults: start 0.1 s, ramp 0.2 s), updated every
# 1 ms (the co-simulation's step): the servo follows a command step within 0.5 ms, so the
# host's 10 ms staircase would jerk the robot off the walls.
CONTROL_PERIOD = 1e-3
GAIT_START, GAIT_RAMP = 0.1, 0.2
# Wall boxes: half thickness, half depth out of the plane, tangent faces per radian of arc
# (a face lies within R (1/cos(0.5/40) - 1) = 5 um of a 60 mm arc).
WALL_HALF_THICKNESS = 0.005
WALL_HALF_DEPTH = 0.05
ARC_FACES_PER_RAD = 40
# Vertical hold, sampled every SETTLE_STEP: "at rest" is a creep below REST_SPEED (3x the
# servo creep at the design load) over REST_WINDOW after HOLD_MIN_TIME; a slide beyond
# SLIDE_LIMIT ends the run as sliding.
SETTLE_STEP = 0.01
REST_SPEED = 1.0e-3
REST_WINDOW = 0.1
HOLD_MIN_TIME = 0.3
HOLD_MAX_TIME = 2.0
SLIDE_LIMIT = 0.05
# Elbow: stalled when M1's leading end advances less than STALL_FRACTION of the commanded
# travel over STALL_WINDOW; the start as in the elbow90_v2h scenario (0.1 m below the elbow).
STALL_WINDOW = 0.5
STALL_FRACTION = 0.1
ELBOW_GAP = 0.1
ELBOW_SPEED = 0.3


# ---------------------------------------------------------------- pipe in the plane

@dataclass(frozen=True)
class PipeLayout:
    """The pipe in the x-y plane: a vertical leg up to y = 0 between the walls x = 0 (M1/M3:
    the inner wall of the turn) and x = D; then either more straight pipe up to `top`, or a
    90 deg left turn about (-Rc, 0) into a horizontal leg towards -x, `exit_length` long.
    Arc length s along the centre line is 0 at y = 0."""

    diameter: float
    bottom: float
    top: float = 0.0
    bend_radius: float = math.inf     # inner-wall radius Rc; inf: straight pipe
    exit_length: float = 0.0

    @property
    def centre_radius(self) -> float:
        return self.bend_radius + self.diameter / 2

    @property
    def elbow_length(self) -> float:
        """Centre-line length of the elbow (0 in straight pipe), m."""
        return self.centre_radius * math.pi / 2 if math.isfinite(self.bend_radius) else 0.0

    def s_of(self, p: np.ndarray) -> float:
        """Arc length of the centre line's point nearest to p."""
        x, y = float(p[0]), float(p[1])
        if not math.isfinite(self.bend_radius) or y <= 0.0:
            return y
        rc = self.bend_radius
        if x >= -rc:
            return self.centre_radius * min(max(math.atan2(y, x + rc), 0.0), math.pi / 2)
        return self.elbow_length + (-rc - x)

    def curvature(self, s: float) -> float:
        """Centre-line curvature at s, 1/m (left turn positive)."""
        return 1.0 / self.centre_radius if 0.0 < s < self.elbow_length else 0.0

    def wall_faces(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Wall faces as (start, end, unit normal into the wall's solid side)."""
        D = self.diameter
        if not math.isfinite(self.bend_radius):
            return [_face((0, self.bottom), (0, self.top), (-1, 0)),
                    _face((D, self.bottom), (D, self.top), (1, 0))]
        rc = self.bend_radius
        centre = np.array([-rc, 0.0])
        far = -rc - self.exit_length
        faces = [_face((0, self.bottom), (0, 0), (-1, 0)), _face((D, self.bottom), (D, 0), (1, 0)),
                 _face((-rc, rc), (far, rc), (0, -1)), _face((-rc, rc + D), (far, rc + D), (0, 1))]
        return faces + _arc_faces(centre, rc, inner=True) + _arc_faces(centre, rc + D, inner=False)


def _face(a, b, n) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.asarray(a, float), np.asarray(b, float), np.asarray(n, float)


def _arc_faces(centre: np.ndarray, radius: float, inner: bool) -> list:
    """Faces tangent to a quarter circle at their middles; neighbours meet at a vertex."""
    n = max(4, math.ceil(math.pi / 2 * ARC_FACES_PER_RAD))
    step = math.pi / 2 / n
    half = radius * math.tan(step / 2)
    faces = []
    for k in range(n):
        phi = (k + 0.5) * step
        radial = np.array([math.cos(phi), math.sin(phi)])
        along = np.array([-radial[1], radial[0]])
        mid = centre + radius * radial
        faces.append((mid - half * along, mid + half * along, -radial if inner else radial))
    return faces


# ---------------------------------------------------------------- MJCF

def _fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.ravel(values))


def _zquat(angle: float) -> str:
    return _fmt([math.cos(angle / 2), 0, 0, math.sin(angle / 2)])


def spring_joint(parent: ET.Element, name: str, k: float, q0: float, q_ref: float,
                 damping: float = 0.0) -> ET.Element:
    """A J1..J4 hinge about +z at the body's origin: MuJoCo's joint value is the project's
    q (ref = the posture's angle) and its spring force -k (q - springref) is
    tau = k (q0 - q) with springref = q0."""
    return ET.SubElement(parent, "joint", name=name, type="hinge", axis="0 0 1", ref=_fmt([q_ref]),
                         stiffness=_fmt([k]), springref=_fmt([q0]), damping=_fmt([damping]))


def _inertial(body: ET.Element, pos, mass: float, angle: float, sizes) -> None:
    """A box's inertia (sizes: full lengths along, across, out of the plane), turned by angle."""
    a, b, c = sizes
    m = max(mass, 1e-6)   # a massless link would not compile; 1 mg changes nothing
    diag = [m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12]
    ET.SubElement(body, "inertial", pos=_fmt([*pos, 0]), mass=_fmt([m]), diaginertia=_fmt(diag),
                  quat=_zquat(angle))


def _visual(body: ET.Element, start, end, radius: float) -> None:
    ET.SubElement(body, "geom", type="capsule", fromto=_fmt([*start, 0, *end, 0]), size=_fmt([radius]),
                  contype="0", conaffinity="0", group="1", rgba="0.6 0.6 0.7 1")


@dataclass(frozen=True)
class RobotSpec:
    """What the MJCF is made of: parameters, springs (k N m/rad, q0 rad), the posture in the
    world, wall friction, and the fold hinges: "welded" or "servo"."""

    params: RobotParams
    stiffness: tuple[float, ...]
    preload: tuple[float, ...]
    posture: Posture
    mu: float
    fold: str = "welded"

    @property
    def lead_point(self) -> np.ndarray:
        """M1's leading end in the start posture."""
        ls = self.params.module_length / self.params.submodules
        return self.posture.body_com[0] - self.posture.body_axis[0] * ls / 2


def robot_spec(params: RobotParams, stiffness, preload, mu: float, lead_y: float,
               fold: str = "welded") -> RobotSpec:
    """The straight-pipe posture of the foldable robot with M1's leading end at (d/2, lead_y)."""
    if fold not in ("welded", "servo"):
        raise CrosscheckError(f"fold must be 'welded' or 'servo', got {fold!r}")
    post = straight_posture(params, params.submodules)
    off = np.array([0.0, lead_y])
    post = dataclasses.replace(post, body_com=post.body_com + off, joint_point=post.joint_point + off,
                               contact_point=post.contact_point + off, centre=post.centre + off)
    return RobotSpec(params, tuple(map(float, stiffness)), tuple(map(float, preload)), post, float(mu), fold)


def _robot_bodies(world: ET.Element, actuators: ET.Element, spec: RobotSpec) -> None:
    """The chain as nested bodies, each with its frame at its proximal joint (world-aligned
    in the start posture, so a child's position is a plain difference)."""
    post = spec.posture
    origins = [spec.lead_point] + list(post.joint_point)
    parent, prev = world, np.zeros(2)
    for b, name in enumerate(post.body_names):
        body = ET.SubElement(parent, "body", name=name, pos=_fmt([*(origins[b] - prev), 0]))
        if b == 0:
            ET.SubElement(body, "joint", name="root_x", type="slide", axis="1 0 0")
            ET.SubElement(body, "joint", name="root_y", type="slide", axis="0 1 0")
            ET.SubElement(body, "joint", name="root_rz", type="hinge", axis="0 0 1")
        else:
            _chain_joint(body, actuators, spec, b - 1)
        _body_content(body, actuators, spec, b, origins[b])
        parent, prev = body, origins[b]


def _body_content(body: ET.Element, actuators: ET.Element, spec: RobotSpec, b: int, origin) -> None:
    p, post = spec.params, spec.posture
    ls = p.module_length / p.submodules
    angle = math.atan2(post.body_axis[b][1], post.body_axis[b][0])
    com = post.body_com[b] - origin
    if post.body_module[b] < 0:                                  # a link
        _inertial(body, com, post.body_mass[b], angle, (p.link_length, 0.01, 0.01))
        _visual(body, np.zeros(2), 2 * com, 0.004)
        return
    m_sub = post.body_mass[b]
    _inertial(body, com, m_sub * (1 - WHEEL_MASS_FRACTION), angle, (ls, p.module_diameter, p.module_diameter))
    half = post.body_axis[b] * ls / 2
    _visual(body, com - half, com + half, p.module_diameter / 6)
    _wheel(body, actuators, spec, post.body_names[b], com, m_sub * WHEEL_MASS_FRACTION)


def _chain_joint(body: ET.Element, actuators: ET.Element, spec: RobotSpec, k: int) -> None:
    """Joint k of the posture (between bodies k and k + 1), at the body's frame origin."""
    post, dyn = spec.posture, DynamicsParams()
    name = post.joint_names[k]
    if post.joint_is_spring[k]:
        j = ("J1", "J2", "J3", "J4").index(name)
        spring_joint(body, name, spec.stiffness[j], spec.preload[j], float(post.joint_angle[k]), dyn.joint_damping)
    elif spec.fold == "servo":
        lim = spec.params.hinge_limit
        ET.SubElement(body, "joint", name=name, type="hinge", axis="0 0 1", range=_fmt([-lim, lim]),
                      damping=_fmt([dyn.hinge_damping]))
        # the fold-hinge servos: the co-simulation's SEA position gains (its FMU's defaults)
        kp, kv = fmu_default("HingeSEA", "K_p_pos"), fmu_default("HingeSEA", "K_d_pos")
        ET.SubElement(actuators, "position", name=f"fold_{name}", joint=name, kp=_fmt([kp]), kv=_fmt([kv]))
    # welded: no joint, the submodules form one rigid module


def _wheel(body: ET.Element, actuators: ET.Element, spec: RobotSpec, name: str, centre, mass: float) -> None:
    p = spec.params
    r = p.module_diameter / 2
    wheel = ET.SubElement(body, "body", name=f"wheel_{name}", pos=_fmt([*centre, 0]))
    armature = p.drives_per_module * drive_inertia() / p.submodules
    ET.SubElement(wheel, "joint", name=f"wheel_{name}", type="hinge", axis="0 0 1", armature=_fmt([armature]))
    m = max(mass, 1e-6)
    ET.SubElement(wheel, "inertial", pos="0 0 0", mass=_fmt([m]),
                  diaginertia=_fmt([m * r * r / 4, m * r * r / 4, m * r * r / 2]))
    ET.SubElement(wheel, "geom", name=f"wheel_{name}", type="sphere", size=_fmt([r]), contype="1", conaffinity="0",
                  condim="3", friction=f"{spec.mu:.12g} 0 0", solref=_fmt(CONTACT_SOLREF), rgba="0.2 0.2 0.2 1")
    tau = p.drives_per_module * p.drive_torque_max / p.submodules
    ET.SubElement(actuators, "velocity", name=f"drive_{name}", joint=f"wheel_{name}", kv=_fmt([WHEEL_KV]),
                  forcerange=_fmt([-tau, tau]))


def _walls(world: ET.Element, pipe: PipeLayout, mu: float) -> None:
    t = WALL_HALF_THICKNESS
    for i, (a, b, n) in enumerate(pipe.wall_faces()):
        d = b - a
        ET.SubElement(world, "geom", name=f"wall{i}", type="box", pos=_fmt([*((a + b) / 2 + n * t), 0]),
                      size=_fmt([np.linalg.norm(d) / 2, t, WALL_HALF_DEPTH]), quat=_zquat(math.atan2(d[1], d[0])),
                      contype="0", conaffinity="1", condim="3", friction=f"{mu:.12g} 0 0",
                      solref=_fmt(CONTACT_SOLREF), rgba="0.7 0.8 0.9 0.4")


def _option(root: ET.Element, gravity: float) -> None:
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=_fmt([TIMESTEP]), gravity=_fmt([0, -gravity, 0]),
                  integrator="implicitfast", cone="elliptic", noslip_iterations=str(NOSLIP_ITERATIONS))


def mjcf(spec: RobotSpec, pipe: PipeLayout) -> str:
    """The MJCF document of the robot in its pipe."""
    root = ET.Element("mujoco", model="cocrip_planar")
    _option(root, spec.params.gravity)
    world = ET.SubElement(root, "worldbody")
    actuators = ET.Element("actuator")
    _walls(world, pipe, spec.mu)
    _robot_bodies(world, actuators, spec)
    root.append(actuators)
    return ET.tostring(root, encoding="unicode")


def hinge_spring_mjcf(k: float, q0: float, q_ref: float, inertia: float) -> str:
    """One body on a spring hinge (spring_joint) about +z, no gravity: the sign check."""
    root = ET.Element("mujoco", model="spring_hinge")
    _option(root, 0.0)
    body = ET.SubElement(ET.SubElement(root, "worldbody"), "body", name="distal")
    spring_joint(body, "J", k, q0, q_ref)
    ET.SubElement(body, "inertial", pos="0 0 0", mass="1", diaginertia=_fmt([inertia] * 3))
    return ET.tostring(root, encoding="unicode")


# ---------------------------------------------------------------- simulation

class RobotSim:
    """A compiled model with the indices the experiments need."""

    def __init__(self, spec: RobotSpec, pipe: PipeLayout):
        mj = require_mujoco()
        self.mj, self.spec, self.pipe = mj, spec, pipe
        try:
            self.model = mj.MjModel.from_xml_string(mjcf(spec, pipe))
        except ValueError as exc:
            raise CrosscheckError(f"the generated MJCF does not compile: {exc}") from None
        self.data = mj.MjData(self.model)
        mj.mj_forward(self.model, self.data)
        post = spec.posture
        self.sub_names = [post.body_names[b] for b in post.contact_body]
        self.sub_module = np.asarray(post.contact_module)
        self.side = np.where(self.sub_module == 1, -1.0, 1.0)   # +1: wall on the left of travel
        self.wheel_geom = {self._id("GEOM", f"wheel_{n}"): i for i, n in enumerate(self.sub_names)}
        self.wheel_body = np.array([self._id("BODY", f"wheel_{n}") for n in self.sub_names])
        self.wheel_qpos = self.model.jnt_qposadr[[self._id("JOINT", f"wheel_{n}") for n in self.sub_names]]
        self.drive = np.array([self._id("ACTUATOR", f"drive_{n}") for n in self.sub_names])
        self.root = self._id("BODY", post.body_names[0])
        folds = [post.joint_names[k] for k in post.hinge_index] if spec.fold == "servo" else []
        self.fold_act = np.array([self._id("ACTUATOR", f"fold_{n}") for n in folds], int)
        self.fold_joint = np.array([self._id("JOINT", n) for n in folds], int)
        self.fold_side = np.array([-1.0 if n[1] == "2" else 1.0 for n in folds])
        self.lead0 = self.lead()
        self.centre0 = self.centres()
        self.wheel0 = self.data.qpos[self.wheel_qpos].copy()

    def _id(self, kind: str, name: str) -> int:
        i = self.mj.mj_name2id(self.model, getattr(self.mj.mjtObj, f"mjOBJ_{kind}"), name)
        if i < 0:
            raise CrosscheckError(f"the generated model has no {kind.lower()} {name!r}")
        return int(i)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def step(self, duration: float) -> None:
        self.mj.mj_step(self.model, self.data, nstep=max(1, round(duration / self.model.opt.timestep)))
        if not np.all(np.isfinite(self.data.qpos)):
            raise CrosscheckError(f"the MuJoCo state is not finite at t = {self.time:.4f} s")

    def lead(self) -> np.ndarray:
        """M1's leading end (the root body's frame origin), m."""
        return self.data.xpos[self.root][:2].copy()

    def centres(self) -> np.ndarray:
        """Wheel centres, (n, 2), m."""
        return self.data.xpos[self.wheel_body][:, :2].copy()

    def penetration(self) -> float:
        """Deepest wheel-wall penetration now, m (only wheels and walls collide)."""
        return float(max(0.0, -self.data.contact.dist.min())) if self.data.ncon else 0.0

    def wheel_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per wheel: normal force and traction along its travel direction (the wall's
        tangent, forwards), N, from mj_contactForce."""
        mj, m, d = self.mj, self.model, self.data
        N, F, f6 = np.zeros(len(self.sub_names)), np.zeros(len(self.sub_names)), np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            # The contact frame's normal points from geom1 to geom2, the force acts on geom2.
            on2 = c.geom2 in self.wheel_geom
            w, sign = (self.wheel_geom[c.geom2], 1.0) if on2 else (self.wheel_geom[c.geom1], -1.0)
            mj.mj_contactForce(m, d, i, f6)
            frame = c.frame.reshape(3, 3)
            force = sign * frame.T @ f6[:3]
            normal = sign * frame[0]
            N[w] += f6[0]
            F[w] += force[:2] @ (self.side[w] * np.array([-normal[1], normal[0]]))
        return N, F

    def wheel_slip(self) -> np.ndarray:
        """Per wheel since the start: travel of its centre along the pipe minus what its
        rolling accounts for (the track's slide on the wall; + = forwards), m."""
        ds = np.array([self.pipe.s_of(c) - self.pipe.s_of(c0) for c, c0 in zip(self.centres(), self.centre0)])
        roll = self.side * (self.data.qpos[self.wheel_qpos] - self.wheel0) * self.spec.params.module_diameter / 2
        return ds - roll

    def module_sums(self, values: np.ndarray) -> np.ndarray:
        return np.array([values[self.sub_module == i].sum() for i in range(3)])


# ---------------------------------------------------------------- quasi-static side

def design_springs(params: RobotParams | None = None, mu: float = DEFAULT_DESIGN_MU):
    """The co-simulation's springs: equal traction sharing at the design mu."""
    return vertical_design(params or RobotParams(), mu=mu, sharing="equal")


def quasi_static_at_split(params: RobotParams, stiffness, preload, share) -> dict:
    """Module forces of the straight vertical pipe's statics with the springs fixed and the
    modules' traction split given (fractions of the weight): the quasi-static answer for
    the split MuJoCo made, by least squares on the project's equilibrium
    (cosim.design.statics). `unique`: no equilibrium with that split has other module sums."""
    model = Model.straight(params, params.submodules)
    eq, nc = model.eq, model.eq.n_contacts
    tau = torque_from_stiffness(np.asarray(stiffness, float), model.posture.spring_angles, np.asarray(preload, float))
    b = eq.rhs(straight_gravity(params.gravity, VERTICAL)) - eq.A[:, eq.tau] @ tau
    idx = np.arange(eq.n_unknowns)
    A0 = eq.A[:, np.r_[idx[eq.F], idx[eq.N], idx[eq.tau_h]]]
    S = np.zeros((3, nc))
    S[model.posture.contact_module, np.arange(nc)] = 1.0
    pad = np.zeros((3, A0.shape[1] - nc))
    A = np.vstack([A0, np.hstack([S, pad])])
    rhs = np.r_[b, np.asarray(share, float) * params.total_mass * params.gravity]
    z = np.linalg.lstsq(A, rhs, rcond=None)[0]
    _, sv, vt = np.linalg.svd(A)
    null = vt[int((sv > 1e-10 * sv[0]).sum()):].T
    sums = np.vstack([np.hstack([S, pad]), np.hstack([np.zeros((3, nc)), S, pad[:, nc:]])])
    return {"normal_N": _floats(S @ z[nc:2 * nc]), "traction_N": _floats(S @ z[:nc]),
            "residual_N": float(np.abs(A @ z - rhs).max()),
            "unique": bool(null.size == 0 or np.abs(sums @ null).max() < 1e-9)}


# ---------------------------------------------------------------- experiments

def _floats(values) -> list[float]:
    return [float(v) for v in np.ravel(values)]


def _settle(sim: RobotSim, max_time: float) -> tuple[bool, float]:
    """Run until M1's leading end creeps slower than REST_SPEED over REST_WINDOW (after
    HOLD_MIN_TIME), slides SLIDE_LIMIT, or max_time; returns (at rest, last speed m/s)."""
    lag = round(REST_WINDOW / SETTLE_STEP)
    ys, speed = [sim.lead()[1]], math.nan
    while sim.time < max_time - 1e-9:
        sim.step(SETTLE_STEP)
        ys.append(sim.lead()[1])
        if len(ys) <= lag:
            continue
        speed = (ys[-1] - ys[-1 - lag]) / REST_WINDOW
        if sim.time >= HOLD_MIN_TIME - 1e-9 and abs(speed) < REST_SPEED:
            return True, speed
        if abs(ys[-1] - ys[0]) > SLIDE_LIMIT:
            break
    return False, speed


def _average_contacts(sim: RobotSim, duration: float, samples: int = 20) -> tuple[np.ndarray, np.ndarray, float]:
    """Wheel normal forces and tractions averaged over `duration`, and the deepest penetration."""
    N, F, depth = np.zeros(len(sim.sub_names)), np.zeros(len(sim.sub_names)), 0.0
    for _ in range(samples):
        sim.step(duration / samples)
        n, f = sim.wheel_contacts()
        N, F, depth = N + n / samples, F + f / samples, max(depth, sim.penetration())
    return N, F, depth


def vertical_hold(mu: float = DEFAULT_DESIGN_MU, params: RobotParams | None = None, *,
                  max_time: float = HOLD_MAX_TIME, fold: str = "welded") -> dict:
    """The robot in a vertical straight pipe on the designed springs, wheels commanded to
    zero speed, until at rest (or sliding). Module normal forces and tractions from
    MuJoCo's contact forces against the quasi-static model's for the same springs."""
    params = params or RobotParams()
    design = design_springs(params)
    pipe = PipeLayout(params.pipe_diameter, bottom=-1.5, top=0.1)
    sim = RobotSim(robot_spec(params, design.stiffness, design.preload, mu, lead_y=0.0, fold=fold), pipe)
    at_rest, speed = _settle(sim, max_time)
    N, F, depth = _average_contacts(sim, REST_WINDOW / 2)
    slide = float(sim.lead()[1] - sim.lead0[1])
    mod_N, mod_F = sim.module_sums(N), sim.module_sums(F)
    share = mod_F / mod_F.sum() if mod_F.sum() > 1e-9 else np.full(3, math.nan)
    rec = {"mu": float(mu), "fold_hinges": fold, "holds": bool(at_rest and abs(slide) < SLIDE_LIMIT),
           "at_rest": bool(at_rest), "time_s": sim.time, "slide_m": slide, "final_speed_m_s": float(speed),
           "module_wall_slip_m": _floats(sim.module_sums(sim.wheel_slip()) / params.submodules),
           "max_penetration_m": depth, "weight_N": params.total_mass * params.gravity,
           "springs": {"stiffness_Nm_per_rad": list(design.stiffness), "preload_rad": list(design.preload)},
           "mujoco": {"normal_N": _floats(mod_N), "traction_N": _floats(mod_F), "traction_total_N": float(mod_F.sum()),
                      "traction_share": _floats(share),
                      "friction_use": _floats(np.abs(mod_F) / (mu * np.maximum(mod_N, 1e-12))),
                      "wheel_normal_N": _floats(N), "wheel_traction_N": _floats(F)}}
    rec.update(_quasi_static_record(params, design, mod_N, mod_F, share, at_rest))
    return rec


def _quasi_static_record(params: RobotParams, design, mod_N: np.ndarray, mod_F: np.ndarray, share,
                         at_rest: bool) -> dict:
    """The quasi-static forces of the same springs, and MuJoCo's errors against them (only
    at rest: a sliding robot is not in a static equilibrium)."""
    k, q0, n = design.stiffness, design.preload, params.submodules
    qs = module_forces(params, k, q0, contacts=n, sharing="equal")
    need = {s: friction_needed(params, k, q0, contacts=n, sharing=s) for s in ("equal", "optimal")}
    out: dict[str, Any] = {"quasi_static": None, "normal_rel_error": None, "traction_total_rel_error": None,
                           "quasi_static_at_mujoco_split": None, "normal_rel_error_at_split": None}
    if qs is not None:
        out["quasi_static"] = {"sharing": "equal", "normal_N": list(qs.normal), "traction_N": list(qs.traction),
                               "traction_total_N": float(sum(qs.traction)), "unique": qs.unique,
                               "mu_needed_equal": need["equal"], "mu_needed_optimal": need["optimal"]}
    if qs is not None and at_rest:
        out["normal_rel_error"] = _floats(mod_N / np.array(qs.normal) - 1.0)
        out["traction_total_rel_error"] = float(mod_F.sum() / sum(qs.traction) - 1.0)
    if at_rest:
        at = quasi_static_at_split(params, k, q0, share)
        out["quasi_static_at_mujoco_split"] = at
        out["normal_rel_error_at_split"] = _floats(mod_N / np.array(at["normal_N"]) - 1.0)
    return out


def hold_mu_threshold(lo: float = 0.2, hi: float = DEFAULT_DESIGN_MU, tol: float = 0.01) -> dict:
    """The wall mu below which MuJoCo's robot slides on the design springs, bracketed to
    `tol` by bisection (holding is taken to be monotone in mu)."""
    holds = {}

    def test(mu: float) -> bool:
        holds[round(mu, 6)] = vertical_hold(mu)["holds"]
        return holds[round(mu, 6)]

    if not test(hi) or test(lo):
        return {"holds_at": None, "slides_at": None, "runs": holds}
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if test(mid) else (mid, hi)
    return {"holds_at": hi, "slides_at": lo, "runs": holds}


class ElbowGait:
    """The co-simulation host's gait (cosim.assembly.Gait) on the measured positions: a
    speed ramp; in the bend each module's tracks at (1 -/+ kappa D/2) of the crawl speed
    (inner / outer wall) and each fold hinge at the angle that puts its two submodules on
    their wall circle."""

    def __init__(self, sim: RobotSim, speed: float):
        self.sim, self.speed = sim, speed
        p = sim.spec.params
        self.ls, self.r = p.module_length / p.submodules, p.module_diameter / 2
        self.half_gap, self.half_D = (p.pipe_diameter - p.module_diameter) / 2, p.pipe_diameter / 2

    def crawl_speed(self, t: float) -> float:
        return 0.0 if t < GAIT_START else self.speed * min(1.0, (t - GAIT_START) / GAIT_RAMP)

    def _kappa(self, s_values) -> float:
        return float(np.mean([self.sim.pipe.curvature(s) for s in s_values]))

    def apply(self) -> None:
        sim, d = self.sim, self.sim.data
        v = self.crawl_speed(sim.time)
        s_wheel = np.array([sim.pipe.s_of(c) for c in sim.centres()])
        for i in range(3):
            sel = sim.sub_module == i
            s = s_wheel[sel]
            kappa = self._kappa([s.max() + self.ls / 2, s.mean(), s.min() - self.ls / 2])
            d.ctrl[sim.drive[sel]] = sim.side[sel] * v * (1.0 - kappa * sim.side[sel][0] * self.half_D) / self.r
        for a, j, side in zip(sim.fold_act, sim.fold_joint, sim.fold_side):
            s_h = sim.pipe.s_of(d.xanchor[j][:2])
            d.ctrl[a] = self.fold(self._kappa([s_h - self.ls / 2, s_h + self.ls / 2]), side)

    def fold(self, c: float, side: float) -> float:
        """cosim.assembly.Gait.folds: the chain runs backwards, so a left turn folds < 0."""
        if abs(c) < 1e-9:
            return 0.0
        radius = 1.0 / abs(c) - math.copysign(1.0, c) * side * self.half_gap
        return -math.copysign(1.0, c) * 2.0 * math.asin(min(1.0, self.ls / (2.0 * radius)))


def elbow_v2h(bend_radius: float, mu: float, params: RobotParams | None = None, *, speed: float = ELBOW_SPEED,
              margin: float | None = None, time_limit: float | None = None) -> dict:
    """Vertical-up to horizontal through a 90 deg elbow of inner-wall radius bend_radius,
    M1/M3 on the inner wall, the gait at `speed`. Passes when M1's leading end is `margin`
    (default: the robot's length, so that its trailing end has left the elbow) past the
    elbow's exit within `time_limit` (default 1.5x the time the travel needs); stalls when
    it stops advancing; invalid when a wheel sinks MAX_PENETRATION_M into a wall."""
    params = params or RobotParams()
    design = design_springs(params)
    length = straight_length(params)
    margin = length if margin is None else margin
    pipe = PipeLayout(params.pipe_diameter, bottom=-(ELBOW_GAP + length + 0.1), bend_radius=bend_radius,
                      exit_length=margin + length + 0.1)
    sim = RobotSim(robot_spec(params, design.stiffness, design.preload, mu, lead_y=-ELBOW_GAP, fold="servo"), pipe)
    s0, target = pipe.s_of(sim.lead0), pipe.elbow_length + margin
    limit = time_limit or GAIT_START + GAIT_RAMP + 1.5 * (target - s0) / speed
    outcome, trace = _drive(sim, ElbowGait(sim, speed), target, limit)
    return {"bend_radius_m": float(bend_radius), "mu": float(mu), "speed_m_s": float(speed),
            "outcome": outcome, "passed": outcome == "passed", "stalled": outcome == "stalled",
            "distance_m": trace["s"] - s0, "required_m": target - s0, "time_s": sim.time, "time_limit_s": float(limit),
            "lead_past_elbow_exit_m": trace["s"] - pipe.elbow_length, "max_fold_deg": math.degrees(trace["fold"]),
            "max_penetration_m": trace["depth"], "max_wheel_slip_m": float(np.abs(sim.wheel_slip()).max())}


def _drive(sim: RobotSim, gait: ElbowGait, target: float, limit: float) -> tuple[str, dict]:
    """Step the gait until M1's leading end reaches `target`, stalls, or time runs out."""
    lag = round(STALL_WINDOW / CONTROL_PERIOD)
    hist = [sim.pipe.s_of(sim.lead())]
    depth = fold = 0.0
    fold_q = sim.model.jnt_qposadr[sim.fold_joint]
    outcome = "time limit"
    while sim.time < limit:
        gait.apply()
        sim.step(CONTROL_PERIOD)
        hist.append(sim.pipe.s_of(sim.lead()))
        depth = max(depth, sim.penetration())
        fold = max(fold, float(np.abs(sim.data.qpos[fold_q]).max(initial=0.0)))
        if depth > MAX_PENETRATION_M:
            outcome = "invalid"
        elif hist[-1] >= target:
            outcome = "passed"
        elif sim.time > GAIT_START + GAIT_RAMP + STALL_WINDOW and \
                hist[-1] - hist[-1 - lag] < STALL_FRACTION * gait.speed * STALL_WINDOW:
            outcome = "stalled"
        if outcome != "time limit":
            break
    return outcome, {"s": float(hist[-1]), "depth": depth, "fold": fold}


ELBOW_CASES = ((0.06, 0.7), (0.06, 0.9), (0.09, 0.7), (0.09, 0.9))
HOLD_MUS = (DEFAULT_DESIGN_MU, 0.3)


def run_all(hold_mus=HOLD_MUS, elbow_cases=ELBOW_CASES, threshold: bool = True, fold_servo_hold: bool = True) -> dict:
    """The experiments of the cross-check as one JSON-ready record."""
    mj = require_mujoco()
    out = {"mujoco_version": mj.__version__, "design_mu": DEFAULT_DESIGN_MU,
           "vertical_hold": [vertical_hold(mu) for mu in hold_mus],
           "elbow_v2h": [elbow_v2h(rc, mu) for rc, mu in elbow_cases]}
    if fold_servo_hold:
        out["vertical_hold_fold_servo"] = vertical_hold(DEFAULT_DESIGN_MU, fold="servo")
    if threshold:
        out["hold_mu_threshold"] = hold_mu_threshold()
    return out
