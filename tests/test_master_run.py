"""The stepping loop: determinism, Jacobi vs Gauss-Seidel convergence, integer time, the
host controller, progress, and the result files."""
from __future__ import annotations

import json

import numpy as np
import pytest
from master_helpers import DRIVE, SpringLoad

from cosim.master import (
    ConfigurationError,
    FMUComponent,
    HostController,
    Master,
    read_results,
    read_units,
    seconds_to_ns,
)

LOOP = ["drive.w_out -> load.w_drive", "load.tau -> drive.tau_load"]


def coupled(order: str = "jacobi", step_ns: int = 1_000_000, **kw) -> Master:
    return Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP, step_ns=step_ns, order=order,
                  fixed_inputs={"drive.w_ref": 10.0}, **kw)


def run(order="jacobi", step_ns=1_000_000, stop_ns=300_000_000, **kw):
    with coupled(order, step_ns) as m:
        return m.run(stop_ns, **kw)


def test_repeated_runs_are_bit_identical(tmp_path) -> None:
    for order in ("jacobi", "gauss-seidel"):
        a = run(order, out_dir=tmp_path / f"{order}-a")
        b = run(order, out_dir=tmp_path / f"{order}-b")
        assert a.columns == b.columns
        for name in a.columns:
            assert a.data[name].tobytes() == b.data[name].tobytes(), name
        assert (tmp_path / f"{order}-a" / "results.csv").read_bytes() == \
               (tmp_path / f"{order}-b" / "results.csv").read_bytes()
    # and the same master object run twice (components re-set-up) repeats itself too
    with coupled() as m:
        first = m.run(100_000_000).data["drive.w_out"]
        second = m.run(100_000_000).data["drive.w_out"]
    assert first.tobytes() == second.tobytes()


def test_time_is_an_integer_grid() -> None:
    r = run(step_ns=3_000_000, stop_ns=100_000_000)
    t = r.data["time_ns"]
    assert t.dtype == np.int64
    assert t[:-1].tolist() == list(range(0, 100_000_000, 3_000_000))
    assert t[-1] == 100_000_000  # a shorter last step lands exactly on the stop time
    assert r.steps == 34 and r.time_ns == 100_000_000
    assert seconds_to_ns(0.1) == 100_000_000 and seconds_to_ns("1e-3") == 1_000_000


def _sampled(r, names, grid_ns):
    sel = r.data["time_ns"] % grid_ns == 0
    return np.stack([r.data[n][sel] for n in names])


def test_jacobi_and_gauss_seidel_converge_to_the_same_result() -> None:
    names = ["drive.w_out", "load.tau"]
    grid = 8_000_000
    gaps = []
    for h in (8_000_000, 4_000_000, 2_000_000, 1_000_000, 500_000):
        j = _sampled(run("jacobi", h), names, grid)
        g = _sampled(run("gauss-seidel", h), names, grid)
        gaps.append(np.max(np.abs(j - g)))
    assert all(b < 0.75 * a for a, b in zip(gaps, gaps[1:])), gaps  # falls with every halving
    assert gaps[-1] < gaps[0] / 10                                  # first order: ~16x over 16x
    assert gaps[0] > 0.1                                            # the orders do differ at large h


def test_each_order_feeds_the_outputs_it_promises() -> None:
    """Row k holds the outputs at t_k and the inputs applied over [t_k, t_k+1)."""
    def with_order(order, seq=None):
        m = Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP, order=order,
                   gauss_seidel_order=seq, fixed_inputs={"drive.w_ref": 10.0})
        with m:
            return m.run(50_000_000).data
    j = with_order("jacobi")
    assert np.array_equal(j["drive.tau_load"], j["load.tau"])          # previous outputs
    assert np.array_equal(j["load.w_drive"], j["drive.w_out"])
    dl = with_order("gauss-seidel", ["drive", "load"])
    assert np.array_equal(dl["drive.tau_load"], dl["load.tau"])        # drive first: old load torque
    assert np.array_equal(dl["load.w_drive"][:-1], dl["drive.w_out"][1:])  # load sees the fresh speed
    ld = with_order("gauss-seidel", ["load", "drive"])
    assert np.array_equal(ld["load.w_drive"], ld["drive.w_out"])
    assert np.array_equal(ld["drive.tau_load"][:-1], ld["load.tau"][1:])
    assert not np.array_equal(dl["load.tau"], ld["load.tau"])


def test_host_controller_runs_at_its_period_and_sees_outputs() -> None:
    calls = []

    def host(t_ns, outputs):
        calls.append((t_ns, outputs["drive.w_out"], outputs["drive"][1]))
        return {"drive.w_ref": 5.0 if t_ns < 100_000_000 else 12.0}

    m = Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP,
               host=HostController(host, ["drive.w_ref"], period_ns=10_000_000))
    with m:
        r = m.run(200_000_000)
    assert [c[0] for c in calls] == list(range(0, 200_000_000, 10_000_000))
    assert all(a == b for _, a, b in calls)
    w_ref = r.data["drive.w_ref"]
    assert np.all(w_ref[r.data["time_ns"] < 100_000_000] == 5.0) and w_ref[-2] == 12.0
    assert r.data["drive.w_out"][-1] > 11.0
    assert "drive.w_ref" not in r.unconnected_inputs


def test_host_setting_an_undeclared_input_is_an_error() -> None:
    m = Master([FMUComponent("drive", DRIVE), SpringLoad()], LOOP,
               host=HostController(lambda t, y: {"drive.w_rf": 1.0}, ["drive.w_ref"]))
    with m, pytest.raises(ConfigurationError, match="not in its declared inputs.*did you mean 'drive.w_ref'"):
        m.run(10_000_000)


def test_progress_callback_covers_the_run() -> None:
    seen = []
    run(stop_ns=100_000_000, progress=lambda t, stop: seen.append((t, stop)), progress_interval_ns=10_000_000)
    assert seen == [(t, 100_000_000) for t in range(10_000_000, 100_000_001, 10_000_000)]
    seen.clear()
    run(stop_ns=95_000_000, progress=lambda t, stop: seen.append(t), progress_interval_ns=10_000_000)
    assert seen[-2:] == [90_000_000, 95_000_000]  # the end is always reported


def test_result_files(tmp_path) -> None:
    out = tmp_path / "run"
    r = run(stop_ns=50_000_000, out_dir=out, config={"scenario": "unit-test", "mu": 0.7})
    head = (out / "results.csv").read_text().splitlines()[0]     # the header first: no reader needs options
    header = head.split(",")
    assert header[0] == "time_s [s]" and [h.split(" [")[0] for h in header[1:]] == r.columns
    assert header[1] == "drive.tau_out [N.m]"
    assert r.columns[:2] == ["drive.tau_out", "drive.w_out"] and "load.w_drive" in r.columns
    h5, csv = read_results(out), read_results(out / "results.csv")
    assert set(h5) == set(csv) == {"time_ns", "time_s", *r.columns}
    for k in h5:  # the CSV round-trips to the same bits
        assert h5[k].tobytes() == csv[k].tobytes(), k
    assert read_units(out)["drive.tau_load"] == "N.m" == read_units(out / "results.csv")["drive.tau_load"]
    import h5py
    with h5py.File(out / "results.h5", "r") as f:   # what another tool sees
        assert f["values"].shape == (51, len(r.columns)) and f["time_s"].attrs["unit"] == "s"
        assert list(f["values"].attrs["units"].astype(str))[:2] == ["N.m", "rad/s"]
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["scenario"] == {"scenario": "unit-test", "mu": 0.7}
    assert cfg["master"]["connections"] == LOOP and cfg["master"]["step_ns"] == 1_000_000
    assert cfg["master"]["unconnected_inputs"] == ["drive.w_ref"]  # held at its fixed value
    ver = json.loads((out / "versions.json").read_text())
    assert {"python", "numpy", "fmpy", "casadi"} <= set(ver)
    assert ver["components"]["drive"]["guid"].startswith("{")
    assert ver["components"]["load"]["kind"] == "python"
    status = json.loads((out / "status.json").read_text())
    assert status["status"] == "completed" and status["rows"] == 51 and status["steps"] == 50


def test_recording_a_selection_and_decimating(tmp_path) -> None:
    r = run(stop_ns=20_000_000, record=["load.tau", "drive.w_out", "drive.tau_load"], record_every=5,
            out_dir=tmp_path, csv=False)
    assert r.columns == ["load.tau", "drive.w_out", "drive.tau_load"]  # outputs first, then inputs
    assert r.data["time_ns"].tolist() == [0, 5_000_000, 10_000_000, 15_000_000, 20_000_000]
    assert not (tmp_path / "results.csv").exists() and (tmp_path / "results.h5").exists()
    assert np.array_equal(r.data["drive.tau_load"][:-1], r.data["load.tau"][:-1])
    with pytest.raises(ConfigurationError, match="did you mean 'load.tau'"):
        run(stop_ns=1_000_000, record=["load.tao"])


def test_tqdm_bar_only_when_asked(capsys) -> None:
    run(stop_ns=20_000_000)
    assert capsys.readouterr().err == ""
    run(stop_ns=20_000_000, tqdm=True)
    err = capsys.readouterr().err
    assert "100%" in err and "0.020/0.020 s" in err


def test_csv_can_be_thinner_than_the_h5(tmp_path) -> None:
    r = run(stop_ns=45_000_000, out_dir=tmp_path, csv_every=10)
    csv, h5 = read_results(tmp_path / "results.csv"), read_results(tmp_path / "results.h5")
    assert len(h5["time_ns"]) == 46 and np.array_equal(h5["drive.w_out"], r.data["drive.w_out"])
    assert csv["time_ns"].tolist() == [0, 10_000_000, 20_000_000, 30_000_000, 40_000_000, 45_000_000]
    assert csv["drive.w_out"].tobytes() == h5["drive.w_out"][[0, 10, 20, 30, 40, 45]].tobytes()
    assert (tmp_path / "results.csv").read_text().startswith("time_s [s],")
    assert json.loads((tmp_path / "config.json").read_text())["csv_every"] == 10


def test_a_duck_typed_component_plugs_in() -> None:
    """An object with the methods but not the base class (tuple ports, get_state() without
    reuse) runs through the adapter, with step control too, to the same bits."""
    from master_helpers import DuckSpring

    from cosim.master import StepControl

    def go(load, control):
        m = Master([FMUComponent("drive", DRIVE), load], LOOP, fixed_inputs={"drive.w_ref": 10.0},
                   step_control=control)
        with m:
            return m.run(50_000_000).data
    sc = dict(h_min_ns=50_000, h_max_ns=5_000_000, quantum_ns=25_000, rtol=1e-3, atol=1e-3)
    for control in (None, StepControl(**sc)):
        a = go(SpringLoad(), control)
        b = go(DuckSpring(), None if control is None else StepControl(**sc))
        assert a["time_ns"].tobytes() == b["time_ns"].tobytes()
        assert a["load.tau"].tobytes() == b["load.tau"].tobytes()
    with pytest.raises(ConfigurationError, match="is not a component: it lacks setup"):
        Master([object()])


def test_a_system_without_outputs_still_records_its_time(tmp_path) -> None:
    from cosim.master.results import ResultWriter

    w = ResultWriter([], [], tmp_path)
    for k in range(5):
        w.next_row()
        w.commit(k * 1_000_000)
    w.close()
    d = read_results(tmp_path)
    assert d["time_ns"].tolist() == [0, 1_000_000, 2_000_000, 3_000_000, 4_000_000] and set(d) == {"time_ns", "time_s"}
