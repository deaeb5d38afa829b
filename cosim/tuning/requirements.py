"""Requirements on the loops, each derived from the design and naming where its number
comes from (DesignPoint.sources, the FMU's parameters, the issue's bus criterion).

- Drive: the climb's drive torque (vertical_design) at crawl speed below the torque the
  drive can give there (current limit tau_max, or the supply voltage at that speed); the
  gait's start ramp, sampled at the host rate, asks for neither more torque than tau_max
  nor more voltage than V_supply (FMU run: the velocity loop's gains set those peaks).
- SEA: the bend's hinge torques below its tau_max; fold angle + position error under the
  wall moment (the loop's static compliance) inside the hinge limit q_max (35 deg, paper);
  the position loop settles within the time the gait takes to fold a hinge.
- Every loop whose setpoint the host sends: phase margin >= 30 deg with the bus delay
  (1.5 host periods) in the loop, i.e. if the host closed it over CAN.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import control
import numpy as np

from .design_point import DesignPoint
from .linearize import FmuModel, steady_state
from .loops import LoopResult

BUS_PHASE_MARGIN_DEG = 30.0   # issue 6: phase margin left with the bus delay in the loop


@dataclass(frozen=True)
class Requirement:
    name: str
    value: float
    limit: float
    relation: str     # "<=" or ">="
    unit: str
    loop: str
    source: str

    @property
    def passed(self) -> bool:
        return self.value <= self.limit if self.relation == "<=" else self.value >= self.limit

    def to_dict(self) -> dict:
        return {**asdict(self), "passed": self.passed}


def derive(results: Sequence[LoopResult], dp: DesignPoint) -> list[Requirement]:
    """The requirements of the loops among `results` (a loop not analysed has none)."""
    by = {r.key: r for r in results}
    out: list[Requirement] = []
    if "DriveMotor.velocity" in by:
        out += drive_requirements(by["DriveMotor.velocity"], dp)
    if "HingeSEA.position" in by:
        out += sea_requirements(by["HingeSEA.position"], dp)
    if "RollMotor.position" in by:
        out.append(bus_requirement(by["RollMotor.position"], dp, "roll_position_phase_margin_with_bus_delay"))
    return out


def drive_requirements(r: LoopResult, dp: DesignPoint) -> list[Requirement]:
    p, op = r.fmu.parameters, r.fmu.operating_point
    N = p["ratio"]
    # Steady torque the supply allows at the crawl speed setpoint (L di/dt = 0).
    tau_v = p["k_t"] * N * (p["V_supply"] - p["k_e"] * N * op["w_ref"]) / p["R_a"]
    limit = min(p["tau_max"], tau_v)
    torque, voltage = start_ramp_peaks(r, dp)
    # What the velocity loop asks for, not tau_out: a saturated drive delivers exactly tau_max.
    asked = p["k_t"] * N * op["velLoop.i_unlim"]
    return [
        Requirement("drive_torque_at_crawl_speed", asked, limit, "<=", "N m", r.key,
                    f"value: k_t ratio velLoop.i_unlim (= tau_out while unsaturated) in the DriveMotor steady state "
                    f"at w_ref = {op['w_ref']:g} rad/s with tau_load = {dp.drive_torque:.4f} N m "
                    f"({dp.sources['drive_torque']}, D = {dp.pipe_diameter:g} m, mu = {dp.mu:g}); "
                    f"it includes motor friction and gear loss. limit: the smaller of "
                    f"tau_max = {p['tau_max']:g} N m (DriveMotor, paper Table I) and the supply-limited "
                    f"k_t ratio (V_supply - k_e ratio w)/R_a = {tau_v:.3f} N m at that speed"),
        Requirement("drive_start_ramp_torque_request", torque, p["tau_max"], "<=", "N m", r.key,
                    f"value: largest k_t ratio |velLoop.i_unlim| (the torque the velocity loop asks for) in a "
                    f"DriveMotor run of the gait's start ramp, 0 -> {dp.crawl_speed:g} m/s in {dp.ramp_time:g} s "
                    f"({dp.sources['crawl_speed']}, {dp.sources['ramp_time']}) sampled every "
                    f"{dp.host_period * 1e3:g} ms ({dp.sources['host_period']}), load {dp.drive_torque:.4f} N m "
                    f"throughout. limit: tau_max (DriveMotor)"),
        Requirement("drive_start_ramp_voltage_request", voltage, p["V_supply"], "<=", "V", r.key,
                    "value: largest |curLoop.v_unlim| in the same run. limit: V_supply (DriveMotor)"),
        bus_requirement(r, dp, "drive_velocity_phase_margin_with_bus_delay"),
    ]


def start_ramp_peaks(r: LoopResult, dp: DesignPoint, settle: float = 0.3) -> tuple[float, float]:
    """(torque, voltage) the drive asks for while the gait ramps it from standstill under
    the climb's load, w_ref sampled and held at the host period (FMU Co-Simulation)."""
    fl, p = r.fmu, r.fmu.parameters
    w_crawl = dp.crawl_speed / p["r_sprocket"]
    T = dp.host_period

    def w_ref(t: float) -> float:
        t_sample = math.floor(t / T + 1e-9) * T
        return w_crawl * min(1.0, t_sample / dp.ramp_time) if dp.ramp_time > 0 else w_crawl

    with FmuModel(fl.fmu, fl.applied) as m:
        iw, il = m.inputs.index("w_ref"), m.inputs.index("tau_load")
        u_hold = m.input_vector({"w_ref": 0.0, "tau_load": dp.drive_torque})
        x0 = steady_state(m, u_hold)

        def inputs(t: float) -> list[float]:
            u = list(u_hold)
            u[iw], u[il] = w_ref(t), dp.drive_torque
            return u

        _, rec = m.simulate(x0, inputs, dp.ramp_time + settle, 1e-3, ["velLoop.i_unlim", "curLoop.v_unlim"])
    return float(p["k_t"] * p["ratio"] * np.max(np.abs(rec[:, 0]))), float(np.max(np.abs(rec[:, 1])))


def hinge_compliance(r: LoopResult) -> float:
    """Static hinge deflection per unit wall moment of the closed position loop, rad/(N m)."""
    return float(np.real(control.dcgain(r.fmu.model.ss(["hinge.tau_ext"], ["hinge.q"]))))


def sea_requirements(r: LoopResult, dp: DesignPoint) -> list[Requirement]:
    p = r.fmu.parameters
    c = hinge_compliance(r)
    # The wall moment may push a fold either way: its deflection counts against the limit.
    reach = [abs(q) + abs(c) * tau for q, tau in zip(dp.hinge_angles, dp.hinge_torques)]
    h = int(np.argmax(reach))
    return [
        Requirement("sea_hinge_torque", max(dp.hinge_torques), p["tau_max"], "<=", "N m", r.key,
                    f"value: {dp.sources['hinge_torques']} (D = {dp.pipe_diameter:g} m, mu = {dp.mu:g}). "
                    f"limit: tau_max = {p['tau_max']:g} N m (HingeSEA torque setpoint and current limit)"),
        Requirement("sea_hinge_angle_under_wall_moment", math.degrees(reach[h]), math.degrees(p["q_max"]), "<=", "deg",
                    r.key,
                    f"value: hinge {_hinge_name(h, len(reach))}: "
                    f"fold angle {math.degrees(abs(dp.hinge_angles[h])):.2f} deg "
                    f"({dp.sources['hinge_angles']}) + static compliance {abs(c):.4f} rad/(N m) of the closed "
                    f"position loop (linear model, DC gain wall moment -> hinge angle) x its torque "
                    f"{dp.hinge_torques[h]:.3f} N m; the largest over the 6 hinges. limit: q_max (HingeSEA; "
                    "paper: 35 deg hinge limit)"),
        Requirement("sea_position_settling_time", r.closed.settling_time, dp.fold_time, "<=", "s", r.key,
                    f"value: 2 % settling time of the linear position step (q_ref -> q). limit: "
                    f"{dp.sources['fold_time']}"),
        bus_requirement(r, dp, "sea_position_phase_margin_with_bus_delay"),
    ]


def _hinge_name(h: int, n: int) -> str:
    """Fold hinges in design order, M1H1, M1H2, M2H1, ... (as the SEAs are named)."""
    per = n // 3
    return f"M{h // per + 1}H{h % per + 1}"


def bus_requirement(r: LoopResult, dp: DesignPoint, name: str) -> Requirement:
    m = r.margins
    wcs = ", ".join(f"{w:.1f}" for w in m.crossovers)
    return Requirement(
        name, r.phase_margin_can_deg, BUS_PHASE_MARGIN_DEG, ">=", "deg", r.key,
        f"value: phase margin {m.phase_margin_deg:.1f} deg less w_c x {dp.can_delay * 1e3:g} ms at each gain "
        f"crossover (w_c = {wcs} rad/s), worst one; delay = {dp.sources['can_delay']}, period: "
        f"{dp.sources['host_period']}. limit: 30 deg (issue 6) for a loop the host would close over the bus; "
        "in the co-simulation this loop runs inside the drive (cyclic synchronous mode) and the bus only delays "
        "its setpoint")
