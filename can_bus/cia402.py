"""Emulated CiA 402 drives: a CANopen drive node around the device-control state machine
(can_bus.cia402_states).

Pure and deterministic: no threads, no clock. The owner feeds frames (`receive`), calls
`sync()` once per SYNC (synchronous RPDOs take effect, automatic transitions run, the
TPDO is sampled), feeds the model's actual values (`set_actuals`) and reads the command
the drive's control loop follows (`command()`). Frames the node wants to send on its own
(EMCY, boot-up) collect in `outbox`.
"""
from __future__ import annotations

import copy
import enum
import math
from collections import Counter, deque
from collections.abc import Mapping
from dataclasses import dataclass
from typing import cast

from cantools.database import can

from can_bus import dbc, parameters
from can_bus.cia402_states import ENERGISED, StateMachine
from can_bus.cia402_words import (
    CW_HALT,
    SW_FOLLOWS_COMMAND,
    SW_INTERNAL_LIMIT,
    SW_REMOTE,
    SW_TARGET_REACHED,
    SW_VOLTAGE_ENABLED,
    SW_WARNING,
    Command,
    Mode,
    State,
    decode_command,
    state_bits,
    state_of_statusword,
)
from can_bus.drives import Drive, DriveKind, drives
from can_bus.od import ObjectDictionary, Value
from can_bus.pdo_codec import codec
from can_bus.protocol import (
    EMCY_BASE,
    HEARTBEAT_BASE,
    RPDO1_BASE,
    RPDO2_BASE,
    SYNC_ID,
    TPDO1_BASE,
    NMTCommand,
    NMTState,
    error_register_for,
)

__all__ = ["Command", "Mode", "State", "StateMachine", "DriveNode", "DriveCommand", "Rx",
           "decode_command", "state_of_statusword", "SUPPORTED_MODES", "SETPOINT_MODE"]

S = State
# CiA 301 data types of the integer objects (can_bus.od.DATA_TYPES)
U8, U16, U32, I8, I16 = "UNSIGNED8", "UNSIGNED16", "UNSIGNED32", "INTEGER8", "INTEGER16"
_NMT_COMMANDS = frozenset(int(c) for c in NMTCommand)
# The mode each setpoint object belongs to, and the modes each drive kind runs.
SETPOINT_MODE: dict[int, Mode] = {0x60FF: Mode.CSV, 0x6071: Mode.CST, 0x607A: Mode.CSP}
SUPPORTED_MODES: dict[DriveKind, tuple[Mode, ...]] = {
    DriveKind.CRAWLER: (Mode.CSV,), DriveKind.SEA: (Mode.CST, Mode.CSP), DriveKind.ROLL: (Mode.CSV, Mode.CSP)}
DEFAULT_MODE: dict[DriveKind, Mode] = {DriveKind.CRAWLER: Mode.CSV, DriveKind.SEA: Mode.CST, DriveKind.ROLL: Mode.CSV}

# rad/s^2: a crawler drive stops from its 20 rad/s climbing speed in 0.1 s (0.5 m/s -> 0
# over 25 mm of track), within its torque limit.
QUICK_STOP_DECELERATION: dict[DriveKind, float] = {DriveKind.CRAWLER: 200.0, DriveKind.SEA: 50.0,
                                                   DriveKind.ROLL: 50.0}
# 3 control periods at the default 100 Hz cycle; the network sets it from its own rate.
DEFAULT_RPDO_TIMEOUT_MS = 30
BAD_LOG_LENGTH = 32

_MODE_OF: dict[Value, Mode] = {int(m): m for m in Mode}  # keyed by the value 0x6061 reads
_ACTUAL_OBJECT = {"VelocityActual": 0x606C, "PositionActual": 0x6064, "TorqueActual": 0x6077,
                  "CurrentActual": 0x6078}


class Rx(enum.Enum):
    """What became of a received frame."""
    ACCEPTED = "accepted"
    WRONG_MODE = "setpoint of another mode ignored"
    NOT_OPERATIONAL = "PDO outside NMT operational ignored"
    BAD_LENGTH = "wrong DLC"
    OUT_OF_RANGE = "value out of range"
    NOT_FOR_NODE = "not addressed to this node"


@dataclass(frozen=True)
class DriveCommand:
    """What the drive's control loop follows: mode and SI setpoint, or de-energised."""
    energised: bool
    mode: Mode
    setpoint: float  # rad/s (CSV), N.m (CST), rad (CSP); 0 when de-energised


class DriveNode:
    """One CANopen CiA 402 drive: NMT slave, state machine, object dictionary, PDOs."""

    def __init__(self, drive: Drive, db: can.Database | None = None):
        self.drive = drive
        self.kind, self.node_id = drive.kind, drive.node_id
        self.db = db if db is not None else dbc.build_database({drive.name: drive.node_id})
        self.rpdo1 = self.db.get_message_by_frame_id(RPDO1_BASE + self.node_id)
        self.rpdo2 = (self.db.get_message_by_frame_id(RPDO2_BASE + self.node_id)
                      if self.kind in dbc.POSITION_SETPOINT else None)
        self.tpdo1 = self.db.get_message_by_frame_id(TPDO1_BASE + self.node_id)
        self.emcy = self.db.get_message_by_frame_id(EMCY_BASE + self.node_id)
        self.heartbeat_msg = self.db.get_message_by_frame_id(HEARTBEAT_BASE + self.node_id)
        self.rpdo_codecs = {m.frame_id: codec(m) for m in (self.rpdo1, self.rpdo2) if m is not None}
        self.tpdo_codec = codec(self.tpdo1)
        # TPDO1's actual values: signal, object, DBC range (fixed with the database; every
        # signal of the DBC has one)
        self._tpdo_actuals = cast("tuple[tuple[str, int, float, float], ...]",
                                  tuple((sig.name, _ACTUAL_OBJECT[sig.name], sig.minimum, sig.maximum)
                                        for sig in self.tpdo1.signals if sig.name != "Statusword"))
        self.counters: Counter[str] = Counter()
        # The last refused frames (t ns or None, identifier, payload hex, reason), for the report.
        self.bad_log: deque[tuple[int | None, int, str, str]] = deque(maxlen=BAD_LOG_LENGTH)
        self.watchdog_trips: list[int] = []  # times (ns) the RPDO watchdog fired
        self.outbox: list[tuple[int, bytes]] = []
        self.voltage_present = True  # supply on: statusword bit 4
        self._reset_application()
        self.nmt_state: NMTState | None = None  # initialising until boot()

    # -- object dictionary ------------------------------------------------------------
    def _reset_application(self) -> None:
        """NMT reset application: the power-on state machine and object dictionary."""
        self.sm = StateMachine()
        self.od = od = self._dictionary()
        od.on_write(0x6040, 0, self.controlword)
        od.on_write(0x6060, 0, self._mode_written, self._check_mode)
        od.on_write(0x605A, 0, lambda v: setattr(self.sm, "quick_stop_option", int(v)))
        self._pending: tuple[int, float, int] | None = None  # controlword, setpoint, object
        self._follows = False
        self._clipped = False
        self._saturated = False
        self._hold = 0.0  # position held by a halt or quick stop in CSP
        self._halted = False
        self._wrong_mode = False  # the last setpoint belonged to another mode
        self._sampled: State | None = None  # the state at the last SYNC
        # RPDO deadline per communication object (0x1400, 0x1401), armed by the first
        # accepted RPDO of that object and re-armed by every later one; ns.
        self._deadline: dict[int, int] = {}
        self._qs: tuple[float, int | None] | None = None  # quick stop in CSV: (start velocity, start ns)
        self._now_ns: int | None = None  # time of the last frame or watchdog check

    def _dictionary(self) -> ObjectDictionary:
        """The drive's objects at power on: communication (CiA 301), PDO mappings as the
        DBC lays them out, device control and actual values (CiA 402), gains and limits."""
        od = ObjectDictionary()
        n = self.node_id
        od.add(0x1000, 0, "Device type", 0x00020192, "ro", data_type=U32)          # CiA 402 servo drive
        od.add(0x1001, 0, "Error register", 0, "ro", data_type=U8)
        od.add(0x1005, 0, "COB-ID SYNC", SYNC_ID, "ro", data_type=U32)
        od.add(0x1014, 0, "COB-ID EMCY", EMCY_BASE + n, "ro", data_type=U32)
        od.add(0x1017, 0, "Producer heartbeat time", 100, "rw", "ms", data_type=U16)
        for k, base in enumerate((RPDO1_BASE, RPDO2_BASE) if self.kind in dbc.POSITION_SETPOINT else (RPDO1_BASE,)):
            od.add(0x1400 + k, 1, f"RPDO{k + 1} COB-ID", base + n, "ro", data_type=U32)
            # 1: synchronous (applied at the next SYNC); 254/255: asynchronous (at once).
            od.add(0x1400 + k, 2, f"RPDO{k + 1} transmission type", 1, "rw", data_type=U8)
            # CiA 301 RPDO deadline monitoring: no RPDO for this long while Operation
            # enabled is a lost connection (0x6007 reaction, EMCY 0x8250); 0 switches it off.
            od.add(0x1400 + k, 5, f"RPDO{k + 1} event timer", DEFAULT_RPDO_TIMEOUT_MS, "rw", "ms", data_type=U16)
        od.add(0x1800, 1, "TPDO1 COB-ID", TPDO1_BASE + n, "ro", data_type=U32)
        od.add(0x1800, 2, "TPDO1 transmission type", 1, "ro", data_type=U8)
        # The static PDO mappings (CiA 301 0x1600/0x1A00: object << 16 | sub << 8 | bits),
        # as the DBC lays the PDOs out.
        for index, msg in ((0x1600, self.rpdo1), (0x1601, self.rpdo2), (0x1A00, self.tpdo1)):
            if msg is None:
                continue
            sigs = sorted(msg.signals, key=lambda sg: sg.start)
            od.add(index, 0, f"{msg.name.split('_')[0]} number of mapped objects", len(sigs), "ro", data_type=U8)
            for k, sg in enumerate(sigs, 1):
                od.add(index, k, f"{msg.name.split('_')[0]} mapped object {k}",
                       (dbc.SIGNAL_OBJECT[sg.name] << 16) | sg.length, "ro", data_type=U32)
        od.add(0x603F, 0, "Error code", 0, "ro", data_type=U16)
        od.add(0x6007, 0, "Abort connection option code", 3, "rw", data_type=I16, minimum=0, maximum=3)
        od.add(0x6040, 0, "Controlword", 0, "rw", data_type=U16)
        od.add(0x6041, 0, "Statusword", 0, "ro", data_type=U16)
        od.add(0x605A, 0, "Quick stop option code", 2, "rw", data_type=I16, minimum=0, maximum=8)
        od.add(0x605E, 0, "Fault reaction option code", 2, "ro", data_type=I16)
        # Option 2 stops on this ramp in velocity mode (position modes hold at once): a
        # step to 0 from full speed would saturate the crawler drives.
        od.add(0x6085, 0, "Quick stop deceleration", QUICK_STOP_DECELERATION[self.kind], "rw", "rad/s^2",
               minimum=0.0)
        mode = DEFAULT_MODE[self.kind]
        od.add(0x6060, 0, "Modes of operation", int(mode), "rw", data_type=I8)
        od.add(0x6061, 0, "Modes of operation display", int(mode), "ro", data_type=I8)
        od.add(0x6502, 0, "Supported drive modes", sum(1 << (m - 1) for m in SUPPORTED_MODES[self.kind]), "ro",
               data_type=U32)
        od.add(0x6064, 0, "Position actual value", 0.0, "ro", "rad")
        od.add(0x606C, 0, "Velocity actual value", 0.0, "ro", "rad/s")
        od.add(0x6077, 0, "Torque actual value", 0.0, "ro", "N.m")
        od.add(0x6078, 0, "Current actual value", 0.0, "ro", "A")
        od.add(0x606D, 0, "Velocity window", 0.01, "rw", "rad/s", minimum=0)
        od.add(0x6067, 0, "Position window", 0.002, "rw", "rad", minimum=0)
        # CiA 402 has no torque window; manufacturer area, for "target reached" in CST.
        od.add(0x2010, 0, "Torque window", 0.01, "rw", "N.m", minimum=0)
        for idx in self._setpoint_objects():
            unit = {0x60FF: "rad/s", 0x6071: "N.m", 0x607A: "rad"}[idx]
            name = {0x60FF: "Target velocity", 0x6071: "Target torque", 0x607A: "Target position"}[idx]
            od.add(idx, 0, name, 0.0, "rw", unit)
        parameters.add_entries(od, self.kind)   # gains and limits (can_bus.parameters)
        # CiA 301: a record's sub-index 0 holds its highest sub-index
        subs: dict[int, list[int]] = {}
        for e in od:
            subs.setdefault(e.index, []).append(e.sub)
        for index, ss in subs.items():
            if 0 not in ss:
                od.add(index, 0, "Highest sub-index supported", max(ss), "ro", data_type=U8)
        return od

    def _setpoint_objects(self) -> list[int]:
        return sorted({0x607A if m is Mode.CSP else 0x60FF if m is Mode.CSV else 0x6071
                       for m in SUPPORTED_MODES[self.kind]})

    def _check_mode(self, value: float) -> str | None:
        if int(value) not in [int(m) for m in SUPPORTED_MODES[self.kind]]:
            supported = ", ".join(str(int(m)) for m in SUPPORTED_MODES[self.kind])
            return f"mode {int(value)} not supported (supported: {supported})"
        return None

    def _mode_written(self, value: float) -> None:
        self.od.set(0x6061, 0, int(value))
        self._follows = False  # the new mode needs its own setpoint first

    @property
    def mode(self) -> Mode:
        return _MODE_OF[self.od.read(0x6061)]   # a dict: Enum's own lookup is slow, read every cycle

    @property
    def state(self) -> State:
        return self.sm.state

    # -- NMT ---------------------------------------------------------------------------
    def boot(self) -> None:
        """Power-on: boot-up message, NMT pre-operational, drive initialised (transition 1)."""
        self.outbox.append((HEARTBEAT_BASE + self.node_id, bytes([NMTState.BOOT_UP])))
        self.nmt_state = NMTState.PRE_OPERATIONAL
        self.sm.initialised()

    def nmt(self, command: int, node_id: int = 0) -> None:
        """An NMT command (node_id 0 addresses every node)."""
        if node_id not in (0, self.node_id):
            return
        was_operational = self.nmt_state is NMTState.OPERATIONAL
        cmd = NMTCommand(command)
        if cmd is NMTCommand.START:
            self.nmt_state = NMTState.OPERATIONAL
        elif cmd is NMTCommand.STOP:
            self.nmt_state = NMTState.STOPPED
        elif cmd is NMTCommand.ENTER_PRE_OPERATIONAL:
            self.nmt_state = NMTState.PRE_OPERATIONAL
        else:
            if cmd is NMTCommand.RESET_NODE:
                self._reset_application()  # a fresh drive: nothing left to react on
                was_operational = False
            self.nmt_state = None
        if was_operational and self.nmt_state is not NMTState.OPERATIONAL:
            self.communication_lost(0x8100)  # NMT took the node out of operational
        if self.nmt_state is None:
            self.boot()

    def heartbeat(self) -> bytes | None:
        """The heartbeat payload (None while initialising)."""
        return None if self.nmt_state is None else bytes([int(self.nmt_state)])

    def communication_lost(self, code: int = 0x8250) -> None:
        """React as 0x6007 says (0 none, 1 fault, 2 disable voltage, 3 quick stop), with an EMCY.

        The owner calls this from its setpoint watchdog; code 0x8250 is an RPDO timeout."""
        option = int(self.od.read(0x6007))
        if option == 1:
            self.raise_fault(code)
            return
        self._emcy(code)
        if option == 2:
            self.sm.controlword(0x0000)
        elif option == 3:
            if self.sm.state is S.OPERATION_ENABLED:
                self._enter_quick_stop()
            else:
                self.sm.controlword(0x0002)

    # -- faults ------------------------------------------------------------------------
    def _emcy(self, code: int, manufacturer: int = 0) -> None:
        reg = int(error_register_for(code))
        self.od.set(0x1001, 0, reg)
        self.od.set(0x603F, 0, code)
        data = self.emcy.encode({"ErrorCode": code, "ErrorRegister": reg, "Manufacturer": manufacturer})
        self.outbox.append((self.emcy.frame_id, bytes(data)))

    def raise_fault(self, code: int, manufacturer: int = 0) -> None:
        """A drive fault (transition 13) with its EMCY; repeated faults only send the EMCY."""
        if self.sm.state in ENERGISED:
            self._hold = float(self.od.read(0x6064))
        self.sm.fault()
        self._emcy(code, manufacturer)

    # -- control -----------------------------------------------------------------------
    def _enter_quick_stop(self) -> None:
        self._start_quick_stop()
        self.sm.controlword(0x0002)

    def _start_quick_stop(self) -> None:
        """Leaving Operation enabled by a quick stop: the position to hold (CSP) and, in
        CSV, the velocity the 0x6085 ramp starts from (the one being commanded)."""
        self._hold = float(self.od.read(0x6064))
        v = float(self.od.read(0x60FF)) if self.mode is Mode.CSV and self._follows else 0.0
        self._qs = (v, self._now_ns) if v else None

    def _quick_stop_velocity(self) -> float:
        """The CSV setpoint on the quick-stop ramp now (0 once it ends, or without a clock)."""
        if self._qs is None:
            return 0.0
        v0, t0 = self._qs
        if t0 is None or self._now_ns is None:
            return 0.0
        left = abs(v0) - float(self.od.read(0x6085)) * (self._now_ns - t0) / 1e9
        return math.copysign(left, v0) if left > 0 else 0.0

    def controlword(self, cw: Value) -> str | None:
        """Apply a controlword now (an SDO write of 0x6040, or an RPDO taking effect)."""
        cw = int(cw)
        self.od.set(0x6040, 0, cw)
        before = self.sm.state
        if before is S.OPERATION_ENABLED and decode_command(cw) is Command.QUICK_STOP:
            self._start_quick_stop()
        if cw & CW_HALT and not self._halted:
            self._hold = float(self.od.read(0x6064))
        self._halted = bool(cw & CW_HALT)
        t = self.sm.controlword(cw)
        if t == "15":  # fault reset: EMCY "error reset", error register cleared
            self.od.set(0x1001, 0, 0)
            self.od.set(0x603F, 0, 0)
            self.outbox.append((self.emcy.frame_id, bytes(self.emcy.encode(
                {"ErrorCode": 0, "ErrorRegister": 0, "Manufacturer": 0}))))
        return t

    def _setpoint(self, index: int, value: float) -> Rx:
        if SETPOINT_MODE[index] is not self.mode:
            self._follows, self._wrong_mode = False, True
            self.counters["wrong_mode"] += 1
            return Rx.WRONG_MODE
        self._wrong_mode = False
        lo, hi = self._limits(index)
        clipped = min(max(value, lo), hi)
        self._clipped = clipped != value
        self.od.set(index, 0, clipped)
        self._follows = True
        return Rx.ACCEPTED

    def _limits(self, index: int) -> tuple[float, float]:
        od = self.od
        if index == 0x6071:
            m = float(od.read(0x6072))
            return -m, m
        if index == 0x60FF and (0x607F, 0) in od:
            m = float(od.read(0x607F))
            return -m, m
        if index == 0x607A and (0x607D, 1) in od:
            return float(od.read(0x607D, 1)), float(od.read(0x607D, 2))
        return float("-inf"), float("inf")

    def receive(self, frame_id: int, data: bytes, t_ns: int | None = None) -> Rx:
        """A frame from the bus: NMT, SYNC or one of the node's RPDOs. Never raises on content.

        t_ns (the arrival time) feeds the RPDO watchdog and the bad-frame log."""
        data = bytes(data)
        if t_ns is not None:
            self._now_ns = t_ns
        if frame_id == 0x000:
            if len(data) != 2:
                return self._count(Rx.BAD_LENGTH, frame_id, data)
            if data[0] not in _NMT_COMMANDS:
                return self._count(Rx.OUT_OF_RANGE, frame_id, data)
            self.nmt(data[0], data[1])
            return Rx.ACCEPTED
        if frame_id == SYNC_ID:
            if data:  # no SYNC counter (0x1019) is configured: a SYNC carries no data
                return self._count(Rx.BAD_LENGTH, frame_id, data)
            tpdo = self.sync()
            if tpdo is not None:
                self.outbox.append((self.tpdo1.frame_id, tpdo))
            return Rx.ACCEPTED
        return self.consume_rpdo(frame_id, data, t_ns)

    def _count(self, rx: Rx, frame_id: int = -1, data: bytes = b"") -> Rx:
        self.counters[rx.name.lower()] += 1
        if rx is not Rx.NOT_OPERATIONAL:  # a PDO before NMT start is normal, not a bad frame
            self.bad_log.append((self._now_ns, frame_id, bytes(data).hex(), rx.value))
        return rx

    def consume_rpdo(self, frame_id: int, data: bytes, t_ns: int | None = None) -> Rx:
        """Decode an RPDO with the DBC and keep it for the next SYNC (or apply it now if its
        transmission type is asynchronous). Bad frames (wrong DLC, undecodable, a value
        outside its DBC range) are counted, logged and dropped: they never reach the
        setpoint, and they do not feed the watchdog."""
        if t_ns is not None:
            self._now_ns = t_ns
        pdo = self.rpdo_codecs.get(frame_id)
        if pdo is None:
            return self._count(Rx.NOT_FOR_NODE, frame_id, data)
        msg = pdo.message
        if self.nmt_state is not NMTState.OPERATIONAL:
            return self._count(Rx.NOT_OPERATIONAL, frame_id, data)
        if len(data) != msg.length:
            return self._count(Rx.BAD_LENGTH, frame_id, data)
        try:
            values = pdo.decode(data)
        except Exception:  # cantools raises on a payload it cannot decode
            return self._count(Rx.OUT_OF_RANGE, frame_id, data)
        q = dbc.SETPOINT[self.kind] if msg is self.rpdo1 else dbc.POSITION_SETPOINT[self.kind]
        if pdo.out_of_range(values) or not math.isfinite(float(values[q.name])):
            return self._count(Rx.OUT_OF_RANGE, frame_id, data)
        comm = 0x1400 if msg is self.rpdo1 else 0x1401
        timeout_ms = float(self.od.read(comm, 5))
        if timeout_ms > 0 and self._now_ns is not None:
            self._deadline[comm] = self._now_ns + int(round(timeout_ms * 1e6))
        else:
            self._deadline.pop(comm, None)  # monitoring switched off
        self._pending = (int(values["Controlword"]), float(values[q.name]), q.od_index)
        if int(self.od.read(comm, 2)) >= 254:
            return self.apply_pending()
        return Rx.ACCEPTED

    def watchdog(self, t_ns: int) -> bool:
        """The RPDO deadline check at t_ns (the owner calls it on its own clock, e.g. once
        per control period, so a timeout is seen within one period of its expiry).

        An expired deadline disarms; in Operation enabled it is a lost connection: the
        0x6007 reaction (default quick stop) with EMCY 0x8250. Returns True if it fired."""
        self._now_ns = t_ns
        expired = [c for c, d in self._deadline.items() if t_ns > d]
        if not expired:
            return False
        for c in expired:
            del self._deadline[c]
        if self.sm.state is not S.OPERATION_ENABLED:
            return False
        self._deadline.clear()  # one reaction per loss; the next accepted RPDO re-arms
        self.counters["rpdo_timeout"] += 1
        self.watchdog_trips.append(t_ns)
        self.communication_lost(0x8250)
        return True

    def apply_pending(self) -> Rx:
        """Let the buffered RPDO take effect: controlword first, then the setpoint."""
        if self._pending is None:
            return Rx.ACCEPTED
        cw, value, index = self._pending
        self._pending = None
        self.controlword(cw)
        return self._setpoint(index, value)

    def set_actuals(self, *, position: float | None = None, velocity: float | None = None,
                    torque: float | None = None, current: float | None = None) -> None:
        """The model's actual values (SI) for the next TPDO."""
        for idx, v in ((0x6064, position), (0x606C, velocity), (0x6077, torque), (0x6078, current)):
            if v is not None:
                self.od.set(idx, 0, float(v))

    def _standstill(self) -> bool:
        return abs(float(self.od.read(0x606C))) <= float(self.od.read(0x606D))

    def sync(self) -> bytes | None:
        """One SYNC: the pending RPDO takes effect, automatic transitions run, TPDO1 is
        sampled (None outside NMT operational).

        An automatic transition (fault reaction done, quick stop done) leaves only a state
        that an earlier SYNC has already sampled, so the host sees every state for at
        least one cycle."""
        self.apply_pending()
        if self.sm.state is not S.QUICK_STOP_ACTIVE:
            self._qs = None
        if self._sampled is self.sm.state:
            # the quick stop ends at standstill, and not before its ramp has run down
            self.sm.step(self._standstill() and self._quick_stop_velocity() == 0.0)
        self._sampled = self.sm.state
        return self.produce_tpdo()

    def command(self) -> DriveCommand:
        """The setpoint the control loop follows in the present state."""
        mode, st = self.mode, self.sm.state
        if st not in ENERGISED:
            return DriveCommand(False, mode, 0.0)
        halted = bool(int(self.od.read(0x6040)) & CW_HALT)
        if st is S.OPERATION_ENABLED and not halted:
            index = {Mode.CSV: 0x60FF, Mode.CST: 0x6071, Mode.CSP: 0x607A}[mode]
            return DriveCommand(True, mode, float(self.od.read(index)) if self._follows else self._stop_value())
        if st is S.QUICK_STOP_ACTIVE and mode is Mode.CSV:
            return DriveCommand(True, mode, self._quick_stop_velocity())
        return DriveCommand(True, mode, self._stop_value())  # halt, quick stop, fault reaction

    def _stop_value(self) -> float:
        return self._hold if self.mode is Mode.CSP else 0.0

    def _target_reached(self) -> bool:
        od = self.od
        if self.sm.state is not S.OPERATION_ENABLED:
            return False
        if int(od.read(0x6040)) & CW_HALT:
            return self._standstill()
        if not self._follows:
            return False
        if self.mode is Mode.CSV:
            return abs(float(od.read(0x606C)) - float(od.read(0x60FF))) <= float(od.read(0x606D))
        if self.mode is Mode.CST:
            return abs(float(od.read(0x6077)) - float(od.read(0x6071))) <= float(od.read(0x2010))
        return abs(float(od.read(0x6064)) - float(od.read(0x607A))) <= float(od.read(0x6067))

    def statusword(self) -> int:
        """0x6041 now. Warning (bit 7): the last setpoint belonged to another mode, or the
        last TPDO had to saturate a value."""
        st = self.sm.state
        sw = state_bits(st) | SW_REMOTE
        if self.voltage_present:
            sw |= SW_VOLTAGE_ENABLED
        if self._wrong_mode or self._saturated:
            sw |= SW_WARNING
        if self._target_reached():
            sw |= SW_TARGET_REACHED
        if self._clipped and st is S.OPERATION_ENABLED:
            sw |= SW_INTERNAL_LIMIT
        if st is S.OPERATION_ENABLED and self._follows:
            sw |= SW_FOLLOWS_COMMAND
        self.od.set(0x6041, 0, sw)
        return sw

    def produce_tpdo(self) -> bytes | None:
        """TPDO1 payload from the present statusword and actual values; values beyond the
        DBC range are sent saturated (counted, warning bit on the next TPDO)."""
        if self.nmt_state is not NMTState.OPERATIONAL:
            return None
        values: dict[str, float] = {"Statusword": self.statusword()}
        saturated = False
        for name, idx, lo, hi in self._tpdo_actuals:
            v = float(self.od.read(idx))
            c = min(max(v, lo), hi)
            saturated |= c != v
            values[name] = c
        if saturated:
            self.counters["tpdo_saturated"] += 1
        self._saturated = saturated
        return self.tpdo_codec.encode(values)  # clipped to the DBC range above

    def decode_tpdo(self, data: bytes) -> dict[str, float]:
        """The TPDO1 values as the host reads them (scaled, no value names)."""
        return self.tpdo_codec.decode(bytes(data))

    # -- snapshots ---------------------------------------------------------------------
    # Fixed at construction (the database and its messages are shared, never copied).
    _STATIC = frozenset({"drive", "kind", "node_id", "db", "rpdo1", "rpdo2", "tpdo1", "emcy", "heartbeat_msg",
                         "rpdo_codecs", "tpdo_codec", "_tpdo_actuals",
                         "sm", "od"})

    def snapshot(self) -> tuple:
        """The node's complete dynamic state (for a co-simulation rollback). The object
        dictionary keeps its entries and hooks; only its values are taken."""
        dyn = copy.deepcopy({k: v for k, v in vars(self).items() if k not in self._STATIC})
        return dyn, dict(vars(self.sm)), self.od.as_dict()

    def restore(self, snap: tuple) -> None:
        """Back to a `snapshot()` of this node (hooks stay bound to this node)."""
        dyn, sm, od = snap
        vars(self).update(copy.deepcopy(dyn))
        vars(self.sm).update(sm)
        for (index, sub), value in od.items():
            self.od.set(index, sub, value)


def drive_nodes(db: can.Database | None = None, nodes: Mapping[str, int] | None = None) -> dict[str, DriveNode]:
    """A DriveNode per drive, sharing one database (built for `nodes` unless given)."""
    db = db if db is not None else dbc.build_database(nodes)
    return {d.name: DriveNode(d, db) for d in drives(nodes)}

