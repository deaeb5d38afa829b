"""Figures of the design tool (matplotlib, Agg backend: files only, no display)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from .config import Settings
    from .friction import FrictionLimit
    from .sweep import BendSweep

_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
_PER_DEG = math.pi / 180


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _shade_ranges(ax: plt.Axes, ranges: list[tuple[float, float]], step: float,
                  **kw: Any) -> None:
    for i, (a, b) in enumerate(ranges):
        a, b = math.degrees(a), math.degrees(b) + step
        if i:
            kw.pop("label", None)   # one legend entry for all ranges
        if b < a:  # wraps through 360
            ax.axvspan(a, 360, **kw)
            kw.pop("label", None)
            ax.axvspan(0, b, **kw)
        else:
            ax.axvspan(a, b, **kw)


def plot_bend(sw: BendSweep, path: str | Path) -> Path:
    """k_j(phi) with the selection (paper Fig. 9a) and tau_j(phi) underneath."""
    phi = np.degrees(sw.phi)
    step = phi[1] - phi[0]
    lo, hi = (math.degrees(v) for v in sw.select_range)
    fig, (ax_k, ax_t) = plt.subplots(2, 1, figsize=(11, 7.5), sharex=True,
                                     gridspec_kw={"height_ratios": [3, 2]})
    ax_k.axvspan(lo, hi, color="0.92", zorder=0, label=f"selection range {lo:g}-{hi:g} deg")
    if sw.holds is not None and sw.failing_ranges():
        # a strip along the bottom: where the selected springs, fixed, find no equilibrium
        _shade_ranges(ax_k, sw.failing_ranges(), step, ymin=0, ymax=0.035,
                      color="tab:red", alpha=0.6, lw=0, label="selected springs cannot hold")
    for j in range(4):
        c = _COLORS[j]
        ax_k.plot(phi, sw.stiffness[:, j] * _PER_DEG, color=c,
                  label=f"k{j + 1} (J{j + 1})")
        ax_k.axhline(sw.selected_stiffness[j] * _PER_DEG, color=c, ls="--", lw=0.9)
        ax_k.plot(math.degrees(sw.worst_phi[j]), sw.selected_stiffness[j] * _PER_DEG, "o",
                  color=c, ms=6, mec="k")
        ax_t.plot(phi, sw.joint_torques[:, j], color=c, label=f"tau{j + 1}")
    ax_k.axhline(0, color="k", lw=0.6)
    ax_k.set_ylabel("spring stiffness k_j [N m/deg]")
    ax_k.set_title(
        f"Minimum-torque springs along the circular pipe: D = {sw.params.pipe_diameter:g} m, "
        f"Rc = {sw.inner_wall_radius:g} m, mu = {sw.mu:g}\n"
        "dashed: selected k_j (max over the range), dots: worst phi; "
        "k < 0: relaxed angle on the wrong side", fontsize=10, pad=18)
    ax_k.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_k.grid(alpha=0.3)
    ax_t.axhline(0, color="k", lw=0.6)
    ax_t.plot(phi, sw.objective, color="0.3", ls=":", label="sum |tau_j|")
    ax_t.set_ylabel("spring moment tau_j [N m]")
    ax_t.set_xlabel("robot position phi [deg]: M2's polar angle, travelling counter-clockwise "
                    "(0 climbing, 90 top, 180 descending, 270 bottom)")
    _quadrant_labels(ax_k)
    ax_t.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_t.grid(alpha=0.3)
    ax_t.set_xlim(0, 360)
    ax_t.set_xticks(np.arange(0, 361, 30))
    fig.tight_layout()
    return _save(fig, path)


def _quadrant_labels(ax) -> None:
    """The 90 deg elbow each quadrant of the circular pipe stands for (sweep.QUADRANTS)."""
    from .sweep import QUADRANTS

    for lo, hi, name in QUADRANTS:
        ax.axvline(lo, color="0.5", lw=0.6, ls=":")
        ax.text((lo + hi) / 2, 1.01, name, transform=ax.get_xaxis_transform(), ha="center", va="bottom",
                fontsize=7, color="0.3")


def plot_rc_sensitivity(points: list, mu: float, path: str | Path) -> Path:
    """The paper's selected k_j over the inner-wall radius Rc, with how much of the circle
    the robot wraps and where the rule k = tau / (q0 - q) is ill-conditioned."""
    ok = [p for p in points if p.selected_stiffness is not None]
    rc = np.array([p.inner_wall_radius for p in ok])
    fig, (ax_k, ax_w) = plt.subplots(2, 1, figsize=(9, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    for j in range(4):
        k = np.array([p.selected_stiffness[j] for p in ok]) * _PER_DEG
        ax_k.plot(rc, np.abs(k), "o-", color=_COLORS[j], ms=4, label=f"|k{j + 1}| selected")
        bad = [i for i, p in enumerate(ok) if f"J{j + 1}" in p.ill_conditioned]
        ax_k.plot(rc[bad], np.abs(k[bad]), "x", color="k", ms=9)
    none = [p.inner_wall_radius for p in points if p.selected_stiffness is None]
    if none:
        ax_k.axvspan(min(none) - 0.002, max(none) + 0.002, color="tab:red", alpha=0.12,
                     label="no bend posture (hinge limit)")
    ax_k.set_yscale("log")
    ax_k.set_ylabel("selected spring stiffness |k_j| [N m/deg]")
    ax_k.set_title(f"The paper's bend selection (max k over phi 0..150 deg) against the inner-wall radius Rc, "
                   f"mu = {mu:g}\nx: deflection q0 - q below 2 deg, k = tau / (q0 - q) ill-conditioned",
                   fontsize=9)
    ax_k.legend(fontsize=8)
    ax_k.grid(alpha=0.3, which="both")
    ax_w.plot(rc, [np.degrees(p.wrap) for p in ok], "s-", color="0.3", ms=4)
    ax_w.axhline(90, color="tab:orange", ls="--", lw=0.8, label="a 90 deg elbow")
    ax_w.set_ylabel("robot spans [deg]\nof the circle")
    ax_w.set_xlabel("inner-wall radius Rc [m]")
    ax_w.legend(fontsize=8)
    ax_w.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_mu_lim(settings: Settings, fl: FrictionLimit, path: str | Path,
                mu_grid: np.ndarray | None = None) -> Path:
    """Paper Fig. 9b/c idea: bend stiffness for mu and mu_lim; mu_lim versus mu."""
    from .friction import friction_limit
    from .sweep import bend_sweep

    s = settings
    mu_a = fl.design_mu if math.isfinite(fl.design_mu) else s.mu
    sweeps = [(mu_a, "-", "mu")] + ([(fl.mu_lim, "--", "mu_lim")] if fl.mu_lim is not None else [])
    if mu_grid is None:
        mu_grid = np.round(np.linspace(0.3, 1.0, 15), 3)
    lims = [friction_limit(s.robot, m, mu_cap=s.mu_cap, inclination=s.gravity_angle)
            for m in mu_grid]
    fig, (ax_k, ax_m) = plt.subplots(1, 2, figsize=(12, 4.8),
                                     gridspec_kw={"width_ratios": [3, 2]})
    for mu, ls, name in sweeps:
        sw = bend_sweep(s.robot, mu, s.inner_wall_radius, steps=s.steps,
                        select_range=s.select_phi, preload=s.preload, check=False)
        for j in range(4):
            ax_k.plot(np.degrees(sw.phi), sw.stiffness[:, j] * _PER_DEG, ls=ls,
                      color=_COLORS[j], label=f"k{j + 1}, {name} = {mu:.3g}")
    ax_k.axhline(0, color="k", lw=0.6)
    ax_k.set_xlabel("robot position phi along the circular pipe [deg]")
    ax_k.set_ylabel("spring stiffness k_j [N m/deg]")
    ax_k.set_title(f"Bend springs for mu and mu_lim (Rc = {s.inner_wall_radius:g} m)", fontsize=10)
    ax_k.set_xlim(0, 360)
    ax_k.set_xticks(np.arange(0, 361, 60))
    ax_k.legend(fontsize=7, ncol=2, loc="upper right")
    ax_k.grid(alpha=0.3)
    ax_m.plot(mu_grid, mu_grid, color="0.6", lw=0.8, ls=":", label="mu_lim = mu")
    ax_m.plot(mu_grid, [np.nan if f.mu_lim is None else f.mu_lim for f in lims], "o-", color="tab:green", ms=4,
              label="mu_lim: smallest mu that holds (one contact per module)")
    ax_m.plot(mu_grid, [np.nan if f.submodules.mu is None else f.submodules.mu for f in lims], "^--",
              color="tab:blue", ms=4, label=f"the same, {s.robot.submodules} contacts per module")
    ax_m.plot(mu_grid, [f.max_normal_mu for f in lims], "s:", color="tab:purple", ms=4,
              label=f"eq. fric_opti read literally (F <= {s.mu_cap:g} x N)")
    ax_m.set_xlabel("design friction coefficient mu (springs from the vertical LP)")
    ax_m.set_ylabel("friction limit of those springs [-]")
    ax_m.set_title(f"Friction limit, vertical pipe D = {s.robot.pipe_diameter:g} m",
                   fontsize=10)
    ax_m.legend(fontsize=8, loc="lower right")
    ax_m.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_elbow(passages: list, path: str | Path) -> Path:
    """Friction the given springs need along each elbow, and the moments of the spring
    set designed for the whole passage; grey: some submodule in the arc."""
    fig, axes = plt.subplots(2, len(passages), figsize=(4.2 * len(passages), 6.5), sharex="col",
                             squeeze=False)
    for col, ep in enumerate(passages):
        ax_mu, ax_t = axes[:, col]
        x = ep.s - ep.s[0]
        for ax in (ax_mu, ax_t):
            inside = x[ep.in_elbow]
            if len(inside):
                ax.axvspan(inside.min(), inside.max(), color="0.85", lw=0)
            ax.grid(alpha=0.3)
        if ep.mu_needed_springs is not None:
            need = np.where(np.isfinite(ep.mu_needed_springs), ep.mu_needed_springs, np.nan)
            ax_mu.plot(x, need, color="k", label="given springs need")
            ax_mu.plot(x[~np.isfinite(ep.mu_needed_springs)], np.full((~np.isfinite(ep.mu_needed_springs)).sum(),
                       ep.mu), "rx", label="no equilibrium")
        ax_mu.axhline(ep.mu, color="tab:red", ls="--", lw=0.9, label=f"wall mu = {ep.mu:g}")
        ax_mu.set_title(f"{ep.direction}, M1/M3 on the {ep.side} wall, Rc = {ep.inner_wall_radius:g} m", fontsize=9)
        tau = ep.passage_torques if ep.passage_torques is not None else ep.torques
        for j in range(4):
            ax_t.plot(x, tau[:, j], color=_COLORS[j], label=f"tau{j + 1}")
        ax_t.set_xlabel("M1's travel from the first leg [m]")
        if col == 0:
            ax_mu.set_ylabel("friction coefficient needed")
            ax_t.set_ylabel("spring moment [N m]\n(one set for the passage)"
                            if ep.passage_torques is not None else "smallest spring moments [N m]")
            ax_mu.legend(fontsize=7)
            ax_t.legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
