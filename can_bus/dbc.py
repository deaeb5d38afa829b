"""The CAN layout as data, and the DBC file generated from it (`can_bus/cocrip.dbc`).

The description below is the single source: the drive nodes encode and decode with a
database built from it, and the committed DBC is its output for DEFAULT_NODES (a test
checks the two agree; `python -m can_bus dbc` regenerates the file).

PDO values are SI quantities carried as scaled little-endian integers (CANopen byte
order). The CiA 402 objects a PDO signal maps are named in its comment; unlike the CiA 402
default units (per mille of rated torque/current, user position units), the values here
are N.m, A, rad and rad/s.

The SDO channel of each drive (request 0x600 + node ID, response 0x580 + node ID) is laid
out as an expedited transfer: command specifier, object index and subindex, 4 data bytes
as one unsigned integer (its meaning depends on the object: see the Data comment). SDO
traffic is not cyclic: the bus load does not count it.
"""
from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import cantools
from cantools.database import can
from cantools.database.conversion import BaseConversion

from can_bus.cia402_words import CONTROLWORD_NAMES, STATUSWORD_BITS, STATUSWORD_NAMES
from can_bus.drives import Drive, DriveKind, drives
from can_bus.pdo_codec import codec
from can_bus.protocol import (
    EMCY_BASE,
    EMCY_CODES,
    HEARTBEAT_BASE,
    NMT_ID,
    RPDO1_BASE,
    RPDO2_BASE,
    SDO_RX_BASE,
    SDO_TX_BASE,
    SYNC_ID,
    TPDO1_BASE,
    NMTCommand,
    NMTState,
)
from can_bus.sdo import REQUEST_SPECIFIERS, RESPONSE_SPECIFIERS

DBC_PATH = Path(__file__).resolve().parent / "cocrip.dbc"
HOST = "Host"  # the controller: NMT master, SYNC producer, sends the RPDOs
DBC_VERSION = "COCrIP-cosim 1"


@dataclass(frozen=True)
class SignalSpec:
    name: str
    start: int               # bit, little-endian (Intel) numbering
    length: int
    signed: bool
    scale: float
    minimum: float           # physical range; encoding outside it is rejected
    maximum: float
    unit: str
    comment: str
    od_index: int | None = None   # CiA 402 object the signal maps (PDO mapping)
    choices: Mapping[int, str] | None = None


@dataclass(frozen=True)
class MessageSpec:
    name: str
    frame_id: int
    length: int
    sender: str
    comment: str
    signals: tuple[SignalSpec, ...] = ()
    cyclic: bool = False      # sent once per control cycle (counts in the bus load)
    receivers: tuple[str, ...] = ()


@dataclass(frozen=True)
class Quantity:
    """A scaled int16 PDO quantity: name, CiA 402 object, resolution, range, unit, why."""
    name: str
    od_index: int
    scale: float
    limit: float
    unit: str
    note: str

    def signal(self, start: int) -> SignalSpec:
        raw = round(self.limit / self.scale)
        assert raw <= 0x7FFF, f"{self.name}: +-{self.limit} does not fit int16 at {self.scale}"
        text = (f"CiA 402 0x{self.od_index:04X} {self.note}. int16, {self.scale:g} {self.unit} per bit, "
                f"range +-{self.limit:g} {self.unit} (raw +-{raw})")
        return SignalSpec(self.name, start, 16, True, self.scale, -self.limit, self.limit, self.unit, text,
                          self.od_index)


# Ranges cover the actuator models (modelica/COCrIP/Actuators): the crawler gearmotor's
# no-load speed is 12 V / 0.01 V.s/rad / 35 = 34.3 rad/s at the sprocket, the roll's
# 12 rad/s (ratio 100); torque limits 1 N.m (+-1.5 leaves headroom for transients),
# currents <= 2.9 A. 0.002 rad/s on the 25 mm sprocket is 0.05 mm/s of track, 1e-4 of the
# 0.5 m/s crawl.
CRAWLER_VELOCITY = Quantity("TargetVelocity", 0x60FF, 0.002, 40.0, "rad/s",
                            "target velocity of the sprocket (cyclic synchronous velocity)")
CRAWLER_VELOCITY_ACTUAL = Quantity("VelocityActual", 0x606C, 0.002, 40.0, "rad/s",
                                   "velocity actual value of the sprocket")
ROLL_VELOCITY = Quantity("TargetVelocity", 0x60FF, 0.0005, 12.0, "rad/s",
                         "target velocity of the roll output (cyclic synchronous velocity)")
ROLL_POSITION = Quantity("TargetPosition", 0x607A, 0.0002, 6.2832, "rad",
                         "target position of the roll output (cyclic synchronous position, option)")
ROLL_POSITION_ACTUAL = Quantity("PositionActual", 0x6064, 0.0002, 6.2832, "rad",
                                "position actual value of the roll output (roll angle about the pipe axis)")
SEA_TORQUE = Quantity("TargetTorque", 0x6071, 0.0001, 1.5, "N.m",
                      "target torque of the series spring (cyclic synchronous torque)")
SEA_POSITION = Quantity("TargetPosition", 0x607A, 0.00005, 1.0, "rad",
                        "target hinge angle (cyclic synchronous position, option)")
SEA_POSITION_ACTUAL = Quantity("PositionActual", 0x6064, 0.00005, 1.0, "rad",
                               "position actual value: hinge angle")
TORQUE_ACTUAL = Quantity("TorqueActual", 0x6077, 0.0001, 1.5, "N.m",
                         "torque actual value at the gearbox output (SEA: series spring torque)")
CURRENT_ACTUAL = Quantity("CurrentActual", 0x6078, 0.001, 4.0, "A", "current actual value of the motor")

SETPOINT: dict[DriveKind, Quantity] = {
    DriveKind.CRAWLER: CRAWLER_VELOCITY, DriveKind.SEA: SEA_TORQUE, DriveKind.ROLL: ROLL_VELOCITY}
POSITION_SETPOINT: dict[DriveKind, Quantity] = {DriveKind.SEA: SEA_POSITION, DriveKind.ROLL: ROLL_POSITION}
MOTION_ACTUAL: dict[DriveKind, Quantity] = {
    DriveKind.CRAWLER: CRAWLER_VELOCITY_ACTUAL, DriveKind.SEA: SEA_POSITION_ACTUAL,
    DriveKind.ROLL: ROLL_POSITION_ACTUAL}

CONTROLWORD = SignalSpec(
    "Controlword", 0, 16, False, 1, 0, 0xFFFF, "",
    "CiA 402 0x6040 controlword: bit 0 switch on, 1 enable voltage, 2 quick stop (0 = stop), "
    "3 enable operation, 7 fault reset (rising edge), 8 halt", 0x6040, CONTROLWORD_NAMES)
STATUSWORD = SignalSpec(
    "Statusword", 0, 16, False, 1, 0, 0xFFFF, "",
    "CiA 402 0x6041 statusword: " + ", ".join(f"bit {b} {t}" for b, t in STATUSWORD_BITS.items())
    + ". Named values: the words the drive sends in each state", 0x6041, STATUSWORD_NAMES)


KIND_LABEL = {DriveKind.CRAWLER: "crawler drive", DriveKind.SEA: "hinge SEA", DriveKind.ROLL: "roll motor"}

# The drives' objects by name, so that a decoded SDO frame says which object it reads or
# writes (CiA 301 communication area 0x1000.., manufacturer area 0x2000.., CiA 402 0x6000..).
# Every object of a drive's dictionary is here (a test checks it).
SDO_OBJECTS: dict[int, str] = {
    0x1000: "DeviceType", 0x1001: "ErrorRegister", 0x1005: "CobIdSync", 0x1014: "CobIdEmcy",
    0x1016: "ConsumerHeartbeatTime", 0x1017: "ProducerHeartbeatTime",
    0x1400: "Rpdo1CommunicationParameter", 0x1401: "Rpdo2CommunicationParameter",
    0x1600: "Rpdo1Mapping", 0x1601: "Rpdo2Mapping",
    0x1800: "Tpdo1CommunicationParameter", 0x1A00: "Tpdo1Mapping",
    0x2001: "TorqueControlParameters", 0x2002: "SeriesSpring", 0x2003: "VelocityLoopCrossover",
    0x2010: "TorqueWindow",
    0x6007: "AbortConnectionOptionCode", 0x603F: "ErrorCode", 0x6040: "Controlword", 0x6041: "Statusword",
    0x605A: "QuickStopOptionCode", 0x605E: "FaultReactionOptionCode", 0x6060: "ModesOfOperation",
    0x6061: "ModesOfOperationDisplay", 0x6064: "PositionActualValue", 0x6067: "PositionWindow",
    0x606C: "VelocityActualValue", 0x606D: "VelocityWindow", 0x6071: "TargetTorque", 0x6072: "MaxTorque",
    0x6073: "MaxCurrent", 0x6077: "TorqueActualValue", 0x6078: "CurrentActualValue", 0x607A: "TargetPosition",
    0x607D: "SoftwarePositionLimit", 0x607F: "MaxProfileVelocity", 0x6085: "QuickStopDeceleration",
    0x60F9: "VelocityControlParameters", 0x60FB: "PositionControlParameters", 0x60FF: "TargetVelocity",
    0x6502: "SupportedDriveModes",
}


def _sdo_signals(specifiers: Mapping[int, str], services: str, data: str) -> tuple[SignalSpec, ...]:
    return (
        SignalSpec("Command", 0, 8, False, 1, 0, 0xFF, "",
                   f"CiA 301 SDO command specifier: bits 5..7 the service ({services}), bits 2..3 n (data "
                   f"bytes not used), bit 1 expedited, bit 0 size indicated", None, specifiers),
        SignalSpec("Index", 8, 16, False, 1, 0, 0xFFFF, "", "object index", None, SDO_OBJECTS),
        SignalSpec("SubIndex", 24, 8, False, 1, 0, 0xFF, "", "object subindex"),
        SignalSpec("Data", 32, 32, False, 1, 0, 0xFFFFFFFF, "", data),
    )


SDO_REQUEST_SIGNALS = _sdo_signals(
    REQUEST_SPECIFIERS, "1 initiate download, 2 initiate upload, 4 abort",
    "download: the value written, little-endian in the first 4 - n bytes as the object's data type "
    "(e.g. 0x6060 modes of operation INTEGER8: 8 CSP, 9 CSV, 10 CST; 0x6040 controlword UNSIGNED16; the SI "
    "quantities as REAL32 bits); upload request: 0; abort: the CiA 301 abort code")
SDO_RESPONSE_SIGNALS = _sdo_signals(
    RESPONSE_SPECIFIERS, "3 initiate download response, 2 initiate upload response, 4 abort",
    "upload response: the object's value in the first 4 - n bytes as its data type (UNSIGNED8/16/32, "
    "INTEGER8/16/32, or REAL32 bits for the SI quantities); download response: 0; abort: the CiA 301 abort "
    "code (e.g. 0x06090030 value range, 0x06070010 wrong length, 0x06020000 no object)")


def rpdo1_name(d: Drive) -> str:
    return f"RPDO1_{d.name}"


def rpdo2_name(d: Drive) -> str:
    return f"RPDO2_{d.name}"


def tpdo1_name(d: Drive) -> str:
    return f"TPDO1_{d.name}"


def heartbeat_name(d: Drive) -> str:
    return f"HEARTBEAT_{d.name}"


def emcy_name(d: Drive) -> str:
    return f"EMCY_{d.name}"


def sdo_request_name(d: Drive) -> str:
    return f"SDO_REQUEST_{d.name}"


def sdo_response_name(d: Drive) -> str:
    return f"SDO_RESPONSE_{d.name}"


def _drive_messages(d: Drive) -> list[MessageSpec]:
    n = d.node_id
    sp = SETPOINT[d.kind]
    mode = "cyclic synchronous torque" if d.kind is DriveKind.SEA else "cyclic synchronous velocity"
    out = [MessageSpec(rpdo1_name(d), RPDO1_BASE + n, 4, HOST,
                       f"RPDO1 of {d.name} ({KIND_LABEL[d.kind]}, node {n}): controlword and the {mode} "
                       f"setpoint, applied at the next SYNC", (CONTROLWORD, sp.signal(16)), cyclic=True,
                       receivers=(d.name,))]
    if d.kind in POSITION_SETPOINT:
        out.append(MessageSpec(rpdo2_name(d), RPDO2_BASE + n, 4, HOST,
                               f"RPDO2 of {d.name} (node {n}): controlword and the cyclic synchronous position "
                               f"setpoint; sent instead of RPDO1 while the drive is in mode 8",
                               (CONTROLWORD, POSITION_SETPOINT[d.kind].signal(16)), receivers=(d.name,)))
    out.append(MessageSpec(tpdo1_name(d), TPDO1_BASE + n, 8, d.name,
                           f"TPDO1 of {d.name} (node {n}): statusword and actual values, sampled at SYNC",
                           (STATUSWORD, MOTION_ACTUAL[d.kind].signal(16), TORQUE_ACTUAL.signal(32),
                            CURRENT_ACTUAL.signal(48)), cyclic=True, receivers=(HOST,)))
    out.append(MessageSpec(heartbeat_name(d), HEARTBEAT_BASE + n, 1, d.name,
                           f"Heartbeat of {d.name} (node {n}), at the producer heartbeat time 0x1017; "
                           f"state 0 is the boot-up message",
                           (SignalSpec("State", 0, 8, False, 1, 0, 127, "", "NMT state of the node", None,
                                       {s.value: s.name.title().replace("_", "") for s in NMTState}),),
                           receivers=(HOST,)))
    out.append(MessageSpec(emcy_name(d), EMCY_BASE + n, 8, d.name,
                           f"EMCY of {d.name} (node {n}): sent on entering a fault and (code 0) on its reset",
                           (SignalSpec("ErrorCode", 0, 16, False, 1, 0, 0xFFFF, "",
                                       "CiA 301/402 error code (0x603F)", 0x603F, EMCY_CODES),
                            SignalSpec("ErrorRegister", 16, 8, False, 1, 0, 0xFF, "",
                                       "0x1001 error register: bit 0 generic, 1 current, 2 voltage, "
                                       "3 temperature, 4 communication, 5 device profile, 7 manufacturer", 0x1001),
                            SignalSpec("Manufacturer", 24, 40, False, 1, 0, (1 << 40) - 1, "",
                                       "manufacturer-specific bytes 3..7 (fault detail, 0 if none)")),
                           receivers=(HOST,)))
    out.append(MessageSpec(sdo_request_name(d), SDO_RX_BASE + n, 8, HOST,
                           f"SDO request (client to server) to {d.name} (node {n}), COB-ID 0x600 + node ID "
                           f"(CiA 301 SDO server parameter 0x1200:1): expedited transfer of one object of up to "
                           f"4 bytes; the host writes the modes of operation 0x6060 with it at start-up, and a "
                           f"scenario's parameter writes ([[can.sdo]]) during the run. "
                           f"Segmented and block transfers are refused with abort 0x05040001",
                           SDO_REQUEST_SIGNALS, receivers=(d.name,)))
    out.append(MessageSpec(sdo_response_name(d), SDO_TX_BASE + n, 8, d.name,
                           f"SDO response (server to client) of {d.name} (node {n}), COB-ID 0x580 + node ID "
                           f"(CiA 301 SDO server parameter 0x1200:2): confirms a download, carries an upload's "
                           f"value, or aborts with a CiA 301 abort code",
                           SDO_RESPONSE_SIGNALS, receivers=(HOST,)))
    return out


def messages(nodes: Mapping[str, int] | None = None) -> list[MessageSpec]:
    """Every message of the network for a node-ID mapping (default DEFAULT_NODES)."""
    out = [
        MessageSpec("NMT", NMT_ID, 2, HOST, "NMT module control from the host",
                    (SignalSpec("Command", 0, 8, False, 1, 0, 0xFF, "", "NMT command specifier", None,
                                {c.value: c.name.title().replace("_", "") for c in NMTCommand}),
                     SignalSpec("NodeId", 8, 8, False, 1, 0, 127, "", "addressed node, 0 = all nodes"))),
        MessageSpec("SYNC", SYNC_ID, 0, HOST,
                    "SYNC at the control rate, no data (no counter): synchronous RPDOs take effect "
                    "and TPDOs are sampled on it", cyclic=True),
    ]
    for d in drives(nodes):
        out += _drive_messages(d)
    return sorted(out, key=lambda m: m.frame_id)


# PDO signal name -> the CiA 402 object it maps (the same for every drive): the drives'
# PDO mapping objects 0x1600/0x1601/0x1A00 are written from it.
SIGNAL_OBJECT: dict[str, int] = {s.name: s.od_index for m in messages() for s in m.signals
                                 if s.od_index is not None and m.name.startswith(("RPDO", "TPDO"))}


def _signal(s: SignalSpec, receivers: tuple[str, ...]) -> can.Signal:
    # cantools annotates choices as an OrderedDict, but takes any dict
    choices = dict(s.choices) if s.choices else None
    return can.Signal(s.name, s.start, s.length, "little_endian", s.signed,
                      conversion=BaseConversion.factory(s.scale, 0, choices, False),  # type: ignore[arg-type]
                      minimum=s.minimum, maximum=s.maximum, unit=s.unit or None, comment=s.comment,
                      receivers=list(receivers))


def build_database(nodes: Mapping[str, int] | None = None) -> can.Database:
    """The cantools database of the description (default node IDs: the committed DBC),
    built once per node-ID mapping and shared: treat it as read-only."""
    return _database(None if nodes is None else tuple(nodes.items()))


@functools.lru_cache(maxsize=32)
def _database(node_items: tuple[tuple[str, int], ...] | None) -> can.Database:
    nodes = None if node_items is None else dict(node_items)
    specs = messages(nodes)
    names = [HOST] + [d.name for d in drives(nodes)]
    msgs = [can.Message(m.frame_id, m.name, m.length, [_signal(s, m.receivers) for s in m.signals],
                        comment=m.comment, senders=[m.sender]) for m in specs]
    return can.Database(msgs, [can.Node(n) for n in names], version=DBC_VERSION)


def dbc_text(nodes: Mapping[str, int] | None = None) -> str:
    """The DBC file's text, with LF line ends (cantools writes CRLF)."""
    return build_database(nodes).as_dbc_string().replace("\r\n", "\n")


def write_dbc(path: Path = DBC_PATH, nodes: Mapping[str, int] | None = None) -> Path:
    path.write_bytes(dbc_text(nodes).encode())
    return path


def dbc_up_to_date(path: Path = DBC_PATH) -> bool:
    """Whether the file holds exactly what the description generates (default node IDs)."""
    return path.exists() and path.read_bytes() == dbc_text().encode()


def load_database(path: Path = DBC_PATH) -> can.Database:
    """The committed DBC as cantools loads it."""
    return cast(can.Database, cantools.database.load_file(str(path)))  # a DBC file loads as a CAN database


def out_of_range(message: can.Message, decoded: Mapping[str, float]) -> list[str]:
    """Signals of a decoded (scaled, choices not decoded) frame outside their range.

    cantools checks ranges when encoding only; a received frame's raw integer can
    hold values beyond the documented range, which must not reach a drive. (The check
    lives with the message's codec, which the frame path calls directly.)"""
    return codec(message).out_of_range(decoded)
