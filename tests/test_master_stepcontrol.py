"""Step-size control by step doubling with rollback: agrees with a fine fixed step, takes
fewer steps, and keeps to integer, quantized, sensible step sizes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from master_helpers import DRIVE, SpringLoad

from cosim.master import ConfigurationError, FMUComponent, HostController, Master, StepControl

LOOP = ["drive.w_out -> load.w_drive", "load.tau -> drive.tau_load"]
STOP = 400_000_000
Q = 25_000  # quantum: every communication point of the controlled run is on the fine grid


def _host(t_ns, outputs):
    return {"drive.w_ref": 10.0 if t_ns < 200_000_000 else -5.0}


def _run(step_ns=1_000_000, control=None, order="jacobi"):
    m = Master([FMUComponent("drive", DRIVE), SpringLoad(substep_ns=Q)], LOOP, step_ns=step_ns, order=order,
               host=HostController(_host, ["drive.w_ref"], period_ns=100_000_000), step_control=control)
    with m:
        return m.run(STOP)


def _control(tol):
    return StepControl(h_min_ns=2 * Q, h_max_ns=20_000_000, quantum_ns=Q, rtol=tol, atol=tol,
                       outputs=["drive.w_out", "load.tau"])


@pytest.fixture(scope="module")
def fine():
    return _run(step_ns=Q)


def _deviation(r, fine, tol):
    """Largest |controlled - fine| in units of the tolerance, on the controlled outputs."""
    idx = np.searchsorted(fine.data["time_ns"], r.data["time_ns"])
    assert np.array_equal(fine.data["time_ns"][idx], r.data["time_ns"])
    dev = 0.0
    for n in ("drive.w_out", "load.tau"):
        ref = fine.data[n][idx]
        dev = max(dev, float(np.max(np.abs(r.data[n] - ref) / (tol + tol * np.abs(ref)))))
    return dev


def test_controlled_run_matches_a_fine_fixed_step_with_fewer_steps(fine) -> None:
    coarse_tol, tight_tol = 1e-2, 1e-3
    loose, tight = _run(control=_control(coarse_tol)), _run(control=_control(tight_tol))
    # The tolerance bounds the local error of each step; over the run it accumulates to
    # a few tolerance units, and tightening it 10x brings the result ~10x closer.
    dev_loose, dev_tight = _deviation(loose, fine, coarse_tol), _deviation(tight, fine, tight_tol)
    assert dev_loose < 10 and dev_tight < 10, (dev_loose, dev_tight)
    abs_loose = np.max(np.abs(loose.data["drive.w_out"] - fine.data["drive.w_out"][
        np.searchsorted(fine.data["time_ns"], loose.data["time_ns"])]))
    abs_tight = np.max(np.abs(tight.data["drive.w_out"] - fine.data["drive.w_out"][
        np.searchsorted(fine.data["time_ns"], tight.data["time_ns"])]))
    assert abs_tight < abs_loose / 3
    # every component step counts, rejected and doubled ones included
    assert tight.component_steps < fine.component_steps / 5
    assert loose.component_steps < tight.component_steps
    assert tight.rejected_steps > 0  # the speed reversal at 0.2 s forces a shorter step
    h = np.diff(tight.data["time_ns"])
    assert h.max() > 50 * h.min() and h.max() > 2_000_000  # short in transients, long when settled
    assert np.all(h % Q == 0)
    assert 200_000_000 in tight.data["time_ns"]  # steps stop at host-controller calls


def test_controlled_runs_are_bit_identical() -> None:
    a = _run(control=_control(1e-2), order="gauss-seidel")
    b = _run(control=_control(1e-2), order="gauss-seidel")
    assert a.data["time_ns"].tobytes() == b.data["time_ns"].tobytes()
    assert a.data["drive.w_out"].tobytes() == b.data["drive.w_out"].tobytes()


def test_step_arithmetic() -> None:
    sc = StepControl(h_min_ns=2_000, h_max_ns=1_000_000, quantum_ns=1_000)
    sc.validate({"a.y": 0}, 1_000_000)
    assert sc.first_step_ns == 1_000_000 and sc.h_start_ns is None
    assert sc.fit(100_000, 50_000) == 50_000           # the rest fits: take it
    assert sc.fit(100_000, 150_000) == 76_000          # between 1 and 2 steps: two near halves
    assert sc.fit(100_000, 101_000) == 52_000
    assert sc.fit(100_000, 500_000) == 100_000
    assert sc.next_step(100_000, 100_000, 0.0, True) == 200_000            # grow at most 2x
    assert sc.next_step(100_000, 100_000, 4.0, False) == 44_000            # 0.9 / sqrt(4), quantized
    assert sc.next_step(100_000, 100_000, float("inf"), False) == 20_000   # a failed step: shrink 5x
    assert sc.next_step(10_000, 400_000, 0.01, True) == 400_000            # a fitted short step keeps the plan
    assert sc.next_step(2_000, 2_000, 100.0, False) == 2_000               # never below h_min


def test_step_control_settings_are_validated() -> None:
    comps = [FMUComponent("drive", DRIVE), SpringLoad()]
    with pytest.raises(ConfigurationError) as e:
        Master(comps, LOOP, step_control=StepControl(h_min_ns=3_000, h_max_ns=1_000, quantum_ns=1_000,
                                                     outputs=["drive.w_ot"]))
    msg = str(e.value)
    assert "h_min_ns 3000 > h_max_ns 1000" in msg
    assert "h_min_ns 3000 is not a multiple of 2 * quantum_ns" in msg
    assert "unknown output 'drive.w_ot' (did you mean 'drive.w_out'" in msg
    comps[0].close()


def _fixed_step_fmu(tmp_path) -> Path:
    """The drive FMU as one that cannot handle a variable communication step size."""
    import zipfile
    from pathlib import Path

    out = Path(tmp_path) / "FixedStepDrive.fmu"
    with zipfile.ZipFile(DRIVE) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'canHandleVariableCommunicationStepSize="true"',
                                    b'canHandleVariableCommunicationStepSize="false"')
                assert b'canHandleVariableCommunicationStepSize="false"' in data
            dst.writestr(item, data)
    return out


def test_an_fmu_without_variable_steps_gets_no_step_control_and_no_short_last_step(tmp_path) -> None:
    fmu = _fixed_step_fmu(tmp_path)
    comps = lambda: [FMUComponent("drive", fmu), SpringLoad(substep_ns=Q)]  # noqa: E731
    with pytest.raises(ConfigurationError, match=r"step control varies the communication step, which drive cannot "
                                                 r"take \(canHandleVariableCommunicationStepSize=\"false\"\)"):
        Master(comps(), LOOP, step_ns=1_000_000, step_control=_control(1e-3))
    m = Master(comps(), LOOP, step_ns=1_000_000)
    with m, pytest.raises(ConfigurationError, match=r"stop time 0\.0105 s is not on the communication grid of 0\.001 s "
                                                    r"from 0 s, and drive cannot take the shorter last step .* stop at "
                                                    r"0\.01 s or 0\.011 s"):
        m.run(10_500_000)
    m = Master(comps(), LOOP, step_ns=1_000_000)
    with m:
        r = m.run(20_000_000)                    # on the grid: every step the full 1 ms
    assert r.data["time_ns"][-1] == 20_000_000 and np.all(np.diff(r.data["time_ns"]) == 1_000_000)
    m = Master([FMUComponent("drive", DRIVE), SpringLoad(substep_ns=Q)], LOOP, step_ns=1_000_000)
    with m:                                      # an FMU that can: the short last step as before
        assert m.run(10_500_000).data["time_ns"][-1] == 10_500_000
