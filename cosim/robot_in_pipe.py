"""The robot model as a master component: its walls refreshed from the pipe network, its
physical invariants checked after every step, and its part in the stepping kernel."""
from __future__ import annotations

import numpy as np

from cosim.invariants import PipeInvariants
from cosim.master import Component, Port, kernel
from cosim.robot import RobotComponent
from cosim.robot.pipe_walls import NetworkWalls


class RobotInPipe(Component):
    """The robot model as a master component, its walls refreshed from the pipe network.

    Walls are exact lines/circles per segment, so they only need refreshing when a contact
    may have moved onto another segment: every `refresh_every` steps (never in a uniform
    straight pipe). After every step the physical invariants are checked
    (cosim.invariants): a robot outside its pipe ends the run as invalid."""

    def __init__(self, robot: RobotComponent, walls: NetworkWalls, refresh_every: int):
        super().__init__(robot.name, [Port(n, u) for n, u in robot.inputs], [Port(n, u) for n, u in robot.outputs])
        self.robot, self.walls, self.refresh_every = robot, walls, refresh_every
        self.invariants = PipeInvariants(robot, walls.net, robot.name)
        self._k = 0

    def setup(self, start_time_ns: int) -> None:
        self.robot.setup(start_time_ns)
        self._k = 0

    def set_inputs(self, values: np.ndarray) -> None:
        self.robot.set_inputs(values)

    def step(self, t_ns: int, h_ns: int) -> None:
        if self.refresh_every and self._k % self.refresh_every == 0:
            self.robot.refresh_walls(self.walls)
        self._k += 1
        self.robot.step(t_ns, h_ns)
        self.invariants.check(t_ns + h_ns)

    def get_outputs(self) -> np.ndarray:
        return self.robot.get_outputs()

    def get_state(self, reuse=None):
        return (self.robot.get_state(), self._k)

    def set_state(self, state) -> None:
        self.robot.set_state(state[0])
        self._k = state[1]

    def terminate(self) -> None:
        self.robot.terminate()

    def kernel_stage(self) -> _KernelStage | None:
        """The robot in the stepping kernel: its compiled blocks, the invariants' screen;
        None with the casadi backend."""
        ctx = self.robot.kernel_context()
        if ctx is None:
            return None
        self.invariants.screen(ctx)
        ctx.refresh_every = self.refresh_every
        walls = self.walls.kernel_context(*self.robot.wall_buffers()) if self.refresh_every else None
        if walls is not None:       # else Python refreshes them (kernel.WALLS)
            ctx.walls = walls
        return _KernelStage(self, ctx)


class _KernelStage(kernel.Stage):
    kind = kernel.ROBOT

    def __init__(self, owner: RobotInPipe, ctx: kernel.RobotContext):
        self.owner = owner
        self.ctx: kernel.RobotContext = ctx

    def push(self) -> None:
        self.owner.robot.kernel_push(self.ctx)
        self.ctx.k = self.owner._k
        if self.ctx.walls.fn:
            self.owner.walls.kernel_push(self.ctx.walls)

    def pull(self) -> None:
        self.owner.robot.kernel_pull(self.ctx)
        self.owner._k = self.ctx.k
        if self.ctx.walls.fn:
            self.owner.walls.kernel_pull(self.ctx.walls)

    def handle(self, code: int, t_ns: int, end_ns: int) -> None:
        if code == kernel.WALLS:
            self.owner.robot.refresh_walls(self.owner.walls)
        elif code == kernel.INVARIANTS:
            self.owner.invariants.check(end_ns)
        else:
            super().handle(code, t_ns, end_ns)

    def failure(self, k) -> Exception:
        return self.owner.robot.block_error()
