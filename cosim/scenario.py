"""Scenario files (cosim/scenarios/*.toml): loading and validation.

A scenario names the pipe, the robot build, the springs (from the quasi-static design or
given), the gait, actuator parameter overrides and the check limits. Every key is
validated against SCHEMA; an error names the file, the key, what was wrong and the allowed
range, with a did-you-mean for misspelt keys. The [pipe] table is validated by cosim.pipe.
docs/scenarios.md is generated from SCHEMA and those tables (cosim.scenario_docs).
"""
from __future__ import annotations

import dataclasses
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.design.params import DEFAULT_CRAWL_SPEED, DEFAULT_DESIGN_MU, DEFAULT_SHARING, SHARINGS, RobotParams
from cosim.numbers import is_number
from cosim.schema import REQUIRED, Spec, as_dict, choice, flag, names, number, numbers, specs, text, whole
from cosim.schema import parse as parse_table
from cosim.suggest import did_you_mean

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message says where and how to fix it."""


@dataclass(frozen=True, kw_only=True)
class ScenarioTable:
    """The run: its name, length and communication step."""

    name: str | None = text(None, help="scenario name (defaults to the file stem)")
    description: str = text("", help="one line for the summary table")
    duration_s: float = number(REQUIRED, 1e-3, 600.0, unit="s", help="simulated time")
    step_ms: float = number(1.0, 0.01, 20.0, unit="ms", help="communication step")
    order: str = choice("gauss-seidel", ("gauss-seidel", "jacobi"),
                        help="components in a step: each sees the outputs of those stepped before it "
                             "(gauss-seidel), or all see the previous step's (jacobi)")


@dataclass(frozen=True, kw_only=True)
class RobotTable:
    """The robot's build and where it starts."""

    definition: str | None = text(None, help="the robot's masses and lengths: a TOML file whose [robot] table has "
                                             "the design tool's keys (its --config), relative to this file; "
                                             "default paper Table I")
    modules: str = choice("foldable", ("rigid", "foldable"), help="module build")
    start_s: float = number(0.3, 0.0, 1e3, unit="m", help="arc length of M1's leading end along the pipe")
    joint_damping: float | None = number(None, 0.0, 10.0, unit="N.m.s/rad", help="passive joint damping")
    contact_stiffness: float | None = number(None, 1e3, 1e7, unit="N/m",
                                             help="stiffness of the wall contacts, in the robot model and its "
                                                  "quasi-static models (default 5e4: 5 N sinks a contact 0.1 mm)")
    zigzag_side: str = choice("upper", ("upper", "lower", "left", "right", "inner"),
                              help="wall of M1 and M3 (M2 on the other): 'upper' or 'lower' where the pipe starts "
                                   "(as the design tool's --zigzag-side; in a vertical start, left and right), "
                                   "'left' or 'right' seen in the travel direction, 'inner': the inner wall of "
                                   "the first elbow (the paper's minimum-energy posture, reached by rolling the "
                                   "robot about the pipe axis)")
    rigid_contacts: int = whole(1, 1, 5, help="wall contacts along a rigid module (1: the paper's omniball at its "
                                              "middle)")
    submodule_contacts: int = whole(1, 1, 3, help="wall contacts along each submodule of a foldable module "
                                                  "(1: one omniball at its middle; 2-3: a contact line)")
    roll_start_deg: float = number(0.0, -180.0, 180.0, unit="deg",
                                   help="initial roll of every module (0: hinges fold in the bend plane)")


@dataclass(frozen=True, kw_only=True)
class SpringsTable:
    """The fold-hinge springs: from the quasi-static design (paper Section IV) unless given."""

    design_mu: float = number(DEFAULT_DESIGN_MU, 0.05, 2.0,
                              help="mu the springs are designed for (the design tool's default too)")
    design_diameter: float | None = number(None, 0.05, 0.2, unit="m",
                                           help="pipe diameter the springs are designed for")
    sharing: str = choice(DEFAULT_SHARING, SHARINGS,
                          help="traction split the design assumes: 'equal' (what identical velocity-controlled "
                               "drives make) or 'optimal' (the paper's LP)")
    stiffness_Nm_per_deg: list[float] | None = numbers(None, 0.0, size=4, items="J1..J4", unit="N.m/deg",
                                                       help="explicit k1..k4 instead of the design (a torsion "
                                                            "spring has k >= 0)")
    preload_deg: list[float] | None = numbers(None, -180.0, 180.0, size=4, items="J1..J4", unit="deg",
                                              help="relaxed angles q0 of J1..J4")
    moment_ratio: float = number(1.0, 0.01, 100.0,
                                 help="J2 and J3 stiffness times this, J1 and J4 as they are: the spring moment "
                                      "ratio (J2,3 : J1,4) of the springs, scaled")


@dataclass(frozen=True, kw_only=True)
class GaitTable:
    """What the host commands: crawl speed, ramps, the roll."""

    speed_m_s: float = number(DEFAULT_CRAWL_SPEED, -1.0, 1.0, unit="m/s",
                              help="crawl speed command along the pipe (negative: towards its start, needs "
                                   "descend = true)")
    descend: bool = flag(False, help="the robot travels towards the pipe's start (speed_m_s < 0)")
    ramp_s: float = number(0.2, 0.0, 10.0, unit="s", help="speed ramp time")
    start_s: float = number(0.1, 0.0, 60.0, unit="s", help="time at which crawling starts")
    stop_after_m: float | None = number(None, 0.0, 100.0, unit="m", help="stop once this distance is covered")
    roll_align_deg: float = number(0.0, -180.0, 180.0, unit="deg", help="roll target (0: hinge plane = bend plane)")
    roll_at_s: float | None = number(None, 0.0, 600.0, unit="s", help="time of the roll command")


@dataclass(frozen=True, kw_only=True)
class ChecksTable:
    """The limits of the checks (docs/cosim.md says what each check measures)."""

    velocity_tolerance_m_s: float = number(0.05, 0.0, 1.0, unit="m/s", help="allowed steady crawl speed error")
    contact_force_tolerance: float = number(0.15, 0.0, 10.0, help="relative, module normal and traction forces "
                                                                  "vs the quasi-static model")
    slip_tolerance: float = number(0.005, 0.0, 1.0, unit="m/m",
                                   help="gross slip of a track allowed per metre travelled (0.005: 5 mm per "
                                        "metre; a run shorter than the robot counts as one robot length)")
    saturation_max_s: float = number(0.1, 0.0, 600.0, unit="s",
                                     help="longest time a crawler drive may hold its current limit at a stretch")
    hinge_limit_deg: float = number(35.0, 1.0, 90.0, unit="deg", help="SEA hinge angle limit")
    steady_after_s: float | None = number(None, 0.0, 600.0, unit="s", help="start of the steady window")
    hold_drift_m: float = number(0.005, 0.0, 1.0, unit="m",
                                 help="CAN faults: largest slide back along the pipe while the drives are stopped")


@dataclass(frozen=True, kw_only=True)
class CanTable:
    """The emulated CAN bus between the host and the drives."""

    enabled: bool = flag(True, help="carry every setpoint and feedback over the emulated CAN bus (false: the "
                                    "host writes the FMU inputs directly)")
    rate_hz: float = number(100.0, 1.0, 1000.0, unit="Hz", help="CiA 402 control cycle (SYNC rate)")
    buses: int = whole(1, 1, 2, help="number of 1 Mbit/s buses")
    bitrate: int = whole(1_000_000, 10_000, 1_000_000, unit="bit/s", help="bit/s")
    latency_us: float = number(0.0, 0.0, 10_000.0, unit="us", help="transport latency on top of the wire time")
    rpdo_timeout_ms: float | None = number(None, 0.0, 65_535.0, unit="ms",
                                           help="drives' setpoint watchdog, RPDO event timer 0x1400:5 (default: "
                                                "3 control periods; 0: off)")
    heartbeat_consumer_ms: float | None = number(None, 0.0, 65_535.0, unit="ms",
                                                 help="host's consumer heartbeat time 0x1016 (default: 1.5 "
                                                      "heartbeat periods)")
    seed: int = whole(0, 0, 2**31 - 1, help="seed of the random parts of fault injection")
    logs: list[str] | None = names(None, ("asc", "blf"), help="more traffic logs beside can.log (Vector ASC, BLF)")
    interpolate: bool = flag(False, help="drives ramp to each new setpoint over one control period (CiA 402 "
                                         "interpolation, 0x60C2) instead of stepping to it")
    transport: str = choice("direct", ("direct", "virtual"),
                            help="how a frame reaches its receivers: handed over directly, or through a python-can "
                                 "virtual bus (the same frames, slower)")
    engine: str = choice("compiled", ("compiled", "python"),
                         help="what steps the bus: its default path compiled in C (a run with faults, SDO writes or "
                              "the virtual transport steps in Python), or the Python reference nodes; the same "
                              "frames either way")
    # the [[can.fault]] and [[can.sdo]] tables, validated by can_bus.faults and can_bus.parameters
    fault: list[dict[str, Any]] = field(default_factory=list)
    sdo: list[dict[str, Any]] = field(default_factory=list)


@dataclass(frozen=True, kw_only=True)
class ExpectTable:
    """The verdict each check is expected to come out with; `make cosim` fails on any other."""

    no_slip: bool = flag(True)
    drive_torque_within_saturation: bool = flag(True)
    hinge_within_limits: bool = flag(True)
    contact_forces_match_design: bool = flag(True)
    velocity_tracking: bool = flag(True)
    climbs: bool = flag(True)
    can_bus_within_design: bool = flag(True)
    # CAN runs with [[can.fault]] tables (cosim.checks.fault_checks)
    watchdog_stopped_drives: bool = flag(True)
    robot_holds_on_springs: bool = flag(True)
    host_saw_missing_heartbeat: bool = flag(True)
    bad_frames_rejected: bool = flag(True)
    why: str = text("", help="why the checks set false are expected to fail (printed with them below the "
                             "table); required when one is")

    def checks(self) -> dict[str, bool]:
        """Each check's expected verdict (True: passes)."""
        return {k: v for k, v in as_dict(self).items() if k != "why"}


# TOML table -> its declaration, in the order of the docs.
TABLES: dict[str, type] = {"scenario": ScenarioTable, "robot": RobotTable, "springs": SpringsTable,
                           "gait": GaitTable, "checks": ChecksTable, "can": CanTable, "expect": ExpectTable}
SCHEMA: dict[str, dict[str, Spec]] = {name: specs(cls) for name, cls in TABLES.items()}
ACTUATOR_TYPES = ("DriveMotor", "HingeSEA", "RollMotor")
# Keys of earlier versions of the format, and what took their place.
RENAMED = {("checks", "spring_torque_tolerance"): "contact_force_tolerance",
           ("expect", "spring_torques_match_design"): "contact_forces_match_design"}
# Keys of earlier versions that no longer act, and why.
REMOVED = {("gait", "fold_torque_Nm"): "the SEAs fold the modules in position mode (the gait's hinge angles, "
                                       "HingeSEA K_p_pos); their gains are [actuators.HingeSEA] parameters"}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: one typed table per TOML table, the pipe (validated by
    cosim.pipe when the assembly builds it) and the actuator parameter overrides."""

    name: str
    path: Path | None
    scenario: ScenarioTable
    robot: RobotTable
    springs: SpringsTable
    gait: GaitTable
    checks: ChecksTable
    can: CanTable
    expect: ExpectTable
    pipe: dict[str, Any]
    actuators: dict[str, dict[str, float]] = field(default_factory=dict)
    connections: tuple[str, ...] = ()   # 'comp.output -> comp.input', on top of the assembly's
    robot_params: RobotParams = field(default_factory=RobotParams)   # [robot] definition, else Table I

    def tables(self) -> dict[str, dict[str, Any]]:
        """The typed tables as plain dicts (what config.json records)."""
        return {name: as_dict(getattr(self, name)) for name in TABLES}

    def where(self, section: str, key: str | None = None) -> str:
        """'file: [section] key', the place an error message names."""
        return _where(self.path, section, key)

    def replace(self, section: str, **values: Any) -> Scenario:
        """This scenario with keys of one table set (checked as in a file)."""
        checked = {k: SCHEMA[section][k].check(v, self.where(section, k), ScenarioError) for k, v in values.items()}
        return dataclasses.replace(self, **{section: dataclasses.replace(getattr(self, section), **checked)})

    @property
    def pipe_source(self) -> str:
        """How messages name the [pipe] table: 'file: pipe' (a segment: 'file: pipe.segment[i]')."""
        return f"{self.path}: pipe" if self.path else "pipe"

    @property
    def duration_s(self) -> float:
        return self.scenario.duration_s

    @property
    def step_ns(self) -> int:
        return int(round(self.scenario.step_ms * 1e6))


_PATH_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}")


def path_name(value: Any, where: str) -> str:
    """A name that becomes one component of a path (a run's or a study's directory):
    letters, digits, '.', '_' and '-', starting with a letter or digit, at most 128."""
    if not isinstance(value, str) or not _PATH_NAME.fullmatch(value):
        raise ScenarioError(f"{where} = {value!r}: a name used in a path must be one directory name: letters, "
                            "digits, '.', '_' or '-', starting with a letter or digit (no '/', no '..'), "
                            "at most 128 characters")
    return value


def _where(path: Path | None, section: str, key: str | None = None) -> str:
    loc = f"[{section}]" + (f" {key}" if key else "")
    return f"{path}: {loc}" if path else loc


def _suggest(word: str, options) -> str:
    return did_you_mean(word, options, "key", n=1)


def parse(data: dict[str, Any], path: Path | None = None, name: str | None = None) -> Scenario:
    """Validate a parsed TOML document; fill defaults."""
    allowed = set(SCHEMA) | {"pipe", "actuators", "connections"}
    for section in data:
        if section not in allowed:
            raise ScenarioError(f"{path or 'scenario'}: unknown section [{section}]{_suggest(section, allowed)}")
    connections = _connections(path, data.get("connections", []))
    tables: dict[str, Any] = {}
    for section, cls in TABLES.items():
        given = data.get(section, {})
        where = lambda key, s=section: _where(path, s, key)  # noqa: E731
        for key in given if isinstance(given, dict) else ():
            if (section, key) in RENAMED:
                raise ScenarioError(f"{where(key)}: this key is now '{RENAMED[section, key]}' (see docs/cosim.md, "
                                    "the checks)")
            if (section, key) in REMOVED:
                raise ScenarioError(f"{where(key)}: this key no longer exists: {REMOVED[section, key]}")
        if section == "can" and isinstance(given, dict):
            given = {k: v for k, v in given.items() if k not in ("fault", "sdo")}
        tables[section] = parse_table(cls, given, where, ScenarioError)
    can = data.get("can", {})
    tables["can"] = dataclasses.replace(tables["can"], fault=_faults(path, can, tables["can"].enabled),
                                        sdo=_sdo_writes(path, can, tables["can"].enabled))
    if "pipe" not in data:
        raise ScenarioError(f"{path or 'scenario'}: the [pipe] table is required")
    _check_consistency(path, tables)
    _check_expect(path, tables["expect"])
    actuators: dict[str, dict[str, float]] = {}
    for typ, params in data.get("actuators", {}).items():
        if typ not in ACTUATOR_TYPES:
            raise ScenarioError(f"{_where(path, 'actuators.' + typ)}: unknown actuator{_suggest(typ, ACTUATOR_TYPES)}")
        for k, v in params.items():
            if not is_number(v):
                raise ScenarioError(f"{_where(path, 'actuators.' + typ, k)} must be a number, got {v!r}")
        actuators[typ] = {k: float(v) for k, v in params.items()}
    given_name = tables["scenario"].name
    nm = given_name or name or (path.stem if path else "scenario")
    if given_name is not None:
        path_name(nm, _where(path, "scenario", "name"))
    return Scenario(name=nm, path=path, **tables, pipe=data["pipe"], actuators=actuators, connections=connections,
                    robot_params=robot_definition(path, tables["robot"].definition))


def robot_definition(path: Path | None, definition: str | None) -> RobotParams:
    """The robot a scenario names ([robot] definition, relative to its file), else paper
    Table I. The file holds a [robot] table of the design tool's keys and nothing else."""
    if definition is None:
        return RobotParams()
    from cosim.design.config import ROBOT_KEYS, build_settings, read_toml
    from cosim.design.errors import DesignError

    where = _where(path, "robot", "definition")
    file = (path.parent if path is not None else Path.cwd()) / definition
    try:
        values = read_toml(file)
        if values["design"]:
            raise ScenarioError(f"{where} = {definition!r}: {file} has a [design] table; a robot definition holds "
                                f"[robot] only (keys: {', '.join(ROBOT_KEYS)}); a scenario's design settings are "
                                "its [springs]")
        return build_settings({"robot": values["robot"]}, source=str(file)).robot
    except DesignError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _check_expect(path: Path | None, e: ExpectTable) -> None:
    """An expected failure is explained where it is declared."""
    failing = [k for k, v in e.checks().items() if not v]
    if failing and not e.why.strip():
        raise ScenarioError(f"{_where(path, 'expect', 'why')} is required when a check is expected to fail "
                            f"({', '.join(failing)} = false): say why, in a sentence the table prints")


def _check_consistency(path: Path | None, t: dict[str, Any]) -> None:
    """Rules across keys: the direction of travel; faults and parameter writes that start
    inside the run (a fault may last beyond its end)."""
    g: GaitTable = t["gait"]
    if g.speed_m_s < 0 and not g.descend:
        raise ScenarioError(f"{_where(path, 'gait', 'speed_m_s')} = {g.speed_m_s:g} runs the robot towards the "
                            "pipe's start: allowed are speeds >= 0, or < 0 with [gait] descend = true")
    if g.descend and g.speed_m_s > 0:
        raise ScenarioError(f"{_where(path, 'gait', 'speed_m_s')} = {g.speed_m_s:g} with [gait] descend = true: "
                            "a descent needs a speed < 0 (towards the pipe's start)")
    end = t["scenario"].duration_s
    times = [("can", f"fault #{k} start_s", f["start_s"]) for k, f in enumerate(t["can"].fault, 1)]
    times += [("can", f"sdo #{k} at_s", float(w["at_s"])) for k, w in enumerate(t["can"].sdo, 1)]
    for section, key, value in times:
        if value >= end:
            raise ScenarioError(f"{_where(path, section, key)} = {value:g} s is not inside the run: it would never "
                                f"act; allowed [0, {end:g}) s ([scenario] duration_s = {end:g})")


def _connections(path: Path | None, value: Any) -> tuple[str, ...]:
    """`connections = ["a.y -> b.u", ...]` (before any table in the file): connections
    added to the assembly's, each replacing the one that fed the same input. Names and
    units are checked against the built components (cosim.assembly.build)."""
    from cosim.master import parse_connection

    where = f"{path or 'scenario'}: connections"
    if not isinstance(value, list) or not all(isinstance(c, str) for c in value):
        raise ScenarioError(f"{where} must be a list of strings such as \"drive_M1L.w_out -> robot.M1.left.w\" "
                            f"(at the top of the file, before any [table]), got {value!r}")
    for c in value:
        try:
            parse_connection(c)
        except ValueError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
    return tuple(value)


def _can_tables(path: Path | None, can: Any, key: str, enabled: bool, what: str) -> tuple[list, str]:
    """The [[can.<key>]] tables of a scenario (a single table counts as a list of one) and
    where they are; they need the bus."""
    tables = can.get(key, []) if isinstance(can, dict) else []
    if isinstance(tables, dict):
        tables = [tables]
    where = _where(path, "can", key)
    if tables and not enabled:
        raise ScenarioError(f"{where}: {what}: set [can] enabled = true")
    return tables, where


def _faults(path: Path | None, can: Any, enabled: bool) -> list[dict[str, Any]]:
    """The [[can.fault]] tables, validated (kinds, fields, windows, frame names against the
    default node layout; the assembly resolves them against the drives it builds)."""
    tables, where = _can_tables(path, can, "fault", enabled, "fault injection needs the bus")
    if not tables:
        return []
    from can_bus import dbc
    from can_bus.drives import DEFAULT_NODES
    from can_bus.faults import FaultSpecError, parse_faults, resolve_ids

    try:
        faults = parse_faults(tables)
        db = dbc.build_database(DEFAULT_NODES)
        for k, f in enumerate(faults, 1):
            try:
                resolve_ids(f.ids, db)
                if f.kind == "silent" and f.node not in DEFAULT_NODES:
                    hint = did_you_mean(str(f.node), DEFAULT_NODES, "drive", n=2)
                    raise FaultSpecError(f"node: no drive {f.node!r}{hint}")
            except FaultSpecError as exc:
                raise FaultSpecError(f"fault #{k}: {exc}") from None
    except FaultSpecError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return [f.as_dict() for f in faults]


def _sdo_writes(path: Path | None, can: Any, enabled: bool) -> list[dict[str, Any]]:
    """The [[can.sdo]] tables: parameter writes the host sends during the run (fields
    checked here; drives and objects against the built network in the assembly)."""
    tables, where = _can_tables(path, can, "sdo", enabled, "parameter writes go over the bus")
    if not tables:
        return []
    from can_bus.parameters import SdoSpecError, parse_sdo_writes

    try:
        parse_sdo_writes(tables)
    except SdoSpecError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return [dict(t) for t in tables]


def load(name_or_path: str | Path) -> Scenario:
    """A scenario by name (cosim/scenarios/NAME.toml) or by path."""
    p = Path(name_or_path)
    if not p.suffix and "/" not in str(name_or_path):   # a name, not a path
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if not p.exists():
        known = sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
        raise ScenarioError(f"scenario '{name_or_path}' not found"
                            + (did_you_mean(str(name_or_path), known, "scenario", n=1) if known else ""))
    if p.is_dir():
        raise ScenarioError(f"{p}: a directory, not a scenario file (a scenario is a .toml file or a shipped name)")
    if p.suffix != ".toml":
        raise ScenarioError(f"{p}: not a scenario file: a scenario file's name ends in .toml")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not a text file (byte {exc.start} is not UTF-8): a scenario is a TOML "
                            "file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{p}: not valid TOML here: its arrays or tables are nested too deeply") from None
    return parse(data, p)


def all_scenarios() -> list[str]:
    return sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
