"""A minimal fixed-step loop for the robot alone (tests, benchmarks, quick studies).

The co-simulation master (cosim/master) is the real driver; this loop only holds inputs
constant or evaluates a Python callback per communication step.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .component import RobotComponent


@dataclass
class Run:
    t: np.ndarray              # (n,) s, end of each step
    y: np.ndarray              # (n, ny) outputs after each step
    names: list[str]
    wall_time: float           # s spent in the loop

    def __getitem__(self, name: str) -> np.ndarray:
        return self.y[:, self.names.index(name)]

    def columns(self, pattern: str) -> tuple[list[str], np.ndarray]:
        idx = [k for k, n in enumerate(self.names) if pattern in n]
        return [self.names[k] for k in idx], self.y[:, idx]


def inputs_vector(comp: RobotComponent, values: dict[str, float] | None = None,
                  v_track: float = 0.0) -> np.ndarray:
    """Input vector with every drive at v_track and the named inputs overridden."""
    u = np.zeros(len(comp.inputs))
    for k, name in enumerate(comp.input_names):
        if name.endswith(".v_track"):
            u[k] = v_track
    for name, v in (values or {}).items():
        u[comp.input_names.index(name)] = v
    return u


def simulate(comp: RobotComponent, duration: float, *, h: float = 1e-3,
             inputs: np.ndarray | None = None,
             controller: Callable[[float, np.ndarray], np.ndarray] | None = None,
             t0_ns: int | None = None) -> Run:
    """Run `duration` s in steps of h; controller(t, y) -> inputs, else constant inputs."""
    h_ns = int(round(h * 1e9))
    n = int(round(duration / h))
    t_ns = comp.time_ns if t0_ns is None else t0_ns
    if inputs is not None:
        comp.set_inputs(inputs)
    ys = np.empty((n, len(comp.outputs)))
    ts = np.empty(n)
    y = comp.get_outputs()
    start = time.perf_counter()
    for k in range(n):
        if controller is not None:
            comp.set_inputs(controller(t_ns * 1e-9, y))
        comp.step(t_ns, h_ns)
        t_ns += h_ns
        y = comp.get_outputs()
        ys[k] = y
        ts[k] = t_ns * 1e-9
    return Run(ts, ys, list(comp.output_names), time.perf_counter() - start)


def hinge_hold(comp: RobotComponent, stiffness: float, damping: float,
               base: np.ndarray | None = None) -> Callable[[float, np.ndarray], np.ndarray]:
    """Controller holding every hinge at q = 0 with tau_hinge = -k q - c dq (an SEA stand-in)."""
    u = np.zeros(len(comp.inputs)) if base is None else base.copy()
    hinges = comp.layout.hinge_names()
    i_in = np.array([comp.input_names.index(f"{hn}.tau_hinge") for hn in hinges], dtype=int)
    i_q = np.array([comp.output_index(f"{hn}.q") for hn in hinges], dtype=int)
    i_dq = np.array([comp.output_index(f"{hn}.dq") for hn in hinges], dtype=int)

    def control(t: float, y: np.ndarray) -> np.ndarray:
        u[i_in] = -stiffness * y[i_q] - damping * y[i_dq]
        return u

    return control
