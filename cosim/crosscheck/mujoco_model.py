"""The robot in MuJoCo, the model: a planar MJCF written from the project's own parameters
and the simulation around it (cosim.crosscheck.mujoco_check runs the experiments).

The chain M1 -J1- L1 -J2- M2 -J3- L2 -J4- M3 is written as MJCF from the project's own
parameters (cosim.design.RobotParams) and straight-pipe posture
(cosim.design.straight_posture), each module split into its submodules. Everything lies in
the x-y plane: the root body (submodule M1.1, its frame at M1's leading end) moves on two
slides and a hinge about z and every other joint is a hinge about z, so nothing can leave
the plane. Gravity is (0, -g, 0); the pipe frame is straight_posture's (x across the pipe,
M1/M3 on the wall x = 0, y up the pipe).

Modelling choices and why:
  - Every submodule carries a wheel of radius d/2 at its centre on a hinge, driven by a
    velocity actuator (the crawler track seen as a wheel touching the wall); a module's
    wheels are tied by joint equalities, its track being one belt. Only wheels collide,
    and only with walls: one contact per submodule, as in the project's models.
  - J1..J4 are hinge springs with `ref` = the posture's joint angle, so that MuJoCo's
    joint coordinate is the project's q (distal body angle minus proximal), and
    `springref` = q0: MuJoCo's spring force -k (q - springref) is then tau = k (q0 - q)
    (cosim.design.springs); tests/test_crosscheck_mujoco.py checks the sign on one hinge.
  - Fold hinges are welded for the straight-pipe statics (the quasi-static model holds
    them straight), or position servos with the co-simulation's SEA gains, limited to its
    torque limit, and the 35 deg stop (the elbow, where the gait folds them onto the wall
    circles).
  - The pipe is drawn with its first leg along +y; gravity is turned instead: down the
    first leg for a vertical-up-to-horizontal elbow, across it for horizontal-to-up.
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

import numpy as np

from cosim.assembly import fmu_default
from cosim.design import RobotParams, straight_posture
from cosim.design.geometry import Posture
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
# Wall boxes: half thickness, half depth out of the plane, tangent faces per radian of arc
# (a face lies within R (1/cos(0.5/40) - 1) = 5 um of a 60 mm arc).
WALL_HALF_THICKNESS = 0.005
WALL_HALF_DEPTH = 0.05
ARC_FACES_PER_RAD = 40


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
    inner_wall_radius: float = math.inf     # inner-wall radius Rc; inf: straight pipe
    exit_length: float = 0.0

    @property
    def centre_radius(self) -> float:
        return self.inner_wall_radius + self.diameter / 2

    @property
    def elbow_length(self) -> float:
        """Centre-line length of the elbow (0 in straight pipe), m."""
        return self.centre_radius * math.pi / 2 if math.isfinite(self.inner_wall_radius) else 0.0

    def s_of(self, p: np.ndarray) -> float:
        """Arc length of the centre line's point nearest to p."""
        x, y = float(p[0]), float(p[1])
        if not math.isfinite(self.inner_wall_radius) or y <= 0.0:
            return y
        rc = self.inner_wall_radius
        if x >= -rc:
            return self.centre_radius * min(max(math.atan2(y, x + rc), 0.0), math.pi / 2)
        return self.elbow_length + (-rc - x)

    def heading(self, s):
        """Centre-line direction angle at s (rad from +x): up the first leg, turning left
        through the elbow."""
        bent = math.isfinite(self.inner_wall_radius)
        turned = np.clip(s, 0.0, self.elbow_length) / self.centre_radius if bent else 0.0
        return math.pi / 2 + np.zeros(np.shape(s)) + turned

    def wall_faces(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Wall faces as (start, end, unit normal into the wall's solid side)."""
        D = self.diameter
        if not math.isfinite(self.inner_wall_radius):
            return [_face((0, self.bottom), (0, self.top), (-1, 0)),
                    _face((D, self.bottom), (D, self.top), (1, 0))]
        rc = self.inner_wall_radius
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
    world, wall friction, the fold hinges ("welded" or "servo") and gravity's direction."""

    params: RobotParams
    stiffness: tuple[float, ...]
    preload: tuple[float, ...]
    posture: Posture
    mu: float
    fold: str = "welded"
    gravity: tuple[float, float] = (0.0, -1.0)     # unit direction in the pipe's frame

    @property
    def lead_point(self) -> np.ndarray:
        """M1's leading end in the start posture."""
        ls = self.params.module_length / self.params.submodules
        return self.posture.body_com[0] - self.posture.body_axis[0] * ls / 2


def robot_spec(params: RobotParams, stiffness, preload, mu: float, lead_y: float,
               fold: str = "welded", gravity: tuple[float, float] = (0.0, -1.0)) -> RobotSpec:
    """The straight-pipe posture of the foldable robot with M1's leading end at (d/2, lead_y)."""
    if fold not in ("welded", "servo"):
        raise CrosscheckError(f"fold must be 'welded' or 'servo', got {fold!r}")
    post = straight_posture(params, params.submodules)
    off = np.array([0.0, lead_y])
    post = dataclasses.replace(post, body_com=post.body_com + off, joint_point=post.joint_point + off,
                               contact_point=post.contact_point + off, centre=post.centre + off)
    return RobotSpec(params, tuple(map(float, stiffness)), tuple(map(float, preload)), post, float(mu), fold,
                     (float(gravity[0]), float(gravity[1])))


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
        # the fold-hinge servos: the co-simulation's SEA position loops (its FMU's defaults), a
        # P loop with damping whose torque is limited as the SEA's is
        kp, kv = fmu_default("HingeSEA", "K_p_pos"), fmu_default("HingeSEA", "K_d_pos")
        tau = fmu_default("HingeSEA", "tau_max")
        ET.SubElement(actuators, "position", name=f"fold_{name}", joint=name, kp=_fmt([kp]), kv=_fmt([kv]),
                      forcerange=_fmt([-tau, tau]))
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


def _option(root: ET.Element, gravity: tuple[float, float]) -> None:
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=_fmt([TIMESTEP]), gravity=_fmt([*gravity, 0]),
                  integrator="implicitfast", cone="elliptic", noslip_iterations=str(NOSLIP_ITERATIONS))


def mjcf(spec: RobotSpec, pipe: PipeLayout) -> str:
    """The MJCF document of the robot in its pipe."""
    root = ET.Element("mujoco", model="cocrip_planar")
    _option(root, (spec.params.gravity * spec.gravity[0], spec.params.gravity * spec.gravity[1]))
    world = ET.SubElement(root, "worldbody")
    actuators = ET.Element("actuator")
    _walls(world, pipe, spec.mu)
    _robot_bodies(world, actuators, spec)
    root.append(actuators)
    _tracks(root, spec.posture)
    return ET.tostring(root, encoding="unicode")


def _tracks(root: ET.Element, post: Posture) -> None:
    """A module's track is one belt over its submodules: its wheels turn together (each
    relative to its own submodule, which is how the belt runs over a folded module)."""
    equality = ET.SubElement(root, "equality")
    names = [post.body_names[b] for b in post.contact_body]
    for module in sorted(set(post.contact_module)):
        wheels = [n for n, i in zip(names, post.contact_module) if i == module]
        for other in wheels[1:]:
            ET.SubElement(equality, "joint", joint1=f"wheel_{other}", joint2=f"wheel_{wheels[0]}",
                          polycoef="0 1 0 0 0", solref=_fmt(CONTACT_SOLREF))


def hinge_spring_mjcf(k: float, q0: float, q_ref: float, inertia: float) -> str:
    """One body on a spring hinge (spring_joint) about +z, no gravity: the sign check."""
    root = ET.Element("mujoco", model="spring_hinge")
    _option(root, (0.0, 0.0))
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


