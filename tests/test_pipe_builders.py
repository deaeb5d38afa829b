"""Ready-made networks and the pipe drawing (cosim/pipe/builders.py, plots.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest
from matplotlib.figure import Figure

from cosim.pipe import (
    GLOSSY_MU,
    Cone,
    Elbow,
    default_centreline_radius,
    draw_pipe,
    elbow45,
    elbow90_h2v,
    elbow90_v2h,
    elbow_network,
    plot_network,
    reducer_network,
    straight_pipe,
    straight_vertical,
)


def test_straight_vertical_and_inclined():
    net = straight_vertical(1.0, 0.075, 0.7)
    assert net.end == pytest.approx((0.0, 1.0), abs=1e-15)
    assert net.tangent(0.5) == pytest.approx([0.0, 1.0], abs=1e-15)
    assert net.mu(0.5) == 0.7 and net.diameter(0.5) == 0.075
    glossy = straight_vertical(1.0, 0.075, GLOSSY_MU)
    assert glossy.mu(0.3) == 0.55
    horizontal = straight_pipe(2.0, 0.075, 0.7, direction_deg=0.0)
    assert horizontal.end == pytest.approx((2.0, 0.0))
    inclined = straight_pipe(1.0, 0.075, 0.7, direction_deg=30.0)
    assert inclined.end == pytest.approx((math.cos(math.pi / 6), 0.5))


def test_horizontal_to_vertical_elbow():
    rc = 0.1
    net = elbow90_h2v(D=0.075, Rc=rc, first_length=0.5, second_length=0.4)
    assert isinstance(net.segments[1], Elbow) and net.segments[1].angle == pytest.approx(
        math.pi / 2)
    assert net.placed[1].centre == pytest.approx((0.5, rc))
    assert net.end == pytest.approx((0.5 + rc, rc + 0.4))
    assert net.direction_end == pytest.approx(math.pi / 2)             # climbing at the end
    assert net.tangent(0.1) == pytest.approx([1.0, 0.0], abs=1e-15)    # horizontal start


def test_vertical_to_horizontal_elbow():
    rc = 0.1
    net = elbow90_v2h(D=0.075, Rc=rc, first_length=0.5, second_length=0.4)
    assert net.segments[1].angle == pytest.approx(-math.pi / 2)
    assert net.end == pytest.approx((rc + 0.4, 0.5 + rc))
    assert net.tangent(net.total_length) == pytest.approx([1.0, 0.0], abs=1e-15)


def test_default_elbow_radius_matches_the_design_tool_inner_wall_radius():
    net = elbow90_h2v(D=0.075)
    elbow = net.segments[1]
    assert elbow.centreline_radius == pytest.approx(default_centreline_radius(0.075))
    assert elbow.inner_wall_radius == pytest.approx(0.060)


def test_elbow45_and_generic_elbow_network():
    net = elbow45(D=0.075, Rc=0.1, first_length=0.3, second_length=0.3)
    assert net.direction_end == pytest.approx(math.radians(45))
    assert net.segments[1].length == pytest.approx(0.1 * math.pi / 4)
    net = elbow_network(0.2, math.radians(60), 0.08, 0.065, 0.6, 0.1, direction_deg=-30.0)
    assert net.direction_end == pytest.approx(math.radians(30))
    assert net.total_length == pytest.approx(0.3 + 0.08 * math.radians(60))
    assert np.all(net.mu(net.sample()) == 0.6)


def test_reducer_network():
    net = reducer_network()                     # 100 mm -> 65 mm, upwards
    assert isinstance(net.segments[1], Cone)
    assert net.diameter([0.25, 0.55, 0.9]) == pytest.approx([0.1, 0.0825, 0.065])
    assert net.end == pytest.approx((0.0, 1.1), abs=1e-15)
    assert net.bounds.width == pytest.approx(0.1)


def test_draw_pipe_puts_walls_and_centre_line_on_equal_axes():
    net = reducer_network()
    fig = Figure()
    ax = fig.add_subplot()
    assert draw_pipe(ax, net, annotate=True) is ax
    labels = [line.get_label() for line in ax.get_lines()]
    assert "pipe wall" in labels and "centre-line" in labels
    assert len(ax.get_lines()) >= 3 + len(net.joints)             # 2 walls, centre, joints
    assert ax.get_aspect() == 1.0
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel().startswith("y [m]")
    # The drawn walls are the network's walls.
    left = ax.get_lines()[0].get_xydata()
    q = net.query(left)
    assert np.abs(q.left.clearance).max() < 1e-12
    assert len(ax.texts) == len(net)                               # index markers


def test_plot_network_writes_a_png(tmp_path):
    path = tmp_path / "pipe.png"
    fig = plot_network(elbow90_v2h(), path, title="v2h")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    ax = fig.axes[0]
    b = elbow90_v2h().bounds
    x0, x1 = ax.get_xlim()
    assert x0 < b.xmin and x1 > b.xmax
