"""How each drive's PDO signals map to the co-simulation's FMU ports.

A drive named M1L is the FMU drive_M1L, M1H1 is sea_M1H1, M1 is roll_M1. The network's
outputs are the setpoint inputs of those FMUs ('<fmu>.<input>'), its inputs the actual
values the drive reports in its TPDO ('<fmu>.<output>'; for the SEA the hinge angle
'<fmu>.q', which the robot model gives the FMU too) and, not sent on the bus, the
velocity a drive needs for its own standstill detection.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

from cantools.database import can

from can_bus import dbc
from can_bus.cia402 import SUPPORTED_MODES, DriveNode, Mode
from can_bus.drives import Drive, DriveKind
from can_bus.pdo_codec import Codec, codec

FMU_PREFIX = {DriveKind.CRAWLER: "drive_", DriveKind.SEA: "sea_", DriveKind.ROLL: "roll_"}

# What the assembly runs: the crawler drives in velocity mode, the hinges and roll motors
# in position mode (the SEA FMU's position control, the roll's angle target).
DEFAULT_MODES: dict[DriveKind, Mode] = {DriveKind.CRAWLER: Mode.CSV, DriveKind.SEA: Mode.CSP,
                                        DriveKind.ROLL: Mode.CSP}

# (kind, mode) -> FMU setpoint input and its unit.
SETPOINT_PORT: dict[tuple[DriveKind, Mode], tuple[str, str]] = {
    (DriveKind.CRAWLER, Mode.CSV): ("w_ref", "rad/s"),
    (DriveKind.SEA, Mode.CST): ("tau_ref", "N.m"),
    (DriveKind.SEA, Mode.CSP): ("q_ref", "rad"),
    (DriveKind.ROLL, Mode.CSV): ("w_ref", "rad/s"),
    (DriveKind.ROLL, Mode.CSP): ("phi_ref", "rad"),
}

# kind -> (TPDO signal, FMU port, unit, OD actual-value keyword of DriveNode.set_actuals).
FEEDBACK: dict[DriveKind, tuple[tuple[str, str, str, str], ...]] = {
    DriveKind.CRAWLER: (("VelocityActual", "w_out", "rad/s", "velocity"), ("TorqueActual", "tau_out", "N.m", "torque"),
                        ("CurrentActual", "i", "A", "current")),
    DriveKind.SEA: (("PositionActual", "q", "rad", "position"), ("TorqueActual", "tau_spring", "N.m", "torque"),
                    ("CurrentActual", "i", "A", "current")),
    DriveKind.ROLL: (("PositionActual", "phi", "rad", "position"), ("TorqueActual", "tau_out", "N.m", "torque"),
                     ("CurrentActual", "i", "A", "current")),
}
# kind -> (FMU port, unit, keyword): read by the drive, not carried by its TPDO.
INTERNAL: dict[DriveKind, tuple[tuple[str, str, str], ...]] = {
    DriveKind.CRAWLER: (),
    DriveKind.SEA: (("dq", "rad/s", "velocity"),),
    DriveKind.ROLL: (("w", "rad/s", "velocity"),),
}


def fmu_name(drive: Drive) -> str:
    return FMU_PREFIX[drive.kind] + drive.name


@dataclass
class DriveLink:
    """One drive as the network wires it: node, bus, mode, PDOs, port names."""

    drive: Drive
    bus: int                  # 0-based
    mode: Mode
    node: DriveNode
    fmu: str = ""
    setpoint_port: str = ""   # '<fmu>.<input>'
    setpoint_unit: str = ""
    # RPDO1 (CSV/CST) or RPDO2 (CSP), and its codec: set by __post_init__
    rpdo: can.Message = field(default=cast(can.Message, None), repr=False)
    rpdo_codec: Codec = field(default=cast(Codec, None), repr=False)
    setpoint_signal: str = ""
    lo: float = 0.0           # the setpoint signal's DBC range
    hi: float = 0.0
    feedback: tuple[tuple[str, str, str, str], ...] = ()  # (signal, '<fmu>.<port>', unit, keyword)
    internal: tuple[tuple[str, str, str], ...] = ()       # ('<fmu>.<port>', unit, keyword)

    def __post_init__(self) -> None:
        kind = self.drive.kind
        if self.mode not in SUPPORTED_MODES[kind] or (kind, self.mode) not in SETPOINT_PORT:
            raise ValueError(f"drive {self.drive.name}: mode {self.mode!r} not supported "
                             f"(supported: {', '.join(m.name for m in SUPPORTED_MODES[kind])})")
        self.fmu = fmu_name(self.drive)
        port, self.setpoint_unit = SETPOINT_PORT[(kind, self.mode)]
        self.setpoint_port = f"{self.fmu}.{port}"
        # a drive supporting CSP has an RPDO2
        self.rpdo = cast(can.Message, self.node.rpdo2) if self.mode is Mode.CSP else self.node.rpdo1
        self.rpdo_codec = codec(self.rpdo)
        q = dbc.POSITION_SETPOINT[kind] if self.mode is Mode.CSP else dbc.SETPOINT[kind]
        self.setpoint_signal, self.lo, self.hi = q.name, -q.limit, q.limit
        self.feedback = tuple((sig, f"{self.fmu}.{p}", u, kw) for sig, p, u, kw in FEEDBACK[kind])
        self.internal = tuple((f"{self.fmu}.{p}", u, kw) for p, u, kw in INTERNAL[kind])

    @property
    def position_mode(self) -> bool:
        return self.mode is Mode.CSP
