"""Bus load: frame bits against the CAN formula and a hand computation, limits, config."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from can_bus import busload as B
from can_bus.drives import DEFAULT_NODES

ROOT = Path(B.__file__).resolve().parents[1]


@pytest.mark.parametrize("n, bits", [(0, 55), (1, 65), (2, 75), (4, 95), (8, 135)])
def test_worst_case_formula(n, bits):
    assert B.worst_case_bits(n) == bits  # 47 + 8n + floor((34 + 8n - 1) / 4)


@pytest.mark.parametrize("bits, stuffed", [
    ([0] * 4, 0), ([0] * 5, 1), ([0] * 10, 2), ([1, 0] * 10, 0),
    ([0] * 5 + [1] * 4, 2),  # the stuffed 1 starts the next run of ones
    ([0] * 5 + [1] * 3 + [0], 1)])
def test_stuff_count(bits, stuffed):
    assert B.stuff_count(bits) == stuffed


def test_crc15_leaves_no_remainder():
    rng = np.random.default_rng(0)
    for _ in range(50):
        bits = list(B.stuffable_bits(int(rng.integers(0, 0x800)), bytes(rng.integers(0, 256, 8, dtype=np.uint8))))
        assert B.crc15(bits) == 0  # the CRC field appended to SOF..data divides exactly


def test_real_frames_within_the_worst_case():
    rng = np.random.default_rng(2)
    for _ in range(500):
        n = int(rng.integers(0, 9))
        data = bytes(rng.integers(0, 256, n, dtype=np.uint8))
        bits = B.frame_bits(int(rng.integers(0, 0x800)), data)
        assert 47 + 8 * n <= bits <= B.worst_case_bits(n)
    # All-zero payload and ID: a stuff bit every 4 bits after the first 5 is the worst
    # case only for alternating runs; zeros stuff every 5 bits at most.
    assert B.frame_bits(0, bytes(8)) < B.worst_case_bits(8)


def test_hand_computed_small_case():
    # Two crawler drives at 100 Hz on 1 Mbit/s, heartbeat 100 ms.
    # Cycle: SYNC (0 bytes) 55 + 2 RPDO1 (4 bytes) 2*95 + 2 TPDO1 (8 bytes) 2*135 = 515 bits.
    # Heartbeats: 2 drives * 10/s * 65 bits = 1300 bit/s.
    cfg = B.BusConfig(rates_hz=(100,), nodes={"M1L": 1, "M1R": 2})
    (ld,) = B.bus_loads(cfg)
    assert ld.cycle_bits_worst == 515 and ld.frames_per_cycle == 5
    assert ld.frames_per_s == pytest.approx(5 * 100 + 20)
    assert ld.bits_per_s_worst == pytest.approx(515 * 100 + 1300)
    assert ld.utilization_worst == pytest.approx(0.0528)
    assert ld.max_rate(0.70) == (700_000 - 1300) // 515 == 1356
    assert ld.max_rate(1.00) == (1_000_000 - 1300) // 515 == 1939
    assert ld.bits_per_frame_worst == pytest.approx(52800 / 520)
    assert 47 * 5 + 8 * 24 < ld.cycle_bits_typical < ld.cycle_bits_worst


def test_defaults_stay_under_70_percent():
    for buses in (1, 2):
        loads = B.bus_loads(B.BusConfig(buses=buses, rates_hz=(100, 150)))
        assert len(loads) == 2 * buses
        assert all(ld.utilization_worst < 0.70 for ld in loads)
        assert B.check(loads) == []
        assert sorted(sum((ld.drives for ld in loads if ld.rate_hz == 100), ())) == sorted(DEFAULT_NODES)
    (one,) = B.bus_loads(B.BusConfig())
    # 15 drives: 55 + 15 * 95 + 15 * 135 = 3505 bits per cycle, heartbeats 15 * 10 * 65 bit/s.
    assert one.cycle_bits_worst == 3505
    assert one.utilization_worst == pytest.approx((3505 * 100 + 9750) / 1e6)
    assert one.max_rate(0.70) == 196 and one.max_rate(1.0) == 282


def test_two_buses_split_alternating():
    b1, b2 = B.bus_loads(B.BusConfig(buses=2))
    assert b1.drives[:3] == ("M1L", "M2L", "M3L") and b2.drives[:3] == ("M1R", "M2R", "M3R")
    assert (len(b1.drives), len(b2.drives)) == (8, 7)
    assert b1.cycle_bits_worst == 55 + 8 * 230 and b2.cycle_bits_worst == 55 + 7 * 230


def test_warning_above_70_and_error_above_100():
    warn = B.check(B.bus_loads(B.BusConfig(rates_hz=(200,))))
    assert len(warn) == 1 and "71.1 %" in warn[0] and "196 Hz" in warn[0]
    with pytest.raises(B.BusOverload) as e:
        B.check(B.bus_loads(B.BusConfig(rates_hz=(300,))))
    assert e.value.suggested_rate == 196 and "196 Hz" in str(e.value) and "106.1 %" in str(e.value)
    # The suggested rate itself passes.
    assert B.check(B.bus_loads(B.BusConfig(rates_hz=(196,)))) == []


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "can_bus", "load", *args], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)


def test_cli_default_and_overload():
    ok = _cli("--nodes", "15", "--rate", "100", "150", "--bitrate", "1000000", "--buses", "1")
    assert ok.returncode == 0, ok.stderr
    assert "36.0%" in ok.stdout and "53.5%" in ok.stdout and ok.stderr == ""
    bad = _cli("--rate", "400")
    assert bad.returncode == 2 and "cannot run" in bad.stderr and "196 Hz" in bad.stderr


def test_config_file(tmp_path):
    f = tmp_path / "can.toml"
    f.write_text('[can]\nbitrate = 500000\nbuses = 2\nrate_hz = [100, 50]\nheartbeat_ms = 200\n'
                 '[can.nodes]\nM1L = 1\nM1R = 2\nM1 = 13\n[can.bus_of]\nM1L = 1\nM1R = 2\nM1 = 1\n')
    cfg = B.load_config(f)
    assert cfg.bitrate == 500_000 and cfg.rates_hz == (100, 50) and cfg.heartbeat_s == 0.2
    b1, b2 = cfg.drives_per_bus()
    assert [d.name for d in b1] == ["M1L", "M1"] and [d.name for d in b2] == ["M1R"]
    out = _cli("--config", str(f))
    assert out.returncode == 0 and "0.5 Mbit/s" in out.stdout


@pytest.mark.parametrize("text, message", [
    ("bitrate = 1000000\nspeed = 3\n", "bad.toml: speed: unknown key (valid keys: 'bitrate', 'bus_of', 'buses'"),
    ("bitrate = 1000000\nbuss = 2\n", "bad.toml: buss: unknown key (did you mean 'buses'?)"),
    ("buses = 3\n", "buses = 3 is outside the allowed range [1, 2] (number of buses)"),
    ("bitrate = 2000000\n", "bitrate = 2000000 is outside the allowed range [1, 1000000] bit/s"),
    ("bitrate = 1e6\n", "bitrate must be a whole number in [1, 1000000] bit/s, got 1000000.0"),
    ("heartbeat_ms = -1\n", "heartbeat_ms = -1 is outside the allowed range [0, inf) ms"),
    ("rate_hz = -5\n", "positive numbers"),
    ("rate_hz = 'fast'\n", "positive numbers"),
    ("[nodes]\nM1L = 1\nM1R = 1\n", "share node ID"),
    ("[nodes]\nM9X = 1\n", "unknown drive"),
    ("buses = 2\n[nodes]\nM1L = 1\nM1R = 2\n[bus_of]\nM1L = 1\n", "no bus given for M1R"),
    ("bitrate = \n", "not valid TOML"),
])
def test_bad_config_is_a_clear_error(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(B.ConfigError, match=re.escape(message)):
        B.load_config(f)


def test_cli_bad_config(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("buses = 3\n")
    out = _cli("--config", str(f))
    assert out.returncode == 2 and "bad CAN configuration" in out.stderr and "buses = 3 is outside" in out.stderr
    out = _cli("--config", str(tmp_path / "missing.toml"))
    assert out.returncode == 2 and "no such file" in out.stderr
    out = _cli("--nodes", "16")
    assert out.returncode == 2 and "--nodes must be 1..15" in out.stderr
