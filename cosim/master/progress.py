"""Progress of a run: a callback every so much simulated time, and a tqdm bar over
simulated seconds."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

ProgressCallback = Callable[[int, int], None]   # (t_ns, stop_ns)


class Notifier:
    """notify(t_ns) for the stepping loop: calls `progress` (and moves the tqdm bar) at the
    first time at or after next_ns, then every `step` ns; `last` is the last time reported."""

    def __init__(self, start: int, stop: int, step: int, progress: ProgressCallback | None, bar: Any):
        self.start, self.stop, self.step, self.progress, self.bar = start, stop, step, progress, bar
        self.next_ns = start + step
        self.last: int | None = None

    def __call__(self, t: int) -> None:
        if t < self.next_ns:
            return
        self.next_ns = t + self.step
        self.last = t
        if self.progress is not None:
            self.progress(t, self.stop)
        if self.bar is not None:
            self.bar.n = (t - self.start) / 1e9  # absolute, so float increments never overshoot
            self.bar.update(0)


def progress_notifier(start: int, stop: int, progress: ProgressCallback | None, interval: int | None,
                      use_tqdm: bool) -> tuple[Notifier | None, Any]:
    """(the Notifier for the stepping loop, the tqdm bar); the notifier calls `progress`
    every `interval` ns (default 1/200 of the run). (None, None) when nobody is watching."""
    if progress is None and not use_tqdm:
        return None, None
    bar = None
    if use_tqdm:
        from tqdm import tqdm as _tqdm
        bar = _tqdm(total=(stop - start) / 1e9, unit="s", unit_scale=False,
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
    step = interval if interval is not None else max(1, (stop - start) // 200)
    return Notifier(start, stop, step, progress, bar), bar
