"""The gait in C (cosim/c/gait.c) against the Python gait (cosim/gait.py) it was written
from: the same bits for every call over bends, reducers and the pipe's ends, ramps and
stops; and through the bus in the stepping kernel, the same setpoints, clipped and refused
values counted alike."""
from __future__ import annotations

import copy
import ctypes
import math

import numpy as np
import pytest

from cosim import scenario as S
from cosim.assembly import build
from cosim.gait import library
from cosim.master import Master, kernel

pytestmark = pytest.mark.skipif(library() is None, reason="no C compiler for the gait")
SLOTS = {"robot.ref.s": 0, "roll_M1.phi": 1, "roll_M2.phi": 2, "roll_M3.phi": 3}


def _arc_lengths(total: float, seed: int) -> np.ndarray:
    """A walk along the pipe and out of both ends, with jumps onto its ends and a NaN."""
    rng = np.random.default_rng(seed)
    s = np.cumsum(rng.normal(0.004, 0.01, 400)) + 0.3
    s[::37] = rng.uniform(-0.2, total + 0.2, len(s[::37]))
    s[5], s[6], s[7] = 0.0, total, -0.0
    s[11] = math.nan
    return s


@pytest.mark.parametrize("name, stop_after", [("elbow45_roll_align", None), ("elbow90_h2v", 0.05),
                                              ("reducer_100_65", None), ("vertical_acrylic", 0.2)])
def test_the_c_gait_gives_the_python_gaits_bits(name, stop_after) -> None:
    gait = build(S.load(name)).gait
    assert gait is not None
    gait.stop_after = stop_after
    reference = copy.deepcopy(gait)
    n = gait.n_drives + gait.n_rolls + len(gait._modules)
    assert gait.kernel_host(SLOTS, n + 1) is None          # a host that takes other setpoints
    fn, ctx = gait.kernel_host(SLOTS, n)
    lib = library()
    out = np.zeros(n)
    rng = np.random.default_rng(1)
    for k, s in enumerate(_arc_lengths(gait.net.total_length, 2)):
        values = np.array([s, *rng.uniform(-3.2, 3.2, 3)])
        t_ns = k * 10_000_000
        lib.gait_run(ctypes.byref(ctx), t_ns, values.ctypes.data, out.ctypes.data)
        want = np.asarray(reference(t_ns, dict(zip(SLOTS, values))), dtype=float)
        assert out.tobytes() == want.tobytes(), (k, s)
    gait.kernel_pull(ctx)
    assert (gait.s0, gait.stopped_at, gait.v_at_stop) == (reference.s0, reference.stopped_at, reference.v_at_stop)
    assert (reference.stopped_at is not None) == (stop_after is not None)


@pytest.mark.parametrize("speed, counter", [(40.0, "setpoint_clipped"), (math.nan, "setpoint_not_finite")])
def test_setpoints_the_bus_refuses_are_counted_alike_in_the_kernel(speed, counter) -> None:
    # a gait asking for 40 m/s (beyond the drives' w_ref range) or for NaN
    runs = []
    for use_kernel in (False, True):
        asm = build(S.load("horizontal"))
        asm.gait.speed = speed
        with Master(asm.components, asm.connections, step_ns=asm.scenario.step_ns, order="gauss-seidel",
                    fixed_inputs=asm.fixed_inputs, gauss_seidel_order=asm.order, kernel=use_kernel) as m:
            res = m.run(300_000_000)
            assert bool(m._kernel) == use_kernel
            if use_kernel:   # the gait ran in C, inside the kernel's bus stage
                assert [s._host is not None for s in m._kernel.stages if s.kind == kernel.BUS] == [True]
        host = asm.can.host
        runs.append((res.data, dict(host.counters), host.calls))
    (a, counters_a, calls_a), (b, counters_b, calls_b) = runs
    assert counters_a == counters_b and counters_a[counter] > 0 and calls_a == calls_b > 20
    for k in a:
        assert a[k].tobytes() == b[k].tobytes(), k
