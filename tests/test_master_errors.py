"""Failures mid-run: clear errors naming component, time, variable and inputs, and the
results up to the failure kept on disk (CSV and HDF5)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from master_helpers import DRIVE, SpringLoad

from cosim.master import (
    ComponentError,
    CosimError,
    FMUComponent,
    HostController,
    Master,
    NonFiniteOutputError,
    read_results,
)

LOOP = ["drive.w_out -> load.w_drive", "load.tau -> drive.tau_load"]
HALF = 500_000_000


def _status(out):
    return json.loads((out / "status.json").read_text())


@pytest.mark.parametrize("order", ["jacobi", "gauss-seidel"])
def test_python_component_raising_mid_run(tmp_path, order) -> None:
    m = Master([FMUComponent("drive", DRIVE), SpringLoad(fail_at_ns=HALF)], LOOP, order=order,
               fixed_inputs={"drive.w_ref": 10.0})
    with m, pytest.raises(ComponentError) as e:
        m.run(1_000_000_000, out_dir=tmp_path)
    err = e.value
    msg = str(err)
    assert err.component == "load" and err.time_s == 0.5
    assert "component 'load' failed in the step from t = 0.5 s to 0.501 s" in msg
    assert "RuntimeError: the load model failed on purpose" in msg
    w = err.inputs["w_drive"]
    assert w > 5.0 and f"w_drive = {w:.9g} [rad/s]" in msg
    assert f"Results up to t = 0.5 s were kept in {tmp_path}" in msg
    for source in (tmp_path, tmp_path / "results.csv"):
        r = read_results(source)
        assert r["time_ns"][-1] == HALF and len(r["time_ns"]) == 501
        assert r["time_ns"].tolist() == list(range(0, HALF + 1, 1_000_000))
        assert r["load.w_drive"][-1] == w  # the failing step's row shows what the load was given
    # the rows before the failure are those of a run that did not fail
    with Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP, order=order,
                fixed_inputs={"drive.w_ref": 10.0}) as ok:
        good = ok.run(HALF - 1_000_000)
    assert read_results(tmp_path)["drive.w_out"][:-1].tobytes() == good.data["drive.w_out"].tobytes()
    st = _status(tmp_path)
    assert st["status"] == "failed" and st["component"] == "load" and "on purpose" in st["error"]


def test_gauss_seidel_row_marks_inputs_never_applied(tmp_path) -> None:
    """The load fails first in the order, so the drive was never given its inputs."""
    m = Master([FMUComponent("drive", DRIVE), SpringLoad(fail_at_ns=HALF)], LOOP, order="gauss-seidel",
               gauss_seidel_order=["load", "drive"], fixed_inputs={"drive.w_ref": 10.0})
    with m, pytest.raises(ComponentError):
        m.run(1_000_000_000, out_dir=tmp_path)
    r = read_results(tmp_path)
    assert np.isnan(r["drive.tau_load"][-1]) and np.isnan(r["drive.w_ref"][-1])
    assert np.isfinite(r["load.w_drive"][-1]) and np.isfinite(r["drive.w_out"][-1])


def test_nan_output_names_component_and_variable(tmp_path) -> None:
    m = Master([FMUComponent("drive", DRIVE), SpringLoad(nan_at_ns=HALF)], LOOP,
               fixed_inputs={"drive.w_ref": 10.0})
    with m, pytest.raises(NonFiniteOutputError) as e:
        m.run(1_000_000_000, out_dir=tmp_path)
    assert e.value.component == "load" and e.value.variable == "tau"
    assert "component 'load' output 'tau' is nan after the step from t = 0.499 s to 0.5 s" in str(e.value)
    r = read_results(tmp_path)
    assert r["time_ns"][-1] == 499_000_000 and np.all(np.isfinite(r["load.tau"]))


def test_fmu_diverging_with_a_huge_solver_step(tmp_path) -> None:
    """One RK4 substep of 5 ms on a 1 kHz current loop: the FMU diverges and says so."""
    drive = FMUComponent("drive", DRIVE, {"solver_max_step": 1.0})
    m = Master([drive], step_ns=5_000_000, fixed_inputs={"drive.w_ref": 10.0})
    with m, pytest.raises(ComponentError) as e:
        m.run(2_000_000_000, out_dir=tmp_path)
    err, msg = e.value, str(e.value)
    assert err.component == "drive" and 0.1 < err.time_s < 2.0
    assert f"component 'drive' failed in the step from t = {err.time_s:.9g} s" in msg
    assert "fmi2DoStep failed with status 3 (error)" in msg
    assert "the model diverged" in msg                       # the FMU's own log line
    assert "inputs given: w_ref = 10 [rad/s], tau_load = 0 [N.m]" in msg
    r = read_results(tmp_path / "results.csv")
    assert r["time_s"][-1] == pytest.approx(err.time_s) and len(r["time_s"]) > 20
    assert _status(tmp_path)["status"] == "failed"


def test_each_fmu_instance_keeps_its_own_log() -> None:
    bad, good = FMUComponent("bad", DRIVE, {"solver_max_step": 1.0}), FMUComponent("good", DRIVE)
    m = Master([good, bad], step_ns=5_000_000, fixed_inputs={"bad.w_ref": 10.0, "good.w_ref": 10.0})
    with m, pytest.raises(ComponentError) as e:
        m.run(2_000_000_000)
    assert e.value.component == "bad"
    assert any("diverged" in msg for _, _, msg in bad.log)
    assert not any(status >= 3 for status, _, _ in good.log)


def test_nan_input_from_the_host_makes_the_fmu_fail(tmp_path) -> None:
    def host(t_ns, outputs):
        return {"drive.w_ref": 10.0 if t_ns < HALF else float("nan")}
    m = Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP,
               host=HostController(host, ["drive.w_ref"]))
    with m, pytest.raises(CosimError) as e:
        m.run(1_000_000_000, out_dir=tmp_path)
    msg = str(e.value)
    assert e.value.component == "drive" and e.value.time_s == 0.5
    assert "w_ref = nan [rad/s]" in msg and "input 'w_ref' is nan, set by the host controller" in msg
    r = read_results(tmp_path)
    assert r["time_ns"][-1] == HALF and np.isnan(r["drive.w_ref"][-1]) and np.isfinite(r["drive.w_out"][-1])


def test_host_raising_is_reported_as_the_host(tmp_path) -> None:
    def host(t_ns, outputs):
        if t_ns >= 20_000_000:
            raise ValueError("gait table ran out")
        return {"drive.w_ref": 1.0}
    m = Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP,
               host=HostController(host, ["drive.w_ref"]))
    with m, pytest.raises(ComponentError, match=r"host controller raised ValueError at t = 0.02 s: gait table"):
        m.run(100_000_000, out_dir=tmp_path)
    assert read_results(tmp_path)["time_ns"][-1] == 19_000_000


def test_failure_in_initialization_names_the_component() -> None:
    drive = FMUComponent("drive", DRIVE, {"solver_max_step": 1e-4})
    drive.parameters["solver_max_step"] = -1.0  # bypass the check: the FMU itself must refuse
    m = Master([drive, SpringLoad()], LOOP)
    with m, pytest.raises(ComponentError,
                          match="(?s)component 'drive': initialization failed.*solver_max_step must be a positive"):
        m.run(10_000_000)
