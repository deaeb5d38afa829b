"""gcc and the build's temporary directories, kept ours to stop.

Each gcc runs in its own process group, so that stopping a build (SIGTERM, Ctrl-C)
stops gcc and the cc1/as/ld it started, not only the driver; a build's temporary
directories carry its PID, so that those of a build killed outright (SIGKILL, which
no process can clean up after) are removed by the next build.
"""
from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import tempfile
import threading
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

from .errors import CompilerWarning, ToolchainError

_RUNNING: set[subprocess.Popen] = set()
_LOCK = threading.Lock()
_STOPPING = threading.Event()
_PREFIX = "fmu-"
_OWNER = re.compile(r"-p(\d+)-[^-]*$")   # ...-p<pid>-<random>


# gcc -O2's time grows faster than the length of one function (a chain of 1000 states:
# 0.36 MB of C, 12 s at -O2 and 1.8 s at -Og; 3000 states: 95 s and 5 s); the C of a
# larger model is compiled -Og, which keeps most of -O1's optimizations.
OPTIMIZE_LIMIT_BYTES = 256 * 1024


def optimization(c_source: Path) -> str:
    """The -O flag for one generated model's C."""
    return "-O2" if c_source.stat().st_size <= OPTIMIZE_LIMIT_BYTES else "-Og"


def run_gcc(args: Sequence[str]) -> None:
    """gcc with args; a ToolchainError says why it failed, its warnings become CompilerWarnings."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise ToolchainError(f"C compiler '{cc}' not found on PATH: install gcc (apt-get install gcc) or set CC")
    with _LOCK:
        if _STOPPING.is_set():
            raise ToolchainError("the build is stopping")
        proc = subprocess.Popen([cc, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                process_group=0)
        _RUNNING.add(proc)
    try:
        _, stderr = proc.communicate()
    finally:
        with _LOCK:
            _RUNNING.discard(proc)
    if proc.returncode != 0:
        raise ToolchainError(f"gcc failed ({cc} {' '.join(args)}):\n{stderr[-4000:]}")
    if stderr.strip():
        target = Path(args[list(args).index("-o") + 1]).name if "-o" in args else "?"
        warnings.warn(f"{cc} warned building {target}:\n{stderr.strip()[-4000:]}", CompilerWarning, stacklevel=2)


def stop_all(grace_s: float = 1.0) -> None:
    """Stop every gcc this process started (and what each started), and start no more:
    SIGTERM first (gcc then removes its own temporary files), SIGKILL after grace_s."""
    with _LOCK:
        _STOPPING.set()
        running = list(_RUNNING)
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for proc in running:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace_s
        while sig == signal.SIGTERM and time.monotonic() < deadline and any(p.poll() is None for p in running):
            time.sleep(0.01)


def allow_again() -> None:
    """After stop_all: a later build in the same process may run gcc again."""
    _STOPPING.clear()


def temporary_dir(ident: str) -> tempfile.TemporaryDirectory:
    """A build directory for one FMU, named for this process (see sweep_stale)."""
    return tempfile.TemporaryDirectory(prefix=f"{_PREFIX}{ident}-p{os.getpid()}-")


def sweep_stale() -> list[Path]:
    """Remove the build directories of builds whose process no longer exists; the removed."""
    removed = []
    for d in Path(tempfile.gettempdir()).glob(f"{_PREFIX}*-p*-*"):
        m = _OWNER.search(d.name)
        if m and d.is_dir() and not _alive(int(m[1])):
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
