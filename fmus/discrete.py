"""FMI 2.0 Co-Simulation FMUs of discrete-time models, through the shared wrapper.

A DiscreteModel is a map x(t + h) = F(t, x, u, p, h) with outputs z over the step, as
CasADi Functions (the robot-in-pipe model's compiled block is one). The wrapper, built
with MDL_DISCRETE, applies it in fmi2DoStep in blocks of at most `solver_max_step`
(model_interface.h); everything else (value access, FMU states, the FMI state machine)
is the wrapper every Modelica-built FMU uses. The FMU has no Model Exchange interface.

    build_discrete(model, out_fmu) -> BuildResult   (reused when its GUID is unchanged)
"""
from __future__ import annotations

import hashlib
import math
import shutil
import tempfile
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .build import (
    C_DIR,
    GUID_PLACEHOLDER,
    BuildResult,
    _add_source_files,
    _finish,
    _Prepared,
    _read_key,
    _wrapper_object,
)
from .codegen import POSITIVE_MIN, FmiVar, Layout, c_tables
from .model_description import write_xml

DEFINES = ("MDL_DISCRETE",)
WRAPPER_SOURCE = "fmi2_wrapper_discrete.c"


@dataclass(frozen=True)
class Signal:
    """An input, output or Real parameter: name, unit, start, description; `mean` (an
    output) averages it over the blocks of a step; min/max bound a parameter."""

    name: str
    unit: str = ""
    start: float = 0.0
    description: str = ""
    mean: bool = False
    min: float | None = None
    max: float | None = None


@dataclass
class DiscreteModel:
    """step: (t, x, u, p, h) -> (x after h, z); output: (t, x, u, p) -> z at the present
    state. x0 is the start state; max_step the largest block of fmi2DoStep."""

    name: str
    description: str
    x0: np.ndarray
    inputs: Sequence[Signal]
    outputs: Sequence[Signal]
    parameters: Sequence[Signal]
    step: ca.Function
    output: ca.Function
    max_step: float
    max_step_description: str = "largest block of fmi2DoStep"
    experiment: dict[str, str] = field(default_factory=dict)

    @property
    def nx(self) -> int:
        return int(np.size(self.x0))


def _layout(m: DiscreteModel) -> Layout:
    nx, nu, nz, np_ = m.nx, len(m.inputs), len(m.outputs), len(m.parameters)
    variables: list[FmiVar] = []
    for i, s in enumerate(m.inputs):
        variables.append(FmiVar(s.name, 2 * nx + i, "Real", "input", "continuous", None, s.start, s.unit or None,
                                s.description, 2 * nx + i))
    for i, s in enumerate(m.outputs):
        k = 2 * nx + nu + i
        variables.append(FmiVar(s.name, k, "Real", "output", "continuous", "calculated", None, s.unit or None,
                                s.description, k))
    base = 2 * nx + nu + nz
    for i, s in enumerate(m.parameters):
        variables.append(FmiVar(s.name, base + i, "Real", "parameter", "fixed", "exact", float(s.start),
                                s.unit or None, s.description, base + i, min=s.min, max=s.max))
    variables.append(FmiVar("solver_max_step", base + np_, "Real", "parameter", "fixed", "exact", m.max_step, "s",
                            m.max_step_description, base + np_, min=POSITIVE_MIN))
    return Layout(variables, [], [], list(range(nu, nu + nz)), list(range(nu)), nx, nu, nz, np_, np_)


def _structure(m: DiscreteModel, lay: Layout) -> dict[str, list[tuple[int, list[int]]]]:
    """After a step the outputs are that step's: no dependencies. At initialization they
    follow from the start state and the inputs, by the structural sparsity of `output`."""
    sp = m.output.sparsity_jac(2, 0)
    rows, cols = sp.get_triplet()
    deps: list[set[int]] = [set() for _ in m.outputs]
    for r, c in zip(rows, cols):
        deps[r].add(lay.inputs[c] + 1)
    outs = [k + 1 for k in lay.outputs]
    return {"Outputs": [(k, []) for k in outs],
            "InitialUnknowns": [(k, sorted(d)) for k, d in zip(outs, deps)]}


def _model_c(m: DiscreteModel, lay: Layout, guid: str) -> str:
    t, h = ca.MX.sym("t"), ca.MX.sym("h")
    x, u, p = ca.MX.sym("x", m.nx), ca.MX.sym("u", lay.nu), ca.MX.sym("p", lay.np_)
    args = [t, x, u, p]
    x_next, z_step = m.step(t, x, u, p, h)
    funcs = [
        ca.Function("mdl_f", args, [ca.MX.zeros(m.nx)]),         # unused: there is no der(x)
        ca.Function("mdl_g", args, [ca.densify(m.output(t, x, u, p))]),
        ca.Function("mdl_jac", args, [ca.MX.zeros(1)]),            # unused: no directional derivatives
        ca.Function("mdl_pcalc", args, [ca.MX.zeros(0)]),
        ca.Function("mdl_x0", args, [ca.MX(ca.DM(np.asarray(m.x0, dtype=float)))]),
        ca.Function("mdl_map", [t, x, u, p, h], [ca.densify(x_next), ca.densify(z_step)]),
    ]
    cg = ca.CodeGenerator("model.c", {"with_header": False, "with_export": False, "casadi_int": "long long int"})
    for fn in funcs:
        cg.add(fn)
    tables = c_tables(guid, m.name, lay, m.max_step, np.asarray(m.x0, dtype=float), [0] * m.nx,
                      [s.start for s in m.inputs], [s.start for s in m.parameters],
                      [-math.inf if s.min is None else s.min for s in m.parameters],
                      [math.inf if s.max is None else s.max for s in m.parameters], [0] * lay.np_)
    mean = "const int MDL_Z_MEAN[] = {" + ", ".join(str(int(s.mean)) for s in m.outputs) + "};\n"
    return cg.dump() + "\n/* ---- model tables ---- */\n" + tables + mean


def build_discrete(m: DiscreteModel, out_fmu: Path) -> BuildResult:
    """The FMU of a discrete-time model at out_fmu, rebuilt only when it changed."""
    lay = _layout(m)
    structure = _structure(m, lay)
    xml0 = write_xml(m.name, lay, m.name, GUID_PLACEHOLDER, m.description, structure, m.experiment,
                     model_exchange=False)
    code0 = _model_c(m, lay, GUID_PLACEHOLDER)
    digest = hashlib.sha256(code0.encode() + (C_DIR / "fmi2_wrapper.c").read_bytes() + xml0)
    guid = "{" + str(uuid.UUID(bytes=digest.digest()[:16])) + "}"
    result = BuildResult(m.name, Path(out_fmu), True, guid, m.nx)
    if result.fmu.exists() and _read_key(result.fmu).get("guid") == guid:
        return result
    result.cached = False
    tmp = tempfile.TemporaryDirectory(prefix=f"fmu-{m.name}-")
    src = Path(tmp.name) / "sources"
    src.mkdir()
    (src / "model.c").write_text(code0.replace(GUID_PLACEHOLDER, guid))
    shutil.copy(C_DIR / "fmi2_wrapper.c", src)
    shutil.copy(C_DIR / "model_interface.h", src)
    (src / WRAPPER_SOURCE).write_text("/* The shared wrapper for a discrete-time model (model_interface.h). */\n"
                                      "#define MDL_DISCRETE 1\n#include \"fmi2_wrapper.c\"\n")
    xml = _add_source_files(write_xml(m.name, lay, m.name, guid, m.description, structure, m.experiment,
                                      model_exchange=False), (WRAPPER_SOURCE, "model.c"))
    return _finish(_Prepared(result, tmp, xml, None), _wrapper_object(result.fmu.parent / ".obj", DEFINES),
                   DEFINES)
