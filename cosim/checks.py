"""The checks of a run: what a designer asks of the springs, motors and gains.

Each check returns {passed, value, limit, ...} from the recorded time series; limits come
from the actuators (torque saturation), the paper (hinge limit), the quasi-static design
(spring torques, required drive torque) and the scenario (tolerances).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

# A contact carrying less than this is effectively off the wall (the model's own noise
# floor, far below the newtons of clamping): its bristle state says nothing about slip.
LOADED_N = 0.05


def _cols(data: dict[str, np.ndarray], suffix: str, prefix: str = "") -> list[str]:
    return [k for k in data if k.endswith(suffix) and k.startswith(prefix)]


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


def drive_torque(data, tau_max: float, required: float) -> dict[str, Any]:
    cols = _cols(data, ".tau_out", "drive_")
    peak = float(max(np.max(np.abs(data[c])) for c in cols))
    sat = float(max(np.max(data[c.replace("tau_out", "saturated")]) for c in cols))
    return {"passed": bool(peak <= tau_max * 1.01 and sat < 0.5), "value": peak, "limit": tau_max,
            "unit": "N m", "design_required_Nm": required, "peak_saturation_indicator": sat,
            "note": "peak |drive torque| over the 6 crawler drives vs the 1 N m saturation; "
                    "design_required_Nm is the quasi-static torque per motor for climbing"}


def _tracks(slides: list[str]) -> dict[str, list[str]]:
    """Slide columns grouped by track: a module's contacts on one wall ("M1.c2.own" and
    "M1.2.own" belong to track "M1.own"). One drive pair moves the whole track."""
    out: dict[str, list[str]] = {}
    for c in slides:
        name = c[len("robot."):-len(".slide")]
        module, *_, wall = name.split(".")
        out.setdefault(f"{module}.{wall}", []).append(c)
    return out


def _spans(hit: np.ndarray, t: np.ndarray) -> dict[str, float]:
    k = np.flatnonzero(hit)
    return {"first_s": float(t[k[0]]), "last_s": float(t[k[-1]]), "fraction": float(len(k) / len(t))}


def no_slip(data, t: np.ndarray, from_s: float = 0.0) -> dict[str, Any]:
    """Gross slip of the crawler tracks from from_s on (before it, the model settles from
    the quasi-static posture onto its compliant contacts: not a property of the robot).

    A track slips when every loaded contact of it slides at once: its traction has
    reached mu times its normal force, the track's friction cone. A single lightly
    loaded contact sliding while the others stick (partial slip: the track's load moves
    to the contacts that hold) does not move the track; it is listed under
    partial_slip, as information.
    """
    slides = _cols(data, ".slide", "robot.")
    active = t >= from_s
    worst, where, partial = 0.0, [], []
    for track, cols in _tracks(slides).items():
        loaded = np.array([data[c[:-len("slide")] + "N"] > LOADED_N for c in cols])
        sliding = np.array([data[c] > 0 for c in cols]) & loaded
        gross = active & np.any(loaded, axis=0) & np.all(sliding | ~loaded, axis=0)
        if np.any(gross):
            where.append({"track": track, **_spans(gross, t)})
            worst = max(worst, where[-1]["fraction"])
        for c, s in zip(cols, sliding):
            if np.any(s & active & ~gross):
                partial.append({"contact": c[len("robot."):-len(".slide")], **_spans(s & active & ~gross, t)})
    return {"passed": not where, "value": worst, "limit": 0.0, "unit": "fraction of run", "from_s": from_s,
            "slipping": where, "partial_slip": partial,
            "note": "tracks (a module's contacts on one wall) whose loaded contacts all slid at mu N at once; "
                    "partial_slip: single contacts that slid while the rest of their track held"}


def hinge_limits(data, limit_rad: float) -> dict[str, Any]:
    cols = [c for c in data if c.startswith("robot.") and c.endswith(".q") and ".H" in c]
    if not cols:
        return {"passed": True, "value": 0.0, "limit": math.degrees(limit_rad), "unit": "deg",
                "note": "rigid modules: no hinges"}
    peak = float(max(np.max(np.abs(data[c])) for c in cols))
    return {"passed": bool(peak <= limit_rad), "value": math.degrees(peak), "limit": math.degrees(limit_rad),
            "unit": "deg", "note": "largest |SEA hinge angle|"}


def straight_window(net, s_lead: np.ndarray, robot_length: float, samples: int = 9) -> np.ndarray:
    """Samples where the whole robot (arc lengths s_lead - robot_length .. s_lead) lies in
    straight pipe of one diameter: the straight-pipe design and the speed command apply
    there; in a bend or a cone the springs and tracks do other work."""
    span = s_lead[:, None] - np.linspace(0.0, robot_length, samples)[None, :]
    span = np.clip(span, 0.0, net.total_length).ravel()
    kappa = np.abs(net.curvature(span)).reshape(len(s_lead), samples)
    slope = np.abs(net.diameter_slope(span)).reshape(len(s_lead), samples)
    return np.all((kappa < 1e-9) & (slope < 1e-9), axis=1)


def spring_torques(data, window: np.ndarray, quasi_static: np.ndarray, tol: float) -> dict[str, Any]:
    """Mean passive joint torques in the window vs the quasi-static ones.

    quasi_static is (n, 4): the moments the same springs give in the straight-pipe
    posture of the local diameter (cosim.design), per sample; at the design diameter
    these are the LP's torques."""
    if not np.any(window):
        return {"passed": False, "value": None, "limit": tol, "note": "no steady climbing window in straight pipe"}
    got = np.array([np.mean(data[f"robot.J{k}.tau"][window]) for k in (1, 2, 3, 4)])
    want = np.mean(np.asarray(quasi_static, dtype=float)[window], axis=0)
    rel = np.abs(got - want) / np.maximum(np.abs(want), 1e-6)
    return {"passed": bool(np.all(rel <= tol)), "value": float(np.max(rel)), "limit": tol, "unit": "relative",
            "dynamic_Nm": got.tolist(), "quasi_static_Nm": want.tolist(),
            "note": "mean passive joint torques J1..J4 in steady crawling in straight pipe vs the quasi-static "
                    "moments of the same springs in that pipe (the LP design at its diameter)"}


def velocity_tracking(data, window: np.ndarray, v_cmd: np.ndarray, tol: float) -> dict[str, Any]:
    if not np.any(window):
        return {"passed": False, "value": None, "limit": tol, "note": "no steady climbing window"}
    err = np.abs(data["robot.ref.v"][window] - v_cmd[window])
    return {"passed": bool(np.max(err) <= tol), "value": float(np.max(err)), "limit": tol, "unit": "m/s",
            "note": "max |robot speed - commanded track speed| in steady crawling in straight pipe"}


def climbs(distance: float, wanted: float) -> dict[str, Any]:
    return {"passed": bool(distance >= 0.9 * wanted), "value": distance, "limit": 0.9 * wanted, "unit": "m",
            "note": "distance along the pipe vs 90 % of the commanded distance"}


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
    expected, late, missing, spurious, worst = {}, [], [], [], 0
    for i, lk in enumerate(net.links):
        wins = _windows(net, i, ("drop", "bus_off"))
        trips = list(lk.node.watchdog_trips)
        for a, b in wins:
            in_win = [x for x in trips if a < x <= b + limit]
            trips = [x for x in trips if x not in in_win]
            if not timeout or b - a <= limit or not _enabled_at(data, t, lk.fmu, a):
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
    if not expected and not missing and not spurious:
        return {"passed": True, "value": None, "limit": limit / 1e9, "unit": "s",
                "note": "no fault cut a drive's setpoints for longer than its RPDO timeout"}
    return {"passed": not (late or missing or spurious), "value": worst / 1e9, "limit": limit / 1e9, "unit": "s",
            "rpdo_timeout_s": timeout / 1e9, "drives": expected, "not_stopped": missing, "late_or_unseen": late,
            "unexpected_trips": spurious,
            "note": "setpoints cut -> RPDO watchdog quick stop: worst delay from the cut to the trip vs "
                    "timeout + one control period; EMCY 0x8250 and the stopped state seen by the host"}


def holds_on_springs(net, data, t: np.ndarray, limit_m: float) -> dict[str, Any]:
    """While the watchdog has the drives stopped (first trip to all of them enabled again),
    the robot does not slide back: largest drop of the position below its running maximum."""
    trips = {lk.fmu: lk.node.watchdog_trips[0] for lk in net.links if lk.node.watchdog_trips}
    if not trips:
        return {"passed": True, "value": None, "limit": limit_m, "unit": "m", "note": "no watchdog stop"}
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
    return {"passed": bool(back <= limit_m), "value": back, "limit": limit_m, "unit": "m",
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
        return {"passed": True, "value": None, "limit": limit / 1e9, "unit": "s",
                "note": "no fault silenced a drive; no heartbeat reported missing"}
    ok = not (missing or spurious) and worst <= limit
    return {"passed": ok, "value": worst / 1e9, "limit": limit / 1e9, "unit": "s",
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
        return {"passed": not outside, "value": 0, "limit": 0, "unit": "frames", "setpoints_out_of_range": outside,
                "note": "no corrupted frames injected"}
    return {"passed": bool(got == n and not outside), "value": got, "limit": n, "unit": "frames",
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
