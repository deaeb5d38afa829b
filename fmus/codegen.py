"""Explicit ODE -> model.c: CasADi-generated functions plus the tables of model_interface.h.

Also fixes the variable layout (value references) shared by the C code and
modelDescription.xml, so that both are produced from one list.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypedDict

import casadi as ca

from .ode import ExplicitModel

DEFAULT_MAX_STEP = 1e-4  # s; RK4 substep of doStep, tunable per instance
# min of a strictly positive parameter, as the Modelica Standard Library writes it
# (Modelica.Constants.small): Modelica's and FMI's min is inclusive.
POSITIVE_MIN = 1e-60


@dataclass
class FmiVar:
    """One variable of the FMU, in modelDescription order."""

    name: str
    vr: int  # value reference within its FMI type
    fmi_type: str  # Real | Integer | Boolean
    causality: str
    variability: str
    initial: str | None
    start: float | None
    unit: str | None
    description: str
    index: int  # index into the C array r[]
    derivative_of: int | None = None  # 1-based ModelVariables index of the state
    min: float | None = None          # the Modelica min/max/nominal attributes (Real variables)
    max: float | None = None
    nominal: float | None = None
    deps: list[int] = field(default_factory=list)


@dataclass
class Layout:
    variables: list[FmiVar]
    states: list[int]  # positions in `variables` (0-based) of states
    derivatives: list[int]
    outputs: list[int]
    inputs: list[int]
    nx: int
    nu: int
    nz: int
    np_: int
    np_ind: int


class _Bounds(TypedDict, total=False):
    min: float | None
    max: float | None
    nominal: float | None


def _bounds(v) -> _Bounds:
    return {"min": v.min, "max": v.max, "nominal": v.nominal}


def _num(v) -> float:
    return float(ca.DM(ca.evalf(v))) if isinstance(v, (ca.SX, ca.MX)) else float(v)


def make_layout(m: ExplicitModel) -> Layout:
    f = m.flat
    nx, nu, nz, np_ = m.x.numel(), m.u.numel(), m.z.numel(), m.p.numel()
    np_ind = m.n_p_independent
    vars_: list[FmiVar] = []
    states, derivs, outputs, inputs = [], [], [], []

    for i, v in enumerate(f.states):
        states.append(len(vars_))
        calc = m.x0_calculated[i]
        vars_.append(FmiVar(v.name, i, "Real", "local", "continuous", "calculated" if calc else "exact",
                            None if calc else float(v.start or 0.0), v.unit, v.description, i, **_bounds(v)))
    for i, v in enumerate(f.derivatives):
        derivs.append(len(vars_))
        vars_.append(FmiVar(v.name, nx + i, "Real", "local", "continuous", "calculated", None, v.unit,
                            v.description, nx + i, derivative_of=states[i] + 1))
    for i, v in enumerate(f.inputs):
        inputs.append(len(vars_))
        start: float | None = v.start if isinstance(v.start, float) else 0.0
        vars_.append(FmiVar(v.name, 2 * nx + i, "Real", "input", "continuous", None, start, v.unit,
                            v.description, 2 * nx + i, **_bounds(v)))
    for i, v in enumerate(f.algebraics):
        if v.is_output:
            outputs.append(len(vars_))
        vars_.append(FmiVar(v.name, 2 * nx + nu + i, "Real", "output" if v.is_output else "local",
                            "continuous", "calculated", None, v.unit, v.description, 2 * nx + nu + i, **_bounds(v)))
    counters = {"Real": 2 * nx + nu + nz, "Integer": 0, "Boolean": 0}
    base = 2 * nx + nu + nz
    for i, v in enumerate(m.parameters):
        t = {bool: "Boolean", int: "Integer"}.get(v.python_type, "Real")
        calc = i >= np_ind
        vr = base + i if t == "Real" else counters[t]
        if t != "Real":
            counters[t] += 1
        start = None if calc else (_num(v.start) if t == "Real" else int(round(_num(v.start))))
        vars_.append(FmiVar(v.name, vr, t, "calculatedParameter" if calc else "parameter",
                            "tunable", "calculated" if calc else "exact", start, v.unit, v.description, base + i,
                            **(_bounds(v) if t == "Real" else {})))
    vars_.append(FmiVar("solver_max_step", base + np_, "Real", "parameter", "tunable", "exact", DEFAULT_MAX_STEP,
                        "s", "largest RK4 substep of fmi2DoStep (Co-Simulation)", base + np_, min=POSITIVE_MIN))
    # A top-level output that is a state has no algebraic copy: expose the state itself,
    # with the initial it has as a state (exact: its start value is where it starts).
    for i, v in enumerate(f.states):
        if v.is_output:
            vars_[states[i]].causality = "output"
            outputs.append(states[i])
    return Layout(vars_, states, derivs, outputs, inputs, nx, nu, nz, np_, np_ind)


def _c_double(v) -> str:
    v = float(v)
    return repr(v) if math.isfinite(v) else ("INFINITY" if v > 0 else "-INFINITY")


def _c_array(ctype: str, name: str, values) -> str:
    vals = list(values) or [0]
    fmt = _c_double if ctype == "double" else (lambda v: str(int(v)))
    body = ", ".join(fmt(v) for v in vals)
    return f"const {ctype} {name}[] = {{{body}}};\n"


def _c_string(s: str) -> str:
    return json.dumps(s)  # JSON string escaping is valid C for ASCII names


def generate_c(m: ExplicitModel, layout: Layout, guid: str, identifier: str, path: Path) -> None:
    t, x, u, p = m.t, m.x, m.u, m.p
    args = [t, x, u, p]
    jac = ca.jacobian(ca.vertcat(m.xdot, m.z), ca.vertcat(x, u))   # sparse: code only for its nonzeros
    funcs = [
        ca.Function("mdl_f", args, [ca.densify(m.xdot)]),
        ca.Function("mdl_g", args, [ca.densify(m.z)]),
        ca.Function("mdl_jac", args, [jac]),
        ca.Function("mdl_pcalc", args, [ca.densify(m.p_calc)]),
        ca.Function("mdl_x0", args, [ca.densify(m.x0)]),
    ]
    cg = ca.CodeGenerator("model.c", {"with_header": False, "with_export": False, "casadi_int": "long long int"})
    for fn in funcs:
        cg.add(fn)
    code = cg.dump()
    ptypes = [{bool: 2, int: 1}.get(v.python_type, 0) for v in m.parameters]
    x_start = [(_num(v.start) if not c else 0.0) for v, c in zip(m.flat.states, m.x0_calculated)]
    independent = m.parameters[: m.n_p_independent]
    tables = c_tables(guid, identifier, layout, DEFAULT_MAX_STEP, x_start, [int(c) for c in m.x0_calculated],
                      [v.start if isinstance(v.start, float) else 0.0 for v in m.flat.inputs],
                      [_num(v.start) for v in independent],
                      [-math.inf if v.min is None or v.python_type is not float else v.min for v in independent],
                      [math.inf if v.max is None or v.python_type is not float else v.max for v in independent],
                      ptypes)
    path.write_text(code + "\n/* ---- model tables ---- */\n" + tables)


def c_tables(guid: str, identifier: str, layout: Layout, max_step: float, x_start, x_calc, u_start,
             p_start, p_min, p_max, ptypes) -> str:
    """The tables of model_interface.h for one model."""
    int_p = [i for i, tcode in enumerate(ptypes) if tcode == 1]
    bool_p = [i for i, tcode in enumerate(ptypes) if tcode == 2]
    names = [""] * (2 * layout.nx + layout.nu + layout.nz + layout.np_ + 1)
    for v in layout.variables:
        names[v.index] = v.name
    return "".join([
        '#include "model_interface.h"\n',
        f"const char *const MDL_GUID = {_c_string(guid)};\n",
        f"const char *const MDL_IDENTIFIER = {_c_string(identifier)};\n",
        f"const int MDL_NX = {layout.nx}, MDL_NU = {layout.nu}, MDL_NZ = {layout.nz}, "
        f"MDL_NP = {layout.np_}, MDL_NP_IND = {layout.np_ind};\n",
        f"const int MDL_N_INT = {len(int_p)}, MDL_N_BOOL = {len(bool_p)};\n",
        f"const double MDL_MAX_STEP_DEFAULT = {max_step!r};\n",
        _c_array("double", "MDL_X_START", x_start),
        _c_array("int", "MDL_X_CALC", x_calc),
        _c_array("double", "MDL_U_START", u_start),
        _c_array("double", "MDL_P_START", p_start),
        _c_array("double", "MDL_P_MIN", p_min),
        _c_array("double", "MDL_P_MAX", p_max),
        _c_array("int", "MDL_P_TYPE", ptypes),
        _c_array("int", "MDL_INT_P", int_p),
        _c_array("int", "MDL_BOOL_P", bool_p),
        "const char *const MDL_NAMES[] = {" + ", ".join(_c_string(n) for n in names) + "};\n",
    ])
