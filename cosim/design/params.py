"""Robot parameters (paper Table I) and the defaults of the design studies.

SI units and radians throughout; degrees appear only in user-facing names ending in _deg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from cosim.numbers import is_finite, is_whole

from .errors import ParameterError, PostureError

# The defaults every tool shares (the design tool, a scenario's [springs], the tuning
# loops): the mu springs are designed for, and the traction split the design assumes,
# that of the co-simulation's identical velocity-controlled drives. The paper's acrylic
# mu 0.7 and its optimal split are paper.MU_ACRYLIC and sharing = "optimal". The design
# mu is 10 % below the glossy paper's 0.55, the lowest friction the robot must climb on,
# so that the minimum-torque springs keep a margin there (at their design mu they have none).
DEFAULT_DESIGN_MU = 0.5
DEFAULT_CRAWL_SPEED = 0.5           # m/s, a scenario's [gait] speed_m_s; the drives' losses grow with it
DEFAULT_SHARING = "equal"
SHARINGS = ("equal", "optimal")
# Design-study defaults taken from the paper (Sections IV-VI).
DEFAULT_STEPS = 360                 # discretization of the 360 deg circular pipe
DEFAULT_SELECT_PHI = (0.0, math.radians(150.0))  # range where the paper picks max k(phi)
DEFAULT_MU_CAP = 1.0                # paper eq. (fric_opti) bounds F <= N, i.e. mu = 1
# The paper gives no bend radius. Its experiments bracket it: one 40 deg hinge per module
# failed in the sharp 90 deg elbow, two 35 deg hinges passed. With tangent submodules
# (geometry.bend_posture) that puts the inner-wall radius between 0.049 m and 0.071 m;
# the default is the middle of that bracket (inner-wall radius, not centre-line radius).
DEFAULT_INNER_WALL_RADIUS = 0.060


@dataclass(frozen=True)
class RobotParams:
    """Geometry and mass of the robot M1 -J1- L1 -J2- M2 -J3- L2 -J4- M3 (Table I).

    Attributes are SI (kg, m, N m, rad, m/s^2).
    """

    module_mass: float = 0.150       # m_m, one OmniCrawler module
    link_mass: float = 0.020         # m_l, one link
    module_length: float = 0.14      # l_1 = l_2 = l_3
    module_diameter: float = 0.050   # d
    link_length: float = 0.060       # L_1 = L_2
    pipe_diameter: float = 0.075     # D (Table I range 0.065-0.1 m)
    drive_torque_max: float = 1.0    # tau_max, saturation of one drive motor
    drives_per_module: int = 2       # one motor per chain-sprocket side
    drive_radius: float | None = None  # sprocket radius; None -> d/2 as in the paper
    hinge_limit: float = math.radians(35.0)  # fold-hinge joint limit (foldable module)
    submodules: int = 3              # submodules of a foldable module (2 hinges)
    gravity: float = 9.81

    def __post_init__(self) -> None:
        positive = ("module_mass", "module_length", "module_diameter", "link_length",
                    "pipe_diameter", "drive_torque_max", "gravity")
        for name in positive:
            value = getattr(self, name)
            if not (is_finite(value) and value > 0):
                raise ParameterError(f"{name} must be a finite number > 0, got {value!r}")
        if not (is_finite(self.link_mass) and self.link_mass >= 0):
            raise ParameterError(f"link_mass must be >= 0, got {self.link_mass!r}")
        if self.drive_radius is not None and not (is_finite(self.drive_radius) and self.drive_radius > 0):
            raise ParameterError(
                f"drive_radius must be > 0 (or unset for d/2), got {self.drive_radius!r}")
        if not (is_whole(self.drives_per_module) and self.drives_per_module >= 1):
            raise ParameterError(
                f"drives_per_module must be an integer >= 1, got {self.drives_per_module!r}")
        if not (is_whole(self.submodules) and self.submodules >= 1):
            raise ParameterError(f"submodules must be an integer >= 1, got {self.submodules!r}")
        if not (0 < self.hinge_limit < math.pi / 2):
            raise ParameterError(
                f"hinge_limit must be in (0, 90) deg, got {math.degrees(self.hinge_limit):g} deg")
        check_straight_fit(self.pipe_diameter, self.module_diameter, self.link_length)

    @property
    def sprocket_radius(self) -> float:
        return self.module_diameter / 2 if self.drive_radius is None else self.drive_radius

    @property
    def traction_max(self) -> float:
        """Largest traction one module can exert: its drives at saturation, paper eq. (3).

        The paper's F <= 2 tau_max / (d/2) reads as: two drive motors per module, each
        at tau_max on a sprocket of radius d/2, so it bounds the module's total traction
        (the sum over its submodules), not one contact.
        """
        return self.drives_per_module * self.drive_torque_max / self.sprocket_radius

    @property
    def total_mass(self) -> float:
        return 3 * self.module_mass + 2 * self.link_mass


def check_straight_fit(pipe_diameter: float, module_diameter: float,
                       link_length: float) -> None:
    """Raise PostureError unless d < D and D - d <= L (the zig-zag posture exists)."""
    if pipe_diameter <= module_diameter:
        raise PostureError(
            f"pipe diameter D = {pipe_diameter:g} m must exceed the module diameter "
            f"d = {module_diameter:g} m (D <= d: the modules do not fit); "
            "use a larger pipe or smaller modules")
    if link_length < pipe_diameter - module_diameter:
        raise PostureError(
            f"link length L = {link_length:g} m is shorter than D - d = "
            f"{pipe_diameter - module_diameter:g} m (L < D - d: the links cannot span "
            "between the walls); use a pipe with D <= d + L or longer links")


def check_mu(mu: float, name: str = "mu") -> float:
    """Validate a friction coefficient (> 0, finite) and return it as float."""
    try:
        value = float(mu)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number > 0, got {mu!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(
            f"{name} must be > 0 (a friction coefficient), got {mu!r}; "
            "acrylic is about 0.7, glossy paper 0.55")
    return value

