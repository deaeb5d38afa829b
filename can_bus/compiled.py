"""The CAN network's default path in C (c/bus.c): the drive nodes, the host's PDO handling,
the wire and the candump lines of a run without faults, advanced in one call per master
step. The Python nodes stay the reference: both give the same frames, outputs and
reports, byte for byte (tests/test_can_compiled.py).

CanNetwork takes this engine at setup when `CanConfig.engine` is 'compiled' and its
configuration is one the C path carries (`unsupported` says why not otherwise). The C
side reports what the Python objects would have recorded (counters, state changes, EMCY,
heartbeat events, refused frames, modes, NMT states) as events, which `CompiledBus`
applies to those same objects after every call: the reports, checks and snapshots read
one set of objects whichever engine ran. The drives' cyclic dictionary values
(controlword, statusword, targets, actual values) reach the Python dictionaries when
the figures are read (CanNetwork.stats) and when the run ends. The host function runs in
Python: the C side returns at a control cycle that needs it and goes on at the next call.
"""
from __future__ import annotations

import ctypes
import math
from collections import Counter
from collections.abc import Iterator, Mapping
from ctypes import POINTER, c_double, c_int, c_int32, c_int64, c_uint8, c_void_p
from pathlib import Path
from typing import TYPE_CHECKING, Any

import can
import numpy as np

from can_bus import dbc
from can_bus.cia402 import SUPPORTED_MODES, Rx
from can_bus.cia402_words import State
from can_bus.frames import Frame
from can_bus.host_node import HostNode
from can_bus.protocol import NMTState
from cosim.master import kernel
from cosim.master.helper_so import compiled

if TYPE_CHECKING:
    from can_bus.network import CanNetwork

SOURCE = Path(__file__).resolve().parent / "c" / "bus.c"
# floating point as Python does it: no fused multiply-add
FLAGS = ("-O2", "-ffp-contract=off")
DEFINES: tuple[str, ...] = ()   # -D definitions of the build the networks use

# The C side's enumerations (bus.c), in its order.
NODE_COUNTERS = ("bad_length", "out_of_range", "not_for_node", "not_operational", "wrong_mode", "tpdo_saturated",
                 "rpdo_timeout")
HOST_COUNTERS = ("bad_frames", "unknown_frames", "reboots", "heartbeat_lost")
KINDS = ("NMT", "SYNC", "EMCY", "TPDO1", "RPDO1", "RPDO2", "SDO_tx", "SDO_rx", "HEARTBEAT", "other")
STATES = tuple(State)
_RX = {name: Rx[name.upper()] for name in NODE_COUNTERS[:4]}
_KEYWORDS = ("position", "velocity", "torque", "current")
_TPDO_KEYWORD = {"PositionActual": 0, "VelocityActual": 1, "TorqueActual": 2, "CurrentActual": 3}
(EV_NODE_COUNT, EV_NODE_BAD, EV_NODE_STATE, EV_NODE_INVALID, EV_WATCHDOG, EV_HOST_COUNT, EV_HOST_STATE,
 EV_HOST_EMCY, EV_HOST_HEARTBEAT, EV_HOST_SDO_ABORT, EV_NODE_MODE, EV_NODE_NMT) = range(12)
# cbus_node_values: the cyclic entries, integers where the dictionary holds integers
NODE_VALUES = ((0x6040, int), (0x6041, int), (0x60FF, float), (0x6071, float), (0x607A, float), (0x6064, float),
               (0x606C, float), (0x6077, float), (0x6078, float), (0x1001, int), (0x603F, int))
DONE, HOST, FULL = 0, 1, 2
_ERRORS = {-1: "a frame the compiled bus does not serve (an SDO request other than the modes of operation, "
               "or an NMT reset of a node): run it with [can] engine = \"python\"",
           -2: "a queue of the compiled bus overflowed (more frames waiting than it holds)",
           -3: "cannot convert float NaN to integer (a value sent in a PDO is not finite)"}
# The dictionary entries the C path reads (cbus_dictionary), NaN where a drive has none.
DICTIONARY = ((0x6007, 0), (0x605A, 0), (0x1400, 2), (0x1400, 5), (0x1401, 2), (0x1401, 5), (0x606D, 0),
              (0x6067, 0), (0x2010, 0), (0x6085, 0), (0x6072, 0), (0x607F, 0), (0x607D, 1), (0x607D, 2))
EVENT = np.dtype([("t", "<i8"), ("a", "<i8"), ("b", "<i8"), ("kind", "<i4"), ("who", "<i4"), ("len", "<i4"),
                  ("has_t", "<i4"), ("data", "u1", (8,))])

_LIBS: dict[tuple[str, ...], Any] = {}


def library(defines: tuple[str, ...] = ()) -> Any:
    """The compiled bus (built with these -D definitions), or None where no C compiler is
    available."""
    if defines not in _LIBS:
        so = compiled(SOURCE, FLAGS + tuple(f"-D{d}" for d in defines))
        _LIBS[defines] = False if so is None else _bind(ctypes.CDLL(str(so)))
    return _LIBS[defines] or None


def _bind(lib: Any) -> Any:
    p, i64, i32 = c_void_p, c_int64, c_int32
    sigs = {
        "cbus_size": (ctypes.c_size_t, []), "cbus_out_size": (ctypes.c_size_t, []),
        "cbus_init": (None, [p, c_int, c_int, i64, i64, POINTER(i32), i64, i64, i64, c_int, i64, c_double]),
        "cbus_message": (None, [p, c_int, c_int, c_int, c_int, c_int, POINTER(i32), POINTER(c_double)]),
        "cbus_drive": (None, [p, c_int, POINTER(i32), POINTER(c_uint8)]),
        "cbus_dictionary": (None, [p, c_int, POINTER(c_double)]),
        "cbus_sensors": (None, [p, c_int, POINTER(i32), POINTER(i32)]),
        "cbus_boot": (c_int, [p, p, p, p]), "cbus_run": (c_int, [p, p, p, p, i64]),
        "cbus_resume_t": (i64, [p]), "cbus_now": (i64, [p]), "cbus_clear": (None, [p]),
        "cbus_host_setpoints": (None, [p, c_int, POINTER(i32), POINTER(c_double), POINTER(c_double)]),
        "cbus_host_result": (None, [p, POINTER(c_double)]), "cbus_host_counts": (None, [p, POINTER(i64)]),
        "cbus_timestamp_text": (c_int, [c_double, ctypes.c_char_p]),
        "cbus_figures": (None, [p, POINTER(i64)]),
        "cbus_limits": (c_int, [POINTER(i32)]), "cbus_event_size": (ctypes.c_size_t, []),
        "cbus_host_values": (POINTER(c_double), [p]), "cbus_host_setpoint": (POINTER(c_double), [p]),
        "cbus_host_heartbeat_ns": (POINTER(i64), [p]),
        "cbus_out_counts": (POINTER(i32), [p]), "cbus_out_events": (p, [p]), "cbus_out_text": (p, [p]),
        "cbus_out_frames": (None, [p, POINTER(p)]), "cbus_node_values": (None, [p, c_int, POINTER(c_double)]),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)
        fn.restype, fn.argtypes = res, args
    return lib


def _limits(lib: Any) -> dict[str, int]:
    out = (c_int32 * 8)()
    lib.cbus_limits(out)
    return dict(zip(("drives", "buses", "signals", "values", "sensors", "actuals", "out"), out))


def unsupported(net: CanNetwork) -> str | None:
    """Why the network runs on the Python path (None: the compiled one carries it)."""
    cfg = net.config
    reasons = [(cfg.engine == "python", "engine python chosen"), (bool(cfg.faults), "injected faults"),
               (bool(cfg.drops), "dropped frames"), (cfg.transport != "direct", f"the {cfg.transport} transport"),
               (cfg.stuffing != "worst", f"{cfg.stuffing} bit stuffing"),
               (bool(net.host.sdo_plan), "SDO parameter writes"),
               (type(net.host) is not HostNode, f"the host {type(net.host).__name__}")]
    for hit, why in reasons:
        if hit:
            return why
    lib = library(DEFINES)
    if lib is None:
        return "no C compiler"
    lim = _limits(lib)
    fits = [(len(net.links), lim["drives"], "drives"), (len(net.host.values), lim["values"], "host values"),
            (len(net.host.sensors), lim["sensors"], "host sensors"),
            (max(map(len, net._actuals), default=0), lim["actuals"], "actual values of a drive")]
    for n, most, what in fits:
        if n > most:
            return f"{n} {what} (the compiled bus holds {most})"
    for lk in net.links:
        for m in _messages(lk.node):
            if m is not None and (len(m.signals) > lim["signals"] or not _fits_bytes(m)):
                return f"message {m.name}: signals the compiled codec does not lay out"
    return None


def _messages(node: Any) -> tuple[Any, Any, Any, Any]:
    return node.rpdo1, node.rpdo2, node.tpdo1, node.emcy


def _fits_bytes(message: Any) -> bool:
    return all(s.byte_order == "little_endian" and not s.is_float and s.start % 8 == 0 and s.length % 8 == 0
               and s.length <= 64 and s.conversion.offset == 0 for s in message.signals)


def _signals(message: Any) -> list[Any]:
    return sorted(message.signals, key=lambda s: s.start)


def _layout(message: Any) -> tuple[Any, Any, int]:
    """A message for cbus_message: (offset, size, signed) and (scale, lo, hi, min, max)
    per signal in byte order; lo/hi the received range widened by half a bit as
    pdo_codec.Codec.out_of_range has it, min/max the DBC range a sent value saturates to."""
    sigs = _signals(message)
    layout = (c_int32 * (3 * len(sigs)))(*[x for s in sigs for x in (s.start // 8, s.length // 8, int(s.is_signed))])
    ranges: list[float] = []
    for s in sigs:
        lo = -math.inf if s.minimum is None else s.minimum - abs(s.scale) / 2
        hi = math.inf if s.maximum is None else s.maximum + abs(s.scale) / 2
        ranges += [float(s.scale), lo, hi, -math.inf if s.minimum is None else float(s.minimum),
                   math.inf if s.maximum is None else float(s.maximum)]
    return layout, (c_double * len(ranges))(*ranges), len(sigs)


class CompiledBus:
    """The C state of one network run, stepped in place of CanNetwork's Python loop."""

    def __init__(self, net: CanNetwork, start_time_ns: int):
        self.net = net
        self.lib = lib = library(DEFINES)
        self._cap = _limits(lib)["out"]   # frames and events per call
        self.calls = 0                     # C calls so far (more than steps where the out struct filled)
        self._state = ctypes.create_string_buffer(lib.cbus_size())
        self._out = ctypes.create_string_buffer(lib.cbus_out_size())
        self.s, self.o = ctypes.addressof(self._state), ctypes.addressof(self._out)
        if lib.cbus_event_size() != EVENT.itemsize:
            raise RuntimeError("can_bus/c/bus.c and can_bus/compiled.py disagree on the event layout")
        self._u_ptr = net._u.ctypes.data
        self._y_ptr = net._y.ctypes.data
        for a in (net._u, net._y):
            if not (a.flags.c_contiguous and a.dtype == np.float64):
                raise ValueError("the network's buffers must be contiguous float64")
        self._configure(start_time_ns)
        self._views()

    # -- configuration ------------------------------------------------------------------
    def _configure(self, t0: int) -> None:
        net, lib, cfg = self.net, self.lib, self.net.config
        bits = (c_int32 * 9)(*net.wires[0]._bits_dlc)
        lib.cbus_init(self.s, len(net.links), cfg.buses, cfg.bitrate, cfg.latency_ns, bits, net.period_ns,
                      cfg.heartbeat_ns, cfg.heartbeat_consumer_ns, int(cfg.interpolate), t0,
                      float(net.host.restart_accel_rad_s2))
        self._slots = {key: k for k, key in enumerate(net.host.values)}
        for i, lk in enumerate(net.links):
            for which, m in enumerate(_messages(lk.node)):
                if m is not None:
                    layout, ranges, n = _layout(m)
                    lib.cbus_message(self.s, i, which, m.frame_id, m.length, n, layout, ranges)
            ints = self._drive_ints(i, lk)
            request = net.host._download(lk, 0x6060, 0, int(lk.mode))
            lib.cbus_drive(self.s, i, (c_int32 * len(ints))(*ints), (c_uint8 * 8)(*request))
        host = net.host
        lib.cbus_host_setpoints(self.s, len(host._sp_index), (c_int32 * len(host._sp_index))(*host._sp_index.tolist()),
                                (c_double * len(net.links))(*[lk.lo for lk in net.links]),
                                (c_double * len(net.links))(*[lk.hi for lk in net.links]))
        n = len(host.sensors)
        lib.cbus_sensors(self.s, n, (c_int32 * n)(*net._sensor_in.tolist()),
                         (c_int32 * n)(*[self._slots[name] for name in host.sensors]))

    def _drive_ints(self, i: int, lk: Any) -> list[int]:
        net, node = self.net, lk.node
        setpoint = []
        kind = lk.drive.kind
        for m, q in ((node.rpdo1, dbc.SETPOINT.get(kind)), (node.rpdo2, dbc.POSITION_SETPOINT.get(kind))):
            names = [s.name for s in _signals(m)] if m is not None else []
            setpoint += [names.index(q.name), q.od_index] if m is not None and q is not None else [0, 0]
        host_sp = [s.name for s in _signals(lk.rpdo)].index(lk.setpoint_signal)
        tpdo = [s.name for s in _signals(node.tpdo1)]
        actuals = [x for kw, j in net._actuals[i] for x in (_KEYWORDS.index(kw), j)]
        feedback = [x for sig, key, _u, kw in lk.feedback for x in (tpdo.index(sig), self._slots[key],
                                                                    int(kw == "position"))]
        objects = [-1 if name == "Statusword" else _TPDO_KEYWORD[name] for name in tpdo]
        supported = sum(1 << (int(m) - 1) for m in SUPPORTED_MODES[lk.drive.kind])
        return [lk.drive.node_id, lk.bus, int(lk.mode), int(node.od.read(0x6061)), supported,
                int(lk.position_mode), int(net.host._commanded[i]), *setpoint, host_sp, net._pos_in[i],
                self._slots[f"{lk.fmu}.statusword"], len(net._actuals[i]), len(lk.feedback), *actuals, *feedback,
                *objects]

    def dictionary(self) -> None:
        """The drives' dictionary entries the C path reads, as the Python dictionaries hold
        them now (the FMUs' gains and limits copied in at the first step)."""
        for i, lk in enumerate(self.net.links):
            od = lk.node.od
            v = [float(od.read(*key)) if key in od else math.nan for key in DICTIONARY]
            self.lib.cbus_dictionary(self.s, i, (c_double * len(v))(*v))

    def _views(self) -> None:
        """numpy views of the C arrays the Python side reads or writes in place."""
        lib, net, n = self.lib, self.net, len(self.net.links)
        self._counts = np.ctypeslib.as_array(lib.cbus_out_counts(self.o), shape=(4,))
        cap = self._cap
        self._events = np.frombuffer(memoryview((ctypes.c_char * (EVENT.itemsize * (cap + 1))).from_address(
            lib.cbus_out_events(self.o))), dtype=EVENT)
        self._text_at = lib.cbus_out_text(self.o)
        ptrs = (c_void_p * 5)()
        lib.cbus_out_frames(self.o, ptrs)
        frame = lambda k, typ, shape: np.ctypeslib.as_array(ctypes.cast(c_void_p(ptrs[k]), POINTER(typ)),  # noqa: E731
                                                            shape=shape)
        self._frames = (frame(0, c_int64, (cap,)), frame(1, c_int32, (cap,)), frame(2, c_int32, (cap,)),
                        frame(3, c_int32, (cap,)), frame(4, c_uint8, (cap, 8)))
        values = np.ctypeslib.as_array(lib.cbus_host_values(self.s), shape=(len(self._slots),))
        host = net.host
        host.view = _Values(self._slots, values)
        host.setpoint = np.ctypeslib.as_array(lib.cbus_host_setpoint(self.s), shape=(n,))
        host.heartbeat_ns = np.ctypeslib.as_array(lib.cbus_host_heartbeat_ns(self.s), shape=(n,))

    # -- running ------------------------------------------------------------------------
    def boot(self) -> None:
        self._check(self.lib.cbus_boot(self.s, self.o, self._u_ptr, self._y_ptr))
        self.drain()

    def step(self, end_ns: int) -> None:
        lib, s, o, u, y = self.lib, self.s, self.o, self._u_ptr, self._y_ptr
        while True:
            rc = lib.cbus_run(s, o, u, y, end_ns)
            self.calls += 1
            self.drain()
            if rc == DONE:
                return
            if rc == HOST:
                self.run_host()
            elif rc != FULL:
                self._check(rc)

    def run_host(self) -> None:
        """The host function at the control cycle the C side stopped at (CBUS_HOST)."""
        self.net.host._run_function(int(self.lib.cbus_resume_t(self.s)))

    @staticmethod
    def _check(rc: int) -> None:
        if rc < 0:
            raise bus_error(rc)

    def drain(self) -> None:
        """The frames, log lines and events the C side holds, to Python's objects; then
        its out struct is empty."""
        n_frames, n_events, n_text, _err = (int(x) for x in self._counts)
        if not (n_frames or n_events):
            return
        try:
            if n_events:
                self._apply(self._events[:n_events].copy())
            if n_frames:
                lines = ctypes.string_at(self._text_at, n_text).decode("ascii")
                self.net.traffic.record_lines(lines, lambda: self._messages(n_frames))
        finally:
            self.lib.cbus_clear(self.o)

    def _messages(self, n: int) -> list[can.Message]:
        t, bus, fid, length, data = self._frames
        return [Frame(timestamp=int(t[k]) / 1e9, arbitration_id=int(fid[k]), is_extended_id=False,
                      data=bytes(data[k, :length[k]]), channel=int(bus[k])) for k in range(n)]

    def _apply(self, events: np.ndarray) -> None:
        """What the C side did, recorded on the Python objects the reports read."""
        links, host = self.net.links, self.net.host
        for t, a, b, kind, who, length, has_t, data in events.tolist():
            if kind == EV_HOST_COUNT:
                host.counters[HOST_COUNTERS[a]] += 1
            elif kind in _HOST_EVENTS:
                _host_event(host, who, links[who].fmu, kind, t, a, b)
            else:
                _node_event(links[who].node, kind, t if has_t else None, a, b, bytes(data[:length]))

    # -- reports and snapshots ----------------------------------------------------------
    def pull(self) -> None:
        """The wire's figures into the network's report objects, the drives' cyclic
        values into their Python dictionaries."""
        net = self.net
        values = (c_double * len(NODE_VALUES))()
        for i, lk in enumerate(net.links):
            self.lib.cbus_node_values(self.s, i, values)
            for (index, kind), v in zip(NODE_VALUES, values):
                if (index, 0) in lk.node.od:
                    lk.node.od.set(index, 0, kind(v))
        fig = (c_int64 * (5 + 2 * len(KINDS)))()
        self.lib.cbus_figures(self.s, fig)
        for w in net.wires:
            w.frames, w.bits = fig[2 * w.index], fig[2 * w.index + 1]
        net._unknown = fig[4]
        counts, worst = fig[5:5 + len(KINDS)], fig[5 + len(KINDS):]
        net.traffic.kinds = Counter({k: c for k, c in zip(KINDS, counts) if c})
        net._worst_latency = {k: w for k, w in zip(KINDS, worst) if w >= 0}

    def kernel_stage(self) -> _KernelStage:
        return _KernelStage(self)

    def snapshot(self) -> bytes:
        return self._state.raw

    def restore(self, snap: bytes) -> None:
        ctypes.memmove(self._state, snap, len(snap))


class _KernelStage(kernel.Stage):
    """The compiled bus in the stepping kernel: cbus_run once per step (more where the
    host function is due or the out struct fills). A host function with a C version
    (`kernel_host(slots, n_results)`, the gait's) runs inside the kernel; else Python runs it."""

    kind = kernel.BUS

    def __init__(self, bus: CompiledBus):
        self.bus = bus
        lib = bus.lib
        ctx = self.ctx = kernel.BusContext(ctypes.cast(lib.cbus_run, c_void_p).value, bus.s, bus.o, 0)
        self._function: Any = bus.net.host.function
        offer = getattr(self._function, "kernel_host", None)
        self._host = offer(bus._slots, len(bus.net.host._sp_index)) if offer is not None else None
        if self._host is not None:
            self._results = np.zeros(len(bus.net.host._sp_index))
            ctx.host, ctx.host_ctx = self._host[0], ctypes.addressof(self._host[1])
            address = lambda f: ctypes.cast(f, c_void_p).value  # noqa: E731
            ctx.resume_t, ctx.result = address(lib.cbus_resume_t), address(lib.cbus_host_result)
            ctx.values, ctx.results = address(lib.cbus_host_values(bus.s)), self._results.ctypes.data

    def push(self) -> None:
        if self._host is not None:
            self._function.kernel_push(self._host[1])

    def pull(self) -> None:
        bus = self.bus
        bus.calls += self.ctx.calls
        self.ctx.calls = 0
        bus.net._now = int(bus.lib.cbus_now(bus.s))
        bus.drain()
        if self._host is not None:
            host = bus.net.host
            self._function.kernel_pull(self._host[1])
            counts = (c_int64 * 3)()
            bus.lib.cbus_host_counts(bus.s, counts)
            host.calls += counts[0]
            for name, n in zip(("setpoint_not_finite", "setpoint_clipped"), counts[1:]):
                if n:
                    host.counters[name] += n

    def handle(self, code: int, t_ns: int, end_ns: int) -> None:
        if code == kernel.BUS_HOST:
            self.bus.run_host()
        elif code != kernel.BUS_FULL:   # drained by pull
            super().handle(code, t_ns, end_ns)

    def failure(self, k: Any) -> Exception:
        return bus_error(k.failed_status)


def bus_error(rc: int) -> Exception:
    """What a negative return of the C side means, as the Python nodes would raise it."""
    return (ValueError if rc == -3 else RuntimeError)(_ERRORS.get(rc, f"compiled bus error {rc}"))


_HOST_EVENTS = frozenset({EV_HOST_STATE, EV_HOST_EMCY, EV_HOST_HEARTBEAT, EV_HOST_SDO_ABORT})


def _node_event(node: Any, kind: int, t: int | None, a: int, b: int, data: bytes) -> None:
    """An event of a drive on its Python DriveNode (t None: the node had no clock yet)."""
    if kind == EV_NODE_COUNT:
        node.counters[NODE_COUNTERS[a]] += 1
    elif kind == EV_NODE_BAD:
        counter = NODE_COUNTERS[a]
        node.counters[counter] += 1
        node.bad_log.append((t, b, data.hex(), _RX[counter].value))
    elif kind == EV_NODE_STATE:
        node.sm.state = STATES[a]
    elif kind == EV_NODE_INVALID:
        node.sm.invalid_commands += 1
    elif kind == EV_WATCHDOG:
        node.watchdog_trips.append(t)
    elif kind == EV_NODE_MODE:
        node.od.set(0x6060, 0, a)
        node.od.set(0x6061, 0, a)
    elif kind == EV_NODE_NMT:
        node.nmt_state = None if a < 0 else NMTState(a)


def _host_event(host: HostNode, i: int, fmu: str, kind: int, t: int, a: int, b: int) -> None:
    """An event of the host about drive i, on the Python HostNode."""
    if kind == EV_HOST_STATE:
        host.state[i] = STATES[a] if a >= 0 else None
        host.state_log.append((t, fmu, host.state[i]))
    elif kind == EV_HOST_EMCY:
        host.emcy.append((t, fmu, a))
    elif kind == EV_HOST_HEARTBEAT:
        host.heartbeat_events.append((t, fmu, "resumed" if a else "lost"))
    elif kind == EV_HOST_SDO_ABORT:
        host.sdo_aborts.append((t, fmu, a, b))


class _Values(Mapping):
    """What the host knows, as the host function reads it: a read-only mapping over the
    compiled host's values ('<fmu>.<output>', '<fmu>.statusword', the sensors)."""

    __slots__ = ("_slots", "_values")

    def __init__(self, slots: dict[str, int], values: np.ndarray):
        self._slots, self._values = slots, values

    def __getitem__(self, key: str) -> float:
        return float(self._values[self._slots[key]])

    def __contains__(self, key: object) -> bool:
        return key in self._slots

    def __iter__(self) -> Iterator[str]:
        return iter(self._slots)

    def __len__(self) -> int:
        return len(self._slots)
