"""Bodies, joints, contacts and port names of the planar robot; packing of numeric vectors.

Chain (cosim.design conventions):

    M1 (M1.1..M1.n) -J1- L1 -J2- M2 (M2.1..M2.n) -J3- L2 -J4- M3 (M3.1..M3.n)

A rigid module is one body, a foldable one n = RobotParams.submodules bodies joined by
n - 1 fold hinges (M1.H1, M1.H2, ...). Every body b has a proximal joint point P_b and
its axis e_b = (cos th_b, sin th_b) points along the chain (from the M1 end towards the
M3 end), so P_{b+1} = P_b + len_b e_b. Joint angle q_j = th_{j+1} - th_j (distal minus
proximal), counter-clockwise positive.

Generalized coordinates (minimal, no constraints, no drift): the reference point
P_0 = the leading end of M1 (x, y), then the absolute angle of every body.

Inertias: a submodule (or rigid module) is a solid cylinder of diameter d and length
len: I = m (len^2/12 + d^2/16) about its centre; a link is a uniform rod, I = m L^2/12.
The module mass is split equally over its submodules.

Walls: every contact has two wall slots, 'own' (the wall the module clamps against in the
zig-zag: M1 and M3 on the left wall as seen in the travel direction, M2 on the right)
and 'opp' (the opposite wall).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.design import Posture, RobotParams

from .params import DynamicsParams, Springs, check_geometry, check_kinds

WALL_FIELDS = ("px", "py", "nx", "ny", "tx", "ty", "kappa", "mu")
WALL_SLOTS = ("own", "opp")
FRAME_FIELDS = ("ox", "oy", "ax", "ay", "s0")
SIDES = ("left", "right")


@dataclass(frozen=True, eq=False)
class Layout:
    """Structure of the model: what is baked into the generated code (plus substeps)."""

    kinds: tuple[str, str, str]
    submodules: int                     # bodies of a foldable module
    rigid_contacts: int                 # omniball contacts of a rigid module
    submodule_contacts: int             # contacts of each submodule of a foldable module
    substeps: int                       # substeps per compiled block
    body_names: tuple[str, ...]
    body_module: tuple[int, ...]        # module index, -1 for links
    joint_names: tuple[str, ...]        # J1..J4 and M1.H1 ... in chain order
    joint_module: tuple[int, ...]       # module of a hinge, -1 for a spring joint
    contact_names: tuple[str, ...]
    contact_body: tuple[int, ...]
    contact_frac: tuple[float, ...]     # position along the body, fraction of its length
    contact_module: tuple[int, ...]

    @classmethod
    def build(cls, kinds: object = "foldable", submodules: int = 3, rigid_contacts: int = 1,
              substeps: int = 10, submodule_contacts: int = 1) -> Layout:
        ks = check_kinds(kinds)
        names: list[str] = []
        jnames: list[str] = []
        cnames: list[str] = []
        bmod: list[int] = []
        jmod: list[int] = []
        cbody: list[int] = []
        cmod: list[int] = []
        cfrac: list[float] = []
        for i, kind in enumerate(ks):
            nb = submodules if kind == "foldable" else 1
            for s in range(nb):
                b = len(names)
                names.append(f"M{i + 1}.{s + 1}" if kind == "foldable" else f"M{i + 1}")
                bmod.append(i)
                for k in range(submodule_contacts if kind == "foldable" else 0):
                    cnames.append(names[-1] if submodule_contacts == 1 else f"{names[-1]}.c{k + 1}")
                    cbody.append(b)
                    cfrac.append((k + 0.5) / submodule_contacts)
                    cmod.append(i)
                if s < nb - 1:
                    jnames.append(f"M{i + 1}.H{s + 1}")
                    jmod.append(i)
            if kind == "rigid":
                for k in range(rigid_contacts):
                    cnames.append(f"M{i + 1}" if rigid_contacts == 1 else f"M{i + 1}.c{k + 1}")
                    cbody.append(len(names) - 1)
                    cfrac.append((k + 0.5) / rigid_contacts)
                    cmod.append(i)
            if i < 2:
                jnames.append(f"J{2 * i + 1}")
                jmod.append(-1)
                names.append(f"L{i + 1}")
                bmod.append(-1)
                jnames.append(f"J{2 * i + 2}")
                jmod.append(-1)
        return cls(kinds=ks, submodules=int(submodules), rigid_contacts=int(rigid_contacts),
                   submodule_contacts=int(submodule_contacts), substeps=int(substeps), body_names=tuple(names),
                   body_module=tuple(bmod),
                   joint_names=tuple(jnames), joint_module=tuple(jmod),
                   contact_names=tuple(cnames), contact_body=tuple(cbody),
                   contact_frac=tuple(cfrac), contact_module=tuple(cmod))

    # sizes -----------------------------------------------------------------------------
    @property
    def nb(self) -> int:
        return len(self.body_names)

    @property
    def nq(self) -> int:
        return 2 + self.nb

    @property
    def nc(self) -> int:
        return len(self.contact_names)

    @property
    def nx(self) -> int:
        """State: q, dq, bristle deflection per contact and wall, previous roll speeds."""
        return 2 * self.nq + 2 * self.nc + 3

    @property
    def spring_joints(self) -> tuple[int, ...]:
        return tuple(j for j, m in enumerate(self.joint_module) if m < 0)

    @property
    def hinge_joints(self) -> tuple[int, ...]:
        return tuple(j for j, m in enumerate(self.joint_module) if m >= 0)

    @property
    def nh(self) -> int:
        return len(self.hinge_joints)

    @property
    def contact_side(self) -> tuple[int, ...]:
        """+1: the contact's own wall is the left wall (M1, M3), -1: the right wall (M2)."""
        return tuple(1 if m != 1 else -1 for m in self.contact_module)

    @property
    def key(self) -> dict:
        return {"kinds": list(self.kinds), "submodules": self.submodules,
                "rigid_contacts": self.rigid_contacts, "submodule_contacts": self.submodule_contacts,
                "substeps": self.substeps}

    # ports -----------------------------------------------------------------------------
    def hinge_names(self) -> list[str]:
        return [self.joint_names[j] for j in self.hinge_joints]

    def inputs(self) -> list[tuple[str, str]]:
        """Component inputs, grouped by module: drives, hinges, roll."""
        out: list[tuple[str, str]] = []
        for i in range(3):
            m = f"M{i + 1}"
            out += [(f"{m}.{side}.v_track", "m/s") for side in SIDES]
            out += [(f"{self.joint_names[j]}.tau_hinge", "N.m") for j in self.hinge_joints
                    if self.joint_module[j] == i]
            out += [(f"{m}.roll.phi", "rad"), (f"{m}.roll.w", "rad/s")]
        return out

    def input_index(self) -> dict[str, np.ndarray]:
        """Positions in the input vector: drive (3, 2), hinge (nh,), phi (3,), w (3,)."""
        names = [n for n, _ in self.inputs()]
        pos = {n: k for k, n in enumerate(names)}
        return {
            "drive": np.array([[pos[f"M{i + 1}.{s}.v_track"] for s in SIDES] for i in range(3)]),
            "hinge": np.array([pos[f"{h}.tau_hinge"] for h in self.hinge_names()], dtype=int),
            "phi": np.array([pos[f"M{i + 1}.roll.phi"] for i in range(3)]),
            "w": np.array([pos[f"M{i + 1}.roll.w"] for i in range(3)]),
        }

    def outputs(self) -> list[tuple[str, str]]:
        """Component outputs: actuator loads first, then diagnostics (see component.py)."""
        out: list[tuple[str, str]] = []
        for i in range(3):
            m = f"M{i + 1}"
            out += [(f"{m}.{side}.tau_load", "N.m") for side in SIDES]
            for j in self.hinge_joints:
                if self.joint_module[j] == i:
                    out += [(f"{self.joint_names[j]}.q", "rad"),
                            (f"{self.joint_names[j]}.dq", "rad/s")]
            out.append((f"{m}.roll.tau_load", "N.m"))
        out += [("ref.x", "m"), ("ref.y", "m"), ("ref.vx", "m/s"), ("ref.vy", "m/s"),
                ("ref.s", "m"), ("ref.v", "m/s")]
        for c in self.contact_names:
            for w in WALL_SLOTS:
                out += [(f"{c}.{w}.N", "N"), (f"{c}.{w}.F", "N"), (f"{c}.{w}.slide", "1"),
                        (f"{c}.{w}.clearance", "m"), (f"{c}.{w}.v_slip", "m/s")]
        for j in self.spring_joints:
            out += [(f"{self.joint_names[j]}.q", "rad"), (f"{self.joint_names[j]}.tau", "N.m")]
        return out

    @property
    def nu(self) -> int:
        return len(self.inputs())

    @property
    def ny(self) -> int:
        return len(self.outputs())

    @property
    def nw(self) -> int:
        return 2 * self.nc * len(WALL_FIELDS) + len(FRAME_FIELDS)

    # state layout -------------------------------------------------------------------------
    def state_slices(self) -> dict[str, slice]:
        nq, nc = self.nq, self.nc
        return {"q": slice(0, nq), "v": slice(nq, 2 * nq), "z": slice(2 * nq, 2 * nq + 2 * nc),
                "wprev": slice(2 * nq + 2 * nc, 2 * nq + 2 * nc + 3)}


class VectorLayout:
    """Named blocks of a flat float vector (sizes fixed by the Layout)."""

    def __init__(self, blocks: list[tuple[str, int]]):
        self.slices: dict[str, slice] = {}
        k = 0
        for name, n in blocks:
            self.slices[name] = slice(k, k + n)
            k += n
        self.size = k

    def pack(self, values: dict[str, object]) -> np.ndarray:
        out = np.zeros(self.size)
        for name, sl in self.slices.items():
            out[sl] = np.ravel(np.asarray(values[name], dtype=float))
        return out


def param_layout(layout: Layout) -> VectorLayout:
    nb, nc, nh = layout.nb, layout.nc, layout.nh
    return VectorLayout([
        ("mass", nb), ("length", nb), ("inertia", nb), ("S", nb), ("C", nb * (nb + 1) // 2),
        ("offset", nc), ("radius", 1), ("sprocket", 1), ("gravity", 2),
        ("k_spring", 4), ("q0", 4), ("c_spring", 4), ("c_hinge", nh),
        ("k_hold", 1), ("c_hold", 1), ("k_couple", 1), ("c_couple", 1),
        ("k_mis", 1), ("c_mis", 1), ("q_stop", 1), ("k_stop", 1), ("c_stop", 1),
        ("k_n", 1), ("c_n", 1), ("depth", 1), ("k_b", 1), ("c_b", 1),
        ("roll_inertia", 3), ("c_roll", 1), ("e_rr", 1), ("w_eps", 1),
    ])


def upper_index(nb: int) -> np.ndarray:
    """Index of C[j, k] (j <= k) in the packed upper triangle, row by row."""
    idx = -np.ones((nb, nb), dtype=int)
    k = 0
    for j in range(nb):
        for i in range(j, nb):
            idx[j, i] = idx[i, j] = k
            k += 1
    return idx


def body_tables(layout: Layout, robot: RobotParams) -> dict[str, np.ndarray]:
    """Mass, length and central inertia of every body (Table I, see module docstring)."""
    d = robot.module_diameter
    mass, length, inertia = [], [], []
    for m in layout.body_module:
        if m < 0:
            mb, lb = robot.link_mass, robot.link_length
            ib = mb * lb ** 2 / 12
        else:
            n = layout.submodules if layout.kinds[m] == "foldable" else 1
            mb, lb = robot.module_mass / n, robot.module_length / n
            ib = mb * (lb ** 2 / 12 + d ** 2 / 16)
        mass.append(mb)
        length.append(lb)
        inertia.append(ib)
    return {"mass": np.array(mass), "length": np.array(length), "inertia": np.array(inertia)}


def mass_coefficients(mass: np.ndarray, length: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Constant factors of the mass matrix in absolute angles.

    d(com_b)/d(th_j) = a_bj perp(e_j) with a_bj = len_j (j < b), len_b / 2 (j = b), 0.
    S_j = sum_b m_b a_bj (coupling with the reference point), C_jk = sum_b m_b a_bj a_bk
    (M_th_j th_k = C_jk cos(th_j - th_k) + I_j delta_jk).
    """
    nb = len(mass)
    a = np.zeros((nb, nb))
    for b in range(nb):
        a[b, :b] = length[:b]
        a[b, b] = length[b] / 2
    S = mass @ a
    C = a.T @ (mass[:, None] * a)
    return S, C


def param_vector(layout: Layout, robot: RobotParams, dyn: DynamicsParams,
                 springs: Springs) -> np.ndarray:
    """Numeric inputs of the compiled model (validated)."""
    check_geometry(robot)
    tab = body_tables(layout, robot)
    S, C = mass_coefficients(tab["mass"], tab["length"])
    iu = upper_index(layout.nb)
    packed = np.zeros(layout.nb * (layout.nb + 1) // 2)
    for j in range(layout.nb):
        for k in range(j, layout.nb):
            packed[iu[j, k]] = C[j, k]
    offset = [tab["length"][b] * f for b, f in zip(layout.contact_body, layout.contact_frac)]
    roll_i = (robot.module_mass * robot.module_diameter ** 2 / 8 if dyn.roll_inertia is None
              else dyn.roll_inertia)
    g = robot.gravity * np.asarray(dyn.gravity_direction, dtype=float)
    return param_layout(layout).pack({
        "mass": tab["mass"], "length": tab["length"], "inertia": tab["inertia"], "S": S,
        "C": packed, "offset": offset, "radius": robot.module_diameter / 2,
        "sprocket": robot.sprocket_radius, "gravity": g,
        "k_spring": springs.stiffness, "q0": springs.preload,
        "c_spring": [dyn.joint_damping] * 4, "c_hinge": [dyn.hinge_damping] * layout.nh,
        "k_hold": dyn.hinge_hold_stiffness, "c_hold": dyn.hinge_hold_damping,
        "k_couple": dyn.hinge_coupling_stiffness, "c_couple": dyn.hinge_coupling_damping,
        "k_mis": dyn.misalign_stiffness, "c_mis": dyn.misalign_damping,
        "q_stop": robot.hinge_limit, "k_stop": dyn.hinge_stop_stiffness, "c_stop": dyn.hinge_stop_damping,
        "k_n": dyn.contact_stiffness, "c_n": dyn.contact_damping, "depth": dyn.damping_depth,
        "k_b": dyn.bristle_stiffness, "c_b": dyn.bristle_damping,
        "roll_inertia": [roll_i] * 3, "c_roll": dyn.roll_damping,
        "e_rr": dyn.rolling_resistance, "w_eps": dyn.roll_speed_eps,
    })


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def coordinates_from_posture(layout: Layout, robot: RobotParams, posture: Posture) -> np.ndarray:
    """Generalized coordinates q (reference point, body angles) of a cosim.design posture.

    The posture's bodies map one-to-one where the counts agree; a module the posture
    models as one body gives all its submodules that angle; a rigid module whose posture
    has several submodules takes their mean direction (exact for straight postures).
    Angles are unwrapped along the chain so that every joint angle lies in (-pi, pi].
    """
    pmod = list(posture.body_module)
    p_len = []
    for m in pmod:
        n_post = sum(1 for k in pmod if k == m) if m >= 0 else 1
        p_len.append(robot.link_length if m < 0 else robot.module_length / n_post)
    ang = np.arctan2(posture.body_axis[:, 1], posture.body_axis[:, 0])
    groups: list[list[int]] = []     # posture bodies per chain item (M1, L1, M2, L2, M3)
    for k, m in enumerate(pmod):
        if groups and m >= 0 and pmod[groups[-1][0]] == m:
            groups[-1].append(k)
        else:
            groups.append([k])
    theta: list[float] = []
    gi = 0
    b = 0
    while b < layout.nb:
        m = layout.body_module[b]
        grp = groups[gi]
        if m < 0:
            theta.append(float(ang[grp[0]]))
            b += 1
        else:
            nmine = sum(1 for mm in layout.body_module if mm == m)
            if len(grp) == nmine:
                theta += [float(ang[k]) for k in grp]
            elif nmine == 1:
                ax = posture.body_axis[grp].sum(axis=0)
                theta.append(math.atan2(ax[1], ax[0]))
            elif len(grp) == 1:
                theta += [float(ang[grp[0]])] * nmine
            else:
                raise ValueError(f"posture has {len(grp)} submodules in module M{m + 1}, "
                                 f"the model {nmine}")
            b += nmine
        gi += 1
    for k in range(1, len(theta)):       # continuous angles: joint angles in (-pi, pi]
        theta[k] = theta[k - 1] + _wrap(theta[k] - theta[k - 1])
    first = 0
    p0 = posture.body_com[first] - p_len[first] / 2 * posture.body_axis[first]
    return np.concatenate([p0, theta])
