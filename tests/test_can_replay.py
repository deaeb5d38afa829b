"""Replay of a CAN log against the model (can_bus.replay): a self-recorded run replays bit
for bit, a changed host setpoint or a changed drive feedback is reported on the right
signal at the right time, bad input gives a clear error (exit code 2, no traceback)."""
from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from pathlib import Path

import can
import pytest

from can_bus import dbc, replay
from cosim import scenario as S
from cosim.master import read_results
from cosim.replay import replay as replay_log
from cosim.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 0.3
PERIOD_S = 0.01  # the scenario's default 100 Hz control rate


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[S.Scenario, Path]:
    """A short horizontal run with CAN enabled: its scenario and its results directory."""
    doc = tomllib.loads((S.SCENARIO_DIR / "horizontal.toml").read_text())
    doc["scenario"]["duration_s"] = DURATION_S
    doc["can"] = {"enabled": True}
    scn = S.parse(copy.deepcopy(doc), Path("horizontal.toml"))
    out = tmp_path_factory.mktemp("recorded")
    run_scenario(scn, out, tqdm=False, plots=False)
    return scn, out


def _lines(log: Path) -> list[list[str]]:
    """candump -l lines as [timestamp, channel, 'ID#DATA', ...]."""
    return [ln.split() for ln in log.read_text().splitlines() if ln.strip()]


def _write(path: Path, lines: list[list[str]]) -> Path:
    path.write_text("\n".join(" ".join(p) for p in lines) + "\n")
    return path


def _frame(parts: list[str]) -> tuple[float, int, bytes]:
    fid, data = parts[2].split("#")
    return float(parts[0].strip("()")), int(fid, 16), bytes.fromhex(data)


def _edit(lines: list[list[str]], fid: int, after_s: float, change) -> float:
    """Re-encode the first frame of fid at or after after_s with change(decoded); its time."""
    msg = dbc.load_database().get_message_by_frame_id(fid)
    for parts in lines:
        t, f, data = _frame(parts)
        if f == fid and t >= after_s:
            values = msg.decode(data, decode_choices=False)
            new = msg.encode(change(dict(values)), strict=False)
            parts[2] = f"{fid:03X}#{bytes(new).hex().upper()}"
            return t
    raise AssertionError(f"no frame 0x{fid:03X} after {after_s} s")


def test_self_recorded_run_replays_bit_for_bit(recorded, tmp_path: Path) -> None:
    scn, out = recorded
    r = replay_log(out / "can.log", scn, out_dir=tmp_path / "replay")
    rep = r.report
    assert rep["ok"] and rep["identical"] and rep["first_beyond"] is None
    assert rep["duration_s"] == pytest.approx(DURATION_S)
    # the model's TPDOs equal the recorded ones byte for byte, at the same times
    rec = [(round(m.timestamp * 1e9), m.arbitration_id, bytes(m.data))
           for m in can.LogReader(str(out / "can.log")) if 0x181 <= m.arbitration_id <= 0x1FF]
    mod = [(round(m.timestamp * 1e9), m.arbitration_id, bytes(m.data))
           for m in r.network.log if 0x181 <= m.arbitration_id <= 0x1FF]
    assert len(rec) > 200 and mod == rec
    ff = rep["frames_feedback"]
    assert ff["compared"] == ff["recorded"] == len(rec) and ff["missing_in_model"] == ff["extra_in_model"] == 0
    assert all(s["max_error"] == 0.0 for s in rep["signals"].values())
    # every FMU result array as in the original run
    original = read_results(out)
    data = r.data
    keys = [k for k in original if k in data]
    assert len(keys) > 100
    for k in keys:
        assert original[k].tobytes() == data[k].tobytes(), k
    assert (tmp_path / "replay" / "replay.json").is_file()
    assert (tmp_path / "replay" / "can.log").read_bytes() == (out / "can.log").read_bytes()


def test_changed_rpdo_setpoint_is_found_on_that_drive(recorded, tmp_path: Path) -> None:
    scn, out = recorded
    lines = _lines(out / "can.log")
    # one crawler setpoint (drive M1L, RPDO1 0x201) raised by 5 rad/s for one cycle
    t_change = _edit(lines, 0x201, 0.2, lambda v: {**v, "TargetVelocity": v["TargetVelocity"] + 5.0})
    r = replay_log(_write(tmp_path / "rpdo.log", lines), scn)
    fb = r.report["first_beyond"]
    assert not r.report["ok"] and not r.report["identical"]
    assert fb["signal"].startswith("TPDO1_M1L."), fb
    # it acts at the next SYNC; the TPDO after that reports it
    assert t_change < fb["time_s"] <= t_change + 2.5 * PERIOD_S, (t_change, fb)
    assert r.report["signals"]["TPDO1_M1L.VelocityActual"]["first_beyond_s"] is not None
    # nothing differs before the change
    assert all(s["first_beyond_s"] is None or s["first_beyond_s"] > t_change for s in r.report["signals"].values())


def test_changed_tpdo_is_reported_on_its_signal_at_its_time(recorded, tmp_path: Path) -> None:
    scn, out = recorded
    lines = _lines(out / "can.log")
    scale = dbc.load_database().get_message_by_frame_id(0x182).get_signal_by_name("VelocityActual").scale
    t_change = _edit(lines, 0x182, 0.15, lambda v: {**v, "VelocityActual": v["VelocityActual"] + 100 * scale})
    r = replay_log(_write(tmp_path / "tpdo.log", lines), scn, tolerance=["0", "*Velocity*=0.1"])
    sig = r.report["signals"]
    assert r.report["first_beyond"] == {"signal": "TPDO1_M1R.VelocityActual", "time_s": pytest.approx(t_change)}
    s = sig["TPDO1_M1R.VelocityActual"]
    assert s["max_error"] == pytest.approx(100 * scale) and s["max_error_at_s"] == pytest.approx(t_change)
    assert s["first_beyond_error"] == pytest.approx(-100 * scale)  # model - recorded
    assert s["tolerance"] == 0.1 and sig["TPDO1_M1R.TorqueActual"]["tolerance"] == 0.0
    assert [n for n, x in sig.items() if x["max_error"] > 0] == ["TPDO1_M1R.VelocityActual"]
    # below the tolerance: found as an error, not flagged
    r2 = replay_log(tmp_path / "tpdo.log", scn, tolerance=["*VelocityActual=0.5"])
    assert r2.report["ok"] and r2.report["signals"]["TPDO1_M1R.VelocityActual"]["max_error"] > 0
    assert "TPDO1_M1R.VelocityActual" in replay.format_report(r2.report)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cosim", "replay", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)


def test_cli_replays_the_shipped_example(tmp_path: Path) -> None:
    log = ROOT / "can_bus" / "examples" / "horizontal_0p5s.log"
    assert log.stat().st_size < 1_000_000
    proc = _cli(str(log), "--scenario", "horizontal", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert "bit for bit" in proc.stdout and "within tolerance" in proc.stdout
    assert '"identical": true' in (tmp_path / "replay.json").read_text()


def _replaced(lines: list[list[str]], k: int, frame: str) -> list[list[str]]:
    """lines with the frame (ID#DATA) of line k replaced."""
    out = [list(p) for p in lines]
    out[k][2] = frame
    return out


def _swapped(lines: list[list[str]], k: int) -> list[list[str]]:
    """lines with line k and a later line of a different time exchanged (one frame out of order)."""
    out = [list(p) for p in lines]
    j = next(i for i in range(k + 1, len(out)) if out[i][0] != out[k][0])
    out[k], out[j] = out[j], out[k]
    return out


def test_error_and_remote_frames_are_counted_not_dropped(recorded, tmp_path: Path) -> None:
    """An error frame (CAN_ERR_FLAG in its identifier, as candump logs it) and a remote frame
    carry no data for the drives: the replay skips them and its report says how many."""
    scn, out = recorded
    lines = _lines(out / "can.log")
    k = len(lines) // 3
    lines.insert(k, [lines[k][0], "can0", "20000004#0000000000000000"])
    lines.insert(k, [lines[k][0], "can0", "183#R"])
    r = replay_log(_write(tmp_path / "with_error.log", lines), scn)
    assert r.report["frames_skipped"] == {"error": 1, "remote": 1}
    assert r.report["identical"], r.report
    assert "1 error frame(s), 1 remote frame(s)" in replay.format_report(r.report)


@pytest.mark.slow
def test_bad_inputs_give_clear_errors(recorded, tmp_path: Path) -> None:
    _scn, out = recorded
    lines = _lines(out / "can.log")
    only_feedback = _write(tmp_path / "feedback.log", [p for p in lines if p[2][:2] in ("18", "70", "58")])
    short_tpdo = [list(p) for p in lines]
    k = next(i for i, p in enumerate(short_tpdo) if p[2].startswith("183#"))
    short_tpdo[k][2] = short_tpdo[k][2][:10]  # 3 data bytes for an 8-byte TPDO
    unknown_id = [list(p) for p in lines]
    unknown_id.insert(40, [unknown_id[40][0], "can0", "123#00", "R"])
    cases = [
        ((str(tmp_path / "nope.log"), "--scenario", "horizontal"), "no such log file"),
        ((str(out / "can.log"), "--scenario", "horizonal"), "horizonal"),
        ((str(only_feedback), "--scenario", "horizontal"), "no host frames"),
        ((str(_write(tmp_path / "short.log", short_tpdo)), "--scenario", "horizontal"),
         "the DBC cannot decode it as TPDO1_M2L"),
        ((str(_write(tmp_path / "unknown.log", unknown_id)), "--scenario", "horizontal"),
         "0x123#00): identifier not in the DBC"),
        ((str(out / "can.log"), "--scenario", "horizontal", "--tolerance", "abc"), "expected a number"),
        ((str(out / "can.log"), "--scenario", "horizontal", "--tolerance", "Nope=1"), "matches no signal"),
        ((str(_write(tmp_path / "reversed.log", lines[::-1])), "--scenario", "horizontal"), "sort it by timestamp"),
        ((str(_write(tmp_path / "shuffled.log", _swapped(lines, 200))), "--scenario", "horizontal"),
         "sort it by timestamp"),
        ((str(_write(tmp_path / "fd.log", _replaced(lines, 100, "183##0" + "00" * 16))), "--scenario", "horizontal"),
         "CAN FD"),
        ((str(_write(tmp_path / "huge.log", _replaced(lines, 100, "183#" + "00" * 2_500_000))), "--scenario",
          "horizontal"), "2500000 data bytes"),
        ((str(_write(tmp_path / "nan.log", [["(nan)", *lines[0][1:]], *lines[1:]])), "--scenario", "horizontal"),
         "timestamp nan s"),
    ]
    for args, text in cases:
        proc = _cli(*args)
        assert proc.returncode == 2, (args, proc.stdout, proc.stderr)
        assert text in proc.stderr and "Traceback" not in proc.stderr, (args, proc.stderr)
        assert proc.stderr.startswith("error: "), proc.stderr
