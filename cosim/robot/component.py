"""RobotComponent: the planar robot-in-pipe model as a co-simulation component.

Ports (exact names in `inputs` / `outputs`, see bodies.Layout.inputs/outputs):
  inputs  per module Mi: Mi.left.v_track, Mi.right.v_track (m/s, DriveMotor outputs),
          Mi.Hk.tau_hinge (N.m, HingeSEA outputs; foldable modules only),
          Mi.roll.phi (rad), Mi.roll.w (rad/s) (RollMotor outputs)
  outputs per module: Mi.left.tau_load, Mi.right.tau_load (N.m, to the DriveMotors),
          Mi.Hk.q (rad), Mi.Hk.dq (rad/s) (to the HingeSEAs), Mi.roll.tau_load (N.m);
          diagnostics: ref.x, ref.y, ref.vx, ref.vy (leading end of M1, m, m/s), ref.s,
          ref.v (along the pipe frame set with the walls), per contact C and wall slot
          own/opp: C.own.N (N), C.own.F (N, along the wall tangent = travel direction),
          C.own.slide (fraction of the step's substeps with a saturated bristle, 0..1),
          C.own.clearance (ball surface to wall, m; < 0 is penetration), C.own.v_slip
          (gross slip velocity of the track surface on the wall along the tangent, m/s:
          the plastic part of the bristle motion, zero in stick), and per spring
          joint Jk.q (rad), Jk.tau (N.m, k (q0 - q), on the distal body).
Time is integer nanoseconds; a step of h_ns runs ceil(h / (substeps * substep)) compiled
blocks of `substeps` equal substeps each.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cosim.design import Posture, RobotParams, straight_posture
from cosim.master import kernel

from .bodies import Layout, coordinates_from_posture, param_layout, param_vector
from .compiled import CasadiBlock, CompiledBlock
from .contact import StraightPipe, WallProvider, check_walls, frame_array
from .errors import CompileError, RobotInputError, RobotParameterError
from .params import DynamicsParams, Springs, check_geometry


class RobotComponent:
    """Planar multibody robot in a pipe (see cosim/robot/dynamics.py for the model)."""

    def __init__(self, springs: Springs | object, robot: RobotParams | None = None,
                 dynamics: DynamicsParams | None = None, *, kinds: object = "foldable",
                 name: str = "robot", backend: str = "c", posture: Posture | None = None,
                 walls: WallProvider | None = None, build_dir: Path | None = None):
        """springs: Springs, or a cosim.design VerticalDesign (stiffness and preload).

        kinds: 'rigid' | 'foldable', or one per module. posture: initial posture (default
        cosim.design.straight_posture); walls: initial wall provider (default a straight
        pipe of the robot's pipe diameter and mu 0.7 in the posture's frame).
        backend: 'c' (compiled, fast) or 'casadi' (reference evaluation, slow).
        """
        self.robot = RobotParams() if robot is None else robot
        self.dyn = DynamicsParams() if dynamics is None else dynamics
        check_geometry(self.robot)
        self.springs = springs if isinstance(springs, Springs) else Springs.from_design(springs)
        self.name = name
        self.layout = Layout.build(kinds, self.robot.submodules, self.dyn.rigid_contacts,
                                   self.dyn.substeps, self.dyn.submodule_contacts)
        lay = self.layout
        if backend == "c":
            self._blk: CompiledBlock | CasadiBlock = CompiledBlock(lay, build_dir)
        elif backend == "casadi":
            self._blk = CasadiBlock(lay)
        else:
            raise RobotParameterError(f"backend must be 'c' or 'casadi', got {backend!r}")
        self.inputs = lay.inputs()
        self.outputs = lay.outputs()
        self.input_names = [n for n, _ in self.inputs]
        self.output_names = [n for n, _ in self.outputs]
        self._out_index = {n: k for k, n in enumerate(self.output_names)}
        self._nu = len(self.inputs)
        self._blk.p[:] = param_vector(lay, self.robot, self.dyn, self.springs)
        self._lengths = self._blk.p[param_layout(lay).slices["length"]].copy()
        self._posture = posture
        self._provider = walls
        self._sides = np.array(lay.contact_side)
        self._neg_sides = -self._sides
        nfr = 2 * lay.nc * 8
        self._walls_view = self._blk.walls[:nfr].reshape(lay.nc, 2, 8)
        self._t_ns = 0
        self._h_block_max = self.dyn.substeps * self.dyn.substep
        self._y_acc = np.zeros(lay.ny)
        # averaged over the blocks of a long step (loads and forces); the rest are end values
        self._mean = np.array([n.endswith((".tau_load", ".N", ".F", ".slide", ".v_slip")) for n in self.output_names],
                              dtype=np.uint8)
        self.reset()

    # setup ----------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """Quasi-static posture (zero velocity, relaxed bristles), as a state vector."""
        post = self._posture if self._posture is not None else straight_posture(
            self.robot, self.robot.submodules if "foldable" in self.layout.kinds else 1)
        x = np.zeros(self.layout.nx)
        x[self.layout.state_slices()["q"]] = coordinates_from_posture(self.layout, self.robot,
                                                                      post)
        return x

    def reset(self) -> None:
        self._blk.state[:] = self.initial_state()
        self._blk.u[:] = 0.0
        self._blk.evaluate(0.0)          # contact centres of the initial state
        if self._provider is None:
            self._provider = StraightPipe(self.robot.pipe_diameter, 0.7)
        self.refresh_walls(self._provider, check=True)

    def setup(self, start_time_ns: int) -> None:
        self._t_ns = int(start_time_ns)
        self._blk.evaluate(0.0)

    def terminate(self) -> None:
        pass

    # parameters -----------------------------------------------------------------------
    def set_parameters(self, *, springs: Springs | None = None,
                       dynamics: DynamicsParams | None = None,
                       robot: RobotParams | None = None) -> None:
        """Change numeric parameters without recompiling (structure must stay the same)."""
        robot = self.robot if robot is None else robot
        dyn = self.dyn if dynamics is None else dynamics
        structure = ("substeps", "rigid_contacts", "submodule_contacts")
        if any(getattr(dyn, k) != getattr(self.dyn, k) for k in structure) \
                or robot.submodules != self.robot.submodules:
            raise RobotParameterError("substeps, rigid_contacts, submodule_contacts and submodules are structural: "
                                      "create a new RobotComponent to change them")
        check_geometry(robot)
        springs = self.springs if springs is None else springs
        self._blk.p[:] = param_vector(self.layout, robot, dyn, springs)
        self._lengths[:] = self._blk.p[param_layout(self.layout).slices["length"]]
        self.robot, self.dyn, self.springs = robot, dyn, springs
        self._h_block_max = dyn.substeps * dyn.substep

    # walls ----------------------------------------------------------------------------
    def set_walls(self, walls: np.ndarray, frame: object | None = None) -> None:
        """Local wall primitives: array (nc, 2, 8), slot 0 = own wall, 1 = opposite.

        Rows [px py nx ny tx ty kappa mu] (contact.py). frame = [ox oy ax ay s0] for the
        diagnostics ref.s, ref.v (a point of the pipe axis, its unit direction, its arc
        length); None keeps the current one.
        """
        w = check_walls(walls, self.layout.nc)
        nfr = 2 * self.layout.nc * w.shape[2]
        self._blk.walls[:nfr] = w.ravel()
        if frame is not None:
            self._blk.walls[nfr:] = frame_array(frame)

    def refresh_walls(self, provider: WallProvider, *, check: bool = False) -> None:
        """Query a wall provider at the current contact centres and set the walls.

        The provider is trusted (no validation, the per-step path) unless check=True.
        """
        c = self._blk.centres.reshape(-1, 2)
        nc = self.layout.nc
        w = self._walls_view
        w[:, 0] = provider.local_walls(c, self._sides)
        w[:, 1] = provider.local_walls(c, self._neg_sides)
        if check:
            check_walls(w, nc)
        self._blk.walls[2 * nc * w.shape[2]:] = provider.frame(self._blk.state[:2])
        self._provider = provider

    def contact_sides(self) -> np.ndarray:
        """+1 where the contact's own wall is the left wall (travel direction), else -1."""
        return self._sides.copy()

    def contact_centres(self) -> np.ndarray:
        """Ball centres (nc, 2), m, at the current state (for the pipe queries)."""
        return self._blk.centres.reshape(-1, 2).copy()

    def reference_point(self) -> np.ndarray:
        return self._blk.state[:2].copy()

    # co-simulation ----------------------------------------------------------------------
    def set_inputs(self, values: np.ndarray) -> None:
        v = np.asarray(values, dtype=float)
        if v.shape != (self._nu,):
            raise RobotInputError(f"{self.name}: expected {self._nu} inputs "
                                  f"({', '.join(self.input_names)}), got shape {v.shape}")
        np.copyto(self._blk.u, v)

    def step(self, t_ns: int, h_ns: int) -> None:
        """Advance from t_ns by h_ns (> 0): ceil(h / block) compiled blocks."""
        h = h_ns * 1e-9
        if h_ns <= 0:
            raise RobotInputError(f"{self.name}: step size must be > 0 ns, got {h_ns}")
        n = max(1, math.ceil(h / self._h_block_max - 1e-9))
        if n == 1:
            self._blk.call(h)
        else:
            acc = self._y_acc
            acc[:] = 0.0
            for _ in range(n):
                self._blk.call(h / n)
                acc += self._blk.y
            # Means for loads and forces; end values for kinematics (the last block's).
            self._merge_outputs(acc / n)
        self._t_ns = int(t_ns) + int(h_ns)

    def _merge_outputs(self, mean: np.ndarray) -> None:
        np.copyto(self._blk.y, mean, where=self._mean.view(bool))

    # the stepping kernel (cosim.master.kernel) ----------------------------------------
    def kernel_context(self) -> kernel.RobotContext | None:
        """The compiled block's part of the kernel's robot context (None: casadi backend)."""
        if not isinstance(self._blk, CompiledBlock):
            return None
        ctx = kernel.RobotContext()
        self._blk.kernel_fields(ctx)
        ctx.acc, ctx.mean = self._y_acc.ctypes.data, self._mean.ctypes.data
        ctx.nu, ctx.ny = self._nu, self.layout.ny
        ctx.lengths, ctx.n_bodies = self._lengths.ctypes.data, self._lengths.size
        return ctx

    def wall_buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a refresh of the walls reads and writes: the contact centres (nc, 2), the
        contacts' sides (+1: the own wall is the left one) and the block's walls array."""
        return self._blk.centres.reshape(-1, 2), self._sides, self._blk.walls

    def kernel_push(self, ctx: kernel.RobotContext) -> None:
        assert isinstance(self._blk, CompiledBlock)   # a kernel context is made for it only
        ctx.cur, ctx.t_ns, ctx.h_block_max = self._blk._cur, self._t_ns, self._h_block_max

    def kernel_pull(self, ctx: kernel.RobotContext) -> None:
        assert isinstance(self._blk, CompiledBlock)
        self._blk._cur, self._t_ns = ctx.cur, ctx.t_ns

    def block_error(self) -> Exception:
        """What a block that failed in the kernel raises in Python."""
        where = self._blk.path.name if isinstance(self._blk, CompiledBlock) else "robot block"
        return CompileError(f"{where}: the robot block returned an error")

    def get_outputs(self) -> np.ndarray:
        return self._blk.y.copy()

    def output(self, name: str) -> float:
        return float(self._blk.y[self._out_index[name]])

    def output_index(self, name: str) -> int:
        return self._out_index[name]

    def get_state(self) -> dict:
        """A copy of everything a rollback must restore."""
        return {"x": self._blk.state.copy(), "u": self._blk.u.copy(),
                "walls": self._blk.walls.copy(), "y": self._blk.y.copy(), "t_ns": self._t_ns}

    def set_state(self, state: dict) -> None:
        x = np.asarray(state["x"], dtype=float)
        if x.shape != (self.layout.nx,):
            raise RobotInputError(f"{self.name}: state has shape {x.shape}, "
                                  f"expected ({self.layout.nx},)")
        self._blk.state[:] = x
        self._blk.u[:] = state["u"]
        self._blk.walls[:] = state["walls"]
        self._blk.y[:] = state["y"]
        self._t_ns = int(state["t_ns"])

    # diagnostics ------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        return self._blk.state.copy()

    def energy(self) -> dict[str, float]:
        """Kinetic and potential energies (J) at the current state (casadi evaluation)."""
        from .dynamics import energy_function

        if not hasattr(self, "_energy_fn"):
            self._energy_fn = energy_function(self.layout)
        e = np.asarray(self._energy_fn(self._blk.state, self._blk.u, self._blk.walls,
                                       self._blk.p)).ravel()
        keys = ("kinetic", "gravity", "springs", "contact", "bristle", "hinge")
        out = dict(zip(keys, map(float, e)))
        out["total"] = float(e.sum())
        return out

    def body_poses(self) -> dict[str, object]:
        """Snapshot for plotting: per body its joint end points and angle; ball centres."""
        lay = self.layout
        x = self._blk.state
        q = x[lay.state_slices()["q"]]
        p = self._blk.p
        pl = param_layout(lay)
        length = p[pl.slices["length"]]
        offset = p[pl.slices["offset"]]
        th = q[2:]
        e = np.c_[np.cos(th), np.sin(th)]
        starts = q[:2] + np.vstack([np.zeros(2), np.cumsum(length[:-1, None] * e[:-1], axis=0)])
        ends = starts + length[:, None] * e
        cb = np.asarray(lay.contact_body)
        contacts = starts[cb] + offset[:, None] * e[cb]
        return {"names": lay.body_names, "start": starts, "end": ends, "angle": th.copy(),
                "contact_names": lay.contact_names, "contacts": contacts,
                "radius": self.robot.module_diameter / 2}

    def chain_ends(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The two ends of the body chain at the current state (m): M1's leading end (the
        reference point) and the last module's trailing end."""
        x = self._blk.state
        th = x[2:self.layout.nq]
        lead = (float(x[0]), float(x[1]))
        return lead, (lead[0] + float(self._lengths @ np.cos(th)), lead[1] + float(self._lengths @ np.sin(th)))

    def reference_xy(self) -> tuple[float, float]:
        """M1's leading end (the reference point) at the current state, m."""
        x = self._blk.state
        return float(x[0]), float(x[1])

    @property
    def last_outputs(self) -> np.ndarray:
        """The outputs of the last step, without a copy (read them, do not write): one array
        the robot fills in place at every step."""
        return self._blk.y

    def joint_angles(self) -> np.ndarray:
        th = self._blk.state[2:self.layout.nq]
        return np.diff(th)

    @property
    def time_ns(self) -> int:
        return self._t_ns
