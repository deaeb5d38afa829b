"""Parameter sweeps (cosim.tuning): study files rejected with clear messages before any
run, the same table serially, in processes and on a Dask cluster, resuming after an
interruption, failed points recorded, plots."""
from __future__ import annotations

import csv
import json
import math
import re
import time
from pathlib import Path

import pytest

from cosim.__main__ import main as cli
from cosim.tuning import study as T
from cosim.tuning import sweep as W
from cosim.tuning.sweep_plots import plot_sweep


def stub(scn, out_dir: Path) -> dict:
    """A run without the co-simulation: figures that follow mu and the drive crossover.
    Writes one line per call to the file named in [scenario] description (if any)."""
    log = scn.scenario.description
    if log.endswith(".log"):
        with open(log, "a") as f:
            f.write(f"{scn.name} {scn.pipe['mu']} {scn.actuators.get('DriveMotor', {})}\n")
    w = scn.actuators.get("DriveMotor", {}).get("w_vel", 188.5)
    if w == 666.0:
        raise RuntimeError("stub co-simulation failed\nsecond line")
    mu = scn.pipe["mu"]
    checks = {"velocity_tracking": {"passed": 1 / w < 0.02, "value": 1 / w, "limit": 0.02},
              "drive_torque_within_saturation": {"passed": w < 900, "value": 0.0, "limit": 0.1, "peak_Nm": w / 1000},
              "no_slip": {"passed": mu >= 0.5, "value": max(0.0, 0.5 - mu), "limit": 0.0}}
    return {"scenario": scn.name, "sim_time_s": scn.duration_s, "wall_time_s": 0.01, "setup_time_s": 0.0,
            "real_time_factor": scn.duration_s / 0.01, "distance_m": mu * w / 100, "checks": checks,
            "as_expected": {k: True for k in checks}, "springs": {"design_mu": 0.5}}


def slow_stub(scn, out_dir: Path) -> dict:
    """stub, slower the lower mu: in processes the runs finish out of order."""
    time.sleep(0.8 * (0.7 - scn.pipe["mu"]))
    return stub(scn, out_dir)


class Interrupt:
    """A runner that stops the sweep (as Ctrl-C would) on its n-th call."""

    def __init__(self, n: int):
        self.n, self.calls = n, 0

    def __call__(self, scn, out_dir):
        self.calls += 1
        if self.calls == self.n:
            raise KeyboardInterrupt
        return stub(scn, out_dir)


def write(tmp: Path, text: str, name: str = "study.toml") -> Path:
    p = tmp / name
    p.write_text(text)
    return p


GRID = """
[study]
scenarios = ["vertical_acrylic"]
[overrides]
"scenario.description" = "{log}"
[[param]]
path = "actuators.DriveMotor.w_vel"
values = [50.0, 200.0]
[[param]]
path = "pipe.mu"
min = 0.4
max = 0.7
count = 3
"""


def grid(tmp: Path, log: str = "") -> T.Study:
    return T.load(write(tmp, GRID.format(log=log)))


def lines(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def table(path: Path) -> list[dict[str, str]]:
    with path.open() as f:
        return [{k: v for k, v in r.items() if k not in W.TIMING_COLUMNS} for r in csv.DictReader(f)]


# -- study files -----------------------------------------------------------------------

BAD = [
    ('path = "pipe.muu"\nvalues = [0.5]', "unknown parameter 'pipe.muu' (did you mean 'pipe.mu'?)"),
    ('path = "actuators.DriveMotor.w_vell"\nvalues = [1.0]', "unknown DriveMotor parameter 'w_vell'"),
    ('path = "actuators.DriveMotor.K_p_vel"\nvalues = [1.0]', "K_p_vel is calculated from other parameters"),
    ('path = "gate.speed_m_s"\nvalues = [0.3]', "did you mean 'gait.speed_m_s'?"),
    ('path = "springs.stiffness_Nm_per_deg[4]"\nvalues = [0.01]', "index 4 is out of range"),
    ('path = "pipe.mu"\nmin = 0.5\nmax = 0.5\ncount = 3', "empty range: min = 0.5 must be below max = 0.5"),
    ('path = "pipe.mu"\nmin = 0.7\nmax = 0.4\ncount = 3', "empty range"),
    ('path = "pipe.mu"\nvalues = []', "[[param]] #1 values must be a non-empty list, got []"),
    ('path = "pipe.mu"\nmin = 0.4\nmax = 0.7\ncount = 0', "#1 count = 0 is outside the allowed range [2, 100000]"),
    ('path = "pipe.mu"\nmin = 0.4\nmax = 0.7\ncount = -2', "#1 count = -2 is outside the allowed range [2, 100000]"),
    ('path = "pipe.mu"\nmin = 0.4\nmax = 0.7', "missing count"),
    ('path = "pipe.mu"\nvalue = [0.4]', "[[param]] #1 value: unknown key (did you mean 'values'?)"),
    ('path = "pipe.mu"\nvalues = [0.4, 0.4]', "values repeat"),
    ('path = "pipe.mu"\nmin = 0.0\nmax = 0.7\ncount = 3\nscale = "log"', "needs min > 0"),
]


@pytest.mark.parametrize("param, message", BAD, ids=[b[1][:30] for b in BAD])
def test_bad_parameters_are_rejected_naming_the_file(tmp_path: Path, param: str, message: str) -> None:
    p = write(tmp_path, f'[study]\nscenarios = ["vertical_acrylic"]\n[[param]]\n{param}\n')
    with pytest.raises(T.StudyError) as info:
        T.load(p)
    assert str(p) in str(info.value) and message in str(info.value)


@pytest.mark.parametrize("study, message", [
    ('[study]\nscenarios = ["vertical_acrylc"]',
     "scenario 'vertical_acrylc' not found (did you mean 'vertical_acrylic'?)"),
    ('[study]\nscenarios = ["nowhere.toml"]', "scenario file 'nowhere.toml' not found"),
    ('[study]\nscenarios = []', "[study] scenarios must be a non-empty list of strings, got []"),
    ('[study]\nscenarios = ["horizontal"]\nsampler = "lhs"\n[[param]]\npath = "pipe.mu"\nmin = 0.4\nmax = 0.7',
     'sampler = "lhs" needs samples'),
    ('[study]\nscenarios = ["horizontal"]\nsampler = "random"\nsamples = 0\n'
     '[[param]]\npath = "pipe.mu"\nmin = 0.4\nmax = 0.7',
     "[study] samples = 0 is outside the allowed range [1, 100000]"),
    ('[study]\nscenarios = ["horizontal"]\nsamplr = "grid"', "unknown key (did you mean 'sampler'?)"),
    ('[study]\nscenarios = ["horizontal"]\n[overrides]\n"gait.speed_m_s" = 3.0', "outside the allowed range"),
    ('[study]\nscenarios = ["horizontal"]\n[overrides]\n"gait.sped_m_s" = 0.3', "did you mean 'gait.speed_m_s'"),
    ('[study]\nscenarios = ["reducer_100_65"]\n[[param]]\npath = "pipe.diameter"\nvalues = [0.07]',
     "sweep 'pipe.segment[0].diameter' instead"),
    ('[study]\nscenarios = ["horizontal"]\n[param]\npath = "pipe.mu"\nvalues = [0.3]\n[params]',
     "[params]: unknown table (did you mean 'param'?)"),
    ("[study\nscenarios = 1", "not valid TOML"),
])
def test_bad_study_files_are_rejected_naming_the_file(tmp_path: Path, study: str, message: str) -> None:
    p = write(tmp_path, study)
    with pytest.raises(T.StudyError) as info:
        T.load(p)
    assert str(p) in str(info.value) and message in str(info.value)


def test_cli_reports_a_bad_study_and_exits_2(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, '[study]\nscenarios = ["vertical_acrylic"]\n[[param]]\npath = "pipe.mu"\nvalues = []\n')
    assert cli(["sweep", str(p), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"error: {p}: [[param]] #1 values must be a non-empty list, got []" in err
    assert not (tmp_path / "out").exists()


def test_docs_list_the_declared_study_keys() -> None:
    """docs/tuning.md's key tables are what StudyTable and ParamTable declare."""
    from cosim.tuning import study_docs

    text = study_docs.DOC.read_text()
    assert study_docs.updated(text) == text, "run: python -m cosim.tuning.study_docs"


def test_grid_random_and_latin_hypercube_points(tmp_path: Path) -> None:
    pts = grid(tmp_path).points()
    assert [(p["actuators.DriveMotor.w_vel"], p["pipe.mu"]) for p in pts] == [
        (50.0, 0.4), (50.0, 0.55), (50.0, 0.7), (200.0, 0.4), (200.0, 0.55), (200.0, 0.7)]
    lhs = """[study]\nscenarios = ["horizontal"]\nsampler = "lhs"\nsamples = 8\nseed = 3
[[param]]\npath = "pipe.mu"\nmin = 0.3\nmax = 0.7
[[param]]\npath = "actuators.DriveMotor.w_vel"\nmin = 10.0\nmax = 1000.0\nscale = "log"
[[param]]\npath = "robot.rigid_contacts"\nmin = 1\nmax = 5\n"""
    a, b = T.load(write(tmp_path, lhs, "a.toml")).points(), T.load(write(tmp_path, lhs, "b.toml")).points()
    assert a == b  # seeded
    mu = sorted(p["pipe.mu"] for p in a)
    assert all(0.3 + 0.05 * k <= m < 0.3 + 0.05 * (k + 1) for k, m in enumerate(mu))  # one per stratum
    logw = sorted(math.log10(p["actuators.DriveMotor.w_vel"]) for p in a)
    assert all(1 + 0.25 * k <= v < 1 + 0.25 * (k + 1) for k, v in enumerate(logw))
    assert all(isinstance(p["robot.rigid_contacts"], int) and 1 <= p["robot.rigid_contacts"] <= 5 for p in a)
    rnd = T.load(write(tmp_path, lhs.replace('"lhs"', '"random"'), "c.toml")).points()
    assert len(rnd) == 8 and rnd != a


def test_one_spring_of_four_keeps_the_design_for_the_others() -> None:
    ref = T._scenario_ref("vertical_acrylic", None)
    k_deg, q0_deg = T.design_springs_deg(T.scenario_with(ref, []))
    target = T.resolve("springs.stiffness_Nm_per_deg[1]", [ref])
    scn = T.scenario_with(ref, [(target, 0.02)])
    assert scn.springs.stiffness_Nm_per_deg == [k_deg[0], 0.02, k_deg[2], k_deg[3]]
    assert scn.springs.preload_deg is None  # the design's preload, as without a sweep
    assert ref.doc.get("springs") is None  # the scenario document itself is untouched


# -- running ---------------------------------------------------------------------------

def test_sweep_table_has_every_check_and_figure(tmp_path: Path) -> None:
    st = grid(tmp_path)
    res = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    assert (res.ran, res.skipped, res.errors) == (6, 0, [])
    rows = table(tmp_path / "out" / W.TABLE)
    assert [r["point"] for r in rows] == ["0", "1", "2", "3", "4", "5"]
    r = rows[4]
    assert (r["actuators.DriveMotor.w_vel"], r["pipe.mu"], r["status"]) == ("200.0", "0.55", "ok")
    assert r["no_slip.passed"] == "True" and r["no_slip.value"] == "0.0" and r["velocity_tracking.value"] == "0.005"
    assert r["all_passed"] == "True" and rows[3]["all_passed"] == "False"  # mu 0.4 slips
    assert len(lines(tmp_path / "out" / W.JOURNAL)) == 6
    assert json.loads((tmp_path / "out" / "runs" / "p0004-vertical_acrylic.json").read_text())["distance_m"] == 1.1


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path: Path) -> None:
    st = T.load(write(tmp_path, """[study]\nscenarios = ["vertical_acrylic", "horizontal"]
[[param]]\npath = "actuators.DriveMotor.w_vel"\nvalues = [100.0, 666.0]
[[param]]\npath = "gait.speed_m_s"\nvalues = [0.3, 0.4]\n"""))
    res = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    status = {(r["point"], r["scenario"]): (r["status"], r["error"]) for r in res.rows}
    assert len(status) == 8 and status[(0, "horizontal")] == ("ok", "") and status[(1, "horizontal")] == ("ok", "")
    assert status[(2, "vertical_acrylic")] == ("error", "RuntimeError: stub co-simulation failed | second line")
    assert [r["status"] for r in table(tmp_path / "out" / W.TABLE)].count("error") == 4
    # A rerun does not retry them, --retry-errors does.
    assert W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False).ran == 0
    assert W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False, retry_errors=True).ran == 4


def test_resume_after_an_interruption_runs_only_the_missing_points(tmp_path: Path) -> None:
    log = tmp_path / "calls.log"
    st = grid(tmp_path, str(log))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        W.run_sweep(st, out, workers=1, runner=Interrupt(4), progress=False)
    assert len(lines(out / W.JOURNAL)) == 3  # the 3 finished points, written as they finished
    log.unlink()
    res = W.run_sweep(st, out, workers=1, runner=stub, progress=False)
    assert (res.ran, res.skipped) == (3, 3)
    assert [line.split()[1] for line in lines(log)] == ["0.4", "0.55", "0.7"]  # points 3, 4, 5 (w_vel 200)
    assert all("200.0" in line for line in lines(log))
    W.run_sweep(st, tmp_path / "fresh", workers=1, runner=stub, progress=False)
    assert table(out / W.TABLE) == table(tmp_path / "fresh" / W.TABLE)


def test_resume_in_processes_after_lost_and_cut_journal_lines(tmp_path: Path) -> None:
    log = tmp_path / "calls.log"
    st = grid(tmp_path, str(log))
    out = tmp_path / "out"
    W.run_sweep(st, out, workers=2, runner=stub, progress=False)
    before = table(out / W.TABLE)
    assert len(lines(log)) == 6
    journal = lines(out / W.JOURNAL)
    lost, cut = json.loads(journal[1]), json.loads(journal[-1])
    # a crash: one row never written, the last one cut off mid-line
    (out / W.JOURNAL).write_text("\n".join([journal[0], *journal[2:-1], journal[-1][:25]]))
    log.unlink()
    res = W.run_sweep(st, out, workers=2, runner=stub, progress=False)
    assert (res.ran, res.skipped) == (2, 4)
    ran = sorted(line.split()[1] for line in lines(log))
    assert ran == sorted([str(lost["pipe.mu"]), str(cut["pipe.mu"])])
    assert table(out / W.TABLE) == before
    assert all(json.loads(line) for line in lines(out / W.JOURNAL))  # every line whole again


def test_a_damaged_journal_is_refused_or_its_bad_rows_rerun_and_kept_aside(tmp_path: Path) -> None:
    st = grid(tmp_path)
    out = tmp_path / "out"
    W.run_sweep(st, out, workers=1, runner=stub, progress=False)
    journal = lines(out / W.JOURNAL)
    no_point = {k: v for k, v in json.loads(journal[2]).items() if k != "point"}
    (out / W.JOURNAL).write_text("\n".join([*journal[:2], json.dumps(no_point), *journal[3:]]) + "\n")
    res = W.run_sweep(st, out, workers=1, runner=stub, progress=False)
    assert (res.ran, res.skipped) == (1, 5)
    assert json.loads((out / "journal.bad.jsonl").read_text()) == no_point
    (out / W.JOURNAL).write_bytes(bytes(range(256)) * 8)   # not text, not rows
    with pytest.raises(T.StudyError, match=r"journal.jsonl: not a sweep journal \(\d+ line\(s\), none of them"):
        W.run_sweep(st, out, workers=1, runner=stub, progress=False)
    assert (out / W.JOURNAL).read_bytes() == bytes(range(256)) * 8   # left as it was


def test_interrupt_in_a_worker_process_keeps_the_finished_points(tmp_path: Path) -> None:
    st = grid(tmp_path)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        W.run_sweep(st, out, workers=2, runner=Interrupt(1), progress=False)  # each worker's 1st call
    done = len(lines(out / W.JOURNAL))
    assert done < 6
    assert W.run_sweep(st, out, workers=2, runner=stub, progress=False).ran == 6 - done


def test_table_order_does_not_depend_on_completion_order(tmp_path: Path) -> None:
    st = grid(tmp_path)
    W.run_sweep(st, tmp_path / "procs", workers=2, runner=slow_stub, progress=False)
    finished = [json.loads(line)["point"] for line in lines(tmp_path / "procs" / W.JOURNAL)]
    assert finished != sorted(finished)  # else this test shows nothing
    W.run_sweep(st, tmp_path / "serial", workers=1, runner=stub, progress=False)
    assert table(tmp_path / "procs" / W.TABLE) == table(tmp_path / "serial" / W.TABLE)


def test_another_study_in_the_same_directory_is_refused(tmp_path: Path) -> None:
    scn = tmp_path / "mine.toml"
    scn.write_text((T.S.SCENARIO_DIR / "horizontal.toml").read_text())
    text = '[study]\nscenarios = ["mine.toml"]\n[[param]]\npath = "pipe.mu"\nvalues = [0.4, 0.6]\n'
    out = tmp_path / "out"
    W.run_sweep(T.load(write(tmp_path, text)), out, workers=1, runner=stub, progress=False)
    journal = (out / W.JOURNAL).read_bytes()
    changed = T.load(write(tmp_path, text.replace("0.6]", "0.65]")))
    with pytest.raises(T.StudyError,
                       match=r"holds the results of another study .*\[\[param\]\] tables differ.*--restart"):
        W.run_sweep(changed, out, workers=1, runner=stub, progress=False)
    scn.write_text(scn.read_text().replace("mu = 0.7", "mu = 0.71"))
    with pytest.raises(T.StudyError, match="scenario file of mine changed"):
        W.run_sweep(T.load(write(tmp_path, text)), out, workers=1, runner=stub, progress=False)
    assert (out / W.JOURNAL).read_bytes() == journal  # nothing lost
    res = W.run_sweep(changed, out, workers=1, runner=stub, progress=False, restart=True)
    assert res.ran == 2 and (out / "journal.old.jsonl").read_bytes() == journal


def test_plots_are_written_or_skipped_with_a_reason(tmp_path: Path) -> None:
    st = grid(tmp_path)
    res = W.run_sweep(st, tmp_path / "out", workers=1, runner=stub, progress=False)
    made = plot_sweep(res.rows, st, tmp_path / "out")
    assert all(isinstance(p, Path) and p.stat().st_size > 10_000 for p in made.values()), made
    one = T.load(write(tmp_path, '[study]\nscenarios = ["horizontal"]\n[[param]]\npath = "gait.speed_m_s"\n'
                                 'values = [0.2, 0.3]\n', "one.toml"))
    res = W.run_sweep(one, tmp_path / "one", workers=1, runner=stub, progress=False)
    made = plot_sweep(res.rows, one, tmp_path / "one")
    assert made["pass_region"] == "needs two swept numeric parameters, the study has 1"
    assert made["slip_vs_mu"].startswith("needs a swept wall friction")
    assert isinstance(made["pareto"], Path)


def test_points_per_minute_for_one_and_two_workers(tmp_path: Path) -> None:
    rates = W.points_per_minute(grid(tmp_path), (1, 2), runner=stub)
    assert set(rates) == {1, 2} and all(r > 0 for r in rates.values())


# -- real co-simulations -----------------------------------------------------------------

REAL = """
[study]
scenarios = ["vertical_acrylic", "horizontal"]
[overrides]
"scenario.duration_s" = 0.5
"gait.ramp_s" = 0.1
[[param]]
path = "pipe.mu"
values = [0.4, 0.7]
"""


@pytest.mark.slow
def test_same_table_serially_in_processes_and_on_dask(tmp_path: Path) -> None:
    from distributed import LocalCluster

    st = T.load(write(tmp_path, REAL))
    serial = W.run_sweep(st, tmp_path / "serial", workers=1, progress=False)
    assert serial.errors == [] and len(serial.rows) == 4
    assert all(r["distance_m"] != 0 and r["drive_torque_within_saturation.limit"] == pytest.approx(0.1)
               and r["sim_time_s"] == pytest.approx(0.5) for r in serial.rows)
    procs = W.run_sweep(st, tmp_path / "procs", workers=2, progress=False)
    with LocalCluster(processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        dask = W.run_sweep(st, tmp_path / "dask", scheduler=cluster.scheduler_address, progress=False)
    want = table(tmp_path / "serial" / W.TABLE)
    assert table(tmp_path / "procs" / W.TABLE) == want
    assert table(tmp_path / "dask" / W.TABLE) == want
    assert W.comparable(procs.rows) == W.comparable(serial.rows) == W.comparable(dask.rows)


def test_cli_runs_a_study_end_to_end(tmp_path: Path, capsys) -> None:
    p = write(tmp_path, REAL.replace('"vertical_acrylic", ', "").replace("0.4, 0.7", "0.6"))
    assert cli(["sweep", str(p), "--out", str(tmp_path / "out"), "--workers", "1", "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "study: 1 runs (1 run now, 0 already in the journal)" in out
    rows = table(tmp_path / "out" / W.TABLE)
    # the summary accounts for every point once: passed + failed a check + invalid + errors
    counts = re.search(r"(\d+) pass every check, (\d+) fail a check, (\d+) invalid .*?, (\d+) failed to run", out)
    assert counts and sum(map(int, counts.groups())) == 1
    assert int(counts.group(1 if rows[0]["all_passed"] == "True" else 2)) == 1
    assert rows[0]["status"] == "ok" and rows[0]["scenario"] == "horizontal" and rows[0]["pipe.mu"] == "0.6"


def test_shipped_studies_are_valid() -> None:
    small, large = T.load("small"), T.load("large")
    assert len(W.tasks(small)) == 72 and small.sampler == "grid"
    assert len(W.tasks(large)) == 800 and large.sampler == "lhs"


def test_the_fingerprint_of_the_models_covers_the_codes_defaults(monkeypatch) -> None:
    """A change of a design default (code, not FMU) must rerun a resumed sweep's points."""
    before = W.models_fingerprint()
    W._code_hash.cache_clear()
    real = Path.read_bytes

    def edited(self: Path) -> bytes:
        data = real(self)
        ours = self.name == "params.py" and self.parent.name == "design"
        return data + b"\n# DEFAULT_DESIGN_MU = 0.6" if ours else data

    monkeypatch.setattr(Path, "read_bytes", edited)
    try:
        assert W.models_fingerprint() != before
    finally:
        W._code_hash.cache_clear()
