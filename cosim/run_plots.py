"""Plots of one run (PNG): the robot in the pipe at a few instants, position and speed,
normal and friction forces per contact with mu N, drive torques with the saturation line,
hinge angles and SEA torques.

A run hands its plots over as a cosim.plot_job.PlotJob; they read its time series from
the run's directory, so that they can be drawn after its verdict, in another process.
Each figure is laid out by hand and drawn once: tight_layout and bbox_inches="tight"
would each draw it again, and the tick and text layout of a draw is most of a plot's cost.
"""
from __future__ import annotations

import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from cosim.pipe import draw_pipe
from cosim.plot_job import PlotJob

# At most this many rows go into the plots (thinned evenly): enough for a plot, bounded
# however long the run.
PLOT_ROWS = 6000
DPI = 110


def plot_run(job: PlotJob, only: tuple[str, ...] | None = None) -> list[Path]:
    """The run's plots (PLOTS names; default all) into job.out, each written whole or not at all."""
    from cosim.master import read_results, results_info

    names = tuple(PLOTS) if only is None else only
    data: dict[str, np.ndarray] = {}
    if any(PLOTS[n][1] for n in names):
        rows = results_info(job.out)[0]
        data = read_results(job.out, every=max(1, math.ceil(rows / PLOT_ROWS)))
    picks = _picks(list(job.snapshots))
    paths = []
    for n in names:
        draw, needs_data = PLOTS[n]
        paths.append(_save(draw(job, data if needs_data else picks), job.out / n))
    return paths


def _picks(snapshots: list[tuple[float, dict]]) -> list[tuple[float, dict]]:
    """About six instants, evenly spaced, ending with the last."""
    picks = snapshots[:: max(1, len(snapshots) // 6)]
    if picks[-1][0] != snapshots[-1][0]:
        picks.append(snapshots[-1])
    return picks


def _robot(ax, pose: dict, color: Any, alpha: float) -> None:
    """Links as lines, modules as rectangles of the module's diameter, contacts as dots."""
    r = pose["radius"]
    polys = []
    for name, a, b in zip(pose["names"], pose["start"], pose["end"]):
        if name.startswith("L"):
            ax.plot([a[0], b[0]], [a[1], b[1]], color=color, lw=2, alpha=alpha, zorder=3)
        else:
            d = b - a
            n = np.array([-d[1], d[0]]) / max(np.hypot(*d), 1e-12) * r
            polys.append(np.array([a + n, b + n, b - n, a - n]))
    ax.add_collection(PolyCollection(polys, facecolors=[color], alpha=alpha * 0.5, zorder=2, linewidths=0))
    c = pose["contacts"]
    ax.plot(c[:, 0], c[:, 1], ".", color=color, ms=3, alpha=alpha, zorder=4)


def _title(ax, text: str, **kw) -> None:
    """An axes title at a fixed height (matplotlib's automatic placement costs a tick layout)."""
    ax.set_title(text, y=1.0, **kw)


def _robot_in_pipe(job: PlotJob, picks: list[tuple[float, dict]]) -> Figure:
    b = job.net.bounds
    aspect = min(3.0, max(1 / 3, (b.height + 0.1) / (b.width + 0.1)))  # the pipe's, within 1:3 .. 3:1
    aw = 5.6 if aspect <= 1 else 5.6 / aspect                       # the axes' size in inches
    ah = aw * aspect
    w, h = aw + 2.2, ah + 1.1                                        # room for labels, title and colour bar
    fig = Figure(figsize=(w, h))
    ax = fig.add_axes((0.85 / w, 0.6 / h, aw / w, ah / h))
    draw_pipe(ax, job.net)
    cmap = colormaps["viridis"]
    labelled: list[np.ndarray] = []
    for k, (ts, pose) in enumerate(picks):
        colour = cmap(k / max(1, len(picks) - 1))
        _robot(ax, pose, colour, 0.9)
        at = np.asarray(pose["start"][0], dtype=float)
        if all(np.hypot(*(at - p)) > 0.04 for p in labelled):      # a stalled robot's instants would overlap
            ax.annotate(f"{ts:.2f} s", (float(at[0]), float(at[1])), fontsize=7, color=colour)
            labelled.append(at)
    times = [ts for ts, _ in picks]
    bar = fig.colorbar(ScalarMappable(norm=Normalize(times[0], times[-1]), cmap=cmap),
                       cax=fig.add_axes(((aw + 1.1) / w, 0.6 / h + ah / 4 / h, 0.15 / w, ah / 2 / h)))
    bar.set_label("time [s]")
    _title(ax, f"{job.title}: robot at {len(picks)} instants")
    if job.mirrored:  # simulated mirrored (M1/M3 on the right wall): show the pipe as specified
        ax.invert_xaxis()
        ax.set_xlabel("x [m] of the mirrored simulation, shown flipped (M1, M3 on the right wall)")
    else:
        ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")   # the axes as sized above; a slender pipe gets room beside it
    ax.xaxis.set_major_locator(MaxNLocator(4))
    return fig


def _snapshots(job: PlotJob, picks: list[tuple[float, dict]]) -> Figure:
    """The instants side by side, each zoomed on the robot."""
    n = min(6, len(picks))
    sel = [picks[k] for k in sorted({round(k * (len(picks) - 1) / max(1, n - 1)) for k in range(n)})]
    n = len(sel)
    fig = Figure(figsize=(2.6 * n, 4.2))
    axes = fig.subplots(1, n, squeeze=False)[0]
    fig.subplots_adjust(left=0.9 / (2.6 * n), right=1 - 0.15 / (2.6 * n), bottom=0.12, top=0.84, wspace=0.45)
    for ax, (ts, pose) in zip(axes, sel):
        draw_pipe(ax, job.net, centreline=False, joints=False)
        _robot(ax, pose, "tab:blue", 0.9)
        pts = np.vstack([pose["start"], pose["end"]])
        lo, hi = pts.min(axis=0) - 0.06, pts.max(axis=0) + 0.06
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        if job.mirrored:
            ax.invert_xaxis()
        _title(ax, f"t = {ts:.2f} s", fontsize=9)
        ax.tick_params(labelsize=7)
        ax.xaxis.set_major_locator(MaxNLocator(2))
        ax.yaxis.set_major_locator(MaxNLocator(5))
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("")
    axes[0].set_ylabel("y [m]")
    fig.suptitle(f"{job.title}: the robot at {n} instants (zoomed)")
    return fig


def _two_rows(legend_width: float = 1.6) -> tuple[Figure, Any, Any]:
    """A figure of two time axes sharing x, with room on the right for their legends (inches)."""
    width = 6.6 + legend_width
    fig = Figure(figsize=(width, 6))
    a1, a2 = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(left=0.9 / width, right=1 - (legend_width + 0.15) / width, bottom=0.09, top=0.88,
                        hspace=0.25)
    return fig, a1, a2


def _position_speed(job: PlotJob, data: dict[str, np.ndarray]) -> Figure:
    t = data["time_s"]
    fig, a1, a2 = _two_rows()
    a1.plot(t, data["robot.ref.s"] - data["robot.ref.s"][0], label="distance along the pipe")
    a1.set_ylabel("distance [m]")
    a2.plot(t, data["robot.ref.v"], label="robot speed")
    a2.plot(t, data[f"{job.drive_names[0]}.w_ref"] * job.sprocket_radius, "--", label="commanded track speed")
    a2.plot(t, data[f"{job.drive_names[0]}.v_track"], ":", label="track speed (M1 left)")
    a2.set_ylabel("speed [m/s]")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
        _legend_right(a)
    fig.suptitle(f"{job.title}: position and speed")
    return fig


def _contact_forces(job: PlotJob, data: dict[str, np.ndarray]) -> Figure:
    """Normal and traction force per contact, with the friction limit mu N."""
    t = data["time_s"]
    contacts = sorted({c[len("robot."):-len(".own.N")] for c in data if c.endswith(".own.N")})
    n = len(contacts)
    cols = 3
    rows = math.ceil(n / cols)
    height = 2.4 * rows + 0.9
    fig = Figure(figsize=(11, height))
    axes = fig.subplots(rows, cols, sharex=True, squeeze=False)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=1.05 / height, top=1 - 0.55 / height, hspace=0.3, wspace=0.2)
    mu = np.asarray(job.net.mu(np.clip(data["robot.ref.s"], 0, job.net.total_length)))
    for ax, c in zip(axes.flat, contacts):
        N = data[f"robot.{c}.own.N"] + data[f"robot.{c}.opp.N"]
        F = data[f"robot.{c}.own.F"] + data[f"robot.{c}.opp.F"]
        ax.plot(t, N, label="N")
        ax.plot(t, F, label="F (traction)")
        ax.plot(t, mu * N, "k--", lw=0.8, label="mu N")
        sl = (data[f"robot.{c}.own.slide"] > 0) & (data[f"robot.{c}.own.N"] > 0.05)
        if np.any(sl):
            ax.plot(t[sl], F[sl], "r.", ms=2, label="sliding")
        _title(ax, c, fontsize=9)
        ax.yaxis.set_major_locator(MaxNLocator(4))
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, fontsize=8, ncol=4, loc="lower center", bbox_to_anchor=(0.5, 0.0))
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("force [N]")
    fig.suptitle(f"{job.title}: normal and friction force per contact")
    return fig


def _actuators(job: PlotJob, data: dict[str, np.ndarray]) -> Figure:
    """Drive torques against their saturation; hinge angles against the checks' limit
    and the SEA torques (foldable modules), or the passive joint torques (rigid ones)."""
    t = data["time_s"]
    fig, a1, a2 = _two_rows(legend_width=2.3)
    for d in job.drive_names:
        a1.plot(t, data[f"{d}.tau_out"], lw=0.9, label=d.replace("drive_", ""))
    for sgn in (1, -1):
        a1.axhline(sgn * job.tau_max, color="r", ls="--", lw=1)
    a1.set_ylabel("drive torque [N m]")
    _title(a1, "crawler drives (red: saturation)")
    _legend_right(a1)
    if job.sea_names:
        for s in job.sea_names:
            m, h = s[4:6], s[6:]
            a2.plot(t, np.degrees(data[f"robot.{m}.{h}.q"]), lw=0.9, label=f"{m}.{h} angle")
        for sgn in (1, -1):
            a2.axhline(sgn * job.hinge_limit_deg, color="r", ls="--", lw=1)
        a2.set_ylabel("hinge angle [deg]")
        _title(a2, f"fold hinges (red: the limit, [checks] hinge_limit_deg = {job.hinge_limit_deg:g})")
        ax3 = a2.twinx()
        for s in job.sea_names:
            ax3.plot(t, data[f"{s}.tau_hinge"], ":", lw=0.8)
        ax3.set_ylabel("SEA torque [N m] (dotted)")
        _legend_right(a2, offset=1.13)
    else:
        for k in (1, 2, 3, 4):
            a2.plot(t, data[f"robot.J{k}.tau"], label=f"J{k}")
        a2.set_ylabel("spring torque [N m]")
        _legend_right(a2)
        _title(a2, "rigid modules: passive joint torques")
    a2.set_xlabel("time [s]")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle(f"{job.title}: actuators")
    return fig


def _legend_right(ax, offset: float = 1.01) -> None:
    """The legend beside the axes, where it hides no curve (the figure leaves room for it)."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(offset, 1.0), borderaxespad=0.0)


def _save(fig: Figure, path: Path) -> Path:
    """The figure drawn once into path, through a temporary file: a stop leaves the old
    plot or the new one, never half of one."""
    part = path.with_name(f".{path.name}.part")
    try:
        fig.savefig(part, dpi=DPI, format="png")
        os.replace(part, path)
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    return path


# file name -> (drawing function, whether it draws the time series (else the snapshots))
PLOTS: dict[str, tuple[Callable[[PlotJob, Any], Figure], bool]] = {
    "robot_in_pipe.png": (_robot_in_pipe, False),
    "robot_snapshots.png": (_snapshots, False),
    "position_speed.png": (_position_speed, True),
    "contact_forces.png": (_contact_forces, True),
    "actuators.png": (_actuators, True),
}
