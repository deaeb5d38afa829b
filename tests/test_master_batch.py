"""Runs of FMUs stepped in one C call give the same bits as the per-FMU path, and a failing
member is named as itself."""
from __future__ import annotations

import numpy as np
import pytest
from master_helpers import DRIVE

from cosim import scenario as S
from cosim.assembly import build
from cosim.master import ComponentError, FMUComponent, Master
from cosim.master.batch import library

pytestmark = pytest.mark.skipif(library() is None, reason="no C compiler for the batch helper")


def _scenario_run(name: str, order: str, batch: bool, stop_ns: int = 300_000_000) -> dict[str, np.ndarray]:
    asm = build(S.load(name))
    kw = {"gauss_seidel_order": asm.order} if order == "gauss-seidel" else {}
    with Master(asm.components, asm.connections, order=order, fixed_inputs=asm.fixed_inputs,
                host=asm.host, batch_fmus=batch, **kw) as m:
        n_entries = len(m._plan)
        res = m.run(stop_ns)
    n_fmus, others = len(asm.fmus), len(asm.components) - len(asm.fmus)
    assert n_entries == (others + 1 if batch else others + n_fmus)  # all FMUs in one batch
    return res.data


def _same_bits(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].tobytes() == b[k].tobytes(), k


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
def test_batched_fmus_are_bit_identical_to_the_plain_path(order: str) -> None:
    # the full robot (15 FMUs, the robot, the CAN network), both coupling orders
    _same_bits(_scenario_run("elbow45_roll_align", order, True, 400_000_000),
               _scenario_run("elbow45_roll_align", order, False, 400_000_000))


@pytest.mark.parametrize("name", S.all_scenarios())
def test_fast_path_is_bit_identical_on_every_scenario(name: str) -> None:
    _same_bits(_scenario_run(name, "gauss-seidel", True), _scenario_run(name, "gauss-seidel", False))


def test_failing_batch_member_is_named() -> None:
    # The second of three batched drives diverges (one 5 ms RK4 substep on its 1 kHz current
    # loop); the error names it and the step, not the batch.
    comps = [FMUComponent("d1", DRIVE), FMUComponent("d2", DRIVE, {"solver_max_step": 1.0}),
             FMUComponent("d3", DRIVE)]
    m = Master(comps, step_ns=5_000_000, order="gauss-seidel",
               fixed_inputs={f"d{k}.w_ref": 10.0 for k in (1, 2, 3)})
    assert len(m._plan) == 1
    with m, pytest.raises(ComponentError) as info:
        m.run(2_000_000_000)
    assert info.value.component == "d2"
    assert "fmi2DoStep failed" in str(info.value)
