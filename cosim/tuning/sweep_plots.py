"""Plots of a sweep's table (PNG): where in parameter space every check passes, the Pareto
front of speed tracking error against peak drive torque, and where slip begins as the
wall friction falls (the dynamic counterpart of the paper's mu vs mu_lim figure).

Each plot needs its quantities in the study; plot_sweep says why it skipped one.
"""
from __future__ import annotations

import math
import re
import statistics
from collections import defaultdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from cosim.numbers import is_finite  # noqa: E402
from cosim.tuning.study import Study  # noqa: E402

TRACKING = "velocity_tracking.value"
TORQUE = "drive_torque_within_saturation.peak_Nm"
SLIP = "no_slip.value"
MU_PATH = re.compile(r"^pipe\.(segment\[\d+\]\.)?mu$")
COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _num(v: Any) -> float | None:
    if not is_finite(v):
        return None
    return float(v)


def _ok(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in rows if r.get("status") == "ok"]


def _log_axis(values: list[float], scale: str) -> bool:
    pos = [v for v in values if v > 0]
    return scale == "log" or (len(pos) == len(values) and len(pos) > 1 and max(pos) / min(pos) >= 10)


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 3)
    return math.ceil(n / cols), cols


def _cells(rows: list[dict], px: str, py: str) -> dict[tuple[float, float], list[dict]]:
    cells: dict[tuple[float, float], list[dict]] = defaultdict(list)
    for r in rows:
        x, y = _num(r.get(px)), _num(r.get(py))
        if x is not None and y is not None:
            cells[(x, y)].append(r)
    return cells


def _heatmap(ax, cells: dict[tuple[float, float], list[dict]], cmap):
    """Grid studies: one cell per value pair, colour = fraction passing, text k/n."""
    import numpy as np

    xs, ys = sorted({k[0] for k in cells}), sorted({k[1] for k in cells})
    frac = np.full((len(ys), len(xs)), np.nan)
    for (x, y), rs in cells.items():
        ok = _ok(rs)
        i, j = ys.index(y), xs.index(x)
        n_pass = sum(bool(r.get("all_passed")) for r in ok)
        if ok:
            frac[i, j] = n_pass / len(ok)
        text = f"{n_pass}/{len(ok)}" if ok else "error"
        if len(rs) > len(ok) and ok:
            text += f"\n+{len(rs) - len(ok)} error"
        ax.text(j, i, text, ha="center", va="center", fontsize=8)
    im = ax.imshow(frac, origin="lower", cmap=cmap, vmin=0, vmax=1, aspect="auto")
    ax.set_xticks(range(len(xs)), [f"{v:.4g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:.4g}" for v in ys])
    return im


def _scatter(ax, cells: dict[tuple[float, float], list[dict]], cmap, logx: bool, logy: bool):
    """Sampled studies: one marker per point, colour = fraction of its runs passing."""
    xs, ys, frac, failed = [], [], [], []
    for (x, y), rs in sorted(cells.items()):
        ok = _ok(rs)
        if not ok:
            failed.append((x, y))
            continue
        xs.append(x)
        ys.append(y)
        frac.append(sum(bool(r.get("all_passed")) for r in ok) / len(ok))
    sc = ax.scatter(xs, ys, c=frac, cmap=cmap, vmin=0, vmax=1, s=45, edgecolors="k", lw=0.4)
    if failed:
        ax.scatter(*zip(*failed), marker="x", c="k", s=40, label="run failed (status error)")
        ax.legend(loc="best", fontsize=7)
    if logx:
        ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    return sc


def pass_region(rows: list[dict[str, Any]], study: Study, out: Path) -> Path | str:
    params = [p for p in study.params if p.target.numeric]
    if len(params) < 2:
        return f"needs two swept numeric parameters, the study has {len(params)}"
    px, py = params[:2]
    rest = [p.label for p in study.params if p not in (px, py)]
    nr, nc = _grid(len(study.scenarios))
    fig, axes = plt.subplots(nr, nc, figsize=(4.6 * nc + 1.2, 4.0 * nr), squeeze=False, layout="constrained")
    cmap = plt.get_cmap("RdYlGn").with_extremes(bad="0.85")  # grey: every run of the cell failed to run
    im = None
    for ax, ref in zip(axes.flat, study.scenarios):
        cells = _cells([r for r in rows if r["scenario"] == ref.label], px.path, py.path)
        if not cells:
            ax.set_title(f"{ref.label}: no runs")
            continue
        if study.sampler == "grid":
            im = _heatmap(ax, cells, cmap)
        else:
            im = _scatter(ax, cells, cmap, _log_axis([k[0] for k in cells], px.scale),
                          _log_axis([k[1] for k in cells], py.scale))
        ax.set_xlabel(px.label)
        ax.set_ylabel(py.label)
        ax.set_title(ref.label)
    for ax in list(axes.flat)[len(study.scenarios):]:
        ax.axis("off")
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.85, label="fraction of runs passing every check")
    over = f"\nk/n: runs passing of those over {', '.join(rest)}" if rest and study.sampler == "grid" else ""
    fig.suptitle(f"{study.name}: where every check passes{over}", fontsize=10)
    path = out / "pass_region.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def pareto_front(points: list[tuple[float, float, dict]]) -> list[tuple[float, float, dict]]:
    """The points no other point beats in both x and y (both minimized), sorted by x."""
    front, best_y = [], math.inf
    for x, y, r in sorted(points, key=lambda p: (p[0], p[1])):
        if y < best_y:
            front.append((x, y, r))
            best_y = y
    return front


def _single(rows: list[dict], col: str) -> float | None:
    vals = {_num(r.get(col)) for r in rows} - {None}
    return vals.pop() if len(vals) == 1 else None


def pareto(rows: list[dict[str, Any]], study: Study, out: Path) -> Path | str:
    ok = [r for r in _ok(rows) if _num(r.get(TRACKING)) is not None and _num(r.get(TORQUE)) is not None]
    if not ok:
        return ("no run has both a speed tracking error and a peak drive torque (the runs need a steady "
                "crawling window: a longer scenario.duration_s)")
    fig, ax = plt.subplots(figsize=(7.5, 5.2))
    floor = 1e-7  # m/s: below it the error is the integrator's, plotted at the floor
    for i, ref in enumerate(study.scenarios):
        pts = [(max(float(r[TRACKING]), floor), float(r[TORQUE]), r) for r in ok if r["scenario"] == ref.label]
        if not pts:
            continue
        c = COLORS[i % len(COLORS)]
        passed = [p for p in pts if p[2].get("all_passed")]
        failed = [p for p in pts if not p[2].get("all_passed")]
        if passed:
            ax.scatter([p[0] for p in passed], [p[1] for p in passed], color=c, s=28,
                       label=f"{ref.label}: every check passes")
        if failed:
            ax.scatter([p[0] for p in failed], [p[1] for p in failed], facecolors="none", edgecolors=c, s=28,
                       label=f"{ref.label}: some check fails")
        # The front of the runs that pass every check (what a designer may pick from);
        # of all runs when none does.
        front = pareto_front(passed or pts)
        ax.step([p[0] for p in front], [p[1] for p in front], where="post", color=c, lw=1.2, alpha=0.8,
                ls="-" if passed else "--")
        for k, (x, y, r) in enumerate(front[:10]):
            ax.annotate(f"p{r['point']}", (x, y), textcoords="offset points", xytext=(4, 4 + 8 * (k % 2)),
                        fontsize=7, color=c)
    tol = _single(ok, "velocity_tracking.limit")
    if tol is not None:
        ax.axvline(tol, color="grey", ls="--", lw=1, label=f"speed tolerance {tol:g} m/s")
    tau = _single(ok, "drive_torque_within_saturation.limit")
    if tau is not None:
        ax.axhline(tau, color="grey", ls=":", lw=1, label=f"torque limit {tau:g} N m")
    ax.set_xscale("log")
    ax.set_xlabel("max speed tracking error in steady crawling [m/s]")
    ax.set_ylabel("peak drive torque [N m]")
    ax.set_title(f"{study.name}: Pareto front of the runs passing every check (pN: point N; dashed: "
                 f"of all runs, where none passes)\nboth minimized; errors below {floor:g} m/s drawn at it",
                 fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)   # beside the points
    path = out / "pareto.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def _bins(values: list[float]) -> dict[float, float]:
    """value -> its group's centre: the values themselves, or 10 bins for many values."""
    uniq = sorted(set(values))
    if len(uniq) <= 12:
        return {v: v for v in uniq}
    lo, hi = uniq[0], uniq[-1]
    w = (hi - lo) / 10
    return {v: lo + w * (min(int((v - lo) / w), 9) + 0.5) for v in uniq}


def slip_vs_mu(rows: list[dict[str, Any]], study: Study, out: Path) -> Path | str:
    mu = next((p for p in study.params if MU_PATH.match(p.path)), None)
    if mu is None:
        return "needs a swept wall friction (pipe.mu or pipe.segment[i].mu)"
    ok = [r for r in _ok(rows) if _num(r.get(mu.path)) is not None and _num(r.get(SLIP)) is not None]
    if not ok:
        return "no run finished with a no_slip value"
    # Invalid runs (the robot left the pipe, ...) have no slip figure, but they did not hold:
    # marked on top and counted as slipping below.
    invalid = [r for r in _ok(rows) if r.get("invalid") and _num(r.get(mu.path)) is not None]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 6.4), sharex=True, height_ratios=(3, 2))
    for i, ref in enumerate(study.scenarios):
        rs = [r for r in ok if r["scenario"] == ref.label]
        bad = [r for r in invalid if r["scenario"] == ref.label]
        if not rs and not bad:
            continue
        c = COLORS[i % len(COLORS)]
        x = [float(r[mu.path]) for r in rs]
        top.scatter(x, [float(r[SLIP]) for r in rs], color=c, s=14, alpha=0.5)
        if bad:
            top.scatter([float(r[mu.path]) for r in bad], [0.96] * len(bad), color=c, marker="x", s=30,
                        transform=top.get_xaxis_transform(),
                        label=f"{ref.label}: invalid run ({', '.join(sorted({r['invalid'] for r in bad}))})")
        groups: dict[float, list[dict]] = defaultdict(list)
        centre = _bins(x + [float(r[mu.path]) for r in bad])
        for r in rs + bad:
            groups[centre[float(r[mu.path])]].append(r)
        g = sorted(groups)
        med = [m for m in g if any(r in rs for r in groups[m])]
        top.plot(med, [statistics.median(float(r[SLIP]) for r in groups[m] if r in rs) for m in med], color=c,
                 lw=1.5, label=f"{ref.label} (median)")
        bottom.plot(g, [sum(bool(r.get("no_slip.passed")) for r in groups[m]) / len(groups[m]) for m in g],
                    "o-", color=c, ms=4, label=ref.label)
        slipping = [m for m in g if any(not r.get("no_slip.passed") for r in groups[m])]
        if slipping and max(slipping) < g[-1]:
            onset = max(slipping)
            above = min(m for m in g if m > onset)
            bottom.axvspan(onset, above, color=c, alpha=0.12)
            bottom.annotate(f"{ref.label}: slip begins\nbetween {onset:.3g} and {above:.3g}", (onset, 0.03),
                            color=c, fontsize=7, rotation=90, ha="right", va="bottom")
    dmu = _single(ok, "design_mu")
    if dmu is not None:
        for ax in (top, bottom):
            ax.axvline(dmu, color="k", ls="--", lw=1)
        top.annotate(f" springs designed for mu = {dmu:g}\n (quasi-static limit)", (dmu, top.get_ylim()[1]),
                     va="top", fontsize=7)
    top.set_ylabel("largest gross slip\nof a track [m]")
    top.set_title(f"{study.name}: where slip begins as {mu.label} falls", fontsize=10)
    top.legend(fontsize=7)
    top.grid(alpha=0.3)
    bottom.set_ylabel("fraction of runs\nwithout slip")
    bottom.set_xlabel(mu.label)
    bottom.set_ylim(-0.05, 1.05)
    bottom.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "slip_vs_mu.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_sweep(rows: list[dict[str, Any]], study: Study, out: Path) -> dict[str, Path | str]:
    """name -> the PNG written, or why it was not."""
    out = Path(out)
    return {name: fn(rows, study, out) for name, fn in
            (("pass_region", pass_region), ("pareto", pareto), ("slip_vs_mu", slip_vs_mu))}


_OUTCOME_COLOR = {"pass": "tab:green", "stall": "tab:red", "invalid": "0.6"}


def plot_elbow_map(doc: dict[str, Any], path: Path) -> Path:
    """The elbow map (cosim.tuning.elbow_map): one panel per direction and spring ratio,
    Rc across, mu up; the large disc is the dynamic run at the creep speed, the small square
    inside it the quasi-static passage, a black ring where the two disagree (an invalid run
    has no outcome to disagree with), and the small triangle beside it the dynamic run at
    the operating speed."""
    pts = [p for p in doc["points"] if "error" not in p]
    v = doc.get("speeds_m_per_s") or {}
    creep, operating = v.get("creep"), v.get("operating")

    def at(speed: float | None) -> list[dict[str, Any]]:
        return pts if speed is None else [p for p in pts if math.isclose(p["speed_m_per_s"], speed)]

    main, fast = at(creep), (at(operating) if creep is not None else [])
    directions = sorted({p["direction"] for p in main})
    ratios = sorted({p["spring_ratio"] for p in main})
    if not main:
        fig, ax = plt.subplots(figsize=(5, 2))
        ax.text(0.5, 0.5, "no run finished", ha="center", va="center")
        ax.axis("off")
    else:
        fig, axes = plt.subplots(len(directions), len(ratios),
                                 figsize=(3.2 * len(ratios) + 1, 3.0 * len(directions) + 1),
                                 squeeze=False, sharex=True, sharey=True)
        rcs = sorted({p["Rc_m"] for p in main})
        col = {rc: k for k, rc in enumerate(rcs)}   # evenly spaced: close radii do not overlap
        for i, d in enumerate(directions):
            for j, r in enumerate(ratios):
                ax = axes[i][j]
                for p in (q for q in main if q["direction"] == d and q["spring_ratio"] == r):
                    disagree = p["dynamic"] in ("pass", "stall") and p["dynamic"] != p["quasi_static"]
                    ax.scatter(col[p["Rc_m"]], p["mu"], s=260, color=_OUTCOME_COLOR[p["dynamic"]],
                               edgecolors="k" if disagree else "none", linewidths=2)
                    ax.scatter(col[p["Rc_m"]], p["mu"], s=45, marker="s", color=_OUTCOME_COLOR[p["quasi_static"]],
                               edgecolors="w", linewidths=0.8)
                for p in (q for q in fast if q["direction"] == d and q["spring_ratio"] == r and q["Rc_m"] in col):
                    ax.scatter(col[p["Rc_m"]] + 0.32, p["mu"], s=40, marker="^", color=_OUTCOME_COLOR[p["dynamic"]],
                               edgecolors="k", linewidths=0.5)
                ax.set_title(f"{d}, J2,3 : J1,4 x {r:g}", fontsize=9)
                ax.set_xticks(range(len(rcs)), [f"{rc:g}" for rc in rcs], fontsize=7)
                ax.grid(alpha=0.3)
                if i == len(directions) - 1:
                    ax.set_xlabel("inner-wall radius Rc [m]")
                if j == 0:
                    ax.set_ylabel("wall mu")
        speed = "" if creep is None else f" at {creep:g} m/s"
        handles = [plt.Line2D([], [], ls="", marker="o", ms=12, color=c, label=f"dynamic {o}{speed}")
                   for o, c in _OUTCOME_COLOR.items()]
        handles += [plt.Line2D([], [], ls="", marker="s", ms=6, color=_OUTCOME_COLOR[o], label=f"quasi-static {o}")
                    for o in ("pass", "stall")]
        handles.append(plt.Line2D([], [], ls="", marker="o", ms=12, mfc="none", mec="k", mew=2,
                                  label="pass and stall disagree"))
        if fast:
            handles.append(plt.Line2D([], [], ls="", marker="^", ms=6, color="0.6", mec="k", mew=0.5,
                                      label=f"dynamic at {operating:g} m/s"))
        fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
        agree = doc.get("agreement")
        for ax in axes.ravel():
            ax.margins(x=0.25, y=0.15)
        fig.suptitle("Through a 90 deg elbow: dynamic co-simulation" + speed + "\nvs the posture-solving quasi-static "
                     "passage" + ("" if agree is None else f" (agree on {agree:.0%} of {doc['valid_points']} points)"),
                     fontsize=10)
        fig.tight_layout(rect=(0, 0.1, 1, 0.93))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
