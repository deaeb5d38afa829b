"""The stepping kernel (cosim/master/c/kernel.c) against the master's Python loop: the same
bits in every row, counter and status, in both coupling orders, with a recorded subset,
thinned rows, a shorter last step and progress; and a failing FMU, a robot that breaks its
invariants and a run that leaves the pipe end as the Python loop ends them. (The shipped
scenarios are compared whole in test_can_compiled.py.)"""
from __future__ import annotations

import functools
import json
import signal
from pathlib import Path

import numpy as np
import pytest
from master_helpers import DRIVE, vertical

from cosim import scenario as S
from cosim.assembly import build
from cosim.master import (
    ComponentError,
    ConfigurationError,
    FMUComponent,
    InvariantViolation,
    Master,
    kernel,
    read_results,
)
from cosim.run import simulate

pytestmark = pytest.mark.skipif(kernel.library() is None, reason="no C compiler for the kernel")
MS = 1_000_000


def _master(asm, order: str, use_kernel: bool) -> Master:
    kw = {"gauss_seidel_order": asm.order} if order == "gauss-seidel" else {}
    return Master(asm.components, asm.connections, step_ns=asm.scenario.step_ns, order=order,
                  fixed_inputs=asm.fixed_inputs, host=asm.host, kernel=use_kernel, **kw)


def _run(name: str, order: str, use_kernel: bool, stop_ns: int, **kw):
    asm = build(S.load(name))
    progress: list[int] = []
    with _master(asm, order, use_kernel) as m:
        res = m.run(stop_ns, progress=lambda t, stop: progress.append(t), progress_interval_ns=7 * MS, **kw)
        stepped = m._kernel.k.steps if m._kernel else 0
    return res, progress, stepped


@pytest.mark.parametrize("order, kw", [
    ("gauss-seidel", {}),
    ("jacobi", {}),
    ("gauss-seidel", {"record": ["robot.ref.s", "can.robot.ref.s", "drive_M1L.w_ref", "robot.M2.1.own.N"],
                      "record_every": 3}),
])
def test_the_kernel_gives_the_python_loops_bits(order, kw) -> None:
    # 400.5 ms: the last step is half a step, which the Python loop takes
    ref, ref_progress, none = _run("elbow45_roll_align", order, False, 400_500_000, **kw)
    got, progress, stepped = _run("elbow45_roll_align", order, True, 400_500_000, **kw)
    assert none == 0 and 390 <= stepped < 400        # the kernel took all steps but the first and the last
    assert ref.data.keys() == got.data.keys()
    for k in ref.data:
        assert ref.data[k].tobytes() == got.data[k].tobytes(), k
    assert (got.steps, got.component_steps, got.time_ns) == (ref.steps, ref.component_steps, ref.time_ns) \
        == (401, 401, 400_500_000)
    assert progress == ref_progress and len(progress) > 50


def _on_both_loops(body) -> list:
    """body(assembly, master) on elbow45_roll_align, initialized, in the Python loop and in
    the kernel."""
    out = []
    for use_kernel in (False, True):
        asm = build(S.load("elbow45_roll_align"))
        with _master(asm, "gauss-seidel", use_kernel) as m:
            m.initialize(0)
            out.append(body(asm, m))
            assert bool(m._kernel) == use_kernel
    return out


def test_a_rollback_in_the_kernel_gives_the_python_loops_bits() -> None:
    # 150 ms, a snapshot, 20 ms more, back to the snapshot, on to 300 ms: every signal
    def body(asm, m):
        m.advance(150 * MS)
        state = m.get_state()
        m.advance(170 * MS)
        m.set_state(state)
        m.advance(300 * MS)
        return m._signals.tobytes(), m.steps

    loop, kernel_run = _on_both_loops(body)
    assert loop == kernel_run


def test_a_host_function_in_python_and_a_flush_at_every_return_give_the_same_rows() -> None:
    # a host function without a C version: the kernel stops in the middle of the step at
    # every control cycle, and each stop flushes the rows (flush_s of 1 ns), so the step's
    # half-written row moves to the buffer's start
    runs = []
    for use_kernel in (False, True):
        asm = build(S.load("elbow45_roll_align"))
        asm.can.host.function = functools.partial(asm.can.host.function.__call__)   # no kernel_host
        with _master(asm, "gauss-seidel", use_kernel) as m:
            res = m.run(200 * MS, flush_s=1e-9)
            assert bool(m._kernel) == use_kernel
        runs.append(res.data)
    assert runs[0].keys() == runs[1].keys()
    for k in runs[0]:
        assert runs[0][k].tobytes() == runs[1][k].tobytes(), k


def _status(out: Path) -> dict:
    s = json.loads((out / "status.json").read_text())
    s.pop("wall_time_s")
    return s


def _same_run_dirs(a: Path, b: Path) -> None:
    sa, sb = _status(a), _status(b)
    assert {**sa, "error": str(sa["error"]).replace(str(a), "<out>")} == \
        {**sb, "error": str(sb["error"]).replace(str(b), "<out>")}
    ra, rb = read_results(a), read_results(b)
    assert ra.keys() == rb.keys()
    for k in ra:
        assert ra[k].tobytes() == rb[k].tobytes(), k
    assert (a / "results.csv").read_bytes() == (b / "results.csv").read_bytes()


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_a_failing_fmu_stops_the_kernel_as_it_stops_the_loop(tmp_path, order) -> None:
    # the second of three drives diverges (one 5 ms RK4 substep on its 1 kHz current loop)
    errors = []
    for use_kernel in (False, True):
        comps = [FMUComponent("d1", DRIVE), FMUComponent("d2", DRIVE, {"solver_max_step": 1.0}),
                 FMUComponent("d3", DRIVE)]
        m = Master(comps, step_ns=5 * MS, order=order, fixed_inputs={f"d{k}.w_ref": 10.0 for k in (1, 2, 3)},
                   kernel=use_kernel)
        out = tmp_path / str(use_kernel)
        with m, pytest.raises(ComponentError) as info:
            m.run(2_000_000_000, out_dir=out)
        assert bool(m._kernel) == use_kernel
        errors.append((info.value.component, info.value.time_s, str(info.value).replace(str(out), "<out>")))
    assert errors[0] == errors[1] and errors[0][0] == "d2" and "fmi2DoStep failed" in errors[0][2]
    _same_run_dirs(tmp_path / "False", tmp_path / "True")


def test_a_robot_that_breaks_an_invariant_stops_the_kernel_as_it_stops_the_loop() -> None:
    # 30 ms into the run the robot's state becomes NaN: the next step's clearances fail
    # the screen, and Python's check names the invariant, the contact and the time
    def body(asm, m):
        m.advance(30 * MS)
        state = asm.robot.robot.get_state()
        state["x"] = np.full_like(state["x"], np.nan)
        asm.robot.robot.set_state(state)
        with pytest.raises(InvariantViolation) as info:
            m.advance(60 * MS)
        return info.value.as_dict(), m.time_ns, m.steps, m.component_steps

    loop, kernel_run = _on_both_loops(body)
    assert repr(loop) == repr(kernel_run)      # the value is NaN
    assert loop[0]["invariant"] == "wall_penetration" and loop[1:] == (30 * MS, 30, 31)


@pytest.mark.slow
def test_a_robot_sliding_out_of_the_pipe_is_invalid_at_the_same_step(tmp_path, monkeypatch) -> None:
    scn = vertical(tmp_path, "slide_out", mu=0.05, duration=5.0)
    summary, _ = simulate(scn, tmp_path / "kernel", tqdm=False)
    monkeypatch.setattr(kernel.Kernel, "for_master", classmethod(lambda cls, m: None))
    reference, _ = simulate(scn, tmp_path / "loop", tqdm=False)
    assert summary["invalid"] == reference["invalid"] and summary["invalid"]["invariant"] == "left_pipe"
    _same_run_dirs(tmp_path / "kernel", tmp_path / "loop")


@pytest.mark.parametrize("use_kernel", [False, True])
def test_a_stop_that_python_dropped_still_stops_the_run(tmp_path, use_kernel) -> None:
    # a SIGTERM whose exception was raised inside a weakref callback, where Python prints
    # it and drops it: the run stops at the next step all the same, its rows kept
    from cosim.master import signals

    asm = build(S.load("horizontal"))

    def progress(t_ns, stop_ns):
        if t_ns >= 100 * MS:
            try:
                signals._raise_terminated(signal.SIGTERM, None)
            except signals.Terminated:
                pass                      # dropped, as in a weakref callback

    with _master(asm, "gauss-seidel", use_kernel) as m, pytest.raises(signals.Terminated):
        m.run(2_000_000_000, out_dir=tmp_path, progress=progress, progress_interval_ns=10 * MS)
    status = _status(tmp_path)
    assert status["status"] == "interrupted" and 100 * MS <= m.time_ns <= 102 * MS
    assert len(read_results(tmp_path)["time_ns"]) == status["rows"] > 90


def test_a_switch_that_is_not_a_boolean_is_refused() -> None:
    with pytest.raises(ConfigurationError) as info:
        Master([FMUComponent("d", DRIVE)], kernel="yes", batch_fmus=1)
    assert "kernel must be True or False, got 'yes'" in str(info.value)
    assert "batch_fmus must be True or False, got 1" in str(info.value)
