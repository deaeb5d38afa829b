"""OpenModelica as a second compiler of the same .mo files (skipped where omc is absent)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from fmpy.validation import validate_fmu

from fmus import omc

ACTUATORS = ["COCrIP.Actuators.DriveMotor", "COCrIP.Actuators.HingeSEA", "COCrIP.Actuators.RollMotor"]


@pytest.mark.skipif(not omc.available(), reason="omc (OpenModelica) not on PATH")
def test_omc_builds_the_same_classes(tmp_path: Path) -> None:
    results = omc.build(ACTUATORS, [Path(__file__).resolve().parents[1] / "modelica" / "COCrIP"], tmp_path)
    for r in results:
        assert validate_fmu(str(r.fmu)) == []


@pytest.mark.skipif(omc.available(), reason="omc is on PATH")
def test_missing_omc_is_a_clear_error(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "fmus", "build", "--compiler", "omc", "-o", str(tmp_path),
                           ACTUATORS[0]], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "omc (OpenModelica) is not on PATH" in proc.stderr and "Traceback" not in proc.stderr
