"""Faults and bad frames: the drives' RPDO watchdog, the host's heartbeat consumer, fault
injection from scenario files, corrupted frames, fuzzing."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from can_bus import dbc
from can_bus.cia402 import DriveNode, Rx
from can_bus.cia402_words import Mode, State, state_of_statusword
from can_bus.drives import Drive, DriveKind
from can_bus.fuzz import fuzz
from can_bus.protocol import NMTCommand
from cosim import scenario as S
from cosim.master import read_results
from cosim.run import run_scenario

MS = 1_000_000
PERIOD = 10 * MS
DB = dbc.build_database()


def _rpdo(node: DriveNode, cw: int, value: float, csp: bool = False) -> tuple[int, bytes]:
    msg = node.rpdo2 if csp else node.rpdo1
    sig = msg.signals[1].name
    return msg.frame_id, bytes(msg.encode({"Controlword": cw, sig: value}))


def _enabled_node(kind: DriveKind = DriveKind.CRAWLER, name: str = "M1L", nid: int = 1,
                  csp: bool = False) -> tuple[DriveNode, int]:
    """A drive in Operation enabled following setpoints, one RPDO and SYNC per 10 ms;
    returns it and the time of its last RPDO."""
    node = DriveNode(Drive(name, kind, nid), DB)
    node.boot()
    node.receive(0x000, bytes([NMTCommand.START, 0]), 0)
    if csp:
        node.od.write(0x6060, 0, int(Mode.CSP))
    t = 0
    for cw in (0x06, 0x07, 0x0F, 0x0F, 0x0F):
        t += PERIOD
        assert not node.watchdog(t)
        node.receive(*_rpdo(node, cw, 0.1 if csp else 5.0, csp), t + 100_000)
        node.receive(0x080, b"", t + 200_000)
    assert node.state is State.OPERATION_ENABLED
    node.outbox.clear()
    return node, t + 100_000


def test_watchdog_quick_stops_with_emcy_within_timeout_plus_one_period() -> None:
    node, last = _enabled_node()
    timeout = int(node.od.read(0x1400, 5)) * MS
    assert timeout == 3 * PERIOD  # default: 3 control periods of the 100 Hz cycle
    t, fired = last - 100_000, None
    while fired is None and t < last + 10 * PERIOD:
        t += PERIOD
        if node.watchdog(t):
            fired = t
        node.receive(0x080, b"", t + 200_000)  # SYNC still arrives; only the RPDOs are gone
    assert fired is not None and last + timeout < fired <= last + timeout + PERIOD
    emcy = [d for fid, d in node.outbox if fid == node.emcy.frame_id]
    assert emcy and int.from_bytes(emcy[0][:2], "little") == 0x8250 and emcy[0][2] & 0x10  # communication
    assert node.counters["rpdo_timeout"] == 1 and node.watchdog_trips == [fired]
    # quick stop: statusword shows it, the velocity ramps down (0x6085), still energised
    assert node.state is State.QUICK_STOP_ACTIVE
    assert state_of_statusword(node.statusword()) is State.QUICK_STOP_ACTIVE
    cmd = node.command()
    assert cmd.energised and 0.0 <= cmd.setpoint < 5.0
    # it fires once per loss
    assert not node.watchdog(fired + 5 * PERIOD) and node.counters["rpdo_timeout"] == 1
    # the ramp runs down, the drive stands still: quick stop ends (option 2) de-energised
    node.set_actuals(velocity=0.0)
    for k in range(1, 4):
        node.receive(0x080, b"", fired + k * PERIOD)
    assert node.state is State.SWITCH_ON_DISABLED and node.command().setpoint == 0.0


def test_watchdog_quiet_while_setpoints_arrive_and_when_off() -> None:
    node, last = _enabled_node()
    t = last
    for _ in range(50):
        t += PERIOD
        assert not node.watchdog(t)
        node.receive(*_rpdo(node, 0x0F, 5.0), t + 100_000)
    assert node.state is State.OPERATION_ENABLED and node.counters["rpdo_timeout"] == 0
    node.od.write(0x1400, 5, 0)  # event timer off
    node.receive(*_rpdo(node, 0x0F, 5.0), t + PERIOD)
    assert not node.watchdog(t + 100 * PERIOD) and node.state is State.OPERATION_ENABLED


def test_watchdog_holds_position_in_csp_and_faults_with_option_1() -> None:
    node, last = _enabled_node(DriveKind.ROLL, "M1", 13, csp=True)
    node.set_actuals(position=0.3)
    assert node.watchdog(last + 4 * PERIOD)
    assert node.state is State.QUICK_STOP_ACTIVE and node.command().setpoint == pytest.approx(0.3)
    node, last = _enabled_node()
    node.od.write(0x6007, 0, 1)  # abort connection option: fault
    assert node.watchdog(last + 4 * PERIOD)
    assert node.state in (State.FAULT_REACTION_ACTIVE, State.FAULT)
    assert any(int.from_bytes(d[:2], "little") == 0x8250 for _f, d in node.outbox)


def test_corrupted_rpdos_counted_logged_and_not_applied() -> None:
    node, last = _enabled_node()
    fid, good = _rpdo(node, 0x0F, 7.0)
    node.receive(fid, good, last + PERIOD)
    node.receive(0x080, b"", last + PERIOD + 1)
    assert node.command().setpoint == pytest.approx(7.0)
    assert node.receive(fid, good[:3], last + 2 * PERIOD) is Rx.BAD_LENGTH          # wrong DLC
    raw = bytearray(good)
    raw[2:4] = (30000).to_bytes(2, "little", signed=True)                             # 60 rad/s > 40
    assert node.receive(fid, bytes(raw), last + 2 * PERIOD) is Rx.OUT_OF_RANGE
    assert node.receive(0x080, b"\x01", last + 2 * PERIOD) is Rx.BAD_LENGTH          # SYNC with data
    node.receive(0x080, b"", last + 2 * PERIOD + 1)
    assert node.command().setpoint == pytest.approx(7.0)  # neither reached the setpoint
    assert node.counters["bad_length"] == 2 and node.counters["out_of_range"] == 1
    assert [e[3] for e in node.bad_log][-3:] == [Rx.BAD_LENGTH.value, Rx.OUT_OF_RANGE.value, Rx.BAD_LENGTH.value]
    # refused frames do not feed the watchdog: only bad ones from here on, it fires
    t = last + 2 * PERIOD
    while not node.watchdog(t):
        node.receive(fid, good[:2], t)
        t += PERIOD
        assert t < last + 8 * PERIOD
    assert node.state is State.QUICK_STOP_ACTIVE


BASE = tomllib.loads((S.SCENARIO_DIR / "vertical_acrylic.toml").read_text())


def _doc(faults: list[dict], duration: float = 1.6, **can) -> dict:
    doc = copy.deepcopy(BASE)
    doc["scenario"]["duration_s"] = duration
    doc["can"] = {"enabled": True, **can, "fault": faults}
    return doc


def _bad(faults, **can) -> str:
    with pytest.raises(S.ScenarioError) as info:
        S.parse(_doc(faults, **can), Path("x.toml"))
    return str(info.value)


def test_fault_spec_validation_errors() -> None:
    assert "x.toml: [can] fault: fault #1: kind = 'dorp' is not one of drop, delay, corrupt, silent, bus_off " \
        "(did you mean 'drop'?)" == \
        _bad([{"kind": "dorp", "ids": [0x201]}])
    assert "a drop fault needs ids" in _bad([{"kind": "drop"}])
    assert "stop_s = 1 is not after start_s = 1.5" in _bad([{"kind": "drop", "ids": [0x201], "start_s": 1.5,
                                                             "stop_s": 1.0}])
    assert "fault #2: dely_us: unknown field (did you mean 'delay_us'?)" in \
        _bad([{"kind": "silent", "node": "M1L"}, {"kind": "delay", "ids": [1], "dely_us": 5}])
    assert "a silent fault needs node" in _bad([{"kind": "silent"}])
    assert "node: no drive 'M9L'" in _bad([{"kind": "silent", "node": "M9L"}])
    assert "no message 'RPDO1_M1X' on this network (did you mean" in \
        _bad([{"kind": "drop", "ids": ["RPDO1_M1X"]}])
    assert "a delay fault needs delay_us > 0" in _bad([{"kind": "delay", "ids": [0x201]}])
    assert "not a field of a silent fault" in _bad([{"kind": "silent", "node": "M1L", "ids": [1]}])
    assert "corrupt = 'bitz' is not one of bits, dlc (did you mean 'bits'?)" in \
        _bad([{"kind": "corrupt", "ids": [0x201], "corrupt": "bitz"}])
    doc = _doc([{"kind": "drop", "ids": [0x201]}])
    doc["can"]["enabled"] = False
    with pytest.raises(S.ScenarioError, match="fault injection needs the bus"):
        S.parse(doc, Path("x.toml"))
    # parsed faults are kept normalised in the scenario
    scn = S.parse(_doc([{"kind": "bus_off", "start_s": 1.0, "stop_s": 1.2}]), Path("x.toml"))
    assert scn.can.fault == [{"kind": "bus_off", "start_s": 1.0, "stop_s": 1.2, "bus": 1}]


# The fault checks; the robot's own checks (slip during the speed ramps as in
# vertical_acrylic) are those of the plain climb and are not what these scenarios test.
FAULT_CHECKS = ("watchdog_stopped_drives", "robot_holds_on_springs", "host_saw_missing_heartbeat",
                "bad_frames_rejected")


def test_lost_setpoints_scenario_checks(tmp_path: Path) -> None:
    """Shipped scenario: the watchdog stops all six crawler drives within timeout + one
    period, EMCY reaches the host, the robot holds, the host re-enables the drives once
    setpoints arrive again and the climb resumes."""
    s = run_scenario("fault_lost_setpoints", tmp_path, tqdm=False, plots=False)
    c = s["checks"]
    fault_checks = [k for k in FAULT_CHECKS if k in s["as_expected"]]
    assert fault_checks and all(s["as_expected"][k] for k in fault_checks), s["as_expected"]
    w = c["watchdog_stopped_drives"]
    assert w["passed"] and len(w["drives"]) == 6 and w["value"] <= w["limit"] == pytest.approx(0.04)
    assert all(d["host_saw"] == ["Quick stop active"] and d["emcy_at_host_s"] for d in w["drives"].values())
    h = c["robot_holds_on_springs"]
    assert h["passed"] and h["value"] < 0.002 and abs(h["speed_at_end_m_s"]) < 0.01
    assert c["drive_torque_within_saturation"]["passed"] and c["climbs"]["passed"]
    # recovery: every crawler drive is enabled again shortly after the cut ends
    d = read_results(tmp_path)
    t = d["time_s"]
    for f in w["drives"]:
        on = d[f"can.enabled.{f}"]
        assert on[np.searchsorted(t, 1.2)] == 0.0 and on[np.searchsorted(t, 1.4)] == 1.0
    assert s["can"]["heartbeat_events"] == [] and s["can"]["emcy"] == 6


def test_silent_node_scenario_checks(tmp_path: Path) -> None:
    s = run_scenario("fault_silent_node", tmp_path, tqdm=False, plots=False)
    c = s["checks"]
    fault_checks = [k for k in FAULT_CHECKS if k in s["as_expected"]]
    assert fault_checks and all(s["as_expected"][k] for k in fault_checks), s["as_expected"]
    hb = c["host_saw_missing_heartbeat"]
    assert hb["passed"] and list(hb["drives"]) == ["drive_M2L"] and 0.05 <= hb["value"] <= hb["limit"]
    b = c["bad_frames_rejected"]
    assert b["passed"] and b["value"] == b["limit"] == 10
    assert s["can"]["drive_counters"]["drive_M1L"]["bad_length"] == 10
    assert c["watchdog_stopped_drives"]["value"] is None and c["climbs"]["passed"]


def test_bus_off_delay_and_bit_flips(tmp_path: Path) -> None:
    """Bus-off stops every drive and the host misses every heartbeat; a delay shows in the
    latency; flipped bits are refused when the DBC shows them bad and never push a setpoint
    out of range."""
    doc = _doc([{"kind": "bus_off", "start_s": 0.8, "stop_s": 1.1},
                {"kind": "delay", "ids": ["RPDO1_M3R"], "delay_us": 4000, "start_s": 1.3, "stop_s": 1.4},
                {"kind": "corrupt", "ids": ["RPDO1_M1R", "TPDO1_M3L"], "bits": 3, "every": 4,
                 "start_s": 1.3, "stop_s": 1.6}], seed=3)
    s = run_scenario(S.parse(doc, Path("busoff.toml")), tmp_path, tqdm=False, plots=False)
    c = s["checks"]
    assert c["watchdog_stopped_drives"]["passed"] and len(c["watchdog_stopped_drives"]["drives"]) == 9
    hb = c["host_saw_missing_heartbeat"]
    assert hb["passed"] and len(hb["drives"]) == 9 and all(v["resumed_s"] for v in hb["drives"].values())
    b = c["bad_frames_rejected"]
    assert b["passed"] and b["corrupted_frames"] > 0 and b["value"] == b["limit"]
    assert s["can"]["worst_latency_by_kind_s"]["RPDO1"] >= 0.004
    assert c["robot_holds_on_springs"]["passed"]


def test_fuzz_frames_into_drive_nodes() -> None:
    res = fuzz(5000, seed=1)
    assert res.ok, res.failures
    assert len(res.states) >= 6  # the frames drove the state machines through most states
    assert res.outcomes["BAD_LENGTH"] and res.outcomes["OUT_OF_RANGE"] and res.outcomes["ACCEPTED"]
