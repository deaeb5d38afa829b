"""The DBC: generated file = description, every message round-trips with its scaling and
ranges, cantools' command line decodes candump lines."""
from __future__ import annotations

import subprocess
import sys

import cantools
import pytest

from can_bus import dbc
from can_bus.cia402_words import STATUSWORD_NAMES
from can_bus.drives import DEFAULT_NODES, DriveKind, drives

ROOT = dbc.DBC_PATH.parents[1]
DB = dbc.load_database()


def test_committed_file_is_the_generated_one():
    assert dbc.dbc_up_to_date(), "can_bus/cocrip.dbc is stale: run python -m can_bus dbc"
    built = dbc.build_database()
    assert [(m.name, m.frame_id, m.length) for m in DB.messages] == \
        [(m.name, m.frame_id, m.length) for m in built.messages]
    for m in DB.messages:
        spec = {s.name: s for s in built.get_message_by_name(m.name).signals}
        for s in m.signals:
            b = spec[s.name]
            assert (s.start, s.length, s.is_signed, s.scale, s.minimum, s.maximum, s.unit, s.choices) == \
                (b.start, b.length, b.is_signed, b.scale, b.minimum, b.maximum, b.unit, b.choices), (m.name, s.name)


def test_message_set_and_ids():
    ids = {m.name: m.frame_id for m in DB.messages}
    assert ids["NMT"] == 0x000 and ids["SYNC"] == 0x080
    assert DB.get_message_by_name("SYNC").length == 0
    for name, n in DEFAULT_NODES.items():
        assert ids[f"RPDO1_{name}"] == 0x200 + n
        assert ids[f"TPDO1_{name}"] == 0x180 + n
        assert ids[f"HEARTBEAT_{name}"] == 0x700 + n
        assert ids[f"EMCY_{name}"] == 0x080 + n
        assert ids[f"SDO_REQUEST_{name}"] == 0x600 + n and ids[f"SDO_RESPONSE_{name}"] == 0x580 + n
    # Position mode (RPDO2) only where the drive supports it: hinges and roll motors.
    assert {m.name[6:] for m in DB.messages if m.name.startswith("RPDO2_")} == \
        {d.name for d in drives() if d.kind is not DriveKind.CRAWLER}
    assert len(DB.messages) == 2 + 6 * 15 + 9
    assert all(m.length <= 8 for m in DB.messages)


def test_node_ids_are_configuration():
    nodes = {**DEFAULT_NODES, "M1L": 21, "M1": 40}
    db = dbc.build_database(nodes)
    assert db.get_message_by_name("RPDO1_M1L").frame_id == 0x215
    assert db.get_message_by_name("TPDO1_M1").frame_id == 0x180 + 40
    with pytest.raises(ValueError, match="share node ID"):
        dbc.build_database({**DEFAULT_NODES, "M1R": 1})
    with pytest.raises(ValueError, match="1..127"):
        dbc.build_database({"M1L": 128})


def _setpoint(kind_name: str, signal: str) -> cantools.database.can.Signal:
    return DB.get_message_by_name(kind_name).get_signal_by_name(signal)


def test_scalings_cover_the_actuators():
    crawl = _setpoint("RPDO1_M1L", "TargetVelocity")
    w_crawl = 0.5 / 0.025  # 0.5 m/s on the 25 mm sprocket
    assert crawl.scale * 0.025 <= 1e-3 * 0.5           # track-speed resolution <= 0.1 % of the crawl
    assert crawl.maximum >= 35 and crawl.minimum <= -35 and crawl.maximum > w_crawl
    assert _setpoint("TPDO1_M1L", "VelocityActual").maximum >= 35
    for m in ("TPDO1_M1L", "TPDO1_M1H1", "TPDO1_M1"):
        assert _setpoint(m, "TorqueActual").maximum >= 1.5 and _setpoint(m, "TorqueActual").minimum <= -1.5
        assert _setpoint(m, "CurrentActual").maximum >= 4 and _setpoint(m, "CurrentActual").minimum <= -4
    assert _setpoint("RPDO1_M1H1", "TargetTorque").maximum >= 1.5
    assert _setpoint("TPDO1_M1H1", "PositionActual").maximum >= 1.0
    assert _setpoint("RPDO1_M1", "TargetVelocity").maximum >= 12
    assert _setpoint("TPDO1_M1", "PositionActual").maximum >= 6.283185
    for m in DB.messages:
        for s in m.signals:
            if s.length == 16 and s.is_signed:  # scaled PDO values: the range fits int16
                assert round(s.maximum / s.scale) <= 0x7FFF and round(s.minimum / s.scale) >= -0x8000
                assert s.unit in ("rad/s", "rad", "N.m", "A") and s.comment


def _cases(msg):
    """Values at both range ends and in between for every signal of a message."""
    lo = {s.name: s.minimum for s in msg.signals}
    hi = {s.name: s.maximum for s in msg.signals}
    mid = {s.name: (s.minimum + s.maximum) / 3 if s.is_signed else int((s.minimum + s.maximum) // 3)
           for s in msg.signals}
    return [lo, hi, mid]


@pytest.mark.parametrize("name", [m.name for m in DB.messages])
def test_round_trip_every_message(name):
    msg = DB.get_message_by_name(name)
    for values in _cases(msg):
        data = DB.encode_message(name, values)
        assert len(data) == msg.length
        back = DB.decode_message(msg.frame_id, data, decode_choices=False)
        for s in msg.signals:
            assert back[s.name] == pytest.approx(values[s.name], abs=s.scale / 2), (name, s.name)
            assert not dbc.out_of_range(msg, back)


@pytest.mark.parametrize("name", [m.name for m in DB.messages if m.name.startswith(("RPDO", "TPDO"))])
def test_out_of_range_rejected(name):
    msg = DB.get_message_by_name(name)
    base = {s.name: 0 for s in msg.signals}
    for s in msg.signals:
        if s.name in ("Controlword", "Statusword"):
            continue
        for bad in (s.maximum + s.scale, s.minimum - s.scale):
            with pytest.raises(cantools.database.EncodeError):
                DB.encode_message(name, {**base, s.name: bad})
        # A received raw value beyond the range is caught after decoding.
        raw = round(s.maximum / s.scale) + 1
        data = bytearray(DB.encode_message(name, base))
        data[s.start // 8:s.start // 8 + 2] = raw.to_bytes(2, "little", signed=True)
        assert dbc.out_of_range(msg, DB.decode_message(msg.frame_id, bytes(data), decode_choices=False))


def test_value_names():
    rpdo = DB.get_message_by_name("RPDO1_M1L")
    assert DB.decode_message(0x201, rpdo.encode({"Controlword": 0x0F, "TargetVelocity": 0}))["Controlword"] \
        == "EnableOperation"
    sw = DB.get_message_by_name("TPDO1_M1L").get_signal_by_name("Statusword")
    assert sw.choices[0x0250] == "SwitchOnDisabled" and sw.choices[0x0237] == "OperationEnabled"
    assert dict(sw.choices) == STATUSWORD_NAMES
    assert DB.decode_message(0x701, b"\x05")["State"] == "Operational"
    assert DB.decode_message(0x081, bytes.fromhex("1023030000000000"))["ErrorCode"] == "ContinuousOverCurrent"


def _cantools_decode(lines: str) -> str:
    out = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(dbc.DBC_PATH)],
                         input=lines, capture_output=True, text=True, timeout=30, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_cantools_cli_decodes_candump_lines():
    rpdo = DB.encode_message("RPDO1_M1L", {"Controlword": 0x0F, "TargetVelocity": 20.0}).hex().upper()
    spaced = " ".join(rpdo[i:i + 2] for i in range(0, len(rpdo), 2))
    text = _cantools_decode(f"  can0  201   [4]  {spaced}\n  can0  70D   [1]  05\n")
    assert "RPDO1_M1L(Controlword: EnableOperation, TargetVelocity: 20.0 rad/s)" in text
    assert "HEARTBEAT_M1(State: Operational)" in text


def test_cantools_cli_decodes_candump_log_lines():
    # The `candump -l` / python-can .log format (one format per input: cantools detects it
    # from the first line).
    tpdo = DB.encode_message("TPDO1_M1H1", {"Statusword": 0x1237, "PositionActual": -0.25,
                                            "TorqueActual": 1.5, "CurrentActual": -4.0}).hex().upper()
    text = _cantools_decode(f"(1.000000) can0 080#\n(1.010000) can0 187#{tpdo}\n(1.020000) can0 087#1023030000000000\n")
    assert "SYNC()" in text
    assert "TPDO1_M1H1(Statusword: OperationEnabled_Following, PositionActual: -0.25 rad, " \
           "TorqueActual: 1.5 N.m, CurrentActual: -4.0 A)" in text
    assert "EMCY_M1H1(ErrorCode: ContinuousOverCurrent, ErrorRegister: 3, Manufacturer: 0)" in text


def test_cantools_cli_dump():
    out = subprocess.run([sys.executable, "-m", "cantools", "dump", str(dbc.DBC_PATH)],
                         capture_output=True, text=True, timeout=30, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert "TPDO1_M3R" in out.stdout and "0x186" in out.stdout
