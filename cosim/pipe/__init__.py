"""Pipe network of the co-simulation: centre-line of straights, conical reducers and
circular elbows in the vertical plane (x horizontal, y up), with fast point-to-wall
queries for the contact model.

Python API (SI units, radians; degrees only in names ending in _deg):

    Straight(length, diameter, mu)                      segments (frozen dataclasses)
    Cone(length, diameter_in, diameter_out, mu)         alias Reducer
    Elbow(angle, centreline_radius, diameter, mu)             angle > 0 turns left; Rc centre-line
    Network(segments, start=(0, 0), direction=pi/2)     placed, tangent-continuous
      .point(s) .tangent(s) .normal(s) .curvature(s) .diameter(s) .mu(s) .segment_index(s)
      .query(points, s_guess=None) -> WallQuery         closest centre-line point, both walls
      .total_length .bounds .joints .placed .wall_points(s) .sample(ds)
    network_from_dict(doc) / load_network(path) / network_to_dict(net)   [pipe] TOML spec
    straight_vertical, straight_pipe, elbow_network, elbow90_h2v, elbow90_v2h, elbow45,
    reducer_network                                     ready-made networks
    draw_pipe(ax, net), plot_network(net, path)         matplotlib drawing

Benchmark of the query: python -m cosim.pipe.bench
"""
from .builders import (
    DEFAULT_DIAMETER,
    DEFAULT_INNER_WALL_RADIUS,
    DEFAULT_MU,
    GLOSSY_MU,
    default_centreline_radius,
    elbow45,
    elbow90_h2v,
    elbow90_v2h,
    elbow_network,
    reducer_network,
    straight_pipe,
    straight_vertical,
)
from .errors import PipeSpecError
from .network import DIAMETER_TOLERANCE, Bounds, Network, PlacedSegment
from .segments import Cone, Elbow, Reducer, Segment, Straight
from .spec import load_network, network_from_dict, network_to_dict
from .walls import WallQuery, WallSide


def __getattr__(name: str):
    # Plotting pulls in matplotlib; load it only when asked for.
    if name in ("draw_pipe", "plot_network"):
        from . import plots
        return getattr(plots, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Bounds", "Cone", "DEFAULT_DIAMETER", "DEFAULT_INNER_WALL_RADIUS", "DEFAULT_MU",
    "DIAMETER_TOLERANCE", "Elbow", "GLOSSY_MU", "Network", "PipeSpecError", "PlacedSegment",
    "Reducer", "Segment", "Straight", "WallQuery", "WallSide", "default_centreline_radius",
    "draw_pipe", "elbow45", "elbow90_h2v", "elbow90_v2h", "elbow_network", "load_network",
    "network_from_dict", "network_to_dict", "plot_network", "reducer_network",
    "straight_pipe", "straight_vertical",
]
