"""Pipe segments before placement: straight pipe, conical reducer, circular elbow.

A segment only knows its own shape (lengths in m, angles in rad, mu dimensionless); the
Network places segments one after the other, tangent-continuous, in the vertical plane.
Each constructor validates its values and raises PipeSpecError naming the field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from cosim.numbers import is_finite

from .errors import PipeSpecError

MU_MAX = 2.0          # above this a "friction coefficient" is almost surely a typo
ANGLE_MAX = 2 * math.pi


def _number(name: str, value: object) -> float:
    if not is_finite(value):
        raise PipeSpecError(f"{name} must be a finite number, got {value!r}")
    return float(value)


def check_positive(name: str, value: object, unit: str = "m") -> float:
    v = _number(name, value)
    if not v > 0:
        raise PipeSpecError(f"{name} = {v:g} {unit} is out of range; allowed: {name} > 0 {unit}")
    return v


def check_mu(value: object, name: str = "mu") -> float:
    v = _number(name, value)
    if not 0 < v <= MU_MAX:
        raise PipeSpecError(f"{name} = {v:g} is out of range; allowed: 0 < {name} <= {MU_MAX:g}")
    return v


class _ConstantDiameter:
    """A segment of one inner diameter: the same at its inlet and outlet."""

    diameter: float

    @property
    def diameter_in(self) -> float:
        return self.diameter

    @property
    def diameter_out(self) -> float:
        return self.diameter


@dataclass(frozen=True)
class Straight(_ConstantDiameter):
    """Straight pipe of constant inner diameter."""

    length: float
    diameter: float
    mu: float
    name: str = ""
    kind: ClassVar[str] = "straight"

    def __post_init__(self) -> None:
        check_positive("length", self.length)
        check_positive("diameter", self.diameter)
        check_mu(self.mu)

    @property
    def turn(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Cone:
    """Straight centre-line whose inner diameter varies linearly from diameter_in to
    diameter_out (a concentric reducer or expander)."""

    length: float
    diameter_in: float
    diameter_out: float
    mu: float
    name: str = ""
    kind: ClassVar[str] = "reducer"

    def __post_init__(self) -> None:
        check_positive("length", self.length)
        check_positive("diameter_in", self.diameter_in)
        check_positive("diameter_out", self.diameter_out)
        check_mu(self.mu)

    @property
    def turn(self) -> float:
        return 0.0

    @property
    def half_angle(self) -> float:
        """Wall tilt relative to the centre-line, atan(dD/ds / 2) (signed, rad)."""
        return math.atan((self.diameter_out - self.diameter_in) / (2 * self.length))


Reducer = Cone


@dataclass(frozen=True)
class Elbow(_ConstantDiameter):
    """Circular bend: signed angle (rad, > 0 turns left / counter-clockwise) and
    centre-line bend radius Rc (m)."""

    angle: float
    centreline_radius: float
    diameter: float
    mu: float
    name: str = ""
    kind: ClassVar[str] = "elbow"

    def __post_init__(self) -> None:
        a = _number("angle", self.angle)
        # A full turn would always close onto its own inlet.
        if not (0 < abs(a) < ANGLE_MAX):
            raise PipeSpecError(f"angle = {a:g} rad ({math.degrees(a):g} deg) is out of range; "
                                f"allowed: 0 < |angle| < 360 deg")
        rc = check_positive("centreline_radius", self.centreline_radius)
        d = check_positive("diameter", self.diameter)
        check_mu(self.mu)
        # Rc = D/2 is the sharpest elbow: the inner wall shrinks to a point. Below it the
        # inner wall would fold over itself.
        if rc < d / 2 * (1 - 1e-12):
            raise PipeSpecError(
                f"centreline_radius = {rc:g} m is smaller than diameter/2 = {d / 2:g} m: the inner "
                f"wall would fold; allowed: centreline_radius >= diameter/2 = {d / 2:g} m")

    @property
    def length(self) -> float:
        return abs(self.angle) * self.centreline_radius

    @property
    def turn(self) -> float:
        return self.angle

    @property
    def inner_wall_radius(self) -> float:
        """Radius of the inner wall, Rc - D/2 (the paper's and cosim.design's Rc)."""
        return self.centreline_radius - self.diameter / 2


Segment = Straight | Cone | Elbow
