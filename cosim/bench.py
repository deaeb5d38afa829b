"""`make bench`: every speed figure of the pipeline, measured in one run, into
results/bench.json and the generated docs/benchmarks.md.

    python -m cosim.bench [--repeats 3] [--quick] [--skip-sweep] [--out-json F] [--out-md F]

Figures (each the median of `repeats` with its min..max):
  scenarios   real-time factor (simulated s per wall s of the run) of every scenario,
              with and without the CAN bus
  master      per FMU-step cost: a plain FMPy loop, FMUComponent, the master over 6
              FMUs, and the raw fmi2DoStep; the master's overhead is master - doStep
  robot       the contact model per 1 ms communication step and per substep
  scaling     real-time factor against the number of actuator FMUs (1, 3, 15, 60) and
              against the communication step
  build       FMU build time of the Modelica package, cold and cached
  can_fuzz    100,000 random frames into the drive nodes: no exception, valid states
  sweep       tuning-sweep throughput (points per minute) with 1 and 2 workers
  instructions  callgrind's instruction count per step of the full robot's whole run,
              by part, with and without CAN (repeatable, unlike seconds; needs valgrind)
  libcosim    the 15 actuator FMUs in libcosim and in our master, alternated
  process     a whole `python -m cosim run elbow45_roll_align` process, with and
              without its plots
  make_cosim  `make cosim`, set up (skipped with --skip-make-cosim)
and the speed targets against what was measured (cosim.bench_process.TARGETS).

Ratios hold only within one run (the machine is shared); the file records the machine,
the versions and the date.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cosim import bench_parts, bench_process
from cosim.master.results import write_json

ROOT = Path(__file__).resolve().parents[1]
OUT_JSON = ROOT / "results" / "bench.json"
OUT_MD = ROOT / "docs" / "benchmarks.md"
TARGET_RTF = 50.0          # issue: full robot (15 FMUs + contact + CAN) on one core
TARGET_OVERHEAD_US = 1.5   # issue: master overhead per FMU-step


def spread(values: Sequence[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "n": len(values)}


def _progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


# -- scenarios ----------------------------------------------------------------------------

def scenario_rtf(names: Sequence[str], repeats: int, duration_s: float | None = None) -> dict[str, Any]:
    """RTF of each scenario with and without CAN, alternating the two so that load on the
    machine hits both alike."""
    from cosim import scenario as S
    from cosim.run import run_scenario

    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
            faults = bool(doc.get("can", {}).get("fault") or doc.get("can", {}).get("sdo"))
            if duration_s is not None and not faults:   # a shortened run could end before its faults
                doc["scenario"]["duration_s"] = min(duration_s, doc["scenario"]["duration_s"])
            rtf: dict[str, list[float]] = {"can": [], "no_can": []}
            for k in range(repeats):
                for can in ((True,) if faults else (True, False)):
                    d = json.loads(json.dumps(doc))
                    d.setdefault("can", {})["enabled"] = can
                    s = run_scenario(S.parse(d, Path(f"{name}.toml")), Path(tmp) / f"{name}-{can}-{k}",
                                     tqdm=False, plots=False)
                    rtf["can" if can else "no_can"].append(s["real_time_factor"])
            out[name] = {k: spread(v) for k, v in rtf.items() if v}
            _progress(f"  {name}: " + ", ".join(f"{k} {v['median']:.1f}x" for k, v in out[name].items() if v))
    return out


# -- scaling ------------------------------------------------------------------------------

def _actuator_set(n: int) -> list[tuple[str, str]]:
    """n actuator FMUs in the robot's proportions (6 drives : 6 SEAs : 3 roll motors)."""
    robot = ["DriveMotor"] * 6 + ["HingeSEA"] * 6 + ["RollMotor"] * 3
    order = [robot[i] for i in (0, 6, 12, 1, 7, 2, 8, 13, 3, 9, 4, 10, 14, 5, 11)]
    return [(f"a{i}", order[i % 15]) for i in range(n)]


def fmu_scaling(counts: Sequence[int], repeats: int, sim_s: float = 1.0) -> dict[str, Any]:
    """RTF of the master stepping n actuator FMUs (inputs held at an operating point,
    1 ms step, the co-simulation's RK4 substep, no recording): what the FMUs and the
    master cost without robot or bus."""
    from cosim.assembly import FMU_SUBSTEP_S
    from cosim.master import FMUComponent, Master

    build = ROOT / "fmus" / "build"
    out = {}
    for n in counts:
        vals = []
        for _ in range(repeats):
            comps = [FMUComponent(name, build / f"{cls}.fmu", {"solver_max_step": FMU_SUBSTEP_S})
                     for name, cls in _actuator_set(n)]
            fixed = {f"{c.name}.{p.name}": (10.0 if j == 0 else 0.1) for c in comps for j, p in enumerate(c.inputs)}
            m = Master(comps, [], step_ns=1_000_000, fixed_inputs=fixed)
            try:
                m.initialize(0)
                t = time.perf_counter()
                m.advance(int(sim_s * 1e9))
                vals.append(sim_s / (time.perf_counter() - t))
            finally:
                m.terminate()
                m.close()
        out[str(n)] = spread(vals)
        _progress(f"  {n} FMUs: {out[str(n)]['median']:.0f}x")
    return out


def step_scaling(name: str, steps_ms: Sequence[float], repeats: int, duration_s: float = 1.0) -> dict[str, Any]:
    from cosim import scenario as S
    from cosim.run import run_scenario

    doc = tomllib.loads((S.SCENARIO_DIR / f"{name}.toml").read_text())
    doc["scenario"]["duration_s"] = duration_s
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for h in steps_ms:
            d = json.loads(json.dumps(doc))
            d["scenario"]["step_ms"] = h
            vals = [run_scenario(S.parse(d, Path(f"{name}.toml")), Path(tmp) / f"{h}-{k}", tqdm=False,
                                 plots=False)["real_time_factor"] for k in range(repeats)]
            out[str(h)] = spread(vals)
            _progress(f"  {name} step {h} ms: {out[str(h)]['median']:.1f}x")
    return {"scenario": name, "with_can": True, "rtf_by_step_ms": out}


# -- components ---------------------------------------------------------------------------

def master_overhead(repeats: int, steps: int) -> dict[str, Any]:
    from cosim.master.bench import measure

    r = measure(steps=steps, repeats=repeats)
    r["overhead_us"] = r["master"]["median_us"] - r["doStep"]["median_us"]
    r["plain_overhead_us"] = r["plain"]["median_us"] - r["doStep"]["median_us"]
    return r


def robot_cost() -> dict[str, Any]:
    from cosim.robot.bench import bench
    from cosim.robot.params import DynamicsParams

    sub = DynamicsParams().substeps
    out = {}
    for kinds in ("rigid", "foldable"):
        r = bench(kinds, n=2000)
        step = r["set_inputs+step+get_outputs"]["us_per_step"]
        out[kinds] = {"us_per_step": step, "us_per_substep": step / sub, "substeps_per_step": sub,
                      "us_per_step_with_wall_refresh": r["... + refresh_walls"]["us_per_step"]}
    return out


def build_time(repeats: int) -> dict[str, Any]:
    """`python -m fmus build-all` into a fresh directory (cold: --force, so nothing is
    reused but the compiled FMI wrapper object), then again (cached); `repeats` times."""
    runs: dict[str, list[float]] = {"cold_s": [], "cached_s": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            for label, extra in (("cold_s", ["--force"]), ("cached_s", [])):
                t = time.perf_counter()
                subprocess.run([sys.executable, "-m", "fmus", "build-all", "-o", tmp, *extra], check=True,
                               capture_output=True, cwd=ROOT)
                runs[label].append(time.perf_counter() - t)
    return {k: spread(v) for k, v in runs.items()}


CHAIN_MODEL = """model Chain{n} "{n} first-order lags in a chain: the compiler's size benchmark"
  parameter Integer n = {n};
  parameter Real k(unit = "1/s") = 2.0;
  Real x[n](each start = 1.0);
  output Real y;
equation
  der(x[1]) = -k*x[1];
  for i in 2:n loop
    der(x[i]) = k*(x[i - 1] - x[i]) + 0.1*sin(x[i]);
  end for;
  y = x[n];
end Chain{n};
"""
LARGE_MODEL_STATES = 1000
LARGE_MODEL_TARGET = {"wall_s": 60.0, "peak_rss_mb": 2048.0}


# Runs `python -m MODULE ARGS` and writes, as it exits, the peak resident memory (kB) of its
# own memory since its exec (VmHWM) or of the largest child it waited for (gcc), whichever
# is larger. Not the wait4 figure of the child: Linux carries the RSS the child had when it
# was forked, a copy of this (large) process, into that.
_PEAK_PROBE = """import atexit, resource, runpy, sys
out, module = sys.argv.pop(1), sys.argv.pop(1)
def peak():
    own = next(int(ln.split()[1]) for ln in open("/proc/self/status") if ln.startswith("VmHWM:"))
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    open(out, "w").write(str(max(own, kids)))
atexit.register(peak)
sys.argv[0] = module
runpy.run_module(module, run_name="__main__", alter_sys=True)
"""


def peak_rss_run(module: str, args: Sequence[str]) -> dict[str, Any]:
    """`python -m module args` (output discarded): wall time, exit code and peak RSS (MB)."""
    with tempfile.TemporaryDirectory() as tmp:
        kb = Path(tmp) / "peak_kb"
        t = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", _PEAK_PROBE, str(kb), module, *args], cwd=ROOT,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wall = time.perf_counter() - t
        peak = int(kb.read_text()) / 1024 if kb.is_file() else math.nan
    return {"wall_s": wall, "peak_rss_mb": peak, "exit": proc.returncode}


def large_model_build(states: int = LARGE_MODEL_STATES) -> dict[str, Any]:
    """`python -m fmus build` of a chain of `states` states, cold: wall time and the
    peak resident memory of the largest process (Python or gcc)."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"Chain{states}.mo"
        src.write_text(CHAIN_MODEL.format(n=states))
        run = peak_rss_run("fmus", ["build", f"Chain{states}", "--sources", str(src), "-o", str(Path(tmp) / "o")])
    out = {"states": states, **run, "target": LARGE_MODEL_TARGET}
    _progress(f"  {states} states: {out['wall_s']:.1f} s, peak RSS {out['peak_rss_mb']:.0f} MB")
    return out


MEMORY_SCENARIO = """# a long vertical climb over the bus: how memory grows with the simulated time
[scenario]
description = "memory benchmark: vertical climb of {duration:g} s"
duration_s = {duration}
[pipe]
direction_deg = 90.0
diameter = 0.075
mu = 0.7
[[pipe.segment]]
type = "straight"
length = {length}
[robot]
start_s = 0.6
modules = "rigid"
rigid_contacts = 3
[gait]
speed_m_s = 0.5
ramp_s = 0.5
"""
MEMORY_TARGET = 1.25   # peak RSS of the 240 s run over that of the 30 s run


def memory(durations: Sequence[float] = (30.0, 240.0)) -> dict[str, Any]:
    """Peak resident memory of a whole `cosim run` process (CAN, checks; its plots drawn
    in worker processes of their own) for a short and a long simulated climb; their ratio
    says whether memory grows with the simulated time."""
    out: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for d in durations:
            scn = Path(tmp) / f"climb_{d:g}s.toml"
            scn.write_text(MEMORY_SCENARIO.format(duration=d, length=0.5 * d + 5.0))
            out[f"{d:g}"] = peak_rss_run("cosim", ["run", str(scn), "--out", str(Path(tmp) / scn.stem)])
            _progress(f"  {d:g} s simulated: peak RSS {out[f'{d:g}']['peak_rss_mb']:.0f} MB")
    lo, hi = (out[f"{d:g}"]["peak_rss_mb"] for d in (durations[0], durations[-1]))
    return {"runs": out, "ratio": hi / lo, "target": MEMORY_TARGET}


def can_fuzz(frames: int = 100_000) -> dict[str, Any]:
    """The drive nodes under random frames (can_bus.fuzz): no exception, valid states."""
    from can_bus.fuzz import fuzz

    return fuzz(frames=frames, seed=0).report()


def sweep_throughput(repeats: int) -> dict[str, Any]:
    """Co-simulations per minute of the shipped small study (72 runs) serially and with 2
    worker processes (the whole study from scratch each time, pool start-up included),
    alternated. A shorter study would mostly measure the workers' start-up."""
    from cosim.tuning.study import load
    from cosim.tuning.sweep import points_per_minute

    study = load(ROOT / "cosim" / "tuning" / "studies" / "small.toml")
    runs: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for n, v in points_per_minute(study, (1, 2)).items():
            runs[n].append(v)
    one, two = spread(runs[1]), spread(runs[2])
    return {"study": "cosim/tuning/studies/small.toml", "points_per_min_1": one["median"],
            "points_per_min_2": two["median"], "workers_1": one, "workers_2": two,
            "speedup_2_over_1": two["median"] / one["median"]}


# -- report -------------------------------------------------------------------------------

def _versions() -> dict[str, str]:
    from importlib.metadata import version

    out = {"python": platform.python_version()}
    for p in ("numpy", "scipy", "fmpy", "casadi", "python-can", "cantools", "pymoca", "dask"):
        try:
            out[p] = version(p)
        except Exception:
            out[p] = "-"
    return out


def _machine() -> dict[str, Any]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "system": platform.platform()}


def _f(x: dict[str, float] | None, unit: str = "x", fmt: str = ".1f") -> str:
    if not x:
        return "-"
    return f"{x['median']:{fmt}}{unit} [{x['min']:{fmt}}..{x['max']:{fmt}}]"


def _us(d: dict[str, float]) -> dict[str, float]:
    return {"median": d["median_us"], "min": d["min_us"], "max": d["max_us"]}


def budget(r: dict[str, Any]) -> dict[str, float] | None:
    """Microseconds per 1 ms step of the full robot (elbow45_roll_align) with the bus, and
    the 15 FMUs' and the foldable robot's own share from their benchmarks of this run."""
    sc = r.get("scenarios", {}).get("elbow45_roll_align", {})
    if "can" not in sc:
        return None
    total = 1e3 / sc["can"]["median"]
    fmus = 1e3 / r["scaling"]["fmus"]["15"]["median"]
    robot = r["robot"]["foldable"]["us_per_step"]
    return {"total_us": total, "fmus_us": fmus, "robot_us": robot, "rest_us": total - fmus - robot,
            "budget_us": 1e3 / TARGET_RTF}


def _budget(r: dict[str, Any]) -> list[str]:
    b = budget(r)
    if b is None:
        return []
    rows = [("15 actuator FMUs (their own RK4 work and the batch's C call)", b["fmus_us"]),
            ("robot: chain dynamics and contacts, 5 substeps", b["robot_us"]),
            ("the rest: the bus, the wall queries in the elbow, the gait, the invariants' screen, the rows and "
             "their files, the kernel's exchange", b["rest_us"])]
    out = ["", "### Where the full robot's time goes", "",
           f"One 1 ms step of elbow45_roll_align with the bus takes {b['total_us']:.0f} us; 50x real time "
           f"leaves {b['budget_us']:.0f} us. From the figures of this run:", "",
           "| part | us per step |", "| --- | --- |"]
    out += [f"| {name} | {v:.0f} |" for name, v in rows]
    compiled = b["fmus_us"] + b["robot_us"]
    out += ["", f"The FMUs and the robot alone take {compiled:.0f} us, against the {b['budget_us']:.0f} us that 50x "
                "leaves. The stepping kernel (cosim/master/c/kernel.c) runs the whole step in C: the bus "
                "(can_bus/c/bus.c), the robot block, the FMU batch, the wall queries (cosim/pipe/c/walls.c), the "
                "invariants' screen, the gait (cosim/c/gait.c) and the rows, byte-identical to the Python loop and "
                "nodes they were written from; Python is left with the results files (HDF5, and the CSV's "
                "formatting), the bus's log lines and reports, and the progress. What would close the gap: the "
                "FMUs' own share cut by a stiff-aware integrator with a longer substep, and the robot block's."]
    out += _instructions(r.get("instructions"))
    return out


def _instructions(ins: dict[str, Any] | None) -> list[str]:
    """The per-part instruction table (cosim.bench_parts), with and without CAN."""
    if not ins:
        return ["", "Instructions by part: not measured (they need valgrind with its callgrind.h, gcc and "
                    "Python's headers)."]
    parts = [(p, what) for p, what, _t, _c in bench_parts.PARTS] + [("bookkeeping", bench_parts.BOOKKEEPING)]
    can, no_can = ins["can"]["per_step"], ins["no_can"]["per_step"]
    out = ["", f"Instructions per 1 ms step of the whole run ({ins['can']['steps']} steps), counted by callgrind "
               "(they repeat from run to run, unlike seconds), each part in its own row (cosim/bench_parts.py):",
           "", "| part | k instr per step, CAN | no CAN |", "| --- | --- | --- |"]
    out += [f"| {what} | {can[p] / 1e3:.0f} | {no_can[p] / 1e3:.0f} |" for p, what in parts]
    out += [f"| the probe's own calls (calibrated in the run, taken off the parts) | {can['probe'] / 1e3:.0f} | "
            f"{no_can['probe'] / 1e3:.0f} |",
            f"| **total** | **{can['total'] / 1e3:.0f}** | **{no_can['total'] / 1e3:.0f}** |"]
    return out


def markdown(r: dict[str, Any]) -> str:
    m = r["master"]
    lines = [
        "# Benchmarks", "",
        f"Generated by `make bench` (`python -m cosim.bench`) on {r['date']}; do not edit by hand.", "",
        f"Machine: {r['machine']['cpu']}, {r['machine']['cores']} cores, {r['machine']['system']}.  ",
        "Versions: " + ", ".join(f"{k} {v}" for k, v in r["versions"].items()) + ".", "",
        f"Each figure is the median of {r['repeats']} runs [min..max], all measured in this one run; "
        "ratios between figures hold within it, absolute values move with the machine's load.", "",
        "## Speed targets", "",
        *bench_process.targets_table(r), "",
        "Where a target is not met, the profile under \"Where the full robot's time goes\" says what "
        "is left and what would close it.", "",
        "## Real-time factor of the scenarios", "",
        "Simulated seconds per wall second of the run (set-up excluded), 1 ms communication step, "
        "recording every step. `CAN`: every setpoint and feedback over the emulated bus (the default); "
        "`no CAN`: the host writes the FMU inputs directly.", "",
        "| scenario | CAN | no CAN |", "| --- | --- | --- |",
    ]
    for name, v in r["scenarios"].items():
        lines.append(f"| {name} | {_f(v.get('can'))} | {_f(v.get('no_can'))} |")
    full = r["scenarios"].get("elbow45_roll_align", {}).get("can")
    if full:
        lines += ["", f"Target: the full robot (15 actuator FMUs, contact model, CAN; elbow45_roll_align) "
                      f"at {TARGET_RTF:.0f}x: measured {full['median']:.1f}x "
                      f"({'met' if full['median'] >= TARGET_RTF else 'not met'})."]
    lines += _budget(r)
    lines += [
        "", "## Master overhead per FMU-step", "",
        f"{m['fmu']}, {m['steps']} steps, microseconds per FMU-step:", "",
        "| path | us per FMU-step |", "| --- | --- |",
        f"| plain FMPy loop (`FMU2Slave` setReal + doStep + getReal) | {_f(_us(m['plain']), '', '.2f')} |",
        f"| `FMUComponent` set_inputs + step + get_outputs | {_f(_us(m['component']), '', '.2f')} |",
        f"| `Master.advance` over {m['n_fmus_master']} FMUs (one C call per step for all) | "
        f"{_f(_us(m['master']), '', '.2f')} |",
        f"| raw `fmi2DoStep` (the FMU's own work) | {_f(_us(m['doStep']), '', '.2f')} |",
        "",
        f"Master overhead = master - doStep = **{m['overhead_us']:.2f} us** per FMU-step (target "
        f"{TARGET_OVERHEAD_US} us; {'met' if m['overhead_us'] <= TARGET_OVERHEAD_US else 'not met'}); the plain "
        f"FMPy loop spends {m['plain_overhead_us']:.2f} us beside the FMU's own work, "
        f"{m['plain_overhead_us'] / max(m['overhead_us'], 1e-9):.1f}x the master's.",
    ]
    rb = r["robot"]
    lines += ["", "## Contact model", "",
              "| robot build | us per 1 ms step | substeps | us per substep | us per step with wall refresh |",
              "| --- | --- | --- | --- | --- |"]
    for k, v in rb.items():
        lines.append(f"| {k} | {v['us_per_step']:.1f} | {v['substeps_per_step']} | {v['us_per_substep']:.2f} | "
                     f"{v['us_per_step_with_wall_refresh']:.1f} |")
    sc = r["scaling"]
    lines += ["", "## Scaling", "",
              "Master over n actuator FMUs alone (the robot's mix of drives, SEAs and roll motors; "
              "1 ms step with the co-simulation's 0.25 ms RK4 substeps, no robot, no bus, no recording):", "",
              "| FMUs | real-time factor |", "| --- | --- |"]
    lines += [f"| {n} | {_f(v, 'x', '.0f')} |" for n, v in sc["fmus"].items()]
    st = sc["step"]
    lines += ["", f"{st['scenario']} (with CAN) against the communication step:", "",
              "| step [ms] | real-time factor |", "| --- | --- |"]
    lines += [f"| {h} | {_f(v)} |" for h, v in st["rtf_by_step_ms"].items()]
    b = r["build"]
    lines += ["", "## FMU build", "",
              f"All classes of modelica/COCrIP: cold {_f(b['cold_s'], ' s')}, cached {_f(b['cached_s'], ' s', '.2f')} "
              "(each a `python -m fmus build-all` process, interpreter start included)."]
    lm = r.get("large_model")
    if lm:
        tg = lm["target"]
        failed = "" if lm["exit"] == 0 else f"; the build FAILED, exit {lm['exit']}"
        lines += ["", f"A chain of {lm['states']} states (`python -m fmus build`, cold): {lm['wall_s']:.1f} s, "
                  f"peak RSS {lm['peak_rss_mb']:.0f} MB (target: under {tg['wall_s']:g} s and "
                  f"{tg['peak_rss_mb']:g} MB{failed})."]
    fz = r.get("can_fuzz")
    if fz:
        lines += ["", "## CAN fuzzing", "",
                  f"{fz['frames']} random frames into the drive nodes (seed {fz['seed']}): "
                  f"{'no exception, every state valid' if fz['ok'] else 'FAILURES: see results/bench.json'}; "
                  f"{fz['frames_per_s']:.0f} frames/s."]
    mem = r.get("memory")
    if mem:
        runs = mem["runs"]
        lines += ["", "## Memory", "",
                  "Peak resident memory of a whole `cosim run` process (the full pipeline: CAN bus, results "
                  "streamed to results.h5, the checks read back in blocks; the plots are drawn in worker "
                  "processes of their own, from at most 6000 rows), as the process's own high-water mark "
                  "(VmHWM; the wait4 figure would carry the bench's own size, which the child copies when it "
                  "is forked), a vertical climb of:", "",
                  "| simulated | peak RSS | wall |", "| --- | --- | --- |"]
        lines += [f"| {d} s | {v['peak_rss_mb']:.0f} MB | {v['wall_s']:.0f} s |" for d, v in runs.items()]
        lines += ["", f"Ratio of the longest to the shortest: **{mem['ratio']:.2f}** (target {mem['target']:g} or "
                      f"less; {'met' if mem['ratio'] <= mem['target'] else 'not met'})."]
    lines += _processes(r)
    sw = r.get("sweep")
    lines += ["", "## Sweep throughput", ""]
    if sw:
        lines.append(f"`{sw['study']}` (each point a full co-simulation): {_f(sw['workers_1'], '', '.1f')} points/min "
                     f"with 1 worker, {_f(sw['workers_2'], '', '.1f')} with 2: **{sw['speedup_2_over_1']:.2f}x** "
                     "(target 1.8x).")
    else:
        lines.append("Not measured in this run.")
    return "\n".join(lines) + "\n"


def _processes(r: dict[str, Any]) -> list[str]:
    lines = ["", "## Whole processes and libcosim", ""]
    lib = r.get("libcosim", {})
    if lib.get("available"):
        lines += [f"The 15 actuator FMUs alone (1 ms step, 0.25 ms RK4 substeps inside, inputs held), alternated "
                  f"in this run: our master {_f(lib['master'], 'x', '.1f')}, libcosim (libcosimpy, fixed step) "
                  f"{_f(lib['libcosim'], 'x', '.1f')}: **{lib['ratio']:.2f}x** libcosim's real-time factor.", ""]
    elif lib:
        lines += [f"libcosim: {lib.get('note')}.", ""]
    pr = r.get("process")
    if pr:
        lines += [f"`python -m cosim run {bench_process.FULL_ROBOT}` as a whole process (interpreter, imports, "
                  f"set-up, 3.5 s simulated, checks, results), a second run (the quasi-static answers cached): "
                  f"{_f(pr['with_plots_s'], ' s', '.2f')} with its five plots, {_f(pr['no_plots_s'], ' s', '.2f')} "
                  "with `--no-plots`. Its parts (medians):", "", "| part | s |", "| --- | --- |"]
        lines += [f"| {k} | {v:.2f} |" for k, v in pr["parts_s"].items()]
        rest = pr["no_plots_s"]["median"] - pr["parts_s"]["stepping"]
        need = 3.5 / (1.5 - rest) if rest < 1.5 else math.inf
        lines += ["", f"Besides the stepping the process takes {rest:.2f} s; under 1.5 s its 3.5 s simulated "
                      f"would have to step at {need:.1f}x real time. The plots are drawn after the verdict is "
                      "printed, each figure laid out by hand and drawn once, the five of one run in worker "
                      "processes on the machine's cores.", ""]
    mc = r.get("make_cosim")
    if mc:
        lines += [f"`make cosim` (the 12 scenarios in worker processes, the design reports beside them, then "
                  f"every run's plots in the workers), set up (the design reports' LPs cached): "
                  f"{mc['wall_s']:.1f} s, exit {mc['exit']}."]
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m cosim.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 repeat, 1 s scenarios: a smoke run")
    ap.add_argument("--skip-sweep", action="store_true")
    ap.add_argument("--skip-make-cosim", action="store_true", help="do not time `make cosim` (it rewrites results/)")
    ap.add_argument("--out-json", type=Path, default=OUT_JSON)
    ap.add_argument("--out-md", type=Path, default=OUT_MD)
    ap.add_argument("--markdown-from", type=Path, metavar="JSON",
                    help="measure nothing: write --out-md from the figures of an earlier run's bench.json")
    ap.add_argument("scenarios", nargs="*", help="default: every scenario")
    ns = ap.parse_args(argv)
    if ns.repeats < 1:
        ap.error("--repeats must be >= 1")
    if ns.markdown_from is not None:
        return _markdown_from(ns.markdown_from, ns.out_md)
    from cosim.scenario import all_scenarios

    repeats = 1 if ns.quick else ns.repeats
    names = ns.scenarios or all_scenarios()
    r: dict[str, Any] = {"date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
                         "machine": _machine(), "versions": _versions(), "repeats": repeats}
    steps: list[tuple[str, Callable[[], Any]]] = [
        ("master", lambda: master_overhead(max(repeats, 3), 5_000 if ns.quick else 20_000)),
        ("robot", robot_cost),
        ("build", lambda: build_time(repeats)),
        ("large_model", large_model_build),
        ("scenarios", lambda: scenario_rtf(names, repeats, 1.0 if ns.quick else None)),
        ("can_fuzz", lambda: can_fuzz(10_000 if ns.quick else 100_000)),
        ("memory", lambda: memory((5.0, 40.0) if ns.quick else (30.0, 240.0))),
        ("scaling", lambda: {"fmus": fmu_scaling((1, 3, 15, 60), repeats),
                             "step": step_scaling("vertical_acrylic", (0.5, 1.0, 2.0, 5.0), repeats)}),
    ]
    steps += [("instructions", lambda: bench_parts.instructions_by_part(bench_process.FULL_ROBOT,
                                                                         0.3 if ns.quick else None)),
              ("libcosim", lambda: bench_process.libcosim_side_by_side(repeats if ns.quick else max(repeats, 5))),
              ("process", lambda: bench_process.process_time(repeats))]
    if not ns.skip_make_cosim:
        steps.append(("make_cosim", bench_process.make_cosim_time))
    if not ns.skip_sweep:
        steps.append(("sweep", lambda: sweep_throughput(repeats)))
    for key, fn in steps:
        _progress(f"[bench] {key}")
        r[key] = fn()
    ns.out_json.parent.mkdir(parents=True, exist_ok=True)
    r["full_robot_budget"] = budget(r)
    write_json(ns.out_json, r)
    ns.out_md.parent.mkdir(parents=True, exist_ok=True)
    ns.out_md.write_text(markdown(r))
    print(markdown(r))
    print(f"written: {ns.out_json}, {ns.out_md}")
    return 0


def _markdown_from(path: Path, out_md: Path) -> int:
    """The document of an earlier run's figures (its text changed, its figures not)."""
    try:
        r = json.loads(path.read_text())
        text = markdown(r)
    except (OSError, ValueError) as exc:
        print(f"{path}: not a bench.json ({exc})", file=sys.stderr)
        return 2
    except (KeyError, TypeError) as exc:
        print(f"{path}: not a bench.json of `make bench` (no figure {exc})", file=sys.stderr)
        return 2
    out_md.write_text(text)
    print(f"written: {out_md} (figures of {r.get('date', '?')})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
