from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model, FMU2Slave

from fmus import build as B

ROOT = Path(__file__).resolve().parents[1]
TEST_MODELICA = ROOT / "tests" / "modelica"
BUILD = ROOT / "fmus" / "build"


@pytest.fixture(scope="session")
def fixture_fmu(tmp_path_factory) -> Path:
    """The small test oscillator (Boolean/Integer/calculated parameters), freshly built."""
    out = tmp_path_factory.mktemp("fmu")
    (r,) = B.build(["TestModels.Oscillator"], [TEST_MODELICA], out)
    return r.fmu


class Loaded:
    """An extracted FMU with its model description and value references by name."""

    def __init__(self, fmu: Path, tmp: Path):
        self.fmu = fmu
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu), str(tmp / fmu.stem))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}

    def slave(self, name: str = "inst") -> FMU2Slave:
        s = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        s.instantiate()
        return s

    def model(self, name: str = "inst") -> FMU2Model:
        m = FMU2Model(guid=self.md.guid, unzipDirectory=self.dir,
                      modelIdentifier=self.md.modelExchange.modelIdentifier, instanceName=name)
        m.instantiate()
        return m

    def started(self, kind: str = "cs", name: str = "inst"):
        """An instance through setupExperiment and initialization (CS: step mode; ME:
        continuous-time mode)."""
        inst = self.slave(name) if kind == "cs" else self.model(name)
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
        inst.exitInitializationMode()
        if kind == "me":
            inst.enterContinuousTimeMode()
        return inst

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]


@pytest.fixture
def load(tmp_path):
    made = []

    def _load(fmu: Path) -> Loaded:
        made.append(fmu)
        return Loaded(fmu, tmp_path)

    yield _load
    shutil.rmtree(tmp_path, ignore_errors=True)


def built_fmus() -> list[Path]:
    """Every FMU `make fmus` produced (tests depend on `make fmus` through `make test`)."""
    return sorted(BUILD.glob("*.fmu"))
