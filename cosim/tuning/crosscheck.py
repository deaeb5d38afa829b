"""The linear loop against the FMU itself: a small reference step around the operating
point, the nonlinear FMU in Co-Simulation (fmpy.simulate_fmu, its own RK4) beside the
linear closed loop's step response.

Only loops whose reference and output are the FMU's own inputs and outputs can be
stepped this way: not the current loops (their reference is an internal signal) and not
the SEA position loop (it closes through the robot's hinge, outside the FMU).
"""
from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from fmpy import simulate_fmu

from .linearize import TuningError
from .loops import FmuLoop

# Small against the nonlinearities at the operating points (friction tanh, gear loss):
# the linear model's error shrinks with the step, the FMU's RK4 error does not grow.
STEP_SIZE = {"DriveMotor.velocity": (0.2, "rad/s"),     # 1 % of the crawl speed setpoint
             "HingeSEA.torque": (4e-3, "N m"),          # 1 % of the held hinge torque
             "RollMotor.velocity": (0.025, "rad/s"),    # 1 % of the speed
             "RollMotor.position": (1e-3, "rad")}
TOLERANCE = 0.02                             # of the step's final value


@dataclass(frozen=True)
class StepCheck:
    loop: str
    step: float
    unit: str
    time: np.ndarray
    fmu: np.ndarray          # FMU output minus its operating-point value
    linear: np.ndarray       # linear step response for the same step
    final: float             # linear final value (step * DC gain)
    max_error: float         # max |fmu - linear|
    tolerance: float

    @property
    def relative_error(self) -> float:
        return self.max_error / abs(self.final)

    @property
    def passed(self) -> bool:
        return self.relative_error <= self.tolerance


def steppable(fl: FmuLoop) -> bool:
    s = fl.spec
    return not s.opened and not s.hinge_load and s.key in STEP_SIZE


def step_check(fl: FmuLoop, duration: float | None = None, step: float | None = None,
               points: int = 400, tolerance: float = TOLERANCE) -> StepCheck:
    """Step the FMU's reference by `step` from the operating point for `duration` s
    (default: twice the linear settling time)."""
    s = fl.spec
    if not steppable(fl):
        raise TuningError(f"{s.key}: the FMU alone cannot step this loop (reference '{s.reference}', output "
                          f"'{s.output}'); steppable: {', '.join(STEP_SIZE)}")
    default, unit = STEP_SIZE[s.key]
    step = default if step is None else step
    if duration is None:
        duration = 2.0 * control.step_info(fl.T, SettlingTimeThreshold=0.02)["SettlingTime"]
    m = fl.model
    names = list(m.inputs)
    u = dict(zip(names, m.u0))
    u[s.reference] += step
    table = np.array([(0.0, *u.values()), (duration, *u.values())],
                     dtype=[("time", float)] + [(n, float) for n in names])
    start = {**fl.applied, **dict(zip(m.states, m.x0))}
    res = simulate_fmu(str(fl.fmu), fmi_type="CoSimulation", stop_time=duration,
                       output_interval=duration / points, start_values=start, input=table, output=[s.output])
    t = np.asarray(res["time"], float)
    y_fmu = np.asarray(res[s.output], float) - m.output_value(s.output)
    y_lin = step * np.asarray(control.step_response(fl.T, T=t).outputs, float).ravel()
    final = step * float(np.real(control.dcgain(fl.T)))
    return StepCheck(s.key, step, unit, t, y_fmu, y_lin, final, float(np.max(np.abs(y_fmu - y_lin))), tolerance)
