"""What the exported FMUs declare, as the FMI 2.0 standard and the tools that read it want:
the initial attribute by the standard's rules, min/max/nominal from the Modelica
declarations, DefaultExperiment from the experiment annotation, no gcc warning."""
from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from fmus import build as B
from fmus import toolchain
from fmus.errors import CompilerWarning
from fmus.model_description import check_initial

ROOT = Path(__file__).resolve().parents[1]
TEST_MODELICA = ROOT / "tests" / "modelica"
TEST_CLASSES = B.discover(["TestModels"], [TEST_MODELICA])


@pytest.fixture(scope="module")
def test_fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("export")
    return {r.class_name.split(".")[-1]: r.fmu for r in B.build(TEST_CLASSES, [TEST_MODELICA], out)}


def _variables(fmu: Path) -> dict[str, ET.Element]:
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    return {v.get("name"): v for v in root.iter("ScalarVariable")}


def test_there_are_test_models() -> None:
    assert {"TestModels.Oscillator", "TestModels.Lag"} <= set(TEST_CLASSES)


@pytest.mark.parametrize("name", [c.split(".")[-1] for c in TEST_CLASSES])
def test_every_test_model_validates_in_fmpy(test_fmus: dict[str, Path], name: str) -> None:
    assert validate_fmu(str(test_fmus[name])) == []


def test_a_start_value_on_a_state_output_is_exact_and_simulates(test_fmus: dict[str, Path]) -> None:
    """`output Real y(start=0); T*der(y) = u - y;`: y is exact with its start, and FMPy
    runs it (CS and ME) to the analytic step response 1 - exp(-t/T) (u = 1, its start)."""
    fmu = test_fmus["Lag"]
    y = _variables(fmu)["y"]
    assert (y.get("causality"), y.get("initial"), y.find("Real").get("start")) == ("output", "exact", "0.0")
    for fmi_type in ("CoSimulation", "ModelExchange"):
        res = simulate_fmu(str(fmu), fmi_type=fmi_type, output=["y"])
        t = res["time"]
        assert t[0] == 0.0 and t[-1] == pytest.approx(2.5)              # the DefaultExperiment
        assert np.max(np.abs(res["y"] - (1 - np.exp(-t / 0.5)))) < 1e-5


def test_min_max_nominal_come_from_the_declarations(test_fmus: dict[str, Path]) -> None:
    v = _variables(test_fmus["Lag"])
    real = {n: v[n].find("Real").attrib for n in ("u", "y", "T")}
    assert {k: real["u"][k] for k in ("min", "max", "nominal")} == {"min": "-10.0", "max": "10.0", "nominal": "2.0"}
    assert {k: real["y"][k] for k in ("min", "max", "nominal")} == {"min": "-5.0", "max": "5.0", "nominal": "3.0"}
    assert real["T"]["min"] == "1e-06" and "nominal" not in real["T"]   # no nominal declared: none written
    assert "min" not in _variables(test_fmus["Oscillator"])["a"].find("Real").attrib


def test_default_experiment_from_the_annotation_and_none_without(test_fmus: dict[str, Path]) -> None:
    de = read_model_description(str(test_fmus["Lag"])).defaultExperiment
    assert (de.startTime, de.stopTime, de.stepSize, de.tolerance) == ("0.0", "2.5", "0.01", "1e-06")
    assert read_model_description(str(test_fmus["Oscillator"])).defaultExperiment is None


@pytest.mark.parametrize("causality, initial, start, ok", [
    ("output", "exact", 0.0, True), ("output", "calculated", None, True), ("output", None, 0.0, False),
    ("output", "calculated", 0.0, False), ("input", None, 1.0, True), ("input", "exact", 1.0, False),
    ("parameter", "exact", 2.0, True), ("parameter", "calculated", None, False),
    ("calculatedParameter", "calculated", None, True), ("local", "exact", None, False)])
def test_initial_follows_the_fmi_rules(causality, initial, start, ok) -> None:
    from types import SimpleNamespace

    v = SimpleNamespace(name="v", causality=causality, initial=initial, start=start)
    if ok:
        check_initial(v)
    else:
        with pytest.raises(ValueError, match="not a combination FMI 2.0 allows"):
            check_initial(v)


def test_gcc_warnings_are_shown(tmp_path: Path) -> None:
    src = tmp_path / "w.c"
    src.write_text("int f(int x) { if (x = 1) return 1; return 0; }\n")
    with pytest.warns(CompilerWarning, match=r"(?s)gcc warned building w\.o:.*-Wparentheses"):
        toolchain.run_gcc([*B.CFLAGS, "-c", str(src), "-o", str(tmp_path / "w.o")])


def test_the_wrapper_compiles_without_warnings(tmp_path: Path) -> None:
    """The FMI wrapper and a generated model with gcc -Wall (no suppression beyond the
    project's flags): not one warning (pyproject.toml makes any an error)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", CompilerWarning)
        (r,) = B.build(["TestModels.Lag"], [TEST_MODELICA], tmp_path)    # a fresh wrapper object too
    assert r.fmu.exists() and list((tmp_path / ".obj").glob("fmi2_wrapper-*.o"))


@pytest.mark.parametrize("text, expect", [
    # every entry of the Jacobian nonzero: CasADi stores it dense
    ("model J input Real u; output Real y; Real x(start = 1); equation der(x) = -2*x + 3*u; y = 5*x - 7*u; end J;",
     {("der(x)", "x"): -2.0, ("der(x)", "u"): 3.0, ("y", "x"): 5.0, ("y", "u"): -7.0}),
    # a chain: most entries structurally zero, stored sparse
    ("model J Real x[4](each start = 1); equation der(x[1]) = -x[1]; for i in 2:4 loop der(x[i]) = 2*x[i - 1] - x[i]; "
     "end for; end J;",
     {("der(x[2])", "x[1]"): 2.0, ("der(x[2])", "x[3]"): 0.0, ("der(x[4])", "x[4]"): -1.0, ("der(x[1])", "x[4]"): 0.0}),
])
def test_directional_derivatives_of_dense_and_sparse_jacobians(tmp_path: Path, text: str, expect: dict) -> None:
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model

    (tmp_path / "j.mo").write_text(text)
    fmu = B.build(["J"], [tmp_path / "j.mo"], tmp_path / "out")[0].fmu
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    m = FMU2Model(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.modelExchange.modelIdentifier)
    m.instantiate()
    m.setupExperiment()
    m.enterInitializationMode()
    m.exitInitializationMode()
    for (unknown, known), value in expect.items():
        assert m.getDirectionalDerivative([vr[unknown]], [vr[known]], [1.0])[0] == value, (unknown, known)
    m.terminate()
    m.freeInstance()
