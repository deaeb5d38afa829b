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
from cosim.assembly import Assembly, build, contact_stiffness, hinge_loop, straight_length
from cosim.design.cache import disk_cached
from cosim.design.drives import Gearmotor
from cosim.design.model import inclination_record
from cosim.design.passage import free_passage, straight_crawl
from cosim.design.vertical import friction_needed, module_forces
from cosim.invariants import remedy
from cosim.master import DiskFullError, InvariantViolation, Master, iter_results, results_info, write_json
from cosim.master.results import disk_full
from cosim.master.signals import Terminated, deferred
from cosim.plot_job import PlotJob, title_of
from cosim.run_dir import held, run_dir
from cosim.scenario import Scenario, load

RESULTS = Path(__file__).resolve().parents[1] / "results"
SNAPSHOT_INTERVAL_S = 0.25
# The CSV is for people and other tools (every 50th step: 20 rows per simulated second);
# results.h5 keeps every step. Formatting the CSV is the costly part of recording.
CSV_EVERY = 50
# Rows per block when the checks read a run (64 kB per column read).
CHECK_BLOCK_ROWS = 8192
# Body poses kept for the plots: thinned to every other one when there are more.
MAX_SNAPSHOTS = 64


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
    """Co-simulate a scenario into out_dir (default results/<name>) and return its summary,
    after drawing its plots (simulate, then draw_plots).

    Whatever ends the run (its end, an error, Ctrl-C, SIGTERM, a full disk), the results
    up to then, status.json and the CAN logs are in out_dir; summary.json and the plots
    follow a run that ended (completed, or invalid)."""
    summary, job = simulate(scn, out_dir, tqdm=tqdm)
    if plots:
        draw_plots(job)
    return summary


def simulate(scn: Scenario | str, out_dir: Path | None = None, *, tqdm: bool = True
             ) -> tuple[dict[str, Any], PlotJob]:
    """The run up to its verdict: co-simulated, checked, summary.json written; returns
    the summary and its plots to draw (draw_plots, here or in another process)."""
    scn = load(scn) if isinstance(scn, (str, Path)) else scn
    t_setup = time.perf_counter()
    asm = build(scn)   # bad input is refused before an earlier run's files are touched
    with run_dir(Path(out_dir) if out_dir is not None else RESULTS / scn.name) as out:
        return _run(asm, out, t_setup, tqdm=tqdm)


def draw_plots(job: PlotJob, only: tuple[str, ...] | None = None) -> list[Path]:
    """A run's plots (cosim.run_plots.PLOTS names; default all) into its directory, held
    against another run (not against its other plots); a stop while they are drawn marks
    the run 'interrupted'."""
    from cosim import run_plots

    with held(job.out, shared=True):
        try:
            return run_plots.plot_run(job, only)
        except (KeyboardInterrupt, Terminated):
            stopped_after_the_run(job.out)
            raise


def _plot_job(asm: Assembly, out: Path, snapshots: _Snapshots, invalid: dict | None) -> PlotJob:
    return PlotJob(out=out, title=title_of(asm.scenario.name, invalid), net=asm.net, mirrored=asm.mirrored,
                   drive_names=tuple(asm.drive_names), sea_names=tuple(asm.sea_names),
                   sprocket_radius=asm.params.sprocket_radius,
                   tau_max=asm.scenario.actuators.get("DriveMotor", {}).get("tau_max", 1.0),
                   hinge_limit_deg=asm.scenario.checks.hinge_limit_deg, snapshots=tuple(snapshots))


def _run(asm: Assembly, out: Path, t_setup: float, *, tqdm: bool) -> tuple[dict[str, Any], PlotJob]:
    """The run itself, into its prepared and held directory."""
    scn = asm.scenario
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
                                         "springs_preload_rad": list(asm.springs.preload),
                                         "robot": dataclasses.asdict(asm.params)})
                wall = res.wall_time_s
            except InvariantViolation as exc:  # the physics broke: the results are kept, the run is invalid
                invalid, wall = exc, time.perf_counter() - wall0
    except BaseException:
        _close_logs(asm, failing=True)
        raise
    _close_logs(asm, failing=False)
    snapshots.last(master.time_ns)
    try:
        summary = summarize(asm, out, wall, invalid)  # the run itself (initialize + steps)
        summary["setup_time_s"] = setup_s  # loading the FMUs, compiling/loading the robot
        write_json(out / "summary.json", summary)
    except (KeyboardInterrupt, Terminated):
        stopped_after_the_run(out)
        raise
    return summary, _plot_job(asm, out, snapshots, summary.get("invalid"))


def stopped_after_the_run(out: Path) -> None:
    """status.json of a run stopped while its checks, summary or plots were made: the
    time series is whole, the run is 'interrupted' (what the command line says)."""
    with deferred(discard=True):
        try:
            status = json.loads((out / "status.json").read_text())
        except (OSError, ValueError):
            status = {}
        write_json(out / "status.json", {**status, "status": "interrupted",
                                         "note": "stopped after the simulation, while its checks, summary or plots "
                                                 "were made: results.h5 is whole, summary.json may be missing"})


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


def crawl_reference(asm: Assembly):
    """reference(pipe, split) for cosim.checks.ContactForces: the free chain's steady crawl
    (cosim.design.passage.straight_crawl) with the run's robot (its modules, contacts,
    springs and hinge loops) in the pipe (D, direction, mu), with the run's traction split."""
    rob = asm.scenario.robot
    contacts = rob.rigid_contacts if rob.modules == "rigid" else rob.submodule_contacts
    springs = (tuple(asm.springs.stiffness), tuple(asm.springs.preload))
    hinge, stiffness = hinge_loop(asm.scenario), contact_stiffness(asm.scenario)

    def reference(pipe: tuple[float, float, float], split: tuple[float, ...] | None):
        D, direction, mu = pipe
        return straight_crawl(dataclasses.replace(asm.params, pipe_diameter=D), springs, mu, direction,
                              modules=rob.modules, contacts=contacts, hinge=hinge, split=split,
                              contact_stiffness=stiffness)
    return reference


def quasi_static(asm: Assembly, s_lead: np.ndarray, window: np.ndarray) -> dict[str, Any]:
    """What the checks need of the quasi-static models where window is set, per sample:
    (n, 3) 'pipe' under the robot's middle, (diameter, direction, mu) of the straight pipe
    there (the contact forces' reference, crawl_reference, is solved there), and (n, 6)
    'drive_torque' (per drive, in asm.drive_names order) of the rigid statics with equal
    traction sharing. NaN outside the window and where a model has no answer."""
    n = len(s_lead)
    out: dict[str, Any] = {"pipe": np.full((n, 3), np.nan), "drive_torque": np.full((n, len(asm.drive_names)), np.nan)}
    if not np.any(window):
        return out
    mid = np.clip(s_lead - robot_span(asm.params) / 2, 0.0, asm.net.total_length)
    key = np.column_stack([asm.net.diameter(mid), asm.net.direction_at(mid), asm.net.mu(mid)]).round(9)
    out["pipe"][window] = key[window]
    k, q0 = tuple(asm.springs.stiffness), tuple(asm.springs.preload)
    module_of_drive = [int(d[7]) - 1 for d in asm.drive_names]        # names drive_M<i><L/R>
    for D, direction, _mu in np.unique(key[window], axis=0):
        rows = window & np.all(key[:, :2] == (D, direction), axis=1)
        p = dataclasses.replace(asm.params, pipe_diameter=float(D))
        f = _module_forces(p, k, q0, float(math.pi - direction), _design_contacts(asm))
        if f is not None and f.unique:
            out["drive_torque"][rows] = [f.drive_torque[m] for m in module_of_drive]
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
    return {"pipe_mu": mu, "diameter_m": p.pipe_diameter, **inclination_record(inclination),
            "mu_needed_equal_sharing": finite["equal"], "mu_needed_optimal_sharing": finite["optimal"],
            "predicts_slip": bool(mu < need["equal"]),
            "note": "cosim.design.friction_needed for these springs at the start (straight pipe)"}


def _route(net, s0: float, s1: float):
    """The network's pieces as a cosim.design.path.PipePath, when from s0 to s1 it is
    straights and elbows of one diameter (None otherwise: a reducer changes the chain's
    length along the pipe, which no passage model here follows)."""
    from cosim.design.path import Piece, PipePath
    from cosim.pipe import Elbow, Straight

    on = [ps for ps in net.placed if ps.s_end > s0 - 1e-12 and ps.s_start < s1 + 1e-12]
    if not all(isinstance(ps.segment, (Straight, Elbow)) for ps in on) or \
            len({round(ps.segment.diameter, 9) for ps in on}) != 1:
        return None
    pieces = tuple(Piece(ps.start, ps.direction_start, ps.length,
                         ps.segment.angle / abs(ps.segment.angle) / ps.segment.centreline_radius
                         if isinstance(ps.segment, Elbow) else 0.0) for ps in net.placed)
    return PipePath(pieces, float(on[0].segment.diameter))


@functools.lru_cache(maxsize=32)
@disk_cached
def _passage(params, path, springs: tuple, mu: float, s0: float, s1: float, hinge, contacts: int, stiffness: float):
    return free_passage(params, path, (np.asarray(springs[0]), np.asarray(springs[1])), mu, s0, s1, hinge=hinge,
                        submodule_contacts=contacts, contact_stiffness=stiffness)


def bend_scrub(asm: Assembly, travel: float) -> dict[str, Any] | None:
    """What the posture-solving passage (cosim.design.passage) says of the run's route when
    it bends: the slip its geometry and postures force on the tracks (the part of a bend's
    slip that is kinematic, not lost grip) and whether, creeping, the robot gets through.
    None on a straight route of one diameter (nothing forced), and for rigid modules (no
    passage model); a route through a reducer is named as such, with nothing allowed."""
    net, rob, s0 = asm.net, asm.scenario.robot, asm.s_start
    s1 = min(s0 + travel, net.total_length)
    bends = np.abs(net.curvature(np.linspace(max(s0 - straight_length(asm.params), 0.0), s1, 400))) > 1e-9
    narrows = np.abs(net.diameter_slope(np.linspace(max(s0 - straight_length(asm.params), 0.0), s1, 400))) > 1e-9
    if not (np.any(bends) or np.any(narrows)) or rob.modules != "foldable":
        return None
    path = _route(net, max(s0 - straight_length(asm.params), 0.0), s1)
    if path is None:
        return {"allowance_m": 0.0, "note": "the route passes a reducer, whose change of diameter changes the "
                                            "chain's length along the pipe; no passage model here follows it, so "
                                            "nothing is allowed for the slip it forces"}
    mu = float(np.min(net.mu(np.linspace(s0 - straight_length(asm.params), s1, 200).clip(0.0, net.total_length))))
    fp = _passage(asm.params, path, (tuple(asm.springs.stiffness), tuple(asm.springs.preload)), mu, float(s0),
                  float(s1), hinge_loop(asm.scenario), rob.submodule_contacts, contact_stiffness(asm.scenario))
    forced = fp.scrub.sum(axis=0)
    d = fp.to_dict()
    return {"allowance_m": float(forced.sum()), "per_module_m": forced.tolist(), "mu": mu,
            "passes_creeping": d["passes"], "stall_s_m": d["stall_s_m"], "stall_why": d["stall_why"],
            "reached_s_m": float(fp.s[-1]),
            "note": "cosim.design.passage.free_passage over the route at the lowest wall mu on it: the gross slip "
                    "one track speed per module forces while the postures follow the bend, summed over the three "
                    "tracks (any one may take it all: statics does not say which slides)"}


def _slip_cause(slip: dict[str, Any]) -> str:
    """Why the tracks slid more than allowed, from the quasi-static models beside the check."""
    where = slip["tracks"][slip["track"]].get("where_s_m")
    what = (f"track {slip['track']} slid {slip['value'] * 1e3:.0f} mm (allowed {slip['limit'] * 1e3:.1f} mm)"
            + ("" if where is None else f", with M1's leading end at s = {where[0]:.3f} .. {where[1]:.3f} m"))
    scrub, qs = slip.get("bend_scrub"), slip.get("quasi_static")
    if scrub and scrub.get("passes_creeping") is False:
        return (f"{what}: creeping, the robot would stall at s = {scrub['stall_s_m']:.3f} m of the bend "
                f"({scrub['stall_why']})")
    if scrub and scrub.get("allowance_m") == 0.0 and "reducer" in scrub.get("note", ""):
        return f"{what}: {scrub['note']}"
    if qs and qs.get("predicts_slip"):
        need, best = qs["mu_needed_equal_sharing"], qs["mu_needed_optimal_sharing"]
        held = ("no mu holds them with equal traction sharing" if need is None
                else f"they hold the robot with equal traction sharing from mu = {need:.2f}")
        return (f"{what}: the springs are short of friction where it starts: {held}"
                + ("" if best is None else f" (with the best split from {best:.2f})") + f", the wall has "
                f"{qs['pipe_mu']:g}")
    return f"{what}: lost grip, beyond what the bend's geometry forces"


def summarize(asm: Assembly, out: Path, wall_time_s: float, invalid: InvariantViolation | None = None
              ) -> dict[str, Any]:
    """The run's figures and checks, read from its results in out (in blocks: the memory
    does not grow with the run's length). An invalid run (a physical invariant broken)
    has no verdict of its checks ('invalid'); it keeps those that can be judged on the run
    up to the violation (`checks_to_violation`), the quasi-static answer on its springs
    and what to change (`remedy`)."""
    scn = asm.scenario
    names = list(results_info(out)[1])
    stats = asm.can.stats() if asm.can is not None else None
    result, (first, last) = run_checks(asm, out, names, stats)
    sim_time = last[0] - first[0]
    summary = {
        "scenario": scn.name, "description": scn.scenario.description,
        "status": "invalid" if invalid is not None else "completed",
        "sim_time_s": sim_time, "wall_time_s": wall_time_s,
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else math.inf,
        "distance_m": last[1] - first[1],
        "springs": {"design_mu": scn.springs.design_mu,
                    "stiffness_Nm_per_deg": [k * math.pi / 180 for k in asm.springs.stiffness],
                    "preload_deg": [math.degrees(q) for q in asm.springs.preload]},
    }
    if stats is not None:
        summary["can"] = stats
    if invalid is not None:
        v, qs = invalid.as_dict(), quasi_static_slip(asm)
        judged = {k: c for k, c in result.items() if k not in UNJUDGED_WHEN_INVALID}
        return {**summary, "verdict": "invalid", "invalid": v, "checks": {}, "as_expected": {}, "unexpected": [],
                "checks_to_violation": judged, "quasi_static": qs, "remedy": remedy(v, qs)}
    design_failed = [k for k, v in result.items() if k not in checks.MODEL_CHECKS and not v["passed"]]
    expected = scn.expect.checks()
    as_expected = {k: bool(v["passed"] == expected[k]) for k, v in result.items()}
    unexpected = [k for k, ok in as_expected.items() if not ok]
    return {**summary, "verdict": "unexpected" if unexpected else "as expected", "checks": result,
            "as_expected": as_expected, "unexpected": unexpected,
            "design": {"holds": not design_failed, "failed": design_failed},
            **({"expected_failures_why": scn.expect.why} if scn.expect.why else {})}


def _parameter(asm: Assembly, fmu: str, name: str) -> float:
    """A parameter's value in one of the run's FMUs: the scenario's, else the FMU's default."""
    comp = next(f for f in asm.fmus if f.name == fmu)
    if name in comp.parameters:
        return float(comp.parameters[name])
    return float(next(v.start for v in comp.model_description.modelVariables if v.name == name))


def gearmotor(asm: Assembly, fmu: str) -> Gearmotor:
    """The steady-state parameters of one of the run's gearmotor FMUs."""
    return Gearmotor.of({f.name: _parameter(asm, fmu, f.name) for f in dataclasses.fields(Gearmotor)})


# Checks of a whole run that a run cut short by a violation cannot answer.
UNJUDGED_WHEN_INVALID = ("climbs", "can_bus_within_design")


def run_checks(asm: Assembly, out: Path, names: list[str], stats: dict[str, Any] | None, *,
               checks_too: bool = True) -> tuple[dict[str, Any], tuple[tuple[float, float], tuple[float, float]]]:
    """Every check of a completed run (cosim.checks), by name, in one pass over its
    results in blocks; and the (time, arc length) of its first and last rows."""
    scn = asm.scenario
    g, c = scn.gait, scn.checks
    w_ref = f"{asm.drive_names[0]}.w_ref"
    torque = checks.DriveTorque(names, _parameter(asm, asm.drive_names[0], "tau_max"), c.saturation_max_s,
                                gearmotor(asm, asm.drive_names[0]))
    slip = checks.NoSlip(names, g.start_s)
    hinge = checks.HingeLimits(names, math.radians(c.hinge_limit_deg))
    weight_share = asm.params.total_mass * asm.params.gravity / 3
    forces = checks.ContactForces(names, weight_share, c.contact_force_tolerance, crawl_reference(asm))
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
    scrub = bend_scrub(asm, abs(wanted)) if not g.descend else None
    forced = 0.0 if scrub is None else scrub["allowance_m"]
    result = {
        "drive_torque_within_saturation": torque.result(),
        "no_slip": {**slip.result(c.slip_tolerance * travel + forced,
                                  f"[checks] slip_tolerance = {c.slip_tolerance:g} m/m x {travel:.4g} m "
                                  "(the commanded travel, at least the robot's length)"
                                  + ("" if scrub is None else f" + {forced * 1e3:.1f} mm the bend's geometry forces "
                                     "(bend_scrub)")),
                    "quasi_static": quasi_static_slip(asm), "bend_scrub": scrub},
        "hinge_within_limits": hinge.result(),
        "contact_forces_match_design": forces.result(),
        "velocity_tracking": speed.result(),
        "climbs": checks.climbs(last[1] - first[1], wanted),
    }
    if stats is not None and asm.can is not None:
        result["can_bus_within_design"] = checks.can_bus(stats, asm.can.period_ns / 1e9)
    if faults is not None:
        result.update(faults.results())
    _causes(result)
    return result, (first, last)


def _causes(result: dict[str, Any]) -> None:
    """A physical cause on every failed check that has none of its own, from the others."""
    slip = result["no_slip"]
    if not slip["passed"]:
        slip["cause"] = _slip_cause(slip)
    slid = "" if slip["passed"] else f"; {slip['cause']}"
    climb = result["climbs"]
    if not climb["passed"]:
        climb["cause"] = f"it travelled {climb['value']:.3f} m where {climb['limit']:.3f} m was needed{slid}"
    speed = result["velocity_tracking"]
    if not speed["passed"] and speed["value"] is not None:
        speed["cause"] = (f"in steady crawling the robot moved up to {speed['value']:.3g} m/s off its tracks' speed"
                          + (slid or ": the drives' loops did not hold it"))
    bus = result.get("can_bus_within_design")
    if bus is not None and not bus["passed"]:
        bus["cause"] = ", ".join(why for bad, why in (
            (bus["lost_frames"], f"{bus['lost_frames']} frames lost"),
            (bus["bad_frames"], f"{bus['bad_frames']} frames refused as bad"),
            (bus["value"] > bus["limit"], f"load {bus['value']:.0%} above {bus['limit']:.0%}"),
            (bus["worst_cyclic_latency_s"] > bus["control_period_s"],
             f"a cyclic frame {bus['worst_cyclic_latency_s'] * 1e3:.1f} ms late")) if bad)
