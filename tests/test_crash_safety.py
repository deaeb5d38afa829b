"""Nothing lost: results streamed to disk, a final status on every ending (signals, a full
disk), no stale files of an earlier run, cut-off files readable, memory that does not
hold the rows."""
from __future__ import annotations

import contextlib
import errno
import json
import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from master_helpers import vertical

from cosim.master import read_results
from cosim.master.results import ResultWriter, read_units, write_json

ROOT = Path(__file__).resolve().parents[1]
def _scenario(tmp_path: Path, duration: float = 600.0) -> Path:
    """A climb long enough in wall time to be stopped half way (15 s at 40x real time)."""
    return vertical(tmp_path, "long", duration=duration, length=0.5 * duration + 100.0)


def _start(tmp_path: Path, out: Path, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "cosim", "run", str(_scenario(tmp_path)), "--out", str(out),
                             "--no-plots"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _rows(out: Path) -> int:
    try:
        return len(read_results(out, columns=["robot.ref.s"])["time_ns"])
    except (OSError, ValueError, KeyError):
        return 0


def _wait_for_rows(proc: subprocess.Popen, out: Path, rows: int, timeout: float = 60.0) -> None:
    """Until the running child has streamed `rows` rows to its results.h5 (read while it
    writes: the file is always readable)."""
    end = time.monotonic() + timeout
    while not _running(out) or _rows(out) < rows:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < end, "the run wrote no rows"
        time.sleep(0.1)


def _running(out: Path) -> bool:
    try:
        return _status(out)["status"] == "running"
    except (OSError, ValueError):
        return False


def _status(out: Path) -> dict:
    return json.loads((out / "status.json").read_text())


def _no_leftovers(out: Path) -> None:
    assert not list(out.glob("*.part")) and not list(out.glob(".*.part"))


@pytest.mark.parametrize("how", ["SIGTERM", "SIGINT twice"])
def test_a_signal_ends_the_run_with_its_status_and_everything_on_disk(tmp_path: Path, how: str) -> None:
    out = tmp_path / "out"
    proc = _start(tmp_path, out)
    _wait_for_rows(proc, out, 1500)
    if how == "SIGTERM":
        proc.send_signal(signal.SIGTERM)
    else:  # the second Ctrl-C lands while the first one's clean-up runs
        proc.send_signal(signal.SIGINT)
        time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    status = _status(out)
    want = {"SIGTERM": ("interrupted", 143), "SIGINT twice": ("interrupted", 130)}[how]
    assert (status["status"], proc.returncode) == want, err
    assert "Traceback" not in err and f"its results so far are in {out}" in err
    data = read_results(out)
    assert len(data["time_ns"]) >= 1500 and status["rows"] == len(data["time_ns"])
    assert data["time_ns"][-1] / 1e9 == pytest.approx(float(status["last_row_s"]))
    assert (out / "can.log").stat().st_size > 0 and (out / "results.csv").stat().st_size > 0
    _no_leftovers(out)


def test_a_full_disk_ends_the_run_as_disk_full_with_the_rows_before_it(tmp_path: Path) -> None:
    out = tmp_path / "out"
    limit = 8 << 20          # 8 MiB per file: the results reach it after a few seconds

    def small_files() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)     # a write beyond the limit fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = _start(tmp_path, out, preexec_fn=small_files)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 1 and "the disk is full" in err and "Traceback" not in err
    status = _status(out)
    assert status["status"] == "disk_full"
    data = read_results(out)
    assert 1000 < len(data["time_ns"]) and np.all(np.diff(data["time_ns"]) == 1_000_000)
    _no_leftovers(out)


@contextlib.contextmanager
def _small_disk(tmp_path: Path, size: str) -> Iterator[Path]:
    """A tmpfs of `size` (mount's notation), where the machine allows mounting one."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(disk)],
                      capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True)


def _short_run(tmp_path: Path, out: Path) -> subprocess.CompletedProcess:
    """A 0.2 s run without plots (about 0.6 MB of results)."""
    return subprocess.run([sys.executable, "-m", "cosim", "run", str(vertical(tmp_path, "short", duration=0.2)),
                           "--out", str(out), "--no-plots"], cwd=ROOT, capture_output=True, text=True)


def test_a_real_full_disk_ends_the_run_as_disk_full(tmp_path: Path) -> None:
    """The same on a small tmpfs (ENOSPC, not the file size limit)."""
    with _small_disk(tmp_path, "6m") as disk:
        out = disk / "out"
        proc = _start(tmp_path, out)
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 1 and "the disk is full" in err and "Traceback" not in err
        assert _status(out)["status"] == "disk_full" and len(read_results(out)["time_ns"]) > 1000
        _no_leftovers(out)


def test_a_run_that_fits_on_a_nearly_full_disk_completes(tmp_path: Path) -> None:
    """1.6 MB: the space kept for HDF5's bookkeeping leaves room for the short run."""
    with _small_disk(tmp_path, "1600k") as disk:
        proc = _short_run(tmp_path, disk / "out")
        assert _status(disk / "out")["status"] == "completed", proc.stderr
        assert len(read_results(disk / "out")["time_ns"]) == 201 and (disk / "out" / "summary.json").is_file()


def test_a_disk_full_during_set_up_ends_the_run_as_disk_full(tmp_path: Path) -> None:
    """40 kB: status.json (with its reserve) fits, config.json does not."""
    with _small_disk(tmp_path, "40k") as disk:
        proc = _short_run(tmp_path, disk / "out")
        assert proc.returncode == 1 and "the disk is full (setting up the run" in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
        assert _status(disk / "out")["status"] == "disk_full" and _status(disk / "out")["rows"] == 0


def test_a_results_file_without_rows_reads_as_no_rows(tmp_path: Path) -> None:
    ResultWriter(["a.x", "b.y"], ["m", "s"], tmp_path).close()
    for path in (tmp_path, tmp_path / "results.h5", tmp_path / "results.csv"):
        data = read_results(path)
        assert sorted(data) == ["a.x", "b.y", "time_ns", "time_s"] and all(len(v) == 0 for v in data.values())


@pytest.mark.slow
def test_a_rerun_into_the_same_directory_keeps_nothing_of_the_old_run(tmp_path: Path) -> None:
    out = tmp_path / "out"
    subprocess.run([sys.executable, "-m", "cosim", "run", str(_scenario(tmp_path, 0.5)), "--out", str(out)],
                   cwd=ROOT, capture_output=True, text=True)
    assert (out / "summary.json").exists() and list(out.glob("*.png"))
    proc = _start(tmp_path, out)
    _wait_for_rows(proc, out, 200)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    assert _status(out)["status"] == "interrupted"
    assert not (out / "summary.json").exists() and not list(out.glob("*.png"))   # those were the old run's


def _kill_writer(path: Path, after_rows: int) -> None:
    code = f"""
import time, numpy as np
from cosim.master.results import ResultWriter
w = ResultWriter(["a.x", "b.y"], ["m", "s"], {str(path)!r}, flush_s=0.05, buffer_rows=64)
k = 0
while True:
    w.append(k * 1_000_000, np.array([k, 2.0 * k]))
    k += 1
    if k == {after_rows}:
        print("ready", flush=True)
    time.sleep(0.0005)
"""
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    proc.kill()            # SIGKILL: no clean-up at all
    proc.wait()


def test_a_file_cut_off_by_a_killed_process_reads_up_to_its_last_flush(tmp_path: Path) -> None:
    _kill_writer(tmp_path, 500)
    data = read_results(tmp_path)
    n = len(data["time_ns"])
    assert n >= 500
    assert np.array_equal(data["a.x"], np.arange(n)) and np.array_equal(data["b.y"], 2.0 * np.arange(n))
    assert read_units(tmp_path) == {"a.x": "m", "b.y": "s"}


def test_rows_reach_the_file_within_the_flush_time_and_are_not_kept_in_memory(tmp_path: Path) -> None:
    w = ResultWriter(["x"], ["1"], tmp_path, flush_s=0.2)
    for k in range(5000):
        w.append(k, np.array([float(k)]))
    assert _rows_in(tmp_path) >= 4096 and w._memory == []      # full buffers go out at once
    time.sleep(0.25)
    w.append(5000, np.array([5000.0]))                          # the next row after flush_s flushes
    assert _rows_in(tmp_path) == 5001
    w.close()
    assert read_results(tmp_path)["x"].tolist() == list(map(float, range(5001)))


def _rows_in(path: Path) -> int:
    return len(read_results(path)["time_ns"])


def test_json_files_are_replaced_whole_and_a_reserved_one_fits_a_full_disk(tmp_path: Path, monkeypatch) -> None:
    from cosim.master import results as R

    p = tmp_path / "status.json"
    write_json(p, {"status": "running"}, reserve=4096)
    assert p.stat().st_size == 4096 and json.loads(p.read_text()) == {"status": "running"}
    with pytest.raises(TypeError):  # a failed write leaves the old file as it was
        write_json(p, {object(): 1})
    assert json.loads(p.read_text()) == {"status": "running"}
    real_open = open

    def full_disk(path, mode="r", *args, **kw):   # no new file can be written any more
        if "w" in mode:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_open(path, mode, *args, **kw)

    monkeypatch.setattr(R, "open", full_disk, raising=False)
    write_json(p, {"status": "disk_full", "note": "x" * 500})
    assert json.loads(p.read_text()) == {"status": "disk_full", "note": "x" * 500}   # in place
    assert not list(tmp_path.glob(".*.part"))
    with pytest.raises(OSError, match="No space left"):   # a file without the room reserved
        write_json(tmp_path / "other.json", {"status": "x" * 500})


def test_status_json_is_running_while_the_run_goes(tmp_path: Path) -> None:
    out = tmp_path / "out"
    proc = _start(tmp_path, out)
    try:
        _wait_for_rows(proc, out, 100)
        assert _status(out)["status"] == "running"
    finally:
        proc.kill()
        proc.wait()
    assert _rows(out) >= 100      # killed outright, the streamed rows still read


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM to the parent", "Ctrl-C to the group"])
def test_runs_in_workers_stop_when_the_batch_is_stopped(tmp_path: Path, how: str) -> None:
    """Two long runs in two worker processes: a stop reaches them, they end 'interrupted'
    with their rows kept, and no worker outlives the parent."""
    files = [str(vertical(tmp_path, name, duration=600.0, length=400.0)) for name in ("a", "b")]
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cosim", "run", *files, "--out", str(out), "--no-plots",
                             "--workers", "2"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    for name in ("a", "b"):
        _wait_for_rows(proc, out / name, 200)
    t0 = time.monotonic()
    if how == "SIGTERM to the parent":
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 20, "the runs went on"
    assert proc.returncode == {"SIGTERM to the parent": 143, "Ctrl-C to the group": 130}[how], err
    for name in ("a", "b"):
        assert _status(out / name)["status"] == "interrupted" and _rows(out / name) >= 200
        _no_leftovers(out / name)
    time.sleep(1.0)
    ps = subprocess.run(["ps", "-o", "pid=", "--ppid", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert ps == [], f"processes left behind: {ps}"


def test_a_stop_while_the_plots_are_drawn_leaves_the_run_interrupted(tmp_path: Path, monkeypatch) -> None:
    from cosim import run_plots
    from cosim import scenario as S
    from cosim.run import run_scenario

    def stop(*_args, **_kw):
        raise KeyboardInterrupt

    monkeypatch.setattr(run_plots, "plot_run", stop)
    with pytest.raises(KeyboardInterrupt):
        run_scenario(S.load(vertical(tmp_path, "short", duration=0.2)), tmp_path / "o", tqdm=False)
    status = _status(tmp_path / "o")
    assert status["status"] == "interrupted" and "results.h5 is whole" in status["note"]
    assert status["rows"] == _rows(tmp_path / "o") > 0 and (tmp_path / "o" / "summary.json").is_file()
    _no_leftovers(tmp_path / "o")


def test_a_signal_during_a_flush_waits_until_the_rows_are_written(tmp_path: Path, monkeypatch) -> None:
    # Ctrl-C right after the flush has taken the rows from its buffer: the rows still reach
    # the file whole, and the stop comes after them
    from cosim.master.results import ResultWriter

    write = ResultWriter._write_rows

    def interrupted(self, t, v):
        os.kill(os.getpid(), signal.SIGINT)
        write(self, t, v)

    monkeypatch.setattr(ResultWriter, "_write_rows", interrupted)
    w = ResultWriter(["a"], None, tmp_path, csv=False, buffer_rows=4)
    with pytest.raises(KeyboardInterrupt):
        for k in range(4):
            w.append(k * 1_000_000, np.array([float(k)]))
    assert w.rows_written == 4
    w.close()
    assert read_results(tmp_path)["a"].tolist() == [0.0, 1.0, 2.0, 3.0]


def test_a_sigterm_after_an_ignored_ctrl_c_is_delivered_after_a_deferred_block() -> None:
    # a worker ignores Ctrl-C and stops on the SIGTERM its parent sends: both arrive while
    # the worker writes its files, the SIGTERM is not lost behind the ignored Ctrl-C
    from cosim.master.signals import Terminated, deferred, terminate_raises

    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with terminate_raises(), pytest.raises(Terminated):
            with deferred():
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGTERM)
                written = True        # the block runs to its end first
        assert written
    finally:
        signal.signal(signal.SIGINT, old)
