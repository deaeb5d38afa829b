"""FMUComponent: same bits as a plain FMPy loop, parameters, ports and units, rollback."""
from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description
from master_helpers import DRIVE, ROLL, SEA, Plain, SpringLoad, input_profile

from cosim.master import ConfigurationError, FMUComponent, HostController, Master

H = 1_000_000
N = 300


def _component_run(c: FMUComponent, inputs: np.ndarray, h_ns: int) -> np.ndarray:
    c.setup(0)
    out = [c.get_outputs().copy()]
    for k, u in enumerate(inputs):
        c.set_inputs(u)
        c.step(k * h_ns, h_ns)
        out.append(c.get_outputs().copy())
    c.terminate()
    return np.array(out)


@pytest.mark.parametrize("fmu", [DRIVE, SEA, ROLL], ids=lambda p: p.stem)
def test_component_gives_the_bits_of_a_plain_fmpy_loop(fmu, tmp_path) -> None:
    c = FMUComponent("x", fmu)
    inputs = input_profile(N, len(c.inputs), H)
    ours = _component_run(c, inputs, H)
    plain = Plain(fmu, tmp_path)
    ref = plain.run(inputs, H)
    plain.close()
    c.close()
    assert ours.shape == ref.shape == (N + 1, len(c.outputs))
    assert np.any(np.abs(ref[-1]) > 1e-6), "the profile should move the actuator"
    assert ours.tobytes() == ref.tobytes()


def test_master_with_a_host_gives_the_bits_of_a_plain_loop(tmp_path) -> None:
    """Through the master (host-driven inputs, recording) the outputs are still the plain loop's."""
    inputs = input_profile(N, 2, H)
    plain = Plain(DRIVE, tmp_path)
    ref = plain.run(inputs, H)
    plain.close()

    def host(t_ns, outputs):
        return inputs[t_ns // H]

    with Master([FMUComponent("drive", DRIVE)], step_ns=H,
                host=HostController(host, ["drive.w_ref", "drive.tau_load"])) as m:
        r = m.run(N * H)
    got = np.stack([r.data[f"drive.{p}"] for p in ("tau_out", "w_out", "v_track", "i", "saturated")], axis=1)
    assert got.tobytes() == ref.tobytes()
    # the recorded inputs are the ones applied over each step
    assert np.array_equal(r.data["drive.w_ref"][:-1], inputs[:, 0])


def test_ports_and_units_come_from_the_model_description() -> None:
    c = FMUComponent("drive", DRIVE)
    md = read_model_description(str(DRIVE))
    units = {v.name: v.unit for v in md.modelVariables}
    assert [p.name for p in c.inputs] == ["w_ref", "tau_load"]
    assert [p.name for p in c.outputs] == ["tau_out", "w_out", "v_track", "i", "saturated"]
    assert all(p.unit == units[p.name] for p in c.inputs + c.outputs)
    assert c.inputs[1].unit == "N.m" and c.outputs[2].unit == "m/s"
    assert c.guid == md.guid and c.describe()["guid"] == md.guid
    c.close()


def test_unknown_parameter_is_rejected_with_a_did_you_mean() -> None:
    with pytest.raises(ConfigurationError) as e:
        FMUComponent("drive", DRIVE, {"solver_max_stp": 1e-4})
    assert "unknown parameter 'solver_max_stp'" in str(e.value)
    assert "did you mean 'solver_max_step'" in str(e.value)


def test_inputs_and_calculated_parameters_are_not_parameters() -> None:
    with pytest.raises(ConfigurationError) as e:
        FMUComponent("drive", DRIVE, {"w_ref": 1.0, "K_p_vel": 2.0, "tau_max": "big"})
    msg = str(e.value)
    assert "3 problems" in msg
    assert "'w_ref' is not a parameter but input" in msg
    assert "'K_p_vel' is not a parameter but calculatedParameter" in msg
    assert "parameter 'tau_max': expected a number" in msg


def test_parameters_are_applied_before_initialization(tmp_path) -> None:
    """A lower torque limit caps the drive torque; a Boolean parameter is accepted too."""
    def peak(params):
        with Master([FMUComponent("drive", DRIVE, params)], step_ns=H,
                    fixed_inputs={"drive.w_ref": 50.0, "drive.tau_load": 0.2}) as m:
            return np.max(m.run(200 * H).data["drive.tau_out"])
    assert peak({}) > 0.9
    assert peak({"tau_max": 0.4}) < 0.41
    sea = FMUComponent("sea", SEA, {"positionControl": True, "c_spring": 4.0})
    assert sea.parameters == {"positionControl": True, "c_spring": 4.0}
    sea.setup(0)
    assert sea.slave.getBoolean([0]) == [1]
    sea.terminate()
    sea.close()


def test_get_set_state_rolls_back_to_the_same_bits() -> None:
    c = FMUComponent("drive", DRIVE)
    inputs = input_profile(2 * N, 2, H)
    c.setup(0)
    for k in range(N):
        c.set_inputs(inputs[k])
        c.step(k * H, H)
    state = c.get_state()

    def tail():
        out = []
        for k in range(N, 2 * N):
            c.set_inputs(inputs[k])
            c.step(k * H, H)
            out.append(c.get_outputs().copy())
        return np.array(out)
    first = tail()
    c.set_state(state)
    second = tail()
    assert first.tobytes() == second.tobytes()
    assert c.get_state(reuse=state) is state  # FMI: an earlier state is overwritten in place
    c.free_state(state)
    c.terminate()
    c.close()


def test_master_state_rollback_is_bit_identical() -> None:
    """Snapshot a coupled FMU + Python run, continue, restore, continue again: same bits."""
    comps = [FMUComponent("drive", DRIVE), SpringLoad()]
    m = Master(comps, ["drive.w_out -> load.w_drive", "load.tau -> drive.tau_load"],
               fixed_inputs={"drive.w_ref": 10.0})
    m.initialize(0)
    m.advance(100 * H)
    snap = m.get_state()
    m.advance(250 * H)
    first = m.outputs["drive"].copy(), m.outputs["load"].copy()
    m.set_state(snap)
    assert m.time_ns == 100 * H
    m.advance(250 * H)
    second = m.outputs["drive"].copy(), m.outputs["load"].copy()
    assert first[0].tobytes() == second[0].tobytes() and first[1].tobytes() == second[1].tobytes()
    assert abs(first[0][1]) > 1.0
    m.free_state(snap)
    m.terminate()
    m.close()


def test_a_second_setup_restarts_from_scratch() -> None:
    c = FMUComponent("drive", DRIVE)
    inputs = input_profile(50, 2, H)
    a = _component_run(c, inputs, H)
    b = _component_run(c, inputs, H)
    c.close()
    assert a.tobytes() == b.tobytes()
