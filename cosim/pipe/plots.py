"""Drawing of a pipe network (both walls, interior, centre-line) with matplotlib.

draw_pipe() draws into an existing Axes at low z-order, so that the robot plots can draw
bodies on top of it; plot_network() makes a stand-alone figure. No pyplot: figures are
built with matplotlib.figure.Figure, so nothing depends on the display backend.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .network import Network
from .segments import Cone, Elbow, Segment

WALL_COLOR = "0.15"
FILL_COLOR = "#dde7f0"
CENTRE_COLOR = "0.45"


def short_label(index: int, seg: Segment) -> str:
    """e.g. "[2] glossy: straight D 65 mm, mu 0.55"."""
    name = f"{seg.name}: " if seg.name else ""
    if isinstance(seg, Elbow):
        what = f"elbow {math.degrees(seg.angle):+g}\N{DEGREE SIGN}, Rc {seg.centreline_radius * 1e3:g} mm"
    elif isinstance(seg, Cone):
        what = f"reducer {seg.diameter_in * 1e3:g}\N{RIGHTWARDS ARROW}{seg.diameter_out * 1e3:g} mm"
    else:
        what = f"straight D {seg.diameter * 1e3:g} mm"
    return f"[{index}] {name}{what}, mu {seg.mu:g}"


def draw_pipe(ax: Axes, network: Network, *, ds: float | None = None,
              wall_color: str = WALL_COLOR, fill_color: str | None = FILL_COLOR,
              centreline: bool = True, joints: bool = True, annotate: bool = False,
              zorder: float = 0.0) -> Axes:
    """Draw the pipe of `network` into `ax` (equal axes, metres) and return `ax`.

    Robot bodies drawn afterwards with zorder > zorder + 2 appear on top.
    """
    s = network.sample(ds if ds is not None else min(network.total_length / 400, 0.005))
    left, right = network.wall_points(s)
    mid = network.point(s)
    if fill_color is not None:
        ring = np.vstack([left, right[::-1]])
        # a collection, not ax.fill: a patch's data limits walk every Bezier segment of the ring
        ax.add_collection(PolyCollection([ring], facecolors=fill_color, linewidths=0, zorder=zorder))
    ax.plot(left[:, 0], left[:, 1], color=wall_color, lw=1.4, zorder=zorder + 2,
            label="pipe wall")
    ax.plot(right[:, 0], right[:, 1], color=wall_color, lw=1.4, zorder=zorder + 2)
    if centreline:
        ax.plot(mid[:, 0], mid[:, 1], color=CENTRE_COLOR, lw=0.8, ls=(0, (6, 3, 1, 3)),
                zorder=zorder + 1, label="centre-line")
    if joints and len(network) > 1:
        jl, jr = network.wall_points(network.joints)
        for a, b in zip(jl, jr):
            ax.plot([a[0], b[0]], [a[1], b[1]], color=wall_color, lw=0.6, ls=":",
                    zorder=zorder + 1)
    if annotate:
        # Index markers only; plot_network lists what each index is (long labels beside
        # a tall pipe would run into the axes).
        b = network.bounds
        pad = 0.025 * max(b.width, b.height)
        for ps in network:
            sm = 0.5 * (ps.s_start + ps.s_end)
            wl, _ = network.wall_points(sm)
            x, y = wl + pad * network.normal(sm)
            ax.annotate(f"[{ps.index}]", (x, y), fontsize=7, ha="center", va="center",
                        color="0.25", zorder=zorder + 3)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (up)")
    return ax


def plot_network(network: Network, path: str | Path | None = None, *,
                 title: str | None = None, annotate: bool = True,
                 size: tuple[float, float] = (6.0, 7.0), dpi: int = 150) -> Figure:
    """Stand-alone figure of the pipe; saved as PNG when `path` is given."""
    fig = Figure(figsize=size, dpi=dpi, layout="constrained")
    ax = fig.add_subplot()
    draw_pipe(ax, network, annotate=annotate)
    b = network.bounds
    pad = 0.12 * max(b.width, b.height)
    ax.set_xlim(b.xmin - pad, b.xmax + pad)
    ax.set_ylim(b.ymin - pad, b.ymax + pad)
    ax.grid(True, lw=0.3, alpha=0.5)
    handles, labels = ax.get_legend_handles_labels()
    if annotate:
        handles += [Line2D([], [], ls="none") for _ in network]
        labels += [short_label(ps.index, ps.segment) for ps in network]
    fig.legend(handles, labels, loc="outside lower center", fontsize=7, frameon=False,
               handlelength=2.5)
    ax.set_title(title or f"pipe network, {network.total_length:.3g} m centre-line")
    if path is not None:
        fig.savefig(path)
    return fig
