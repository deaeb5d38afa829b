"""Modelica source -> flattened symbolic DAE (pymoca parse and flatten, CasADi SX).

The result, `FlatModel`, is the residual form 0 = F(t, x, der(x), z, u, p) with the
metadata an FMU needs (units, descriptions, start values, causality). Everything that
pymoca would reject with a cryptic message is caught here first and reported with the
file, line or class and the construct, so that a user knows what to change.
"""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
import pymoca.parser
from pymoca import ast
from pymoca.backends.casadi import generator as pmgen
from pymoca.backends.casadi._options import _merge_default_options
from pymoca.tree import ModelicaSemanticError

from . import units
from .errors import ModelicaSyntaxError, UnknownClass, UnsupportedConstruct
from .flat_repairs import flatten, nodes

# Operators that need events, clocks or memory: the explicit-ODE pipeline has none.
_DISCRETE_OPERATORS = {
    "pre": "discrete memory",
    "edge": "discrete memory",
    "change": "discrete memory",
    "reinit": "state reset",
    "sample": "sampling",
    "initial": "event",
    "terminal": "event",
    "terminate": "event",
    "delay": "time delay",
    "assert": "assertion",
    "spatialDistribution": "transport delay",
    "cardinality": "connection introspection",
}
_ADVICE = (
    "the FMU back end builds a continuous explicit ODE without events: write the logic "
    "as continuous equations (smooth or continuous saturations, PI loops in continuous "
    "form) or move discrete logic into the drive emulation in Python"
)


@dataclass
class Source:
    path: Path
    text: str


@dataclass
class Variable:
    """One scalar model variable with its FMI-relevant metadata."""

    name: str
    sym: ca.SX
    unit: str | None = None
    description: str = ""
    start: float | ca.SX | None = None  # number, expression of parameters, or None
    python_type: type = float
    min: float | None = None
    max: float | None = None
    nominal: float | None = None      # > 0 when declared (Modelica's nominal attribute)
    is_output: bool = False


@dataclass
class FlatModel:
    class_name: str
    description: str
    t: ca.SX
    states: list[Variable]
    derivatives: list[Variable]
    algebraics: list[Variable]
    inputs: list[Variable]
    parameters: list[Variable]  # start = numeric value or expression of parameters
    residuals: ca.SX  # F(t, x, der(x), z, u, p), one row per equation
    initial_residuals: ca.SX
    equation_text: list[str] = field(default_factory=list)
    sources: list[Source] = field(default_factory=list)
    # annotation(experiment(...)): StartTime, StopTime, Interval, Tolerance as given (s, -)
    experiment: dict[str, float] = field(default_factory=dict)


def find_sources(paths: Iterable[Path | str]) -> list[Path]:
    """All .mo files below the given files/directories, in a stable order."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(p.rglob("*.mo")))
        elif p.is_file():
            files.append(p)
        else:
            raise FileNotFoundError(f"Modelica source '{p}' does not exist")
    if not files:
        raise FileNotFoundError(f"no .mo files found in {', '.join(map(str, paths))}")
    return files


_CLASS_HEAD = re.compile(r"^\s*(?:partial\s+|encapsulated\s+)*(model|block|class|function)\s+(\w+)")


def _enclosing_line(lines: Sequence[str], line_no: int) -> int:
    """0-based index of the class header above 1-based line_no (0 if none)."""
    for i in range(line_no - 1, -1, -1):
        if _CLASS_HEAD.match(lines[i]):
            return i
    return 0


def _enclosing_class(lines: Sequence[str], line_no: int) -> str:
    m = _CLASS_HEAD.match(lines[_enclosing_line(lines, line_no)]) if lines else None
    return m.group(2) if m else "?"


def parse_sources(files: Sequence[Path]) -> tuple[ast.Tree, list[Source]]:
    """Parse every file into one pymoca tree; syntax errors name file, line and column."""
    tree: ast.Tree | None = None
    sources = []
    for path in files:
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise ModelicaSyntaxError(f"{path}: not a Modelica text file (byte {exc.start} is not UTF-8)") from None
        except OSError as exc:
            raise ModelicaSyntaxError(f"{path}: cannot be read ({exc.strerror or exc})") from None
        sources.append(Source(path, text))
        try:
            parsed = pymoca.parser.parse(text, bypass_cache=True)
        except pymoca.parser.ModelicaSyntaxError as exc:
            _, line, col, err_text = exc.args[1][:4]
            raise ModelicaSyntaxError(
                f"{path}:{line}:{col}: Modelica syntax error: {exc.args[0]}\n    {err_text.strip()}"
            ) from None
        except NotImplementedError as exc:
            lines = text.splitlines()
            for i, ln in enumerate(lines, 1):
                if re.match(r"^\s*(initial\s+)?algorithm\b", ln):
                    cls = _enclosing_class(lines, i)
                    raise UnsupportedConstruct(
                        f"{path}:{i}: 'algorithm' section in class '{cls}' is not supported "
                        f"(algorithms are allowed inside functions only): {_ADVICE}"
                    ) from None
            raise UnsupportedConstruct(f"{path}: {exc}") from None
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    assert tree is not None
    return tree, sources


def _locate(sources: list[Source] | None, pattern: str) -> str:
    """'file:line: ' of the first line matching pattern, outside functions, or ''."""
    for src in sources or []:
        lines = src.text.splitlines()
        for i, ln in enumerate(lines, 1):
            if re.match(pattern, ln):
                m = _CLASS_HEAD.match(lines[_enclosing_line(lines, i)])
                if not (m and m.group(1) == "function"):
                    return f"{src.path}:{i}: "
    return ""


def _all_classes(node: ast.Class, prefix: str = "") -> Iterable[tuple[str, ast.Class]]:
    for name, c in node.classes.items():
        full = f"{prefix}{name}"
        yield full, c
        yield from _all_classes(c, full + ".")


def lookup_class(tree: ast.Tree, class_name: str) -> ast.Class:
    node: ast.Class = tree
    for part in class_name.split("."):
        if part not in node.classes:
            known = [n for n, c in _all_classes(tree) if c.type in ("model", "block", "class")]
            close = difflib.get_close_matches(class_name, known, n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else (
                f"; known models/blocks: {', '.join(known[:12])}" if known else "")
            raise UnknownClass(f"class '{class_name}' not found in the Modelica sources{hint}")
        node = node.classes[part]
    if node.type not in ("model", "block", "class"):
        raise UnknownClass(
            f"'{class_name}' is a {node.type}, not a model or block: only models and blocks "
            "can become FMUs")
    if node.partial:
        raise UnknownClass(f"'{class_name}' is partial: build a model that extends it")
    return node


def _scan_unsupported(node, class_name: str) -> None:
    """Walk the flattened class and reject event/discrete constructs by name."""
    for n in nodes(node):
        if isinstance(n, (ast.WhenEquation, ast.WhenStatement)):
            raise UnsupportedConstruct(f"'when' clause in class '{class_name}' is not supported: {_ADVICE}")
        if isinstance(n, ast.Expression):
            op = n.operator.name if isinstance(n.operator, ast.ComponentRef) else n.operator
            if op in _DISCRETE_OPERATORS:
                raise UnsupportedConstruct(
                    f"'{op}()' ({_DISCRETE_OPERATORS[op]}) in class '{class_name}' is not supported: {_ADVICE}")


class _Generator(pmgen.Generator):
    """pymoca's CasADi generator plus the built-ins it does not map.

    noEvent/smooth only steer event handling, which this back end does not do, so they are
    identities; homotopy takes its actual expression (no homotopy-based initialization).
    """

    def exitExpression(self, tree):
        op = tree.operator.name if isinstance(tree.operator, ast.ComponentRef) else tree.operator
        args = tree.operands
        if op == "noEvent" and len(args) == 1:
            self.src[tree] = self.get_mx(args[0])
        elif op == "smooth" and len(args) == 2:
            self.src[tree] = self.get_mx(args[1])
        elif op == "homotopy" and len(args) == 2:
            self.src[tree] = self.get_mx(args[0])
        elif op == "atan2" and len(args) == 2:
            self.src[tree] = ca.atan2(ca.MX(self.get_mx(args[0])), ca.MX(self.get_mx(args[1])))
        elif op in ("mod", "rem") and len(args) == 2:
            a, b = ca.MX(self.get_mx(args[0])), ca.MX(self.get_mx(args[1]))
            q = ca.floor(a / b) if op == "mod" else ca.sign(a / b) * ca.floor(ca.fabs(a / b))
            self.src[tree] = a - q * b
        else:
            super().exitExpression(tree)


def _number(v) -> float | None:
    if isinstance(v, (bool, np.bool_)):
        return float(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        return None if np.isnan(v) else float(v)
    if isinstance(v, (ca.MX, ca.DM)) and ca.MX(v).is_constant():
        return float(ca.DM(ca.evalf(v)))
    return None


def _finite(v) -> float | None:
    n = _number(v)
    return n if n is not None and np.isfinite(n) else None


def _positive(v) -> float | None:
    n = _finite(v)
    return n if n is not None and n > 0 else None   # pymoca's 0: no nominal declared


EXPERIMENT_KEYS = ("StartTime", "StopTime", "Interval", "Tolerance")


def experiment_of(cls: ast.Class) -> dict[str, float]:
    """The numbers of the class's annotation(experiment(...)) (MLS 18.4), by key."""
    out: dict[str, float] = {}
    for arg in getattr(cls.annotation, "arguments", None) or []:
        em = arg.value
        if not isinstance(em, ast.ElementModification) or em.component.name != "experiment":
            continue
        for mod in em.modifications:
            for a in getattr(mod, "arguments", []):
                key = a.value.component.name
                values = [_number(m.value) for m in a.value.modifications if isinstance(m, ast.Primary)]
                if key in EXPERIMENT_KEYS and values and values[0] is not None:
                    out[key] = float(values[0])
    return out


def _meta(sym: ast.Symbol | None) -> tuple[str | None, str]:
    if sym is None:
        return None, ""
    unit = sym.unit.value if isinstance(sym.unit, ast.Primary) else None
    return (unit or None), (sym.comment or "").strip()


def flatten_class(tree: ast.Tree, class_name: str, sources: list[Source] | None = None) -> FlatModel:
    """Flatten `class_name` to a scalar SX residual form with metadata."""
    cls = lookup_class(tree, class_name)
    flat = _pymoca_flat(tree, class_name, sources)
    model = _casadi_model(flat, class_name)
    meta = flat.classes[class_name].symbols
    sx = _Scalar(model, class_name)

    def make(vs, key: str, with_start: bool = True) -> list[Variable]:
        out = []
        for k, v in enumerate(vs):
            name = v.symbol.name()
            unit, desc = _meta(meta.get(name))
            out.append(Variable(
                name=name, sym=sx.syms[key][k], unit=unit, description=desc,
                start=sx.start_of(v) if with_start else None, python_type=v.python_type,
                min=_finite(v.min), max=_finite(v.max), nominal=_positive(v.nominal),
                is_output="output" in getattr(v, "prefixes", [])))
        return out

    states = make(model.states, "x")
    derivs = make(model.der_states, "dx", with_start=False)
    for d, s in zip(derivs, states):
        d.unit = units.per_second(s.unit)
        d.description = f"der({s.name})"
    algs = make(model.alg_states, "z")
    inputs = make(model.inputs, "u")
    params = make(model.parameters, "p", with_start=False)
    for pv, v in zip(params, model.parameters):
        pv.start = sx.parameter_value(pv.name, v)
    outputs = set(model.outputs)
    for v in states + algs:
        v.is_output = v.name in outputs
    return FlatModel(
        class_name=class_name, description=(cls.comment or "").strip(), t=sx.syms["t"],
        states=states, derivatives=derivs, algebraics=algs, inputs=inputs, parameters=params,
        residuals=sx.residuals, initial_residuals=sx.initial_residuals,
        equation_text=[str(e) for e in model.equations], sources=sources or [], experiment=experiment_of(cls))


def _pymoca_flat(tree: ast.Tree, class_name: str, sources: list[Source] | None) -> ast.Tree:
    """pymoca's flattened tree of the class; what it cannot flatten, and the constructs
    the compiler does not support, refused naming the source line."""
    try:
        flat = flatten(tree, class_name)
    except ModelicaSemanticError as exc:  # an unknown type, a missing component, ...
        m = re.match(r"Type (\S+) of symbol (\S+) not found", str(exc))
        where = _locate(sources, rf"^\s*(\w+\s+)*{re.escape(m.group(1))}\s+{re.escape(m.group(2).split('.')[-1])}\b") \
            if m else ""
        raise UnknownClass(f"{where}class '{class_name}': {exc}"
                           + (f" (a type must be declared in the loaded sources, e.g. type {m.group(1)} = "
                              "Real(unit=...))" if m else "")) from None
    flat_cls = flat.classes[class_name]
    _scan_unsupported([flat_cls.equations, flat_cls.initial_equations,
                       [s.value for s in flat_cls.symbols.values()]], class_name)
    if flat_cls.statements or flat_cls.initial_statements:
        where = _locate(sources, r"^\s*(initial\s+)?algorithm\b")
        raise UnsupportedConstruct(
            f"{where}'algorithm' section in class "
            f"'{class_name}' is not supported (algorithms are allowed inside functions only): {_ADVICE}")
    return flat


def _casadi_model(flat: ast.Tree, class_name: str):
    """pymoca's CasADi model of the flat tree (vectors expanded to scalars)."""
    gen = _Generator(flat, class_name, _merge_default_options({}))
    try:
        pmgen.GeneratorWalker().walk(gen, flat)
    except Exception as exc:  # pymoca raises bare Exceptions for unknown functions etc.
        msg = str(exc)
        m = re.match(r"Unknown function (\w+)", msg)
        if m:
            raise UnsupportedConstruct(
                f"function '{m.group(1)}' used in class '{class_name}' is unknown to the compiler "
                "(not a Modelica built-in that the pymoca back end maps, and no user function "
                "of that name was loaded)") from None
        raise UnsupportedConstruct(f"class '{class_name}': pymoca could not translate the model: {msg}") from None
    model = gen.model
    if model.string_parameters or model.string_constants:
        names = [str(v) for v in model.string_parameters + model.string_constants]
        raise UnsupportedConstruct(f"String parameters/constants in class '{class_name}' are not supported: {names}")
    if any(v.symbol.numel() != 1 for v in model.states + model.alg_states + model.inputs + model.parameters):
        model.simplify({"expand_vectors": True})
    return model


class _Scalar:
    """The model's MX expressions as scalar SX over one symbol per variable (time, x,
    dx, z, u, p); constants become numbers, parameters stay symbolic (tunable in the FMU)."""

    GROUPS = ("x", "dx", "z", "u", "p", "c")

    def __init__(self, model, class_name: str):
        self.class_name = class_name
        groups = dict(zip(self.GROUPS, (model.states, model.der_states, model.alg_states, model.inputs,
                                        model.parameters, model.constants)))
        self._mx_in = [model.time] + [ca.vertcat(*[v.symbol for v in vs]) if vs else ca.MX(0, 1)
                                      for vs in groups.values()]
        self.syms: dict[str, ca.SX] = {"t": ca.SX.sym("time")}
        for key, vs in groups.items():
            self.syms[key] = ca.vertcat(*[ca.SX.sym(v.symbol.name()) for v in vs]) if vs else ca.SX(0, 1)
        self._sx_in = [self.syms["t"]] + [self.syms[k] for k in groups]
        self._const = []
        for c in model.constants:
            num = _number(c.value)
            if num is None:
                raise UnsupportedConstruct(f"constant '{c.symbol.name()}' in class '{class_name}' has no numeric "
                                           "value")
            self._const.append(num)
        self.residuals = self.sx(model.equations)
        self.initial_residuals = self.sx(model.initial_equations)

    def sx(self, exprs: list) -> ca.SX:
        """The expressions, expanded to SX, with the constants' values in."""
        exprs = [ca.MX(e) for e in exprs]
        if not exprs:
            out = ca.SX(0, 1)
        else:
            f = ca.Function("f", self._mx_in, [ca.vertcat(*exprs)], {"allow_free": False})
            out = f.expand()(*self._sx_in)
        c = self.syms["c"]
        return ca.substitute(out, c, ca.DM(self._const)) if c.numel() else out

    def value(self, expr: ca.MX) -> float | ca.SX:
        """An expression's value: a number when it depends on constants only (a parameter
        bound to 2*pi*f stays independent, settable), else the SX expression."""
        e = self.sx([expr])
        return float(ca.DM(e)) if e.is_constant() else e

    def start_of(self, v) -> float | ca.SX | None:
        n = _number(v.start)
        if n is not None or not isinstance(v.start, ca.MX):
            return n
        return self.value(v.start)

    def parameter_value(self, name: str, v) -> float | ca.SX:
        """A parameter's binding: a number (independent) or an expression (calculated)."""
        n = _number(v.value)
        if n is not None:
            return n
        if isinstance(v.value, ca.MX):
            return self.value(v.value)
        raise UnsupportedConstruct(
            f"parameter '{name}' in class '{self.class_name}' has no value: give it a default "
            "(parameter Real k = ...) so the FMU has a start value")


def load_class(paths: Iterable[Path | str], class_name: str) -> FlatModel:
    """Parse the sources and flatten one class."""
    tree, sources = parse_sources(find_sources(paths))
    return flatten_class(tree, class_name, sources)
