"""Result files of a run, streamed to disk as the run goes: a crash, a signal or a full
disk loses at most the last FLUSH_S of wall time.

    results.h5      HDF5 (h5py, single-writer/multiple-reader mode): /time_ns (int64),
                    /time_s and /values (rows x columns, float64), chunked and appended
                    as the run goes; the column names and units are attributes of
                    /values ('columns', 'units'), the units of the times attributes of
                    theirs. Recorded rows reach the file within FLUSH_S of wall time. A
                    file cut off by a killed process stays readable: read_results opens
                    it in SWMR mode (`h5clear -s results.h5` clears its flag for tools
                    that insist).
    results.csv     the quick look for people and spreadsheets (pandas.read_csv and a
                    spreadsheet read it without options): a header 'time_s [s],comp.port
                    [unit],...', then every csv_every-th row (and the last; config.json
                    says which), values with repr (shortest round-trip), time as exact
                    decimal seconds. A '#' line before the header (older files) is skipped.
    config.json     what was run (components, connections, steps, scenario config)
    versions.json   python, numpy, fmpy, casadi, platform, and each FMU's GUID and hash
    status.json     'running', then its final state (results.STATUSES) with the error,
                    steps, wall time

Without an output directory the rows stay in memory (ResultWriter.data()).
CSV formatting costs about 0.5 us per value (measured): long or many runs should thin the
CSV (`csv_every`) or record fewer columns.
"""
from __future__ import annotations

import csv as _csv
import errno
import json
import os
import platform
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any, TextIO

import numpy as np

try:
    import resource
except ImportError:  # not on Windows
    resource = None  # type: ignore[assignment]

from .signals import deferred
from .simtime import format_ns, parse_seconds_ns

H5_NAME, CSV_NAME = "results.h5", "results.csv"
FLUSH_S = 1.0             # the longest wall time a recorded row waits in memory
# status.json is written padded to this size at the start, so that its final state fits
# in place even when the disk is full by then (write_json's reserve).
STATUS_RESERVE = 16384
# The final states of status.json; 'running' while the run goes. 'terminated': an FMU
# asked to end (fmi2Terminated), a clean end before the stop time; 'interrupted': Ctrl-C
# or SIGTERM (the error field names which).
STATUSES = ("completed", "terminated", "failed", "invalid", "interrupted", "disk_full")
# Free space kept for the HDF5 file's own bookkeeping (ResultWriter._rows_that_fit): a
# write may allocate a whole new chunk of the values (about 256 KiB) and of each time
# dataset (32 KiB), and closing the file updates its metadata.
SPACE_MARGIN = 384 << 10
_DISK_FULL = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def disk_full(exc: BaseException) -> bool:
    """Whether an OSError (also as HDF5 reports it) says the disk or the file size limit
    is full."""
    if isinstance(exc, OSError) and exc.errno in _DISK_FULL:
        return True
    text = str(exc)
    return any(os.strerror(e) in text or f"errno = {e}," in text for e in _DISK_FULL)


class ResultWriter:
    """Rows of (time_ns, values): the master fills `next_row()` in place and calls
    `commit(t_ns)`; an uncommitted row is scratch space and the next `next_row()`
    returns it again.

    With out_dir the rows go to results.h5 (and every csv_every-th to results.csv) at
    least every flush_s of wall time and whenever buffer_rows are waiting; memory stays
    at one buffer however long the run. Without out_dir they are kept in memory."""

    def __init__(self, columns: Sequence[str], units: Sequence[str] | None = None,
                 out_dir: str | Path | None = None, *, csv: bool = True, csv_every: int = 1,
                 buffer_rows: int = 1024, flush_s: float = FLUSH_S):
        if buffer_rows < 1 or csv_every < 1 or not flush_s > 0:
            raise ValueError("buffer_rows and csv_every must be >= 1, flush_s > 0")
        self.columns = list(columns)
        self.units = list(units) if units is not None else [""] * len(self.columns)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.csv_every, self.flush_s = csv_every, flush_s
        self._t = np.empty(buffer_rows, dtype=np.int64)
        self._v = np.empty((buffer_rows, len(self.columns)))
        self._pos = 0
        self.rows = 0                      # committed rows
        self._written = 0                  # rows in the file (or in memory)
        self._memory: list[tuple[np.ndarray, np.ndarray]] = []
        self._last: tuple[int, np.ndarray] | None = None   # the last row flushed, for the CSV's end
        self._csv_last = -1                # index of the last row in the CSV
        self._h5: Any = None               # the h5py File while open
        self._csv: TextIO | None = None
        self._closed = self._broken = False
        self._deadline = time.monotonic() + flush_s
        if self.out_dir is not None:
            self._open(self.out_dir, csv)

    def _open(self, out_dir: Path, csv: bool) -> None:
        import h5py

        out_dir.mkdir(parents=True, exist_ok=True)
        n = len(self.columns)
        f = h5py.File(out_dir / H5_NAME, "w", libver="latest")
        chunk = max(1, min(len(self._t), (1 << 18) // max(8 * n, 1)))    # chunks of about 256 KiB
        self._ds_t = f.create_dataset("time_ns", (0,), maxshape=(None,), dtype="i8", chunks=(4096,))
        self._ds_s = f.create_dataset("time_s", (0,), maxshape=(None,), dtype="f8", chunks=(4096,))
        # a system without outputs still records its time: a chunk needs a column, so the
        # width of an empty table is left open
        self._ds_v = f.create_dataset("values", (0, n), maxshape=(None, n or None), dtype="f8",
                                      chunks=(chunk, max(n, 1)))
        self._ds_t.attrs["unit"], self._ds_s.attrs["unit"] = "ns", "s"
        self._ds_v.attrs["columns"] = np.array(self.columns, dtype=h5py.string_dtype())
        self._ds_v.attrs["units"] = np.array(self.units, dtype=h5py.string_dtype())
        f.swmr_mode = True                 # from here on the file stays readable, even cut off
        self._h5 = f
        if csv:
            self._csv = out = open(out_dir / CSV_NAME, "w", newline="", encoding="ascii")
            out.write(",".join(["time_s [s]", *(f"{c} [{u or '1'}]" for c, u in
                                                zip(self.columns, self.units))]) + "\n")
            out.flush()
        elif (out_dir / CSV_NAME).exists():
            (out_dir / CSV_NAME).unlink()  # never leave a stale file of another run

    # -- writing ------------------------------------------------------------------------
    def next_row(self) -> np.ndarray:
        """The row to fill (a contiguous view into the buffer)."""
        return self._v[self._pos]

    def commit(self, t_ns: int) -> None:
        self._t[self._pos] = t_ns
        self.commit_rows(1)

    def free_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """The buffer's rows after the committed ones (times, values): a stepping kernel
        fills some of them in order, then commits them with commit_rows."""
        return self._t[self._pos:], self._v[self._pos:]

    def commit_rows(self, n: int) -> None:
        """The first n of free_rows() are filled."""
        self._pos += n
        self.rows += n
        if self._pos == len(self._t) or time.monotonic() >= self._deadline:
            self.flush()

    def append(self, t_ns: int, row: np.ndarray) -> None:
        self.next_row()[:] = row
        self.commit(t_ns)

    @property
    def rows_written(self) -> int:
        """Rows on disk (or in memory without a directory)."""
        return self._written

    @property
    def written_until_ns(self) -> int | None:
        """Time of the last row on disk (or in memory without a directory)."""
        return None if self._last is None else self._last[0]

    @property
    def last_time_ns(self) -> int | None:
        if self._pos:
            return int(self._t[self._pos - 1])
        return None if self._last is None else self._last[0]

    def flush(self) -> None:
        """Write the waiting rows (HDF5, CSV) and flush both files to the OS."""
        k = self._pos
        self._deadline = time.monotonic() + self.flush_s
        if not k or self._broken:
            return
        t, v = self._t[:k], self._v[:k]
        self._pos = 0
        if self._h5 is None:
            self._memory.append((t.copy(), v.copy()))
            self._written += k
            self._last = (int(t[-1]), v[-1].copy())
            return
        try:
            # a stop between a dataset's resize and its rows would leave rows of zeros: it
            # waits until the rows are in
            with deferred():
                fit, room, need = self._rows_that_fit(k)
                if fit:                      # on a nearly full disk: the rows that fit, then the error
                    self._write_rows(t[:fit], v[:fit])
            if fit < k:
                raise OSError(errno.ENOSPC, f"no space left for the results in {self.out_dir}: {room} bytes free, "
                                            f"{need} needed for the next {k} rows ({fit} of them written)")
        except BaseException:
            self._broken = True            # a full disk: nothing more goes in
            raise

    def _write_rows(self, t: np.ndarray, v: np.ndarray) -> None:
        assert self._h5 is not None
        n0, n1 = self._written, self._written + len(t)
        for ds in (self._ds_t, self._ds_s):
            ds.resize((n1,))
        self._ds_v.resize((n1, len(self.columns)))
        self._ds_t[n0:n1], self._ds_s[n0:n1], self._ds_v[n0:n1] = t, t / 1e9, v
        self._h5.flush()
        self._written = n1
        self._last = (int(t[-1]), v[-1].copy())
        if self._csv is not None:
            self._write_csv(self._csv, t, v, n0)

    def _rows_that_fit(self, rows: int) -> tuple[int, int, int]:
        """How many of `rows` rows the disk (or the file size limit) has room for, with a
        margin for the file's own bookkeeping: HDF5 must never see a write fail, because a
        file it could not write is left unclosable (and the library crashes at exit).
        Returns (rows that fit, bytes free, bytes the whole block needs)."""
        row = 8 * (len(self.columns) + 2) * (2 if self._csv is not None else 1)   # the CSV, at most as much
        need = rows * row + SPACE_MARGIN
        assert self.out_dir is not None   # only a writer with files checks the disk
        st = os.statvfs(self.out_dir)
        room = st.f_bavail * st.f_frsize
        limit = resource.getrlimit(resource.RLIMIT_FSIZE)[0] if resource is not None else -1
        if limit not in (-1, getattr(resource, "RLIM_INFINITY", -1)):
            room = min(room, limit - self._h5.id.get_filesize())
        return max(0, min(rows, (room - SPACE_MARGIN) // row)), room, need

    def _write_csv(self, out: TextIO, t: np.ndarray, v: np.ndarray, first: int) -> None:
        idx = np.flatnonzero((np.arange(first, first + len(t)) % self.csv_every) == 0)
        if idx.size:
            out.write("".join(_csv_line(int(t[i]), v[i]) for i in idx))
            self._csv_last = first + int(idx[-1])
        out.flush()

    def data(self) -> dict[str, np.ndarray]:
        """Everything committed so far: time_ns, time_s and one array per column."""
        if self.out_dir is not None:
            self.flush()
            return read_results(self.out_dir / H5_NAME)
        parts = self._memory + ([(self._t[:self._pos], self._v[:self._pos])] if self._pos else [])
        t = np.concatenate([p[0] for p in parts]) if parts else np.empty(0, dtype=np.int64)
        v = np.concatenate([p[1] for p in parts]) if parts else np.empty((0, len(self.columns)))
        return _as_columns(t, v, self.columns)

    def close(self) -> None:
        """Write what waits, end the CSV with the last row, close. Safe to call twice and
        after a failed write (a full disk); then it writes what it still can."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.out_dir is not None:
                self.flush()
            if self._csv is not None and self._last is not None and self._csv_last != self._written - 1 \
                    and not self._broken:
                self._csv.write(_csv_line(*self._last))
                self._csv.flush()
        finally:
            for f in (self._csv, self._h5):
                if f is not None:
                    try:
                        f.close()
                    except Exception:
                        if not self._broken:
                            raise


def _csv_line(t_ns: int, row: np.ndarray) -> str:
    return format_ns(t_ns) + "".join("," + repr(x) for x in row.tolist()) + "\n"


def _as_columns(t: np.ndarray, v: np.ndarray, columns: Sequence[str]) -> dict[str, np.ndarray]:
    out = {"time_ns": t, "time_s": t / 1e9}
    for j, name in enumerate(columns):
        out[name] = np.ascontiguousarray(v[:, j])
    return out


# -- reading --------------------------------------------------------------------------

def _results_file(path: str | Path) -> Path:
    p = Path(path)
    if p.is_dir():
        p = p / H5_NAME if (p / H5_NAME).exists() else p / CSV_NAME
    if p.suffix not in (".h5", ".csv"):
        raise ValueError(f"{path}: expected a run directory, a results .h5 or a .csv file")
    if not p.exists():
        raise FileNotFoundError(f"{p}: no such results file")
    return p


def _open_h5(p: Path):
    import h5py

    try:
        return h5py.File(p, "r", libver="latest", swmr=True)
    except OSError as exc:
        raise ValueError(f"{p}: not a readable results file ({exc})") from None


def _h5_layout(f) -> tuple[int, list[str], list[str]]:
    """Rows complete in every dataset (a file cut off between them has fewer in some),
    the column names and units."""
    v = f["values"]
    n = min(f["time_ns"].shape[0], f["time_s"].shape[0], v.shape[0])
    return n, [str(c) for c in v.attrs["columns"].astype(str)], [str(u) for u in v.attrs["units"].astype(str)]


def read_results(path: str | Path, columns: Sequence[str] | None = None, every: int = 1
                 ) -> dict[str, np.ndarray]:
    """time_ns, time_s and 'component.port' arrays of a run, complete or cut off.

    path: a run directory (its results.h5, else its results.csv), an .h5 or a .csv.
    columns: only these (default all); every: every n-th row (a plot's thinning)."""
    p = _results_file(path)
    if p.suffix == ".csv":
        data = _read_csv(p)
        keep = data if columns is None else {k: data[k] for k in ("time_ns", "time_s", *columns)}
        return {k: v[::every] for k, v in keep.items()}
    with _open_h5(p) as f:
        n, names, _ = _h5_layout(f)
        idx = list(range(len(names))) if columns is None else _column_index(names, columns, p)
        t = f["time_ns"][:n:every]
        v = f["values"][:n:every, idx] if idx else np.empty((len(t), 0))
    return _as_columns(t, v, [names[j] for j in idx])


def iter_results(path: str | Path, columns: Sequence[str], rows: int = 65536
                 ) -> Iterator[dict[str, np.ndarray]]:
    """The run's rows in consecutive blocks of at most `rows`, as read_results returns
    them (only `columns`), each with one row of look-ahead under 'next_time_ns' (the end
    of the last row's step; the last block repeats its last time): bounded memory over
    any length of run."""
    p = _results_file(path)
    if p.suffix == ".csv":
        data = read_results(p, columns)
        data["next_time_ns"] = np.append(data["time_ns"][1:], data["time_ns"][-1:]) if len(data["time_ns"]) else \
            data["time_ns"]
        yield data
        return
    with _open_h5(p) as f:
        n, names, _ = _h5_layout(f)
        idx = _column_index(names, columns, p)
        for a in range(0, n, rows):
            b = min(n, a + rows)
            t = f["time_ns"][a:min(n, b + 1)]
            block = _as_columns(t[:b - a], f["values"][a:b, idx] if idx else np.empty((b - a, 0)),
                                [names[j] for j in idx])
            block["next_time_ns"] = np.append(t[1:], t[-1]) if b == n else t[1:]
            yield block


def _column_index(names: list[str], columns: Sequence[str], p: Path) -> list[int]:
    pos = {c: j for j, c in enumerate(names)}
    missing = [c for c in columns if c not in pos]
    if missing:
        raise KeyError(f"{p}: no column {missing[0]!r}")
    return sorted({pos[c] for c in columns})


def results_info(path: str | Path) -> tuple[int, dict[str, str]]:
    """(rows, {'component.port': unit}) of a run's results, complete or cut off."""
    p = _results_file(path)
    if p.suffix == ".csv":
        return len(_read_csv(p)["time_ns"]), read_units(p)
    with _open_h5(p) as f:
        n, names, units = _h5_layout(f)
    return n, dict(zip(names, units))


def read_units(path: str | Path) -> dict[str, str]:
    """'component.port' -> unit, from a run directory or its results.h5."""
    p = _results_file(path)
    if p.suffix == ".csv":
        with open(p, encoding="ascii") as f:
            header = next(line for line in f if not line.startswith("#")).rstrip("\n").split(",")
        return dict(_split_unit(h) for h in header[1:])
    with _open_h5(p) as f:
        _, names, units = _h5_layout(f)
    return dict(zip(names, units))


def _split_unit(header: str) -> tuple[str, str]:
    name, _, unit = header.partition(" [")
    return name, unit[:-1] if unit.endswith("]") else ""


def _read_csv(p: Path) -> dict[str, np.ndarray]:
    with open(p, newline="", encoding="ascii") as f:
        rows = [r for r in _csv.reader(line for line in f if not line.startswith("#"))]
    if not rows or _split_unit(rows[0][0])[0] != "time_s":
        raise ValueError(f"{p} is not a results CSV (no 'time_s' header)")
    header, body = [_split_unit(h)[0] for h in rows[0]], [r for r in rows[1:] if r]
    t_ns = np.array([parse_seconds_ns(r[0]) for r in body], dtype=np.int64)
    values = np.array([[float(x) for x in r[1:]] for r in body]).reshape(len(body), len(header) - 1)
    return _as_columns(t_ns, values, header[1:])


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


def write_json(path: str | Path, obj: Mapping[str, Any], *, reserve: int = 0) -> None:
    """JSON written atomically (temporary file + rename); non-JSON values via str().

    reserve: pad the file with trailing blanks to this many bytes, so that a later
    write of the same path still fits in place when the disk is full (it then overwrites
    the file where it stands, the only write that needs no new space)."""
    path = Path(path)
    data = (json.dumps(obj, indent=2, default=_jsonable, allow_nan=True) + "\n").encode()
    data += b" " * max(0, reserve - len(data))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.part")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        size = path.stat().st_size if path.exists() else -1
        if not disk_full(exc) or size < len(data.rstrip(b" ")):
            raise
        with open(path, "r+b") as f:      # in place, within the space the file already has
            f.write(data.rstrip(b" ").ljust(size))


def _jsonable(x: Any) -> Any:
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, Path):
        return str(x)
    return str(x)
