"""The substep convergence check (cosim/crosscheck/substep.py): its comparison on numbers
worked by hand, the scenario it runs, RK4's order seen through a whole co-simulation,
and its command's bad input."""
from __future__ import annotations

import numpy as np
import pytest
from master_helpers import cosim, vertical

from cosim import scenario as S
from cosim.crosscheck import substep


def test_each_output_is_compared_with_the_fine_run_over_its_span():
    t = np.arange(5)
    fine = {"time_ns": t, "drive_M1L.i": np.array([0.0, 1.0, 2.0, 1.0, 0.0]), "drive_M1L.w_out": np.full(5, 3.0),
            "robot.ref.s": np.linspace(0.0, 0.5, 5), "can.x": np.arange(5.0)}
    run = {"time_ns": t[:4], "drive_M1L.i": np.array([0.0, 1.0, 2.0, 1.001, 9.0]),
           "drive_M1L.w_out": np.full(5, 3.5), "robot.ref.s": np.linspace(0.0, 0.5, 5) + 1e-6, "can.x": np.zeros(5)}
    worst = substep.deviations(run, fine, limit=1e-4)
    act = worst["actuators"]
    # the run's last row is past the shorter run: not compared; a constant output has no span
    assert act is not None and act.output == "drive_M1L.i" and act.compared == 1 and act.over_limit == 1
    assert act.deviation == pytest.approx(1e-3) and act.ratio == pytest.approx(1e-3 / 2)
    rob = worst["robot"]
    assert rob is not None and rob.ratio == pytest.approx(1e-6 / 0.375) and rob.over_limit == 0


def test_the_substep_goes_to_every_actuator_and_keeps_their_other_settings(tmp_path):
    scn = S.load(vertical(tmp_path, "v", extra="[actuators.DriveMotor]\ntau_max = 0.8\n"))
    got = substep.with_substep(scn, 1e-4).actuators
    assert got["DriveMotor"] == {"tau_max": 0.8, "solver_max_step": 1e-4}
    assert all(got[t]["solver_max_step"] == 1e-4 for t in substep.ACTUATOR_TYPES)
    assert scn.actuators == {"DriveMotor": {"tau_max": 0.8}}          # the scenario itself is unchanged


@pytest.mark.slow
def test_halving_the_substep_cuts_the_deviation_as_rk4_does(tmp_path):
    """RK4 is fourth order: half the substep, a sixteenth of the error, as long as the step is
    well inside its stability region. Near its edge (the current loop's mode at 2.5e-4 s)
    the ratio is larger; a first- or second-order step would give 2 or 4."""
    scn = S.load(vertical(tmp_path, "climb", duration=0.4))
    coarse = substep.substep_check(scn, 2.5e-4, 2.5e-5, out_dir=tmp_path / "a")
    half = substep.substep_check(scn, 1.25e-4, 2.5e-5, out_dir=tmp_path / "b")
    assert coarse.verdicts_same and half.verdicts_same
    a, b = coarse.worst["actuators"], half.worst["actuators"]
    assert a is not None and b is not None and b.ratio > 0
    assert a.ratio / b.ratio > 8, (a, b)


@pytest.mark.parametrize("args, message", [
    (["--fine", "0.001"], "error: --fine 0.001 s must be below --substep 0.00025 s"),
    (["--substep", "-1"], "argument --substep: '-1': expected a time step in seconds, > 0"),
    (["--fine", "1e-12"], "error: --fine 1e-12 s: over 100000 RK4 substeps per 1 ms step of vertical_glossy; the "
                          "fine step must be >= 1e-08 s"),
])
def test_bad_input_gets_one_line(args, message):
    proc = cosim("crosscheck", "substep", "vertical_glossy", *args)
    assert proc.returncode == 2 and message in proc.stderr.strip().splitlines()[-1]


def test_an_unknown_scenario_is_named():
    proc = cosim("crosscheck", "substep", "nosuch")
    assert proc.returncode == 2 and proc.stderr.startswith("error: scenario 'nosuch' not found")
