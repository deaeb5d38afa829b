"""Run one scenario: assemble, co-simulate, write results, checks, summary and plots."""
from __future__ import annotations

import dataclasses
import functools
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim import checks
from cosim.assembly import DEFAULT_DESIGN_MU, Assembly, build
from cosim.design.vertical import friction_needed, spring_moments
from cosim.master import Master
from cosim.scenario import Scenario, load

RESULTS = Path(__file__).resolve().parents[1] / "results"
SNAPSHOT_INTERVAL_S = 0.25
# The CSV is for people and other tools (every 50th step: 20 rows per simulated second);
# the npz keeps every step. Formatting the CSV is the costly part of recording.
CSV_EVERY = 50


def run_scenario(scn: Scenario | str, out_dir: Path | None = None, *, tqdm: bool = True,
                 plots: bool = True) -> dict[str, Any]:
    """Co-simulate a scenario into out_dir (default results/<name>) and return its summary."""
    scn = load(scn) if isinstance(scn, (str, Path)) else scn
    out = Path(out_dir) if out_dir is not None else RESULTS / scn.name
    out.mkdir(parents=True, exist_ok=True)
    t_setup = time.perf_counter()
    asm = build(scn)
    snapshots: list[tuple[float, dict]] = []

    def snap(t_ns: int, _stop: int) -> None:
        snapshots.append((t_ns * 1e-9, asm.robot.robot.body_poses()))

    snap(0, 0)
    gs = {"gauss_seidel_order": asm.order} if scn["scenario"]["order"] == "gauss-seidel" else {}
    master = Master(asm.components, asm.connections, step_ns=scn.step_ns, order=scn["scenario"]["order"],
                    fixed_inputs=asm.fixed_inputs, host=asm.host, **gs)
    stop_ns = int(round(scn.duration_s * 1e9))
    setup_s = time.perf_counter() - t_setup
    with master:
        res = master.run(stop_ns, out_dir=out, csv_every=CSV_EVERY, tqdm=tqdm, progress=snap,
                         progress_interval_ns=int(SNAPSHOT_INTERVAL_S * 1e9),
                         config={"scenario": scn.sections, "pipe": scn.pipe, "actuators": scn.actuators,
                                 "connections": [f"{a} -> {b}" for a, b in asm.connections],
                                 "springs_stiffness_Nm_per_rad": list(asm.springs.stiffness),
                                 "springs_preload_rad": list(asm.springs.preload)})
    snap(stop_ns, stop_ns)
    summary = summarize(asm, res.data, res.wall_time_s)  # the run itself (initialize + steps)
    summary["setup_time_s"] = setup_s  # loading the FMUs, compiling/loading the robot
    if asm.can is not None:
        for ext in ["log", *(scn["can"]["logs"] or [])]:
            asm.can.write_log(out / f"can.{ext}")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if plots:
        from cosim import run_plots
        run_plots.plot_run(asm, res.data, snapshots, out)
    return summary


def robot_span(p) -> float:
    """An upper bound of the robot's length along the pipe (links taken axial), m."""
    return 3 * p.module_length + 2 * p.link_length


def quasi_static_moments(asm: Assembly, s_lead: np.ndarray, window: np.ndarray) -> np.ndarray:
    """(n, 4) spring moments of the robot's springs in the straight posture of the pipe
    diameter under the robot's middle, where window is set (zero elsewhere)."""
    out = np.zeros((len(s_lead), 4))
    if not np.any(window):
        return out
    mid = np.clip(s_lead - robot_span(asm.params) / 2, 0.0, asm.net.total_length)
    diam = np.round(np.asarray(asm.net.diameter(mid), dtype=float), 9)
    for D in np.unique(diam[window]):
        p = dataclasses.replace(asm.params, pipe_diameter=float(D))
        out[window & (diam == D)] = spring_moments(p, asm.springs.stiffness, asm.springs.preload)
    return out


@functools.lru_cache(maxsize=64)
def _friction_needed(params, stiffness: tuple, preload: tuple, inclination: float, contacts: int,
                     sharing: str) -> float:
    # 1e-6 is three digits more than the summary needs, at half the bisection steps;
    # cached because a sweep runs the same springs many times
    return friction_needed(params, stiffness, preload, inclination=inclination, contacts=contacts,
                           sharing=sharing, rtol=1e-6)


def quasi_static_slip(asm: Assembly) -> dict[str, Any] | None:
    """What the quasi-static model says of these springs where the robot starts, if that is
    straight pipe: the smallest mu that holds it with equal traction sharing (what the
    identical velocity-controlled drives make) and with the best sharing (the paper's)."""
    s0 = asm.s_start
    span = np.linspace(s0 - robot_span(asm.params), s0, 9).clip(0.0, asm.net.total_length)
    if np.any(np.abs(asm.net.curvature(span)) > 1e-9) or np.any(np.abs(asm.net.diameter_slope(span)) > 1e-9):
        return None
    rob = asm.scenario["robot"]
    contacts = rob["rigid_contacts"] if rob["modules"] == "rigid" else asm.params.submodules
    inclination = math.pi - float(asm.net.direction_at(s0))   # design frame: travel along +y
    p = dataclasses.replace(asm.params, pipe_diameter=float(asm.net.diameter(s0)))
    mu = float(asm.net.mu(s0))
    need = {sh: _friction_needed(p, tuple(asm.springs.stiffness), tuple(asm.springs.preload), inclination,
                                 contacts if contacts > 1 else asm.params.submodules, sh)
            for sh in ("equal", "optimal")}
    finite = {sh: (v if math.isfinite(v) else None) for sh, v in need.items()}  # None: no mu holds
    return {"pipe_mu": mu, "diameter_m": p.pipe_diameter, "inclination_deg": math.degrees(inclination),
            "mu_needed_equal_sharing": finite["equal"], "mu_needed_optimal_sharing": finite["optimal"],
            "predicts_slip": bool(mu < need["equal"]),
            "note": "cosim.design.friction_needed for these springs at the start (straight pipe)"}


def summarize(asm: Assembly, data: dict[str, np.ndarray], wall_time_s: float) -> dict[str, Any]:
    scn = asm.scenario
    t = data["time_s"]
    g = scn["gait"]
    # The commanded track speed as the drives saw it (w_ref x sprocket radius).
    v_cmd = data[f"{asm.drive_names[0]}.w_ref"] * asm.params.sprocket_radius
    s = data["robot.ref.s"]
    distance = float(s[-1] - s[0])
    window = checks.steady_window(t, v_cmd, g["speed_m_s"]) & checks.straight_window(asm.net, s, robot_span(asm.params))
    if scn["checks"]["steady_after_s"] is not None:
        window &= t >= scn["checks"]["steady_after_s"]
    wanted = g["stop_after_m"] if g["stop_after_m"] is not None else float(np.trapezoid(v_cmd, t))
    required = float(np.max(np.abs(asm.design.drive_torque))) if np.size(asm.design.drive_torque) else 0.0
    c = scn["checks"]
    result = {
        "drive_torque_within_saturation": checks.drive_torque(data, 1.0 * scn.actuators.get("DriveMotor", {}).get("tau_max", 1.0), required),
        "no_slip": {**checks.no_slip(data, t, g["start_s"]), "quasi_static": quasi_static_slip(asm)},
        "hinge_within_limits": checks.hinge_limits(data, math.radians(c["hinge_limit_deg"])),
        "spring_torques_match_design": checks.spring_torques(
            data, window, quasi_static_moments(asm, s, window), c["spring_torque_tolerance"]),
        "velocity_tracking": checks.velocity_tracking(data, window, v_cmd, c["velocity_tolerance_m_s"]),
        "climbs": checks.climbs(distance, wanted),
    }
    stats = asm.can.stats() if asm.can is not None else None
    if stats is not None:
        result["can_bus_within_design"] = checks.can_bus(stats, asm.can.period_ns / 1e9)
    if asm.can is not None and asm.can.faults is not None:
        result.update(checks.fault_checks(asm.can, data, t, c["hold_drift_m"]))
    expect = scn["expect"]
    sim_time = float(t[-1] - t[0])
    return {
        "scenario": scn.name, "description": scn["scenario"]["description"],
        "sim_time_s": sim_time, "wall_time_s": wall_time_s,
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else math.inf,
        "distance_m": distance, "checks": result,
        "as_expected": {k: bool(v["passed"] == expect[k]) for k, v in result.items()},
        **({"can": stats} if stats is not None else {}),
        "springs": {"design_mu": scn["springs"]["design_mu"] or DEFAULT_DESIGN_MU,
                    "stiffness_Nm_per_deg": [k * math.pi / 180 for k in asm.springs.stiffness],
                    "preload_deg": [math.degrees(q) for q in asm.springs.preload]},
    }
