"""Per-FMU-step cost of the master's FMU path beside a plain FMPy loop, in the same run.

    python -m cosim.master.bench [--fmu fmus/build/DriveMotor.fmu] [--steps 20000]
                                 [--repeats 7] [--fmus 6] [--json]

Measured, each as the median of interleaved repeats (microseconds per FMU-step):
  plain      FMU2Slave.setReal(all inputs) + doStep + getReal(all outputs)
  component  FMUComponent.set_inputs + step + get_outputs (one call each)
  master     Master.advance over N copies of the FMU, Jacobi, no recording: the above
             plus gathering inputs, output copies and the NaN check, per FMU-step
  doStep     the raw fmi2DoStep alone (the FMU's own work plus one ctypes call)

Inputs are held at an operating point (first input 10, e.g. w_ref = 10 rad/s; others
0.1): the FMU's own cost depends on it (a DriveMotor near standstill took about twice
as long per doStep here), so compare variants only within one run.
"""
from __future__ import annotations

import argparse
import gc
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from .fmu import FMUComponent
from .master import Master

DEFAULT_FMU = Path(__file__).resolve().parents[2] / "fmus" / "build" / "DriveMotor.fmu"


def _inputs(n_in: int) -> list[float]:
    return [10.0 if j == 0 else 0.1 for j in range(n_in)]


def _plain(fmu: Path, steps: int, h_ns: int, tmp: Path) -> float:
    md = read_model_description(str(fmu))
    d = extract(str(fmu), str(tmp / "plain"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="plain")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    vr_in = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    vr_out = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    u = _inputs(len(vr_in))
    h = h_ns / 1e9
    t0 = time.perf_counter()
    for k in range(steps):
        s.setReal(vr_in, u)
        s.doStep(k * h_ns / 1e9, h)
        s.getReal(vr_out)
    dt = time.perf_counter() - t0
    s.terminate()
    s.freeInstance()
    shutil.rmtree(tmp / "plain", ignore_errors=True)
    return dt / steps * 1e6


def _component(fmu: Path, steps: int, h_ns: int) -> tuple[float, float]:
    c = FMUComponent("bench", fmu)
    c.setup(0)
    u = np.array(_inputs(len(c.inputs)))
    set_inputs, step, get_outputs = c.set_inputs, c.step, c.get_outputs
    t0 = time.perf_counter()
    for k in range(steps):
        set_inputs(u)
        step(k * h_ns, h_ns)
        get_outputs()
    per_step = (time.perf_counter() - t0) / steps * 1e6
    # the raw doStep alone, continuing on the same instance
    do_step, comp, flag = c._do_step, c._c, c._no_set_prior
    from ctypes import c_double
    hc = c_double(h_ns / 1e9)
    t0 = time.perf_counter()
    for k in range(steps, 2 * steps):
        do_step(comp, c_double(k * h_ns / 1e9), hc, flag)
    raw = (time.perf_counter() - t0) / steps * 1e6
    c.terminate()
    c.close()
    return per_step, raw


def _master(fmu: Path, steps: int, h_ns: int, n_fmus: int) -> float:
    comps = [FMUComponent(f"f{i}", fmu) for i in range(n_fmus)]
    fixed = {f"{c.name}.{p.name}": v for c in comps for p, v in zip(c.inputs, _inputs(len(c.inputs)))}
    m = Master(comps, [], step_ns=h_ns, fixed_inputs=fixed)
    m.initialize(0)
    t0 = time.perf_counter()
    m.advance(steps * h_ns)
    dt = time.perf_counter() - t0
    m.terminate()
    m.close()
    return dt / (steps * n_fmus) * 1e6


def measure(fmu: str | Path = DEFAULT_FMU, steps: int = 20_000, repeats: int = 7, n_fmus: int = 6,
            h_ns: int = 1_000_000) -> dict:
    """Medians (and min/max) in microseconds per FMU-step, measured interleaved."""
    fmu = Path(fmu)
    runs: dict[str, list[float]] = {"plain": [], "component": [], "master": [], "doStep": []}
    tmp = Path(tempfile.mkdtemp(prefix="cosim-bench-"))
    gc_was = gc.isenabled()
    gc.disable()  # a collection in the middle of one variant would bias the ratio
    try:
        for _ in range(repeats):
            runs["plain"].append(_plain(fmu, steps, h_ns, tmp))
            comp, raw = _component(fmu, steps, h_ns)
            runs["component"].append(comp)
            runs["doStep"].append(raw)
            runs["master"].append(_master(fmu, max(1, steps // n_fmus), h_ns, n_fmus))
    finally:
        if gc_was:
            gc.enable()
        shutil.rmtree(tmp, ignore_errors=True)
    out: dict[str, Any] = {"fmu": fmu.name, "steps": steps, "repeats": repeats, "n_fmus_master": n_fmus, "h_ns": h_ns,
           "python": sys.version.split()[0]}
    for k, v in runs.items():
        out[k] = {"median_us": statistics.median(v), "min_us": min(v), "max_us": max(v)}
    out["ratio_plain_over_component"] = out["plain"]["median_us"] / out["component"]["median_us"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.master.bench", allow_abbrev=False,
                                 description="per-FMU-step cost: master FMU path vs plain FMPy loop")
    ap.add_argument("--fmu", default=str(DEFAULT_FMU))
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--fmus", type=int, default=6, help="FMU copies in the master variant")
    ap.add_argument("--json", action="store_true")
    ns = ap.parse_args(argv)
    r = measure(ns.fmu, ns.steps, ns.repeats, ns.fmus)
    if ns.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"{r['fmu']}: {r['steps']} steps x {r['repeats']} repeats (median [min..max], us per FMU-step)")
    for k, label in (("plain", "plain FMU2Slave setReal+doStep+getReal"),
                     ("component", "FMUComponent set_inputs+step+get_outputs"),
                     ("master", f"Master.advance, {r['n_fmus_master']} FMUs, Jacobi"),
                     ("doStep", "raw fmi2DoStep alone")):
        m = r[k]
        print(f"  {label:46s} {m['median_us']:6.2f}  [{m['min_us']:.2f}..{m['max_us']:.2f}]")
    print(f"  plain / component: {r['ratio_plain_over_component']:.1f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
