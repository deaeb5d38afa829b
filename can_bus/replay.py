"""Replay of a recorded CAN log against the model, the CAN side (`python -m cosim replay LOG
--scenario S` runs it, cosim.replay).

The frames the host controller sent (NMT, SYNC, RPDOs, SDO requests) are taken from the
log and fed into a fresh co-simulation of the scenario (CAN enabled) in place of the live
host: a ReplayHost queues each of them at its recorded start of frame, on its recorded
bus, so the network's wire model (arbitration by identifier, bit length, latency) puts it
on the wire exactly where it was. The drives' recorded feedback (their TPDOs in the log)
is then compared with the model's, signal by signal as the DBC decodes them.

Why the start of frame: the log keeps each frame's end of frame only. A host frame may
have been queued earlier (waiting for a busy bus), but queueing it at any time between
then and its start gives the same wire schedule, and its start is the one such time the
log determines. A log the co-simulation recorded therefore replays bit for bit.

Log timestamps are rounded (.log and .asc keep microseconds); the exact ns times are
rebuilt from the wire model: a frame that follows the previous one on its bus back to back
ends exactly one frame time after it, any other starts on the control-period or heartbeat
grid or when an earlier frame was delivered, if one of those lies within the rounding.

Formats: .log (candump -l: every CAN run's can.log), .asc (Vector ASCII) and .blf (Vector
binary logging file; a run writes can.asc and can.blf too with [can] logs = ["asc",
"blf"]), read with python-can's CanutilsLogReader, ASCReader and BLFReader; the file's
extension says which.

Time origin: where simulation time 0 lies in the log's own time. By default the log itself
says, by the first frame's timestamp (its end of frame):
- a timestamp before 1990-01-01 as a Unix time (631152000 s, the bound python-can's BLF
  writer uses) that leaves room for the frame's own time on the wire: the timestamps are
  simulation times, taken as they are (offset 0). The .log and .blf files the
  co-simulation writes are read so, and so is a .log excerpt that begins later than the
  run did;
- a wall-clock (Unix) timestamp, i.e. a bench recording, or a first frame that ends
  earlier than its time on the wire after 0, as in an .asc file (python-can's ASC writer
  stores every time relative to the first frame, which is then at 0): the first frame is
  taken to have started at simulation time 0, where a co-simulation run starts its first
  frames (the host's first SYNC and the drives' boot-up messages are queued at t = 0).
An excerpt that does not begin with the run's first frame needs --offset when it is an
.asc file, or a .blf one (python-can's BLF writer keeps a time before 1990 only relative
to the millisecond of the first frame).
`--offset S` (replay(offset_s=S)) overrides the rule: S is subtracted from the timestamps
as python-can reads them (.log: as recorded; .asc: relative to its first frame; .blf:
wall-clock times as recorded, others relative to the first frame's millisecond).
Frames before the origin are not replayed.

Exit codes of the command: 0 feedback within tolerance, 1 differences beyond tolerance,
recorded feedback the model did not produce, or no recorded feedback to compare at all
(a log of host frames only, or feedback outside the replayed time range), 2 bad input.
"""
from __future__ import annotations

import bisect
import dataclasses
import fnmatch
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from can_bus import dbc
from can_bus.host_node import HostNode, OutFrame
from can_bus.replay_log import LOG_FORMATS, ReplayError, Stamped, read_frames

if TYPE_CHECKING:
    from can_bus.network import CanNetwork

__all__ = ["ReplayError", "LogFrame", "TimeOrigin", "ReplayHost", "ReplayPlan", "read_log", "read_stamped",
           "time_origin", "plan", "report", "parse_tolerances", "format_report", "HOST_KINDS", "LOG_FORMATS"]

HOST_KINDS = ("NMT", "SYNC", "RPDO1", "RPDO2", "SDO_rx")  # what the host controller sends
HALF_RESOLUTION_NS = 500  # .log/.asc timestamps: microseconds
# Timestamps from 1990-01-01 (Unix time) on are a wall clock's, not simulation time: the
# bound python-can's BLF writer uses to tell the two apart.
WALL_CLOCK_S = 631_152_000.0


@dataclass(frozen=True)
class LogFrame:
    """One frame of a log: end of frame as recorded (ns of simulation time, see the module
    doc's time origin), bus (0-based)."""

    t_ns: int
    bus: int
    frame_id: int
    data: bytes
    line: int  # 1-based position in the log, for messages

    @property
    def kind(self) -> str:
        from can_bus.network import frame_kind
        return frame_kind(self.frame_id)


@dataclass(frozen=True)
class TimeOrigin:
    """Simulation time 0 in a log's own time: offset_s is subtracted from its timestamps.
    rule: 'given' (--offset), 'simulation time' (timestamps taken as they are) or 'first
    frame' (the first frame started at 0); why: the reason, for the report."""

    offset_s: float
    rule: str
    why: str

    def describe(self) -> str:
        return f"{self.rule}, offset {self.offset_s:.9g} s ({self.why})"


def _frame_ns(wires: Sequence[Any] | None, bus: int, frame_id: int, data: bytes) -> int:
    """A frame's time on the wire (default: one 1 Mbit/s bus, worst-case stuffing)."""
    if not wires:
        from can_bus.wire import Wire
        wires = [Wire(0, 1_000_000)]
    w = wires[bus] if bus < len(wires) else wires[0]
    return _duration_ns(w.bits_of(frame_id, data), w.bitrate)


def time_origin(frames: Sequence[Any], wires: Sequence[Any] | None = None,
                offset_s: float | None = None) -> TimeOrigin:
    """Where simulation time 0 lies in a log whose frames carry python-can timestamps
    (`.timestamp`, s, in log order): the rule of the module doc; offset_s overrides it.
    wires: the network's, for the first frame's time on the wire."""
    if offset_s is not None:
        if not math.isfinite(offset_s):
            raise ReplayError(f"offset {offset_s!r} s: must be a finite number")
        return TimeOrigin(float(offset_s), "given", "--offset")
    first = min(frames, key=lambda f: f.timestamp)
    dur = _frame_ns(wires, first.bus, first.frame_id, first.data)
    start_s = first.timestamp - dur / 1e9
    if first.timestamp >= WALL_CLOCK_S:
        return TimeOrigin(start_s, "first frame", "wall-clock timestamps: the first frame started at 0")
    if first.timestamp * 1e9 < dur - HALF_RESOLUTION_NS:
        return TimeOrigin(start_s, "first frame", f"the first frame ends at {first.timestamp:.6f} s, before its "
                                                  f"{dur / 1e3:g} us on the wire: times relative to it; "
                                                  "it started at 0")
    return TimeOrigin(0.0, "simulation time", "timestamps as recorded")


def _place(frames: Sequence[Stamped], origin: TimeOrigin, wires: Sequence[Any] | None) -> list[LogFrame]:
    """The frames in simulation time (ns)."""
    if origin.rule == "first frame":
        # relative to the first frame: the difference of two large wall-clock floats keeps
        # their precision, a difference to the (computed) origin would not
        first = min(frames, key=lambda f: f.timestamp)
        t0 = _frame_ns(wires, first.bus, first.frame_id, first.data)
        return [LogFrame(int(round((f.timestamp - first.timestamp) * 1e9)) + t0, f.bus, f.frame_id, f.data, f.line)
                for f in frames]
    return [LogFrame(int(round((f.timestamp - origin.offset_s) * 1e9)), f.bus, f.frame_id, f.data, f.line)
            for f in frames]


def read_log(path: str | Path, offset_s: float | None = None, db: Any = None,
             wires: Sequence[Any] | None = None) -> list[LogFrame]:
    """The data frames of a .log/.asc/.blf file in simulation time, checked against the DBC
    (error frames and remote frames are skipped). offset_s: subtracted from the timestamps
    (None: the time origin by the rule of the module doc; wires: the network's, for the
    first frame's time on the wire, default one 1 Mbit/s bus). Raises ReplayError on a
    missing, unsupported or unreadable file and on a frame the DBC cannot decode (an
    identifier it does not know, or a payload that does not decode)."""
    db = db if db is not None else dbc.load_database()
    stamped = read_frames(path, db)
    return _place(stamped, time_origin(stamped, wires, offset_s), wires)


class ReplayHost(HostNode):
    """The host controller replaced by its recorded frames: (start of frame ns, bus,
    identifier, data), sent at those times. It still takes the drives' frames (so the
    network's heartbeat, EMCY and SDO figures hold) but sends nothing in reaction and
    runs no gait."""

    def __init__(self, frames: Sequence[tuple[int, int, int, bytes]], links: Sequence[Any],
                 sensors: Sequence[str], buses: int):
        self.frames = sorted(frames, key=lambda f: f[0])  # stable: log order within a time
        super().__init__(_no_function, [], links, sensors, buses)

    def reset(self) -> None:
        super().reset()
        self._k = 0
        self.next_frame_ns = self.frames[0][0] if self.frames else None

    def due(self, t_ns: int) -> list[OutFrame]:
        out: list[OutFrame] = []
        fr, k = self.frames, self._k
        while k < len(fr) and fr[k][0] <= t_ns:
            out.append((fr[k][1], fr[k][2], fr[k][3]))
            k += 1
        self._k = k
        self.next_frame_ns = fr[k][0] if k < len(fr) else None
        return out

    def cycle(self, t_ns: int, sensors: np.ndarray) -> list[OutFrame]:
        for name, x in zip(self.sensors, sensors):
            self.values[name] = float(x)
        return []  # the recorded SYNC and RPDOs come through due()

    def receive(self, frame_id: int, data: bytes, t_ns: int) -> list[OutFrame]:
        super().receive(frame_id, data, t_ns)
        return []  # the recorded NMT start and SDO requests come through due()

    def snapshot(self) -> tuple:
        return super().snapshot(), self._k

    def restore(self, snap: tuple) -> None:
        base, self._k = snap
        super().restore(base)
        self.next_frame_ns = self.frames[self._k][0] if self._k < len(self.frames) else None


def _no_function(_t_ns: int, _received: Any) -> None:
    return None


def parse_tolerances(items: Sequence[str | float] | None) -> tuple[float | None, list[tuple[str, float]]]:
    """'--tolerance' values: a number (every signal, in its own unit) or PATTERN=NUMBER
    (signals whose 'Message.Signal' or 'Signal' name matches the glob pattern; the last
    match wins). Default: one DBC resolution step of each signal."""
    default: float | None = None
    rules: list[tuple[str, float]] = []
    for it in items or ():
        if isinstance(it, (int, float)):
            pat, val = None, str(it)
        elif "=" in it:
            pat, val = it.rsplit("=", 1)
            pat = pat.strip()
            if not pat:
                raise ReplayError(f"tolerance {it!r}: no signal pattern before '='")
        else:
            pat, val = None, it
        try:
            x = float(val)
        except ValueError:
            raise ReplayError(f"tolerance {it!r}: expected a number or PATTERN=NUMBER") from None
        if not math.isfinite(x) or x < 0:
            raise ReplayError(f"tolerance {it!r}: must be a finite number >= 0")
        if pat is None:
            default = x
        else:
            rules.append((pat, x))
    return default, rules


def check_tolerance_patterns(rules: list[tuple[str, float]], db: Any) -> None:
    """Refuse a --tolerance pattern that matches no signal of the DBC (a typo would
    silently leave every signal at its default)."""
    names = [f"{m.name}.{s.name}" for m in db.messages for s in m.signals]
    for pat, _x in rules:
        if not any(fnmatch.fnmatchcase(n, pat) or fnmatch.fnmatchcase(n.split(".", 1)[1], pat) for n in names):
            examples = ", ".join(names[:4])
            raise ReplayError(f"tolerance {pat}=...: the pattern matches no signal of the DBC (signals are named "
                              f"Message.Signal or Signal, e.g. {examples}; globs such as '*.velocity*' work)")


def _tolerance(name: str, scale: float, default: float | None, rules: list[tuple[str, float]]) -> float:
    short = name.split(".", 1)[1]
    for pat, x in reversed(rules):
        if fnmatch.fnmatchcase(name, pat) or fnmatch.fnmatchcase(short, pat):
            return x
    return default if default is not None else abs(scale)


def _duration_ns(bits: int, bitrate: int) -> int:
    return (bits * 1_000_000_000 + bitrate // 2) // bitrate  # as can_bus.wire.Wire.start


def exact_times(frames: Sequence[LogFrame], net: Any, t0_ns: int = 0) -> list[LogFrame]:
    """The frames with their end of frame rebuilt to the ns from the network's wire model
    (see the module doc); frames none of the rules fits keep their recorded time."""
    period, hb = net.period_ns, net.config.heartbeat_ns
    lat = net.config.latency_ns
    last_end: dict[int, int] = {}
    deliveries: deque[int] = deque(maxlen=64)
    out: list[LogFrame] = []
    for f in frames:
        w = net.wires[f.bus] if f.bus < len(net.wires) else net.wires[0]
        dur = _duration_ns(w.bits_of(f.frame_id, f.data), w.bitrate)
        prev = last_end.get(f.bus)
        end = f.t_ns
        if prev is not None and abs(prev + dur - f.t_ns) <= HALF_RESOLUTION_NS:
            end = prev + dur
        else:
            start = f.t_ns - dur
            cands = [t0_ns + round((start - t0_ns) / period) * period]
            if hb:
                cands.append(t0_ns + round((start - t0_ns) / hb) * hb)
            cands += deliveries
            best = min(cands, key=lambda c: abs(c - start))
            if abs(best - start) <= HALF_RESOLUTION_NS:
                end = best + dur
        last_end[f.bus] = end
        deliveries.append(end + lat)
        out.append(dataclasses.replace(f, t_ns=end))
    return out


@dataclass
class ReplayPlan:
    """What a replay feeds the network and compares: the log's frames placed in simulation
    time (`placed`; `recorded`, those from the origin on with their exact times), the host
    frames to send (start of frame, bus, id, data) and the run's stop time."""

    log: str
    origin: TimeOrigin
    placed: list[LogFrame]
    recorded: list[LogFrame]
    host_in_log: int
    host: list[tuple[int, int, int, bytes]]
    after_end: int
    stop_ns: int
    skipped: dict[str, int] = dataclasses.field(default_factory=dict)   # error and remote frames of the log


def read_stamped(log: str | Path, offset_s: float | None = None) -> list[Stamped]:
    """The log's frames as recorded, refused with a ReplayError before anything slower
    is built (a bad --offset too)."""
    stamped = read_frames(log, dbc.load_database())
    if offset_s is not None:
        time_origin(stamped, None, offset_s)
    return stamped


def plan(log: str | Path, stamped: Sequence[Stamped], net: CanNetwork, scenario: str, step_ns: int,
         scenario_stop_ns: int, duration_s: float | None = None, offset_s: float | None = None) -> ReplayPlan:
    """Check the log against the network (its buses and drives), place its frames and
    choose the host frames to replay; then put a ReplayHost of them on the network."""
    buses = net.config.buses
    wrong_bus = next((f for f in stamped if f.bus >= buses), None)
    if wrong_bus is not None:
        raise ReplayError(f"{log}: frame {wrong_bus.line} is on bus {wrong_bus.bus + 1}, scenario {scenario} "
                          f"has {buses} bus(es)")
    nodes = {lk.drive.node_id: lk for lk in net.links}
    for f in stamped:
        node = f.frame_id & 0x7F
        if f.kind not in ("NMT", "SYNC", "other") and node not in nodes:
            raise ReplayError(f"{log}: frame {f.line} (0x{f.frame_id:03X}, {f.kind}) is for node {node}, "
                              f"which scenario {scenario} has no drive for "
                              f"(its nodes: {', '.join(f'{lk.drive.name}={n}' for n, lk in sorted(nodes.items()))})")
    origin = time_origin(stamped, net.wires, offset_s)
    raw = _place(stamped, origin, net.wires)
    rec = exact_times([f for f in raw if f.t_ns >= 0], net)
    host_all = [f for f in rec if f.kind in HOST_KINDS]
    if not host_all:
        before = sum(1 for f in raw if f.t_ns < 0 and f.kind in HOST_KINDS)
        raise ReplayError(f"{log}: no host frames (NMT, SYNC, RPDO, SDO request) to replay"
                          + (f" at or after the time origin ({origin.describe()}; {before} before it)"
                             if before else ""))
    stop = _stop_ns(rec[-1].t_ns, net.period_ns, step_ns, scenario_stop_ns, duration_s)
    host, after = [], 0
    for fr in host_all:
        w = net.wires[fr.bus]
        if fr.t_ns >= stop:  # would leave the wire after the run's end
            after += 1
            continue
        host.append((fr.t_ns - _duration_ns(w.bits_of(fr.frame_id, fr.data), w.bitrate), fr.bus, fr.frame_id,
                     fr.data))
    if not host:
        raise ReplayError(f"{log}: no host frame within the replay's {stop / 1e9:g} s (first at "
                          f"{host_all[0].t_ns / 1e9:.6f} s, time origin: {origin.describe()}; "
                          f"use --offset or --duration)")
    net.host = ReplayHost(host, net.links, net.host.sensors, buses)
    return ReplayPlan(str(log), origin, raw, rec, len(host_all), host, after, stop,
                      dict(getattr(stamped, "skipped", {})))


def _stop_ns(last_ns: int, period_ns: int, step_ns: int, scenario_stop_ns: int, duration_s: float | None) -> int:
    """The run's end: past the end of the log's last frame, by the control period after it
    (a longer run would compare nothing more), at most the scenario's duration."""
    longest = min((last_ns // period_ns + 1) * period_ns, scenario_stop_ns)
    longest -= longest % step_ns
    if duration_s is None:
        return longest
    stop = int(round(duration_s * 1e9)) if math.isfinite(duration_s) else -1
    if stop <= 0 or stop % step_ns or stop > longest:
        raise ReplayError(f"duration {duration_s!r} s: allowed is a multiple of the step ({step_ns / 1e9:g} s) "
                          f"up to {longest / 1e9:g} s (the log's end, at most the scenario's duration)")
    return stop


def report(p: ReplayPlan, net: CanNetwork, scenario: str, tolerance: Sequence[str | float] | None = None
           ) -> dict[str, Any]:
    """The replay's report (replay.json): the model's feedback frames against the log's."""
    default_tol, rules = parse_tolerances(tolerance)
    # the network records its frames with the bus index as channel
    model = [LogFrame(int(round(m.timestamp * 1e9)), int(cast(int, m.channel)), m.arbitration_id, bytes(m.data), k)
             for k, m in enumerate(net.log, 1)]
    out = compare(p.recorded, model, dbc.load_database(), net, p.stop_ns, default_tol, rules)
    if not out["frames_feedback"]["recorded"]:  # in the replayed range
        out["ok"] = False
        out["nothing_compared"] = _why_nothing_compared(p.placed, p.stop_ns, p.origin)
    out.update({"log": p.log, "scenario": scenario, "offset_s": p.origin.offset_s,
                "time_origin": {"rule": p.origin.rule, "why": p.origin.why},
                "frames_host": {"in_log": p.host_in_log, "replayed": len(p.host), "after_end": p.after_end},
                "frames_skipped": p.skipped})
    return {k: out[k] for k in ("log", "scenario", "duration_s", "offset_s", "time_origin", "ok", "identical",
                                "first_beyond", "nothing_compared", "frames_host", "frames_feedback",
                                "frames_skipped", "signals")
            if k in out}


def _why_nothing_compared(frames: Sequence[LogFrame], stop_ns: int, origin: Any) -> str:
    """Why a replay paired no recorded feedback frame with the model's: a log that agrees
    with the model on nothing is not a log that agrees with it."""
    tpdo = [f for f in frames if f.kind == "TPDO1"]
    if not tpdo:
        return ("the log holds no drive feedback (TPDO) frames, only the host's: there is nothing to compare "
                "the model with")
    before = sum(1 for f in tpdo if f.t_ns < 0)
    after = sum(1 for f in tpdo if f.t_ns >= stop_ns)
    return (f"none of the log's {len(tpdo)} feedback (TPDO) frames lies in the replayed time range 0 .. "
            f"{stop_ns / 1e9:g} s: {before} before the time origin ({origin.describe()}), {after} at or after "
            "the end (set --offset or --duration)")


def compare(recorded: Sequence[LogFrame], model: Sequence[LogFrame], db: Any, net: Any, stop_ns: int,
            default_tol: float | None = None, rules: Sequence[tuple[str, float]] = ()) -> dict[str, Any]:
    """Recorded TPDOs against the model's, paired per identifier within half a control
    period of each other; per signal the largest |model - recorded| and the first
    recorded time the difference exceeds the signal's tolerance."""
    half = net.period_ns // 2
    rec_tpdo = [f for f in recorded if f.kind == "TPDO1" and f.t_ns < stop_ns]
    mod_by_id: dict[int, list[LogFrame]] = {}
    for f in model:
        if f.kind == "TPDO1":
            mod_by_id.setdefault(f.frame_id, []).append(f)
    rec_by_id: dict[int, list[LogFrame]] = {}
    for f in rec_tpdo:
        rec_by_id.setdefault(f.frame_id, []).append(f)
    log_end = max((f.t_ns for f in recorded), default=0)

    signals: dict[str, dict[str, Any]] = {}
    compared = missing = extra = 0
    max_shift = 0
    for fid in sorted(set(rec_by_id) | set(mod_by_id)):
        msg = db.get_message_by_frame_id(fid)
        rs, ms = rec_by_id.get(fid, []), mod_by_id.get(fid, [])
        ms_t = [f.t_ns for f in ms]
        used = [False] * len(ms)
        pairs = []
        for r in rs:
            j = bisect.bisect_left(ms_t, r.t_ns - half)
            while j < len(ms) and used[j]:
                j += 1
            if j < len(ms) and abs(ms_t[j] - r.t_ns) <= half:
                used[j] = True
                pairs.append((r, ms[j]))
            else:
                missing += 1
        extra += sum(1 for u, f in zip(used, ms) if not u and f.t_ns <= log_end + half)
        compared += len(pairs)
        for sig in msg.signals:
            name = f"{msg.name}.{sig.name}"
            signals[name] = {"unit": sig.unit or "", "tolerance": _tolerance(name, sig.scale, default_tol, list(rules)),
                             "max_error": 0.0, "max_error_at_s": None, "first_beyond_s": None,
                             "first_beyond_error": None, "frames": len(pairs)}
        for r, m in pairs:
            max_shift = max(max_shift, abs(m.t_ns - r.t_ns))
            if r.data == m.data:
                continue
            vr = msg.decode(r.data, decode_choices=False)
            vm = msg.decode(m.data, decode_choices=False)
            for sig in msg.signals:
                s = signals[f"{msg.name}.{sig.name}"]
                e = float(vm[sig.name]) - float(vr[sig.name])
                if abs(e) > s["max_error"]:
                    s["max_error"], s["max_error_at_s"] = abs(e), r.t_ns / 1e9
                if s["first_beyond_s"] is None and abs(e) > s["tolerance"] + 1e-12 * abs(sig.scale):
                    s["first_beyond_s"], s["first_beyond_error"] = r.t_ns / 1e9, e

    def key(f: LogFrame) -> tuple:
        return f.t_ns, f.bus, f.frame_id, f.data

    # bit for bit: every model frame (all kinds) as recorded, to the ns
    identical = [key(f) for f in model] == [key(f) for f in recorded if f.t_ns < stop_ns]
    beyond = sorted(((s["first_beyond_s"], n) for n, s in signals.items() if s["first_beyond_s"] is not None))
    return {
        "duration_s": stop_ns / 1e9,
        "ok": not beyond and missing == 0,
        "identical": identical,
        "first_beyond": {"signal": beyond[0][1], "time_s": beyond[0][0]} if beyond else None,
        "frames_feedback": {"recorded": len(rec_tpdo), "compared": compared, "missing_in_model": missing,
                            "extra_in_model": extra, "max_time_shift_s": max_shift / 1e9},
        "signals": signals,
    }


def format_report(report: dict[str, Any]) -> str:
    """The report as a table: signals with a difference, flagged ones first."""
    fh, ff = report["frames_host"], report["frames_feedback"]
    lines = [f"replay of {report['log']} against scenario {report['scenario']} "
             f"({report['duration_s']:g} s simulated)",
             f"host frames replayed: {fh['replayed']} of {fh['in_log']} in the log"
             + (f" ({fh['after_end']} after the end)" if fh["after_end"] else ""),
             f"feedback frames (TPDO): {ff['recorded']} recorded, {ff['compared']} compared, "
             f"{ff['missing_in_model']} missing in the model, {ff['extra_in_model']} extra in the model, "
             f"largest time shift {ff['max_time_shift_s'] * 1e6:g} us"]
    skipped = {k: n for k, n in report.get("frames_skipped", {}).items() if n}
    if skipped:
        lines.append("skipped (no data for the drives): " + ", ".join(f"{n} {k} frame(s)" for k, n in skipped.items()))
    origin = report.get("time_origin")
    if origin:
        lines.insert(1, f"time origin: {origin['rule']}, offset {report['offset_s']:.9g} s ({origin['why']})")
    if report.get("nothing_compared"):
        return "\n".join(lines + [f"result: NOTHING COMPARED: {report['nothing_compared']}"])
    sig = report["signals"]
    diff = [(n, s) for n, s in sig.items() if s["max_error"] > 0]
    diff.sort(key=lambda x: (x[1]["first_beyond_s"] is None, x[1]["first_beyond_s"] or 0.0, x[0]))
    if diff:
        w = max(len("signal"), *(len(n) for n, _ in diff))
        lines.append("")
        lines.append(f"{'signal':<{w}}  {'unit':<6} {'tolerance':>10} {'max error':>11} {'at [s]':>9} "
                     f"{'first beyond [s]':>16} {'frames':>6}")
        for n, s in diff:
            fb = f"{s['first_beyond_s']:.6f}" if s["first_beyond_s"] is not None else "-"
            at = f"{s['max_error_at_s']:.6f}" if s["max_error_at_s"] is not None else "-"
            lines.append(f"{n:<{w}}  {s['unit']:<6} {s['tolerance']:>10.4g} {s['max_error']:>11.5g} {at:>9} "
                         f"{fb:>16} {s['frames']:>6}")
    rest = len(sig) - len(diff)
    lines.append("")
    lines.append(f"{rest} of {len(sig)} signals without any difference" if diff
                 else f"all {len(sig)} signals without any difference")
    if report["identical"]:
        lines.append("the model's traffic reproduces the log bit for bit")
    fb = report["first_beyond"]
    lines.append("result: " + ("feedback within tolerance" if report["ok"] else
                               f"DIFFERENT (first: {fb['signal']} at {fb['time_s']:.6f} s)" if fb else
                               "DIFFERENT (recorded feedback missing in the model)"))
    return "\n".join(lines)
