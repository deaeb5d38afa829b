"""What the compiler puts back of pymoca 0.12's flattening (fmus.flat_repairs), checked
on the FMU a user gets: SI types declared as short classes keep the causality and the
description of their components, package constants may appear in expressions, a
parameter bound to constants only stays a settable parameter, and a function of a package
(a name with dots, which CasADi refuses) can be called."""
from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description, simulate_fmu

from fmus import build as B

SOURCE = """
package P
  package Units
    constant Real pi = 3.141592653589793 "pi";
    type Torque = Real(final quantity = "Torque", final unit = "N.m");
    type AngularVelocity = Real(final quantity = "AngularVelocity", final unit = "rad/s");
    type Inertia = Real(final unit = "kg.m2");
  end Units;
  model Rotor "an inertia driven by a torque"
    parameter Units.Inertia J(min = 1e-60) = 2.0e-3 "inertia";
    parameter Units.AngularVelocity w_max(min = 0) = 2*Units.pi*5 "speed scale (5 Hz)";
    parameter Real k(unit = "1") = 2*w_max "calculated from w_max";
    input Units.Torque tau "driving torque";
    output Units.AngularVelocity w(start = 0, fixed = true) "speed";
  equation
    J*der(w) = tau - J*w/w_max*k/k;
  end Rotor;
  package Functions
    function limited "u within +-u_max"
      input Real u;
      input Real u_max;
      output Real y;
    algorithm
      y := if u > u_max or u < -u_max then u_max*u/abs(u) else u;
    end limited;
  end Functions;
  model Limited "a function of the package on an input"
    input Real u;
    output Real y;
  equation
    y = Functions.limited(u, 2.0);
  end Limited;
end P;
"""


@pytest.fixture(scope="module")
def rotor(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("frontend")
    (d / "P.mo").write_text(SOURCE)
    return B.build(["P.Rotor"], [d / "P.mo"], d / "build")[0].fmu


def test_short_class_types_keep_causality_units_and_descriptions(rotor: Path) -> None:
    v = {x.name: x for x in read_model_description(str(rotor)).modelVariables}
    assert (v["tau"].causality, v["tau"].unit, v["tau"].description) == ("input", "N.m", "driving torque")
    assert (v["w"].causality, v["w"].unit, v["w"].description) == ("output", "rad/s", "speed")
    assert (v["J"].causality, v["J"].unit, v["J"].description, float(v["J"].min)) == \
        ("parameter", "kg.m2", "inertia", 1e-60)


def test_a_package_constant_in_an_expression_gives_a_settable_parameter(rotor: Path) -> None:
    v = {x.name: x for x in read_model_description(str(rotor)).modelVariables}
    assert v["w_max"].causality == "parameter" and float(v["w_max"].start) == 2 * math.pi * 5
    assert v["k"].causality == "calculatedParameter"
    assert "Units.pi" not in v and "P.Units.pi" not in v    # a constant, not a variable


def test_the_repaired_fmu_simulates_the_analytic_response(rotor: Path) -> None:
    """J dw/dt = tau - J w / w_max with w_max set: w = tau w_max / J (1 - exp(-t / w_max))."""
    w_max, tau = 4.0, 1.0e-3
    res = simulate_fmu(str(rotor), stop_time=2.0, output_interval=0.5, start_values={"w_max": w_max},
                       input=_constant("tau", tau))
    t = res["time"]
    expected = tau * w_max / 2.0e-3 * (1 - (math.e ** (-t / w_max)))
    assert res["w"] == pytest.approx(expected, rel=1e-6)


def test_a_package_function_is_called(tmp_path: Path) -> None:
    (tmp_path / "P.mo").write_text(SOURCE)
    fmu = B.build(["P.Limited"], [tmp_path / "P.mo"], tmp_path / "build")[0].fmu
    got = [simulate_fmu(str(fmu), stop_time=0.1, input=_constant("u", u))["y"][-1] for u in (3.0, 0.5, -3.0)]
    assert got == [2.0, 0.5, -2.0]


def _constant(name: str, value: float):
    import numpy as np

    return np.array([(0.0, value), (10.0, value)], dtype=[("time", np.float64), (name, np.float64)])
