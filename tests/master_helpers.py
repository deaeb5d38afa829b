"""Small Python components and helpers for the master tests."""
from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from cosim.master import Component, Port

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "fmus" / "build"
DRIVE = BUILD / "DriveMotor.fmu"
SEA = BUILD / "HingeSEA.fmu"
ROLL = BUILD / "RollMotor.fmu"


def cosim(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m cosim ARGS` from the checkout, its output captured (env: added variables)."""
    return subprocess.run([sys.executable, "-m", "cosim", *args], capture_output=True, text=True, cwd=ROOT,
                          env=None if env is None else {**os.environ, **env})


class SpringLoad(Component):
    """Torsion spring and damper from the drive sprocket to a load inertia with viscous
    friction: a real coupling loop (the load torque depends on the drive's speed history).

    input w_drive [rad/s]; outputs tau [N.m] (load torque on the drive sprocket, positive
    opposing positive rotation), w_load [rad/s], phi [rad] (spring twist). RK4 substeps.
    fail_at_ns raises in the step starting at or after that time; nan_at_ns makes tau NaN
    from that time on."""

    def __init__(self, name: str = "load", k: float = 2.0, d: float = 0.01, J: float = 1e-3,
                 b: float = 0.02, substep_ns: int = 100_000, fail_at_ns: int | None = None,
                 nan_at_ns: int | None = None):
        super().__init__(name, [Port("w_drive", "rad/s")],
                         [Port("tau", "N.m"), Port("w_load", "rad/s"), Port("phi", "rad")])
        self.k, self.d, self.J, self.b = k, d, J, b
        self.substep_ns = substep_ns
        self.fail_at_ns, self.nan_at_ns = fail_at_ns, nan_at_ns
        self.x = np.zeros(2)
        self.u = 0.0
        self.t = 0
        self.y = np.zeros(3)
        self.calls = 0

    def setup(self, start_time_ns: int) -> None:
        self.x[:] = 0.0
        self.u = 0.0
        self.t = start_time_ns
        self._outputs()

    def set_inputs(self, values: np.ndarray) -> None:
        self.u = float(values[0])

    def _f(self, x0: float, x1: float) -> tuple[float, float]:
        u = self.u
        return u - x1, (self.k * x0 + self.d * (u - x1) - self.b * x1) / self.J

    def step(self, t_ns: int, h_ns: int) -> None:
        if t_ns != self.t:
            raise RuntimeError(f"step at {t_ns} ns but the load is at {self.t} ns")
        if self.fail_at_ns is not None and t_ns >= self.fail_at_ns:
            raise RuntimeError("the load model failed on purpose")
        self.calls += 1
        n = max(1, -(-h_ns // self.substep_ns))
        dt = h_ns / 1e9 / n
        x0, x1 = self.x
        for _ in range(n):
            a0, a1 = self._f(x0, x1)
            b0, b1 = self._f(x0 + 0.5 * dt * a0, x1 + 0.5 * dt * a1)
            c0, c1 = self._f(x0 + 0.5 * dt * b0, x1 + 0.5 * dt * b1)
            d0, d1 = self._f(x0 + dt * c0, x1 + dt * c1)
            x0 += dt / 6.0 * (a0 + 2.0 * b0 + 2.0 * c0 + d0)
            x1 += dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        self.x[:] = (x0, x1)
        self.t = t_ns + h_ns
        self._outputs()

    def _outputs(self) -> None:
        phi, w = self.x
        tau = self.k * phi + self.d * (self.u - w)
        if self.nan_at_ns is not None and self.t >= self.nan_at_ns:
            tau = math.nan
        self.y[:] = (tau, w, phi)

    def get_outputs(self) -> np.ndarray:
        return self.y

    def get_state(self, reuse=None):
        return (self.x.copy(), self.u, self.t)

    def set_state(self, state) -> None:
        x, self.u, self.t = state
        self.x[:] = x
        self._outputs()

    def terminate(self) -> None:
        pass


class Plain:
    """A plain FMPy loop over one FMU: setReal / doStep / getReal through FMU2Slave."""

    def __init__(self, fmu: Path, tmp: Path, parameters: dict | None = None):
        self.md = read_model_description(str(fmu))
        d = extract(str(fmu), str(tmp / f"plain-{fmu.stem}"))
        vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.vr_in = [vr[v.name] for v in self.md.modelVariables if v.causality == "input"]
        self.vr_out = [vr[v.name] for v in self.md.modelVariables if v.causality == "output"]
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=d,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="plain")
        self.s.instantiate()
        for k, v in (parameters or {}).items():
            self.s.setReal([vr[k]], [v])
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def run(self, inputs: np.ndarray, h_ns: int) -> np.ndarray:
        """inputs: (n_steps, n_in); returns (n_steps + 1, n_out) outputs at t = k h."""
        out = [self.s.getReal(self.vr_out)]
        for k, u in enumerate(inputs):
            self.s.setReal(self.vr_in, list(u))
            self.s.doStep(k * h_ns / 1e9, h_ns / 1e9)
            out.append(self.s.getReal(self.vr_out))
        return np.array(out)

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


def input_profile(n_steps: int, n_in: int, h_ns: int) -> np.ndarray:
    """Deterministic, varied inputs (sines of different frequencies and offsets)."""
    t = np.arange(n_steps) * h_ns / 1e9
    cols = [(0.3 + 0.2 * j) * np.sin(2 * np.pi * (2.0 + 1.5 * j) * t) + 0.05 * j for j in range(n_in)]
    cols[0] = cols[0] * 20.0 + 5.0 if n_in else cols[0]
    return np.stack(cols, axis=1) if n_in else np.zeros((n_steps, 0))


class DuckSpring:
    """SpringLoad as a plain object, not a Component: ports as (name, unit) tuples and
    get_state() without `reuse`, the shape the robot model uses."""

    def __init__(self, name: str = "load"):
        self._s = SpringLoad(name)
        self.name = name
        self.inputs = [(p.name, p.unit) for p in self._s.inputs]
        self.outputs = [(p.name, p.unit) for p in self._s.outputs]

    def setup(self, start_time_ns):
        self._s.setup(start_time_ns)

    def set_inputs(self, values):
        self._s.set_inputs(values)

    def step(self, t_ns, h_ns):
        self._s.step(t_ns, h_ns)

    def get_outputs(self):
        return self._s.get_outputs().copy()

    def get_state(self):
        return self._s.get_state()

    def set_state(self, state):
        self._s.set_state(state)

    def terminate(self):
        pass


VERTICAL = """
[scenario]
duration_s = {duration}
[pipe]
direction_deg = 90.0
diameter = 0.075
mu = {mu}
[[pipe.segment]]
type = "straight"
length = {length}
[robot]
start_s = {start}
modules = "rigid"
rigid_contacts = 3
[gait]
speed_m_s = 0.5
ramp_s = 0.2
"""


def vertical(tmp_path: Path, name: str, extra: str = "", *, duration: float = 1.0, mu: float = 0.7,
             length: float = 2.0, start: float = 0.6) -> Path:
    """A vertical climb of rigid modules (three contacts each) written as a scenario file;
    `extra` is TOML appended to it."""
    p = tmp_path / f"{name}.toml"
    p.write_text(VERTICAL.format(duration=duration, mu=mu, length=length, start=start) + extra)
    return p
