"""The CAN network as a master component: setpoints reach the (fake) drives only as frames."""
from __future__ import annotations

import math
import subprocess
import sys

import can
import numpy as np
import pytest
from can_helpers import MS, assemble, frames

from can_bus import busload, dbc
from can_bus.cia402_words import State, state_of_statusword
from can_bus.drives import DEFAULT_NODES
from can_bus.network import BusLoadWarning, BusOverload, CanConfig, CanNetwork, ConfigError, Drop

DB = dbc.load_database()


THREE = {"M1L": 1, "M1H1": 7, "M1": 13}
# 15 drives in node-ID order: 6 crawler drives, 6 hinges, 3 roll motors
FIFTEEN = [3.0] * 6 + [0.2] * 6 + [0.05] * 3


def constant_host(t_ns, received):
    return [5.0, 0.2, 0.5]  # drive_M1L.w_ref, sea_M1H1.q_ref, roll_M1.phi_ref


def test_drives_stay_disabled_until_the_enable_sequence_completes():
    m, net = assemble(THREE, constant_host, x0={"roll_M1": 0.3})
    r = m.run(80 * MS)
    t = r.data["time_ns"]
    w_ref, w_out = r.data["can.drive_M1L.w_ref"], r.data["drive_M1L.w_out"]
    enabled = r.data["can.enabled.drive_M1L"]
    # SYNC at 40 ms applies the Enable operation sent at 30 ms; its end of frame is 55 us later
    off, on = t <= 40 * MS, t >= 41 * MS
    assert np.all(w_ref[off] == 0.0) and np.all(enabled[off] == 0.0) and np.all(w_out[off] == 0.0)
    assert np.all(w_ref[on] == 5.0) and np.all(enabled[on] == 1.0) and w_out[-1] > 4.0
    # a disabled position-mode drive is given its own position: the roll stays at 0.3 rad
    phi_ref, phi = r.data["can.roll_M1.phi_ref"], r.data["roll_M1.phi"]
    assert np.allclose(phi[off], 0.3) and np.array_equal(phi_ref[off], phi[off])
    assert phi_ref[on] == pytest.approx(0.5) and r.data["can.sea_M1H1.q_ref"][on] == pytest.approx(0.2)
    # the controlwords and the states the drive reported, in order
    cws = [DB.decode_message(fid, d, decode_choices=False)["Controlword"] for _t, fid, d in frames(net) if fid == 0x201]
    assert cws[:4] == [0x06, 0x07, 0x0F, 0x0F]
    states = [state_of_statusword(DB.decode_message(fid, d, decode_choices=False)["Statusword"])
              for _t, fid, d in frames(net) if fid == 0x181]
    assert states[:4] == [State.SWITCH_ON_DISABLED, State.READY_TO_SWITCH_ON, State.SWITCHED_ON,
                          State.OPERATION_ENABLED]
    assert net.stats()["enabled"] == ["drive_M1L", "sea_M1H1", "roll_M1"]
    # the modes went by SDO: the hinge and roll in cyclic synchronous position
    assert [lk.node.mode.name for lk in net.links] == ["CSV", "CSP", "CSP"]


def step_host(t_ns, received):
    return [2.0 if t_ns >= 50 * MS else 1.0]


@pytest.mark.parametrize("latency_s", [0.0, 20e-6])
def test_setpoint_takes_one_period_plus_wire_time(latency_s):
    step = 5_000
    m, net = assemble({"M1L": 1}, step_host, step_ns=step, latency_s=latency_s)
    r = m.run(62 * MS)
    t, w_ref = r.data["time_ns"], r.data["can.drive_M1L.w_ref"]
    first = t[np.argmax(w_ref == 2.0)]
    # the host computed 2.0 at 50 ms; its RPDO is applied at the SYNC of 60 ms, which ends
    # 55 bits (55 us at 1 Mbit/s) plus the latency later: visible at the next step boundary
    sync_end = 60 * MS + 55_000 + round(latency_s * 1e9)
    assert first == (sync_end // step + 1) * step
    assert np.all(w_ref[(t > 42 * MS) & (t < first)] == 1.0)


def ramp_host(t_ns, received):
    return [0.01 * (t_ns // (10 * MS))]


def test_runs_are_bit_identical_and_so_are_their_logs():
    def gait(t_ns, received):
        s = received["robot.ref.s"]
        return [4.0] * 6 + [0.1 * math.sin(10 * s)] * 6 + [0.3 if t_ns > 100 * MS else 0.0] * 3
    results = []
    for _ in range(2):
        m, net = assemble(DEFAULT_NODES, gait)
        results.append((m.run(300 * MS).data, frames(net), net.stats()))
        results.append((m.run(300 * MS).data, frames(net), net.stats()))  # the same objects again
    (a, la, sa) = results[0]
    for b, lb, sb in results[1:]:
        assert a.keys() == b.keys()
        for k in a:
            assert a[k].tobytes() == b[k].tobytes(), k
        assert la == lb and sa == sb
    assert len(la) > 800 and a["robot.ref.s"][-1] > 0.01


def test_host_sees_only_what_came_over_the_bus():
    seen = []

    def host(t_ns, received):
        seen.append((t_ns, received["roll_M1.phi"], received["drive_M1L.w_out"]))
        with pytest.raises(TypeError):
            received["roll_M1.phi"] = 0.0  # read-only
        return [1.0, 0.0, 0.7]
    m, net = assemble(THREE, host, x0={"roll_M1": 0.1})
    r = m.run(200 * MS)
    t, phi = r.data["time_ns"], r.data["roll_M1.phi"]
    assert seen[0][0] == 20 * MS  # the first cycle with every drive's TPDO received
    for t_c, phi_host, _w in seen:
        # the TPDO sampled at the previous SYNC (values at t_c - period), quantized by the DBC
        phi_then = phi[t == t_c - 10 * MS][0]
        assert phi_host == pytest.approx(round(phi_then / 0.0002) * 0.0002, abs=1e-12)
    assert any(abs(p - 0.1) > 0.05 for _t, p, _w in seen)  # it did move


def test_logs_decode_with_the_dbc_and_python_can_readers(tmp_path):
    m, net = assemble(DEFAULT_NODES, lambda t, r: FIFTEEN)
    m.run(150 * MS)
    log = frames(net)
    sdo_ids = {fid for _t, fid, _d in log if 0x580 < fid < 0x680}
    assert len(sdo_ids) == 30  # the modes of operation written to and confirmed by each drive
    decoded = [DB.decode_message(fid, d) for _t, fid, d in log]
    assert len(decoded) == len(log)
    assert {"RPDO1_M1L", "RPDO2_M1H1", "RPDO2_M1", "TPDO1_M3H2", "SYNC", "NMT", "HEARTBEAT_M3",
            "SDO_REQUEST_M1L", "SDO_RESPONSE_M3"} <= {DB.get_message_by_frame_id(fid).name for _t, fid, _d in log}
    for ext in (".log", ".asc", ".blf"):
        path = net.write_log(tmp_path / f"can{ext}")
        back = list(can.LogReader(str(path)))
        assert [(b.arbitration_id, bytes(b.data)) for b in back] == [(fid, d) for _t, fid, d in log], ext
        if ext != ".asc":  # ASC stores times relative to its start
            assert [round(b.timestamp, 6) for b in back] == [round(t, 6) for t, _f, _d in log], ext
    text = subprocess.run([sys.executable, "-m", "cantools", "decode", "--single-line", str(dbc.DBC_PATH)],
                          stdin=open(tmp_path / "can.log"), capture_output=True, text=True, check=True).stdout
    lines = text.splitlines()
    assert len(lines) == len(log)
    assert not any("Unknown frame id" in ln for ln in lines)
    assert "RPDO2_M1H1(Controlword: EnableOperation, TargetPosition: 0.2 rad)" in text
    assert "TPDO1_M1L(Statusword: OperationEnabled_Following" in text


@pytest.mark.parametrize("buses", [1, 2])
def test_measured_bus_load_matches_the_prediction(buses):
    m, net = assemble(DEFAULT_NODES, lambda t, r: FIFTEEN, buses=buses)
    m.run(1000 * MS)
    st = net.stats()
    assert len(st["buses"]) == buses
    for b, pred in zip(st["buses"], busload.bus_loads(net.config.bus_config())):
        assert b["load"] == pytest.approx(pred.utilization_worst, rel=0.03)
        assert b["frames_per_s"] == pytest.approx(pred.frames_per_s, rel=0.03)
    # a cycle's frames are serialized in priority order: the last RPDO waits behind the
    # SYNC, every TPDO and the RPDOs before it
    per_bus = 15 / buses
    assert st["worst_latency_by_kind_s"]["RPDO1"] < (55 + per_bus * (135 + 95)) * 1e-6 + 1e-9
    assert st["worst_latency_by_kind_s"]["SYNC"] == pytest.approx(55e-6)
    assert st["lost_frames"] == 0 and st["bad_frames"] == 0


def test_a_dropped_rpdo_keeps_the_previous_setpoint_for_one_cycle():
    runs = {}
    for drop in (False, True):
        drops = (Drop(0x201, at=(10,)),) if drop else ()
        m, net = assemble({"M1L": 1}, ramp_host, drops=drops)
        runs[drop] = (m.run(200 * MS).data, net.stats())
    (a, sa), (b, sb) = runs[False], runs[True]
    t = a["time_ns"]
    ya, yb = a["can.drive_M1L.w_ref"], b["can.drive_M1L.w_ref"]
    differ = t[ya != yb]
    # the 10th RPDO (sent at 100 ms) would have been applied at the SYNC of 110 ms
    assert differ[0] == 111 * MS and differ[-1] == 120 * MS and len(differ) == 10
    assert np.all(yb[np.isin(t, differ)] == ya[np.isin(t, differ - 10 * MS)])
    assert sb["lost_frames"] == 1 and sb["lost_by_id"] == {"0x201": 1} and sa["lost_frames"] == 0
    assert sb["buses"][0]["frames"] == sa["buses"][0]["frames"]  # a lost frame still took its time


def test_rollback_restores_everything():
    net = CanNetwork(CanConfig(), lambda t, r: [3.0] * 6 + [0.2] * 3 + [0.05] * 6,
                     [f"drive_{n}.w_ref" for n in ("M1L", "M1R", "M2L", "M2R", "M3L", "M3R")]
                     + [f"roll_M{i}.phi_ref" for i in (1, 2, 3)]
                     + [f"sea_M{i}H{k}.q_ref" for i in (1, 2, 3) for k in (1, 2)])
    net.setup(0)
    u = np.linspace(0.0, 0.5, len(net.inputs))

    def advance(k0, k1):
        out = []
        for k in range(k0, k1):
            net.set_inputs(u)
            net.step(k * MS, MS)
            out.append(net.get_outputs().copy())
        return np.array(out), frames(net)

    advance(0, 45)
    s = net.get_state()
    y1, log1 = advance(45, 95)
    st1 = net.stats()
    net.set_state(s)
    y2, log2 = advance(45, 95)
    assert np.array_equal(y1, y2) and log1 == log2 and st1 == net.stats()
    net.close()


def test_config_above_100_percent_is_refused_with_the_suggested_rate():
    with pytest.raises(BusOverload) as exc:
        CanNetwork(CanConfig(rate_hz=400.0))
    expected = busload.suggested_rate(busload.bus_loads(CanConfig(rate_hz=400.0).bus_config()))
    assert exc.value.suggested_rate == expected == 196 and "196 Hz" in str(exc.value)
    with pytest.warns(BusLoadWarning, match="> 70 %"):
        CanNetwork(CanConfig(rate_hz=250.0)).close()
    with pytest.raises(ConfigError, match="multiple of the master step"):
        CanNetwork(CanConfig(), step_ns=3 * MS)


@pytest.mark.parametrize("with_faults", [False, True], ids=["clean", "faults"])
def test_the_virtual_bus_transport_gives_the_same_frames_and_results(with_faults, tmp_path, monkeypatch):
    """Frames handed over directly and frames through python-can's virtual bus: the same
    log (every timestamp, identifier and byte), the same results, the same statistics;
    with delayed, corrupted and dropped frames too. The log files are byte-identical."""
    from can_bus.faults import parse_faults

    faults = parse_faults([{"kind": "delay", "ids": [0x181, 0x207], "delay_us": 700, "start_s": 0.1, "every": 3},
                           {"kind": "corrupt", "ids": [0x202], "start_s": 0.15, "every": 4},
                           {"kind": "drop", "ids": [0x188], "start_s": 0.2, "every": 5}]) if with_faults else ()

    def gait(t_ns, received):
        s = received["robot.ref.s"]
        return [4.0] * 6 + [0.1 * math.sin(10 * s)] * 6 + [0.3 if t_ns > 100 * MS else 0.0] * 3

    out, crossed = {}, []
    through = CanNetwork._through_virtual_bus

    def spy(self, bus, msg, src):
        crossed.append(msg.arbitration_id)
        return through(self, bus, msg, src)

    monkeypatch.setattr(CanNetwork, "_through_virtual_bus", spy)
    for transport in ("direct", "virtual"):
        m, net = assemble(DEFAULT_NODES, gait, transport=transport, faults=faults, seed=1)
        data = m.run(300 * MS).data
        out[transport] = (data, frames(net), net.stats(), net.write_log(tmp_path / f"{transport}.log").read_bytes())
        m.close()
        assert len(crossed) == (len(net.log) if transport == "virtual" else 0)
    (a, la, sa, fa), (b, lb, sb, fb) = out["direct"], out["virtual"]
    assert a.keys() == b.keys() and all(a[k].tobytes() == b[k].tobytes() for k in a)
    assert la == lb and sa == sb and fa == fb
    assert len(la) > 800
    if with_faults:
        assert sa["faults"]["corrupted_frames"] > 0 and sa["lost_frames"] > 0


def test_an_unknown_transport_is_refused():
    with pytest.raises(ConfigError, match="transport 'tcp': one of direct, virtual"):
        CanNetwork(CanConfig(transport="tcp"))
