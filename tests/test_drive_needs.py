"""The drives' need with their losses (cosim.design.drives) against the DriveMotor FMU
itself: its steady output torque at a held load and speed is the formula's, and the
design tool reports it."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from fmpy import simulate_fmu

from cosim.design.drives import DRIVE_FMU, Gearmotor, fmu_parameters
from cosim.design.errors import ParameterError
from fmus import BUILD_DIR

ROOT = Path(__file__).resolve().parents[1]
FMU = BUILD_DIR / DRIVE_FMU


@pytest.mark.parametrize("tau_load, w_ref", [(0.02, 20.0), (0.0, 20.0), (0.3, 5.0), (-0.02, 20.0), (0.05, 0.0)])
def test_the_steady_torque_of_the_fmu_is_the_load_plus_its_losses(tau_load, w_ref):
    r = simulate_fmu(str(FMU), start_values={"w_ref": w_ref, "tau_load": tau_load}, stop_time=1.0,
                     output=["tau_out", "w_out"], output_interval=1e-3)
    gm = Gearmotor.from_fmu(FMU)
    assert r["w_out"][-1] == pytest.approx(w_ref, abs=1e-6)
    assert r["tau_out"][-1] == pytest.approx(float(gm.torque(tau_load, r["w_out"][-1])), rel=1e-6, abs=1e-9)
    if w_ref == 0.0:                                   # holding still: no loss at all
        assert r["tau_out"][-1] == pytest.approx(tau_load, rel=1e-6)


def test_a_parameter_override_moves_the_need():
    base, lossless = Gearmotor.from_fmu(FMU), Gearmotor.from_fmu(FMU, {"eta": 1.0, "tau_coulomb": 0.0, "b_rotor": 0.0})
    assert float(lossless.torque(0.02, 20.0)) == pytest.approx(0.02)
    assert float(base.torque(0.02, 20.0)) > 4 * 0.02
    with pytest.raises(ParameterError, match="make fmus"):
        fmu_parameters(ROOT / "no" / "such.fmu")


def test_the_design_tool_reports_each_drives_need_with_its_losses():
    out = subprocess.run([sys.executable, "-m", "cosim", "design", "vertical", "--mu", "0.5", "--json",
                          "--crawl-speed", "0.5"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    gm = Gearmotor.from_fmu(FMU)
    w = 0.5 / fmu_parameters(FMU)["r_sprocket"]
    for m, need in zip(d["drives"]["modules"], d["drive_torque_Nm"]):
        assert m["load_Nm"] == pytest.approx(need)
        assert m["torque_Nm"] == pytest.approx(float(gm.torque(need, w)))
        assert m["torque_Nm"] == pytest.approx(m["load_Nm"] + m["motor_friction_Nm"] + m["gear_loss_Nm"])
        assert m["current_A"] == pytest.approx(m["torque_Nm"] / (gm.k_t * gm.ratio))
