"""The robot in MuJoCo, the experiments (the model: cosim.crosscheck.mujoco_model): the
vertical hold on the co-simulation's springs against the quasi-static forces, and as
referee of the elbow map's questions, the elbow passages of its grid (both directions, the
map's spring ratios, the creep speed) against the posture-solving quasi-static passage and,
given a map, the co-simulation."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.assembly import straight_length
from cosim.design import RobotParams, module_forces, torque_from_stiffness, vertical_design
from cosim.design.folds import mean_curvature, wall_fold
from cosim.design.model import Model, straight_gravity
from cosim.design.params import DEFAULT_DESIGN_MU
from cosim.design.vertical import VERTICAL, friction_needed
from cosim.invariants import MAX_PENETRATION_M

from .mujoco_model import CrosscheckError, PipeLayout, RobotSim, hinge_spring_mjcf, require_mujoco, robot_spec

__all__ = ["CrosscheckError", "PipeLayout", "RobotSim", "elbow", "hinge_spring_mjcf", "hold_mu_threshold",
           "require_mujoco", "robot_spec", "run_all", "vertical_hold"]

# The gait's speed ramp (cosim.scenario defaults: start 0.1 s, ramp 0.2 s), updated every
# 1 ms (the co-simulation's step): the servo follows a command step within 0.5 ms, so the
# host's 10 ms staircase would jerk the robot off the walls.
CONTROL_PERIOD = 1e-3
GAIT_START, GAIT_RAMP = 0.1, 0.2
# Vertical hold, sampled every SETTLE_STEP: "at rest" is a creep below REST_SPEED (3x the
# servo creep at the design load) over REST_WINDOW after HOLD_MIN_TIME; a slide beyond
# SLIDE_LIMIT ends the run as sliding.
SETTLE_STEP = 0.01
REST_SPEED = 1.0e-3
REST_WINDOW = 0.1
HOLD_MIN_TIME = 0.3
HOLD_MAX_TIME = 2.0
SLIDE_LIMIT = 0.05
# Elbow: stalled when M1's leading end advances less than STALL_FRACTION of the commanded
# travel over the commanded STALL_TRAVEL (at least STALL_WINDOW); the start as in the
# elbow scenarios (0.1 m before the elbow). Gravity in the model's pipe frame (its first
# leg along +y) for each elbow of the map.
STALL_WINDOW = 0.5
STALL_TRAVEL = 0.05
STALL_FRACTION = 0.1
ELBOW_GAP = 0.1
ELBOW_SPEED = 0.3
ELBOW_GRAVITY = {"v2h-up": (0.0, -1.0), "h2v-up": (1.0, 0.0)}


# ---------------------------------------------------------------- quasi-static side

def design_springs(params: RobotParams | None = None, mu: float = DEFAULT_DESIGN_MU):
    """The co-simulation's springs: equal traction sharing at the design mu."""
    return vertical_design(params or RobotParams(), mu=mu, sharing="equal")


def quasi_static_at_split(params: RobotParams, stiffness, preload, share) -> dict:
    """Module forces of the straight vertical pipe's statics with the springs fixed and the
    modules' traction split given (fractions of the weight): the quasi-static answer for
    the split MuJoCo made, by least squares on the project's equilibrium
    (cosim.design.statics). `unique`: no equilibrium with that split has other module sums."""
    model = Model.straight(params, params.submodules)
    eq, nc = model.eq, model.eq.n_contacts
    tau = torque_from_stiffness(np.asarray(stiffness, float), model.posture.spring_angles, np.asarray(preload, float))
    b = eq.rhs(straight_gravity(params.gravity, VERTICAL)) - eq.A[:, eq.tau] @ tau
    idx = np.arange(eq.n_unknowns)
    A0 = eq.A[:, np.r_[idx[eq.F], idx[eq.N], idx[eq.tau_h]]]
    S = np.zeros((3, nc))
    S[model.posture.contact_module, np.arange(nc)] = 1.0
    pad = np.zeros((3, A0.shape[1] - nc))
    A = np.vstack([A0, np.hstack([S, pad])])
    rhs = np.r_[b, np.asarray(share, float) * params.total_mass * params.gravity]
    z = np.linalg.lstsq(A, rhs, rcond=None)[0]
    _, sv, vt = np.linalg.svd(A)
    null = vt[int((sv > 1e-10 * sv[0]).sum()):].T
    sums = np.vstack([np.hstack([S, pad]), np.hstack([np.zeros((3, nc)), S, pad[:, nc:]])])
    return {"normal_N": _floats(S @ z[nc:2 * nc]), "traction_N": _floats(S @ z[:nc]),
            "residual_N": float(np.abs(A @ z - rhs).max()),
            "unique": bool(null.size == 0 or np.abs(sums @ null).max() < 1e-9)}


# ---------------------------------------------------------------- experiments

def _floats(values) -> list[float]:
    return [float(v) for v in np.ravel(values)]


def _settle(sim: RobotSim, max_time: float) -> tuple[bool, float]:
    """Run until M1's leading end creeps slower than REST_SPEED over REST_WINDOW (after
    HOLD_MIN_TIME), slides SLIDE_LIMIT, or max_time; returns (at rest, last speed m/s)."""
    lag = round(REST_WINDOW / SETTLE_STEP)
    ys, speed = [sim.lead()[1]], math.nan
    while sim.time < max_time - 1e-9:
        sim.step(SETTLE_STEP)
        ys.append(sim.lead()[1])
        if len(ys) <= lag:
            continue
        speed = (ys[-1] - ys[-1 - lag]) / REST_WINDOW
        if sim.time >= HOLD_MIN_TIME - 1e-9 and abs(speed) < REST_SPEED:
            return True, speed
        if abs(ys[-1] - ys[0]) > SLIDE_LIMIT:
            break
    return False, speed


def _average_contacts(sim: RobotSim, duration: float, samples: int = 20) -> tuple[np.ndarray, np.ndarray, float]:
    """Wheel normal forces and tractions averaged over `duration`, and the deepest penetration."""
    N, F, depth = np.zeros(len(sim.sub_names)), np.zeros(len(sim.sub_names)), 0.0
    for _ in range(samples):
        sim.step(duration / samples)
        n, f = sim.wheel_contacts()
        N, F, depth = N + n / samples, F + f / samples, max(depth, sim.penetration())
    return N, F, depth


def vertical_hold(mu: float = DEFAULT_DESIGN_MU, params: RobotParams | None = None, *,
                  max_time: float = HOLD_MAX_TIME, fold: str = "welded") -> dict:
    """The robot in a vertical straight pipe on the designed springs, wheels commanded to
    zero speed, until at rest (or sliding). Module normal forces and tractions from
    MuJoCo's contact forces against the quasi-static model's for the same springs."""
    params = params or RobotParams()
    design = design_springs(params)
    pipe = PipeLayout(params.pipe_diameter, bottom=-1.5, top=0.1)
    sim = RobotSim(robot_spec(params, design.stiffness, design.preload, mu, lead_y=0.0, fold=fold), pipe)
    at_rest, speed = _settle(sim, max_time)
    N, F, depth = _average_contacts(sim, REST_WINDOW / 2)
    slide = float(sim.lead()[1] - sim.lead0[1])
    mod_N, mod_F = sim.module_sums(N), sim.module_sums(F)
    share = mod_F / mod_F.sum() if mod_F.sum() > 1e-9 else np.full(3, math.nan)
    rec = {"mu": float(mu), "fold_hinges": fold, "holds": bool(at_rest and abs(slide) < SLIDE_LIMIT),
           "at_rest": bool(at_rest), "time_s": sim.time, "slide_m": slide, "final_speed_m_s": float(speed),
           "module_wall_slip_m": _floats(sim.module_sums(sim.wheel_slip()) / params.submodules),
           "max_penetration_m": depth, "weight_N": params.total_mass * params.gravity,
           "springs": {"stiffness_Nm_per_rad": list(design.stiffness), "preload_rad": list(design.preload)},
           "mujoco": {"normal_N": _floats(mod_N), "traction_N": _floats(mod_F), "traction_total_N": float(mod_F.sum()),
                      "traction_share": _floats(share),
                      "friction_use": _floats(np.abs(mod_F) / (mu * np.maximum(mod_N, 1e-12))),
                      "wheel_normal_N": _floats(N), "wheel_traction_N": _floats(F)}}
    rec.update(_quasi_static_record(params, design, mod_N, mod_F, share, at_rest))
    return rec


def _quasi_static_record(params: RobotParams, design, mod_N: np.ndarray, mod_F: np.ndarray, share,
                         at_rest: bool) -> dict:
    """The quasi-static forces of the same springs, and MuJoCo's errors against them (only
    at rest: a sliding robot is not in a static equilibrium)."""
    k, q0, n = design.stiffness, design.preload, params.submodules
    qs = module_forces(params, k, q0, contacts=n, sharing="equal")
    need = {s: friction_needed(params, k, q0, contacts=n, sharing=s) for s in ("equal", "optimal")}
    out: dict[str, Any] = {"quasi_static": None, "normal_rel_error": None, "traction_total_rel_error": None,
                           "quasi_static_at_mujoco_split": None, "normal_rel_error_at_split": None}
    if qs is not None:
        out["quasi_static"] = {"sharing": "equal", "normal_N": list(qs.normal), "traction_N": list(qs.traction),
                               "traction_total_N": float(sum(qs.traction)), "unique": qs.unique,
                               "mu_needed_equal": need["equal"], "mu_needed_optimal": need["optimal"]}
    if qs is not None and at_rest:
        out["normal_rel_error"] = _floats(mod_N / np.array(qs.normal) - 1.0)
        out["traction_total_rel_error"] = float(mod_F.sum() / sum(qs.traction) - 1.0)
    if at_rest:
        at = quasi_static_at_split(params, k, q0, share)
        out["quasi_static_at_mujoco_split"] = at
        out["normal_rel_error_at_split"] = _floats(mod_N / np.array(at["normal_N"]) - 1.0)
    return out


def hold_mu_threshold(lo: float = 0.2, hi: float = DEFAULT_DESIGN_MU, tol: float = 0.01) -> dict:
    """The wall mu below which MuJoCo's robot slides on the design springs, bracketed to
    `tol` by bisection (holding is taken to be monotone in mu)."""
    holds = {}

    def test(mu: float) -> bool:
        holds[round(mu, 6)] = vertical_hold(mu)["holds"]
        return holds[round(mu, 6)]

    if not test(hi) or test(lo):
        return {"holds_at": None, "slides_at": None, "runs": holds}
    while hi - lo > tol:
        mid = (lo + hi) / 2
        lo, hi = (lo, mid) if test(mid) else (mid, hi)
    return {"holds_at": hi, "slides_at": lo, "runs": holds}


class ElbowGait:
    """The co-simulation host's gait (cosim.assembly.Gait) on the measured positions: a
    speed ramp; in the bend each module's tracks at (1 -/+ kappa D/2) of the crawl speed
    (inner / outer wall) and each fold hinge at the angle that puts its two submodules on
    their wall circle (cosim.design.folds.wall_fold)."""

    def __init__(self, sim: RobotSim, speed: float):
        self.sim, self.speed = sim, speed
        p = sim.spec.params
        self.params = p
        self.ls, self.r = p.module_length / p.submodules, p.module_diameter / 2
        self.half_D = p.pipe_diameter / 2

    def crawl_speed(self, t: float) -> float:
        return 0.0 if t < GAIT_START else self.speed * min(1.0, (t - GAIT_START) / GAIT_RAMP)

    def apply(self) -> None:
        sim, d = self.sim, self.sim.data
        v = self.crawl_speed(sim.time)
        s_wheel = np.array([sim.pipe.s_of(c) for c in sim.centres()])
        for i in range(3):
            sel = sim.sub_module == i
            s = s_wheel[sel]
            kappa = float(mean_curvature(sim.pipe.heading, s.min() - self.ls / 2, s.max() + self.ls / 2))
            d.ctrl[sim.drive[sel]] = sim.side[sel] * v * (1.0 - kappa * sim.side[sel][0] * self.half_D) / self.r
        for a, j, side in zip(sim.fold_act, sim.fold_joint, sim.fold_side):
            s_h = sim.pipe.s_of(d.xanchor[j][:2])
            k_h = mean_curvature(sim.pipe.heading, np.array([s_h - self.ls / 2]), np.array([s_h + self.ls / 2]))
            d.ctrl[a] = float(wall_fold(k_h, np.array([side]), self.params)[0])


def map_springs(ratio: float = 1.0, params: RobotParams | None = None) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The co-simulation's springs with J2 and J3 times `ratio` ([springs] moment_ratio)."""
    design = design_springs(params)
    k = np.asarray(design.stiffness) * np.array([1.0, ratio, ratio, 1.0])
    return tuple(map(float, k)), tuple(map(float, design.preload))


def elbow(direction: str, inner_wall_radius: float, mu: float, params: RobotParams | None = None, *, ratio: float = 1.0,
          speed: float = ELBOW_SPEED, margin: float | None = None, time_limit: float | None = None) -> dict:
    """Through a 90 deg elbow of inner-wall radius inner_wall_radius, v2h-up (climb, then
    horizontal) or h2v-up, M1/M3 on the inner wall, the co-simulation's springs with J2, J3
    times `ratio`, the gait at `speed`. Passes when M1's leading end is `margin` (default:
    the robot's length, so that its trailing end has left the elbow) past the elbow's exit
    within `time_limit` (default 1.5x the time the travel needs); stalls when it stops
    advancing; invalid when a wheel sinks MAX_PENETRATION_M into a wall."""
    if direction not in ELBOW_GRAVITY:
        raise CrosscheckError(f"elbow direction must be one of {', '.join(ELBOW_GRAVITY)}, got {direction!r}")
    params = params or RobotParams()
    k, q0 = map_springs(ratio, params)
    length = straight_length(params)
    margin = length if margin is None else margin
    pipe = PipeLayout(params.pipe_diameter, bottom=-(ELBOW_GAP + length + 0.1), inner_wall_radius=inner_wall_radius,
                      exit_length=margin + length + 0.1)
    sim = RobotSim(robot_spec(params, k, q0, mu, lead_y=-ELBOW_GAP, fold="servo", gravity=ELBOW_GRAVITY[direction]),
                   pipe)
    s0, target = pipe.s_of(sim.lead0), pipe.elbow_length + margin
    limit = time_limit or GAIT_START + GAIT_RAMP + 1.5 * (target - s0) / speed
    outcome, trace = _drive(sim, ElbowGait(sim, speed), target, limit)
    return {"direction": direction, "inner_wall_radius_m": float(inner_wall_radius), "mu": float(mu),
            "spring_ratio": float(ratio),
            "speed_m_per_s": float(speed), "outcome": outcome, "passed": outcome == "passed",
            "stalled": outcome == "stalled", "distance_m": trace["s"] - s0, "required_m": target - s0,
            "time_s": sim.time, "time_limit_s": float(limit), "lead_past_elbow_exit_m": trace["s"] - pipe.elbow_length,
            "max_fold_deg": math.degrees(trace["fold"]), "max_penetration_m": trace["depth"],
            "max_wheel_slip_m": float(np.abs(sim.wheel_slip()).max())}


def _drive(sim: RobotSim, gait: ElbowGait, target: float, limit: float) -> tuple[str, dict]:
    """Step the gait until M1's leading end reaches `target`, stalls, or time runs out."""
    window = max(STALL_WINDOW, STALL_TRAVEL / gait.speed)
    lag = round(window / CONTROL_PERIOD)
    hist = [sim.pipe.s_of(sim.lead())]
    depth = fold = 0.0
    fold_q = sim.model.jnt_qposadr[sim.fold_joint]
    outcome = "time limit"
    while sim.time < limit:
        gait.apply()
        sim.step(CONTROL_PERIOD)
        hist.append(sim.pipe.s_of(sim.lead()))
        depth = max(depth, sim.penetration())
        fold = max(fold, float(np.abs(sim.data.qpos[fold_q]).max(initial=0.0)))
        if depth > MAX_PENETRATION_M:
            outcome = "invalid"
        elif hist[-1] >= target:
            outcome = "passed"
        elif sim.time > GAIT_START + GAIT_RAMP + window and \
                hist[-1] - hist[-1 - lag] < STALL_FRACTION * gait.speed * window:
            outcome = "stalled"
        if outcome != "time limit":
            break
    return outcome, {"s": float(hist[-1]), "depth": depth, "fold": fold}


ELBOW_CASES = ((0.06, 0.7), (0.06, 0.9), (0.09, 0.7), (0.09, 0.9))
HOLD_MUS = (DEFAULT_DESIGN_MU, 0.3)
OUTCOME = {"passed": "pass", "stalled": "stall", "time limit": "stall", "invalid": "invalid"}


def map_grid(study: Any = None) -> tuple[list[tuple[str, float, float, float]], float]:
    """The elbow map's points (direction, Rc, spring ratio, mu) and its creep speed, from its
    study (default the quick map's: cosim/tuning/studies/elbow_map_quick.toml)."""
    import itertools

    from cosim.tuning.elbow_map import RATIO_PATH, SPEED_PATH, elbow_case, load_study, speeds
    from cosim.tuning.study import scenario_with

    study = study or load_study(quick=True)
    values = {p.path: list(p.grid()) for p in study.params}
    rc_path = next(p for p in values if p.endswith("inner_wall_radius"))
    directions = [elbow_case(scenario_with(ref, study.overrides)).direction for ref in study.scenarios]
    creep = speeds([{"speed_m_per_s": v} for v in values.get(SPEED_PATH, [])])["creep"]
    if creep is None:
        raise CrosscheckError(f"{study.where}: the map runs no creep speed (a speed whose half it also runs)")
    grid = itertools.product(directions, values[rc_path], values.get(RATIO_PATH, [1.0]), values["pipe.mu"])
    return [(d, float(rc), float(r), float(mu)) for d, rc, r, mu in grid], float(creep)


def _referee_one(case: tuple[str, float, float, float], speed: float) -> dict:
    """One point of the map in MuJoCo, beside the posture-solving passage of the same springs."""
    from cosim.design.passage import elbow_free_passage

    direction, rc, ratio, mu = case
    params = RobotParams()
    e = elbow(direction, rc, mu, params, ratio=ratio, speed=speed)
    qs = elbow_free_passage(params, mu, rc, map_springs(ratio, params), direction=direction, side="inner")
    return {**e, "mujoco": OUTCOME[e["outcome"]], "quasi_static": "pass" if qs.passes() else "stall"}


def referee(cases: list[tuple[str, float, float, float]], speed: float, map_doc: dict | None = None,
            workers: int | None = None) -> dict:
    """MuJoCo through each elbow of the map at `speed` (in worker processes), beside the
    posture-solving passage of the same springs (cosim.design.passage) and, given the map's
    JSON (cosim elbow-map --json), the co-simulation at the same point and speed; the
    agreements, over the points both answer with a pass or a stall."""
    import concurrent.futures
    import multiprocessing
    import os

    n = max(1, min(workers or os.cpu_count() or 1, len(cases)))
    if n == 1:
        runs = [_referee_one(c, speed) for c in cases]
    else:
        with concurrent.futures.ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("forkserver")) as pool:
            runs = list(pool.map(_referee_one, cases, [speed] * len(cases)))
    dyn = [p for p in (map_doc or {}).get("points", []) if "error" not in p and p.get("speed_m_per_s") is not None
           and math.isclose(p["speed_m_per_s"], speed)]
    for r in runs:
        match = [p["dynamic"] for p in dyn if p["direction"] == r["direction"] and all(
            math.isclose(p[a], r[b]) for a, b in (("Rc_m", "inner_wall_radius_m"), ("spring_ratio", "spring_ratio"),
                                                  ("mu", "mu")))]
        r["dynamic"] = match[0] if match else None

    def agree(other: str) -> tuple[float | None, int]:
        both = [r for r in runs if r["mujoco"] in ("pass", "stall") and r[other] in ("pass", "stall")]
        return (sum(r["mujoco"] == r[other] for r in both) / len(both) if both else None), len(both)

    (qs_agree, n_qs), (dyn_agree, n_dyn) = agree("quasi_static"), agree("dynamic")
    return {"speed_m_per_s": speed, "runs": runs, "agreement_quasi_static": qs_agree, "points_quasi_static": n_qs,
            "agreement_dynamic": dyn_agree, "points_dynamic": n_dyn}


def run_all(hold_mus=HOLD_MUS, elbow_cases=ELBOW_CASES, threshold: bool = True, fold_servo_hold: bool = True,
            referee_map: tuple[list, float, dict | None] | None = None) -> dict:
    """The experiments of the cross-check as one JSON-ready record; referee_map: (cases,
    speed, the map's JSON or None) to referee the elbow map."""
    mj = require_mujoco()
    out = {"mujoco_version": mj.__version__, "design_mu": DEFAULT_DESIGN_MU,
           "vertical_hold": [vertical_hold(mu) for mu in hold_mus],
           "elbow_v2h": [elbow("v2h-up", rc, mu) for rc, mu in elbow_cases]}
    if fold_servo_hold:
        out["vertical_hold_fold_servo"] = vertical_hold(DEFAULT_DESIGN_MU, fold="servo")
    if threshold:
        out["hold_mu_threshold"] = hold_mu_threshold()
    if referee_map is not None:
        out["elbow_map"] = referee(*referee_map)
    return out
