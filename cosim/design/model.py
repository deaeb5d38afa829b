"""A posture together with its equilibrium equations and contact limits."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ParameterError
from .geometry import Posture, bend_posture, straight_posture
from .lp import Contacts
from .params import RobotParams
from .statics import Equilibrium, assemble


@dataclass(frozen=True, eq=False)
class Model:
    params: RobotParams
    posture: Posture
    eq: Equilibrium
    contacts: Contacts

    @classmethod
    def of(cls, params: RobotParams, posture: Posture) -> Model:
        return cls(params, posture, assemble(posture),
                   Contacts(posture.contact_module, 3, params.traction_max))

    @classmethod
    def straight(cls, params: RobotParams, submodules: int = 1) -> Model:
        return cls.of(params, straight_posture(params, submodules))

    @classmethod
    def bend(cls, params: RobotParams, inner_wall_radius: float) -> Model:
        return cls.of(params, bend_posture(params, inner_wall_radius))

    def module_sums(self, values: np.ndarray) -> np.ndarray:
        """Sum per-contact values (..., nc) over each module -> (..., 3)."""
        S = np.zeros((3, len(self.posture.contact_module)))
        S[self.posture.contact_module, np.arange(S.shape[1])] = 1.0
        return np.asarray(values) @ S.T


def straight_gravity(g: float, inclination: float) -> np.ndarray:
    """Gravity in the straight-pipe frame (travel along +y, M1/M3's wall at -x) at the
    frame angle `inclination` (rad, gravity_angle of the pipe's inclination and zigzag side).

    90 deg: vertical climb (M1 on top); 0: horizontal with M1/M3 on the lower wall; 180
    deg: horizontal with M1/M3 on the upper wall (M2 on the lower); -90 deg: descent.
    """
    return g * np.array([-math.cos(inclination), -math.sin(inclination)])


# The wall M1 and M3 ride on in an inclined or horizontal pipe (M2 rides on the other):
# one name in the design tool, the scenarios and every result.
ZIGZAG_SIDES = ("upper", "lower")


def gravity_angle(inclination: float, side: str) -> float:
    """straight_gravity's frame angle of a pipe inclined by `inclination` (rad above the
    horizontal, in [-90, 90] deg: 90 climbing up, 0 horizontal, -90 down) with M1/M3 on
    the `side` wall (upper or lower; either in a vertical pipe)."""
    if side not in ZIGZAG_SIDES:
        raise ParameterError(f"zigzag side must be one of {', '.join(ZIGZAG_SIDES)}, got {side!r}")
    if not (math.isfinite(inclination) and abs(inclination) <= math.pi / 2 + 1e-12):
        raise ParameterError(f"inclination must be in [-90, 90] deg (the pipe's angle above the horizontal; "
                             f"M1/M3's wall is the zigzag side), got {math.degrees(inclination):g} deg")
    return inclination if side == "lower" else math.pi - inclination


def pipe_inclination(angle: float) -> tuple[float, str | None]:
    """The inverse of gravity_angle: (inclination in rad, zigzag side), the side None
    where the pipe is vertical (no wall is upper)."""
    c = math.cos(angle)
    side = None if abs(c) < 1e-9 else ("lower" if c > 0 else "upper")
    return math.asin(max(-1.0, min(1.0, math.sin(angle)))), side


def inclination_record(angle: float) -> dict[str, object]:
    """{inclination_deg, zigzag_side} of a frame angle, as every JSON result gives them."""
    inc, side = pipe_inclination(angle)
    return {"inclination_deg": math.degrees(inc), "zigzag_side": side}


def inclination_text(angle: float) -> str:
    """'inclination 45 deg, M1/M3 on the upper wall' for a frame angle (vertical: no side)."""
    inc, side = pipe_inclination(angle)
    return f"inclination {math.degrees(inc):g} deg" + ("" if side is None else f", M1/M3 on the {side} wall")


def bend_gravity(g: float, phi: np.ndarray) -> np.ndarray:
    """Gravity in the bend-posture frame for robot positions phi (rad) -> (n, 2).

    The posture at phi is the phi = 0 posture rotated by phi about the bend centre, with
    gravity (0, -g); in the posture's own frame gravity is rotated by -phi instead.
    """
    phi = np.asarray(phi, dtype=float)
    return g * np.stack([-np.sin(phi), -np.cos(phi)], axis=-1)
