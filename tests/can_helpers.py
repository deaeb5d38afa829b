"""Co-simulations over the CAN bus for the tests of its traffic: a scenario's, shortened,
and the network with fake first-order drives."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from can_bus.drives import drives as all_drives
from can_bus.layout import SETPOINT_PORT, fmu_name
from can_bus.network import CanConfig, CanNetwork
from cosim import scenario as S
from cosim.assembly import Assembly, build
from cosim.master import Component, Master, Port

MS = 1_000_000


def short_can_run(name: str, duration_s: float) -> Assembly:
    """Run scenario `name` for duration_s with the bus on; the assembly (its network holds
    the traffic) after the run."""
    doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
    doc["scenario"]["duration_s"] = duration_s
    doc["can"] = {"enabled": True}
    scn = S.parse(doc, Path(f"{name}.toml"))
    asm = build(scn)
    master = Master(asm.components, asm.connections, step_ns=scn.step_ns, order=scn.scenario.order,
                    fixed_inputs=asm.fixed_inputs, host=asm.host)
    with master:
        master.run(int(round(duration_s * 1e9)))
    return asm


class Follower(Component):
    """A first-order actuator: its value follows the setpoint with time constant tau.
    Outputs the value, its rate, a 'torque' and a 'current' proportional to the error."""

    def __init__(self, name: str, ref: tuple[str, str], value: tuple[str, str], rate: tuple[str, str] | None,
                 torque: str, tau: float = 0.02, x0: float = 0.0):
        outs = [Port(*value)] + ([Port(*rate)] if rate else []) + [Port(torque, "N.m"), Port("i", "A")]
        super().__init__(name, [Port(*ref)], outs)
        self.tau, self.x0, self.has_rate = tau, x0, rate is not None
        self.y = np.zeros(len(outs))

    def setup(self, start_time_ns: int) -> None:
        self.x, self.u = self.x0, 0.0
        self._out(0.0)

    def set_inputs(self, values: np.ndarray) -> None:
        self.u = float(values[0])

    def step(self, t_ns: int, h_ns: int) -> None:
        dx = (self.u - self.x) / self.tau
        self.x += dx * h_ns / 1e9
        self._out(dx)

    def _out(self, dx: float) -> None:
        e = self.u - self.x
        vals = [self.x] + ([dx] if self.has_rate else []) + [0.05 * e, 0.1 * e]
        self.y[:] = vals

    def get_outputs(self) -> np.ndarray:
        return self.y

    def get_state(self, reuse=None):
        return self.x, self.u

    def set_state(self, state) -> None:
        self.x, self.u = state

    def terminate(self) -> None:
        pass


class Odometry(Component):
    """The 'robot': arc length from drive_M1L's sprocket speed (r = 25 mm)."""

    def __init__(self):
        super().__init__("robot", [Port("w", "rad/s")], [Port("ref.s", "m")])
        self.y = np.zeros(1)

    def setup(self, start_time_ns: int) -> None:
        self.y[0], self.w = 0.0, 0.0

    def set_inputs(self, values):
        self.w = float(values[0])

    def step(self, t_ns, h_ns):
        self.y[0] += 0.025 * self.w * h_ns / 1e9

    def get_outputs(self):
        return self.y

    def get_state(self, reuse=None):
        return self.y[0], self.w

    def set_state(self, state):
        self.y[0], self.w = state

    def terminate(self):
        pass


def fake(fmu: str, x0: float = 0.0, ref: tuple[str, str] | None = None) -> Follower:
    """A first-order stand-in for an actuator FMU; ref: its setpoint input (the default
    modes' unless given)."""
    if fmu.startswith("drive_"):
        return Follower(fmu, ref or ("w_ref", "rad/s"), ("w_out", "rad/s"), None, "tau_out")
    if fmu.startswith("sea_"):
        return Follower(fmu, ref or ("q_ref", "rad"), ("q", "rad"), ("dq", "rad/s"), "tau_spring", x0=x0)
    return Follower(fmu, ref or ("phi_ref", "rad"), ("phi", "rad"), ("w", "rad/s"), "tau_out", x0=x0)


def assemble(nodes, host, *, step_ns=MS, x0=None, **cfg):
    """Master, network: every fake drive's setpoint (the input of its mode) comes from the
    network, every feedback goes to it; robot.ref.s is the host's own sensor."""
    x0 = x0 or {}
    cfg = CanConfig(nodes=dict(nodes), **cfg)
    refs = {fmu_name(d): SETPOINT_PORT[(d.kind, cfg.modes[d.kind])] for d in all_drives(cfg.nodes)}
    fmus = list(refs)   # node-ID order
    setpoints = [f"{f}.{refs[f][0]}" for f in fmus]
    start = {f"{f}.{'q' if f.startswith('sea') else 'phi'}": v for f, v in x0.items()}
    net = CanNetwork(cfg, host, setpoints, [Port("robot.ref.s", "m")], input_start=start, step_ns=step_ns)
    comps = [net, Odometry()] + [fake(f, x0.get(f, 0.0), refs[f]) for f in fmus]
    conns = [(f"can.{p}", p) for p in setpoints]
    conns += [(key, f"can.{key}") for lk in net.links for _s, key, _u, _k in lk.feedback]
    conns += [(key, f"can.{key}") for lk in net.links for key, _u, _k in lk.internal]
    conns += [("robot.ref.s", "can.robot.ref.s")]
    if "drive_M1L" in fmus:
        conns.append(("drive_M1L.w_out", "robot.w"))
    return Master(comps, conns, step_ns=step_ns), net


def frames(net):
    return [(m.timestamp, m.arbitration_id, bytes(m.data)) for m in net.log]
