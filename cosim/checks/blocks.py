"""What a check reads: blocks of a run's rows, and the windows of them it compares."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

# A check's "state" when the run has nothing for it to judge (rigid modules have no
# hinges): it is not failed, and the table shows "-".
NOT_APPLICABLE = "not applicable"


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



def straight_window(net, s_lead: np.ndarray, robot_length: float, samples: int = 9) -> np.ndarray:
    """Samples where the whole robot (arc lengths s_lead - robot_length .. s_lead) lies in
    straight pipe of one diameter: the straight-pipe design and the speed command apply
    there; in a bend or a cone the springs and tracks do other work."""
    span = s_lead[:, None] - np.linspace(0.0, robot_length, samples)[None, :]
    span = np.clip(span, 0.0, net.total_length).ravel()
    kappa = np.abs(net.curvature(span)).reshape(len(s_lead), samples)
    slope = np.abs(net.diameter_slope(span)).reshape(len(s_lead), samples)
    return np.all((kappa < 1e-9) & (slope < 1e-9), axis=1)
