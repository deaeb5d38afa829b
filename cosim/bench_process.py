"""The benchmarks of whole processes and of other tools, beside cosim.bench's in-process
figures: the 15 actuator FMUs in libcosim and in our master, side by side; a whole
`python -m cosim run` process; `make cosim`. And the issue's speed targets, each with
what was measured.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "fmus" / "build"
FULL_ROBOT = "elbow45_roll_align"

# The targets of the speed issue: (key, what, limit, unit, '>=' or '<=').
TARGETS = (
    ("full_robot_rtf", "full robot with CAN (elbow45_roll_align), real-time factor", 50.0, "x", ">="),
    ("can_over_no_can", "the same with CAN over without CAN", 0.75, "", ">="),
    ("process_no_plots_s", "`python -m cosim run elbow45_roll_align --no-plots`, whole process", 1.5, "s", "<="),
    ("process_s", "`python -m cosim run elbow45_roll_align` with its five plots, whole process", 3.0, "s", "<="),
    ("make_cosim_s", "`make cosim` (all scenarios and their plots, the design reports, both cores), set up",
     20.0, "s", "<="),
    ("over_libcosim", "15-FMU master over libcosim, real-time factor", 2.0, "", ">="),
)


def _fmu_set() -> list[tuple[str, Path, dict[str, float]]]:
    """The 15 actuator FMUs as cosim.bench.fmu_scaling steps them: name, FMU, parameters
    (inputs: the first 10, the others 0.1)."""
    from cosim.assembly import FMU_SUBSTEP_S
    from cosim.bench import _actuator_set

    return [(name, BUILD / f"{cls}.fmu", {"solver_max_step": FMU_SUBSTEP_S}) for name, cls in _actuator_set(15)]


def libcosim_rtf(sim_s: float = 1.0) -> float | None:
    """Real-time factor of libcosim (libcosimpy, its fixed-step algorithm at 1 ms) over the
    same 15 FMUs, parameters and held inputs; None without libcosimpy. Initialization
    and the first step are left out, as in our master's figure."""
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimSlave import CosimLocalSlave
    except ImportError:
        return None
    from fmpy import read_model_description

    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_step_size(step_size=1_000_000)
    for name, path, params in _fmu_set():
        md = read_model_description(str(path))
        idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(path), instance_name=name))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for p, value in params.items():
            ex.real_initial_value(slave_index=idx, variable_reference=vr[p], value=value)
        ins = [v for v in md.modelVariables if v.causality == "input"]
        for j, v in enumerate(ins):
            ex.real_initial_value(slave_index=idx, variable_reference=v.valueReference, value=10.0 if j == 0 else 0.1)
    ex.step(1)
    t = time.perf_counter()
    ex.simulate_until(target_time=int(1_000_000 + sim_s * 1e9))
    return sim_s / (time.perf_counter() - t)


def master_rtf(sim_s: float = 1.0) -> float:
    """Our master over the same FMUs (cosim.bench.fmu_scaling's figure for 15)."""
    from cosim.bench import fmu_scaling

    return fmu_scaling((15,), 1, sim_s)["15"]["median"]


def libcosim_side_by_side(repeats: int) -> dict[str, Any]:
    """libcosim and our master on the same 15 FMUs, alternated `repeats` times."""
    from cosim.bench import spread

    lib: list[float] = []
    ours: list[float] = []
    for _ in range(repeats):
        r = libcosim_rtf()
        if r is None:
            return {"available": False, "note": "libcosimpy is not installed (requirements-bench.txt)"}
        lib.append(r)
        ours.append(master_rtf())
    a, b = spread(ours), spread(lib)
    return {"available": True, "master": a, "libcosim": b, "ratio": a["median"] / b["median"]}


def _timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t


def process_time(repeats: int) -> dict[str, Any]:
    """Wall time of a whole `python -m cosim run elbow45_roll_align` process, with its
    plots and without, after one untimed run (a user's second run: the quasi-static cache
    filled), and its parts: set-up and stepping from the run's summary.json, the plots as
    the difference of the two, the rest (interpreter, imports, checks, writing) what is left."""
    from cosim.bench import spread

    out: dict[str, list[float]] = {k: [] for k in ("with_plots_s", "no_plots_s", "setup_s", "stepping_s")}
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / FULL_ROBOT
        base = [sys.executable, "-m", "cosim", "run", FULL_ROBOT, "--out", str(run_dir)]
        _timed(base + ["--no-plots"])
        for _ in range(repeats):
            out["with_plots_s"].append(_timed(base))
            out["no_plots_s"].append(_timed(base + ["--no-plots"]))
            summary = json.loads((run_dir / "summary.json").read_text())
            out["setup_s"].append(summary["setup_time_s"])
            out["stepping_s"].append(summary["wall_time_s"])
    r = {k: spread(v) for k, v in out.items()}
    med = {k: v["median"] for k, v in r.items()}
    r["parts_s"] = {"set-up (FMUs, robot, design, bus)": med["setup_s"], "stepping": med["stepping_s"],
                    "plots": med["with_plots_s"] - med["no_plots_s"],
                    "the rest (interpreter, imports, checks, writing)":
                        med["no_plots_s"] - med["setup_s"] - med["stepping_s"]}
    return r


# Where the bus's own time goes, by the module that spends it (cProfile's own time).
def make_cosim_time() -> dict[str, Any]:
    """`make cosim` as a user runs it once set up (venv and FMUs in place and the design
    reports' LPs in the cache: `make setup fmus design-reports` first, untimed, so a changed
    tree's rebuild is not counted): every scenario in worker processes with the design
    reports beside them, then the plots; one run."""
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["make", "--no-print-directory", "setup", "fmus", "design-reports", f"RESULTS={tmp}"],
                       cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t = time.perf_counter()
    proc = subprocess.run(["make", "--no-print-directory", "cosim"], cwd=ROOT, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    return {"wall_s": time.perf_counter() - t, "exit": proc.returncode,
            "stderr_tail": proc.stderr.strip().splitlines()[-3:]}


def target_values(r: dict[str, Any]) -> dict[str, float | None]:
    """The measured value of each target from a bench result."""
    sc = r.get("scenarios", {}).get(FULL_ROBOT, {})
    can = sc.get("can", {}).get("median")
    no_can = sc.get("no_can", {}).get("median")
    lib = r.get("libcosim", {})
    return {"full_robot_rtf": can,
            "can_over_no_can": can / no_can if can and no_can else None,
            "process_no_plots_s": r.get("process", {}).get("no_plots_s", {}).get("median"),
            "process_s": r.get("process", {}).get("with_plots_s", {}).get("median"),
            "make_cosim_s": r.get("make_cosim", {}).get("wall_s"),
            "over_libcosim": lib.get("ratio") if lib.get("available") else None}


def targets_table(r: dict[str, Any]) -> list[str]:
    values = target_values(r)
    rows = ["| target | limit | measured | met |", "| --- | --- | --- | --- |"]
    for key, what, limit, unit, sense in TARGETS:
        v = values[key]
        met = "-" if v is None else ("yes" if (v >= limit if sense == ">=" else v <= limit) else "no")
        shown = "not measured" if v is None else f"{v:.2f}{unit}"
        rows.append(f"| {what} | {sense} {limit:g}{unit} | {shown} | {met} |")
    return rows
