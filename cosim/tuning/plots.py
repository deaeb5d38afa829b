"""Bode and step plots of a loop (PNG, Agg backend)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import control  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .crosscheck import StepCheck  # noqa: E402
from .loops import LoopResult  # noqa: E402
from .margins import frequency_response  # noqa: E402


def _span(r: LoopResult) -> np.ndarray:
    """Two decades either side of the crossovers (and the closed loop's bandwidth)."""
    marks = [w for w in (*r.margins.crossovers, r.closed.bandwidth, r.margins.phase_crossover)
             if np.isfinite(w) and w > 0]
    lo, hi = (min(marks), max(marks)) if marks else (1.0, 1e3)
    return np.logspace(math.log10(lo) - 2, math.log10(hi) + 2, 800)


# Legends beside the axes, where they hide no curve (the figure's right margin holds them).
OUTSIDE = {"fontsize": 8, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}


def bode(r: LoopResult, path: Path) -> Path:
    w = _span(r)
    L = frequency_response(r.fmu.L, w)
    T = frequency_response(r.fmu.T, w)
    S = 1.0 / (1.0 + L)
    m = r.margins
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(10, 6.2), sharex=True)
    db = lambda h: 20 * np.log10(np.abs(h))   # noqa: E731
    ax_m.semilogx(w, db(L), color="tab:blue", label="L (loop, cut at the controller output)")
    ax_m.semilogx(w, db(T), color="tab:green", label="T (closed loop, reference -> output)")
    ax_m.semilogx(w, db(S), color="tab:red", lw=0.9, ls="--", label="S = 1/(1+L)")
    ax_m.axhline(0, color="0.5", lw=0.7)
    ax_m.axhline(-3, color="0.7", lw=0.6, ls=":")
    for wc in m.crossovers:
        ax_m.axvline(wc, color="tab:blue", lw=0.6, ls=":")
    ax_m.set_ylabel("magnitude [dB]")
    ax_m.set_ylim(max(-80, min(db(L).min(), db(T).min()) - 5), min(120, max(db(L).max(), 10) + 5))
    ax_m.legend(**OUTSIDE)
    ax_m.grid(True, which="both", alpha=0.3)
    phase = np.degrees(np.unwrap(np.angle(L)))
    ax_p.semilogx(w, phase, color="tab:blue", label="L")
    delayed = phase - np.degrees(w * r.can_delay)
    ax_p.semilogx(w, delayed, color="tab:purple", lw=0.9, ls="--",
                  label=f"L with the bus delay ({r.can_delay * 1e3:g} ms)")
    ax_p.axhline(-180, color="0.5", lw=0.7)
    for wc, pm in zip(m.crossovers, m.phase_margins_deg):
        ax_p.plot([wc], [pm - 180], "o", color="tab:blue", ms=4)
    if m.crossovers:     # the worst crossover only: several labels would overlap
        ax_p.annotate(f"PM {m.phase_margin_deg:.1f} deg @ {m.crossover:.3g} rad/s"
                      + (f"\n({len(m.crossovers)} gain crossovers, dots)" if len(m.crossovers) > 1 else ""),
                      (m.crossover, m.phase_margin_deg - 180), xytext=(8, 10), textcoords="offset points", fontsize=8)
    if math.isfinite(m.gain_margin_db):
        ax_p.plot([m.phase_crossover], [-180], "s", color="tab:orange", ms=4,
                  label=f"GM {m.gain_margin_db:.1f} dB @ {m.phase_crossover:.3g} rad/s")
    ax_p.set_ylim(max(-400, phase.min() - 20), max(phase.max(), -60) + 20)
    ax_p.set_xlabel("frequency [rad/s]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.legend(**OUTSIDE)
    ax_p.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{r.key}: {r.fmu.spec.summary}", fontsize=10)
    fig.subplots_adjust(left=0.08, right=0.70, top=0.93, bottom=0.09, hspace=0.1)
    return _save(fig, path)


def step(r: LoopResult, path: Path, check: StepCheck | None = None) -> Path:
    cl = r.closed
    t_end = 2.5 * cl.settling_time if np.isfinite(cl.settling_time) else 1.0
    t = np.linspace(0, t_end, 800)
    y = np.asarray(control.step_response(r.fmu.T, T=t).outputs, float).ravel()
    scale, unit = (1e3, "ms") if t_end < 0.2 else (1.0, "s")
    dc = cl.dc_gain
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    ax.plot(t * scale, y, color="tab:green", label="linear closed loop T")
    if check is not None:
        ax.plot(check.time * scale, check.fmu / check.step, color="k", lw=0.9, ls="--",
                label=f"FMU, step of {check.step:g} {check.unit} "
                      f"(max diff {100 * check.relative_error:.3f} % of final)")
    ax.axhspan(0.98 * dc, 1.02 * dc, color="0.85", label="2 % band")
    ax.axvline(cl.settling_time * scale, color="tab:red", lw=0.8, ls=":",
               label=f"settling {cl.settling_time * scale:.3g} {unit}, overshoot {cl.overshoot_pct:.1f} %")
    s = r.fmu.spec
    ax.set_xlabel(f"time [{unit}]")
    ax.set_ylabel(f"{s.output} / step of {s.reference.removesuffix(':in')} [1]")
    ax.set_title(f"{r.key}: unit step response", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(True, alpha=0.3)
    fig.subplots_adjust(left=0.11, right=0.97, top=0.92, bottom=0.13)
    return _save(fig, path)


def _save(fig: plt.Figure, path: Path) -> Path:
    # Fixed margins: tight_layout doubles the time of a figure with log axes.
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
