"""The checks of a run: what a designer asks of the springs, motors and gains.

Each check returns {passed, value, unit, limit, limit_source, note, ...} from the
recorded time series: `value` is the measured quantity the verdict compares with
`limit`, and `limit_source` says where the limit comes from (the actuators' ratings,
the paper, the quasi-static design, the scenario's tolerances).

The checks read a run in blocks of rows (cosim.master.iter_results), so their memory
does not grow with the length of the run: each is a class with `columns` (what it
reads), `update(block)` and `result()`. The functions of the same names run one on
whole arrays.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# A contact carrying less than this is effectively off the wall (the model's own noise
# floor, far below the newtons of clamping): its slip says nothing about the track's.
LOADED_N = 0.05


@dataclass
class Block:
    """Consecutive rows of a run: the columns, time, the length of the step that starts
    at each row (0 for the run's last row), and what the run knows of them: steady
    crawling in straight pipe (window) and the quasi-static model per row (qs)."""

    data: dict[str, np.ndarray]
    t: np.ndarray
    dt: np.ndarray
    window: np.ndarray
    qs: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def whole(cls, data: dict[str, np.ndarray], t: np.ndarray, window: np.ndarray | None = None,
              qs: dict[str, Any] | None = None) -> Block:
        dt = np.diff(t, append=t[-1]) if t.size else t
        return cls(data, t, dt, np.zeros(t.size, bool) if window is None else window, qs or {})


def _cols(names, suffix: str, prefix: str = "") -> list[str]:
    return [k for k in names if k.endswith(suffix) and k.startswith(prefix)]


def _spells(hit: np.ndarray, dt: np.ndarray, carry: float) -> tuple[float, float]:
    """(longest uninterrupted time `hit` holds in the block, counting `carry` s of a spell
    that was running when it began; the time of the spell still running at its end)."""
    if not hit.size:
        return carry, carry
    edges = np.diff(np.r_[0, hit.astype(np.int8), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if not starts.size:
        return carry, 0.0
    cs = np.cumsum(np.r_[0.0, dt])
    lengths = cs[stops] - cs[starts]
    if hit[0]:
        lengths[0] += carry
    return float(np.max(lengths)), float(lengths[-1]) if hit[-1] else 0.0


class SteadyWindow:
    """Rows where the command has been at the crawl speed for settle_s (across blocks)."""

    def __init__(self, speed: float, settle_s: float = 0.15):
        self.speed, self.settle_s = speed, settle_s
        self._since: float | None = None

    def __call__(self, t: np.ndarray, v_cmd: np.ndarray) -> np.ndarray:
        # 1e-4 m/s: the command crossed the bus as a scaled integer (0.002 rad/s steps of the
        # crawler's target velocity, 5e-5 m/s of track speed); far below any speed error checked
        at = np.abs(v_cmd - self.speed) <= 1e-4
        ok = np.zeros_like(at)
        for k, a in enumerate(at.tolist()):
            if not a:
                self._since = None
                continue
            if self._since is None:
                self._since = float(t[k])
            ok[k] = t[k] - self._since >= self.settle_s
        return ok


def steady_window(t: np.ndarray, v_cmd: np.ndarray, speed: float, settle_s: float = 0.15) -> np.ndarray:
    """Samples where the command has been at the crawl speed for settle_s."""
    return SteadyWindow(speed, settle_s)(t, v_cmd)


# -- the crawler drives ---------------------------------------------------------------

class DriveTorque:
    """The crawler drives against their torque limit: peak, RMS, time in saturation, the
    margin to the limit, and the steady-crawl mean against the quasi-static need.

    Fails when one drive stays saturated longer than saturation_max_s at a stretch (a
    current limit held that long is no longer a transient: the drive is stalled or
    undersized), or when its torque exceeds the limit (the limit did not hold). The
    quasi-static torque per drive comes in each block's qs['drive_torque'] (n, drives)."""

    def __init__(self, names, tau_max: float, saturation_max_s: float):
        self.drives = [c.split(".")[0] for c in _cols(names, ".tau_out", "drive_")]
        self.columns = [f"{d}.{k}" for d in self.drives for k in ("tau_out", "saturated")]
        self.tau_max, self.saturation_max_s = tau_max, saturation_max_s
        n = len(self.drives)
        self.peak, self.sumsq, self.rows = 0.0, np.zeros(n), 0
        self.longest, self.running, self.total = np.zeros(n), np.zeros(n), np.zeros(n)
        self.steady, self.need, self.steady_rows = np.zeros(n), np.zeros(n), 0

    def update(self, b: Block) -> None:
        tau = np.array([b.data[f"{d}.tau_out"] for d in self.drives])
        sat = np.array([b.data[f"{d}.saturated"] > 0.5 for d in self.drives])
        self.peak = max(self.peak, float(np.max(np.abs(tau), initial=0.0)))
        self.sumsq += np.sum(tau ** 2, axis=1)
        self.rows += tau.shape[1]
        for i, hit in enumerate(sat):
            longest, self.running[i] = _spells(hit, b.dt, self.running[i])
            self.longest[i] = max(self.longest[i], longest)
        self.total += (sat * b.dt).sum(axis=1)
        if np.any(b.window):
            self.steady += tau[:, b.window].sum(axis=1)
            need = b.qs.get("drive_torque")
            self.need += np.nan if need is None else np.asarray(need)[b.window].sum(axis=0)
            self.steady_rows += int(np.count_nonzero(b.window))

    def result(self) -> dict[str, Any]:
        steady = None
        if self.steady_rows:
            mean, need = self.steady / self.steady_rows, self.need / self.steady_rows
            known = bool(np.all(np.isfinite(need)))
            steady = {"mean_Nm": mean.tolist(), "quasi_static_Nm": need.tolist() if known else None,
                      "ratio": [float(m / q) if abs(q) > 1e-3 else None for m, q in zip(mean, need)] if known
                      else None,
                      "note": "steady crawling in straight pipe. The quasi-static need is the traction at the "
                              "sprocket; the drive's torque k_t N i also covers its motor friction and gear loss. "
                              "The ratio is left out where the need is below 1 mN m (no gravity along the pipe)"}
        worst = int(np.argmax(self.longest))
        value = float(self.longest[worst])
        rms = np.sqrt(self.sumsq / max(self.rows, 1))
        return {"passed": bool(value <= self.saturation_max_s and self.peak <= self.tau_max * 1.01),
                "value": value, "unit": "s", "limit": self.saturation_max_s,
                "limit_source": "[checks] saturation_max_s: longest time a drive may hold its current limit",
                "drive": self.drives[worst], "peak_Nm": self.peak, "tau_max_Nm": self.tau_max,
                "margin_Nm": self.tau_max - self.peak, "margin_fraction": (self.tau_max - self.peak) / self.tau_max,
                "rms_Nm": dict(zip(self.drives, rms.tolist())),
                "time_saturated_s": dict(zip(self.drives, self.total.tolist())), "steady": steady,
                "note": "longest stretch of current-limit saturation over the 6 crawler drives (indicator > 0.5), "
                        "and the peak |torque| against the drives' tau_max (DriveMotor parameter)"}


def drive_torque(data, t: np.ndarray, window: np.ndarray, tau_max: float, required: np.ndarray | None,
                 saturation_max_s: float) -> dict[str, Any]:
    """DriveTorque over whole arrays; required: (n, drives) quasi-static torque or None."""
    c = DriveTorque(data, tau_max, saturation_max_s)
    c.update(Block.whole(data, t, window, None if required is None else {"drive_torque": required}))
    return c.result()


# -- slip -------------------------------------------------------------------------------

class NoSlip:
    """Gross slip of every crawler track from from_s on (before it, the model settles from
    the quasi-static posture onto its compliant contacts: not a property of the robot).

    A track (a module's contacts on one wall: "M1.c2.own" and "M1.2.own" belong to
    "M1.own"; one drive pair moves it) slips while all its loaded contacts slide the same
    way: its traction is at mu times its normal force (the track's friction cone), and
    its slip speed is the smallest of theirs. Integrated over time that is the track's
    gross slip (m). A contact sliding while the rest of its track holds (partial slip:
    the load moves to the contacts that hold) does not move the track; it is listed
    apart, with its distance."""

    def __init__(self, names, from_s: float):
        self.from_s = from_s
        self.tracks: dict[str, list[str]] = {}
        for c in _cols(names, ".v_slip", "robot."):
            module, *_, wall = c[len("robot."):-len(".v_slip")].split(".")
            self.tracks.setdefault(f"{module}.{wall}", []).append(c[:-len("v_slip")])
        self.columns = [c + k for cs in self.tracks.values() for c in cs for k in ("v_slip", "N", "slide")]
        self.gross = dict.fromkeys(self.tracks, 0.0)
        self.net = dict.fromkeys(self.tracks, 0.0)
        self.peak = dict.fromkeys(self.tracks, 0.0)
        self.flagged = dict.fromkeys(self.tracks, 0)
        self.partial = {c: 0.0 for cs in self.tracks.values() for c in cs}
        self.active_rows = 0

    def update(self, b: Block) -> None:
        active = b.t >= self.from_s
        dt = b.dt * active
        self.active_rows += int(np.count_nonzero(active))
        for track, cols in self.tracks.items():
            v = np.array([b.data[c + "v_slip"] for c in cols])
            loaded = np.array([b.data[c + "N"] > LOADED_N for c in cols])
            same = np.any(loaded, axis=0) & (np.all((v > 0) | ~loaded, axis=0) | np.all((v < 0) | ~loaded, axis=0))
            slowest = np.where(same, np.min(np.where(loaded, np.abs(v), np.inf), axis=0), 0.0)
            speed = slowest * np.sign(np.sum(v * loaded, axis=0))
            self.gross[track] += float(np.sum(np.abs(speed) * dt))
            self.net[track] += float(np.sum(speed * dt))
            self.peak[track] = max(self.peak[track], float(np.max(np.abs(speed) * active, initial=0.0)))
            flags = np.array([b.data[c + "slide"] > 0 for c in cols]) & loaded
            self.flagged[track] += int(np.count_nonzero(np.any(flags, axis=0) & active))
            for c, vc, lc in zip(cols, v, loaded):
                self.partial[c] += float(np.sum(np.abs(vc - speed) * lc * dt))

    def result(self, limit_m: float, limit_source: str) -> dict[str, Any]:
        n = max(self.active_rows, 1)
        tracks = {k: {"gross_slip_m": self.gross[k], "net_slip_m": self.net[k],
                      "peak_slip_speed_m_s": self.peak[k], "bristle_saturated_fraction": self.flagged[k] / n}
                  for k in self.tracks}
        worst = max(tracks, key=lambda k: tracks[k]["gross_slip_m"]) if tracks else None
        value = tracks[worst]["gross_slip_m"] if worst else 0.0
        return {"passed": bool(value <= limit_m), "value": value, "unit": "m", "limit": limit_m,
                "limit_source": limit_source, "track": worst,
                "peak_slip_speed_m_s": max((v["peak_slip_speed_m_s"] for v in tracks.values()), default=0.0),
                "from_s": self.from_s, "tracks": tracks,
                "partial_slip": [{"contact": c[len("robot."):-1], "slip_m": d} for c, d in self.partial.items()
                                 if d > 1e-6],
                "note": "largest gross slip of a track (a module's contacts on one wall) along the wall, "
                        "integrated from the slip speed its loaded contacts share; partial_slip: single contacts "
                        "that slid while the rest of their track held; bristle_saturated_fraction: time with any "
                        "saturated bristle, a diagnostic"}


def no_slip(data, t: np.ndarray, from_s: float, limit_m: float, limit_source: str) -> dict[str, Any]:
    """NoSlip over whole arrays."""
    c = NoSlip(data, from_s)
    c.update(Block.whole(data, t))
    return c.result(limit_m, limit_source)


# -- hinges -----------------------------------------------------------------------------

class HingeLimits:
    """The fold hinges against their stop: margin of the largest |angle| to the limit and
    the time any hinge spent at or beyond it."""

    def __init__(self, names, limit_rad: float):
        self.columns = [c for c in names if c.startswith("robot.") and c.endswith(".q") and ".H" in c]
        self.limit = limit_rad
        self.peak = dict.fromkeys(self.columns, 0.0)
        self.on_stop = 0.0

    def update(self, b: Block) -> None:
        if not self.columns:
            return
        q = np.abs(np.array([b.data[c] for c in self.columns]))
        for c, qc in zip(self.columns, q):
            self.peak[c] = max(self.peak[c], float(qc.max(initial=0.0)))
        self.on_stop += float(np.sum(b.dt[np.any(q >= self.limit, axis=0)]))

    def result(self) -> dict[str, Any]:
        base = {"unit": "deg", "limit": math.degrees(self.limit),
                "limit_source": "[checks] hinge_limit_deg (paper Sec. II-A: the 35 deg fold stop)"}
        if not self.columns:
            return {"passed": True, "value": None, **base, "note": "rigid modules: no hinges"}
        hinge = max(self.peak, key=lambda name: self.peak[name])
        peak = self.peak[hinge]
        return {"passed": bool(peak <= self.limit), "value": math.degrees(peak), **base,
                "hinge": hinge[len("robot."):-len(".q")], "margin_deg": math.degrees(self.limit - peak),
                "time_on_stop_s": self.on_stop, "note": "largest |SEA hinge angle| against the fold stop"}


def hinge_limits(data, t: np.ndarray, limit_rad: float) -> dict[str, Any]:
    """HingeLimits over whole arrays."""
    c = HingeLimits(data, limit_rad)
    c.update(Block.whole(data, t))
    return c.result()


def straight_window(net, s_lead: np.ndarray, robot_length: float, samples: int = 9) -> np.ndarray:
    """Samples where the whole robot (arc lengths s_lead - robot_length .. s_lead) lies in
    straight pipe of one diameter: the straight-pipe design and the speed command apply
    there; in a bend or a cone the springs and tracks do other work."""
    span = s_lead[:, None] - np.linspace(0.0, robot_length, samples)[None, :]
    span = np.clip(span, 0.0, net.total_length).ravel()
    kappa = np.abs(net.curvature(span)).reshape(len(s_lead), samples)
    slope = np.abs(net.diameter_slope(span)).reshape(len(s_lead), samples)
    return np.all((kappa < 1e-9) & (slope < 1e-9), axis=1)


# -- forces against the quasi-static model ----------------------------------------------

class ContactForces:
    """Each module's normal and traction force in steady straight-pipe crawling against
    the quasi-static model's for the same springs and traction sharing.

    The blocks' qs carries per row (n, 3) 'normal' and 'traction' and (n, 4)
    'spring_moments' (NaN where the quasi-static model has no answer, and 'why_not' says
    why). Errors are relative to the quasi-static force or to scale_N, whichever is
    larger (a module's share of the robot's weight: the traction a module carries in a
    vertical climb; in a horizontal pipe the quasi-static traction is zero)."""

    KEYS = ("normal", "traction", "opposite", "springs", "qs_normal", "qs_traction", "qs_springs")

    def __init__(self, names, scale_N: float, tol: float):
        self.modules = {f"M{i}": {w: [c[:-1] for c in _cols(names, f".{w}.N", f"robot.M{i}.")] for w in ("own", "opp")}
                        for i in (1, 2, 3)}
        self.springs = [f"robot.J{k}.tau" for k in (1, 2, 3, 4)]
        self.columns = [c + k for m in self.modules.values() for w in m.values() for c in w for k in ("N", "F")]
        self.columns += self.springs
        self.scale, self.tol = scale_N, tol
        self.sums = {k: 0.0 for k in self.KEYS}
        self.rows = 0
        self.why_not: str | None = None

    def _module(self, b: Block, wall: str, quantity: str) -> np.ndarray:
        return np.array([sum(b.data[c + quantity][b.window] for c in m[wall]) for m in self.modules.values()])

    def update(self, b: Block) -> None:
        if not np.any(b.window):
            return
        qs = {k: np.asarray(b.qs[k])[b.window] for k in ("normal", "traction", "spring_moments")}
        if not np.all(np.isfinite(qs["normal"])):
            self.why_not = b.qs.get("why_not") or "the quasi-static model has no answer here"
        got = {"normal": self._module(b, "own", "N").sum(axis=1), "traction": self._module(b, "own", "F").sum(axis=1),
               "opposite": self._module(b, "opp", "N").sum(axis=1),
               "springs": np.array([b.data[c][b.window].sum() for c in self.springs]),
               "qs_normal": qs["normal"].sum(axis=0), "qs_traction": qs["traction"].sum(axis=0),
               "qs_springs": qs["spring_moments"].sum(axis=0)}
        for k, v in got.items():
            self.sums[k] = self.sums[k] + v
        self.rows += int(np.count_nonzero(b.window))

    def result(self) -> dict[str, Any]:
        base = {"unit": "relative", "limit": self.tol,
                "limit_source": "[checks] contact_force_tolerance, against cosim.design.module_forces"}
        if not self.rows:
            return {"passed": False, "value": None, **base, "note": "no steady crawling in straight pipe to compare"}
        if self.why_not is not None:
            return {"passed": False, "value": None, **base, "note": self.why_not}
        mean = {k: np.asarray(v) / self.rows for k, v in self.sums.items()}
        err = {k: np.abs(mean[k] - mean[f"qs_{k}"]) / np.maximum(np.abs(mean[f"qs_{k}"]), self.scale)
               for k in ("normal", "traction")}
        worst = max(float(e.max()) for e in err.values())
        return {"passed": bool(worst <= self.tol), "value": worst, **base,
                "dynamic_normal_N": mean["normal"].tolist(), "quasi_static_normal_N": mean["qs_normal"].tolist(),
                "dynamic_traction_N": mean["traction"].tolist(),
                "quasi_static_traction_N": mean["qs_traction"].tolist(),
                "relative_error_normal": err["normal"].tolist(), "relative_error_traction": err["traction"].tolist(),
                "error_scale_N": self.scale, "opposite_wall_normal_N": mean["opposite"].tolist(),
                "spring_moments": {"dynamic_Nm": mean["springs"].tolist(),
                                   "quasi_static_Nm": mean["qs_springs"].tolist(),
                                   "note": "diagnostic: with q fixed by the pipe, the moments follow the geometry"},
                "note": "mean own-wall normal and traction force per module (M1..M3) in steady crawling in straight "
                        "pipe vs the quasi-static equilibrium of the same springs with equal traction sharing "
                        "(what identical velocity-controlled drives make)"}


def contact_forces(data, window: np.ndarray, qs: dict[str, Any], scale_N: float, tol: float) -> dict[str, Any]:
    """ContactForces over whole arrays."""
    c = ContactForces(data, scale_N, tol)
    c.update(Block.whole(data, data["time_s"], window, qs))
    return c.result()


# -- speed and travel -----------------------------------------------------------------

class VelocityTracking:
    """Largest |robot speed - commanded track speed| in steady crawling in straight pipe
    (the command as the drives saw it: the blocks' 'v_cmd')."""

    columns = ["robot.ref.v"]

    def __init__(self, tol: float):
        self.tol, self.worst, self.rows = tol, 0.0, 0

    def update(self, b: Block) -> None:
        if np.any(b.window):
            err = np.abs(b.data["robot.ref.v"][b.window] - b.data["v_cmd"][b.window])
            self.worst = max(self.worst, float(err.max()))
            self.rows += err.size

    def result(self) -> dict[str, Any]:
        base = {"unit": "m/s", "limit": self.tol, "limit_source": "[checks] velocity_tolerance_m_s"}
        if not self.rows:
            return {"passed": False, "value": None, **base, "note": "no steady crawling in straight pipe"}
        return {"passed": bool(self.worst <= self.tol), "value": self.worst, **base,
                "note": "max |robot speed - commanded track speed| in steady crawling in straight pipe"}


def velocity_tracking(data, window: np.ndarray, v_cmd: np.ndarray, tol: float) -> dict[str, Any]:
    c = VelocityTracking(tol)
    c.update(Block.whole({**data, "v_cmd": v_cmd}, data["time_s"], window))
    return c.result()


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
