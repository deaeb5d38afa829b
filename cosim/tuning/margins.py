"""Loop figures: gain and phase margins, crossovers, sensitivity peak, delay margin, and
the closed loop's bandwidth and step response.

Margins are found on a dense logarithmic frequency grid (crossings bracketed there, then
refined by root finding on the exact frequency response), so that every gain crossover
is seen, not only one: a loop delay lowers the phase margin at each crossover by
w_c * delay and the worst one decides. Frequencies in rad/s, phases in degrees (the user's
edge: names end in _deg), gains as ratios and dB.
"""
from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import asdict, dataclass

import control
import numpy as np
from scipy.optimize import brentq, minimize_scalar

W_MIN, W_MAX, POINTS_PER_DECADE = 1e-3, 1e6, 400


def frequency_response(sys: control.StateSpace, w: np.ndarray | float) -> np.ndarray:
    """H(jw) of a SISO state-space model, C (jwI - A)^-1 B + D, for every w (batched solve)."""
    w = np.atleast_1d(np.asarray(w, float))
    A, B, C, D = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C, sys.D))
    if A.shape[0] == 0:
        return np.full(w.shape, D[0, 0], complex)
    M = 1j * w[:, None, None] * np.eye(A.shape[0]) - A
    X = np.linalg.solve(M, np.broadcast_to(B[:, :1].astype(complex), (len(w),) + B[:, :1].shape))
    return (C[:1] @ X)[:, 0, 0] + D[0, 0]


def grid() -> np.ndarray:
    return np.logspace(math.log10(W_MIN), math.log10(W_MAX), int(POINTS_PER_DECADE * math.log10(W_MAX / W_MIN)) + 1)


@dataclass(frozen=True)
class Margins:
    gain_margin: float                 # ratio; inf when the phase never crosses -180 deg
    gain_margin_db: float
    phase_crossover: float             # rad/s, nan without one
    phase_margin_deg: float            # at the worst gain crossover
    crossover: float                   # rad/s, the gain crossover with the smallest phase margin
    crossovers: tuple[float, ...]      # every gain crossover, rad/s
    phase_margins_deg: tuple[float, ...]
    sensitivity_peak: float            # Ms = max |1 / (1 + L)|
    sensitivity_peak_freq: float       # rad/s
    delay_margin: float                # s: the smallest added loop delay that removes the phase margin

    def phase_margin_with_delay_deg(self, delay: float) -> float:
        """Phase margin with a pure delay in the loop: |L| is unchanged, so the crossovers
        stay where they are and each loses w_c * delay of phase."""
        if not self.crossovers:
            return math.inf
        return min(pm - math.degrees(wc * delay) for pm, wc in zip(self.phase_margins_deg, self.crossovers))

    def to_dict(self) -> dict:
        return asdict(self)


def _refine(f, w: np.ndarray, idx: Iterable[int | np.integer]) -> list[float]:
    """Roots of f(log w) inside the grid cells [w[i], w[i+1]] that change sign."""
    out = []
    for i in idx:
        a, b = math.log(w[i]), math.log(w[i + 1])
        fa, fb = f(a), f(b)
        if fa == 0.0:
            out.append(w[i])
        elif fa * fb < 0:
            out.append(math.exp(brentq(f, a, b, xtol=1e-12)))
    return out


def margins(L: control.StateSpace) -> Margins:
    """Margins of the loop transfer L (negative feedback: the closed loop is L / (1 + L))."""
    w = grid()
    H = frequency_response(L, w)
    mag = np.abs(H)
    phase = np.unwrap(np.angle(H))
    # Gain crossovers: |L| = 1.
    logmag = lambda lw: math.log(abs(frequency_response(L, math.exp(lw))[0]))   # noqa: E731
    cells = np.flatnonzero(np.sign(mag[:-1] - 1.0) != np.sign(mag[1:] - 1.0))
    wcs = _refine(logmag, w, cells)
    pms = []
    for wc in wcs:
        ph = math.degrees(np.angle(frequency_response(L, wc)[0]))
        pms.append((ph + 180.0 + 180.0) % 360.0 - 180.0)    # wrapped to [-180, 180)
    # Phase crossovers: the unwrapped phase passes -180 deg + k 360 deg.
    turns = (phase + math.pi) / (2 * math.pi)
    cells = np.flatnonzero(np.floor(turns[:-1]) != np.floor(turns[1:]))
    wpcs = []
    for i in cells:
        k = max(math.floor(turns[i]), math.floor(turns[i + 1]))
        target = (2 * k - 1) * math.pi
        local = lambda lw, k=k, t=target: _phase_near(L, math.exp(lw), t) - t   # noqa: E731
        wpcs += _refine(local, w, [i])
    # Gain margin closest to 1 (as control.stability_margins): a conditionally stable loop
    # with a low-frequency phase crossover reports a margin < 1 there.
    gms = [1.0 / abs(frequency_response(L, wp)[0]) for wp in wpcs]
    if gms:
        j = int(np.argmin([abs(math.log(g)) for g in gms]))
        gm, wpc = gms[j], wpcs[j]
    else:
        gm, wpc = math.inf, math.nan
    # Sensitivity peak, refined around the grid maximum.
    S = np.abs(1.0 / (1.0 + H))
    j = int(np.argmax(S))
    lo, hi = math.log(w[max(j - 1, 0)]), math.log(w[min(j + 1, len(w) - 1)])
    res = minimize_scalar(lambda lw: -abs(1.0 / (1.0 + frequency_response(L, math.exp(lw))[0])),
                          bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    ms, wms = (-res.fun, math.exp(res.x)) if -res.fun > S[j] else (S[j], w[j])
    if pms:
        k = int(np.argmin(pms))
        pm, wc = pms[k], wcs[k]
        dm = min((math.radians(p) / c for p, c in zip(pms, wcs) if p > 0), default=0.0)
    else:
        pm, wc, dm = math.inf, math.nan, math.inf
    return Margins(gain_margin=gm, gain_margin_db=20 * math.log10(gm) if math.isfinite(gm) else math.inf,
                   phase_crossover=wpc, phase_margin_deg=pm, crossover=wc, crossovers=tuple(wcs),
                   phase_margins_deg=tuple(pms), sensitivity_peak=float(ms), sensitivity_peak_freq=float(wms),
                   delay_margin=dm)


def _phase_near(L: control.StateSpace, w: float, target: float) -> float:
    """Phase of L(jw) (rad) taken on the branch nearest to `target`."""
    ph = float(np.angle(frequency_response(L, w)[0]))
    return ph + 2 * math.pi * round((target - ph) / (2 * math.pi))


@dataclass(frozen=True)
class ClosedLoop:
    stable: bool
    slowest_pole: float         # largest real part of the closed-loop poles, 1/s
    dc_gain: float
    bandwidth: float            # rad/s, first frequency where |T| falls 3 dB below |T(0)|
    overshoot_pct: float
    settling_time: float        # s, 2 % band
    rise_time: float            # s, 10 % -> 90 %
    peak_time: float            # s

    def to_dict(self) -> dict:
        return asdict(self)


def closed_loop(T: control.StateSpace) -> ClosedLoop:
    poles = np.linalg.eigvals(np.asarray(T.A, float)) if T.nstates else np.zeros(0)
    slow = float(np.max(poles.real)) if len(poles) else -math.inf
    stable = slow < 0
    if not stable:
        nan = math.nan
        return ClosedLoop(False, slow, nan, nan, nan, nan, nan, nan)
    info = control.step_info(T, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    return ClosedLoop(stable=True, slowest_pole=slow, dc_gain=float(np.real(control.dcgain(T))),
                      bandwidth=float(control.bandwidth(T)), overshoot_pct=float(info["Overshoot"]),
                      settling_time=float(info["SettlingTime"]), rise_time=float(info["RiseTime"]),
                      peak_time=float(info["PeakTime"]))
