"""Scenario files (cosim/scenarios/*.toml): loading and validation.

A scenario names the pipe, the robot build, the springs (from the quasi-static design or
given), the gait, actuator parameter overrides and the check limits. Every key is
validated against SCHEMA; an error names the file, the key, what was wrong and the allowed
range, with a did-you-mean for misspelt keys. The [pipe] table is validated by cosim.pipe.
docs/scenarios.md is generated from SCHEMA and those tables (cosim.scenario_docs).
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.numbers import is_finite, is_number, whole_in
from cosim.suggest import did_you_mean

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


class ScenarioError(ValueError):
    """A scenario file that cannot be run; the message says where and how to fix it."""


@dataclass(frozen=True)
class Key:
    kind: type | tuple[type, ...]
    default: Any
    lo: float | None = None
    hi: float | None = None
    choices: tuple[str, ...] | None = None
    help: str = ""
    unit: str = ""       # SI unless the key's name says otherwise (_deg, _ms, _us); "" for a pure number


NUM = (int, float)
SCHEMA: dict[str, dict[str, Key]] = {
    "scenario": {
        "name": Key(str, None, help="scenario name (defaults to the file stem)"),
        "description": Key(str, "", help="one line for the summary table"),
        "duration_s": Key(NUM, None, 1e-3, 600.0, help="simulated time", unit="s"),
        "step_ms": Key(NUM, 1.0, 0.01, 20.0, help="communication step", unit="ms"),
        "order": Key(str, "gauss-seidel", choices=("gauss-seidel", "jacobi"),
                     help="components in a step: each sees the outputs of those stepped before it "
                          "(gauss-seidel), or all see the previous step's (jacobi)"),
    },
    "robot": {
        "modules": Key(str, "foldable", choices=("rigid", "foldable"), help="module build"),
        "start_s": Key(NUM, 0.3, 0.0, 1e3, help="arc length of M1's leading end along the pipe", unit="m"),
        "joint_damping": Key(NUM, None, 0.0, 10.0, help="passive joint damping", unit="N.m.s/rad"),
        "zigzag_side": Key(str, "left", choices=("left", "right", "inner"),
                           help="wall of M1 and M3 seen in the travel direction; 'inner': the inner wall of the "
                                "first elbow (the paper's minimum-energy posture, reached by rolling the robot "
                                "about the pipe axis)"),
        "rigid_contacts": Key(int, 1, 1, 5,
                              help="wall contacts along a rigid module (1: the paper's omniball at its middle)"),
        "submodule_contacts": Key(int, 1, 1, 3, help="wall contacts along each submodule of a foldable module "
                                                     "(1: one omniball at its middle; 2-3: a contact line)"),
        "roll_start_deg": Key(NUM, 0.0, -180.0, 180.0,
                              help="initial roll of every module (0: hinges fold in the bend plane)", unit="deg"),
    },
    "springs": {
        "design_mu": Key(NUM, None, 0.05, 2.0,
                         help="mu the springs are designed for (default: the pipe's at the start)"),
        "design_diameter": Key(NUM, None, 0.05, 0.2, help="pipe diameter the springs are designed for", unit="m"),
        "sharing": Key(str, "equal", choices=("equal", "optimal"),
                       help="traction split the design assumes: 'equal' (what identical velocity-controlled "
                            "drives make) or 'optimal' (the paper's LP)"),
        "stiffness_Nm_per_deg": Key(list, None, 0.0, help="explicit k1..k4 instead of the design (a torsion spring "
                                                          "has k >= 0)", unit="N.m/deg"),
        "preload_deg": Key(list, None, -180.0, 180.0, help="relaxed angles q0 of J1..J4", unit="deg"),
        "moment_ratio": Key(NUM, 1.0, 0.01, 100.0,
                            help="J2 and J3 stiffness times this, J1 and J4 as they are: the spring moment "
                                 "ratio (J2,3 : J1,4) of the springs, scaled"),
    },
    "gait": {
        "speed_m_s": Key(NUM, 0.5, -1.0, 1.0,
                         help="crawl speed command along the pipe (negative: towards its start, needs "
                              "descend = true)", unit="m/s"),
        "descend": Key(bool, False, help="the robot travels towards the pipe's start (speed_m_s < 0)"),
        "ramp_s": Key(NUM, 0.2, 0.0, 10.0, help="speed ramp time", unit="s"),
        "start_s": Key(NUM, 0.1, 0.0, 60.0, help="time at which crawling starts", unit="s"),
        "stop_after_m": Key(NUM, None, 0.0, 100.0, help="stop once this distance is covered", unit="m"),
        "roll_align_deg": Key(NUM, 0.0, -180.0, 180.0, help="roll target (0: hinge plane = bend plane)", unit="deg"),
        "roll_at_s": Key(NUM, None, 0.0, 600.0, help="time of the roll command", unit="s"),
        "fold_torque_Nm": Key(NUM, 0.3, 0.0, 1.0, help="SEA torque that folds a module into a bend", unit="N.m"),
    },
    "checks": {
        "velocity_tolerance_m_s": Key(NUM, 0.05, 0.0, 1.0, help="allowed steady crawl speed error", unit="m/s"),
        "contact_force_tolerance": Key(NUM, 0.15, 0.0, 10.0,
                                       help="relative, module normal and traction forces vs the quasi-static model"),
        "slip_tolerance": Key(NUM, 0.005, 0.0, 1.0,
                              help="gross slip of a track allowed per metre travelled (0.005: 5 mm per metre; "
                                   "a run shorter than the robot counts as one robot length)", unit="m/m"),
        "saturation_max_s": Key(NUM, 0.1, 0.0, 600.0,
                                help="longest time a crawler drive may hold its current limit at a stretch", unit="s"),
        "hinge_limit_deg": Key(NUM, 35.0, 1.0, 90.0, help="SEA hinge angle limit", unit="deg"),
        "steady_after_s": Key(NUM, None, 0.0, 600.0, help="start of the steady window", unit="s"),
        "hold_drift_m": Key(NUM, 0.005, 0.0, 1.0,
                            help="CAN faults: largest slide back along the pipe while the drives are stopped",
                            unit="m"),
    },
    "can": {
        "enabled": Key(bool, True, help="carry every setpoint and feedback over the emulated CAN bus (false: the "
                                        "host writes the FMU inputs directly)"),
        "rate_hz": Key(NUM, 100.0, 1.0, 1000.0, help="CiA 402 control cycle (SYNC rate)", unit="Hz"),
        "buses": Key(int, 1, 1, 2, help="number of 1 Mbit/s buses"),
        "bitrate": Key(int, 1_000_000, 10_000, 1_000_000, help="bit/s", unit="bit/s"),
        "latency_us": Key(NUM, 0.0, 0.0, 10_000.0, help="transport latency on top of the wire time", unit="us"),
        "rpdo_timeout_ms": Key(NUM, None, 0.0, 65_535.0,
                               help="drives' setpoint watchdog, RPDO event timer 0x1400:5 (default: 3 control "
                                    "periods; 0: off)", unit="ms"),
        "heartbeat_consumer_ms": Key(NUM, None, 0.0, 65_535.0,
                                     help="host's consumer heartbeat time 0x1016 (default: 1.5 heartbeat periods)",
                                     unit="ms"),
        "seed": Key(int, 0, 0, 2**31 - 1, help="seed of the random parts of fault injection"),
        "logs": Key(list, None, choices=("asc", "blf"), help="more traffic logs beside can.log (Vector ASC, BLF)"),
        "interpolate": Key(bool, False, help="drives ramp to each new setpoint over one control period (CiA 402 "
                                             "interpolation, 0x60C2) instead of stepping to it"),
        "transport": Key(str, "direct", choices=("direct", "virtual"),
                         help="how a frame reaches its receivers: handed over directly, or through a python-can "
                              "virtual bus (the same frames, slower)"),
        # [[can.fault]] tables are validated by _faults (can_bus.faults)
    },
    "expect": {
        "no_slip": Key(bool, True), "drive_torque_within_saturation": Key(bool, True),
        "hinge_within_limits": Key(bool, True), "contact_forces_match_design": Key(bool, True),
        "velocity_tracking": Key(bool, True), "climbs": Key(bool, True), "can_bus_within_design": Key(bool, True),
        # CAN runs with [[can.fault]] tables (cosim.checks.fault_checks)
        "watchdog_stopped_drives": Key(bool, True), "robot_holds_on_springs": Key(bool, True),
        "host_saw_missing_heartbeat": Key(bool, True), "bad_frames_rejected": Key(bool, True),
    },
}
ACTUATOR_TYPES = ("DriveMotor", "HingeSEA", "RollMotor")
# Keys of earlier versions of the format, and what took their place.
RENAMED = {("checks", "spring_torque_tolerance"): "contact_force_tolerance",
           ("expect", "spring_torques_match_design"): "contact_forces_match_design"}


@dataclass
class Scenario:
    name: str
    path: Path | None
    sections: dict[str, dict[str, Any]]
    pipe: dict[str, Any]
    actuators: dict[str, dict[str, float]] = field(default_factory=dict)
    connections: tuple[str, ...] = ()   # 'comp.output -> comp.input', on top of the assembly's

    def __getitem__(self, section: str) -> dict[str, Any]:
        return self.sections[section]

    def where(self, section: str, key: str | None = None) -> str:
        """'file: [section] key', the place an error message names."""
        return _where(self.path, section, key)

    @property
    def duration_s(self) -> float:
        return float(self.sections["scenario"]["duration_s"])

    @property
    def step_ns(self) -> int:
        return int(round(self.sections["scenario"]["step_ms"] * 1e6))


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


def _check(path: Path | None, section: str, key: str, value: Any, spec: Key) -> Any:
    where = _where(path, section, key)
    if spec.kind is bool and not isinstance(value, bool):
        raise ScenarioError(f"{where} must be true or false, got {value!r}")
    if spec.kind is NUM:
        if not is_finite(value):
            raise ScenarioError(f"{where} must be a number, got {value!r}" + (f" ({spec.help})" if spec.help else ""))
        if (spec.lo is not None and value < spec.lo) or (spec.hi is not None and value > spec.hi):
            raise ScenarioError(f"{where} = {value!r} is outside the allowed range [{spec.lo:g}, {spec.hi:g}]"
                                + (f" {spec.unit}" if spec.unit else "") + (f" ({spec.help})" if spec.help else ""))
        return float(value)
    if spec.kind is int:
        assert spec.lo is not None and spec.hi is not None   # every whole-number key has its range
        if not whole_in(value, spec.lo, spec.hi):
            raise ScenarioError(f"{where} must be a whole number in [{spec.lo:g}, {spec.hi:g}], got {value!r}"
                                + (f" ({spec.help})" if spec.help else ""))
        return value
    if spec.kind is str and not isinstance(value, str):
        raise ScenarioError(f"{where} must be a string, got {value!r}")
    if spec.kind is list and spec.choices:  # a list of names
        bad = [v for v in value if v not in spec.choices] if isinstance(value, list) else [value]
        if bad:
            raise ScenarioError(f"{where}: {bad[0]!r} is not one of {', '.join(spec.choices)} (a list, e.g. "
                                f"[\"{spec.choices[0]}\"])")
        return value
    if spec.choices and value not in spec.choices:
        raise ScenarioError(f"{where} = {value!r} is not one of {', '.join(spec.choices)}")
    if spec.kind is list:
        if not (isinstance(value, list) and len(value) == 4
                and all(is_finite(v) for v in value)):
            raise ScenarioError(f"{where} must be a list of 4 numbers (J1..J4), got {value!r}")
        bad = [v for v in value if (spec.lo is not None and v < spec.lo) or (spec.hi is not None and v > spec.hi)]
        if bad:
            raise ScenarioError(f"{where}: {bad[0]!r} is outside the allowed range {_range(spec)}"
                                + (f" ({spec.help})" if spec.help else ""))
    return value


def _range(spec: Key) -> str:
    lo = "(-inf" if spec.lo is None else f"[{spec.lo:g}"
    hi = "inf)" if spec.hi is None else f"{spec.hi:g}]"
    return f"{lo}, {hi}"


def parse(data: dict[str, Any], path: Path | None = None, name: str | None = None) -> Scenario:
    """Validate a parsed TOML document; fill defaults."""
    allowed = set(SCHEMA) | {"pipe", "actuators", "connections"}
    for section in data:
        if section not in allowed:
            raise ScenarioError(f"{path or 'scenario'}: unknown section [{section}]{_suggest(section, allowed)}")
    sections: dict[str, dict[str, Any]] = {}
    connections = _connections(path, data.get("connections", []))
    for section, keys in SCHEMA.items():
        given = data.get(section, {})
        if not isinstance(given, dict):
            raise ScenarioError(f"{_where(path, section)} must be a table")
        if section == "can":
            given = {k: v for k, v in given.items() if k not in ("fault", "sdo")}
        for key in given:
            if (section, key) in RENAMED:
                raise ScenarioError(f"{_where(path, section, key)}: this key is now "
                                    f"'{RENAMED[section, key]}' (see docs/cosim.md, the checks)")
            if key not in keys:
                raise ScenarioError(f"{_where(path, section, key)}: unknown key{_suggest(key, keys)}")
        out = {}
        for key, spec in keys.items():
            if key in given:
                out[key] = _check(path, section, key, given[key], spec)
            else:
                out[key] = spec.default
        sections[section] = out
    sections["can"]["fault"] = _faults(path, data.get("can", {}), sections["can"]["enabled"])
    sections["can"]["sdo"] = _sdo_writes(path, data.get("can", {}), sections["can"]["enabled"])
    if sections["scenario"]["duration_s"] is None:
        raise ScenarioError(f"{_where(path, 'scenario', 'duration_s')} is required (simulated time in s)")
    if "pipe" not in data:
        raise ScenarioError(f"{path or 'scenario'}: the [pipe] table is required")
    _check_consistency(path, sections)
    actuators: dict[str, dict[str, float]] = {}
    for typ, params in data.get("actuators", {}).items():
        if typ not in ACTUATOR_TYPES:
            raise ScenarioError(f"{_where(path, 'actuators.' + typ)}: unknown actuator{_suggest(typ, ACTUATOR_TYPES)}")
        for k, v in params.items():
            if not is_number(v):
                raise ScenarioError(f"{_where(path, 'actuators.' + typ, k)} must be a number, got {v!r}")
        actuators[typ] = {k: float(v) for k, v in params.items()}
    nm = sections["scenario"]["name"] or name or (path.stem if path else "scenario")
    if sections["scenario"]["name"] is not None:
        path_name(nm, _where(path, "scenario", "name"))
    return Scenario(name=nm, path=path, sections=sections, pipe=data["pipe"], actuators=actuators,
                    connections=connections)


def _check_consistency(path: Path | None, sections: dict[str, dict[str, Any]]) -> None:
    """Rules across keys: the direction of travel; faults and parameter writes that start
    inside the run (a fault may last beyond its end)."""
    g = sections["gait"]
    if g["speed_m_s"] < 0 and not g["descend"]:
        raise ScenarioError(f"{_where(path, 'gait', 'speed_m_s')} = {g['speed_m_s']:g} runs the robot towards the "
                            "pipe's start: allowed are speeds >= 0, or < 0 with [gait] descend = true")
    if g["descend"] and g["speed_m_s"] > 0:
        raise ScenarioError(f"{_where(path, 'gait', 'speed_m_s')} = {g['speed_m_s']:g} with [gait] descend = true: "
                            "a descent needs a speed < 0 (towards the pipe's start)")
    end = sections["scenario"]["duration_s"]
    times = [("can", f"fault #{k} start_s", f["start_s"]) for k, f in enumerate(sections["can"]["fault"], 1)]
    times += [("can", f"sdo #{k} at_s", float(w["at_s"])) for k, w in enumerate(sections["can"]["sdo"], 1)]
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
    if not p.suffix:
        p = SCENARIO_DIR / f"{name_or_path}.toml"
    if not p.exists():
        known = sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
        raise ScenarioError(f"scenario '{name_or_path}' not found"
                            + (did_you_mean(str(name_or_path), known, "scenario", n=1) if known else ""))
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{p}: not a text file (byte {exc.start} is not UTF-8): a scenario is a TOML "
                            "file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: not valid TOML: {exc}") from None
    return parse(data, p)


def all_scenarios() -> list[str]:
    return sorted(f.stem for f in SCENARIO_DIR.glob("*.toml"))
