"""Run one scenario: assemble, co-simulate, write results, checks, summary and plots."""
from __future__ import annotations

import dataclasses
import functools
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from cosim import checks
from cosim.assembly import DEFAULT_DESIGN_MU, Assembly, build, straight_length
from cosim.command import OutputError, check_output_dir
from cosim.design.cache import disk_cached
from cosim.design.vertical import friction_needed, module_forces, spring_moments
from cosim.master import DiskFullError, InvariantViolation, Master, iter_results, read_results, results_info, write_json
from cosim.master.results import disk_full
from cosim.master.signals import deferred
from cosim.scenario import Scenario, load

RESULTS = Path(__file__).resolve().parents[1] / "results"
SNAPSHOT_INTERVAL_S = 0.25
# The CSV is for people and other tools (every 50th step: 20 rows per simulated second);
# results.h5 keeps every step. Formatting the CSV is the costly part of recording.
CSV_EVERY = 50
# Rows per block when the checks read a run (64 kB per column read).
CHECK_BLOCK_ROWS = 8192
# At most this many rows go into the plots (thinned evenly): enough for a plot, bounded
# however long the run.
PLOT_ROWS = 6000


# What a run writes into its directory: a new run clears these first, so that a
# directory never mixes two runs (other files in it are left alone).
RUN_FILES = ("results.h5", "results.csv", "results.npz", "config.json", "versions.json", "status.json",
             "summary.json", "can.log", "can.asc", "can.blf", "*.png", ".*.part")
# Body poses kept for the plots: thinned to every other one when there are more.
MAX_SNAPSHOTS = 64


def prepare_run_dir(out: Path) -> Path:
    """Make out a clean directory for a run: created if needed, writable, and without the
    files of an earlier run (RUN_FILES). Raises OutputError."""
    check_output_dir(out, "output directory")
    try:
        for pattern in RUN_FILES:
            for f in out.glob(pattern):
                if f.is_file():
                    f.unlink()
    except OSError as exc:
        raise OutputError(f"output directory {out} cannot be used: {exc.strerror or exc}") from None
    return out


class _Snapshots(list):
    """(t, body poses) for the plots, at most MAX_SNAPSHOTS (thinned evenly as they come)."""

    def __init__(self, robot):
        super().__init__()
        self.robot, self.every, self.k = robot, 1, 0

    def __call__(self, t_ns: int, _stop: int = 0) -> None:
        if self.k % self.every == 0:
            self.append((t_ns * 1e-9, self.robot.body_poses()))
            if len(self) > MAX_SNAPSHOTS:
                del self[1::2]
                self.every *= 2
        self.k += 1

    def last(self, t_ns: int) -> None:
        if not self or self[-1][0] != t_ns * 1e-9:
            self.append((t_ns * 1e-9, self.robot.body_poses()))


def _close_logs(asm: Assembly, failing: bool) -> None:
    """End the streamed CAN logs; when the run is already failing, a full disk here does
    not hide why it failed."""
    if asm.can is None:
        return
    with deferred():
        try:
            asm.can.close_log()
        except OSError as exc:
            if failing and disk_full(exc):
                return
            if disk_full(exc):
                raise DiskFullError(f"the disk is full (writing the CAN logs): {exc}") from exc
            raise


def run_scenario(scn: Scenario | str, out_dir: Path | None = None, *, tqdm: bool = True,
                 plots: bool = True) -> dict[str, Any]:
    """Co-simulate a scenario into out_dir (default results/<name>) and return its summary.

    Whatever ends the run (its end, an error, Ctrl-C, SIGTERM, a full disk), the results
    up to then, status.json and the CAN logs are in out_dir; summary.json and the plots
    follow a run that ended (completed, or invalid)."""
    scn = load(scn) if isinstance(scn, (str, Path)) else scn
    t_setup = time.perf_counter()
    asm = build(scn)   # bad input is refused before an earlier run's files are touched
    out = prepare_run_dir(Path(out_dir) if out_dir is not None else RESULTS / scn.name)
    snapshots = _Snapshots(asm.robot.robot)
    snapshots(0)
    gauss_seidel = scn.scenario.order == "gauss-seidel"
    master = Master(asm.components, asm.connections, step_ns=scn.step_ns, order=scn.scenario.order,
                    fixed_inputs=asm.fixed_inputs, host=asm.host,
                    gauss_seidel_order=asm.order if gauss_seidel else None)
    stop_ns = int(round(scn.duration_s * 1e9))
    setup_s = time.perf_counter() - t_setup
    invalid = None
    if asm.can is not None:
        asm.can.stream_log(*(out / f"can.{ext}" for ext in ["log", *(scn.can.logs or [])]))
    try:
        with master:
            wall0 = time.perf_counter()
            try:
                res = master.run(stop_ns, out_dir=out, csv_every=CSV_EVERY, tqdm=tqdm, progress=snapshots,
                                 progress_interval_ns=int(SNAPSHOT_INTERVAL_S * 1e9),
                                 config={"scenario": scn.tables(), "pipe": scn.pipe, "actuators": scn.actuators,
                                         "connections": [f"{a} -> {b}" for a, b in asm.connections],
                                         "springs_stiffness_Nm_per_rad": list(asm.springs.stiffness),
                                         "springs_preload_rad": list(asm.springs.preload)})
                wall = res.wall_time_s
            except InvariantViolation as exc:  # the physics broke: the results are kept, the run is invalid
                invalid, wall = exc, time.perf_counter() - wall0
    except BaseException:
        _close_logs(asm, failing=True)
        raise
    _close_logs(asm, failing=False)
    snapshots.last(master.time_ns)
    summary = summarize(asm, out, wall, invalid)  # the run itself (initialize + steps)
    summary["setup_time_s"] = setup_s  # loading the FMUs, compiling/loading the robot
    write_json(out / "summary.json", summary)
    if plots:
        from cosim import run_plots
        rows = results_info(out)[0]
        data = read_results(out, every=max(1, math.ceil(rows / PLOT_ROWS)))
        run_plots.plot_run(asm, data, snapshots, out, summary.get("invalid"))
    return summary


def robot_span(p) -> float:
    """An upper bound of the robot's length along the pipe (links taken axial), m."""
    return 3 * p.module_length + 2 * p.link_length


def _design_contacts(asm: Assembly) -> int:
    """Contacts per module of the quasi-static model that matches the dynamic one: a
    rigid module's wall contacts, else the foldable module's submodules times their
    contacts (n submodules with c contacts each touch where n c equal submodules would; the
    paper's one omniball per module leaves the fixed-spring forces over-determined)."""
    rob = asm.scenario.robot
    contacts = (rob.rigid_contacts if rob.modules == "rigid" else asm.params.submodules * rob.submodule_contacts)
    return contacts if contacts > 1 else asm.params.submodules


@functools.lru_cache(maxsize=256)
@disk_cached
def _module_forces(params, stiffness: tuple, preload: tuple, inclination: float, contacts: int):
    return module_forces(params, stiffness, preload, inclination=inclination, contacts=contacts, sharing="equal")


def quasi_static(asm: Assembly, s_lead: np.ndarray, window: np.ndarray) -> dict[str, np.ndarray]:
    """What the quasi-static model says of the robot's springs where window is set, per
    sample: the straight-pipe posture of the pipe diameter and direction under the
    robot's middle. (n, 4) 'spring_moments', (n, 3) module 'normal' and 'traction' and
    (n, 6) 'drive_torque' (per drive, in asm.drive_names order) with equal traction
    sharing; NaN outside the window and where there is no unique equilibrium ('why_not'
    says so)."""
    n = len(s_lead)
    out: dict[str, Any] = {"why_not": None, "spring_moments": np.full((n, 4), np.nan),
                           "normal": np.full((n, 3), np.nan), "traction": np.full((n, 3), np.nan),
                           "drive_torque": np.full((n, len(asm.drive_names)), np.nan)}
    if not np.any(window):
        return out
    mid = np.clip(s_lead - robot_span(asm.params) / 2, 0.0, asm.net.total_length)
    key = np.column_stack([asm.net.diameter(mid), asm.net.direction_at(mid)]).round(9)
    k, q0 = tuple(asm.springs.stiffness), tuple(asm.springs.preload)
    module_of_drive = [int(d[7]) - 1 for d in asm.drive_names]        # names drive_M<i><L/R>
    for D, direction in np.unique(key[window], axis=0):
        rows = window & np.all(key == (D, direction), axis=1)
        p = dataclasses.replace(asm.params, pipe_diameter=float(D))
        out["spring_moments"][rows] = spring_moments(p, k, q0)
        f = _module_forces(p, k, q0, float(math.pi - direction), _design_contacts(asm))
        if f is not None and f.unique:
            out["normal"][rows], out["traction"][rows] = f.normal, f.traction
            out["drive_torque"][rows] = [f.drive_torque[m] for m in module_of_drive]
        else:
            out["why_not"] = (f"in the {D * 1e3:g} mm pipe heading {math.degrees(direction):g} deg the straight "
                              "posture has " + ("no equilibrium with these springs and equal traction sharing (a "
                              "module's centre of pressure would lie beyond its contacts, or a drive beyond its "
                              "limit)" if f is None else "no unique equilibrium"))
    return out


@functools.lru_cache(maxsize=64)
@disk_cached
def _friction_needed(params, stiffness: tuple, preload: tuple, inclination: float, contacts: int,
                     sharing: str) -> float:
    # 1e-6 is three digits more than the summary needs, at half the bisection steps;
    # cached because a sweep runs the same springs many times, and every run of a
    # scenario asks the same (on disk: a run then neither solves an LP nor imports scipy)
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
    inclination = math.pi - float(asm.net.direction_at(s0))   # design frame: travel along +y
    p = dataclasses.replace(asm.params, pipe_diameter=float(asm.net.diameter(s0)))
    mu = float(asm.net.mu(s0))
    need = {sh: _friction_needed(p, tuple(asm.springs.stiffness), tuple(asm.springs.preload), inclination,
                                 _design_contacts(asm), sh)
            for sh in ("equal", "optimal")}
    finite = {sh: (v if math.isfinite(v) else None) for sh, v in need.items()}  # None: no mu holds
    return {"pipe_mu": mu, "diameter_m": p.pipe_diameter, "inclination_deg": math.degrees(inclination),
            "mu_needed_equal_sharing": finite["equal"], "mu_needed_optimal_sharing": finite["optimal"],
            "predicts_slip": bool(mu < need["equal"]),
            "note": "cosim.design.friction_needed for these springs at the start (straight pipe)"}


def summarize(asm: Assembly, out: Path, wall_time_s: float, invalid: InvariantViolation | None = None
              ) -> dict[str, Any]:
    """The run's figures and checks, read from its results in out (in blocks: the memory
    does not grow with the run's length). An invalid run (a physical invariant broken)
    has no checks: its verdict is 'invalid'."""
    scn = asm.scenario
    names = list(results_info(out)[1])
    stats = asm.can.stats() if asm.can is not None else None
    result, (first, last) = run_checks(asm, out, names, stats, checks_too=invalid is None)
    sim_time = last[0] - first[0]
    summary = {
        "scenario": scn.name, "description": scn.scenario.description,
        "status": "invalid" if invalid is not None else "completed",
        "sim_time_s": sim_time, "wall_time_s": wall_time_s,
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else math.inf,
        "distance_m": last[1] - first[1],
        "springs": {"design_mu": scn.springs.design_mu or DEFAULT_DESIGN_MU,
                    "stiffness_Nm_per_deg": [k * math.pi / 180 for k in asm.springs.stiffness],
                    "preload_deg": [math.degrees(q) for q in asm.springs.preload]},
    }
    if stats is not None:
        summary["can"] = stats
    if invalid is not None:
        return {**summary, "verdict": "invalid", "invalid": invalid.as_dict(), "checks": {}, "as_expected": {},
                "unexpected": []}
    as_expected = {k: bool(v["passed"] == getattr(scn.expect, k)) for k, v in result.items()}
    unexpected = [k for k, ok in as_expected.items() if not ok]
    return {**summary, "verdict": "unexpected" if unexpected else "as expected", "checks": result,
            "as_expected": as_expected, "unexpected": unexpected}


def _parameter(asm: Assembly, fmu: str, name: str) -> float:
    """A parameter's value in one of the run's FMUs: the scenario's, else the FMU's default."""
    comp = next(f for f in asm.fmus if f.name == fmu)
    if name in comp.parameters:
        return float(comp.parameters[name])
    return float(next(v.start for v in comp.model_description.modelVariables if v.name == name))


def run_checks(asm: Assembly, out: Path, names: list[str], stats: dict[str, Any] | None, *,
               checks_too: bool = True) -> tuple[dict[str, Any], tuple[tuple[float, float], tuple[float, float]]]:
    """Every check of a completed run (cosim.checks), by name, in one pass over its
    results in blocks; and the (time, arc length) of its first and last rows."""
    scn = asm.scenario
    g, c = scn.gait, scn.checks
    w_ref = f"{asm.drive_names[0]}.w_ref"
    torque = checks.DriveTorque(names, _parameter(asm, asm.drive_names[0], "tau_max"), c.saturation_max_s)
    slip = checks.NoSlip(names, g.start_s)
    hinge = checks.HingeLimits(names, math.radians(c.hinge_limit_deg))
    weight_share = asm.params.total_mass * asm.params.gravity / 3
    forces = checks.ContactForces(names, weight_share, c.contact_force_tolerance)
    speed = checks.VelocityTracking(c.velocity_tolerance_m_s)
    streams: list[Any] = [torque, slip, hinge, forces, speed] if checks_too else []
    faults = None
    if checks_too and asm.can is not None and asm.can.faults is not None:
        faults = checks.FaultChecks(asm.can, names, c.hold_drift_m)
        streams.append(faults)
    columns = sorted({"robot.ref.s", "robot.ref.v", w_ref, *(k for x in streams for k in x.columns)})
    steady = checks.SteadyWindow(g.speed_m_s)
    commanded, prev, first, last = 0.0, None, None, (0.0, 0.0)
    for blk in iter_results(out, columns, rows=CHECK_BLOCK_ROWS):
        t, s = blk["time_s"], blk["robot.ref.s"]
        if not t.size:
            continue
        # The commanded track speed as the drives saw it (w_ref x sprocket radius).
        v_cmd = blk["v_cmd"] = blk[w_ref] * asm.params.sprocket_radius
        first = first or (float(t[0]), float(s[0]))
        last = (float(t[-1]), float(s[-1]))
        tt, vv = (np.r_[prev[0], t], np.r_[prev[1], v_cmd]) if prev else (t, v_cmd)
        commanded += float(np.trapezoid(vv, tt))
        prev = (t[-1], v_cmd[-1])
        if not streams:
            continue
        window = steady(t, v_cmd) & checks.straight_window(asm.net, s, robot_span(asm.params))
        if c.steady_after_s is not None:
            window &= t >= c.steady_after_s
        b = checks.Block(blk, t, (blk["next_time_ns"] - blk["time_ns"]) / 1e9, window, quasi_static(asm, s, window))
        for x in streams:
            x.update(b)
    first = first or (0.0, 0.0)
    if not checks_too:
        return {}, (first, last)
    wanted = math.copysign(g.stop_after_m, g.speed_m_s or 1.0) if g.stop_after_m is not None else commanded
    travel = max(abs(wanted), straight_length(asm.params))
    result = {
        "drive_torque_within_saturation": torque.result(),
        "no_slip": {**slip.result(c.slip_tolerance * travel,
                                  f"[checks] slip_tolerance = {c.slip_tolerance:g} m/m x {travel:.4g} m "
                                  "(the commanded travel, at least the robot's length)"),
                    "quasi_static": quasi_static_slip(asm)},
        "hinge_within_limits": hinge.result(),
        "contact_forces_match_design": forces.result(),
        "velocity_tracking": speed.result(),
        "climbs": checks.climbs(last[1] - first[1], wanted),
    }
    if stats is not None and asm.can is not None:
        result["can_bus_within_design"] = checks.can_bus(stats, asm.can.period_ns / 1e9)
    if faults is not None:
        result.update(faults.results())
    return result, (first, last)
