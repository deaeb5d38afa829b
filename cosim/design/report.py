"""docs/paper-reproduction.md: the paper's numbers beside ours, with the reasons.

Deterministic output (no dates, no timings), so that regenerating it after a change
shows in the diff exactly which numbers moved. `report_values` computes every number the
report shows; templates/paper_reproduction.md.j2 holds the text and formats them.
"""
from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from pathlib import Path
from typing import Any, cast

import jinja2
import numpy as np

from . import paper
from .config import Settings
from .errors import PostureError
from .friction import FrictionLimit, friction_limit, paper_springs_limit
from .geometry import bend_geometry, min_inner_wall_radius
from .params import RobotParams
from .sweep import ILL_DEFLECTION, QUADRANTS, bend_sweep, elbow_of, rc_radii
from .vertical import VerticalDesign, vertical_design

_PER_DEG = math.pi / 180
TEMPLATE = "paper_reproduction.md.j2"
DESIGN_MUS = (0.4, 0.5, 0.55, 0.6, 0.7, 0.8, 0.9, 1.0)
# The design mu that reproduces the paper's printed torques best is looked for over this
# range, to this step (the least-squares misfit has one minimum there).
FIT_RANGE, FIT_STEP = (0.4, 0.7), 0.005


# -- formatting (the template's filters) -----------------------------------------------

def _fmt(v: float, spec: str) -> str:
    return format(v, spec)


def _num(v: float | None, digits: int = 4) -> str:
    """Fixed-point with `digits` decimals; "-" for a missing or non-finite value."""
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}f}"


def _pct(v: float) -> str:
    return f"{v:+.1f} %"


def _deg_ranges(r: list[tuple[float, float]]) -> str:
    """phi intervals (rad) in degrees; an interval through 0 is split at 360."""
    def one(a: float, b: float) -> str:
        a, b = math.degrees(a), math.degrees(b)
        return f"{a:.0f}-{b:.0f}" if a <= b else f"{a:.0f}-360, 0-{b:.0f}"
    return ", ".join(one(a, b) for a, b in r) or "none"


def _unwrap(text: str) -> str:
    """A paragraph written over several template lines, as one line."""
    return text.rstrip("\n").replace("\n", " ") + "\n"


@cache
def _environment() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("cosim.design", "templates"),
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True,
                             undefined=jinja2.StrictUndefined)
    env.filters.update(fmt=_fmt, num=_num, pct=_pct, deg_ranges=_deg_ranges, unwrap=_unwrap)
    return env


# -- values -----------------------------------------------------------------------------

def _deviation(ours: float, theirs: float) -> float:
    """Of ours from theirs, in percent."""
    return 100 * (ours - theirs) / theirs


def _degrees(values: Any) -> list[float]:
    return [math.degrees(v) for v in values]


def _listed(values: Any) -> list | None:
    """An array as a list (the template's filters iterate and test lists, not arrays)."""
    return None if values is None else list(values)


def _vertical(s: Settings, d: VerticalDesign, printed: FrictionLimit) -> dict[str, Any]:
    """Section 1: the straight-pipe design against the paper's numbers."""
    P, mu = s.robot, s.mu
    paper_tau = np.array(paper.TORQUES_NM)
    tau_ours = np.abs(np.array(d.joint_torques))
    ratio = np.abs(d.joint_torques) / paper_tau
    scale = float(tau_ours @ paper_tau / (tau_ours @ tau_ours))
    joints = []
    for j in range(4):
        t, k = abs(d.joint_torques[j]), d.stiffness_per_deg[j]
        joints.append({"paper_tau": paper.TORQUES_NM[j], "tau": t, "tau_dev": _deviation(t, paper.TORQUES_NM[j]),
                       "paper_k": paper.STIFFNESS_NM_PER_DEG[j], "k": k,
                       "k_dev": _deviation(k, paper.STIFFNESS_NM_PER_DEG[j]),
                       "deflection_deg": math.degrees(d.preload[j] - d.joint_angles[j])})
    y_fixed = paper.printed_lp(P, mu, fix_mj2=True, fix_mj3=True)
    return {
        "theta": [{"name": name, "paper": p, "ours": math.degrees(v), "deviation": _deviation(math.degrees(v), p)}
                  for name, p, v in (("theta1", paper.THETA1_DEG, d.theta1), ("theta2", paper.THETA2_DEG, d.theta2))],
        "joints": joints,
        "normal_forces": _listed(d.normal_forces), "friction_forces": _listed(d.friction_forces),
        "weight": P.total_mass * P.gravity, "objective": d.objective, "drive_torque": max(d.drive_torque),
        "ratio_min": ratio.min(), "ratio_max": ratio.max(),
        "order_ours": " > ".join(f"tau{j + 1}" for j in np.argsort(-tau_ours)),
        "order_paper": " > ".join(f"tau{j + 1}" for j in np.argsort(-paper_tau)),
        "printed_tau": _listed(paper.printed_lp(P, mu, fix_mj2=False, fix_mj3=False)[6:]),
        "mj3_fixed_tau": _listed(paper.printed_lp(P, mu, fix_mj2=False, fix_mj3=True)[6:]),
        "fixed_tau": _listed(y_fixed[6:]),
        "fixed_is_ours": bool(np.allclose(y_fixed[6:], tau_ours, atol=1e-8)),
        "published_residual": printed.paper_model.residual,
        "scale": scale,
        "scale_fit_pct": 100 * np.abs(scale * tau_ours / paper_tau - 1).max(),
        "scaled_mass": scale * P.total_mass,
        "paper_deflection_deg": [paper.TORQUES_NM[j] / paper.STIFFNESS_NM_PER_DEG[j] for j in range(4)],
    }


def _design_mu_dependence(P: RobotParams, mu: float) -> dict[str, Any]:
    """Our vertical torques against the paper's over the design mu, which the paper never
    states: how far they are from its printed values depends on it. 'fit': the design mu
    (to FIT_STEP) whose torques come nearest the printed ones, least squares of the
    relative deviations, and the deviations there."""
    rows = []
    for m in DESIGN_MUS:
        tau = np.abs(vertical_design(P, m).joint_torques)
        rows.append({"mu": m, "this_report": m == mu, "tau": _listed(tau),
                     "deviation": [_deviation(t, p) for t, p in zip(tau, paper.TORQUES_NM)]})
    printed = np.array(paper.TORQUES_NM)

    def misfit(m: float) -> float:
        return float(np.sum((np.abs(vertical_design(P, m).joint_torques) / printed - 1) ** 2))

    grid = np.arange(FIT_RANGE[0], FIT_RANGE[1] + FIT_STEP / 2, FIT_STEP)
    best = float(grid[int(np.argmin([misfit(float(m)) for m in grid]))])
    tau = np.abs(vertical_design(P, best).joint_torques)
    return {"rows": rows, "fit": {"mu": best, "tau": _listed(tau),
                                  "deviation": [_deviation(t, p) for t, p in zip(tau, paper.TORQUES_NM)]}}


def _bend(s: Settings) -> dict[str, Any]:
    """Section 2: the paper's selection over the circular pipe at s.inner_wall_radius."""
    P, mu, rc = s.robot, s.mu, s.inner_wall_radius
    geo = bend_geometry(P, rc)
    sw = bend_sweep(P, mu, rc, steps=s.steps, select_range=s.select_phi, preload=s.preload)
    exceed = sw.exceed_ranges()
    steep = sw.steepest()
    j_st = int(np.argmax([abs(v) for _, v in steep]))
    fails = sw.failing_ranges()
    return {
        "lo": math.degrees(sw.select_range[0]), "hi": math.degrees(sw.select_range[1]),
        # smallest Rc for these hinges (passed the paper's elbow) and for one 40 deg hinge (failed it)
        "rc_bounds": (min_inner_wall_radius(P),
                      min_inner_wall_radius(replace(P, submodules=2, hinge_limit=math.radians(40)))),
        "centre_line": rc + P.pipe_diameter / 2, "span_deg": math.degrees(geo["span"]),
        "q_deg": _degrees(sw.joint_angles), "hinge_deg": _degrees(sw.hinge_angles),
        "preload_deg": _degrees(sw.preload),
        "joints": [{"k": sw.selected_stiffness[j] * _PER_DEG, "worst_phi_deg": math.degrees(sw.worst_phi[j]),
                    "tau": sw.joint_torques[int(np.argmin(np.abs(sw.phi - sw.worst_phi[j]))), j],
                    "exceed": exceed[j]} for j in range(4)],
        "exceeding": [(j + 1, r) for j, r in enumerate(exceed) if r],
        "steepest_mnm_per_deg": abs(steep[j_st][1]) * _PER_DEG * 1e3, "steepest_joint": j_st + 1,
        "steepest_phi_deg": math.degrees(steep[j_st][0]),
        "negative": [j + 1 for j in range(4) if np.any(sw.stiffness[:, j] < -1e-12)],
        "fails": fails,
        "holds_nowhere": bool(fails) and bool(np.all(~cast(np.ndarray, sw.holds))),
        "robust_tau": _listed(sw.robust_torques),
        "robust_k": None if sw.robust_torques is None
        else [v * _PER_DEG for v in cast(np.ndarray, sw.robust_stiffness)],
        "quadrants": QUADRANTS,
        "worst_elbows": [elbow_of(p) for p in sw.worst_phi],
    }


def _rc_straight_end_joint(P: RobotParams) -> float | None:
    """Bend radius at which J1 is straight (q = 0) in the bend posture, by bisection."""
    from .geometry import bend_posture

    def q1(rc: float) -> float:
        return float(bend_posture(P, rc).spring_angles[0])

    lo, hi = 0.05, 5.0
    try:
        if q1(lo) * q1(hi) > 0:
            return None
    except PostureError:
        return None
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if q1(mid) * q1(hi) > 0 else (mid, hi)
    return 0.5 * (lo + hi)


def _rc_sensitivity(s: Settings) -> dict[str, Any]:
    """The selection over the bend radius Rc from 0.5 D to 3 D."""
    P = s.robot
    rows, steepest = [], []
    for r in rc_radii(P):
        r = round(float(r), 6)
        try:
            g = bend_geometry(P, r)
            w = bend_sweep(P, s.mu, r, steps=s.steps, select_range=s.select_phi, preload=s.preload)
        except PostureError as exc:
            rows.append({"rc": r, "error": str(exc).split(";")[0]})
            continue
        st = w.steepest()
        j_st = int(np.argmax([abs(v) for _, v in st]))
        steepest.append((abs(st[j_st][1]) * _PER_DEG, r, j_st, st[j_st][0]))
        rows.append({"rc": r, "error": None, "span_deg": math.degrees(g["span"]), "q_deg": _degrees(w.joint_angles),
                     "k": [v * _PER_DEG for v in w.selected_stiffness], "ill": w.ill_conditioned(),
                     "exceeding": [(j + 1, x) for j, x in enumerate(w.exceed_ranges()) if x],
                     "fails": w.failing_ranges(), "robust_tau": _listed(w.robust_torques)})
    out: dict[str, Any] = {"ill_deflection_deg": math.degrees(ILL_DEFLECTION), "rows": rows,
                           "rc_straight": _rc_straight_end_joint(P), "steepest": None}
    if steepest:
        v, r, j, ph = max(steepest)
        out["steepest"] = {"mnm_per_deg": v * 1e3, "rc": r, "joint": j + 1, "phi_deg": math.degrees(ph)}
    return out


def _elbow(P: RobotParams, mu: float, rc: float, d: VerticalDesign) -> dict[str, Any]:
    """The quasi-static passage of real 90 deg elbows with the vertical springs."""
    from .elbow import DIRECTIONS, elbow_passage

    rows, worst = [], {}
    for name in DIRECTIONS:
        ep = elbow_passage(P, mu, rc, direction=name, springs=(d.stiffness, d.preload))
        need, holds = cast(np.ndarray, ep.mu_needed_springs), cast(np.ndarray, ep.holds)   # springs given
        i = int(np.argmax(need))
        worst[name] = need[i]
        rows.append({"name": name, "holds_first": bool(holds[0]), "holds_last": bool(holds[-1]),
                     "mu_needed": float(need[i]) if math.isfinite(need[i]) else None,
                     "travel": ep.s[i] - ep.s[0], "in_arc": bool(ep.in_elbow[i]),
                     "k": None if ep.passage is None else [v * math.pi / 180 for v in ep.passage[0]],
                     "q0_deg": None if ep.passage is None else _degrees(ep.passage[1])})
    hardest = max(worst, key=lambda n: worst[n])
    return {"rows": rows, "hardest": hardest, "hardest_unbounded": not math.isfinite(worst[hardest])}


def _friction(s: Settings, d: VerticalDesign, printed: FrictionLimit) -> dict[str, Any]:
    """Section 3: mu_lim of our springs and of the paper's printed moments."""
    P, mu = s.robot, s.mu
    fl = friction_limit(P, mu, design=d, mu_cap=s.mu_cap, inclination=s.gravity_angle)
    rows = [{"ours": ours, "contacts": point.contacts, "mu": point.mu, "ratios": point.ratios,
             "drive_use": max(point.drive_use) if point.drive_use else None}
            for ours, f in ((True, fl), (False, printed)) for point in (f.paper_model, f.submodules)]
    margins = [(D, friction_limit(replace(P, pipe_diameter=D), mu, mu_cap=s.mu_cap,
                                  inclination=s.gravity_angle).submodules.mu) for D in (0.065, 0.075, 0.1)]
    return {"rows": rows, "mu_lim": fl.mu_lim, "drive_use_pct": 100 * max(fl.paper_model.drive_use),
            "printed_residual": printed.paper_model.residual, "printed_mu": printed.submodules.mu,
            "margins": margins, "max_normal_mu": fl.max_normal_mu}


def report_values(s: Settings) -> dict[str, Any]:
    """Every value the report shows, for settings `s`."""
    P = s.robot
    d = vertical_design(P, s.mu, inclination=s.gravity_angle, contacts=1, preload=s.preload)
    printed = paper_springs_limit(P, s.mu_cap)
    return {
        "P": P, "mu": s.mu, "mu_cap": s.mu_cap, "rc": s.inner_wall_radius,
        "hinge_limit_deg": math.degrees(P.hinge_limit),
        "hinges": P.submodules - 1,
        "vertical": _vertical(s, d, printed),
        "design_mu": _design_mu_dependence(P, s.mu),
        "bend": _bend(s),
        "radii": _rc_sensitivity(s),
        "elbow": _elbow(P, s.mu, s.inner_wall_radius, d),
        "friction": _friction(s, d, printed),
    }


def build_report(s: Settings) -> str:
    """The reproduction report for settings `s` (paper defaults unless overridden)."""
    return _environment().get_template(TEMPLATE).render(report_values(s))


def write_report(s: Settings, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(build_report(s), encoding="utf-8")
    return path
