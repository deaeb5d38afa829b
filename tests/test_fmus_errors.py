"""Bad Modelica input gives one clear error naming the construct, class, file or line,
and never leaves a half-written FMU behind."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from fmus import build as B
from fmus.errors import ModelicaSyntaxError, StructuralError, UnknownClass, UnsupportedConstruct

GOOD = """
model Good "first-order lag"
  parameter Real T(unit="s") = 0.1 "time constant";
  input Real u;
  output Real y(start = 0.0);
equation
  T*der(y) = u - y;
end Good;
"""

CASES = {
    "syntax": ("model A\n  Real x(start=0);\nequation\n  der(x) = 1 +;\nend A;\n", "A",
               ModelicaSyntaxError, [r"bad\.mo:4:", "syntax error"]),
    "when": ("model A Real x(start=0); equation der(x) = 1; when x > 1 then reinit(x, 0); end when; end A;",
             "A", UnsupportedConstruct, ["'when'", "'A'"]),
    "pre": ("model A Real x(start=0); discrete Real y; equation der(x) = 1; y = pre(y) + 1; end A;",
            "A", UnsupportedConstruct, [r"'pre\(\)'", "'A'"]),
    "algorithm": ("model A\n  Real x(start=0);\n  Real y;\nequation\n  der(x) = 1;\nalgorithm\n  y := x;\nend A;\n",
                  "A", UnsupportedConstruct, [r"bad\.mo:6", "'algorithm'", "'A'"]),
    "nonlinear": ("model A Real x(start=0); Real y; equation der(x) = -y; y^3 + y = x; end A;",
                  "A", StructuralError, ["nonlinear algebraic loop", "'A'", r"\['y'\]"]),
    "higher_index": ("model A Real x(start=0); Real y(start=0); equation der(x) = 1; x = y; der(y) = 2; end A;",
                     "A", StructuralError, ["higher-index", "states x, y", "'A'"]),
    "unknown_class": (GOOD, "Goood", UnknownClass, ["'Goood' not found", "did you mean Good"]),
    "unknown_function": ("model A Real x(start=0); equation der(x) = frobnicate(x); end A;", "A",
                         UnsupportedConstruct, ["'frobnicate'", "'A'"]),
    # balanced and structurally regular, but the two equations say the same: y = z = 0 would be generated
    "singular_loop": ("model A input Real x; output Real y; Real z; equation y = z + x; z = y - x; end A;", "A",
                      StructuralError, ["do not determine their unknowns", r"\['y', 'z'\]", "rank 1 of 2"]),
    "zero_coefficient": ("model A parameter Real a = 0; input Real x; output Real y; equation a*y = x; end A;", "A",
                         StructuralError, ["do not determine their unknowns", r"\['y'\]", "rank 0 of 1"]),
    "unbalanced": ("model A Real x(start=0); Real y; equation der(x) = 1; end A;", "A",
                   StructuralError, ["no equation determines: y"]),
    # pymoca 0.12 looks the right-hand side of sub(k = k) up inside sub: a self-binding
    "self_binding": ("package P model Sub parameter Real k = 1; Real x(start=0); equation der(x) = k; end Sub; "
                     "model A parameter Real k = 3; Sub sub(k = k); end A; end P;", "P.A", StructuralError,
                     ["'sub.k' is bound to itself", r"sub\(k = k\)", "another name"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_clear_error_and_nothing_written(case: str, tmp_path: Path) -> None:
    text, cls, exc, patterns = CASES[case]
    src = tmp_path / "bad.mo"
    src.write_text(text)
    out = tmp_path / "build"
    with pytest.raises(exc) as info:
        B.build([cls], [src], out)
    for pat in patterns:
        assert re.search(pat, str(info.value)), (pat, str(info.value))
    assert not out.exists() or not any(out.iterdir()), list(out.iterdir())


def test_failed_rebuild_keeps_previous_fmu(tmp_path: Path) -> None:
    src = tmp_path / "m.mo"
    src.write_text(GOOD)
    out = tmp_path / "build"
    (r,) = B.build(["Good"], [src], out)
    before = r.fmu.read_bytes()
    src.write_text(GOOD.replace("T*der(y) = u - y;", "T*der(y) = u - y +;"))
    with pytest.raises(ModelicaSyntaxError):
        B.build(["Good"], [src], out)
    assert r.fmu.read_bytes() == before
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["Good.fmu"]


def test_cli_reports_error_without_traceback(tmp_path: Path) -> None:
    src = tmp_path / "bad.mo"
    src.write_text(CASES["when"][0])
    cmd = [sys.executable, "-m", "fmus", "build", "--sources", str(src), "-o", str(tmp_path / "o"), "A"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: 'when' clause in class 'A'")
    assert "Traceback" not in proc.stderr


def test_cache_hit_and_selective_rebuild(tmp_path: Path) -> None:
    src = tmp_path / "m.mo"
    src.write_text(GOOD + GOOD.replace("Good", "Other"))
    out = tmp_path / "build"
    first = B.build(["Good", "Other"], [src], out)
    assert [r.cached for r in first] == [False, False]
    again = B.build(["Good", "Other"], [src], out)
    assert [r.cached for r in again] == [True, True]
    # Change only Other: Good's generated code is unchanged, so it is not recompiled.
    src.write_text(GOOD + GOOD.replace("Good", "Other").replace("0.1", "0.2"))
    third = B.build(["Good", "Other"], [src], out)
    assert [r.cached for r in third] == [True, False]
    assert third[0].guid == first[0].guid and third[1].guid != first[1].guid


CHAIN = """model Chain
  parameter Integer n = 12;
  Real x[n](each start = 1.0);
equation
  der(x[1]) = -x[1];
  for i in 2:n loop
    der(x[i]) = x[i - 1] - x[i];
  end for;
end Chain;
"""


@pytest.mark.parametrize("limit, value, expect", [
    ("fmus.ode.MAX_UNKNOWNS", 10, r"'Chain' has 12 unknowns \(12 states, 0 algebraic variables\); .* at most 10"),
    ("fmus.build.MAX_C_BYTES", 1000, r"'Chain': its generated C is 0\.\d MB, more than gcc builds"),
])
def test_a_model_past_the_size_bound_is_refused_before_gcc(tmp_path: Path, monkeypatch, limit: str, value: int,
                                                          expect: str) -> None:
    """The bounds themselves are 3000 unknowns and 8 MB of C (a 1000-state chain builds in
    a few seconds: `make bench`); here they are lowered so that a small model meets them."""
    monkeypatch.setattr(limit, value)
    src = tmp_path / "chain.mo"
    src.write_text(CHAIN)
    with pytest.raises(StructuralError, match=expect):
        B.build(["Chain"], [src], tmp_path / "build")
    assert not (tmp_path / "build").exists() or not list((tmp_path / "build").glob("*.fmu"))
