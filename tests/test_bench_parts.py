"""The bench's instructions by part (cosim/bench_parts.py): the arithmetic that takes the
probe's overhead and the nested parts off, on numbers worked by hand, and a short run
under callgrind whose parts add up to its whole."""
from __future__ import annotations

import shutil

import pytest

from cosim import bench_parts


def test_the_parts_are_taken_apart_as_worked_by_hand():
    # 10 steps; the no-op costs 5 inside its part and 20 outside it (25 in the loop per call)
    counts = {"total": 100_000 + 250_000, "calibration": 50_000, "calibration_loop": 250_000,
              "fmus": 3_000 + 10 * 5, "bus": 20_000 + 10 * 5, "gait": 2_000 + 2 * 5}
    # the bus's inclusive count holds the gait's (its 2 calls and their 20 outside the part)
    counts["bus"] += counts["gait"] + 2 * 20
    run = {"steps": 10, "calibration_calls": 10_000,
           "calls": [["fmus", "", 10], ["bus", "", 10], ["gait", "bus", 2]]}
    rows = bench_parts.per_step(counts, run)
    assert rows["fmus"] == pytest.approx(300) and rows["gait"] == pytest.approx(200)
    assert rows["bus"] == pytest.approx(2000)
    assert rows["total"] == pytest.approx(10_000)
    assert rows["probe"] == pytest.approx(22 * 25 / 10)
    others = sum(v for k, v in rows.items() if k not in ("total",))
    assert others == pytest.approx(rows["total"])          # the rows add up to the stepping
    assert rows["bookkeeping"] == pytest.approx(10_000 - 300 - 2000 - 200 - 22 * 25 / 10)
    # the stepping kernel's C calls of a part count as the part, outside every trampoline
    kernel = {**counts, "total": counts["total"] + 40_000, "c:cbus_run": 30_000, "c:robot_block": 10_000}
    rows_k = bench_parts.per_step(kernel, run)
    assert rows_k["bus"] == pytest.approx(2000 + 3000) and rows_k["robot"] == pytest.approx(1000)
    assert rows_k["bookkeeping"] == pytest.approx(rows["bookkeeping"]) and rows_k["total"] == pytest.approx(14_000)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None or bench_parts.probe_module() is None,
                    reason="valgrind with callgrind.h is not installed")
def test_a_short_run_under_callgrind_adds_up():
    got = bench_parts.instructions_by_part("elbow45_roll_align", 0.05)
    assert got is not None
    for mode in ("can", "no_can"):
        rows = got[mode]["per_step"]
        assert got[mode]["steps"] == 50
        assert rows["fmus"] > 0 and rows["robot"] > 0 and rows["writer"] > 0 and rows["bookkeeping"] > 0
        assert sum(v for k, v in rows.items() if k != "total") == pytest.approx(rows["total"])
    assert got["can"]["per_step"]["bus"] > 0 and got["no_can"]["per_step"]["bus"] == 0

