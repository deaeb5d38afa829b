"""Replay of .log, .asc and .blf logs without a manual time offset: one recorded CAN run,
written in each format, replays bit for bit; a bench-style log in wall-clock time and a log
that begins after its time origin keep their frames in place; --offset still overrides;
an unsupported file gives a clear error."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import can
import pytest
from can_helpers import short_can_run

from can_bus import replay
from can_bus.network import frame_kind
from cosim import scenario as S
from cosim.replay import ReplayResult
from cosim.replay import replay as replay_log

ROOT = Path(__file__).resolve().parents[1]
# Past the first heartbeats (100 ms), so that frames off the control-period grid are in it.
DURATION_S = 0.15
BENCH_T0_S = 1_700_000_000.25  # a wall clock's Unix time at the run's start


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[S.Scenario, Path, list[can.Message]]:
    """A short horizontal CAN run: its scenario, a directory holding its traffic as
    can.log, can.asc and can.blf (the network's own writer), and the frames."""
    asm = short_can_run("horizontal", DURATION_S)
    scn = asm.scenario
    out = tmp_path_factory.mktemp("formats")
    for ext in (".log", ".asc", ".blf"):
        asm.can.write_log(out / f"can{ext}")
    return scn, out, list(asm.can.log)


def _frames(msgs: list[can.Message]) -> list[tuple[int, int, int, bytes]]:
    return [(int(round(m.timestamp * 1e9)), int(m.channel), m.arbitration_id, bytes(m.data)) for m in msgs]


def _placed(r: ReplayResult) -> list[tuple[int, int, int, bytes]]:
    return [(f.t_ns, f.bus, f.frame_id, f.data) for f in r.recorded]


def _write(path: Path, msgs: list[can.Message], shift_s: float = 0.0) -> Path:
    writer = can.Logger(str(path))
    try:
        for m in msgs:
            writer.on_message_received(can.Message(timestamp=m.timestamp + shift_s, arbitration_id=m.arbitration_id,
                                                   is_extended_id=False, data=m.data, channel=m.channel))
    finally:
        writer.stop()
    return path


@pytest.mark.parametrize("ext, rule", [(".log", "simulation time"), (".asc", "first frame"),
                                       (".blf", "simulation time")])
def test_each_format_replays_bit_for_bit_without_an_offset(recorded, tmp_path: Path, ext: str, rule: str) -> None:
    scn, out, _msgs = recorded
    proc = subprocess.run([sys.executable, "-m", "cosim", "replay", str(out / f"can{ext}"), "--scenario",
                           scn.name, "--out", str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "bit for bit" in proc.stdout and f"time origin: {rule}" in proc.stdout, proc.stdout
    rep = json.loads((tmp_path / "replay.json").read_text())
    assert rep["ok"] and rep["identical"] and rep["time_origin"]["rule"] == rule
    assert rep["duration_s"] == pytest.approx(DURATION_S)
    # the model's traffic, written as can.log, is the recorded run's to the byte
    assert (tmp_path / "can.log").read_bytes() == (out / "can.log").read_bytes()
    if ext == ".asc":  # times relative to the first frame (a SYNC, 55 us on the wire), which started at 0
        assert rep["offset_s"] == pytest.approx(-55e-6, abs=1e-12)
    else:
        assert rep["offset_s"] == 0.0


def test_asc_frames_are_placed_at_their_simulation_times(recorded) -> None:
    scn, out, msgs = recorded
    r = replay_log(out / "can.asc", scn)
    assert r.report["identical"]
    assert _placed(r) == _frames(msgs)  # to the ns, bus and payload: the origin is exact
    # the relative times as they are would put every frame 55 us early
    early = replay_log(out / "can.asc", scn, offset_s=0.0)
    assert early.report["time_origin"]["rule"] == "given"
    assert [t for t, *_ in _placed(early)] != [t for t, *_ in _frames(msgs)]


@pytest.mark.parametrize("ext", [".log", ".blf"])
def test_wall_clock_log_starts_at_its_first_frame(recorded, tmp_path: Path, ext: str) -> None:
    """A bench recording: Unix timestamps; its first frame is taken to start at 0."""
    scn, _out, msgs = recorded
    log = _write(tmp_path / f"bench{ext}", msgs, BENCH_T0_S)
    r = replay_log(log, scn)
    rep = r.report
    assert rep["time_origin"]["rule"] == "first frame" and "wall-clock" in rep["time_origin"]["why"]
    assert rep["offset_s"] == pytest.approx(BENCH_T0_S, abs=1e-6)
    assert rep["ok"] and rep["identical"]
    assert _placed(r) == _frames(msgs)


def test_log_whose_first_frame_lies_after_the_offset(recorded, tmp_path: Path) -> None:
    scn, _out, msgs = recorded
    # a logger whose clock started 2.5 s before the run: --offset says so
    shifted = _write(tmp_path / "late.log", msgs, 2.5)
    r = replay_log(shifted, scn, offset_s=2.5)
    assert r.report["time_origin"]["rule"] == "given" and r.report["offset_s"] == 2.5
    assert r.report["ok"] and r.report["identical"] and _placed(r) == _frames(msgs)
    # an excerpt from 50 ms on, in simulation time: its frames stay where they were (the
    # start-up frames are not in it, so the model's drives are never started)
    t_cut = 0.05
    excerpt = [m for m in msgs if m.timestamp >= t_cut]
    r = replay_log(_write(tmp_path / "excerpt.log", excerpt), scn)
    assert r.report["time_origin"]["rule"] == "simulation time" and r.report["offset_s"] == 0.0
    assert _placed(r) == _frames(excerpt)
    assert r.report["frames_host"]["replayed"] == sum(1 for m in excerpt if frame_kind(m.arbitration_id)
                                                      in replay.HOST_KINDS)
    assert not r.report["ok"] and r.report["frames_feedback"]["missing_in_model"] > 0


def test_frames_before_the_offset_are_left_out(recorded) -> None:
    scn, out, msgs = recorded
    r = replay_log(out / "can.log", scn, offset_s=0.1)
    assert all(f.t_ns >= 0 for f in r.recorded)
    assert len(r.recorded) == sum(1 for m in msgs if m.timestamp >= 0.1)


def test_unsupported_or_unreadable_files_say_which_and_what_is_supported(recorded, tmp_path: Path) -> None:
    scn, out, _msgs = recorded
    for name in ("can.txt", "can.trc", "can"):
        bad = tmp_path / name
        bad.write_text((out / "can.log").read_text())
        with pytest.raises(replay.ReplayError) as exc:
            replay_log(bad, scn)
        text = str(exc.value)
        assert text.startswith(str(bad)) and "unsupported log file extension" in text
        assert all(ext in text for ext in (".log (candump -l)", ".asc (Vector ASCII)", ".blf (Vector binary"))
    not_blf = tmp_path / "text.blf"
    not_blf.write_text((out / "can.log").read_text())
    with pytest.raises(replay.ReplayError, match=r"text\.blf: not a readable \.blf \(Vector binary"):
        replay_log(not_blf, scn)
    empty = tmp_path / "empty.asc"
    empty.write_text("date Thu Jan 01 00:00:00.000 1970\nbase hex  timestamps absolute\n")
    with pytest.raises(replay.ReplayError, match=r"empty\.asc: no CAN data frames"):
        replay_log(empty, scn)
    proc = subprocess.run([sys.executable, "-m", "cosim", "replay", str(tmp_path / "can.txt"), "--scenario",
                           scn.name], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"error: {tmp_path / 'can.txt'}: unsupported log file extension '.txt'")
    assert ".log" in proc.stderr and ".asc" in proc.stderr and ".blf" in proc.stderr
