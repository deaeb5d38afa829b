"""The CAN network as one co-simulation component: every setpoint and every feedback value
crosses the bus as a real CAN frame (a python-can message), in simulation time.

Inside: a CiA 402 DriveNode per drive, the HostNode (the host controller as a bus node),
one or two buses. `can_bus.wire` decides when each frame is on the wire and when it
reaches its receivers: arbitration by identifier, worst-case-stuffed bit length, optional
fixed latency, deterministic losses. Every frame is a python-can message stamped with its
simulated end of frame, which the logs (python-can's writers) record. The network advances
from frame event to frame event, not by a fixed tick.

Transport (CanConfig.transport): 'direct' hands each frame from the wire to its receivers;
'virtual' sends it through a python-can virtual channel per bus (one Bus object for the
host side, one for the drives side, polled with recv(timeout=0) at once: no Notifier, no
threads, no wall clock). Both give the same frames, bit for bit (tests/test_can_network.py);
'virtual' shows the frames crossing python-can's own bus and costs a copy and two queue
operations per frame.

Engine (CanConfig.engine): this module's Python loop over the Python nodes is the
reference; 'compiled' (the default) steps a run it can carry on the same nodes written in
C (can_bus.compiled), with the same frames, outputs and reports, byte for byte.
`engine` says which one a set-up network runs and why.

Cyclic synchronous operation: every control period the host sends SYNC and its RPDOs; a
drive takes an RPDO into effect at the next SYNC it receives, and answers each SYNC with
its TPDO sampled from the actual values the master gave at the start of that step. So a
setpoint the host computes at t reaches the drive's output at t + period + the SYNC's
time on the wire (at the next master step boundary).

Ports. Outputs: per drive its FMU setpoint input ('drive_M1L.w_ref', 'sea_M1H1.q_ref',
'roll_M1.phi_ref'; the unit of that input), which the master connects to the FMU, and
'enabled.<fmu>' (1 in Operation enabled). A drive that is not energised outputs 0 in the
velocity and torque modes and, in position mode, its measured position (the FMUs have no
enable input; a position loop at its own position exerts no torque). Inputs: per drive the
actual values its TPDO carries ('drive_M1L.w_out', '.tau_out', '.i'; 'sea_M1H1.q',
'.tau_spring', '.i'; 'roll_M1.phi', '.tau_out', '.i'), the velocity it uses internally
('sea_M1H1.dq', 'roll_M1.w'; not on the bus), and the host's sensors ('robot.ref.s'):
values the host reads directly, not over the bus (its own odometry / IMU).
"""
from __future__ import annotations

import itertools
import math
import warnings
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import can
import numpy as np

from can_bus import busload, compiled, dbc, sdo
from can_bus.busload import BusOverload, ConfigError
from can_bus.cia402 import DriveNode, Mode
from can_bus.cia402_words import State
from can_bus.drives import drives
from can_bus.faults import Fault, FaultPolicy
from can_bus.host_node import HostNode
from can_bus.layout import DEFAULT_MODES, DriveLink
from can_bus.parameters import ParameterAccess, ParameterBridge, SdoWrite, resolve_sdo_writes
from can_bus.protocol import HEARTBEAT_BASE, NMT_ID, RPDO1_BASE, RPDO2_BASE, SYNC_ID, NMTState
from cosim.master.component import Component, Port, as_port

__all__ = ["CanConfig", "CanNetwork", "BusLoadWarning", "BusOverload", "Drop", "Fault", "frame_kind"]

from can_bus.frames import Frame, frame_kind  # noqa: E402  (re-exported)
from can_bus.network_config import ENGINES, TRANSPORTS, BusLoadWarning, CanConfig  # noqa: E402  (re-exported)
from can_bus.traffic import TrafficLog  # noqa: E402
from can_bus.wire import Drop, DropPolicy, Wire  # noqa: E402  (re-exported)

_BAD = ("bad_length", "out_of_range", "not_for_node")  # DriveNode counters of frames it refused


_channels = itertools.count()


class CanNetwork(Component):
    """The drives' CAN network with the host controller on it, as one master component.

    host: the host function (the gait), called host(t_ns, received) -> setpoints, or a
    cosim.master.HostController (its function and inputs are taken; its period, if any,
    must be the control period). setpoints: the '<fmu>.<input>' names the function's
    values go to, in order (default: the HostController's inputs). sensors: host-sensor
    inputs (Port, (name, unit) or name), read by the host directly. input_start: start
    values of inputs (e.g. the roll angles before the first exchange). step_ns: the
    master's step, to check the control period against (else checked at the first step).
    Raises busload.BusOverload (with .suggested_rate) above 100 % bus load; warns
    (BusLoadWarning) above 70 %."""

    def __init__(self, config: CanConfig | None = None, host: Any = None, setpoints: Sequence[str] | None = None,
                 sensors: Sequence[Any] = (), *, name: str = "can", input_start: Mapping[str, float] | None = None,
                 step_ns: int | None = None, parameter_access: ParameterAccess | None = None,
                 sdo_writes: Sequence[SdoWrite] = ()):
        cfg = config if config is not None else CanConfig()
        self.config = cfg
        self.period_ns = cfg.period_ns
        bcfg = cfg.bus_config()
        self._check_config(bcfg, step_ns)
        function, setpoints = self._host_function(host, setpoints)
        self.db = dbc.build_database(cfg.nodes)
        bus_index = {d.name: b for b, ds in enumerate(bcfg.drives_per_bus()) for d in ds}
        self.links: list[DriveLink] = []
        for d in drives(cfg.nodes):
            mode = Mode(cfg.modes.get(d.kind, DEFAULT_MODES[d.kind]))
            self.links.append(DriveLink(d, bus_index[d.name], mode, DriveNode(d, self.db)))
        sensor_ports = [as_port(s) for s in sensors]
        self.host = HostNode(function, setpoints, self.links, [p.name for p in sensor_ports], cfg.buses)
        self.host.heartbeat_consumer_ns = cfg.heartbeat_consumer_ns
        self.host.sdo_plan = resolve_sdo_writes(sdo_writes, self.links)  # raises SdoSpecError
        self._param_access = parameter_access
        self.params = ParameterBridge([], None)   # bound to the drive nodes in setup()
        ins, outs = self._ports(sensor_ports, dict(input_start or {}))
        super().__init__(name, ins, outs)
        self._index_inputs(ins, sensor_ports)
        self._route_drive_frames()
        self._u = np.array([p.start for p in ins], dtype=float)
        self._y = np.zeros(2 * len(self.links))
        self._uid = next(_channels)
        self._host_bus: list[can.BusABC] = []
        self._drive_bus: list[can.BusABC] = []
        self.wires = [Wire(b, cfg.bitrate, cfg.latency_ns, cfg.stuffing) for b in range(cfg.buses)]
        self.drop_policy = DropPolicy(cfg.drops, cfg.seed) if cfg.drops else None
        self.faults = (FaultPolicy(cfg.faults, self.db, {lk.drive.name: i for i, lk in enumerate(self.links)},
                                   cfg.buses, cfg.seed) if cfg.faults else None)
        self.traffic = TrafficLog()
        self.lost: list[tuple[int, int, int]] = []  # (t ns, bus, identifier)
        self._t0 = self._now = 0
        self._ready = False
        self._engine: compiled.CompiledBus | None = None
        self.engine_reason = compiled.unsupported(self)   # again at setup: the host may be replaced

    # -- construction -------------------------------------------------------------------
    def _check_config(self, bcfg: busload.BusConfig, step_ns: int | None) -> None:
        """The configuration's ranges, the control period against the master step, and
        the predicted bus load (BusOverload above 100 %, a warning above 70 %)."""
        cfg = self.config
        if step_ns is not None and self.period_ns % step_ns:
            raise ConfigError(f"control period {self.period_ns} ns is not a multiple of the master step {step_ns} ns")
        if cfg.transport not in TRANSPORTS:
            raise ConfigError(f"transport {cfg.transport!r}: one of {', '.join(TRANSPORTS)}")
        if cfg.engine not in ENGINES:
            raise ConfigError(f"engine {cfg.engine!r}: one of {', '.join(ENGINES)}")
        if cfg.latency_s < 0 or cfg.heartbeat_s < 0:
            raise ConfigError("latency_s and heartbeat_s must be >= 0")
        if cfg.rpdo_timeout_ns < 0 or cfg.rpdo_timeout_ns > 0xFFFF * 1_000_000 or cfg.heartbeat_consumer_ns < 0:
            raise ConfigError("rpdo_timeout_s must be in [0, 65.535] s and heartbeat_consumer_s >= 0")
        self.predicted = busload.bus_loads(bcfg)
        self.warnings = busload.check(self.predicted)  # raises BusOverload above 100 %
        for w in self.warnings:
            warnings.warn(w, BusLoadWarning, stacklevel=3)   # at the caller of CanNetwork()

    def _host_function(self, host: Any, setpoints: Sequence[str] | None) -> tuple[Any, list[str]]:
        """The host's function and the setpoints it writes (a HostController's inputs by default)."""
        function, host_inputs = host, None
        if host is not None and hasattr(host, "function") and hasattr(host, "inputs"):  # a HostController
            function, host_inputs = host.function, list(host.inputs)
            if getattr(host, "period_ns", None) not in (None, self.period_ns):
                raise ConfigError(f"the host runs every {host.period_ns} ns, the bus's control period is "
                                  f"{self.period_ns} ns")
        return (function if function is not None else _hold), list(setpoints if setpoints is not None
                                                                  else host_inputs or [])

    def _ports(self, sensor_ports: list[Port], start: dict[str, float]) -> tuple[list[Port], list[Port]]:
        """Inputs: every drive's actual values (sent or only read), then the host's
        sensors; outputs: the setpoints the drives apply and their enabled flags."""
        ins: list[Port] = []
        for lk in self.links:
            for _sig, key, unit, _kw in lk.feedback:
                ins.append(Port(key, unit, start.pop(key, 0.0), f"{lk.fmu}: actual value, sent in its TPDO"))
            for key, unit, _kw in lk.internal:
                ins.append(Port(key, unit, start.pop(key, 0.0), f"{lk.fmu}: read by the drive, not sent"))
        for p in sensor_ports:
            ins.append(Port(p.name, p.unit, start.pop(p.name, p.start),
                            p.description or "host sensor: read by the host directly, not over the bus"))
        if start:
            raise ConfigError(f"input_start names no input: {sorted(start)}")
        names = [p.name for p in ins]
        if len(set(names)) != len(names):
            raise ConfigError(f"duplicate input names: {sorted({n for n in names if names.count(n) > 1})}")
        outs = [Port(lk.setpoint_port, lk.setpoint_unit, 0.0, f"{lk.fmu}: setpoint the drive applies")
                for lk in self.links]
        outs += [Port(f"enabled.{lk.fmu}", "", 0.0, f"{lk.fmu}: 1 in Operation enabled") for lk in self.links]
        return ins, outs

    def _index_inputs(self, ins: list[Port], sensor_ports: list[Port]) -> None:
        index = {p.name: i for i, p in enumerate(ins)}
        # per drive: (keyword, input index) of every actual value it reads at SYNC
        self._actuals = [tuple((kw, index[key]) for _s, key, _u, kw in lk.feedback)
                         + tuple((kw, index[key]) for key, _u, kw in lk.internal) for lk in self.links]
        self._pos_in = [next((j for kw, j in a if kw == "position"), -1) for a in self._actuals]
        self._sensor_in = np.array([index[p.name] for p in sensor_ports], dtype=np.intp)

    def _route_drive_frames(self) -> None:
        """The frames the drives' side takes: bus -> identifier -> drive indices."""
        self._drive_rx: list[dict[int, tuple[int, ...]]] = [{} for _ in range(self.config.buses)]
        for b in range(self.config.buses):
            on_bus = tuple(i for i, lk in enumerate(self.links) if lk.bus == b)
            self._drive_rx[b][NMT_ID] = on_bus
            self._drive_rx[b][SYNC_ID] = on_bus
            for i in on_bus:
                nid = self.links[i].drive.node_id
                for fid in (RPDO1_BASE + nid, RPDO2_BASE + nid, sdo.SDO_RX_BASE + nid):
                    self._drive_rx[b][fid] = (i,)

    # -- life cycle ---------------------------------------------------------------------
    def bind(self, inputs: np.ndarray, outputs: np.ndarray) -> None:
        # the master's buffers: set_inputs then costs nothing and outputs are written in place
        self._u, self._y = inputs, outputs

    def _open(self) -> None:
        if self._host_bus or self.config.transport != "virtual":
            return
        for b in range(self.config.buses):
            ch = f"cocrip-can-{self._uid}-bus{b}"
            # preserve_timestamps: the frames keep their simulated time, not the wall clock
            self._host_bus.append(can.Bus(interface="virtual", channel=ch, receive_own_messages=False,
                                          preserve_timestamps=True))
            self._drive_bus.append(can.Bus(interface="virtual", channel=ch, receive_own_messages=False,
                                           preserve_timestamps=True))

    def _shutdown(self) -> None:
        for bus in self._host_bus + self._drive_bus:
            bus.shutdown()
        self._host_bus, self._drive_bus = [], []

    def setup(self, start_time_ns: int) -> None:
        self._open()
        self._t0 = self._now = start_time_ns
        for lk in self.links:
            lk.node = DriveNode(lk.drive, self.db)
            # the drive's stored configuration matches the network's heartbeat and rate
            lk.node.od.set(0x1017, 0, int(round(self.config.heartbeat_s * 1000)))
            for comm in (0x1400, 0x1401):
                if (comm, 5) in lk.node.od:
                    lk.node.od.set(comm, 5, self.config.rpdo_timeout_ns / 1e6)
        self.host.reset()
        for w in self.wires:
            w.reset()
        if self.drop_policy is not None:
            self.drop_policy.reset()
        if self.faults is not None:
            self.faults.reset()
        self.traffic.clear()
        self.lost.clear()
        self.suppressed = 0  # frames a silent node or a bus-off kept off the wire
        self._corrupt_seq: set[int] = set()
        # per corrupted frame delivered to a receiver: (t ns, id, receiver, detectable, rejected)
        self.corrupt_deliveries: list[tuple[int, int, str, bool, bool]] = []
        self._seq = 0
        self._worst_latency: dict[str, int] = {}
        self._unknown = 0
        self._next_cycle = start_time_ns
        self._next_hb = start_time_ns + self.config.heartbeat_ns if self.config.heartbeat_ns else None
        self._dirty = set(range(len(self.links)))  # drives whose output is to be worked out again
        self._hold = np.zeros(len(self.links), dtype=bool)  # not energised, position mode
        self._held: list[int] = []                          # ... their indices
        # interpolation (config.interpolate): per drive the ramp from _from to _to that
        # started at _t_from (ns); the output follows it for one control period
        n = len(self.links)
        self._from, self._to, self._t_from = np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.int64)
        self._checked_step = False
        # the FMUs' gains and limits behind the drives' dictionaries (read at the first step,
        # when every FMU is initialized)
        self.params = ParameterBridge(self.links, self._param_access)
        self._params_read = False
        self.engine_reason = compiled.unsupported(self)
        self._engine = compiled.CompiledBus(self, start_time_ns) if self.engine_reason is None else None
        if self._engine is not None:
            self._engine.boot()
            return
        for i, lk in enumerate(self.links):
            lk.node.boot()
            self._flush(i, start_time_ns)
        self._outputs()

    def terminate(self) -> None:
        if self._engine is not None:
            self._engine.pull()
        self._shutdown()

    def close(self) -> None:
        self._shutdown()

    def __del__(self) -> None:
        try:
            self._shutdown()
        except Exception:
            pass

    # -- stepping -----------------------------------------------------------------------
    def set_inputs(self, values: np.ndarray) -> None:
        if values is not self._u:
            self._u[:] = values

    def get_outputs(self) -> np.ndarray:
        return self._y

    def step(self, t_ns: int, h_ns: int) -> None:
        if not self._checked_step:
            if self.period_ns % h_ns:
                raise ConfigError(f"control period {self.period_ns} ns is not a multiple of the master step {h_ns} ns")
            self._checked_step = True
        if not self._params_read:
            self.params.refresh()
            self._params_read = True
            if self._engine is not None:
                self._engine.dictionary()
        end = t_ns + h_ns
        if self._engine is not None:
            self._engine.step(end)
            self._now = end
            return
        wires = self.wires
        while True:
            T = self._next_cycle
            if self._next_hb is not None and self._next_hb < T:
                T = self._next_hb
            hf = self.host.next_frame_ns  # a replay host's next recorded frame (else None)
            if hf is not None and hf < T:
                T = hf
            for w in wires:
                if w.end_ns is not None and w.end_ns < T:
                    T = w.end_ns
                if w.inflight and w.inflight[0][0] < T:
                    T = w.inflight[0][0]
            if T >= end:
                break
            self._event(T)
        self._now = end
        self._outputs()

    def kernel_stage(self) -> Any:
        """The network's part in the master's stepping kernel (cosim.master.kernel): the
        compiled engine's, once the first step has read the drives' parameters; else None."""
        if self._engine is None or not (self._checked_step and self._params_read):
            return None
        return self._engine.kernel_stage()

    def _event(self, T: int) -> None:
        """Everything due at T: frames leaving the wire, deliveries, the control cycle,
        heartbeats, then arbitration on idle buses."""
        for w in self.wires:
            if w.end_ns == T:
                self._finish(w, T)
        for w in self.wires:
            inflight = w.inflight
            while inflight and inflight[0][0] <= T:
                self._deliver(w, *inflight.popleft())
        if T == self._next_cycle:
            self._next_cycle += self.period_ns
            # the drives' RPDO watchdogs and the host's heartbeat consumer, on the cycle clock
            for i, lk in enumerate(self.links):
                if lk.node.watchdog(T):
                    self._flush(i, T)
                    self._dirty.add(i)
                elif lk.node.state is State.QUICK_STOP_ACTIVE:
                    self._dirty.add(i)  # the stop ramp runs on the drive's clock, SYNC or not
            self.host.check_heartbeats(T)
            for b, fid, data in self.host.cycle(T, self._u[self._sensor_in]):
                self._queue(b, fid, data, -1, T)
        if T == self.host.next_frame_ns:
            for b, fid, data in self.host.due(T):
                self._queue(b, fid, data, -1, T)
        if T == self._next_hb:
            self._next_hb += self.config.heartbeat_ns
            for i, lk in enumerate(self.links):
                payload = lk.node.heartbeat()
                if payload is not None:
                    self._queue(lk.bus, HEARTBEAT_BASE + lk.drive.node_id, payload, i, T)
        for w in self.wires:
            if w.end_ns is None and w.pending:
                w.start(T)

    def _queue(self, bus: int, frame_id: int, data: bytes, source: int, t_ns: int) -> None:
        f = self.faults
        if f is not None:
            if f.suppressed(bus, source, t_ns):
                self.suppressed += 1
                return
            bad = f.corrupt(bus, frame_id, data, t_ns)
            if bad is not None:
                data = bad
                self._corrupt_seq.add(self._seq)
        self.wires[bus].queue((frame_id, self._seq, data, source, t_ns))
        self._seq += 1

    def _flush(self, i: int, t_ns: int) -> None:
        node = self.links[i].node
        if node.outbox:
            for fid, data in node.outbox:
                self._queue(self.links[i].bus, fid, data, i, t_ns)
            node.outbox.clear()

    def _finish(self, w: Wire, T: int) -> None:
        (fid, seq, data, src, queued), _start, _bits = w.finish()
        dropped = self.drop_policy is not None and self.drop_policy.lost(fid, T)
        if self.faults is not None and self.faults.lost(w.index, fid, T):
            dropped = True
        if dropped:
            w.lost += 1
            self.lost.append((T, w.index, fid))
            self._corrupt_seq.discard(seq)
            return
        msg = Frame(timestamp=T / 1e9, arbitration_id=fid, is_extended_id=False, data=data, channel=w.index)
        if self._host_bus:
            fid, data = self._through_virtual_bus(w.index, msg, src)
        self.traffic.record(msg)
        corrupt = seq in self._corrupt_seq
        if corrupt:
            self._corrupt_seq.discard(seq)
        extra = self.faults.delay_ns(w.index, fid, T) if self.faults is not None else 0
        item = (T + w.latency_ns + extra, fid, data, src, queued, corrupt)
        q = w.inflight
        if not q or q[-1][0] <= item[0]:
            q.append(item)
        else:  # a delayed frame: keep the deliveries in time order (stable for equal times)
            k = len(q)
            while k > 0 and q[k - 1][0] > item[0]:
                k -= 1
            q.insert(k, item)

    def _through_virtual_bus(self, bus: int, msg: can.Message, src: int) -> tuple[int, bytes]:
        tx, rx = ((self._host_bus, self._drive_bus) if src < 0 else (self._drive_bus, self._host_bus))
        tx[bus].send(msg)
        got = rx[bus].recv(timeout=0)  # the virtual bus hands the frame over synchronously
        if got is None or got.arbitration_id != msg.arbitration_id:
            raise RuntimeError(f"bus {bus + 1}: frame 0x{msg.arbitration_id:03X} did not arrive on the virtual bus")
        return got.arbitration_id, bytes(got.data)

    def _deliver(self, w: Wire, t_ns: int, fid: int, data: bytes, src: int, queued: int,
                 corrupt: bool = False) -> None:
        kind = frame_kind(fid)
        lat = t_ns - queued
        if lat > self._worst_latency.get(kind, -1):
            self._worst_latency[kind] = lat
        if corrupt:
            self._deliver_corrupt(w, t_ns, fid, data, src)
            return
        if src >= 0:
            for b, f, d in self.host.receive(fid, data, t_ns):
                self._queue(b, f, d, -1, t_ns)
            return
        targets = self._drive_rx[w.index].get(fid)
        if targets is None:
            self._unknown += 1
            return
        for i in targets:
            node = self.links[i].node
            self._to_drive(i, fid, data, t_ns)
            base = fid & 0x780
            if base in (RPDO1_BASE, RPDO2_BASE) and node.od.read(0x1400 if base == RPDO1_BASE else 0x1401, 2) < 254:
                self._flush(i, t_ns)
                continue  # a synchronous RPDO waits for the SYNC: the command is unchanged
            self._flush(i, t_ns)
            self._dirty.add(i)

    def _deliver_corrupt(self, w: Wire, t_ns: int, fid: int, data: bytes, src: int) -> None:
        """A corrupted frame, delivered as any other, with what each receiver made of it
        (refused: counted as a bad frame, or an SDO request answered with an abort)."""
        detectable = cast(FaultPolicy, self.faults).detectable(fid, data)  # only faults corrupt frames
        if src >= 0:
            before = self.host.counters["bad_frames"] + self.host.counters["unknown_frames"]
            for b, f, d in self.host.receive(fid, data, t_ns):
                self._queue(b, f, d, -1, t_ns)
            rejected = self.host.counters["bad_frames"] + self.host.counters["unknown_frames"] > before
            self.corrupt_deliveries.append((t_ns, fid, "host", detectable, rejected))
            return
        targets = self._drive_rx[w.index].get(fid, ())
        if not targets:
            self._unknown += 1
            self.corrupt_deliveries.append((t_ns, fid, "none", detectable, True))
            return
        for i in targets:
            node = self.links[i].node
            before = sum(node.counters[k] for k in _BAD)
            n_out = len(node.outbox)
            self._to_drive(i, fid, data, t_ns)
            aborted = fid & 0x780 == sdo.SDO_RX_BASE and any(d[:1] == b"\x80" for _f, d in node.outbox[n_out:])
            rejected = aborted or sum(node.counters[k] for k in _BAD) > before
            self.corrupt_deliveries.append((t_ns, fid, self.links[i].fmu, detectable, rejected))
            self._flush(i, t_ns)
            self._dirty.add(i)

    def _to_drive(self, i: int, fid: int, data: bytes, t_ns: int) -> None:
        node = self.links[i].node
        if fid == SYNC_ID:
            node.set_actuals(**{kw: self._u[j] for kw, j in self._actuals[i]})
            node.receive(fid, data, t_ns)
        elif fid & 0x780 == sdo.SDO_RX_BASE:
            self.params.at(t_ns)  # a parameter write reaches the FMU now
            if node.nmt_state in (NMTState.PRE_OPERATIONAL, NMTState.OPERATIONAL):
                node.outbox.append((sdo.SDO_TX_BASE + node.node_id, sdo.serve(node.od, data)))
        else:
            node.receive(fid, data, t_ns)

    def _outputs(self) -> None:
        y, n, u = self._y, len(self.links), self._u
        interp = self.config.interpolate
        for i in sorted(self._dirty):
            lk = self.links[i]
            cmd = lk.node.command()
            # the output is the link's setpoint input: only a drive energised in that mode
            # drives it (before its mode is configured a drive is never energised)
            active = cmd.energised and cmd.mode is lk.mode
            self._hold[i] = not active and lk.position_mode
            target = cmd.setpoint if active else 0.0
            if interp and active:  # ramp from where the output is now to the new target
                self._from[i], self._to[i], self._t_from[i] = y[i], target, self._now
            else:
                y[i] = self._from[i] = self._to[i] = target
            y[n + i] = 1.0 if lk.node.state is State.OPERATION_ENABLED else 0.0
        if self._dirty:
            self._dirty.clear()
            self._held = np.flatnonzero(self._hold).tolist()
        if interp:
            frac = np.clip((self._now - self._t_from) / self.period_ns, 0.0, 1.0)
            ramping = self._from != self._to
            y[:n][ramping] = (self._from + (self._to - self._from) * frac)[ramping]
        for i in self._held:
            j = self._pos_in[i]
            y[i] = u[j] if j >= 0 else 0.0

    # -- rollback -----------------------------------------------------------------------
    def get_state(self, reuse: Any = None) -> Any:
        for b in self._host_bus + self._drive_bus:
            if b.recv(timeout=0) is not None:  # every frame is taken as it is sent
                raise RuntimeError("a frame was left on the virtual bus")
        return {
            "now": self._now, "t0": self._t0, "next_cycle": self._next_cycle, "next_hb": self._next_hb,
            "seq": self._seq, "nodes": [lk.node.snapshot() for lk in self.links], "host": self.host.snapshot(),
            "wires": [w.snapshot() for w in self.wires],
            "drops": self.drop_policy.snapshot() if self.drop_policy is not None else None,
            "faults": self.faults.snapshot() if self.faults is not None else None,
            "suppressed": self.suppressed, "corrupt_seq": set(self._corrupt_seq),
            "corrupt_deliveries": len(self.corrupt_deliveries),
            "log": self.traffic.pin(), "kinds": Counter(self.traffic.kinds), "lost": len(self.lost),
            "latency": dict(self._worst_latency),
            "unknown": self._unknown, "u": self._u.copy(), "y": self._y.copy(), "hold": self._hold.copy(),
            "checked": self._checked_step, "params_read": self._params_read,
            "interp": (self._from.copy(), self._to.copy(), self._t_from.copy()),
            "param_writes": len(self.params.writes),
            "compiled": self._engine.snapshot() if self._engine is not None else None,
        }

    def set_state(self, state: Any) -> None:
        s = state
        self._now, self._t0, self._next_cycle, self._next_hb, self._seq = (
            s["now"], s["t0"], s["next_cycle"], s["next_hb"], s["seq"])
        for lk, snap in zip(self.links, s["nodes"]):
            lk.node.restore(snap)
        self.host.restore(s["host"])
        for w, snap in zip(self.wires, s["wires"]):
            w.restore(snap)
        if self.drop_policy is not None:
            self.drop_policy.restore(s["drops"])
        if self.faults is not None:
            self.faults.restore(s["faults"])
        self.suppressed, self._corrupt_seq = s["suppressed"], set(s["corrupt_seq"])
        del self.corrupt_deliveries[s["corrupt_deliveries"]:]
        self.traffic.restore(s["log"], s["kinds"])
        del self.lost[s["lost"]:]
        self._worst_latency = dict(s["latency"])
        self._unknown = s["unknown"]
        self._u[:] = s["u"]
        self._y[:] = s["y"]
        self._hold[:] = s["hold"]
        self._held = np.flatnonzero(self._hold).tolist()
        self._dirty.clear()
        self._checked_step = s["checked"]
        self._params_read = s["params_read"]
        for dst, src in zip((self._from, self._to, self._t_from), s["interp"]):
            dst[:] = src
        del self.params.writes[s["param_writes"]:]
        if self._engine is not None:
            self._engine.restore(s["compiled"])

    # -- traffic ------------------------------------------------------------------------
    def stream_log(self, *paths: str | Path) -> list[Path]:
        """Write every frame from now on to each path as it crosses the bus instead of
        keeping it (TrafficLog.stream)."""
        return self.traffic.stream(*paths)

    def close_log(self) -> None:
        """End the streamed logs (the frames kept for a rollback go in first)."""
        self.traffic.close()

    def write_log(self, path: str | Path) -> Path:
        """Every frame on the bus(es), by python-can's writer for the extension (TrafficLog.write)."""
        return self.traffic.write(path)

    @property
    def log(self) -> list[can.Message]:
        """The frames in memory (all of them unless streamed)."""
        return self.traffic.frames

    def stats(self) -> dict[str, Any]:
        """Figures of the traffic so far: frames per second, measured and predicted load
        per bus, worst latency (queued to delivered) per frame kind, lost and bad frames."""
        if self._engine is not None:
            self._engine.pull()
        dur = (self._now - self._t0) / 1e9
        per_s = (lambda x: x / dur) if dur > 0 else (lambda x: math.nan)
        buses = []
        kinds = self.traffic.kinds
        for w, pred in zip(self.wires, self.predicted):
            buses.append({"bus": w.index + 1, "drives": list(pred.drives), "frames": w.frames,
                          "frames_per_s": per_s(w.frames), "bits": w.bits,
                          "load": per_s(w.bits) / w.bitrate, "load_predicted": pred.utilization_worst,
                          "lost_frames": w.lost})
        drive_counters: dict[str, dict[str, int]] = {}
        invalid = 0
        for lk in self.links:
            c = dict(lk.node.counters)
            if lk.node.sm.invalid_commands:
                c["invalid_commands"] = lk.node.sm.invalid_commands
                invalid += lk.node.sm.invalid_commands
            if c:
                drive_counters[lk.fmu] = c
        hb = self.config.heartbeat_ns
        late = [lk.fmu for lk, t in zip(self.links, self.host.heartbeat_ns.tolist())
                if hb and (t < 0 or self._now - t > 2 * hb)]
        lost_by_id = Counter(f"0x{fid:03X}" for _t, _b, fid in self.lost)
        return {
            "duration_s": dur,
            "frames": sum(w.frames for w in self.wires),
            "frames_per_s": per_s(sum(w.frames for w in self.wires)),
            "frames_by_kind": dict(sorted(kinds.items())),
            "buses": buses,
            "worst_latency_s": max(self._worst_latency.values(), default=0) / 1e9,
            "worst_latency_by_kind_s": {k: v / 1e9 for k, v in sorted(self._worst_latency.items())},
            "lost_frames": len(self.lost),
            "lost_by_id": dict(sorted(lost_by_id.items())),
            "bad_frames": sum(lk.node.counters[k] for lk in self.links for k in _BAD)
                          + self.host.counters["bad_frames"] + self._unknown + self.host.counters["unknown_frames"],
            "drive_counters": drive_counters,
            "host_counters": dict(self.host.counters),
            "emcy": len(self.host.emcy),
            "sdo_aborts": len(self.host.sdo_aborts),
            "heartbeat_missing": late,
            "enabled": [lk.fmu for lk in self.links if lk.node.state is State.OPERATION_ENABLED],
            "rpdo_timeout_s": self.config.rpdo_timeout_ns / 1e9,
            "heartbeat_consumer_s": self.config.heartbeat_consumer_ns / 1e9,
            "watchdog_trips": {lk.fmu: [t / 1e9 for t in lk.node.watchdog_trips]
                               for lk in self.links if lk.node.watchdog_trips},
            "heartbeat_events": [{"t_s": t / 1e9, "drive": fmu, "event": ev}
                                 for t, fmu, ev in self.host.heartbeat_events],
            "emcy_frames": [{"t_s": t / 1e9, "drive": fmu, "code": f"0x{code:04X}"}
                            for t, fmu, code in self.host.emcy[:100]],
            "bad_frame_log": {lk.fmu: [{"t_s": None if t is None else t / 1e9, "id": f"0x{fid:03X}", "data": d,
                                        "reason": why} for t, fid, d, why in lk.node.bad_log]
                              for lk in self.links if lk.node.bad_log},
            "parameter_writes": [{"t_s": w.t_ns / 1e9, "drive": w.fmu, "object": f"0x{w.index:04X}:{w.sub}",
                                  "fmu_variable": w.fmu_var, "value": w.value} for w in self.params.writes],
            "sdo_writes": [dict(r) for r in self.host.sdo_results],
            **({"faults": self.fault_report()} if self.faults is not None else {}),
        }

    def fault_report(self) -> dict[str, Any]:
        """What the injected faults did: per fault the frames affected, frames kept off the
        wire, and per corrupted frame delivered whether its receiver refused it."""
        faults = self.faults
        if faults is None:
            raise AttributeError("fault_report: the network has no faults")
        deliveries = self.corrupt_deliveries
        must = [d for d in deliveries if d[3]]
        return {
            "faults": faults.report(),
            "suppressed_frames": self.suppressed,
            "corrupted_frames": len(faults.corrupted),
            "corrupt_deliveries": len(deliveries),
            "corrupt_detectable": len(must),
            "corrupt_detectable_rejected": sum(1 for d in must if d[4]),
            "corrupt_undetectable_applied": sum(1 for d in deliveries if not d[3] and not d[4]),
            "corrupted": [{"t_s": c["t_ns"] / 1e9, "id": f"0x{c['id']:03X}", "sent": c["sent"],
                           "corrupted": c["corrupted"], "detectable": c["detectable"]}
                          for c in faults.corrupted[:50]],
        }

    @property
    def engine(self) -> str:
        """Which path steps the network: 'compiled', or 'python' with the reason."""
        return "compiled" if self.engine_reason is None else f"python ({self.engine_reason})"

    def describe(self) -> dict[str, Any]:
        c = self.config
        return {"kind": "can", "class": f"{type(self).__module__}.{type(self).__qualname__}",
                "drives": {lk.fmu: {"node_id": lk.drive.node_id, "bus": lk.bus + 1, "mode": lk.mode.name}
                           for lk in self.links},
                "bitrate": c.bitrate, "rate_hz": c.rate_hz, "buses": c.buses, "heartbeat_s": c.heartbeat_s,
                "latency_s": c.latency_s, "stuffing": c.stuffing, "engine": self.engine,
                "predicted_load": [ld.utilization_worst for ld in self.predicted]}


def _hold(_t_ns: int, _received: Mapping[str, float]) -> None:
    """No host function: the drives are enabled and hold (velocity 0, position held)."""
    return None
