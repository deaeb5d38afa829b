"""The checks of a run: what a designer asks of the springs, motors and gains.

Each check returns {passed, value, limit, ...} from the recorded time series; limits come
from the actuators (torque saturation), the paper (hinge limit), the quasi-static design
(spring torques, required drive torque) and the scenario (tolerances).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

# A contact carrying less than this is effectively off the wall (the model's own noise
# floor, far below the newtons of clamping): its bristle state says nothing about slip.
LOADED_N = 0.05


def _cols(data: dict[str, np.ndarray], suffix: str, prefix: str = "") -> list[str]:
    return [k for k in data if k.endswith(suffix) and k.startswith(prefix)]


def steady_window(t: np.ndarray, v_cmd: np.ndarray, speed: float, settle_s: float = 0.15) -> np.ndarray:
    """Samples where the command has been at the crawl speed for settle_s."""
    at = np.abs(v_cmd - speed) <= 1e-9 * max(1.0, abs(speed))
    ok = np.zeros_like(at)
    start = None
    for k, a in enumerate(at):
        if a and start is None:
            start = t[k]
        if not a:
            start = None
        ok[k] = a and start is not None and t[k] - start >= settle_s
    return ok


def drive_torque(data, tau_max: float, required: float) -> dict[str, Any]:
    cols = _cols(data, ".tau_out", "drive_")
    peak = float(max(np.max(np.abs(data[c])) for c in cols))
    sat = float(max(np.max(data[c.replace("tau_out", "saturated")]) for c in cols))
    return {"passed": bool(peak <= tau_max * 1.01 and sat < 0.5), "value": peak, "limit": tau_max,
            "unit": "N m", "design_required_Nm": required, "peak_saturation_indicator": sat,
            "note": "peak |drive torque| over the 6 crawler drives vs the 1 N m saturation; "
                    "design_required_Nm is the quasi-static torque per motor for climbing"}


def no_slip(data, t: np.ndarray, from_s: float = 0.0) -> dict[str, Any]:
    """Sliding of loaded contacts from from_s on (before it, the model settles from the
    quasi-static posture onto its compliant contacts: not a property of the robot)."""
    slides = _cols(data, ".slide", "robot.")
    worst, where = 0.0, []
    for c in slides:
        n = data[c[:-len("slide")] + "N"]
        s = np.where((n > LOADED_N) & (t >= from_s), data[c], 0.0)
        if np.any(s > 0):
            k = np.flatnonzero(s > 0)
            where.append({"contact": c[len("robot."):-len(".slide")], "first_s": float(t[k[0]]),
                          "last_s": float(t[k[-1]]), "fraction": float(len(k) / len(t))})
            worst = max(worst, float(len(k) / len(t)))
    return {"passed": not where, "value": worst, "limit": 0.0, "unit": "fraction of run", "from_s": from_s,
            "slipping": where, "note": "loaded contacts whose friction bristle saturated at mu N"}


def hinge_limits(data, limit_rad: float) -> dict[str, Any]:
    cols = [c for c in data if c.startswith("robot.") and c.endswith(".q") and ".H" in c]
    if not cols:
        return {"passed": True, "value": 0.0, "limit": math.degrees(limit_rad), "unit": "deg",
                "note": "rigid modules: no hinges"}
    peak = float(max(np.max(np.abs(data[c])) for c in cols))
    return {"passed": bool(peak <= limit_rad), "value": math.degrees(peak), "limit": math.degrees(limit_rad),
            "unit": "deg", "note": "largest |SEA hinge angle|"}


def spring_torques(data, window: np.ndarray, design_torques, tol: float) -> dict[str, Any]:
    if not np.any(window):
        return {"passed": False, "value": None, "limit": tol, "note": "no steady climbing window"}
    got = np.array([np.mean(data[f"robot.J{k}.tau"][window]) for k in (1, 2, 3, 4)])
    want = np.asarray(design_torques, dtype=float)
    rel = np.abs(got - want) / np.maximum(np.abs(want), 1e-6)
    return {"passed": bool(np.all(rel <= tol)), "value": float(np.max(rel)), "limit": tol, "unit": "relative",
            "dynamic_Nm": got.tolist(), "quasi_static_Nm": want.tolist(),
            "note": "mean passive joint torques J1..J4 in steady climbing vs the LP design"}


def velocity_tracking(data, window: np.ndarray, v_cmd: np.ndarray, tol: float) -> dict[str, Any]:
    if not np.any(window):
        return {"passed": False, "value": None, "limit": tol, "note": "no steady climbing window"}
    err = np.abs(data["robot.ref.v"][window] - v_cmd[window])
    return {"passed": bool(np.max(err) <= tol), "value": float(np.max(err)), "limit": tol, "unit": "m/s",
            "note": "max |robot speed - commanded track speed| in steady crawling"}


def climbs(distance: float, wanted: float) -> dict[str, Any]:
    return {"passed": bool(distance >= 0.9 * wanted), "value": distance, "limit": 0.9 * wanted, "unit": "m",
            "note": "distance along the pipe vs 90 % of the commanded distance"}
