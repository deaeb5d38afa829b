"""A run's plots come after its verdict: drawn from what the run hands over (a PlotJob),
in this process or in workers, into a directory held against another run, each PNG
written whole or not at all."""
from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from master_helpers import ROOT, vertical

from cosim.command import OutputError
from cosim.run_dir import PLOT_FILES, held, run_dir


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """A short run up to its verdict, and the plots it hands over."""
    from cosim import scenario as S
    from cosim.run import simulate

    tmp = tmp_path_factory.mktemp("plots")
    summary, job = simulate(S.load(vertical(tmp, "short", duration=0.6)), tmp / "o", tqdm=False)
    return summary, job


def test_the_plots_are_those_a_run_writes():
    from cosim import run_plots

    assert tuple(run_plots.PLOTS) == PLOT_FILES


def test_a_run_hands_over_its_plots_without_drawing_them(simulated):
    summary, job = simulated
    assert summary["verdict"] == "as expected" and (job.out / "summary.json").is_file()
    assert not any((job.out / name).exists() for name in PLOT_FILES)
    again = pickle.loads(pickle.dumps(job))          # a worker process draws from a copy
    assert again.title == "short" and again.drive_names == job.drive_names and len(again.snapshots) >= 2


def test_the_plots_are_drawn_from_the_job_and_refused_while_another_run_holds_the_directory(simulated):
    from cosim.run import draw_plots

    _, job = simulated
    with held(job.out), pytest.raises(OutputError, match="being written by another run"):
        draw_plots(job)
    with held(job.out, shared=True):                 # the run's other plots beside it: no conflict
        paths = draw_plots(job, ("actuators.png",))
        with pytest.raises(OutputError, match="being written by another run"), run_dir(job.out):
            pass                                      # but no new run into it meanwhile
    assert [p.name for p in paths] == ["actuators.png"] and paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in draw_plots(job)) == sorted(PLOT_FILES)


def test_a_plot_is_written_whole_or_not_at_all(simulated, monkeypatch):
    from matplotlib.figure import Figure

    from cosim.run import draw_plots

    _, job = simulated
    draw_plots(job, ("position_speed.png",))
    before = (job.out / "position_speed.png").read_bytes()

    def cut_off(self, fname, **_kw):
        Path(fname).write_bytes(b"\x89PNG half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(Figure, "savefig", cut_off)
    with pytest.raises(OSError):
        draw_plots(job, ("position_speed.png",))
    assert (job.out / "position_speed.png").read_bytes() == before
    assert not [p.name for p in job.out.iterdir() if p.name.endswith(".part")]


@pytest.mark.parametrize("workers", [1, 2])
def test_the_verdict_is_printed_before_the_plots_are_drawn(tmp_path: Path, workers: int):
    files = [vertical(tmp_path, "up_a", duration=0.6), vertical(tmp_path, "up_b", duration=0.6, mu=0.8)]
    out = tmp_path / "runs"
    proc = subprocess.run([sys.executable, "-m", "cosim", "run", *map(str, files), "--out", str(out),
                           "--workers", str(workers)], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    verdict = lines.index("2 of 2 scenarios as expected")
    drawing = lines.index("drawing 10 plots of 2 runs")
    assert verdict < drawing and lines[drawing + 1].startswith(f"plots: {out}/<scenario>/*.png")
    for name in ("up_a", "up_b"):
        assert sorted(p.name for p in (out / name).glob("*.png")) == sorted(PLOT_FILES)
        page = (out / name / "report.html").read_text()
        assert all(f'src="{p}"' in page for p in PLOT_FILES)   # the pages written again, with the plots


def test_a_stop_while_the_plots_are_drawn_marks_the_runs_whose_plots_are_not_all_drawn(simulated, tmp_path,
                                                                                        monkeypatch):
    import json
    import shutil

    from cosim import cli_run
    from cosim.master import Terminated

    summary, job = simulated
    other = tmp_path / "other"
    shutil.copytree(job.out, other)                  # a second run, its plots all drawn before the stop
    jobs = {job.out: job, other: type(job)(**{**job.__dict__, "out": other})}

    def stopped_after_other(fn, todo, **_kw):
        for task in todo:
            if task.job.out == other:
                yield fn(task)
        raise Terminated

    monkeypatch.setattr(cli_run, "execute", stopped_after_other)
    results = {k: {"task": cli_run.RunTask(k, d.name, d, True, False), "summary": summary, "plots": j}
               for k, (d, j) in enumerate(jobs.items())}
    with pytest.raises(Terminated):
        cli_run._draw_plots(results, 2, 2)
    status = {d: json.loads((d / "status.json").read_text())["status"] for d in jobs}
    assert status == {job.out: "interrupted", other: "completed"}
    assert sorted(p.name for p in other.glob("*.png")) == sorted(PLOT_FILES)


def test_a_plot_that_fails_is_named_and_the_others_are_drawn(simulated, tmp_path, monkeypatch):
    import shutil

    from cosim import cli_run, run_plots

    summary, job = simulated
    out = tmp_path / "copy"
    shutil.copytree(job.out, out)
    for png in out.glob("*.png"):                     # drawn by the tests before this one
        png.unlink()
    job = type(job)(**{**job.__dict__, "out": out})

    def broken(*_args):
        raise ValueError("no such column")

    monkeypatch.setitem(run_plots.PLOTS, "contact_forces.png", (broken, True))
    results = {0: {"task": cli_run.RunTask(0, "short", out, True, False), "summary": summary, "plots": job}}
    lines = cli_run._draw_plots(results, 1, 1)
    assert lines == ["ERROR short: a plot was not drawn: contact_forces.png failed: ValueError: no such column"]
    assert sorted(p.name for p in out.glob("*.png")) == sorted(set(PLOT_FILES) - {"contact_forces.png"})
