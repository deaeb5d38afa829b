"""Figures of the design tool (matplotlib, Agg backend: files only, no display)."""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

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
                  **kw: object) -> None:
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


def plot_bend(sw: "BendSweep", path: str | Path) -> Path:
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
        f"Rc = {sw.bend_radius:g} m, mu = {sw.mu:g}\n"
        "dashed: selected k_j (max over the range), dots: worst phi; "
        "k < 0: relaxed angle on the wrong side", fontsize=10)
    ax_k.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_k.grid(alpha=0.3)
    ax_t.axhline(0, color="k", lw=0.6)
    ax_t.plot(phi, sw.objective, color="0.3", ls=":", label="sum |tau_j|")
    ax_t.set_ylabel("spring moment tau_j [N m]")
    ax_t.set_xlabel("robot position phi along the circular pipe [deg] "
                    "(0: climbing on the right, 90: top, 270: bottom)")
    ax_t.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    ax_t.grid(alpha=0.3)
    ax_t.set_xlim(0, 360)
    ax_t.set_xticks(np.arange(0, 361, 30))
    fig.tight_layout()
    return _save(fig, path)


def plot_mu_lim(settings: "Settings", fl: "FrictionLimit", path: str | Path,
                mu_grid: np.ndarray | None = None) -> Path:
    """Paper Fig. 9b/c idea: bend stiffness for mu and mu_lim; mu_lim versus mu."""
    from .friction import friction_limit
    from .sweep import bend_sweep

    s = settings
    mu_a = fl.design_mu if math.isfinite(fl.design_mu) else s.mu
    sweeps = [(mu_a, "-", "mu")] + ([(fl.mu_lim, "--", "mu_lim")] if fl.mu_lim is not None else [])
    if mu_grid is None:
        mu_grid = np.round(np.linspace(0.3, 1.0, 15), 3)
    lims = [friction_limit(s.robot, m, mu_cap=s.mu_cap, inclination=s.inclination)
            for m in mu_grid]
    fig, (ax_k, ax_m) = plt.subplots(1, 2, figsize=(12, 4.8),
                                     gridspec_kw={"width_ratios": [3, 2]})
    for mu, ls, name in sweeps:
        sw = bend_sweep(s.robot, mu, s.bend_radius, steps=s.steps,
                        select_range=s.select_phi, preload=s.preload, check=False)
        for j in range(4):
            ax_k.plot(np.degrees(sw.phi), sw.stiffness[:, j] * _PER_DEG, ls=ls,
                      color=_COLORS[j], label=f"k{j + 1}, {name} = {mu:.3g}")
    ax_k.axhline(0, color="k", lw=0.6)
    ax_k.set_xlabel("robot position phi along the circular pipe [deg]")
    ax_k.set_ylabel("spring stiffness k_j [N m/deg]")
    ax_k.set_title(f"Bend springs for mu and mu_lim (Rc = {s.bend_radius:g} m)", fontsize=10)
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
