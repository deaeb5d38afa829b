"""A whole run of the master (Master.run): initialize, step, record the rows, terminate.
Whatever ends the run (a CosimError, Ctrl-C, SIGTERM, a full disk), the rows up to then
are on disk and status.json says how it ended (results.STATUSES) before the error
propagates.
"""
from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigurationError, CosimError, DiskFullError, FMUTerminated, InvariantViolation
from .progress import Notifier, ProgressCallback, progress_notifier
from .results import STATUS_RESERVE, ResultWriter, disk_full, read_results, versions, write_json
from .signals import Terminated, deferred, terminate_raises
from .simtime import format_ns

if TYPE_CHECKING:
    from .master import Master


def _ending(exc: BaseException) -> tuple[str, BaseException]:
    """How a run that raised `exc` ended (results.STATUSES), and the error it ends with:
    a full disk becomes DiskFullError."""
    if isinstance(exc, CosimError):
        return exc.status, exc
    if isinstance(exc, (KeyboardInterrupt, Terminated)):
        return "interrupted", exc
    if isinstance(exc, OSError) and disk_full(exc):
        return "disk_full", DiskFullError(f"the disk is full (writing the results): {exc}")
    return "failed", exc



@dataclass
class RunResult:
    """What a run did. `data` holds the recorded arrays (as read_results returns them)."""

    status: str
    start_ns: int
    stop_ns: int
    time_ns: int
    steps: int
    rejected_steps: int
    component_steps: int
    wall_time_s: float
    out_dir: Path | None
    columns: list[str]
    unconnected_inputs: list[str]
    _memory: dict[str, np.ndarray] | None = field(repr=False, default=None)

    @property
    def data(self) -> dict[str, np.ndarray]:
        """The recorded arrays (as read_results returns them): from the run's results.h5
        when it had an output directory (read on each access), else kept in memory."""
        if self._memory is not None:
            return self._memory
        assert self.out_dir is not None   # a run without an output directory keeps its rows in memory
        return read_results(self.out_dir)

    @property
    def real_time_factor(self) -> float:
        sim = (self.time_ns - self.start_ns) / 1e9
        return sim / self.wall_time_s if self.wall_time_s > 0 else math.inf


def run(m: Master, stop_time_ns: int, *, start_time_ns: int, out_dir: str | Path | None,
        record: Sequence[str] | None, record_every: int, flush_s: float, csv: bool, csv_every: int,
        progress: ProgressCallback | None, progress_interval_ns: int | None, tqdm: bool,
        config: Mapping[str, Any] | None) -> RunResult:
    """Master.run (its docstring says what each argument does)."""
    if not isinstance(stop_time_ns, int) or stop_time_ns < start_time_ns:
        raise ConfigurationError(f"stop time must be an integer number of ns >= the start time, "
                                 f"got {stop_time_ns!r}")
    if not isinstance(record_every, int) or record_every < 1:
        raise ConfigurationError(f"record_every must be a positive integer, got {record_every!r}")
    columns, units = m.record_columns(record)
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        with deferred():     # the run's files go together, a signal after them
            writer = _open_results(m, out, start_time_ns, stop_time_ns, record_every, csv_every if csv else None,
                                   columns, units, config, flush_s)
    else:
        writer = ResultWriter(columns, units, None, csv=csv, csv_every=csv_every, flush_s=flush_s)
    notify, bar = progress_notifier(start_time_ns, stop_time_ns, progress, progress_interval_ns, tqdm)
    wall0 = time.perf_counter()
    status = "failed"
    error: BaseException | None = None
    try:
        with terminate_raises():
            _simulate(m, start_time_ns, stop_time_ns, writer, record_every, notify)
        status = "completed" if m._ended is None else "terminated"
    except BaseException as e:
        status, error = _ending(e)
        if error is not e:
            raise error from e
        raise
    finally:
        # a second Ctrl-C waits until the files are complete (and is dropped: the run stops anyway)
        with deferred(discard=status == "interrupted"):
            wall = time.perf_counter() - wall0
            _finish(m, out, writer, status, error, bar, start_time_ns, wall)
    if progress is not None and notify is not None and notify.last != m._t:
        progress(m._t, stop_time_ns)
    return RunResult(status, start_time_ns, stop_time_ns, m._t, m.steps, m.rejected_steps,
                     m.component_steps, wall, out, columns, m.unconnected_inputs,
                     _memory=None if out is not None else writer.data())


def _open_results(m: Master, out: Path, start_ns: int, stop_ns: int, record_every: int, csv_every: int | None,
                  columns: list[str], units: list[str], config: Mapping[str, Any] | None,
                  flush_s: float) -> ResultWriter:
    """status.json first (it says 'running' and keeps the room to say how the run
    ended), then config.json (what runs), versions.json and the results files. A full
    disk on the way ends the set-up as disk_full."""
    out.mkdir(parents=True, exist_ok=True)
    try:
        write_json(out / "status.json", {"status": "running"}, reserve=STATUS_RESERVE)
    except OSError as e:
        if disk_full(e):
            raise DiskFullError(f"the disk is full (setting up the run in {out}: no room for its status.json): "
                                f"{e}") from None
        raise
    try:
        write_json(out / "config.json", {
            "master": m.describe(), "start_ns": start_ns, "stop_ns": stop_ns,
            "start_s": format_ns(start_ns), "stop_s": format_ns(stop_ns),
            "record_every": record_every, "csv_every": csv_every,
            "columns": [{"name": n, "unit": u} for n, u in zip(columns, units)],
            "scenario": dict(config) if config is not None else None})
        write_json(out / "versions.json", versions(m.components))
        return ResultWriter(columns, units, out, csv=csv_every is not None, csv_every=csv_every or 1, flush_s=flush_s)
    except OSError as e:
        if not disk_full(e):
            raise
        error = DiskFullError(f"the disk is full (setting up the run in {out}): {e}")
        write_json(out / "status.json", {"status": "disk_full", "error": str(error), "time_s": format_ns(start_ns),
                                         "rows": 0})
        raise error from None


def _simulate(m: Master, start_ns: int, stop_ns: int, writer: ResultWriter, record_every: int,
              notify: Notifier | None) -> None:
    """Initialize and step to the stop time (or to where an FMU asked to end), then
    the last row."""
    m.initialize(start_ns)
    try:
        m._loop(stop_ns, writer, record_every, notify)
    except FMUTerminated as e:
        m._end_early(e)
    m._final_row(writer)

def _finish(m: Master, out: Path | None, writer: ResultWriter, status: str, error: BaseException | None, bar,
            start_ns: int, wall: float) -> None:
    """End a run whatever ended it: the last rows, the components, the status. A run
    that had completed but whose last rows found the disk full raises DiskFullError."""
    full = None
    try:
        writer.close()
    except OSError as e:
        if not disk_full(e):
            raise
        full = DiskFullError(f"the disk is full (writing the last results): {e}")
        status, error = "disk_full", error if error is not None else full
    finally:
        try:
            if m._initialized:
                m.terminate()
        except Exception:
            if status == "completed":
                raise
        if bar is not None:
            bar.n = (m._t - start_ns) / 1e9
            bar.close()
        last = writer.written_until_ns if out is not None else writer.last_time_ns
        if isinstance(error, CosimError) and out is not None:
            error.results_dir = str(out)
            error.results_until_s = None if last is None else last / 1e9
        if out is not None:
            write_json(out / "status.json", {
                "status": status,
                "error": (str(error) or type(error).__name__) if error is not None else None,
                "component": getattr(error, "component", None),
                "error_time_s": getattr(error, "time_s", None),
                **({"ended_by": {"component": m._ended.component, "time_s": m._ended.time_s,
                                 "reason": str(m._ended)}} if m._ended is not None else {}),
                **({"invariant": error.as_dict()} if isinstance(error, InvariantViolation) else {}),
                "time_s": format_ns(m._t), "last_row_s": None if last is None else format_ns(last),
                "steps": m.steps, "rejected_steps": m.rejected_steps,
                "component_steps": m.component_steps, "rows": writer.rows_written,
                "wall_time_s": wall})
    if full is not None and error is full:
        raise full
