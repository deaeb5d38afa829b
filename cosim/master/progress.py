"""Progress of a run: a callback every so much simulated time, and a tqdm bar over
simulated seconds."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

ProgressCallback = Callable[[int, int], None]   # (t_ns, stop_ns)


def progress_notifier(start: int, stop: int, progress: ProgressCallback | None, interval: int | None,
                      use_tqdm: bool) -> tuple[Callable[[int], None] | None, Any, dict[str, int]]:
    """(notify(t_ns) for the stepping loop, the tqdm bar, the state with the last time
    reported); notify calls `progress` every `interval` ns (default 1/200 of the run).
    (None, None, {}) when nobody is watching."""
    if progress is None and not use_tqdm:
        return None, None, {}
    bar = None
    if use_tqdm:
        from tqdm import tqdm as _tqdm
        bar = _tqdm(total=(stop - start) / 1e9, unit="s", unit_scale=False,
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}]")
    step = interval if interval is not None else max(1, (stop - start) // 200)
    state = {"next": start + step}

    def notify(t: int) -> None:
        if t < state["next"]:
            return
        state["next"] = t + step
        state["last"] = t
        if progress is not None:
            progress(t, stop)
        if bar is not None:
            bar.n = (t - start) / 1e9  # absolute, so float increments never overshoot
            bar.update(0)
    return notify, bar, state
