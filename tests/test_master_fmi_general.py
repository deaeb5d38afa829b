"""The master as a general FMI 2.0 Co-Simulation master, on small C FMUs written for it
(tests/c/test_fmus.c): every port type, parameters of every type, inputs at
initialization in dependency order, an FMU that asks to end, a step an FMU discards."""
from __future__ import annotations

import json
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu
from fmu_fixtures import build_fmu

from cosim.master import ComponentError, ConfigurationError, FMUComponent, Master, StepControl

MS = 1_000_000
S = 1_000_000_000


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("test_fmus")


@pytest.mark.parametrize("kind", ["typed", "counter", "picky"])
def test_the_test_fmus_pass_fmpy_validation(fmu_dir: Path, kind: str) -> None:
    assert validate_fmu(str(build_fmu(kind, fmu_dir))) == []


def typed(fmu_dir: Path, name: str, **parameters) -> FMUComponent:
    return FMUComponent(name, build_fmu("typed", fmu_dir), parameters)


TYPED_CHAIN = ["a.real_out -> b.real_in", "a.int_out -> b.int_in", "a.enum_out -> b.enum_in",
               "a.bool_out -> b.bool_in"]


@pytest.mark.parametrize("order", ["jacobi", "gauss-seidel"])
def test_integer_enumeration_and_boolean_ports_connect_and_initialize_in_dependency_order(
        fmu_dir: Path, order: str) -> None:
    # b's outputs depend on its inputs at initialization (InitialUnknowns), so b must see
    # what a gives already at t = 0, not its inputs' start values.
    a = typed(fmu_dir, "a", offset=1.0, int_step=2, invert=True, label="hello!")
    b = typed(fmu_dir, "b", int_step=-1)
    fixed = {"a.real_in": 0.5, "a.int_in": 3, "a.enum_in": 2, "a.bool_in": True}
    with Master([b, a], TYPED_CHAIN, step_ns=10 * MS, order=order, fixed_inputs=fixed) as sim:
        r = sim.run(100 * MS)
    d = r.data
    assert {p.name: p.type for p in b.inputs} == {"real_in": "Real", "int_in": "Integer", "enum_in": "Enumeration",
                                                  "bool_in": "Boolean"}
    np.testing.assert_array_equal(d["b.real_out"], 1.5)      # 0.5 + 1.0 (a's offset) + 0.0 (b's)
    np.testing.assert_array_equal(d["b.int_out"], 4)         # 3 + 2 - 1
    np.testing.assert_array_equal(d["b.enum_out"], 2)
    np.testing.assert_array_equal(d["a.bool_out"], 0)        # True xor invert
    np.testing.assert_array_equal(d["b.bool_out"], 0)
    np.testing.assert_array_equal(d["a.label_length"], 6)    # the String parameter reached the FMU
    np.testing.assert_array_equal(d["b.label_length"], 3)    # its start value "abc"


def test_an_algebraic_loop_at_initialization_is_refused_naming_it(fmu_dir: Path) -> None:
    a, b = typed(fmu_dir, "a"), typed(fmu_dir, "b")
    with pytest.raises(ConfigurationError) as e:
        Master([a, b], ["a.real_out -> b.real_in", "b.real_out -> a.real_in"])
    msg = str(e.value)
    assert msg.startswith("algebraic loop at initialization: ")
    loop = msg.split(": ", 1)[1].split(" (")[0].split(" -> ")
    assert loop[0] == loop[-1] and set(loop) == {"a.real_out", "b.real_in", "b.real_out", "a.real_in"}
    for src, dst in zip(loop, loop[1:]):  # it reads along the loop: output -> input -> output
        assert src.split(".")[1].endswith("out") != dst.split(".")[1].endswith("out")
        if src.endswith("out"):
            assert src.split(".")[0] != dst.split(".")[0]
    # A loop through ports that do not depend on each other at initialization is fine.
    Master([typed(fmu_dir, "c"), typed(fmu_dir, "d")],
           ["c.real_out -> d.real_in", "d.label_length -> c.int_in"]).close()


@pytest.mark.parametrize("wiring, fixed, expect", [
    (["a.int_out -> b.real_in"], {}, "type mismatch in 'a.int_out -> b.real_in': a.int_out is Integer but b.real_in "
                                     "is Real (a connection joins variables of the same type)"),
    (["a.bool_out -> b.int_in"], {}, "a.bool_out is Boolean but b.int_in is Integer"),
    (["a.int_out -> b.enum_in"], {}, "a.int_out is Integer but b.enum_in is Enumeration Mode"),
    (["a.str_out -> b.str_in"], {}, "'a.str_out' is a String output, which the master does not exchange"),
    ([], {"a.enum_in": 4}, "fixed input 'a.enum_in': 4 is not an item of Enumeration Mode (allowed: 1, 2, 3)"),
    ([], {"a.int_in": 0.5}, "fixed input 'a.int_in': expected an integer (an Integer), got 0.5"),
    ([], {"a.int_in": 2**31}, "fixed input 'a.int_in': 2147483648 does not fit an Integer (32-bit)"),
    ([], {"a.bool_in": 2}, "fixed input 'a.bool_in': expected true or false (a Boolean), got 2"),
])
def test_connections_join_like_types_and_fixed_values_fit_theirs(fmu_dir, wiring, fixed, expect) -> None:
    with pytest.raises(ConfigurationError) as e:
        Master([typed(fmu_dir, "a"), typed(fmu_dir, "b")], wiring, fixed_inputs=fixed)
    assert expect in str(e.value)


@pytest.mark.parametrize("params, expect", [
    ({"label": 3}, "parameter 'label': expected a string, got 3"),
    ({"int_step": 1000}, "parameter 'int_step': 1000 is outside the allowed range [-100, 100]"),
    ({"int_step": 1.5}, "parameter 'int_step': expected an integer (an Integer), got 1.5"),
    ({"invert": "yes"}, "parameter 'invert': expected true or false (a Boolean), got 'yes'"),
])
def test_parameters_of_every_type_are_checked_against_it(fmu_dir, params, expect) -> None:
    with pytest.raises(ConfigurationError) as e:
        typed(fmu_dir, "a", **params)
    assert expect in str(e.value)


def test_a_host_setpoint_that_an_integer_input_cannot_take_fails_the_step(fmu_dir: Path) -> None:
    sim = Master([typed(fmu_dir, "a")], host=lambda t, y: {"a.int_in": 0.25 if t else 1}, host_inputs=["a.int_in"],
                 step_ns=10 * MS)
    with sim, pytest.raises(ComponentError, match="expected an integer .* got 0.25"):
        sim.run(50 * MS)


def test_an_fmu_that_asks_to_end_ends_the_run_cleanly_like_fmpy(fmu_dir: Path, tmp_path: Path) -> None:
    fmu = build_fmu("counter", fmu_dir)
    with Master([FMUComponent("stair", fmu, {"limit": 5})], step_ns=200 * MS) as sim:
        r = sim.run(10 * S, out_dir=tmp_path / "run")
    assert r.status == "terminated" and r.time_ns == 4 * S
    status = json.loads((tmp_path / "run" / "status.json").read_text())
    assert status["status"] == "terminated" and status["error"] is None
    assert status["ended_by"]["component"] == "stair" and status["ended_by"]["time_s"] == 4.0
    ours = r.data
    theirs = fmpy.simulate_fmu(str(fmu), stop_time=10, output_interval=0.2, start_values={"limit": 5})
    np.testing.assert_allclose(ours["time_s"], theirs["time"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ours["stair.counter"], theirs["counter"])
    assert ours["stair.counter"][-1] == 5


def test_a_discarded_step_fails_a_fixed_step_run_and_is_retried_under_step_control(fmu_dir: Path) -> None:
    fmu = build_fmu("picky", fmu_dir)
    with Master([FMUComponent("p", fmu, {"h_max": 0.1})], step_ns=200 * MS) as sim, \
            pytest.raises(ComponentError, match="fmi2Discard: the FMU could not complete the step"):
        sim.run(1 * S)
    sc = StepControl(h_min_ns=10 * MS, h_max_ns=200 * MS, h_start_ns=200 * MS, rtol=1e-6, atol=1e-9)
    with Master([FMUComponent("p", fmu, {"h_max": 0.1})], step_ns=200 * MS, step_control=sc) as sim:
        r = sim.run(1 * S)
    assert r.status == "completed" and r.rejected_steps > 0
    assert np.diff(r.data["time_ns"]).max() <= 100 * MS
    assert r.data["p.y"][-1] == pytest.approx(1.0, abs=1e-12)   # u = 1 integrated over 1 s


def test_a_fixed_step_fmu_gets_no_step_control_and_no_short_last_step(fmu_dir: Path) -> None:
    fmu = build_fmu("picky", fmu_dir, cs_variable_step=False)
    with pytest.raises(ConfigurationError, match="canHandleVariableCommunicationStepSize"):
        Master([FMUComponent("p", fmu)], step_ns=50 * MS,
               step_control=StepControl(h_min_ns=MS, h_max_ns=50 * MS)).close()
    with Master([FMUComponent("p", fmu)], step_ns=50 * MS) as sim, \
            pytest.raises(ConfigurationError, match=r"stop at 0.95 s or 1 s"):
        sim.run(975 * MS)


def test_a_model_exchange_only_fmu_is_refused_naming_the_missing_element(fmu_dir: Path) -> None:
    with pytest.raises(ConfigurationError, match="has no CoSimulation element .*Model Exchange-only"):
        FMUComponent("me", build_fmu("picky", fmu_dir, co_simulation=False))
