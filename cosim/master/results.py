"""Result files of a run, written as the run goes so that a failure loses nothing.

    results.csv     time_s, then one column 'component.port' per recorded signal; rows
                    appended and flushed every `flush_every` rows (optionally only every
                    `csv_every`-th row). Values are written with repr (shortest
                    round-trip), time as exact decimal seconds.
    results.npz     time_ns (int64), time_s, one array per column, plus 'columns' and
                    'units'; assembled at the end from in-memory chunks, and also when
                    the run fails (everything recorded up to the failure).
    config.json     what was run (components, connections, steps, scenario config)
    versions.json   python, numpy, fmpy, casadi, platform, and each FMU's GUID and hash
    status.json     'completed', 'failed' (with the error), 'invalid' (a component found
                    its physics broken: the invariant, body and time) or 'interrupted';
                    steps, wall time

CSV formatting costs about 0.5 us per value (measured): at 1 kHz with 100 recorded
columns that is 50 ms per simulated second, so long or many runs should record fewer
columns, thin the CSV (`csv_every`), decimate (`record_every`) or switch the CSV off;
the npz costs a copy per row.
"""
from __future__ import annotations

import csv as _csv
import json
import os
import platform
import sys
from collections.abc import Iterable, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .simtime import format_ns, parse_seconds_ns

CSV_NAME, NPZ_NAME = "results.csv", "results.npz"
META_KEYS = ("time_ns", "time_s", "columns", "units")


class ResultWriter:
    """Rows of (time_ns, values) kept in chunks; CSV appended as it goes, npz at close.

    The master fills `next_row()` in place and calls `commit(t_ns)`; an uncommitted row is
    scratch space and the next `next_row()` returns it again."""

    def __init__(self, columns: Sequence[str], units: Sequence[str] | None = None,
                 out_dir: str | Path | None = None, *, flush_every: int = 100,
                 csv: bool = True, csv_every: int = 1, npz: bool = True, chunk_rows: int = 4096):
        if flush_every < 1 or chunk_rows < 1 or csv_every < 1:
            raise ValueError("flush_every, csv_every and chunk_rows must be >= 1")
        self.csv_every = csv_every
        self.columns = list(columns)
        self.units = list(units) if units is not None else [""] * len(self.columns)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.flush_every = flush_every
        self._chunk_rows = chunk_rows
        self._times: list[np.ndarray] = []
        self._values: list[np.ndarray] = []
        self._pos = chunk_rows            # forces a first chunk
        self.rows = 0
        self._csv_rows = 0                # rows already in the CSV file
        self._closed = False
        self._csv = None
        self._npz = npz and self.out_dir is not None
        if self.out_dir is not None:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            if csv:
                self._csv = open(self.out_dir / CSV_NAME, "w", newline="", encoding="ascii")
                self._csv.write(",".join(["time_s", *self.columns]) + "\n")
                self._csv.flush()
            elif (self.out_dir / CSV_NAME).exists():
                (self.out_dir / CSV_NAME).unlink()  # never leave a stale file of another run
            if not self._npz and (self.out_dir / NPZ_NAME).exists():
                (self.out_dir / NPZ_NAME).unlink()
        self._new_chunk()

    def _new_chunk(self) -> None:
        if self._pos < self._chunk_rows:
            return
        self._times.append(np.empty(self._chunk_rows, dtype=np.int64))
        self._values.append(np.empty((self._chunk_rows, len(self.columns))))
        self._pos = 0

    # -- writing ------------------------------------------------------------------------
    def next_row(self) -> np.ndarray:
        """The row to fill (a contiguous view into the current chunk)."""
        return self._values[-1][self._pos]

    def commit(self, t_ns: int) -> None:
        self._times[-1][self._pos] = t_ns
        self._pos += 1
        self.rows += 1
        if self._pos == self._chunk_rows:
            self._new_chunk()
        if self._csv is not None and self.rows - self._csv_rows >= self.flush_every:
            self.flush()

    def append(self, t_ns: int, row: np.ndarray) -> None:
        self.next_row()[:] = row
        self.commit(t_ns)

    @property
    def last_time_ns(self) -> int | None:
        if self.rows == 0:
            return None
        i = self.rows - 1
        return int(self._times[i // self._chunk_rows][i % self._chunk_rows])

    def _segments(self, start: int) -> Iterable[tuple[np.ndarray, np.ndarray]]:
        """(times, values) blocks of the committed rows from row `start` on."""
        n = self.rows
        while start < n:
            k, i = divmod(start, self._chunk_rows)
            j = min(self._chunk_rows, i + (n - start))
            yield self._times[k][i:j], self._values[k][i:j]
            start += j - i

    def flush(self, last: bool = False) -> None:
        """Append the rows committed since the last flush to the CSV (every csv_every-th
        row; `last` adds the final row too) and flush the file."""
        if self._csv is None:
            return
        lines = []
        i = self._csv_rows
        every = self.csv_every
        for times, values in self._segments(self._csv_rows):
            for t, row in zip(times.tolist(), values.tolist()):
                if i % every == 0 or (last and i == self.rows - 1):
                    lines.append(format_ns(t) + "," + ",".join(map(repr, row)) if row else format_ns(t))
                i += 1
        if lines:
            self._csv.write("\n".join(lines) + "\n")
        self._csv.flush()
        self._csv_rows = self.rows

    def data(self) -> dict[str, np.ndarray]:
        """Everything committed so far: time_ns, time_s and one array per column."""
        segs = list(self._segments(0))
        t = np.concatenate([s[0] for s in segs]) if segs else np.empty(0, dtype=np.int64)
        v = np.concatenate([s[1] for s in segs]) if segs else np.empty((0, len(self.columns)))
        out = {"time_ns": t, "time_s": t / 1e9}
        for j, name in enumerate(self.columns):
            out[name] = np.ascontiguousarray(v[:, j])
        return out

    def close(self) -> None:
        """Flush the CSV and write the npz. Safe to call twice (and after a failure)."""
        if self._closed:
            return
        self._closed = True
        try:
            self.flush(last=True)
        finally:
            if self._csv is not None:
                self._csv.close()
            if self._npz:
                d = self.data()
                d["columns"] = np.array(self.columns, dtype=str)
                d["units"] = np.array(self.units, dtype=str)
                tmp = self.out_dir / (NPZ_NAME + ".part")
                with open(tmp, "wb") as f:
                    np.savez(f, **d)
                os.replace(tmp, self.out_dir / NPZ_NAME)  # never a half-written npz


def read_results(path: str | Path) -> dict[str, np.ndarray]:
    """time_ns, time_s and 'component.port' arrays of a run.

    path: a run directory (its results.npz, else its results.csv), an .npz or a .csv."""
    p = Path(path)
    if p.is_dir():
        p = p / NPZ_NAME if (p / NPZ_NAME).exists() else p / CSV_NAME
    if p.suffix == ".npz":
        with np.load(p) as z:
            return {k: z[k] for k in z.files if k not in ("columns", "units")}
    if p.suffix == ".csv":
        with open(p, newline="", encoding="ascii") as f:
            rows = list(_csv.reader(f))
        if not rows or rows[0][0] != "time_s":
            raise ValueError(f"{p} is not a results CSV (no 'time_s' header)")
        header, body = rows[0], [r for r in rows[1:] if r]
        t_ns = np.array([parse_seconds_ns(r[0]) for r in body], dtype=np.int64)
        values = np.array([[float(x) for x in r[1:]] for r in body]).reshape(len(body), len(header) - 1)
        out = {"time_ns": t_ns, "time_s": t_ns / 1e9}
        for j, name in enumerate(header[1:]):
            out[name] = values[:, j].copy()
        return out
    raise ValueError(f"{path}: expected a run directory, an .npz or a .csv file")


def read_units(path: str | Path) -> dict[str, str]:
    """'component.port' -> unit, from a run directory or its results.npz."""
    p = Path(path)
    if p.is_dir():
        p = p / NPZ_NAME
    with np.load(p) as z:
        return dict(zip(z["columns"].tolist(), z["units"].tolist()))


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def versions(components: Sequence = ()) -> dict[str, Any]:
    """Software versions and, per component, what identifies it (FMU GUID and hash)."""
    return {
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "fmpy": _version("fmpy"),
        "casadi": _version("casadi"),
        "scipy": _version("scipy"),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "components": {c.name: c.describe() for c in components},
    }


def write_json(path: str | Path, obj: Mapping[str, Any]) -> None:
    """JSON written atomically (temporary file + rename); non-JSON values via str()."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(obj, f, indent=2, default=_jsonable, allow_nan=True)
        f.write("\n")
    os.replace(tmp, path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return str(x)
