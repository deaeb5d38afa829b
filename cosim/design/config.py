"""Settings of the design commands: defaults, TOML file, command line (in that order).

TOML layout (every key optional; SI units, angles in keys ending in _deg):

    [robot]                      # RobotParams, paper Table I
    module_mass = 0.150          # kg
    link_mass = 0.020
    module_length = 0.14         # m
    module_diameter = 0.050
    link_length = 0.060
    pipe_diameter = 0.075
    drive_torque_max = 1.0       # N m
    drives_per_module = 2
    drive_radius = 0.025         # m, sprocket; default d/2
    hinge_limit_deg = 35.0
    submodules = 3
    gravity = 9.81               # m/s^2

    [design]
    mu = 0.7
    mu_cap = 1.0                 # bound of the paper's mu_lim problem (F <= mu_cap N)
    contacts = 1                 # contacts per module in the vertical design
    inclination_deg = 90.0       # straight pipe: 90 vertical climb, 0 horizontal
    bend_radius = 0.060          # m, inner-wall radius Rc of the circular pipe
    steps = 360
    select_phi_deg = [0.0, 150.0]
    preload_deg = [0.0, -90.0, -90.0, 0.0]   # relaxed angles of J1..J4
"""
from __future__ import annotations

import math
import tomllib
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.numbers import is_number, is_whole
from cosim.suggest import did_you_mean

from .errors import ConfigError, DesignError
from .params import DEFAULT_BEND_RADIUS, DEFAULT_MU, DEFAULT_MU_CAP, DEFAULT_SELECT_PHI, DEFAULT_STEPS, RobotParams
from .springs import PAPER_PRELOAD

# TOML key -> (RobotParams field, kind of value)
ROBOT_KEYS = {
    "module_mass": ("module_mass", "float"),
    "link_mass": ("link_mass", "float"),
    "module_length": ("module_length", "float"),
    "module_diameter": ("module_diameter", "float"),
    "link_length": ("link_length", "float"),
    "pipe_diameter": ("pipe_diameter", "float"),
    "drive_torque_max": ("drive_torque_max", "float"),
    "drives_per_module": ("drives_per_module", "int"),
    "drive_radius": ("drive_radius", "float"),
    "hinge_limit_deg": ("hinge_limit", "deg"),
    "submodules": ("submodules", "int"),
    "gravity": ("gravity", "float"),
}
DESIGN_KEYS = {
    "mu": "float", "mu_cap": "float", "contacts": "int", "inclination_deg": "deg",
    "bend_radius": "float", "steps": "int", "select_phi_deg": "deg2",
    "preload_deg": "deg4",
}


@dataclass(frozen=True)
class Settings:
    """Everything a design command needs (SI units, radians)."""

    robot: RobotParams = field(default_factory=RobotParams)
    mu: float = DEFAULT_MU
    mu_cap: float = DEFAULT_MU_CAP
    contacts: int = 1
    inclination: float = math.pi / 2
    bend_radius: float = DEFAULT_BEND_RADIUS
    steps: int = DEFAULT_STEPS
    select_phi: tuple[float, float] = DEFAULT_SELECT_PHI
    preload: tuple[float, ...] = PAPER_PRELOAD


def _convert(label: str, kind: str, value: object) -> object:
    """TOML value -> SI value of the given kind; ConfigError naming `label` (file: key)."""
    def bad(expected: str) -> ConfigError:
        return ConfigError(f"{label} must be {expected}, got {value!r}")

    def number(v: object) -> float:
        if not is_number(v):
            raise bad("a number")
        return float(v)

    if kind == "float":
        return number(value)
    if kind == "deg":
        return math.radians(number(value))
    if kind == "int":
        if not (is_whole(value) or (isinstance(value, float) and value.is_integer())):
            raise bad("an integer")
        return int(value)
    if kind in ("deg2", "deg4"):
        size = int(kind[-1])
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise bad(f"a list of {size} angles in degrees")
        return tuple(math.radians(number(v)) for v in value)
    raise AssertionError(kind)


def _unknown(where: str, key: str, known: Collection[str]) -> ConfigError:
    hint = did_you_mean(key, list(known), n=1, list_when_none=False)
    return ConfigError(f"{where}: unknown key {key!r}{hint}; known keys: "
                       + ", ".join(sorted(known)))


def read_toml(path: str | Path) -> dict[str, dict[str, object]]:
    """Parse a settings file into {"robot": {...}, "design": {...}} of SI values."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: malformed TOML: {exc}") from None
    out: dict[str, dict[str, object]] = {"robot": {}, "design": {}}
    for section, table in data.items():
        if section not in out:
            raise _unknown(str(path), section, ("robot", "design"))
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: [{section}] must be a table of keys")
        known = ROBOT_KEYS if section == "robot" else DESIGN_KEYS
        for key, value in table.items():
            if key not in known:
                raise _unknown(f"{path}: [{section}]", key, known)
            kind = ROBOT_KEYS[key][1] if section == "robot" else DESIGN_KEYS[key]
            out[section][key] = _convert(f"{path}: {section}.{key}", kind, value)
    return out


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
    kwargs: dict[str, Any] = {ROBOT_KEYS[k][0]: v for k, v in robot.items()}
    try:
        params = RobotParams(**kwargs)
    except DesignError as exc:
        raise type(exc)(f"{source}: {exc}") from None
    rename = {"inclination_deg": "inclination", "select_phi_deg": "select_phi",
              "preload_deg": "preload"}
    values: dict[str, Any] = {rename.get(k, k): v for k, v in design.items()}
    return Settings(robot=params, **values)
