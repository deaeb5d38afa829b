"""Ready-made networks for the scenarios (SI units; angles in rad unless named _deg)."""
from __future__ import annotations

import math
from collections.abc import Sequence

from .network import Network
from .segments import Cone, Elbow, Straight

DEFAULT_DIAMETER = 0.075   # m, the paper's test pipe
DEFAULT_MU = 0.7           # acrylic
GLOSSY_MU = 0.55           # glossy paper lining, the paper's low-friction experiment
# Inner-wall radius of the "sharp" elbow. Same value and meaning as
# cosim.design.params.DEFAULT_BEND_RADIUS (the paper's Rc is the inner-wall radius);
# here Rc is the centre-line radius, so the default Rc is this + D/2.
DEFAULT_INNER_WALL_RADIUS = 0.060


def default_centreline_radius(D: float = DEFAULT_DIAMETER) -> float:
    """Centre-line radius of the default sharp elbow for pipe diameter D."""
    return DEFAULT_INNER_WALL_RADIUS + D / 2


def straight_pipe(length: float = 1.0, D: float = DEFAULT_DIAMETER, mu: float = DEFAULT_MU,
                  direction_deg: float = 90.0,
                  start: Sequence[float] = (0.0, 0.0)) -> Network:
    """One straight pipe at any inclination (90 deg = vertically up, 0 = horizontal)."""
    return Network([Straight(length, D, mu)], start=start, direction=math.radians(direction_deg))


def straight_vertical(length: float = 1.0, D: float = DEFAULT_DIAMETER, mu: float = DEFAULT_MU,
                      start: Sequence[float] = (0.0, 0.0)) -> Network:
    """Vertical straight pipe going up from `start`."""
    return straight_pipe(length, D, mu, 90.0, start)


def elbow_network(first_length: float = 0.5, angle: float = math.pi / 2,
                  Rc: float | None = None, D: float = DEFAULT_DIAMETER,
                  mu: float = DEFAULT_MU, second_length: float = 0.5,
                  direction_deg: float = 0.0,
                  start: Sequence[float] = (0.0, 0.0)) -> Network:
    """Straight - elbow (signed angle, > 0 turns left) - straight.

    Horizontal to vertical up: direction_deg = 0, angle = +pi/2. Vertical up to
    horizontal: direction_deg = 90, angle = -pi/2 (ends heading +x). Rc is the
    centre-line radius (default: default_centreline_radius(D)).
    """
    rc = default_centreline_radius(D) if Rc is None else Rc
    return Network([Straight(first_length, D, mu), Elbow(angle, rc, D, mu),
                    Straight(second_length, D, mu)],
                   start=start, direction=math.radians(direction_deg))


def elbow90_h2v(D: float = DEFAULT_DIAMETER, Rc: float | None = None, mu: float = DEFAULT_MU,
                first_length: float = 0.5, second_length: float = 0.5) -> Network:
    """Horizontal run (heading +x), 90 deg elbow, vertical climb."""
    return elbow_network(first_length, math.pi / 2, Rc, D, mu, second_length, 0.0)


def elbow90_v2h(D: float = DEFAULT_DIAMETER, Rc: float | None = None, mu: float = DEFAULT_MU,
                first_length: float = 0.5, second_length: float = 0.5) -> Network:
    """Vertical climb, 90 deg elbow, horizontal run heading +x."""
    return elbow_network(first_length, -math.pi / 2, Rc, D, mu, second_length, 90.0)


def elbow45(D: float = DEFAULT_DIAMETER, Rc: float | None = None, mu: float = DEFAULT_MU,
            first_length: float = 0.5, second_length: float = 0.5,
            direction_deg: float = 90.0) -> Network:
    """Climb at direction_deg, then a 45 deg elbow turning right (towards +x)."""
    return elbow_network(first_length, -math.pi / 4, Rc, D, mu, second_length, direction_deg)


def reducer_network(D1: float = 0.1, D2: float = 0.065, mu: float = DEFAULT_MU,
                    first_length: float = 0.5, cone_length: float = 0.1,
                    second_length: float = 0.5, direction_deg: float = 90.0,
                    start: Sequence[float] = (0.0, 0.0)) -> Network:
    """Straight D1 - concentric conical reducer D1 -> D2 - straight D2.

    The default cone length is about that of a standard 4" x 2.5" butt-weld reducer.
    """
    return Network([Straight(first_length, D1, mu), Cone(cone_length, D1, D2, mu),
                    Straight(second_length, D2, mu)],
                   start=start, direction=math.radians(direction_deg))
