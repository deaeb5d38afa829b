"""Settings of the design commands: defaults, TOML file, command line (in that order).

A settings file has a [robot] and a [design] table, every key optional. Each key is
declared once, in ROBOT_KEYS and DESIGN_KEYS (cosim.schema: kind, default, unit, range,
what it is), and a file is checked against the declarations. SI units; angles in keys
ending in _deg, which are degrees in the file and radians in Settings and RobotParams,
under the name without _deg. Every key, at its default:

    [robot]                      # RobotParams, paper Table I
    module_mass = 0.150          # kg
    link_mass = 0.020
    module_length = 0.14         # m
    module_diameter = 0.050
    link_length = 0.060
    pipe_diameter = 0.075
    drive_torque_max = 1.0       # N m
    drives_per_module = 2
    drive_radius = 0.025         # m, sprocket; unset: d/2
    hinge_limit_deg = 35.0
    submodules = 3
    gravity = 9.81               # m/s^2

    [design]
    mu = 0.5                     # the design mu (the scenarios' and the tuning loops' default too)
    mu_cap = 1.0                 # bound of the paper's mu_lim problem (F <= mu_cap N)
    contacts = 1                 # contacts per module in the vertical design
    inclination_deg = 90.0       # straight pipe, above the horizontal: 90 climbing up, 0 horizontal
    zigzag_side = "upper"        # M1/M3's wall in an inclined pipe: upper or lower
    crawl_speed = 0.5            # m/s, for the drives' losses
    inner_wall_radius = 0.060    # m, the circular pipe's inner wall
    steps = 360
    select_phi_deg = [0.0, 150.0]
    preload_deg = [0.0, -90.0, -90.0, 0.0]   # relaxed angles of J1..J4
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.schema import POSITIVE, Range, Spec, unknown_keys

from .errors import ConfigError, DesignError
from .model import ZIGZAG_SIDES, gravity_angle, inclination_text
from .params import (
    DEFAULT_CRAWL_SPEED,
    DEFAULT_DESIGN_MU,
    DEFAULT_INNER_WALL_RADIUS,
    DEFAULT_MU_CAP,
    DEFAULT_SELECT_PHI,
    DEFAULT_STEPS,
    RobotParams,
)
from .springs import PAPER_PRELOAD


@dataclass(frozen=True)
class Settings:
    """Everything a design command needs (SI units, radians)."""

    robot: RobotParams = field(default_factory=RobotParams)
    mu: float = DEFAULT_DESIGN_MU
    mu_cap: float = DEFAULT_MU_CAP
    contacts: int = 1
    inclination: float = math.pi / 2
    zigzag_side: str = "upper"
    crawl_speed: float = DEFAULT_CRAWL_SPEED
    inner_wall_radius: float = DEFAULT_INNER_WALL_RADIUS
    steps: int = DEFAULT_STEPS
    select_phi: tuple[float, float] = DEFAULT_SELECT_PHI
    preload: tuple[float, ...] = PAPER_PRELOAD

    @property
    def gravity_angle(self) -> float:
        """The design frame's angle of the pipe (model.gravity_angle)."""
        return gravity_angle(self.inclination, self.zigzag_side)

    def where(self) -> str:
        """The pipe's inclination and M1/M3's wall, as every result prints them."""
        return inclination_text(self.gravity_angle)


_ROBOT, _DESIGN = RobotParams(), Settings()

# [robot]: the fields of RobotParams, which checks their physics (sizes > 0, the hinge
# limit in (0, 90) deg, D > d, ...); a range here would only say it twice.
ROBOT_KEYS: dict[str, Spec] = {
    "module_mass": Spec("number", _ROBOT.module_mass, unit="kg", help="module mass m_m"),
    "link_mass": Spec("number", _ROBOT.link_mass, unit="kg", help="link mass m_l"),
    "module_length": Spec("number", _ROBOT.module_length, unit="m", help="module length l"),
    "module_diameter": Spec("number", _ROBOT.module_diameter, unit="m", help="module diameter d"),
    "link_length": Spec("number", _ROBOT.link_length, unit="m", help="link length L"),
    "pipe_diameter": Spec("number", _ROBOT.pipe_diameter, unit="m", help="pipe diameter D"),
    "drive_torque_max": Spec("number", _ROBOT.drive_torque_max, unit="N.m",
                             help="drive motor saturation torque tau_max"),
    "drives_per_module": Spec("whole", _ROBOT.drives_per_module, help="drive motors per module"),
    "drive_radius": Spec("number", _ROBOT.drive_radius, unit="m", help="drive sprocket radius, d/2 unless set"),
    "hinge_limit_deg": Spec("number", math.degrees(_ROBOT.hinge_limit), unit="deg", help="fold-hinge limit"),
    "submodules": Spec("whole", _ROBOT.submodules, help="submodules per foldable module"),
    "gravity": Spec("number", _ROBOT.gravity, unit="m/s^2", help="gravitational acceleration"),
}
# [design]: the other fields of Settings, with the ranges the design functions need (which
# check them again, for callers of the API).
DESIGN_KEYS: dict[str, Spec] = {
    "mu": Spec("number", _DESIGN.mu, POSITIVE, help="wall friction coefficient"),
    "mu_cap": Spec("number", _DESIGN.mu_cap, POSITIVE, help="friction bound of the paper's mu_lim problem, "
                                                             "F <= mu_cap N"),
    "contacts": Spec("whole", _DESIGN.contacts, Range(1), help="contacts per module in the vertical design"),
    "inclination_deg": Spec("number", math.degrees(_DESIGN.inclination), Range(-90.0, 90.0), unit="deg",
                            help="straight pipe's angle above the horizontal: 90 climbing up, 0 horizontal, "
                                 "-90 down (M1/M3's wall: zigzag_side)"),
    "crawl_speed": Spec("number", _DESIGN.crawl_speed, Range(0.0), unit="m/s",
                        help="crawl speed at which the drives' losses are counted"),
    "zigzag_side": Spec("choice", _DESIGN.zigzag_side, choices=ZIGZAG_SIDES,
                        help="the wall M1 and M3 ride on in an inclined pipe (M2 on the other), as in a "
                             "scenario's [robot] zigzag_side"),
    "inner_wall_radius": Spec("number", _DESIGN.inner_wall_radius, POSITIVE, unit="m",
                        help="inner-wall radius Rc of the circular pipe"),
    "steps": Spec("whole", _DESIGN.steps, Range(2), help="positions phi around the circular pipe"),
    "select_phi_deg": Spec("numbers", [math.degrees(a) for a in _DESIGN.select_phi], Range(0.0, 360.0), size=2,
                           items="lo, hi", unit="deg", help="phi range of the paper's spring selection"),
    "preload_deg": Spec("numbers", [math.degrees(q) for q in _DESIGN.preload], Range(-180.0, 180.0), size=4,
                        items="J1..J4", unit="deg", help="relaxed spring angles"),
}
SECTIONS = {"robot": ROBOT_KEYS, "design": DESIGN_KEYS}
# [design] keys of earlier versions, and what took their place.
RENAMED_KEYS = {"bend_radius": "the radius of the inner wall; a scenario's elbow takes it as inner_wall_radius, or "
                               "the centre line's as centreline_radius = inner_wall_radius + D/2"}


def field_name(key: str) -> str:
    """The Settings or RobotParams field of a key: a key ending in _deg holds radians
    under the name without it."""
    return key.removesuffix("_deg")


def _integral(spec: Spec, value: object) -> object:
    """An integer-valued float as an int for an integer key. The design tool has always
    read `steps = 360.0` as 360, where cosim.schema's `whole` refuses 3.0 (as scenario
    files do): settings files written for the older reading keep working."""
    if spec.kind == "whole" and isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def _si(key: str, value: Any) -> object:
    """A checked value in SI units: degrees (keys ending in _deg) in radians, lists as the
    tuples Settings holds."""
    if not key.endswith("_deg"):
        return value
    return tuple(math.radians(v) for v in value) if isinstance(value, list) else math.radians(value)


def _table(path: Path, section: str, table: object) -> dict[str, object]:
    """The keys one table of the file sets, checked against their declarations, in SI
    units (the rest keep their defaults: build_settings merges them)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{path}: [{section}] must be a table, got {table!r}")
    declared = SECTIONS[section]

    def where(key: str) -> str:
        return f"{path}: [{section}] {key}"

    for key in table:
        if section == "design" and key in RENAMED_KEYS:
            raise ConfigError(f"{where(key)}: this key is now inner_wall_radius ({RENAMED_KEYS[key]})")
    unknown_keys(table, declared, where, ConfigError)
    return {key: _si(key, declared[key].check(_integral(declared[key], value), where(key), ConfigError))
            for key, value in table.items()}


def _load(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML: {exc}") from None


def read_toml(path: str | Path) -> dict[str, dict[str, object]]:
    """Parse a settings file into {"robot": {...}, "design": {...}} of SI values."""
    path = Path(path)
    data = _load(path)
    unknown_keys(data, SECTIONS, lambda section: f"{path}: [{section}]", ConfigError, what="table")
    return {section: _table(path, section, data.get(section, {})) for section in SECTIONS}


def build_settings(file_values: dict[str, dict[str, object]] | None = None,
                   cli_values: dict[str, dict[str, object]] | None = None,
                   source: str = "settings") -> Settings:
    """Merge defaults < file < command line into validated Settings.

    Values are SI already (see read_toml); RobotParams validates the physics.
    """
    robot: dict[str, object] = {}
    design: dict[str, object] = {}
    for layer in (file_values or {}, cli_values or {}):
        robot.update(layer.get("robot", {}))
        design.update(layer.get("design", {}))
    kwargs: dict[str, Any] = {field_name(k): v for k, v in robot.items()}
    try:
        params = RobotParams(**kwargs)
    except DesignError as exc:
        raise type(exc)(f"{source}: {exc}") from None
    values: dict[str, Any] = {field_name(k): v for k, v in design.items()}
    return Settings(robot=params, **values)
