"""Cost of one communication step of the robot alone: `python -m cosim.robot.bench`.

Prints microseconds per 1 ms step and the real-time factor for: the raw compiled block
call, RobotComponent.step, and a master-like step (set_inputs + step + get_outputs),
with and without refreshing the walls from a wall provider every step.
"""
from __future__ import annotations

import time

from cosim.design import RobotParams, vertical_design

from .component import RobotComponent
from .contact import StraightPipe
from .params import DynamicsParams
from .run import inputs_vector


def _time(fn, n: int) -> float:
    fn()
    best = float("inf")
    for _ in range(3):           # best of 3: the machine is shared
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def bench(kinds: str = "foldable", n: int = 3000, dyn: DynamicsParams | None = None) -> dict:
    params = RobotParams()
    comp = RobotComponent(vertical_design(params, mu=0.5), params, dyn, kinds=kinds)
    comp.setup(0)
    u = inputs_vector(comp, v_track=0.5)
    comp.set_inputs(u)
    pipe = StraightPipe(params.pipe_diameter, 0.7)
    h_ns = 1_000_000
    clock = [0]

    def step() -> None:
        comp.step(clock[0], h_ns)
        clock[0] += h_ns

    def master_step() -> None:
        comp.set_inputs(u)
        step()
        comp.get_outputs()

    def master_step_walls() -> None:
        comp.refresh_walls(pipe)
        master_step()

    res = {"raw_block_call": _time(lambda: comp._blk.call(1e-3), n), "step": _time(step, n),
           "set_inputs+step+get_outputs": _time(master_step, n),
           "... + refresh_walls": _time(master_step_walls, n // 3)}
    return {k: {"us_per_step": v * 1e6, "real_time_factor": 1e-3 / v} for k, v in res.items()}


def main() -> None:
    for kinds in ("foldable", "rigid"):
        size = "11 bodies, 13 DOF, 9" if kinds == "foldable" else "5 bodies, 7 DOF, 3"
        print(f"{kinds} modules ({size} contacts x 2 walls), 1 ms steps:")
        for k, v in bench(kinds).items():
            print(f"  {k:32s} {v['us_per_step']:7.2f} us/step   {v['real_time_factor']:7.1f} x real time")


if __name__ == "__main__":
    main()
