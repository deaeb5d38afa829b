"""What a run's plots need besides its time series: handed over by the run (cosim.run)
to the plots (cosim.run_plots), which may draw them after its verdict, in another process.
Kept apart from the plots so that a run without them never imports matplotlib."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cosim.pipe import Network


@dataclass(frozen=True)
class PlotJob:
    """A run's plots to draw (picklable, for a worker)."""

    out: Path                       # the run's directory: results.h5 in, the PNGs out
    title: str                      # the scenario's name, marked when the run is invalid
    net: Network                    # the pipe as simulated
    mirrored: bool                  # simulated mirrored: shown flipped, as specified
    drive_names: tuple[str, ...]
    sea_names: tuple[str, ...]      # empty for rigid modules
    sprocket_radius: float          # m
    tau_max: float                  # drive saturation, N m
    hinge_limit_deg: float          # the hinge check's limit
    snapshots: tuple[tuple[float, dict], ...]   # (t in s, body poses)


def title_of(name: str, invalid: dict | None) -> str:
    """A run's plot title: its name, and an InvariantViolation's as_dict when invalid."""
    if invalid is None:
        return name
    return f"{name} (INVALID: {invalid['invariant']}, {invalid['body']} at {invalid['time_s']:.3g} s)"
