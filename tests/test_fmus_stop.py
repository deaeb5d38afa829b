"""Stopping a build: SIGTERM or Ctrl-C stops every gcc it started (cc1 included) and
leaves no build directory and no half-written file; the directories of a build killed
outright are removed by the next one."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from fmus import toolchain

ROOT = Path(__file__).resolve().parents[1]


def _processes_of(pid: int) -> list[str]:
    """Command lines of the processes working in a build directory of build `pid`."""
    mark, found = f"-p{pid}-", []
    for d in Path("/proc").iterdir():
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if mark in cmd and d.name != str(pid):
            found.append(cmd)
    return found


def _build_until_gcc_runs(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "fmus", "build-all", "-o", str(out), "--force"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 120
    while not any("cc1" in c for c in _processes_of(proc.pid)):
        assert proc.poll() is None and time.monotonic() < end, "the build ended before gcc was seen"
        time.sleep(0.02)
    return proc


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_stopped_build_stops_gcc_and_leaves_nothing_behind(tmp_path: Path, sig: int, code: int) -> None:
    out = tmp_path / "fmus"
    proc = _build_until_gcc_runs(out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == code and "gcc stopped" in err and "Traceback" not in err, err
    time.sleep(0.2)   # a killed cc1 is reaped by init
    assert not [c for c in _processes_of(proc.pid) if "<defunct>" not in c]
    assert not list(Path(tempfile.gettempdir()).glob(f"fmu-*-p{proc.pid}-*"))
    assert not list(out.rglob("*.part"))


def test_the_directories_of_a_killed_build_are_removed_by_the_next(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / f"fmu-DriveMotor-p{dead.pid}-abc123"
    live = tmp_path / f"fmu-DriveMotor-p{os.getpid()}-def456"
    other = tmp_path / "fmu-not-ours"
    for d in (stale, live, other):
        (d / "sources").mkdir(parents=True)
    assert toolchain.sweep_stale() == [stale]
    assert not stale.exists() and live.exists() and other.exists()
