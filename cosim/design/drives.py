"""What a gearmotor must deliver for a quasi-static load: the load torque at its output
plus its own losses, from the parameters of its FMU.

The drives and the SEA hinges are COCrIP.Drives.PartialCurrentControlledGearmotor: a DC
motor (viscous b_rotor and Coulomb tau_coulomb friction, regularised over w_coulomb), a
gearbox of ratio N whose tooth friction takes (1/eta - 1) of the transmitted torque while
it turns (regularised over w_eps_gear at the motor), and a current loop. At a steady
speed the motor's torque k_t i balances

    k_t i = b w_m + tau_c tanh(w_m / w_c) + tau_load / N + (1/eta - 1) |tau_load| / N tanh(w_m / w_eps)

with w_m = N w_out; the drive's output `tau_out` is k_t N i, the ideal-ratio torque that
its torque limit tau_max bounds. Holding still (w_out = 0) both losses vanish. The
supply must cover R i + k_e w_m.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError


@dataclass(frozen=True)
class Gearmotor:
    """The steady-state parameters of one gearmotor FMU (SI, names as in the FMU)."""

    ratio: float
    eta: float
    k_t: float
    k_e: float
    R_a: float
    b_rotor: float
    tau_coulomb: float
    w_coulomb: float
    w_eps_gear: float
    V_supply: float
    tau_max: float

    @classmethod
    def of(cls, values: dict[str, float]) -> Gearmotor:
        missing = [f.name for f in fields(cls) if f.name not in values]
        if missing:
            raise ParameterError(f"gearmotor parameters missing: {', '.join(missing)}")
        return cls(**{f.name: float(values[f.name]) for f in fields(cls)})

    @classmethod
    def from_fmu(cls, path: Path, overrides: dict[str, float] | None = None) -> Gearmotor:
        """The parameters' start values in the FMU's modelDescription, with `overrides`
        (a scenario's [actuators.<type>] table) on top."""
        return cls.of({**fmu_parameters(path), **(overrides or {})})

    @property
    def i_max(self) -> float:
        return self.tau_max / (self.k_t * self.ratio)

    def losses(self, tau_load: ArrayLike, w_out: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """(motor friction, gear loss) referred to the output, N m, at the steady load
        `tau_load` (N m at the output, positive against positive rotation) and output
        speed `w_out` (rad/s)."""
        tau_load, w_m = np.asarray(tau_load, dtype=float), self.ratio * np.asarray(w_out, dtype=float)
        friction = self.b_rotor * w_m + self.tau_coulomb * np.tanh(w_m / self.w_coulomb)
        gear = (1 / self.eta - 1) * np.abs(tau_load) * np.tanh(w_m / self.w_eps_gear)
        return friction * self.ratio, gear

    def torque(self, tau_load: ArrayLike, w_out: ArrayLike) -> np.ndarray:
        """The drive's output k_t N i at that steady load and speed, N m."""
        friction, gear = self.losses(tau_load, w_out)
        return np.asarray(tau_load, dtype=float) + friction + gear

    def need(self, tau_load: float, w_out: float) -> dict[str, Any]:
        """Torque, current and voltage the drive needs at the steady load and speed, with
        its margins to its limits."""
        friction, gear = (float(x) for x in self.losses(tau_load, w_out))
        tau_out = float(self.torque(tau_load, w_out))
        i = tau_out / (self.k_t * self.ratio)
        volts = self.R_a * i + self.k_e * self.ratio * w_out
        return {"load_Nm": tau_load, "speed_rad_per_s": w_out, "torque_Nm": tau_out, "current_A": i,
                "voltage_V": volts, "motor_friction_Nm": friction, "gear_loss_Nm": gear,
                "tau_max_Nm": self.tau_max, "i_max_A": self.i_max, "V_supply_V": self.V_supply,
                "torque_margin": 1 - abs(tau_out) / self.tau_max, "voltage_margin": 1 - abs(volts) / self.V_supply}


DRIVE_FMU = "DriveMotor.fmu"


def drive_needs(drive_torque: tuple[float, ...], speed: float, fmu: Path) -> dict[str, Any]:
    """Each module's drive need with the DriveMotor FMU's losses, crawling at `speed`
    (m/s): `drive_torque` is the quasi-static torque at each module's sprockets (per
    drive), the sprocket turning at speed / r_sprocket."""
    values = fmu_parameters(fmu)
    gm = Gearmotor.of(values)
    w = speed / values["r_sprocket"]
    return {"fmu": str(fmu), "speed_m_per_s": speed,
            "modules": [{"module": f"M{m + 1}", **gm.need(float(t), w)} for m, t in enumerate(drive_torque)],
            "note": "per drive: the quasi-static torque at the sprocket plus the motor's friction and the gear's "
                    "loss at the crawl speed, from the FMU's parameters (cosim.design.drives)"}


def fmu_parameters(path: Path) -> dict[str, float]:
    """The numeric parameters of an FMU and their start values."""
    from fmpy import read_model_description

    if not Path(path).is_file():
        raise ParameterError(f"{path}: no such FMU (build the actuator FMUs first: make fmus)")
    md = read_model_description(str(path))
    out = {}
    for v in md.modelVariables:
        if v.causality == "parameter" and v.type == "Real" and v.start is not None:
            out[v.name] = float(v.start)
    return out
