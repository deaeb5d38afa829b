"""A run writes only where it may (a new or empty directory, or an earlier run's), never
removes a file that is not a run's, and is the only writer of its directory."""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

import pytest
from master_helpers import cosim, vertical

from cosim.command import OutputError
from cosim.run_dir import LOCK_NAME, PLOT_FILES, check_run_dir, run_dir

ROOT = Path(__file__).resolve().parents[1]


def test_a_users_directory_is_refused_and_left_as_it_was(tmp_path):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "holiday_photo.png").write_bytes(b"\x89PNG photo")
    (user / "config.json").write_text('{"my": "settings"}')
    proc = cosim("run", str(vertical(tmp_path, "climb", duration=0.3)), "--out", str(user), "--no-plots")
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1 and str(user) in err[0] and "holiday_photo.png" in err[0]
    assert (user / "holiday_photo.png").read_bytes() == b"\x89PNG photo"
    assert (user / "config.json").read_text() == '{"my": "settings"}'
    assert sorted(p.name for p in user.iterdir()) == ["config.json", "holiday_photo.png"]


def test_a_rerun_replaces_only_the_earlier_runs_files(tmp_path):
    out, scn = tmp_path / "run", vertical(tmp_path, "climb", duration=0.3)
    assert cosim("run", str(scn), "--out", str(out)).returncode in (0, 1)      # ran (its verdict aside)
    assert {p.name for p in out.glob("*.png")} == set(PLOT_FILES)
    (out / "notes.txt").write_text("mine")
    before = (out / "results.h5").stat().st_mtime_ns
    assert cosim("run", str(scn), "--out", str(out), "--no-plots").returncode in (0, 1)
    assert (out / "notes.txt").read_text() == "mine"                  # not a run's file: kept
    assert not list(out.glob("*.png"))                                # the earlier run's plots: gone
    assert (out / "results.h5").stat().st_mtime_ns != before


def test_a_second_writer_is_refused_while_the_first_holds_the_directory(tmp_path):
    out = tmp_path / "busy"
    with run_dir(out):
        fd = os.open(out / LOCK_NAME, os.O_RDWR)
        with pytest.raises(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)         # held
        os.close(fd)
        proc = cosim("run", str(vertical(tmp_path, "climb", duration=0.3)), "--out", str(out), "--no-plots")
        assert proc.returncode == 2 and "is being written by another run" in proc.stderr
    with run_dir(out):                                                 # released: the next one may
        pass


def test_a_run_cut_off_before_its_status_is_still_ours(tmp_path):
    """A run writes its lock and starts its CAN log before status.json, and everything
    else after it: a directory of those is ours, a lone config.json anybody's."""
    out = tmp_path / "cut"
    out.mkdir()
    (out / LOCK_NAME).write_text("")
    (out / "can.log").write_text("")
    check_run_dir(out)
    (out / "config.json").write_text("{}")
    with pytest.raises(OutputError, match=r"\(config.json\)"):
        check_run_dir(out)
    (out / "status.json").write_text('{"status": "running"}')
    check_run_dir(out)                                                 # an earlier run's: allowed


@pytest.mark.parametrize("command", [
    ["replay", str(ROOT / "can_bus" / "examples" / "horizontal_0p5s.log"), "--scenario", "horizontal", "--out"],
    ["ssp", "import", "{ssp}", "--stop", "0.01", "--out"],
])
def test_replay_and_ssp_import_refuse_a_users_directory(tmp_path, command):
    user = tmp_path / "mine"
    user.mkdir()
    (user / "config.json").write_text('{"my": "settings"}')
    ssp = tmp_path / "x.ssp"
    if "{ssp}" in command:
        from cosim.scenario import load
        from cosim.ssp.export import export_ssp
        export_ssp(load("vertical_acrylic"), ssp)
    proc = cosim(*[str(ssp) if a == "{ssp}" else a for a in command], str(user))
    assert proc.returncode == 2 and "holds files that are not a run's (config.json)" in proc.stderr, proc.stderr
    assert sorted(p.name for p in user.iterdir()) == ["config.json"]
    assert (user / "config.json").read_text() == '{"my": "settings"}'


def test_two_scenarios_of_one_name_are_refused_before_either_runs(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = vertical(tmp_path / "a", "ok", duration=0.3), vertical(tmp_path / "b", "ok", duration=0.3)
    proc = cosim("run", str(a), str(b), "--out", str(tmp_path / "out"), "--no-plots")
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(err) == 1 and "would both write" in err[0]
    assert not (tmp_path / "out" / "ok").exists()
