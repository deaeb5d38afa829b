"""Where the full robot's stepping spends its instructions, part by part, as callgrind
counts them over the whole run (`make bench`; needs valgrind and its callgrind.h).

The scenario runs under `valgrind --tool=callgrind --instr-atstart=no`. The probe library
(cosim/c/bench_probe.c) switches the counting on around the stepping (Master._loop) by
client request, and every call of a part runs inside that part's own trampoline of the
library, whose inclusive count callgrind_annotate reports. A part called from within
another (the gait, from the bus's host node) is taken off its caller's count.

Conditions of the measurement: the results writer and the streamed CAN log flush when
their buffers fill (rows, so simulated time) instead of every second of wall time, which
under callgrind's slowdown would flush tens of times as often. The trampolines' own cost
is calibrated in the same run (a wrapped no-op called CALIBRATION_CALLS times) and taken
off: the part of a call inside the trampoline from the part, the part outside from its
caller.
"""
from __future__ import annotations

import importlib
import importlib.util
import json
import math
import re
import shutil
import subprocess
import sys
import tempfile
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PROBE_SOURCE = Path(__file__).resolve().parent / "c" / "bench_probe.c"
CALLGRIND_H = Path("/usr/include/valgrind/callgrind.h")
CALIBRATION_CALLS = 20000

# (part, what it is, the methods whose calls are the part: (module, class, method), the
# C functions whose inclusive counts are the part: what the stepping kernel calls)
PARTS: tuple[tuple[str, str, tuple[tuple[str, str, str], ...], tuple[str, ...]], ...] = (
    ("fmus", "15 actuator FMUs: their RK4 work and the batch's C call", (), ("fmu_batch_step",)),
    ("robot", "robot block: chain dynamics and contacts (compiled), its substeps", (), ("robot_block",)),
    ("walls", "wall queries of the pipe (every 5th step in a bend)", (), ("walls_query",)),
    ("invariants", "physical invariants, after every step (the kernel's screen, Python's check)",
     (("cosim.invariants", "PipeInvariants", "check"),), ("invariant_screen",)),
    ("bus", "CAN network: drive nodes, host node, wire, log writer",
     (("can_bus.compiled", "CompiledBus", "drain"),), ("cbus_run",)),
    ("gait", "gait (the host's function, every 10 ms)", (("cosim.gait", "Gait", "__call__"),), ("gait_run",)),
    ("writer", "results writer: rows, HDF5, CSV",
     (("cosim.master.results", "ResultWriter", "next_row"), ("cosim.master.results", "ResultWriter", "commit"),
      ("cosim.master.results", "ResultWriter", "flush")), ()),
)
BOOKKEEPING = "master bookkeeping: the stepping loop, signal exchange, NaN check, progress"

def probe_module() -> ModuleType | None:
    """The probe (cosim/c/bench_probe.c), built on first use; None without gcc, valgrind's
    callgrind.h or Python's headers."""
    import sysconfig

    from cosim.master.helper_so import compiled

    include = Path(sysconfig.get_paths()["include"])
    if not CALLGRIND_H.is_file() or not (include / "Python.h").is_file():
        return None
    try:
        so = compiled(PROBE_SOURCE, ("-O1", f"-I{include}"))
    except subprocess.CalledProcessError:
        return None
    if so is None:
        return None
    spec = importlib.util.spec_from_file_location("cosim_bench_probe", so)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Calls:
    """Calls of each part while counting, by the part it was called from ('' at the top)."""

    def __init__(self, counting: bool = False) -> None:
        self.counting = counting
        self.stack: list[str] = []
        self.by_parent: Counter[tuple[str, str]] = Counter()


def _in_part(probe: ModuleType, part: str, fn: Callable, calls: _Calls) -> Callable:
    """fn, each call of it made inside the probe's C function of the part."""
    enter = getattr(probe, f"part_{part}")
    stack, by_parent = calls.stack, calls.by_parent

    def wrapped(*args: Any, **kwargs: Any) -> Any:
        if calls.counting:
            by_parent[(part, stack[-1] if stack else "")] += 1
        stack.append(part)
        try:
            return enter(fn, *args, **kwargs)
        finally:
            stack.pop()

    return wrapped


def measure(name: str, mode: str, out_json: Path, duration_s: float | None = None) -> None:
    """Run the scenario (whole, or duration_s; `mode` 'can' or 'no_can') with every part
    trampolined and the counting on around the stepping; write the calls, steps and
    calibration to out_json."""
    import tomllib

    import can_bus.traffic
    from cosim import scenario as S
    from cosim.master import results
    from cosim.master.master import Master
    from cosim.run import run_scenario

    probe = probe_module()
    if probe is None:
        sys.exit("the probe cannot be built (gcc and valgrind's callgrind.h are needed)")
    calls = _Calls()
    for part, _what, targets, _c in PARTS:
        for module, cls, method in targets:
            owner = getattr(importlib.import_module(module), cls)
            setattr(owner, method, _in_part(probe, part, getattr(owner, method), calls))
    writer_init = results.ResultWriter.__init__

    def on_rows(self: Any, *args: Any, **kwargs: Any) -> None:
        writer_init(self, *args, **{**kwargs, "flush_s": math.inf})   # flush when the buffer is full

    results.ResultWriter.__init__ = on_rows     # type: ignore[method-assign]
    can_bus.traffic.LOG_FLUSH_S = math.inf
    loop = Master._loop
    done: dict[str, int] = {}

    def counted(self: Any, stop_ns: int, writer: Any, *args: Any) -> None:
        steps = self.steps
        probe.start()
        calls.counting = True
        try:
            loop(self, stop_ns, writer, *args)
            if writer is not None:
                writer.flush()         # the rows left in its buffer, counted with the run
            _calibrate(probe)
        finally:
            calls.counting = False
            probe.stop()
        done["steps"] = done.get("steps", 0) + self.steps - steps

    Master._loop = counted  # type: ignore[method-assign,assignment]
    doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
    doc.setdefault("can", {})["enabled"] = mode == "can"
    if duration_s is not None:
        doc["scenario"]["duration_s"] = duration_s
    with tempfile.TemporaryDirectory() as tmp:
        run_scenario(S.parse(doc, Path(f"{name}.toml")), Path(tmp) / "run", tqdm=False, plots=False)
    out_json.write_text(json.dumps({"steps": done["steps"], "calibration_calls": CALIBRATION_CALLS,
                                    "calls": [[p, parent, n] for (p, parent), n in calls.by_parent.items()]}))


def _calibrate(probe: ModuleType) -> None:
    """A wrapped no-op, CALIBRATION_CALLS times, all inside one more part."""
    spare = _Calls(counting=True)
    noop = _in_part(probe, "calibration", lambda: None, spare)

    def many() -> None:
        for _ in range(CALIBRATION_CALLS):
            noop()

    _in_part(probe, "calibration_loop", many, spare)()


_C_PARTS = {fn: part for part, _w, _t, functions in PARTS for fn in functions}
_INCLUSIVE = re.compile(r"^\s*([\d,]+)\s.*?[\s:](part_\w+|PROGRAM TOTALS|" + "|".join(_C_PARTS) + r")\b")


def inclusive_counts(callgrind_out: Path) -> dict[str, int]:
    """Inclusive instruction counts of the trampolines ('fmus', ...), of the C functions
    of the parts ('c:fmu_batch_step', ...) and 'total'."""
    text = subprocess.run(["callgrind_annotate", "--inclusive=yes", "--threshold=100", str(callgrind_out)],
                          capture_output=True, text=True, check=True).stdout
    counts: dict[str, int] = {}
    for line in text.splitlines():
        m = _INCLUSIVE.match(line)
        if m:
            name = m.group(2)
            key = "total" if name == "PROGRAM TOTALS" else name[len("part_"):] if name.startswith("part_") \
                else f"c:{name}"
            counts.setdefault(key, int(m.group(1).replace(",", "")))
    return counts


def per_step(counts: dict[str, int], run: dict[str, Any]) -> dict[str, float]:
    """Instructions per step of every part by itself (the calibrated overhead and the parts
    called from it taken off), of the master's bookkeeping (the rest), of the probe (its
    calibrated overhead) and of the whole stepping ('total', the sum of all of them)."""
    k = run["calibration_calls"]
    inner = counts.get("calibration", 0) / k                      # a call's cost inside its trampoline
    outer = (counts.get("calibration_loop", 0) - counts.get("calibration", 0)) / k   # ... outside it
    n = Counter[str]()
    for part, _parent, c in run["calls"]:
        n[part] += c
    own = {p: counts.get(p, 0) - n[p] * inner for p, _w, _t, _c in PARTS}
    rest = counts["total"] - counts.get("calibration_loop", 0)   # the stepping
    stepping = rest
    for fn, part in _C_PARTS.items():      # called by the kernel, outside every trampoline
        own[part] += counts.get(f"c:{fn}", 0)
        rest -= counts.get(f"c:{fn}", 0)
    for part, parent, c in run["calls"]:
        share = counts.get(part, 0) * c / n[part]                 # these calls' inclusive count
        if parent:                                                 # a part called from another part
            own[parent] -= share + c * outer
        else:
            rest -= share + c * outer
    rows = {p: own[p] / run["steps"] for p, _w, _t, _c in PARTS}
    rows["bookkeeping"] = rest / run["steps"]
    rows["probe"] = sum(c for _p, _q, c in run["calls"]) * (inner + outer) / run["steps"]
    rows["total"] = stepping / run["steps"]
    return rows


def instructions_by_part(name: str, duration_s: float | None = None) -> dict[str, Any] | None:
    """Per-step instruction counts of `name`'s whole run (or its first duration_s) by part,
    with and without CAN (None without valgrind or the probe)."""
    if shutil.which("valgrind") is None or shutil.which("callgrind_annotate") is None or probe_module() is None:
        return None
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("can", "no_can"):
            cg, run_json = Path(tmp) / f"{mode}.out", Path(tmp) / f"{mode}.json"
            proc = subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={cg}",
                                   f"--log-file={tmp}/{mode}.log", sys.executable, "-m", "cosim.bench_parts",
                                   "measure", name, mode, str(run_json),
                                   *([] if duration_s is None else [str(duration_s)])],
                                  cwd=ROOT, capture_output=True, text=True)
            if proc.returncode:
                raise RuntimeError(f"the {mode} run under callgrind failed (exit {proc.returncode}): "
                                   + " | ".join(proc.stderr.strip().splitlines()[-3:]))
            run = json.loads(run_json.read_text())
            out[mode] = {"steps": run["steps"], "per_step": per_step(inclusive_counts(cg), run)}
    return out


if __name__ == "__main__":
    if len(sys.argv) in (5, 6) and sys.argv[1] == "measure":
        measure(sys.argv[2], sys.argv[3], Path(sys.argv[4]), float(sys.argv[5]) if len(sys.argv) == 6 else None)
    else:
        sys.exit("usage: python -m cosim.bench_parts measure SCENARIO can|no_can OUT.json [SIM_S] (under callgrind)")
