"""SDO parameter writes that reach the actuator FMUs mid-run, and their validation."""
from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import numpy as np
import pytest

from can_bus import sdo
from can_bus.cia402 import DriveNode
from can_bus.dbc import build_database
from can_bus.drives import drives
from can_bus.od import ABORT_READ_ONLY
from can_bus.parameters import PARAMETERS, SdoSpecError, parse_sdo_writes
from cosim import scenario as S
from cosim.assembly import build
from cosim.master import Master

BASE = tomllib.loads((S.SCENARIO_DIR / "vertical_acrylic.toml").read_text())
T_WRITE = 0.3


def _run(writes: list[dict], duration: float = 0.6):
    doc = copy.deepcopy(BASE)
    doc["scenario"]["duration_s"] = duration
    doc["can"] = {"enabled": True, "sdo": writes}
    asm = build(S.parse(doc, Path("sdo.toml")))
    m = Master(asm.components, asm.connections, step_ns=asm.scenario.step_ns, order="gauss-seidel",
               gauss_seidel_order=asm.order, fixed_inputs=asm.fixed_inputs, host=asm.host)
    with m:
        res = m.run(int(duration * 1e9), record=["drive_M1L.tau_out", "drive_M1L.saturated", "robot.ref.v"])
        fmu = {f.name: f for f in asm.fmus}
        after = {"tau_max": fmu["drive_M1L"].get_reals(["tau_max", "i_max", "K_p_vel", "w_vel"]),
                 "od": {p.fmu_var: asm.can.links[0].node.od.read(p.index, p.sub) for p in PARAMETERS[
                     asm.can.links[0].drive.kind] if p.fmu_var}}
    return asm, res.data, after


def test_torque_limit_written_by_sdo_limits_the_drive_from_then_on() -> None:
    asm, d, after = _run([{"at_s": T_WRITE, "drive": "M?[LR]", "index": 0x6072, "value": 0.02}])
    t = d["time_s"]
    before, later = (t > 0.15) & (t < T_WRITE), t > T_WRITE + 0.02
    assert np.max(np.abs(d["drive_M1L.tau_out"][before])) > 0.05        # climbing needs more ...
    assert np.max(np.abs(d["drive_M1L.tau_out"][later])) <= 0.02 * 1.05  # ... than the new limit gives
    assert np.max(d["drive_M1L.saturated"][later]) > 0.5
    tau_max, i_max, _kp, _w = after["tau_max"]
    assert tau_max == pytest.approx(0.02, rel=1e-6)                     # REAL32 on the wire
    # the FMU recomputed its current limit, and the dictionary shows the FMU's values
    assert i_max == pytest.approx(2.857 * 0.02, rel=2e-3)
    assert after["od"]["tau_max"] == tau_max and after["od"]["i_max"] == i_max
    st = asm.can.stats()
    assert [w["drive"] for w in st["parameter_writes"]] == [f"drive_M{i}{s}" for i in (1, 2, 3) for s in "LR"]
    assert all(w["status"] == "ok" and w["answered_s"] > T_WRITE for w in st["sdo_writes"])


def test_crossover_write_rescales_the_calculated_gains() -> None:
    _asm, _d, before = _run([], duration=0.05)
    _asm, _d, after = _run([{"at_s": 0.02, "drive": "M1L", "index": 0x2003, "sub": 1, "value": 100.0}], 0.05)
    _t, _i, kp0, w0 = before["tau_max"]
    _t, _i, kp1, w1 = after["tau_max"]
    assert w1 == pytest.approx(100.0, rel=1e-6)
    assert kp1 / kp0 == pytest.approx(w1 / w0, rel=1e-9)   # K_p_vel = J_out w_vel / (k_t ratio)
    assert after["od"]["K_p_vel"] == kp1


def test_read_only_parameter_write_is_aborted_and_reported() -> None:
    asm, _d, after = _run([{"at_s": 0.02, "drive": "M1L", "index": 0x60F9, "sub": 1, "value": 1.0}], 0.05)
    res = asm.can.stats()["sdo_writes"]
    assert res[0]["status"] == f"abort 0x{ABORT_READ_ONLY:08X}" and asm.can.stats()["parameter_writes"] == []
    assert after["od"]["K_p_vel"] != 1.0


def test_drive_node_refuses_bad_parameter_values() -> None:
    node = DriveNode(next(d for d in drives() if d.name == "M1L"), build_database())
    for value in (-0.5, 0.0):
        resp = sdo.parse_response(sdo.serve(node.od, sdo.download_request(0x6072, 0, value)))
        assert not resp.ok and resp.abort_code == 0x06090030
    assert node.od.read(0x6072) == 1.0


@pytest.mark.parametrize("table, message", [
    ({"at_s": 0.1, "drive": "M9L", "index": 0x6072, "value": 0.5}, "no drive 'M9L' on this network"),
    ({"at_s": 0.1, "drive": "M1L", "index": 0x6073, "sub": 3, "value": 0.5},
     "has no parameter 0x6073:3; its parameters: 0x6072:0 Max torque"),
    ({"at_s": 0.1, "drive": "M1L", "idx": 0x6072, "value": 0.5}, "idx: unknown key (did you mean 'index'?)"),
    ({"at_s": -1, "drive": "M1L", "index": 0x6072, "value": 0.5}, "at_s = -1 is outside the allowed range [0, inf) s"),
])
def test_bad_sdo_tables_are_rejected_with_the_reason(table: dict, message: str) -> None:
    doc = copy.deepcopy(BASE)
    doc["can"] = {"enabled": True, "sdo": [table]}
    with pytest.raises(S.ScenarioError, match="sdo") as info:
        build(S.parse(doc, Path("x.toml")))
    assert message in str(info.value)


def test_sdo_writes_need_the_bus() -> None:
    doc = copy.deepcopy(BASE)
    doc["can"] = {"enabled": False, "sdo": [{"at_s": 0.1, "drive": "M1L", "index": 0x6072, "value": 0.5}]}
    with pytest.raises(S.ScenarioError, match="set \\[can\\] enabled = true"):
        S.parse(doc, Path("x.toml"))


def test_parse_sdo_writes_converts_to_ns() -> None:
    (w,) = parse_sdo_writes([{"at_s": 0.25, "drive": "M1L", "index": 0x6072, "value": 1}])
    assert (w.t_ns, w.index, w.sub, w.value) == (250_000_000, 0x6072, 0, 1.0)
    with pytest.raises(SdoSpecError, match="value must be a number, got 'high'"):
        parse_sdo_writes([{"at_s": 0.25, "drive": "M1L", "index": 0x6072, "value": "high"}])
