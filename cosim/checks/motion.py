"""The checks of the robot's motion: drive torque against saturation, track slip, fold
hinges against their stop, speed tracking and travel."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from cosim.design.chain import LOADED_N
from cosim.design.drives import Gearmotor

from .blocks import NOT_APPLICABLE, Block, _cols, _spells

# -- the crawler drives ---------------------------------------------------------------

class DriveTorque:
    """The crawler drives against their torque limit: peak, RMS, time in saturation, the
    margin to the limit, and the steady-crawl mean against the quasi-static need.

    Fails when one drive stays saturated longer than saturation_max_s at a stretch (a
    current limit held that long is no longer a transient: the drive is stalled or
    undersized), or when its torque exceeds the limit (the limit did not hold). The
    quasi-static torque per drive comes in each block's qs['drive_torque'] (n, drives);
    with the drives' `gearmotor` (cosim.design.drives) the need also counts their losses
    at the speed they turn."""

    def __init__(self, names, tau_max: float, saturation_max_s: float, gearmotor: Gearmotor | None = None):
        self.drives = [c.split(".")[0] for c in _cols(names, ".tau_out", "drive_")]
        self.columns = [f"{d}.{k}" for d in self.drives for k in ("tau_out", "saturated", "w_out")]
        self.tau_max, self.saturation_max_s, self.gearmotor = tau_max, saturation_max_s, gearmotor
        n = len(self.drives)
        self.peak, self.sumsq, self.rows = 0.0, np.zeros(n), 0
        self.longest, self.running, self.total = np.zeros(n), np.zeros(n), np.zeros(n)
        self.steady, self.need, self.need_losses, self.steady_rows = np.zeros(n), np.zeros(n), np.zeros(n), 0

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
            if need is None or self.gearmotor is None:
                self.need_losses += np.nan
            if need is None:
                self.need += np.nan
            else:
                need = np.asarray(need)[b.window].T                      # (drives, rows)
                self.need += need.sum(axis=1)
                if self.gearmotor is not None:
                    w = np.array([b.data[f"{d}.w_out"] for d in self.drives])[:, b.window]
                    self.need_losses += self.gearmotor.torque(need, w).sum(axis=1)
            self.steady_rows += int(np.count_nonzero(b.window))

    def result(self) -> dict[str, Any]:
        steady = None
        if self.steady_rows:
            mean, need = self.steady / self.steady_rows, self.need / self.steady_rows
            lossy = self.need_losses / self.steady_rows
            known, known_lossy = bool(np.all(np.isfinite(need))), bool(np.all(np.isfinite(lossy)))
            steady = {"mean_Nm": mean.tolist(), "quasi_static_Nm": need.tolist() if known else None,
                      "ratio": [float(m / q) if abs(q) > 1e-3 else None for m, q in zip(mean, need)] if known
                      else None,
                      "with_losses_Nm": lossy.tolist() if known_lossy else None,
                      "ratio_with_losses": [float(m / q) for m, q in zip(mean, lossy)] if known_lossy else None,
                      "note": "steady crawling in straight pipe. The quasi-static need is the traction at the "
                              "sprocket; the drive's torque k_t N i also covers its motor friction and gear loss, "
                              "which with_losses adds at the drive's speed (cosim.design.drives, the DriveMotor "
                              "FMU's parameters). The ratio is left out where the need is below 1 mN m (no "
                              "gravity along the pipe)"}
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
    apart, with its distance. Where along the pipe a track slid (M1's leading end, by
    millimetre) is kept when the rows carry robot.ref.s."""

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
        self.where: dict[str, dict[int, float]] = {k: {} for k in self.tracks}    # mm of s -> slip, m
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
            if "robot.ref.s" in b.data and b.t.size:
                mm = np.round(b.data["robot.ref.s"] * 1e3).astype(np.int64)
                slid = np.bincount(mm - mm.min(), weights=np.abs(speed) * dt)
                at = self.where[track]
                for k in np.flatnonzero(slid).tolist():
                    at[k + int(mm.min())] = at.get(k + int(mm.min()), 0.0) + float(slid[k])
            self.net[track] += float(np.sum(speed * dt))
            self.peak[track] = max(self.peak[track], float(np.max(np.abs(speed) * active, initial=0.0)))
            flags = np.array([b.data[c + "slide"] > 0 for c in cols]) & loaded
            self.flagged[track] += int(np.count_nonzero(np.any(flags, axis=0) & active))
            for c, vc, lc in zip(cols, v, loaded):
                self.partial[c] += float(np.sum(np.abs(vc - speed) * lc * dt))

    def result(self, limit_m: float, limit_source: str) -> dict[str, Any]:
        n = max(self.active_rows, 1)
        tracks: dict[str, dict[str, Any]] = {
            k: {"gross_slip_m": self.gross[k], "net_slip_m": self.net[k], "peak_slip_speed_m_s": self.peak[k],
                "bristle_saturated_fraction": self.flagged[k] / n} for k in self.tracks}
        worst = max(tracks, key=lambda k: tracks[k]["gross_slip_m"]) if tracks else None
        value = tracks[worst]["gross_slip_m"] if worst else 0.0
        for k, v in tracks.items():
            v["where_s_m"] = self._range(k)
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


    def _range(self, track: str) -> list[float] | None:
        """The stretch of the pipe (M1's leading end, lowest and highest s) over which the
        track made 90 % of its slip (without its first and last 5 % along the pipe), m."""
        at = self.where[track]
        if not at:
            return None
        mm = np.array(sorted(at))
        cum = np.cumsum([at[k] for k in mm])
        return [float(mm[np.searchsorted(cum, f * cum[-1])]) / 1e3 for f in (0.05, 0.95)]


def no_slip(data, t: np.ndarray, from_s: float, limit_m: float, limit_source: str) -> dict[str, Any]:
    """NoSlip over whole arrays."""
    c = NoSlip(data, from_s)
    c.update(Block.whole(data, t))
    return c.result(limit_m, limit_source)


# -- hinges -----------------------------------------------------------------------------

class HingeLimits:
    """The fold hinges against their stop: margin of the largest |angle| to the limit and
    the time any hinge spent at or beyond it; beside it the largest |SEA torque| (what the
    SEAs delivered, against their need at the fold)."""

    def __init__(self, names, limit_rad: float):
        self.angles = [c for c in names if c.startswith("robot.") and c.endswith(".q") and ".H" in c]
        self.torques = [c for c in names if c.startswith("sea_") and c.endswith(".tau_hinge")]
        self.columns = self.angles + self.torques
        self.limit = limit_rad
        self.peak = dict.fromkeys(self.angles, 0.0)
        self.peak_torque = 0.0
        self.on_stop = 0.0

    def update(self, b: Block) -> None:
        if not self.angles:
            return
        q = np.abs(np.array([b.data[c] for c in self.angles]))
        for c, qc in zip(self.angles, q):
            self.peak[c] = max(self.peak[c], float(qc.max(initial=0.0)))
        self.on_stop += float(np.sum(b.dt[np.any(q >= self.limit, axis=0)]))
        for c in self.torques:
            self.peak_torque = max(self.peak_torque, float(np.abs(b.data[c]).max(initial=0.0)))

    def result(self) -> dict[str, Any]:
        base = {"unit": "deg", "limit": math.degrees(self.limit),
                "limit_source": "[checks] hinge_limit_deg (paper Sec. II-A: the 35 deg fold stop)"}
        if not self.angles:
            return {"passed": True, "value": None, **base, "state": NOT_APPLICABLE, "note": "rigid modules: no hinges"}
        hinge = max(self.peak, key=lambda name: self.peak[name])
        peak = self.peak[hinge]
        return {"passed": bool(peak <= self.limit), "value": math.degrees(peak), **base,
                "hinge": hinge[len("robot."):-len(".q")], "margin_deg": math.degrees(self.limit - peak),
                "time_on_stop_s": self.on_stop, "peak_sea_torque_Nm": self.peak_torque if self.torques else None,
                "note": "largest |SEA hinge angle| against the fold stop"}


def hinge_limits(data, t: np.ndarray, limit_rad: float) -> dict[str, Any]:
    """HingeLimits over whole arrays."""
    c = HingeLimits(data, limit_rad)
    c.update(Block.whole(data, t))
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
