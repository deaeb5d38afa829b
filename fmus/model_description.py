"""modelDescription.xml (FMI 2.0) for one generated model, CS and ME in one file.

ModelStructure dependencies come from the structural sparsity of the generated
Jacobians, so a master that uses them (sparse Jacobians, algebraic-loop detection) sees
the model's true coupling.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import casadi as ca
import numpy as np

from . import units as U
from .codegen import Layout
from .ode import ExplicitModel

GENERATOR = "cocrip-fmus (pymoca + CasADi + FMI 2.0 C wrapper)"


def _rows_deps(jac: ca.SX, cols_to_var: list[int]) -> list[list[int]]:
    sp = jac.sparsity()
    rows, cols = sp.get_triplet()
    deps: list[set[int]] = [set() for _ in range(jac.size1())]
    for r, c in zip(rows, cols):
        deps[r].add(cols_to_var[c])
    return [sorted(d) for d in deps]


def structure(m: ExplicitModel, lay: Layout) -> dict[str, list[tuple[int, list[int]]]]:
    """(1-based variable index, 1-based dependency indices) per ModelStructure list."""
    nx = lay.nx
    run_cols = [lay.states[i] + 1 for i in range(nx)] + [lay.inputs[i] + 1 for i in range(lay.nu)]
    run = _rows_deps(ca.jacobian(ca.vertcat(m.xdot, m.z), ca.vertcat(m.x, m.u)), run_cols)
    z_first = nx  # row offset of z in `run`
    var_index = {v.index: k + 1 for k, v in enumerate(lay.variables)}
    out: dict[str, list[tuple[int, list[int]]]] = {"Outputs": [], "Derivatives": [], "InitialUnknowns": []}
    for k in sorted(lay.outputs):
        v = lay.variables[k]
        if v.index < nx:  # a state that is an output depends on itself only
            out["Outputs"].append((k + 1, [k + 1]))
        else:
            out["Outputs"].append((k + 1, run[z_first + v.index - (2 * nx + lay.nu)]))
    for i, k in enumerate(lay.derivatives):
        out["Derivatives"].append((k + 1, run[i]))

    # At initialization the knowns are inputs, exact states and independent parameters.
    calc_syms = m.p[m.n_p_independent:]
    exact = [i for i in range(nx) if not m.x0_calculated[i]]
    calcx = [i for i in range(nx) if m.x0_calculated[i]]
    p_ind = m.p[: m.n_p_independent]
    x0 = m.x0
    if calc_syms.numel():
        x0 = ca.substitute(x0, calc_syms, m.p_calc)
    x_init = ca.vertcat(*[x0[i] if m.x0_calculated[i] else m.x[i] for i in range(nx)]) if nx else m.x

    def at_init(e: ca.SX) -> ca.SX:
        if calc_syms.numel():
            e = ca.substitute(e, calc_syms, m.p_calc)
        return ca.substitute(e, m.x, x_init) if nx else e

    pvars = [k for k, v in enumerate(lay.variables) if v.causality == "parameter" and v.name != "solver_max_step"]
    known = ca.vertcat(ca.vertcat(*[m.x[i] for i in exact]) if exact else ca.SX(0, 1), m.u, p_ind)
    known_idx = [lay.states[i] + 1 for i in exact] + [k + 1 for k in lay.inputs] + [k + 1 for k in pvars]
    unknowns: list[tuple[int, ca.SX]] = []
    for k in sorted(lay.outputs):
        v = lay.variables[k]
        if v.index < nx:
            if m.x0_calculated[v.index]:
                unknowns.append((k + 1, x_init[v.index]))
        else:
            unknowns.append((k + 1, m.z[v.index - (2 * nx + lay.nu)]))
    for i in calcx:
        if lay.states[i] not in lay.outputs:
            unknowns.append((lay.states[i] + 1, x_init[i]))
    for i, k in enumerate(lay.derivatives):
        unknowns.append((k + 1, m.xdot[i]))
    for j in range(calc_syms.numel()):
        k = var_index[2 * nx + lay.nu + lay.nz + m.n_p_independent + j] - 1
        unknowns.append((k + 1, m.p_calc[j]))
    unknowns.sort(key=lambda t: t[0])
    if unknowns:
        exprs = at_init(ca.vertcat(*[e for _, e in unknowns]))
        deps = _rows_deps(ca.jacobian(exprs, known), known_idx) if known.numel() else [[] for _ in unknowns]
        out["InitialUnknowns"] = [(idx, d) for (idx, _), d in zip(unknowns, deps)]
    return out


# FMI 2.0 (section 2.2.7): the initial values a causality allows, per variability (None:
# the attribute must not be given).
_INITIAL: dict[str, tuple[str, ...] | None] = {
    "parameter": ("exact",), "calculatedParameter": ("calculated", "approx"), "input": None,
    "output": ("calculated", "exact", "approx"), "local": ("calculated", "exact", "approx"), "independent": None,
}


def check_initial(v) -> None:
    """A variable's causality, initial and start as FMI 2.0 allows them together: start
    given exactly when initial is exact or approx, or for an input."""
    allowed = _INITIAL[v.causality]
    if allowed is None:
        ok = v.initial is None and (v.start is not None) is (v.causality == "input")
    else:
        ok = v.initial in allowed and (v.start is not None) is (v.initial in ("exact", "approx"))
    if not ok:
        raise ValueError(f"variable '{v.name}': causality {v.causality}, initial {v.initial}, start {v.start} is not "
                         "a combination FMI 2.0 allows (a compiler error)")


def default_experiment(experiment: dict[str, float]) -> dict[str, str]:
    """DefaultExperiment's attributes from the class's experiment annotation."""
    names = {"StartTime": "startTime", "StopTime": "stopTime", "Tolerance": "tolerance", "Interval": "stepSize"}
    return {names[k]: repr(float(v)) for k, v in experiment.items() if k in names}


def _fmt(x: float) -> str:
    return repr(float(x)) if isinstance(x, float) else str(x)


def build_xml(m: ExplicitModel, lay: Layout, identifier: str, guid: str, description: str) -> bytes:
    return write_xml(m.flat.class_name, lay, identifier, guid, description, structure(m, lay),
                     default_experiment(m.flat.experiment))


def write_xml(model_name: str, lay: Layout, identifier: str, guid: str, description: str,
              model_structure: dict[str, list[tuple[int, list[int]]]], experiment: dict[str, str],
              model_exchange: bool = True) -> bytes:
    """The modelDescription of a wrapper-built FMU: CS (and ME unless model_exchange is
    False, as for a discrete-time model, which then provides no directional derivatives)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model_name, "guid": guid,
        "description": description, "generationTool": GENERATOR,
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0",
    })
    common = {"modelIdentifier": identifier, "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
              "providesDirectionalDerivative": "true" if model_exchange else "false",
              "canNotUseMemoryManagementFunctions": "false"}
    if model_exchange:
        ET.SubElement(root, "ModelExchange", {**common, "completedIntegratorStepNotNeeded": "true"})
    ET.SubElement(root, "CoSimulation", {**common, "canHandleVariableCommunicationStepSize": "true",
                                          "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0",
                                          "canRunAsynchronuously": "false"})
    used = sorted({v.unit for v in lay.variables if v.unit})
    if used:
        ud = ET.SubElement(root, "UnitDefinitions")
        for name in used:
            ue = ET.SubElement(ud, "Unit", {"name": name})
            try:
                be = U.base_exponents(name)
            except U.UnitError:
                be = None
            if be is not None:
                factor, exps = be
                attrs = {b: str(e) for b, e in exps.items()}
                if factor != 1.0:
                    attrs["factor"] = repr(factor)
                ET.SubElement(ue, "BaseUnit", attrs)
            if name == "rad" or name.startswith("rad/"):
                ET.SubElement(ue, "DisplayUnit", {"name": "deg" + name[3:], "factor": repr(180.0 / np.pi)})
    cats = ET.SubElement(root, "LogCategories")
    for c, d in (("logEvents", "events and mode changes"), ("logStatusWarning", "warnings"),
                 ("logStatusError", "errors"), ("logAll", "everything")):
        ET.SubElement(cats, "Category", {"name": c, "description": d})
    if experiment:
        ET.SubElement(root, "DefaultExperiment", experiment)
    mv = ET.SubElement(root, "ModelVariables")
    for v in lay.variables:
        check_initial(v)
        attrs = {"name": v.name, "valueReference": str(v.vr), "causality": v.causality, "variability": v.variability}
        if v.description:
            attrs["description"] = v.description
        if v.initial:
            attrs["initial"] = v.initial
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs: dict[str, str] = {}
        if v.fmi_type == "Real":
            if v.unit:
                tattrs["unit"] = v.unit
            if v.derivative_of is not None:
                tattrs["derivative"] = str(v.derivative_of)
            for key in ("min", "max", "nominal"):
                if getattr(v, key) is not None:
                    tattrs[key] = _fmt(float(getattr(v, key)))
        if v.start is not None:
            tattrs["start"] = ("true" if v.start else "false") if v.fmi_type == "Boolean" else _fmt(v.start)
        ET.SubElement(sv, v.fmi_type, tattrs)
    ms = ET.SubElement(root, "ModelStructure")
    for section, items in model_structure.items():
        if not items:
            continue
        se = ET.SubElement(ms, section)
        for idx, deps in items:
            ET.SubElement(se, "Unknown", {"index": str(idx), "dependencies": " ".join(map(str, deps))})
    ET.indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8")
