"""The host controller as a CAN node: NMT master, SYNC producer, SDO client, sends the RPDOs.

It wraps a host function with the signature the master's HostController uses,

    function(t_ns, received) -> setpoints   (sequence in `setpoints` order, a mapping
                                             '<fmu>.<input>' -> value, or None: keep)

where `received` is a read-only mapping of what the host knows: the drives' actual values
as decoded from their last TPDO ('<fmu>.<output>', e.g. 'roll_M1.phi'), their statuswords
('<fmu>.statusword') and the host's own sensors (inputs that do not cross the bus, e.g.
'robot.ref.s' standing for the host's odometry).

Start-up: once every drive's boot-up has arrived, NMT start (all nodes) and an SDO write
of the modes of operation (0x6060) to each drive; once every write is confirmed, the
enable sequence Shutdown 0x06, Switch on 0x07, Enable operation 0x0F in three
consecutive control cycles, then a controlword that follows each drive's reported
state (re-enabling a drive that dropped out, never disabling one on a stale statusword).
The function runs from the first cycle at which every drive's TPDO has been received.
Faults are not reset automatically; a drive that ended a quick stop in Switch on disabled
(its RPDO watchdog fired) is re-enabled by that rule as soon as its RPDOs arrive again.

Heartbeat consumer (CiA 301 object 0x1016): once a drive's first heartbeat has arrived,
no heartbeat for longer than the consumer time (`heartbeat_consumer_ns`; 0: off) is a
heartbeat event, checked by `check_heartbeats` on the host's control-cycle clock and
recorded in `heartbeat_events` (as is the heartbeat coming back).
"""
from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterable, Mapping, Sequence
from types import MappingProxyType
from typing import Any, Protocol, cast

import numpy as np

from can_bus import sdo
from can_bus.cia402_words import Mode, State, state_of_statusword
from can_bus.eds import eds_data_type
from can_bus.layout import DriveLink
from can_bus.protocol import EMCY_BASE, HEARTBEAT_BASE, NMT_ID, SYNC_ID, NMTCommand, NMTState

HostFunction = Callable[[int, Mapping[str, float]], Any]
OutFrame = tuple[int, int, bytes]  # (bus, identifier, data)


class _Stateful(Protocol):
    """A host function that keeps state across snapshots (get_state/set_state)."""

    def set_state(self, state: Any, /) -> Any: ...


ENABLE_SEQUENCE = (0x06, 0x07, 0x0F)
# Controlword for the state a fresh TPDO reports. From Ready to switch on, Enable
# operation goes straight to Operation enabled (transitions 3+4), so a stale
# "ready"/"switched on" never makes the host send a word that would disable the drive.
_CW_FOR: dict[State, int] = {
    State.NOT_READY_TO_SWITCH_ON: 0x06, State.SWITCH_ON_DISABLED: 0x06, State.READY_TO_SWITCH_ON: 0x0F,
    State.SWITCHED_ON: 0x0F, State.OPERATION_ENABLED: 0x0F, State.QUICK_STOP_ACTIVE: 0x02,
    State.FAULT_REACTION_ACTIVE: 0x06, State.FAULT: 0x06}


class HostNode:
    # Frames at times of the host's own choosing (can_bus.replay): the network steps to
    # next_frame_ns and queues what due(t_ns) returns. The live host sends only at control
    # cycles and in reaction to frames, so it has none.
    next_frame_ns: int | None = None

    def due(self, t_ns: int) -> list[OutFrame]:
        return []

    # Consumer heartbeat time (0x1016), the same for every drive; set by the network.
    heartbeat_consumer_ns: int = 0
    # A velocity-mode drive that dropped out of Operation enabled (a watchdog quick stop)
    # restarts from standstill on this ramp, not with a step to the gait's speed, which
    # would saturate it [rad/s^2] (the gait's own 0.5 s ramp to 20 rad/s).
    restart_accel_rad_s2: float = 40.0

    def __init__(self, function: HostFunction, setpoints: Sequence[str], links: Sequence[DriveLink],
                 sensors: Sequence[str], buses: int):
        self.function = function
        self.links = list(links)
        self.sensors = list(sensors)
        self.buses = buses
        by_port = {lk.setpoint_port: i for i, lk in enumerate(self.links)}
        unknown = [s for s in setpoints if s not in by_port]
        if unknown:
            raise ValueError(f"host setpoints {unknown} are no drive setpoint of the network "
                             f"(known: {', '.join(by_port)})")
        if len(set(setpoints)) != len(setpoints):
            twice = sorted({s for s in setpoints if list(setpoints).count(s) > 1})
            raise ValueError(f"host setpoints listed twice: {twice}")
        self.setpoints = list(setpoints)
        self._sp_index = np.array([by_port[s] for s in self.setpoints], dtype=np.intp)
        self._sp_pos = {s: by_port[s] for s in self.setpoints}
        self._commanded = np.zeros(len(self.links), dtype=bool)
        self._commanded[self._sp_index] = True
        self._node_index = {lk.drive.node_id: i for i, lk in enumerate(self.links)}
        self._tpdo = {lk.node.tpdo1.frame_id: i for i, lk in enumerate(self.links)}
        self.reset()

    # -- state --------------------------------------------------------------------------
    def reset(self) -> None:
        n = len(self.links)
        self.values: dict[str, float] = {}
        self.view: Mapping[str, float] = MappingProxyType(self.values)
        for lk in self.links:
            for _sig, key, _u, _kw in lk.feedback:
                self.values[key] = math.nan  # unknown until the first TPDO
            self.values[f"{lk.fmu}.statusword"] = math.nan
        for s in self.sensors:
            self.values[s] = math.nan
        self.booted = np.zeros(n, dtype=bool)
        self.started = False
        self.mode_confirmed = np.zeros(n, dtype=bool)
        self.cycles_enabled = -1        # control cycles since configuration (-1: not configured)
        self.tpdo_seen = np.zeros(n, dtype=bool)
        self.fresh = np.zeros(n, dtype=bool)      # a TPDO arrived since the last cycle
        self.state: list[State | None] = [None] * n
        self.cw = np.zeros(n, dtype=np.int64)
        self.setpoint = np.zeros(n)               # what the host commands (SI)
        self.position = np.full(n, math.nan)      # last reported position (CSP hold value)
        self.heartbeat_ns = np.full(n, -1, dtype=np.int64)
        self.nmt_state: list[int | None] = [None] * n
        self.emcy: list[tuple[int, str, int]] = []  # (t ns, fmu, error code)
        self.sdo_aborts: list[tuple[int, str, int, int]] = []  # (t ns, fmu, index, abort code)
        self.counters: Counter[str] = Counter()
        self.calls = 0
        self.heartbeat_lost = np.zeros(n, dtype=bool)      # a heartbeat event is open
        self.heartbeat_events: list[tuple[int, str, str]] = []  # (t ns, fmu, 'lost' | 'resumed')
        self.state_log: list[tuple[int, str, State | None]] = []  # (t ns, fmu, state) on every change
        self.was_enabled = np.zeros(n, dtype=bool)   # seen in Operation enabled since configuration
        self.restart = np.full(n, math.nan)          # setpoint on the restart ramp (NaN: none)
        self._last_cycle_ns: int | None = None
        self._plan_next = 0                 # next entry of sdo_plan to send
        self.sdo_results: list[dict[str, Any]] = []   # one per planned write sent
        self._sdo_pending: dict[tuple[int, int, int], int] = {}  # (drive, index, sub) -> result

    # Parameter writes during the run: (t ns, drive index, index, sub, value SI), sorted;
    # each is sent (expedited SDO download, REAL32) with the first control cycle at or
    # after its time once the drives are configured. Set by the network.
    sdo_plan: Sequence[tuple[int, int, int, int, float]] = ()

    def _planned_sdo(self, t_ns: int) -> list[OutFrame]:
        out: list[OutFrame] = []
        plan = self.sdo_plan
        while self._plan_next < len(plan) and plan[self._plan_next][0] <= t_ns:
            _t, i, index, sub, value = plan[self._plan_next]
            self._plan_next += 1
            lk = self.links[i]
            self._sdo_pending[(i, index, sub)] = len(self.sdo_results)
            self.sdo_results.append({"sent_s": t_ns / 1e9, "fmu": lk.fmu, "object": f"0x{index:04X}:{sub}",
                                     "value": value, "status": "sent"})
            out.append((lk.bus, sdo.SDO_RX_BASE + lk.drive.node_id, self._download(lk, index, sub, value)))
        return out

    @staticmethod
    def _download(lk: DriveLink, index: int, sub: int, value: float) -> bytes:
        """An SDO download of an object as its data type, which the host reads from the
        drive's EDS with canopen, as a CANopen master does."""
        return sdo.download_request(index, sub, value, data_type=eds_data_type(lk.drive.kind, index, sub))

    def snapshot(self) -> tuple:
        fs = getattr(self.function, "get_state", None)
        arrays = tuple(a.copy() for a in (self.booted, self.mode_confirmed, self.tpdo_seen, self.fresh, self.cw,
                                          self.setpoint, self.position, self.heartbeat_ns, self.heartbeat_lost,
                                          self.was_enabled, self.restart))
        return (dict(self.values), arrays, self.started, self.cycles_enabled, list(self.state), list(self.nmt_state),
                list(self.emcy), list(self.sdo_aborts), Counter(self.counters), self.calls,
                fs() if callable(fs) else None, list(self.heartbeat_events), list(self.state_log), self._last_cycle_ns,
                self._plan_next, [dict(r) for r in self.sdo_results], dict(self._sdo_pending))

    def restore(self, snap: tuple) -> None:
        (values, arrays, self.started, self.cycles_enabled, state, nmt, emcy, aborts, counters, self.calls, fstate,
         hb_events, state_log, self._last_cycle_ns, self._plan_next, results, pending) = snap
        self.sdo_results = [dict(r) for r in results]
        self._sdo_pending = dict(pending)
        self.values.clear()
        self.values.update(values)
        for dst, src in zip((self.booted, self.mode_confirmed, self.tpdo_seen, self.fresh, self.cw, self.setpoint,
                             self.position, self.heartbeat_ns, self.heartbeat_lost, self.was_enabled, self.restart),
                            arrays):
            dst[:] = src
        self.state, self.nmt_state = list(state), list(nmt)
        self.emcy, self.sdo_aborts, self.counters = list(emcy), list(aborts), Counter(counters)
        self.heartbeat_events, self.state_log = list(hb_events), list(state_log)
        if fstate is not None:  # only a function with get_state gave one
            cast(_Stateful, self.function).set_state(fstate)

    # -- heartbeat consumer -------------------------------------------------------------
    def consumer_heartbeat_objects(self) -> dict[int, int]:
        """Object 0x1016 as a CANopen master holds it: sub-index -> node ID << 16 | time ms."""
        ms = int(round(self.heartbeat_consumer_ns / 1e6))
        return {k: (lk.drive.node_id << 16) | ms for k, lk in enumerate(self.links, 1)}

    def check_heartbeats(self, t_ns: int) -> list[int]:
        """Drives whose heartbeat is overdue at t_ns (newly; each loss is reported once)."""
        if not self.heartbeat_consumer_ns:
            return []
        late = (self.heartbeat_ns >= 0) & ~self.heartbeat_lost & (t_ns - self.heartbeat_ns > self.heartbeat_consumer_ns)
        out = np.flatnonzero(late).tolist()
        for i in out:
            self.heartbeat_lost[i] = True
            self.heartbeat_events.append((t_ns, self.links[i].fmu, "lost"))
            self.counters["heartbeat_lost"] += 1
        return out

    @property
    def configured(self) -> bool:
        return self.cycles_enabled >= 0

    # -- frames from the bus ----------------------------------------------------------
    def receive(self, frame_id: int, data: bytes, t_ns: int) -> list[OutFrame]:
        """A frame from a drive; returns the frames the host sends in reaction (at once)."""
        i = self._tpdo.get(frame_id)
        if i is not None:
            self._tpdo_received(i, data, t_ns)
            return []
        base, node = frame_id & 0x780, frame_id & 0x7F
        i = self._node_index.get(node)
        if i is None:
            self.counters["unknown_frames"] += 1
            return []
        if base == HEARTBEAT_BASE:
            if len(data) != 1:
                self.counters["bad_frames"] += 1
                return []
            self.heartbeat_ns[i] = t_ns
            self.nmt_state[i] = data[0]
            if self.heartbeat_lost[i]:
                self.heartbeat_lost[i] = False
                self.heartbeat_events.append((t_ns, self.links[i].fmu, "resumed"))
            if data[0] == NMTState.BOOT_UP:
                self.booted[i] = True
                if self.started:  # a drive rebooted: it needs its start and its mode again
                    self.counters["reboots"] += 1
                    self.mode_confirmed[i] = False
                    return self._configure([i])
                if self.booted.all():
                    self.started = True
                    return self._configure(range(len(self.links)))
            return []
        if base == sdo.SDO_TX_BASE:
            r = sdo.parse_response(data)
            if r is None:
                self.counters["bad_frames"] += 1
                return []
            k = self._sdo_pending.pop((i, r.index, r.sub), None)
            if k is not None:  # a planned parameter write: its outcome
                self.sdo_results[k].update(status="ok" if r.ok else f"abort 0x{r.abort_code:08X}",
                                           answered_s=t_ns / 1e9)
            if not r.ok:
                self.sdo_aborts.append((t_ns, self.links[i].fmu, r.index, r.abort_code))
            elif r.index == 0x6060:
                self.mode_confirmed[i] = True
                if self.cycles_enabled < 0 and self.mode_confirmed.all():
                    self.cycles_enabled = 0
            return []
        if base == EMCY_BASE and frame_id != SYNC_ID:
            code = int.from_bytes(bytes(data[:2]), "little") if len(data) >= 2 else -1
            self.emcy.append((t_ns, self.links[i].fmu, code))
            return []
        self.counters["unknown_frames"] += 1
        return []

    def _configure(self, which) -> list[OutFrame]:
        """NMT start and the modes of operation for the given drives."""
        which = list(which)
        out: list[OutFrame] = []
        if len(which) == len(self.links):
            out += [(b, NMT_ID, bytes([NMTCommand.START, 0])) for b in range(self.buses)]
        else:
            out += [(self.links[i].bus, NMT_ID, bytes([NMTCommand.START, self.links[i].drive.node_id])) for i in which]
        for i in which:
            lk = self.links[i]
            out.append((lk.bus, sdo.SDO_RX_BASE + lk.drive.node_id, self._download(lk, 0x6060, 0, int(lk.mode))))
        return out

    def _tpdo_received(self, i: int, data: bytes, t_ns: int = -1) -> None:
        lk = self.links[i]
        pdo = lk.node.tpdo_codec
        if len(data) != pdo.length:
            self.counters["bad_frames"] += 1
            return
        v = pdo.decode(data)
        if pdo.out_of_range(v):  # the drives saturate what they send: this one is garbage
            self.counters["bad_frames"] += 1
            return
        for sig, key, _u, kw in lk.feedback:
            x = float(v[sig])
            self.values[key] = x
            if kw == "position":
                self.position[i] = x
        sw = int(v["Statusword"])
        self.values[f"{lk.fmu}.statusword"] = float(sw)
        st = state_of_statusword(sw)
        if st is not self.state[i]:
            self.state_log.append((t_ns, lk.fmu, st))
        self.state[i] = st
        self.tpdo_seen[i] = self.fresh[i] = True

    # -- the control cycle ------------------------------------------------------------
    def cycle(self, t_ns: int, sensors: np.ndarray) -> list[OutFrame]:
        """One control period: SYNC on every bus, then (once configured) every RPDO."""
        out: list[OutFrame] = [(b, SYNC_ID, b"") for b in range(self.buses)]
        for name, x in zip(self.sensors, sensors):
            self.values[name] = float(x)
        if not self.configured:
            return out
        out += self._planned_sdo(t_ns)
        if self.tpdo_seen.all():
            self._run_function(t_ns)
        k = self.cycles_enabled
        dt = (t_ns - self._last_cycle_ns) / 1e9 if self._last_cycle_ns is not None else 0.0
        self._last_cycle_ns = t_ns
        for i, lk in enumerate(self.links):
            if k < len(ENABLE_SEQUENCE):
                cw = ENABLE_SEQUENCE[k]
            elif self.fresh[i] and (st := self.state[i]) is not None:
                cw = _CW_FOR[st]
            else:
                cw = int(self.cw[i])  # no news from the drive: keep the word
            self.cw[i] = cw
            self.fresh[i] = False
            if self._commanded[i] and self.calls:
                value = self.setpoint[i]
                if lk.mode is Mode.CSV:
                    value = self._restart_ramp(i, value, dt)
            elif lk.position_mode:
                value = self.position[i] if math.isfinite(self.position[i]) else 0.0
            else:
                value = 0.0
            # in range by construction (clipped above, or a decoded TPDO value): no strict check
            data = lk.rpdo_codec.encode({"Controlword": cw, lk.setpoint_signal: float(value)})
            out.append((lk.bus, lk.rpdo.frame_id, data))
        self.cycles_enabled = k + 1
        return out

    def _restart_ramp(self, i: int, value: float, dt: float) -> float:
        """The velocity sent to drive i: the function's, or, after the drive dropped out of
        Operation enabled, a ramp from standstill that ends where it meets the function's."""
        st = self.state[i]
        if st is State.OPERATION_ENABLED:
            self.was_enabled[i] = True
        elif self.was_enabled[i]:
            self.restart[i] = 0.0  # not enabled (again): it will start from standstill
            return 0.0
        r = self.restart[i]
        if math.isnan(r):
            return value
        step = self.restart_accel_rad_s2 * dt
        r = value if abs(value - r) <= step else r + math.copysign(step, value - r)
        self.restart[i] = math.nan if r == value else r
        return r

    def _run_function(self, t_ns: int) -> None:
        result = self.function(t_ns, self.view)
        self.calls += 1
        if result is None:
            return
        items: Iterable[tuple[int, Any]]
        if isinstance(result, Mapping):
            items = []
            for name, x in result.items():
                j = self._sp_pos.get(name)
                if j is None:
                    raise ValueError(f"the host function set '{name}', "
                                     f"which is not one of its setpoints {self.setpoints}")
                items.append((j, x))
        else:
            xs = np.asarray(result, dtype=float).reshape(-1)
            if xs.shape[0] != len(self._sp_index):
                raise ValueError(f"the host function returned {xs.shape[0]} values for {len(self._sp_index)} "
                                 f"setpoints {self.setpoints}")
            items = zip(self._sp_index.tolist(), xs.tolist())
        for j, x in items:
            x = float(x)
            if not math.isfinite(x):
                self.counters["setpoint_not_finite"] += 1  # keep the last one
                continue
            lk = self.links[j]
            if not lk.lo <= x <= lk.hi:
                self.counters["setpoint_clipped"] += 1
                x = min(max(x, lk.lo), lk.hi)
            self.setpoint[j] = x
