"""The faster paths give what the plain ones give: scenarios in worker processes, the
quasi-static answers from the disk cache, only the command's own modules imported."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from master_helpers import cosim, vertical

from cosim.design import cache

ROOT = Path(__file__).resolve().parents[1]


def _rows(out: Path) -> dict[str, dict]:
    keep = ("status", "distance_m", "checks", "verdict", "can", "springs")
    return {d.name: {k: json.loads((d / "summary.json").read_text())[k] for k in keep}
            for d in sorted(out.iterdir()) if d.is_dir()}        # index.html is the batch's report


@pytest.mark.slow
def test_scenarios_in_workers_come_out_as_one_after_the_other(tmp_path: Path) -> None:
    """The same summaries (checks, distance, bus statistics) and the same exit code and
    table rows with 2 worker processes as in this process; an invalid run among them."""
    files = [str(vertical(tmp_path, "climb_a", duration=0.6)), str(vertical(tmp_path, "climb_b", mu=0.5, duration=0.6)),
             str(vertical(tmp_path, "slides_out", mu=0.05, duration=5.0))]
    serial = cosim("run", *files, "--out", str(tmp_path / "one"), "--no-plots", "--keep-going", "--workers", "1")
    parallel = cosim("run", *files, "--out", str(tmp_path / "two"), "--no-plots", "--keep-going", "--workers", "2")
    assert serial.returncode == parallel.returncode == 1, parallel.stderr
    assert _rows(tmp_path / "one") == _rows(tmp_path / "two")
    table = [line.split()[:2] for line in parallel.stdout.splitlines() if line.startswith(("climb", "slides"))]
    assert table == [line.split()[:2] for line in serial.stdout.splitlines() if line.startswith(("climb", "slides"))]
    assert [t[0] for t in table] == ["climb_a", "climb_b", "slides_out"]
    assert "INVALID slides_out: left_pipe" in parallel.stdout
    progress = [line.split() for line in parallel.stdout.splitlines() if line.startswith("[")]
    assert [p[0] for p in progress] == ["[1/3]", "[2/3]", "[3/3]"]       # as each one finishes
    assert sorted(Path(p[1]).stem for p in progress) == ["climb_a", "climb_b", "slides_out"]


def test_workers_below_one_are_refused() -> None:
    proc = cosim("run", "vertical_acrylic", "--workers", "0")
    assert proc.returncode == 2 and proc.stderr.strip() == "error: --workers 0: give 1 or more"


def test_the_cache_returns_what_the_function_computed(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setenv("COCRIP_CACHE_DIR", str(tmp_path))
    calls = []

    @cache.disk_cached
    def answer(x: float, *, scale: tuple = (1.0,)) -> dict:
        calls.append(x)
        return {"x": x * scale[0], "nan": float("nan")}

    first = answer(0.1 + 0.2, scale=(3.0,))
    again = answer(0.1 + 0.2, scale=(3.0,))
    assert again["x"] == first["x"] == (0.1 + 0.2) * 3.0 and calls == [0.1 + 0.2]
    answer(0.3, scale=(3.0,))                    # 0.3 != 0.1 + 0.2: its own entry
    assert calls == [0.1 + 0.2, 0.3]
    files = list((tmp_path / "design").glob("*.pkl"))
    assert len(files) == 2
    for f in files:                              # cut short by a crash: computed anew
        f.write_bytes(f.read_bytes()[:5])
    answer(0.3, scale=(3.0,))
    assert calls == [0.1 + 0.2, 0.3, 0.3]


def test_an_unwritable_cache_is_no_error(tmp_path: Path, monkeypatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("COCRIP_CACHE_DIR", str(blocker / "below"))   # a directory under a file
    assert cache.disk_cached(lambda x: 2 * x)(4) == 8


def test_the_key_covers_the_design_code(monkeypatch) -> None:
    k = cache.key("f", (1.0,), {})
    monkeypatch.setattr(cache, "code_hash", lambda: "another model")
    assert cache.key("f", (1.0,), {}) != k


@pytest.mark.parametrize("command", ["run", "design"])
def test_a_command_imports_only_its_own_tools(command: str, tmp_path: Path) -> None:
    """`cosim run --no-plots`, its spring design cached, loads neither scipy nor the tuning
    tools (python-control) nor matplotlib; `cosim design` loads scipy but not python-control."""
    env = {"COCRIP_CACHE_DIR": str(tmp_path / "cache")}
    scn = vertical(tmp_path, "short", duration=0.05)
    probe = ("import runpy, sys; sys.argv = ['cosim'] + sys.argv[1:]\n"
             "try:\n    runpy.run_module('cosim', run_name='__main__')\nexcept SystemExit:\n    pass\n"
             "print('LOADED', ' '.join(m for m in ('scipy', 'control', 'matplotlib') if m in sys.modules))")
    args = (["run", str(scn), "--out", str(tmp_path / "o"), "--no-plots"] if command == "run"
            else ["design", "vertical", "--pipe-diameter", "0.075", "--mu", "0.5"])

    def loaded() -> set[str]:
        p = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, cwd=ROOT,
                           env={**os.environ, **env})
        line = [ln for ln in p.stdout.splitlines() if ln.startswith("LOADED")]
        assert line, p.stderr
        return set(line[-1].split()[1:])

    loaded()                                      # fills the cache
    mods = loaded()
    assert "control" not in mods
    assert ("scipy" in mods) is (command == "design")
    assert "matplotlib" not in mods           # the run's plots are off, the design's not asked for


def test_wall_rows_are_the_query_picked_per_side() -> None:
    """The robot's wall rows, laid out once per pipe query, are field for field the
    query's own wall of each contact's side (bit for bit), with the signed wall curvature
    of pipe_walls.wall_curvature, along a 90 deg elbow and its straights."""
    import numpy as np

    from cosim.pipe.builders import elbow90_v2h
    from cosim.robot.pipe_walls import NetworkWalls, wall_curvature

    net = elbow90_v2h()
    walls = NetworkWalls(net)
    rng = np.random.default_rng(5)
    s = rng.uniform(0.05, net.total_length - 0.05, 27)
    pts = net.point(s) + (rng.uniform(-0.03, 0.03, 27)[:, None] * net.normal(s))
    sides = rng.choice([-1.0, 1.0], 27)
    q = net.query(pts)
    for side in (sides, -sides):
        rows = walls.local_walls(pts, side)
        for k in range(27):
            w = q.left if side[k] > 0 else q.right
            expect = [*w.point[k], *w.normal[k], *w.tangent[k],
                      wall_curvature(q.curvature[k], q.diameter[k], side[k]), w.mu[k]]
            assert rows[k].tolist() == [float(x) for x in expect]


def test_the_bend_sweep_is_solved_once_per_input(tmp_path: Path, monkeypatch) -> None:
    """The design reports' bend sweep comes from the cache the second time (no LP solved),
    equal to what was solved; another mu is solved anew."""
    import numpy as np

    from cosim.design import lp, sweep

    monkeypatch.setenv("COCRIP_CACHE_DIR", str(tmp_path))
    solved = []
    real = lp.spring_lp
    monkeypatch.setattr(sweep, "spring_lp", lambda *a, **kw: solved.append(1) or real(*a, **kw))
    first = sweep.bend_sweep(mu=0.7, steps=8)
    again = sweep.bend_sweep(mu=0.7, steps=8, select_range=sweep.DEFAULT_SELECT_PHI)
    assert len(solved) == 1
    assert np.array_equal(again.stiffness, first.stiffness) and np.array_equal(again.holds, first.holds)
    sweep.bend_sweep(mu=0.8, steps=8)
    assert len(solved) == 2
