"""Run a study: every (point, scenario) is a full co-simulation, one row of the table.

Execution is serial (workers = 1), in worker processes (default: one per CPU) or on a
Dask cluster (scheduler address). Each finished run's row is appended to
<out>/journal.jsonl at once (flushed, fsynced), so an interrupted sweep resumes where it
stopped: a rerun into the same directory skips every run whose key (a hash of the
scenario, the overrides, the point's values and the models: models_fingerprint) is in
the journal. <out>/sweep.json
records the study the directory belongs to; another study (or a changed scenario file)
is refused unless restart=True.

The table (<out>/results.csv, plus results.parquet when pyarrow is installed) is sorted by
point index, then scenario in the study's order: serial, process and Dask runs give the
same table except the TIMING_COLUMNS.
"""
from __future__ import annotations

import csv
import functools
import hashlib
import io
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.command import OutputError, check_output_dir
from cosim.master.results import write_json
from cosim.tuning.study import ScenarioRef, Study, StudyError, Target, scenario_with
from cosim.workers import default_workers, execute

JOURNAL = "journal.jsonl"
MANIFEST = "sweep.json"
TABLE = "results.csv"
PARQUET = "results.parquet"
# Columns that measure the machine, not the robot: left out when tables are compared.
TIMING_COLUMNS = ("wall_time_s", "setup_time_s", "real_time_factor", "task_wall_s")
FIRST_COLUMNS = ("point", "scenario", "key", "status", "error", "models")
FIGURES = ("verdict", "invalid", "all_passed", "as_expected", "sim_time_s", "distance_m", "design_mu",
           "wall_time_s", "setup_time_s", "real_time_factor", "task_wall_s")
DEFAULT_OUT = Path(__file__).resolve().parents[2] / "results" / "sweeps"

# runner(scenario, out_dir) -> the run's summary (cosim.run.run_scenario's dict)
Runner = Callable[[Any, Path], dict[str, Any]]


@dataclass(frozen=True)
class Task:
    point: int
    scenario: ScenarioRef
    assignments: tuple[tuple[Target, Any], ...]  # overrides, then the point's values
    params: dict[str, Any]
    key: str
    run_dir: str | None  # keep the run's files here; None: a temporary directory
    models: str = ""     # models_fingerprint() the run is computed with

    @property
    def label(self) -> str:
        return f"p{self.point:04d}-{self.scenario.label}"


@dataclass
class SweepResult:
    out_dir: Path
    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    tables: list[Path] = field(default_factory=list)
    elapsed_s: float = 0.0
    rerun_models_changed: int = 0   # runs of the journal rerun because the models changed

    @property
    def errors(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] != "ok"]


def models_fingerprint() -> str:
    """What the runs are computed with: the actuator FMUs (their GUIDs, which hash their
    content), the robot model (the code its compiled library is generated from) and the
    co-simulation's own code (cosim and can_bus: the assembly, the design and its
    defaults, the checks), so that a resumed sweep reruns the points a change may move."""
    from cosim.assembly import FMU_DIR
    from cosim.master.fmu_file import load_model_description
    from cosim.robot.compiled import source_hash

    guids = {}
    for kind in ("DriveMotor", "HingeSEA", "RollMotor"):
        p = FMU_DIR / f"{kind}.fmu"
        guids[kind] = load_model_description(p, kind).guid if p.exists() else None
    body = {"fmus": guids, "robot": source_hash(), "code": _code_hash()}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def _code_hash() -> str:
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for package in ("cosim", "can_bus"):
        for path in sorted((root / package).rglob("*.py")):
            h.update(str(path.relative_to(root)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def run_key(ref: ScenarioRef, overrides: dict[str, Any], params: dict[str, Any], models: str = "") -> str:
    body = {"scenario": ref.label, "scenario_sha": ref.sha, "overrides": overrides, "params": params,
            "models": models}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def tasks(study: Study, out_dir: Path | None = None, *, keep_runs: bool = False,
          models: str | None = None) -> list[Task]:
    """Every run of the study, in table order; models: models_fingerprint() (computed
    here when not given), part of every run's key."""
    overrides = {t.path: v for t, v in study.overrides}
    targets = {p.path: p.target for p in study.params}
    models = models_fingerprint() if models is None else models
    out: list[Task] = []
    seen: dict[str, int] = {}
    for k, point in enumerate(study.points()):
        assign = tuple(study.overrides) + tuple((targets[p], v) for p, v in point.items())
        for ref in study.scenarios:
            key = run_key(ref, overrides, point, models)
            if key in seen:
                raise StudyError(f"{study.where}: points {seen[key]} and {k} have the same values {point}: "
                                 "they would run twice")
            seen[key] = k
            run_dir = str(Path(out_dir) / "runs" / f"p{k:04d}-{ref.label}") if keep_runs and out_dir else None
            out.append(Task(k, ref, assign, dict(point), key, run_dir, models))
    return out


# -- one run (in a worker) -----------------------------------------------------------

def cosimulate(scn: Any, out_dir: Path) -> dict[str, Any]:
    """The default runner: the full co-simulation, no progress bar, no plots."""
    from cosim.run import run_scenario

    return run_scenario(scn, out_dir, tqdm=False, plots=False)


def flatten(summary: dict[str, Any]) -> dict[str, Any]:
    """A run's summary as table columns: figures (with any a runner adds in
    summary["figures"]), then <check>.passed/.value/.limit and the check's other scalar
    figures (<check>.<name>).

    An invalid run (it broke a physical invariant: cosim.invariants) is a failed design
    point, not an error of the tool: it has no checks, all_passed and as_expected are
    false and `invalid` names the invariant."""
    checks = summary.get("checks", {})
    invalid = summary.get("invalid")
    verdict = summary.get("verdict") or ("as expected" if all(summary.get("as_expected", {}).values())
                                         else "unexpected")
    row = {"verdict": verdict, "invalid": invalid["invariant"] if invalid else "",
           "all_passed": bool(checks) and all(bool(c.get("passed")) for c in checks.values()),
           "as_expected": verdict == "as expected",
           "sim_time_s": summary.get("sim_time_s"), "distance_m": summary.get("distance_m"),
           "design_mu": summary.get("springs", {}).get("design_mu"),
           "wall_time_s": summary.get("wall_time_s"), "setup_time_s": summary.get("setup_time_s"),
           "real_time_factor": summary.get("real_time_factor")}
    row.update(summary.get("figures", {}))   # a runner's own figures (cosim.tuning.elbow_map)
    for name, c in checks.items():
        row[f"{name}.passed"] = bool(c.get("passed"))
        row[f"{name}.value"] = c.get("value")
        row[f"{name}.limit"] = c.get("limit")
        for key, v in c.items():   # the check's other figures (peak torque, margins, ...)
            if key not in ("passed", "value", "limit") and isinstance(v, (int, float)) and not isinstance(v, bool):
                row[f"{name}.{key}"] = v
    return row


def _one_line(exc: BaseException) -> str:
    text = " | ".join(line.strip() for line in str(exc).splitlines() if line.strip())
    return f"{type(exc).__name__}: {text}"[:2000]


def run_task(task: Task, runner: Runner | None = None) -> dict[str, Any]:
    """{"row": ..., "summary": ...} of one run; an exception (a rejected value, a failed
    co-simulation) becomes a row with status "error", never an exception here."""
    t0 = time.perf_counter()
    row: dict[str, Any] = {"point": task.point, "scenario": task.scenario.label, "key": task.key,
                           "status": "ok", "error": "", "models": task.models, **task.params}
    summary = None
    tmp = None
    try:
        scn = scenario_with(task.scenario, task.assignments)
        if task.run_dir is not None:
            run_dir = Path(task.run_dir)
        else:
            run_dir = Path(tmp := tempfile.mkdtemp(prefix=f"cosim-sweep-{task.label}-"))
        summary = (runner or cosimulate)(scn, run_dir)
        row.update(flatten(summary))
    except Exception as exc:  # recorded in the table; the sweep goes on
        row.update(status="error", error=_one_line(exc))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    row["task_wall_s"] = time.perf_counter() - t0
    return {"row": row, "summary": summary}


# -- journal, manifest, table --------------------------------------------------------

class Journal:
    """One JSON row per line, appended and synced as each run finishes."""

    def __init__(self, path: Path):
        self.path = path

    def load(self) -> dict[str, dict[str, Any]]:
        """key -> row. A line that is not one of our rows (cut short by a crash, or
        damaged) is dropped from the journal and kept in journal.bad.jsonl, and its run is
        done again; a journal with no row at all of ours is refused."""
        if not self.path.exists():
            return {}
        raw = self.path.read_bytes()
        rows, good, bad = {}, [], []
        for line in raw.splitlines():
            if not line.strip():
                continue
            row = _journal_row(line)
            if row is None:
                bad.append(line)
            else:
                rows[row["key"]] = row
                good.append(line.decode())
        if bad and not good:
            raise StudyError(f"{self.path}: not a sweep journal ({len(bad)} line(s), none of them a row of a "
                               "sweep): rerun with --restart (the file is kept as journal.old.jsonl) or choose "
                               "another --out")
        if bad:
            with open(self.path.with_name("journal.bad.jsonl"), "ab") as f:
                f.write(b"".join(b + b"\n" for b in bad))
        if bad or not raw.endswith(b"\n"):
            _write_atomic(self.path, "".join(g + "\n" for g in good))
        return rows

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a") as f:
            f.write(json.dumps(row, default=repr) + "\n")
            f.flush()
            os.fsync(f.fileno())


# What every journal row holds (run_sweep reads them all).
_ROW_FIELDS = {"key": str, "point": int, "scenario": str, "status": str}


def _journal_row(line: bytes) -> dict[str, Any] | None:
    """The row a journal line holds, or None if it is not one."""
    try:
        row = json.loads(line.decode())
    except (UnicodeDecodeError, ValueError):
        return None
    if not isinstance(row, dict) or not all(isinstance(row.get(k), t) for k, t in _ROW_FIELDS.items()):
        return None
    return row


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _explain(old: dict[str, Any], new: dict[str, Any]) -> str:
    what = []
    if old.get("scenarios", {}).keys() != new["scenarios"].keys():
        what.append(f"scenarios were {', '.join(old.get('scenarios', {}))}, now {', '.join(new['scenarios'])}")
    else:
        what += [f"scenario file of {s} changed" for s in new["scenarios"]
                 if old["scenarios"][s] != new["scenarios"][s]]
    if old.get("overrides") != new["overrides"]:
        what.append("[overrides] differ")
    for k in ("params", "sampler", "samples", "seed"):
        if old.get(k) != new[k]:
            what.append(f"{'[[param]] tables' if k == 'params' else k} differ")
    return "; ".join(what) or "the points differ"


def _claim(out: Path, manifest: dict[str, Any], restart: bool) -> None:
    """Make out the study's directory; refuse another study's (unless restart, which moves
    its journal aside: nothing is deleted)."""
    man, journal = out / MANIFEST, out / JOURNAL
    if man.exists() and not restart:
        old = json.loads(man.read_text())
        if old.get("fingerprint") != manifest["fingerprint"]:
            raise StudyError(
                f"{out} holds the results of another study ({old.get('study_file')}, {old.get('points')} points): "
                f"{_explain(old, manifest)}. Rerun with --restart to start over there (the old journal is "
                "kept as journal.old.jsonl), or choose another --out")
    elif journal.exists() and not restart:
        raise StudyError(f"{out} has a {JOURNAL} but no {MANIFEST}: it is not a sweep directory this code "
                         "wrote; choose another --out or rerun with --restart")
    try:
        check_output_dir(out)
    except OutputError as exc:
        raise StudyError(str(exc)) from None
    if restart and journal.exists():
        os.replace(journal, out / "journal.old.jsonl")
    _write_atomic(man, json.dumps(manifest, indent=2, default=repr) + "\n")


def columns(rows: list[dict[str, Any]], params: Iterable[str] = ()) -> list[str]:
    """Table columns: identity, parameters, figures, then every check in first-seen order."""
    cols = [*FIRST_COLUMNS, *params, *FIGURES]
    for r in rows:
        cols += [k for k in r if k not in cols]
    return cols


def _cell(v: Any) -> Any:
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return "" if v is None else v


def table_csv(rows: list[dict[str, Any]], cols: list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({c: _cell(r.get(c)) for c in cols})
    return buf.getvalue()


def write_tables(rows: list[dict[str, Any]], out: Path, params: Iterable[str] = ()) -> list[Path]:
    """results.csv always; results.parquet too when pyarrow is installed."""
    cols = columns(rows, params)
    _write_atomic(out / TABLE, table_csv(rows, cols))
    written = [out / TABLE]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    data = {c: [None if r.get(c) is None else (json.dumps(r[c]) if isinstance(r[c], (list, dict)) else r[c])
                for r in rows] for c in cols}
    pq.write_table(pa.table(data), out / PARQUET)
    return written + [out / PARQUET]


def comparable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the timing columns (what serial, process and Dask runs share)."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


# -- the sweep -----------------------------------------------------------------------

def run_sweep(study: Study, out_dir: Path | str | None = None, *, workers: int | None = None,
              scheduler: Any = None, restart: bool = False, retry_errors: bool = False,
              keep_runs: bool = False, runner: Runner | None = None, progress: bool = True) -> SweepResult:
    """Run the study's missing runs into out_dir (default results/sweeps/<name>) and write
    its table. workers: processes (default one per CPU; 1: in this process);
    scheduler: a Dask scheduler address (or Client) instead. runner replaces the
    co-simulation (a picklable function, for tests and benchmarks)."""
    t0 = time.perf_counter()
    out = Path(out_dir) if out_dir is not None else DEFAULT_OUT / study.name
    todo_all = tasks(study, out, keep_runs=keep_runs)  # may refuse the study: before touching out
    _claim(out, study.manifest(), restart)
    journal = Journal(out / JOURNAL)
    done = journal.load()
    wanted = {t.key for t in todo_all}
    pending = [t for t in todo_all if t.key not in done
               or (retry_errors and done[t.key].get("status") != "ok")]
    # pending runs whose point and scenario the journal holds, computed with other models
    models = todo_all[0].models if todo_all else ""
    older = {(r["point"], r["scenario"]) for r in done.values() if r.get("models") != models}
    stale = sum((t.point, t.scenario.label) in older for t in pending)
    (out / "runs").mkdir(exist_ok=True)
    fn = functools.partial(run_task, runner=runner)
    n_workers = workers if workers is not None else default_workers()
    from tqdm import tqdm

    bar = tqdm(total=len(todo_all), initial=len(todo_all) - len(pending), unit="run",
               desc=study.name, disable=not progress, dynamic_ncols=True)
    errors = 0
    try:
        for res in execute(fn, pending, workers=n_workers, scheduler=scheduler,
                           preload=("cosim.run", "cosim.tuning.sweep")):
            row = res["row"]
            journal.append(row)
            done[row["key"]] = row
            if res["summary"] is not None:
                label = f"p{row['point']:04d}-{row['scenario']}"
                write_json(out / "runs" / f"{label}.json", res["summary"])
            errors += row["status"] != "ok"
            bar.update(1)
            if errors:
                bar.set_postfix(errors=errors)
    finally:
        bar.close()
    order = {ref.label: i for i, ref in enumerate(study.scenarios)}
    rows = sorted((r for k, r in done.items() if k in wanted), key=lambda r: (r["point"], order[r["scenario"]]))
    tables = write_tables(rows, out, [p.path for p in study.params])
    return SweepResult(out, rows, ran=len(pending), skipped=len(todo_all) - len(pending), tables=tables,
                       elapsed_s=time.perf_counter() - t0, rerun_models_changed=stale)


def points_per_minute(study: Study, workers: Iterable[int] = (1, 2), *, runner: Runner | None = None,
                      scheduler: Any = None) -> dict[int, float]:
    """Runs (co-simulations) per minute of wall time for each worker count: the whole
    study from scratch each time, pool start-up included (what a user waits for)."""
    out = {}
    for n in workers:
        with tempfile.TemporaryDirectory(prefix="cosim-sweep-bench-") as tmp:
            res = run_sweep(study, Path(tmp) / "sweep", workers=n, runner=runner, scheduler=scheduler,
                            progress=False)
        out[n] = 60.0 * len(res.rows) / res.elapsed_s
    return out
