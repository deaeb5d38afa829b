"""The checks of a run: what a designer asks of the springs, motors and gains.

Each check returns {passed, value, unit, limit, limit_source, note, ...} from the
recorded time series: `value` is the measured quantity the verdict compares with
`limit`, and `limit_source` says where the limit comes from (the actuators' ratings,
the paper, the quasi-static design, the scenario's tolerances).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

# A contact carrying less than this is effectively off the wall (the model's own noise
# floor, far below the newtons of clamping): its slip says nothing about the track's.
LOADED_N = 0.05


def _cols(data: dict[str, np.ndarray], suffix: str, prefix: str = "") -> list[str]:
    return [k for k in data if k.endswith(suffix) and k.startswith(prefix)]


def _dt(t: np.ndarray) -> np.ndarray:
    """Length of the interval each sample stands for (s): the step that starts there."""
    return np.diff(t, append=t[-1]) if t.size else t


def _longest_spell(hit: np.ndarray, t: np.ndarray) -> float:
    """Longest uninterrupted time (s) for which `hit` holds."""
    if not np.any(hit):
        return 0.0
    edges = np.diff(np.r_[0, hit.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    dt = np.cumsum(np.r_[0.0, _dt(t)])
    return float(np.max(dt[stops] - dt[starts]))


def steady_window(t: np.ndarray, v_cmd: np.ndarray, speed: float, settle_s: float = 0.15) -> np.ndarray:
    """Samples where the command has been at the crawl speed for settle_s."""
    # 1e-4 m/s: the command crossed the bus as a scaled integer (0.002 rad/s steps of the
    # crawler's target velocity, 5e-5 m/s of track speed); far below any speed error checked
    at = np.abs(v_cmd - speed) <= 1e-4
    ok = np.zeros_like(at)
    start = None
    for k, a in enumerate(at):
        if a and start is None:
            start = t[k]
        if not a:
            start = None
        ok[k] = a and start is not None and t[k] - start >= settle_s
    return ok


def drive_torque(data, t: np.ndarray, window: np.ndarray, tau_max: float, required: np.ndarray | None,
                 saturation_max_s: float) -> dict[str, Any]:
    """The crawler drives against their torque limit: peak, RMS, time in saturation, the
    margin to the limit, and the steady-crawl mean against the quasi-static need.

    Fails when one drive stays saturated longer than saturation_max_s at a stretch (a
    current limit held that long is no longer a transient: the drive is stalled or
    undersized), or when its torque exceeds the limit (the limit did not hold).
    required: (n, 6) quasi-static torque per drive and sample (None where unknown)."""
    cols = _cols(data, ".tau_out", "drive_")
    tau = np.array([data[c] for c in cols])
    sat = np.array([data[c.replace("tau_out", "saturated")] > 0.5 for c in cols])
    peak = float(np.max(np.abs(tau)))
    rms = np.sqrt(np.mean(tau ** 2, axis=1))
    spells = [_longest_spell(s, t) for s in sat]
    total = [float(np.sum(_dt(t)[s])) for s in sat]
    steady = None
    if np.any(window):
        mean = tau[:, window].mean(axis=1)
        need = None if required is None else np.asarray(required)[window].mean(axis=0)
        steady = {"mean_Nm": mean.tolist(), "quasi_static_Nm": None if need is None else need.tolist(),
                  "ratio": None if need is None else [float(m / q) if abs(q) > 1e-3 else None
                                                      for m, q in zip(mean, need)],
                  "note": "steady crawling in straight pipe. The quasi-static need is the traction at the "
                          "sprocket; the drive's torque k_t N i also covers its motor friction and gear loss. "
                          "The ratio is left out where the need is below 1 mN m (no gravity along the pipe)"}
    worst = int(np.argmax(spells))
    return {"passed": bool(max(spells) <= saturation_max_s and peak <= tau_max * 1.01),
            "value": max(spells), "unit": "s", "limit": saturation_max_s,
            "limit_source": "[checks] saturation_max_s: longest time a drive may hold its current limit",
            "drive": cols[worst].split(".")[0], "peak_Nm": peak, "tau_max_Nm": tau_max,
            "margin_Nm": tau_max - peak, "margin_fraction": (tau_max - peak) / tau_max,
            "rms_Nm": {c.split(".")[0]: float(r) for c, r in zip(cols, rms)},
            "time_saturated_s": {c.split(".")[0]: v for c, v in zip(cols, total)},
            "steady": steady,
            "note": "longest stretch of current-limit saturation over the 6 crawler drives (indicator > 0.5), "
                    "and the peak |torque| against the drives' tau_max (DriveMotor parameter)"}


def _tracks(cols: list[str]) -> dict[str, list[str]]:
    """v_slip columns grouped by track: a module's contacts on one wall ("M1.c2.own" and
    "M1.2.own" belong to track "M1.own"). One drive pair moves the whole track."""
    out: dict[str, list[str]] = {}
    for c in cols:
        module, *_, wall = c[len("robot."):-len(".v_slip")].split(".")
        out.setdefault(f"{module}.{wall}", []).append(c)
    return out


def no_slip(data, t: np.ndarray, from_s: float, limit_m: float, limit_source: str) -> dict[str, Any]:
    """Gross slip of every crawler track from from_s on (before it, the model settles from
    the quasi-static posture onto its compliant contacts: not a property of the robot).

    A track slips while all its loaded contacts slide the same way: its traction is at mu
    times its normal force (the track's friction cone), and its slip speed is the
    smallest of theirs. Integrated over time that is the track's gross slip (m). A contact
    sliding while the rest of its track holds (partial slip: the load moves to the
    contacts that hold) does not move the track; it is listed apart, with its distance.
    """
    active = t >= from_s
    dt = _dt(t) * active
    tracks, partial = {}, []
    for track, cols in _tracks(_cols(data, ".v_slip", "robot.")).items():
        v = np.array([data[c] for c in cols])
        loaded = np.array([data[c[:-len("v_slip")] + "N"] > LOADED_N for c in cols])
        same = np.any(loaded, axis=0) & (np.all((v > 0) | ~loaded, axis=0) | np.all((v < 0) | ~loaded, axis=0))
        slowest = np.where(same, np.min(np.where(loaded, np.abs(v), np.inf), axis=0), 0.0)
        speed = slowest * np.sign(np.sum(v * loaded, axis=0))
        gross = float(np.sum(np.abs(speed) * dt))
        tracks[track] = {"gross_slip_m": gross, "net_slip_m": float(np.sum(speed * dt)),
                         "peak_slip_speed_m_s": float(np.max(np.abs(speed) * active, initial=0.0)),
                         "bristle_saturated_fraction": _bristle_fraction(data, cols, loaded, active)}
        for c, vc, lc in zip(cols, v, loaded):
            own = float(np.sum(np.abs(vc - speed) * lc * dt))
            if own > 1e-6:
                partial.append({"contact": c[len("robot."):-len(".v_slip")], "slip_m": own})
    worst = max(tracks, key=lambda k: tracks[k]["gross_slip_m"]) if tracks else None
    value = tracks[worst]["gross_slip_m"] if worst else 0.0
    return {"passed": bool(value <= limit_m), "value": value, "unit": "m", "limit": limit_m,
            "limit_source": limit_source, "track": worst,
            "peak_slip_speed_m_s": max((v["peak_slip_speed_m_s"] for v in tracks.values()), default=0.0),
            "from_s": from_s, "tracks": tracks, "partial_slip": partial,
            "note": "largest gross slip of a track (a module's contacts on one wall) along the wall, integrated "
                    "from the slip speed its loaded contacts share; partial_slip: single contacts that slid "
                    "while the rest of their track held; bristle_saturated_fraction: time with any saturated "
                    "bristle, a diagnostic"}


def _bristle_fraction(data, cols: list[str], loaded: np.ndarray, active: np.ndarray) -> float:
    flags = np.array([data[c[:-len("v_slip")] + "slide"] > 0 for c in cols]) & loaded
    n = int(np.count_nonzero(active))
    return float(np.count_nonzero(np.any(flags, axis=0) & active) / n) if n else 0.0


def hinge_limits(data, t: np.ndarray, limit_rad: float) -> dict[str, Any]:
    """The fold hinges against their stop: margin of the largest |angle| to the limit and
    the time any hinge spent at or beyond it."""
    cols = [c for c in data if c.startswith("robot.") and c.endswith(".q") and ".H" in c]
    base = {"unit": "deg", "limit": math.degrees(limit_rad),
            "limit_source": "[checks] hinge_limit_deg (paper Sec. II-A: the 35 deg fold stop)"}
    if not cols:
        return {"passed": True, "value": None, **base, "note": "rigid modules: no hinges"}
    q = np.abs(np.array([data[c] for c in cols]))
    peak = float(q.max())
    on_stop = np.any(q >= limit_rad, axis=0)
    return {"passed": bool(peak <= limit_rad), "value": math.degrees(peak), **base,
            "hinge": cols[int(np.argmax(q.max(axis=1)))][len("robot."):-len(".q")],
            "margin_deg": math.degrees(limit_rad - peak), "time_on_stop_s": float(np.sum(_dt(t)[on_stop])),
            "note": "largest |SEA hinge angle| against the fold stop"}


def straight_window(net, s_lead: np.ndarray, robot_length: float, samples: int = 9) -> np.ndarray:
    """Samples where the whole robot (arc lengths s_lead - robot_length .. s_lead) lies in
    straight pipe of one diameter: the straight-pipe design and the speed command apply
    there; in a bend or a cone the springs and tracks do other work."""
    span = s_lead[:, None] - np.linspace(0.0, robot_length, samples)[None, :]
    span = np.clip(span, 0.0, net.total_length).ravel()
    kappa = np.abs(net.curvature(span)).reshape(len(s_lead), samples)
    slope = np.abs(net.diameter_slope(span)).reshape(len(s_lead), samples)
    return np.all((kappa < 1e-9) & (slope < 1e-9), axis=1)


def _module_sums(data, suffix: str, wall: str = "own") -> np.ndarray:
    """(3, n) per-module sums of the contact columns of one wall ending in suffix."""
    return np.array([sum(data[c] for c in _cols(data, f".{wall}.{suffix}", f"robot.M{i}.")) for i in (1, 2, 3)])


def contact_forces(data, window: np.ndarray, qs: dict[str, Any], scale_N: float, tol: float) -> dict[str, Any]:
    """Each module's normal and traction force in steady straight-pipe crawling against
    the quasi-static model's for the same springs and traction sharing.

    qs: per sample (n, 3) 'normal' and 'traction' and (n, 4) 'spring_moments' (NaN where
    the quasi-static model has no answer, and 'why_not' says why). Errors are relative to the
    quasi-static force or to scale_N, whichever is larger (a module's share of the
    robot's weight: the traction a module carries in a vertical climb; in a horizontal
    pipe the quasi-static traction is zero)."""
    base = {"unit": "relative", "limit": tol,
            "limit_source": "[checks] contact_force_tolerance, against cosim.design.module_forces"}
    if not np.any(window):
        return {"passed": False, "value": None, **base, "note": "no steady crawling in straight pipe to compare"}
    if not np.all(np.isfinite(qs["normal"][window])):
        return {"passed": False, "value": None, **base, "note": qs["why_not"]}
    got = {"normal": _module_sums(data, "N")[:, window].mean(axis=1),
           "traction": _module_sums(data, "F")[:, window].mean(axis=1)}
    want = {k: qs[k][window].mean(axis=0) for k in got}
    err = {k: np.abs(got[k] - want[k]) / np.maximum(np.abs(want[k]), scale_N) for k in got}
    worst = max(float(e.max()) for e in err.values())
    springs = np.array([np.mean(data[f"robot.J{k}.tau"][window]) for k in (1, 2, 3, 4)])
    opp = _module_sums(data, "N", "opp")
    return {"passed": bool(worst <= tol), "value": worst, **base,
            "dynamic_normal_N": got["normal"].tolist(), "quasi_static_normal_N": want["normal"].tolist(),
            "dynamic_traction_N": got["traction"].tolist(), "quasi_static_traction_N": want["traction"].tolist(),
            "relative_error_normal": err["normal"].tolist(), "relative_error_traction": err["traction"].tolist(),
            "error_scale_N": scale_N, "opposite_wall_normal_N": opp[:, window].mean(axis=1).tolist(),
            "spring_moments": {"dynamic_Nm": springs.tolist(),
                               "quasi_static_Nm": qs["spring_moments"][window].mean(axis=0).tolist(),
                               "note": "diagnostic: with q fixed by the pipe, the moments follow the geometry"},
            "note": "mean own-wall normal and traction force per module (M1..M3) in steady crawling in straight "
                    "pipe vs the quasi-static equilibrium of the same springs with equal traction sharing "
                    "(what identical velocity-controlled drives make)"}


def velocity_tracking(data, window: np.ndarray, v_cmd: np.ndarray, tol: float) -> dict[str, Any]:
    base = {"unit": "m/s", "limit": tol, "limit_source": "[checks] velocity_tolerance_m_s"}
    if not np.any(window):
        return {"passed": False, "value": None, **base, "note": "no steady crawling in straight pipe"}
    err = np.abs(data["robot.ref.v"][window] - v_cmd[window])
    return {"passed": bool(np.max(err) <= tol), "value": float(np.max(err)), **base,
            "note": "max |robot speed - commanded track speed| in steady crawling in straight pipe"}


def climbs(distance: float, wanted: float) -> dict[str, Any]:
    """Travel along the pipe in the commanded direction against 90 % of the command."""
    sign = -1.0 if wanted < 0 else 1.0
    return {"passed": bool(sign * distance >= 0.9 * abs(wanted)), "value": distance, "unit": "m",
            "limit": 0.9 * wanted, "limit_source": "90 % of the commanded distance ([gait] stop_after_m, or the "
                                                 "integral of the speed command)",
            "note": "distance along the pipe (negative: towards its start)"}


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


def _enabled_at(data, t: np.ndarray, fmu: str, t_ns: int) -> bool:
    col = data.get(f"can.enabled.{fmu}")
    if col is None:
        return True
    k = max(int(np.searchsorted(t, t_ns / 1e9)) - 1, 0)
    return bool(col[k] > 0.5)


def watchdog_stopped(net, data, t: np.ndarray) -> dict[str, Any]:
    """Every drive whose setpoints were cut for longer than its RPDO timeout (plus one
    control period of detection) while enabled: watchdog fired within timeout + one period
    of the cut, EMCY 0x8250 reached the host, and the host saw the drive stop (Quick stop
    active, or Fault with 0x6007 = 1). No watchdog fired outside a cut."""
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
            if b - a <= limit or not _enabled_at(data, t, lk.fmu, a):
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
            "limit": limit / 1e9, "unit": "s", "limit_source": source, "rpdo_timeout_s": timeout / 1e9, "drives": expected, "not_stopped": missing, "late_or_unseen": late,
            "unexpected_trips": spurious,
            "note": "setpoints cut -> RPDO watchdog quick stop: worst delay from the cut to the trip vs "
                    "timeout + one control period; EMCY 0x8250 and the stopped state seen by the host"}


_HOLD = "[checks] hold_drift_m"
_HEARTBEAT = "host's consumer heartbeat time ([can] heartbeat_consumer_ms, 0x1016) + one control period"
_BAD_FRAMES = "every corrupted frame a receiver can tell from the DBC is bad"


def holds_on_springs(net, data, t: np.ndarray, limit_m: float) -> dict[str, Any]:
    """While the watchdog has the drives stopped (first trip to all of them enabled again),
    the robot does not slide back: largest drop of the position below its running maximum."""
    trips = {lk.fmu: lk.node.watchdog_trips[0] for lk in net.links if lk.node.watchdog_trips}
    if not trips:
        return {"passed": True, "value": None, "limit": limit_m, "unit": "m", "limit_source": _HOLD,
                "note": "no watchdog stop"}
    t0 = min(trips.values()) / 1e9
    k0 = int(np.searchsorted(t, t0))
    k1 = len(t)
    cols = [data[f"can.enabled.{f}"] for f in trips if f"can.enabled.{f}" in data]
    if cols:
        on = np.all(np.vstack(cols) > 0.5, axis=0)
        after = np.flatnonzero(on[k0 + 1:])
        if after.size:
            k1 = k0 + 1 + int(after[0])
    s = data["robot.ref.s"][k0:k1 + 1]
    back = float(np.max(np.maximum.accumulate(s) - s)) if s.size else 0.0
    v = data["robot.ref.v"][k0:k1 + 1]
    return {"passed": bool(back <= limit_m), "value": back, "limit": limit_m, "unit": "m", "limit_source": _HOLD,
            "window_s": [t0, float(t[min(k1, len(t) - 1)])], "travel_while_stopping_m": float(s.max() - s[0]),
            "speed_at_end_m_s": float(v[-1]) if v.size else None,
            "note": "largest slide back along the pipe while the drives are stopped by their watchdog"}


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


def bad_frames_rejected(net, data) -> dict[str, Any]:
    """Corrupted frames that the DBC shows to be bad (wrong DLC, undecodable, out of range)
    are all refused and counted by their receivers, and no setpoint output ever left its
    signal's range."""
    rep = net.fault_report()
    outside = []
    for lk in net.links:
        col = data.get(f"can.{lk.setpoint_port}")
        if col is not None and not lk.position_mode and np.any((col < lk.lo) | (col > lk.hi) | ~np.isfinite(col)):
            outside.append(lk.fmu)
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


def fault_checks(net, data, t: np.ndarray, hold_drift_m: float) -> dict[str, dict[str, Any]]:
    """The checks of a CAN run with injected faults."""
    return {
        "watchdog_stopped_drives": watchdog_stopped(net, data, t),
        "robot_holds_on_springs": holds_on_springs(net, data, t, hold_drift_m),
        "host_saw_missing_heartbeat": missing_heartbeat(net),
        "bad_frames_rejected": bad_frames_rejected(net, data),
    }
