"""The numbers the loops must meet, taken from the quasi-static design and the gait.

Every field says where it comes from (`sources`), so that a requirement quoting it can
name its origin. SI units, radians.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from cosim.assembly import HOST_PERIOD_NS
from cosim.design import RobotParams, bend_sweep, vertical_design
from cosim.design.params import DEFAULT_DESIGN_MU, DEFAULT_INNER_WALL_RADIUS, DEFAULT_SHARING
from cosim.scenario import GaitTable


@dataclass(frozen=True)
class DesignPoint:
    pipe_diameter: float            # m
    mu: float
    inner_wall_radius: float              # inner-wall radius of the bend, m
    drive_torque: float             # largest drive torque the climb needs, N m at the sprocket
    drive_module: str               # the module that needs it
    hinge_torques: tuple[float, ...]  # per fold hinge, largest |torque| over straight and bend, N m
    hinge_angles: tuple[float, ...]   # per fold hinge, fold angle in the bend, rad
    crawl_speed: float              # m/s
    ramp_time: float                # s, speed ramp of the gait
    fold_time: float                # s, time a hinge takes to fold when it enters a bend
    host_period: float              # s, host (CiA 402 SYNC) period
    sources: dict[str, str]

    @property
    def can_delay(self) -> float:
        """Setpoint-to-drive delay of the bus: one period (a setpoint computed at t takes
        effect at the next SYNC) plus half a period for the zero-order hold."""
        return 1.5 * self.host_period

    @property
    def worst_hinge(self) -> int:
        return int(np.argmax(self.hinge_torques))

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["can_delay"] = self.can_delay
        return d


def design_point(pipe_diameter: float | None = None, mu: float | None = None,
                 inner_wall_radius: float = DEFAULT_INNER_WALL_RADIUS, *, bend_steps: int = 360,
                 robot: RobotParams | None = None) -> DesignPoint:
    """Drive and hinge loads of the climb (vertical straight pipe, the traction split of
    the co-simulation's drives) and of the bend sweep, for `robot` (default paper Table I)."""
    params = robot or RobotParams()
    params = params if pipe_diameter is None else dataclasses.replace(params, pipe_diameter=pipe_diameter)
    mu = DEFAULT_DESIGN_MU if mu is None else mu
    vd = vertical_design(params, mu, sharing=DEFAULT_SHARING)
    k = int(np.argmax(np.abs(vd.drive_torque)))
    # Foldable modules in straight pipe (held straight hinges) and along the circular bend.
    straight = np.abs(vertical_design(params, mu, contacts=params.submodules).hinge_torques)
    bend = bend_sweep(params, mu, inner_wall_radius, steps=bend_steps, check=False)
    hinge = np.maximum(straight, np.abs(bend.hinge_torques).max(axis=0))
    gait = GaitTable()   # the scenario defaults
    v = gait.speed_m_s
    l_sub = params.module_length / params.submodules
    D, R = params.pipe_diameter, inner_wall_radius
    return DesignPoint(
        pipe_diameter=D, mu=mu, inner_wall_radius=R,
        drive_torque=float(abs(vd.drive_torque[k])), drive_module=f"M{k + 1}",
        hinge_torques=tuple(map(float, hinge)), hinge_angles=tuple(map(float, bend.hinge_angles)),
        crawl_speed=v, ramp_time=gait.ramp_s, fold_time=l_sub / v,
        host_period=HOST_PERIOD_NS * 1e-9,
        sources={
            "drive_torque": f"cosim.design.vertical_design(D = {D:g} m, mu = {mu:g}).drive_torque, "
                            f"largest (module M{k + 1}, {DEFAULT_SHARING} traction sharing, as the drives make)",
            "hinge_torques": f"cosim.design: |hinge_torques| of vertical_design(contacts = {params.submodules}) "
                             f"and of bend_sweep(Rc = {R:g} m, {bend_steps} positions), largest per hinge",
            "hinge_angles": f"cosim.design.bend_sweep(Rc = {R:g} m).hinge_angles (fold of the bend posture)",
            "crawl_speed": "cosim/scenario.py [gait] speed_m_s default",
            "ramp_time": "cosim/scenario.py [gait] ramp_s default",
            "fold_time": f"submodule length {l_sub * 1e3:.1f} mm (RobotParams module_length / submodules) at the "
                         f"crawl speed: the gait folds a hinge while it crosses one submodule length "
                         "(cosim/assembly.py Gait.folds)",
            "host_period": "cosim/assembly.py HOST_PERIOD_NS (100 Hz CiA 402 cycle)",
            "can_delay": "one host period (setpoint takes effect at the next SYNC, can_bus/network.py) "
                         "+ half a period (zero-order hold)",
        })
