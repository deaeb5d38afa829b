"""The checks of the CAN bus: its load and latencies against the design, and the drives'
and host's answers to injected faults (watchdog, heartbeat, bad frames, holding)."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .blocks import Block

# -- CAN runs with injected faults -----------------------------------------------------

def _windows(net, i: int, kinds: tuple[str, ...]) -> list[tuple[int, int]]:
    """[start, stop) ns windows in which faults of these kinds remove every frame the
    host sends drive i (its RPDO: 'drop' every frame, 'bus_off' of its bus) or every frame
    drive i sends ('silent', 'bus_off'), merged."""
    lk, pol, end = net.links[i], net.faults, net._now
    out = []
    for k, f in enumerate(pol.faults):
        if f.kind not in kinds:
            continue
        hit = ((f.kind == "drop" and f.every == 1 and lk.rpdo.frame_id in pol.ids[k]
                and f.bus in (None, lk.bus + 1))
               or (f.kind == "bus_off" and f.bus == lk.bus + 1)
               or (f.kind == "silent" and pol.source[k] == i))
        if hit:
            out.append((int(round(f.start_s * 1e9)), min(end, int(round(min(f.stop_s, 1e6) * 1e9)))))
    out.sort()
    merged: list[tuple[int, int]] = []
    for a, b in out:
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    return merged


def watchdog_stopped(net, enabled_at) -> dict[str, Any]:
    """Every drive whose setpoints were cut for longer than its RPDO timeout (plus one
    control period of detection) while enabled: watchdog fired within timeout + one period
    of the cut, EMCY 0x8250 reached the host, and the host saw the drive stop (Quick stop
    active, or Fault with 0x6007 = 1). No watchdog fired outside a cut. enabled_at(fmu,
    t_ns): whether the drive was enabled just before t_ns (FaultChecks samples it)."""
    timeout, period = net.config.rpdo_timeout_ns, net.period_ns
    limit = timeout + period
    if not timeout:
        return {"passed": False, "state": "not armed", "value": None, "unit": "s", "limit": None,
                "limit_source": "[can] rpdo_timeout_ms (0x1400:5 RPDO event timer)",
                "note": "the RPDO timeout is off: no watchdog guards the drives' setpoints, so none can stop them"}
    expected, late, missing, spurious, worst = {}, [], [], [], 0
    for i, lk in enumerate(net.links):
        wins = _windows(net, i, ("drop", "bus_off"))
        trips = list(lk.node.watchdog_trips)
        for a, b in wins:
            in_win = [x for x in trips if a < x <= b + limit]
            trips = [x for x in trips if x not in in_win]
            if b - a <= limit or not enabled_at(lk.fmu, a):
                continue  # too short to be sure of a trip (or the drive was not running)
            if not in_win:
                missing.append(lk.fmu)
                continue
            trip = in_win[0]
            delay = trip - a
            worst = max(worst, delay)
            emcy = [tt for tt, f, code in net.host.emcy if f == lk.fmu and code == 0x8250 and tt >= trip]
            # an EMCY sent while the drive's own frames cannot reach the bus is lost with them
            muted = any(a2 <= trip < b2 for a2, b2 in _windows(net, i, ("silent", "bus_off")))
            seen = sorted({st.value for tt, f, st in net.host.state_log if f == lk.fmu and tt >= trip and st is not None
                           and st.name in ("QUICK_STOP_ACTIVE", "FAULT", "FAULT_REACTION_ACTIVE")})
            expected[lk.fmu] = {"cut_s": [a / 1e9, b / 1e9], "trip_s": trip / 1e9, "delay_s": delay / 1e9,
                                "emcy_at_host_s": emcy[0] / 1e9 if emcy else None, "host_saw": seen}
            expected[lk.fmu]["emcy_sendable"] = not muted
            if delay > limit or not (emcy or muted) or not seen:
                late.append(lk.fmu)
        spurious += [(lk.fmu, x / 1e9) for x in trips]
    source = "RPDO timeout ([can] rpdo_timeout_ms, 0x1400:5) + one control period of detection"
    if not expected and not missing and not spurious:
        return {"passed": True, "state": "armed, not exercised", "value": None, "limit": limit / 1e9, "unit": "s",
                "limit_source": source, "note": "no fault cut a drive's setpoints for longer than its RPDO timeout"}
    return {"passed": not (late or missing or spurious), "state": "armed", "value": worst / 1e9,
            "limit": limit / 1e9, "unit": "s", "limit_source": source, "rpdo_timeout_s": timeout / 1e9,
            "drives": expected, "not_stopped": missing, "late_or_unseen": late,
            "unexpected_trips": spurious,
            "note": "setpoints cut -> RPDO watchdog quick stop: worst delay from the cut to the trip vs "
                    "timeout + one control period; EMCY 0x8250 and the stopped state seen by the host"}


_HOLD = "[checks] hold_drift_m"
_HEARTBEAT = "host's consumer heartbeat time ([can] heartbeat_consumer_ms, 0x1016) + one control period"
_BAD_FRAMES = "every corrupted frame a receiver can tell from the DBC is bad"


def missing_heartbeat(net) -> dict[str, Any]:
    """Every drive silenced (or on a bus that went off) for longer than the consumer
    heartbeat time plus a control period is reported missing by the host within that
    time of the fault's start, and no other is."""
    consumer, period = net.config.heartbeat_consumer_ns, net.period_ns
    limit = consumer + period
    events = [(tt, f) for tt, f, ev in net.host.heartbeat_events if ev == "lost"]
    expected, missing, spurious, worst = {}, [], [], 0
    for i, lk in enumerate(net.links):
        mine = [tt for tt, f in events if f == lk.fmu]
        for a, b in _windows(net, i, ("silent", "bus_off")):
            hit = [x for x in mine if a < x <= b + limit]
            mine = [x for x in mine if x not in hit]
            if not consumer or b - a <= limit:
                continue
            if not hit:
                missing.append(lk.fmu)
                continue
            worst = max(worst, hit[0] - a)
            back = [tt / 1e9 for tt, f, ev in net.host.heartbeat_events if f == lk.fmu and ev == "resumed" and tt >= b]
            expected[lk.fmu] = {"silent_s": [a / 1e9, b / 1e9], "reported_s": hit[0] / 1e9,
                                "delay_s": (hit[0] - a) / 1e9, "resumed_s": back[0] if back else None}
        spurious += [(lk.fmu, x / 1e9) for x in mine]
    if not expected and not missing and not spurious:
        return {"passed": True, "value": None, "limit": limit / 1e9, "unit": "s", "limit_source": _HEARTBEAT,
                "note": "no fault silenced a drive; no heartbeat reported missing"}
    ok = not (missing or spurious) and worst <= limit
    return {"passed": ok, "value": worst / 1e9, "limit": limit / 1e9, "unit": "s", "limit_source": _HEARTBEAT,
            "consumer_heartbeat_s": consumer / 1e9, "drives": expected, "not_reported": missing,
            "unexpected_reports": spurious,
            "note": "host's heartbeat consumer (0x1016): worst delay from a node going silent to the report"}


def bad_frames_rejected(net, outside: list[str]) -> dict[str, Any]:
    """Corrupted frames that the DBC shows to be bad (wrong DLC, undecodable, out of range)
    are all refused and counted by their receivers, and no setpoint output ever left its
    signal's range (`outside`: the drives whose setpoint did, FaultChecks finds them)."""
    rep = net.fault_report()
    n, got = rep["corrupt_detectable"], rep["corrupt_detectable_rejected"]
    if not rep["corrupted_frames"]:
        return {"passed": not outside, "value": 0, "limit": 0, "unit": "frames", "limit_source": _BAD_FRAMES,
                "setpoints_out_of_range": outside,
                "note": "no corrupted frames injected"}
    return {"passed": bool(got == n and not outside), "value": got, "limit": n, "unit": "frames",
            "limit_source": _BAD_FRAMES,
            "corrupted_frames": rep["corrupted_frames"], "deliveries": rep["corrupt_deliveries"],
            "undetectable_applied": rep["corrupt_undetectable_applied"], "setpoints_out_of_range": outside,
            "note": "corrupted frames refused by their receivers vs those a receiver can tell are bad; "
                    "a flipped bit that leaves every signal in range is a valid frame (no checksum in the layout)"}


# The bus design (can_bus.busload): headroom below 70 % load on every bus.
BUS_LOAD_LIMIT = 0.70
_PDO_KINDS = ("SYNC", "RPDO1", "RPDO2", "TPDO1")


def can_bus(stats: dict[str, Any], period_s: float) -> dict[str, Any]:
    """The bus against its design: load under 70 % on every bus, every cyclic frame (SYNC,
    RPDOs, TPDOs) delivered within one control period of being queued, none lost, no
    frame refused as bad."""
    load = max(b["load"] for b in stats["buses"])
    lat = {k: v for k, v in stats["worst_latency_by_kind_s"].items() if k in _PDO_KINDS}
    worst = max(lat.values(), default=0.0)
    ok = load <= BUS_LOAD_LIMIT and worst <= period_s and stats["lost_frames"] == 0 and stats["bad_frames"] == 0
    return {"passed": bool(ok), "value": load, "limit": BUS_LOAD_LIMIT, "unit": "bus load",
            "limit_source": "the bus design's 70 % headroom (can_bus.busload)",
            "worst_cyclic_latency_s": worst, "control_period_s": period_s, "lost_frames": stats["lost_frames"],
            "bad_frames": stats["bad_frames"],
            "note": "largest measured bus load vs the 70 % design headroom; also: every SYNC/RPDO/TPDO delivered "
                    "within one control period, no frame lost, none refused"}


class FaultChecks:
    """The checks of a CAN run with injected faults, over blocks of rows: the drives'
    enabled state where a cut began (watchdog), the slide back while the watchdog holds
    the drives (holds), the setpoints' ranges (bad frames); the rest is the network's."""

    def __init__(self, net, names, hold_drift_m: float):
        self.net, self.limit = net, hold_drift_m
        enabled = {lk.fmu: f"can.enabled.{lk.fmu}" for lk in net.links if f"can.enabled.{lk.fmu}" in names}
        self._setpoints = {lk.fmu: (f"can.{lk.setpoint_port}", lk) for lk in net.links
                           if f"can.{lk.setpoint_port}" in names and not lk.position_mode}
        # the watchdog's question: was the drive enabled just before its cut began?
        self._probes: dict[tuple[str, int], bool | None] = {
            (lk.fmu, a): None for i, lk in enumerate(net.links) for a, _b in _windows(net, i, ("drop", "bus_off"))
            if lk.fmu in enabled}
        trips = {lk.fmu: lk.node.watchdog_trips[0] for lk in net.links if lk.node.watchdog_trips}
        self._t0 = min(trips.values()) / 1e9 if trips else None
        self._held = [enabled[f] for f in trips if f in enabled]   # all enabled again ends the hold
        self._enabled = enabled
        self._outside: set[str] = set()
        self._hold: dict[str, Any] = {"phase": 0, "first": None, "max": -math.inf, "back": 0.0, "end_t": None,
                                      "v": None}
        self.columns = sorted({*enabled.values(), *(c for c, _ in self._setpoints.values()), "robot.ref.s",
                               "robot.ref.v"})

    def update(self, b: Block) -> None:
        t_ns = np.round(b.t * 1e9)
        for (fmu, a), was in self._probes.items():
            before = np.flatnonzero(t_ns < a)     # the row just before the cut (else the run's first)
            enabled = b.data[self._enabled[fmu]]
            if before.size or was is None:
                self._probes[(fmu, a)] = bool(enabled[before[-1] if before.size else 0] > 0.5)
        for fmu, (col, lk) in self._setpoints.items():
            v = b.data[col]
            if np.any((v < lk.lo) | (v > lk.hi) | ~np.isfinite(v)):
                self._outside.add(fmu)
        if self._t0 is not None and self._hold["phase"] < 2:
            self._hold_update(b)

    def _hold_update(self, b: Block) -> None:
        h = self._hold
        start, starting = 0, h["phase"] == 0
        if starting:
            at = np.flatnonzero(b.t >= self._t0)
            if not at.size:
                return
            start, h["phase"] = int(at[0]), 1
            h["first"] = float(b.data["robot.ref.s"][start])
        stop = len(b.t)
        if self._held:
            on = np.all(np.vstack([b.data[c][start:] for c in self._held]) > 0.5, axis=0)
            if starting:
                on[0] = False              # the hold's first row does not end it
            ends = np.flatnonzero(on)
            if ends.size:
                stop, h["phase"] = start + int(ends[0]) + 1, 2
        seg = b.data["robot.ref.s"][start:stop]
        if seg.size:
            peak = np.maximum.accumulate(np.r_[h["max"], seg])[1:]
            h["back"] = max(h["back"], float(np.max(peak - seg)))
            h["max"] = float(peak[-1])
            h["end_t"], h["v"] = float(b.t[stop - 1]), float(b.data["robot.ref.v"][stop - 1])

    def results(self) -> dict[str, dict[str, Any]]:
        return {
            "watchdog_stopped_drives": watchdog_stopped(
                self.net, lambda fmu, a: self._probes.get((fmu, a)) is not False),
            "robot_holds_on_springs": self._holds(),
            "host_saw_missing_heartbeat": missing_heartbeat(self.net),
            "bad_frames_rejected": bad_frames_rejected(self.net, sorted(self._outside)),
        }

    def _holds(self) -> dict[str, Any]:
        """While the watchdog has the drives stopped (first trip to all of them enabled
        again), the robot does not slide back: largest drop of the position below its
        running maximum."""
        h, limit = self._hold, self.limit
        if self._t0 is None:
            return {"passed": True, "value": None, "limit": limit, "unit": "m", "limit_source": _HOLD,
                    "note": "no watchdog stop"}
        return {"passed": bool(h["back"] <= limit), "value": h["back"], "limit": limit, "unit": "m",
                "limit_source": _HOLD, "window_s": [self._t0, h["end_t"]],
                "travel_while_stopping_m": None if h["first"] is None else h["max"] - h["first"],
                "speed_at_end_m_s": h["v"],
                "note": "largest slide back along the pipe while the drives are stopped by their watchdog"}
