"""Independent reference integrator for flattened Modelica models.

The FMUs are built from an explicit ODE x' = f(x, u, p) that the compiler derives by solving
the flattened equations symbolically. To check them independently, this module never forms
that explicit ODE. It takes pymoca's implicit DAE residual F(t, x, x', z, u, c, p) = 0 as it
comes out of flattening (fmus.flat_repairs: with the declarations pymoca 0.12 drops put
back; only alias variables removed) and hands it to SUNDIALS IDAS through
CasADi as the semi-explicit index-1 DAE

    x' = y_dx,        0 = F(t, x, y_dx, z, u, c, p),

with the algebraic unknowns y = [y_dx; z] found by IDAS's Newton iteration at every step.

Inputs follow co-simulation semantics: over each output interval [t_k, t_k+1) the input
callables are sampled once at t_k and held (what an FMI master does with doStep). Reported
states at t_k+1 therefore correspond to inputs held at u(t_k); algebraic outputs at t_k are
evaluated with u(t_k), i.e. like an FMU's getReal after setReal at t_k.

Public API
----------
load_model(mo_dir, class_name) -> FlatModel       (cached)
simulate_reference(mo_dir, class_name, t_end, inputs=None, parameters=None,
                   outputs=None, dt_out=1e-3, rtol=1e-10, atol=1e-12) -> dict[str, ndarray]
FlatModel.linearize(x=None, u=None, parameters=None) -> (A, B)
rk4_max_stable_step(eigenvalues) -> float
FlatModel.check_sequential() -> list of problems (empty when every unknown can be
    solved, in some order, from one equation that is affine in it: no algebraic loop)
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

InputSpec = Mapping[str, "Callable[[float], float] | float"]


# --------------------------------------------------------------------------- flattening
def _parse_tree(mo_dir: Path):
    """Parse every .mo file below mo_dir and merge them into one pymoca tree.

    Files are merged the way pymoca's own folder loader does it (``within`` clauses place
    each class into its package).
    """
    from pymoca import parser

    tree = None
    files = sorted(p for p in Path(mo_dir).rglob("*.mo"))
    if not files:
        raise FileNotFoundError(f"no .mo files below {mo_dir}")
    for path in files:
        parsed = parser.parse(path.read_text(encoding="utf-8"))
        if parsed is None:
            raise ValueError(f"pymoca could not parse {path}")
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    return tree


def _value_to_float(v) -> float:
    if isinstance(v, (bool, np.bool_)):
        return float(v)
    if isinstance(v, (int, float, np.floating, np.integer)):
        return float(v)
    if isinstance(v, (ca.MX, ca.DM, ca.SX)) and ca.MX(v).is_constant():
        return float(ca.DM(ca.MX(v)))
    raise TypeError


@dataclass
class FlatModel:
    """The flattened DAE of one class, as numeric CasADi functions."""

    class_name: str
    state_names: list[str]
    alg_names: list[str]
    input_names: list[str]
    parameter_names: list[str]
    output_names: list[str]
    #: name -> (kind, index, sign) for every variable name, including eliminated aliases
    lookup: dict[str, tuple[str, int, float]]
    #: F(t, x, dx, z, u, c, p)
    residual: ca.Function
    constants: np.ndarray
    #: parameter name -> MX expression of its declared value (or a number)
    _param_exprs: list = field(repr=False)
    _param_syms: list = field(repr=False)
    _start_exprs: list = field(repr=False)
    _input_defaults: np.ndarray = field(repr=False)
    _sym: dict = field(repr=False)
    _equations: list = field(repr=False)
    _solver: object = field(default=None, repr=False)

    # ----------------------------------------------------------------- parameters
    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def parameter_values(self, overrides: Mapping[str, float] | None = None) -> np.ndarray:
        """Numeric values of all parameters; overrides propagate to dependent parameters.

        A parameter declared as an expression of others (e.g. ``i_max = tau_max/(k_t*ratio)``)
        is recomputed from the overridden values unless it is overridden itself.
        Unknown override names raise KeyError (never silently ignored).
        """
        overrides = dict(overrides or {})
        unknown = [k for k in overrides if k not in self.parameter_names]
        if unknown:
            raise KeyError(f"{self.class_name}: unknown parameter(s) {unknown}")
        exprs = []
        for name, e in zip(self.parameter_names, self._param_exprs):
            exprs.append(ca.MX(float(overrides[name])) if name in overrides else e)
        f = ca.Function("pvals", [ca.vertcat(*self._param_syms)], [ca.vertcat(*exprs)])
        # Fixed-point iteration over the dependency DAG: NaN marks "not yet known" and
        # propagates, so after depth+1 sweeps every value is final.
        vals = np.array(f(np.full(len(exprs), np.nan))).ravel()
        for _ in range(len(exprs) + 1):
            new = np.array(f(vals)).ravel()
            if np.array_equal(new, vals, equal_nan=True):
                break
            vals = new
        if not np.all(np.isfinite(vals)):
            bad = [n for n, v in zip(self.parameter_names, vals) if not np.isfinite(v)]
            raise ValueError(f"{self.class_name}: parameters without a finite value: {bad}")
        return vals

    def start_values(self, p: np.ndarray) -> np.ndarray:
        f = ca.Function("x0", [ca.vertcat(*self._param_syms)], [ca.vertcat(*self._start_exprs)])
        return np.array(f(p)).ravel() if self._start_exprs else np.zeros(0)

    # ----------------------------------------------------------------- algebraic solve
    def _alg_solver(self):
        """Newton solver for [dx; z] given (t, x, u, c, p) on the residual (numeric only)."""
        nx, nz = self.n_states, len(self.alg_names)
        y = ca.MX.sym("y", nx + nz)
        t = ca.MX.sym("t")
        x = ca.MX.sym("x", nx)
        u = ca.MX.sym("u", len(self.input_names))
        c = ca.MX.sym("c", self.constants.size)
        p = ca.MX.sym("p", len(self.parameter_names))
        res = self.residual(t, x, y[:nx], y[nx:], u, c, p)
        g = ca.Function("g", [y, ca.vertcat(t, x, u, c, p)], [res])
        return ca.rootfinder("alg", "newton", g, {"abstol": 1e-9, "abstolStep": 1e-14, "max_iter": 200,
                                                   "error_on_fail": True})

    def solve_algebraic(self, t, x, u, p, guess=None) -> np.ndarray:
        nx, nz = self.n_states, len(self.alg_names)
        if guess is None:
            guess = np.zeros(nx + nz)
        if self._solver is None:
            self._solver = self._alg_solver()
        solver = self._solver
        args = np.concatenate([[t], x, u, self.constants, p])
        return np.array(solver(guess, args)).ravel()

    # ----------------------------------------------------------------- values by name
    def evaluate(self, name: str, t, x, y, u, p) -> float:
        kind, idx, sign = self.resolve(name)
        nx = self.n_states
        if kind == "state":
            v = x[idx]
        elif kind == "der":
            v = y[idx]
        elif kind == "alg":
            v = y[nx + idx]
        elif kind == "input":
            v = u[idx]
        elif kind == "parameter":
            v = p[idx]
        elif kind == "constant":
            v = self.constants[idx]
        elif kind == "time":
            v = t
        else:  # pragma: no cover
            raise KeyError(name)
        return sign * float(v)

    def resolve(self, name: str) -> tuple[str, int, float]:
        """(kind, index, sign) of a variable name; handles aliases and '-name'."""
        sign = 1.0
        if name.startswith("-"):
            sign, name = -1.0, name[1:]
        if name not in self.lookup:
            raise KeyError(f"{self.class_name}: no variable named {name!r}")
        kind, idx, s = self.lookup[name]
        return kind, idx, sign * s

    # ----------------------------------------------------------------- linearisation
    def linearize(self, x=None, u=None, parameters=None, t=0.0):
        """A = dx'/dx and B = dx'/du at (x, u), from the implicit residual by the implicit
        function theorem (numeric Jacobians, no symbolic solve)."""
        p = self.parameter_values(parameters)
        x = self.start_values(p) if x is None else np.asarray(x, float)
        u = self._input_defaults if u is None else np.asarray(u, float)
        y = self.solve_algebraic(t, x, u, p)
        nx, nz, nu = self.n_states, len(self.alg_names), len(self.input_names)
        X = ca.MX.sym("x", nx)
        Y = ca.MX.sym("y", nx + nz)
        U = ca.MX.sym("u", nu)
        res = self.residual(t, X, Y[:nx], Y[nx:], U, self.constants, p)
        jf = ca.Function("j", [X, Y, U], [ca.jacobian(res, Y), ca.jacobian(res, X),
                                          ca.jacobian(res, U)])
        Fy, Fx, Fu = (np.array(m) for m in jf(x, y, u))
        dy_dx = -np.linalg.solve(Fy, Fx)
        dy_du = -np.linalg.solve(Fy, Fu) if nu else np.zeros((nx + nz, 0))
        return dy_dx[:nx, :], dy_du[:nx, :]

    # ----------------------------------------------------------------- structure
    def check_sequential(self) -> list[str]:
        """Check that the unknowns [der(x); z] can be computed one at a time, each from one
        equation in which it appears affinely (what a sorting compiler needs: no algebraic
        loop, no implicit nonlinear equation). Returns a list of problems (empty: fine)."""
        eqs = self._equations
        unknowns = [self._sym["der"][i] for i in range(self.n_states)] + list(self._sym["alg"])
        names = [f"der({n})" for n in self.state_names] + list(self.alg_names)
        if len(eqs) != len(unknowns):
            return [f"unbalanced: {len(eqs)} equations for {len(unknowns)} unknowns"]
        remaining_eq = set(range(len(eqs)))
        remaining_var = set(range(len(unknowns)))
        deps = []
        for e in eqs:
            deps.append({j for j, v in enumerate(unknowns) if ca.depends_on(e, v)})
        problems = []
        progress = True
        while remaining_eq and progress:
            progress = False
            for k in sorted(remaining_eq):
                live = deps[k] & remaining_var
                if len(live) == 1:
                    j = next(iter(live))
                    slope = ca.jacobian(eqs[k], unknowns[j])
                    if ca.depends_on(slope, unknowns[j]):
                        problems.append(f"equation {k} is nonlinear in {names[j]}: {eqs[k]}")
                    remaining_eq.discard(k)
                    remaining_var.discard(j)
                    progress = True
                elif len(live) == 0:
                    problems.append(f"equation {k} has no unknown left (redundant): {eqs[k]}")
                    remaining_eq.discard(k)
                    progress = True
        if remaining_eq:
            problems.append("algebraic loop among " + ", ".join(sorted(names[j] for j in remaining_var)))
        return problems


@functools.lru_cache(maxsize=64)
def _load_cached(mo_dir: str, class_name: str, mtime_key: float) -> FlatModel:
    from pymoca.backends.casadi._options import _merge_default_options
    from pymoca.backends.casadi.generator import Generator, GeneratorWalker

    from fmus.flat_repairs import flatten

    tree = _parse_tree(Path(mo_dir))
    # pymoca's own generator on its flat tree, with what its flattening loses of SI-typed
    # declarations and package constants put back (the compiler's repairs, nothing more)
    flat = flatten(tree, class_name)
    gen = Generator(flat, class_name, _merge_default_options({}))
    GeneratorWalker().walk(gen, flat)
    model = gen.model
    # Only alias elimination: the DAE stays implicit.
    model.simplify({"detect_aliases": True})

    states = list(model.states)
    ders = list(model.der_states)
    algs = list(model.alg_states)
    inputs = list(model.inputs)
    consts = list(model.constants)
    params = list(model.parameters)

    lookup: dict[str, tuple[str, int, float]] = {"time": ("time", 0, 1.0)}
    for kind, group in (("state", states), ("der", ders), ("alg", algs), ("input", inputs),
                        ("constant", consts), ("parameter", params)):
        for i, v in enumerate(group):
            lookup[v.symbol.name()] = (kind, i, 1.0)
    # Eliminated aliases: map each alias to its canonical variable with sign.
    rel = model.alias_relation
    for canonical in list(lookup):
        for alias in rel.aliases(canonical):
            a = alias
            s = 1.0
            if a.startswith("-"):
                a, s = a[1:], -1.0
            if a not in lookup:
                kind, i, s0 = lookup[canonical]
                lookup[a] = (kind, i, s * s0)
    for v in states:  # der(x) also reachable as "der(x)"
        lookup.setdefault(f"der({v.symbol.name()})", ("der", states.index(v), 1.0))

    def _num(v, default=0.0):
        try:
            f = _value_to_float(v)
            return f
        except TypeError:
            return default

    const_vals = np.array([_num(c.value, np.nan) for c in consts], float)
    param_syms = [p.symbol for p in params]
    param_exprs = []
    for p in params:
        val = p.value
        if isinstance(val, (bool, np.bool_, int, float, np.floating, np.integer)):
            param_exprs.append(ca.MX(float(val)))
        elif isinstance(val, ca.MX):
            param_exprs.append(val)
        else:
            param_exprs.append(ca.MX(float("nan")))
    # Constants inside parameter expressions are replaced by their values.
    if consts:
        param_exprs = [ca.substitute(e, ca.vertcat(*[c.symbol for c in consts]),
                                     ca.DM(const_vals)) for e in param_exprs]

    start_exprs = []
    for v in states:
        s = v.start
        start_exprs.append(ca.MX(float(s)) if not isinstance(s, ca.MX) else s)
    input_defaults = np.array([_num(v.start if v.value is None or not np.isfinite(_num(v.value, np.nan))
                                     else v.value) for v in inputs], float)

    residual = model.dae_residual_function
    sym = {"state": [v.symbol for v in states], "der": [v.symbol for v in ders],
           "alg": [v.symbol for v in algs]}
    return FlatModel(
        class_name=class_name,
        state_names=[v.symbol.name() for v in states],
        alg_names=[v.symbol.name() for v in algs],
        input_names=[v.symbol.name() for v in inputs],
        parameter_names=[v.symbol.name() for v in params],
        output_names=list(model.outputs),
        lookup=lookup,
        residual=residual,
        constants=const_vals,
        _param_exprs=param_exprs,
        _param_syms=param_syms,
        _start_exprs=start_exprs,
        _input_defaults=input_defaults,
        _sym=sym,
        _equations=list(model.equations),
    )


def load_model(mo_dir: Path | str, class_name: str) -> FlatModel:
    """Flatten class_name from the package tree below mo_dir (cached on file mtimes)."""
    mo_dir = Path(mo_dir).resolve()
    key = max(p.stat().st_mtime for p in mo_dir.rglob("*.mo"))
    return _load_cached(str(mo_dir), class_name, key)


# --------------------------------------------------------------------------- integration
def _make_integrator(fm: FlatModel, dt: float, rtol: float, atol: float, grid=None,
                     atol_alg: float = 1e-8):
    nx, nz = fm.n_states, len(fm.alg_names)
    nu, npar = len(fm.input_names), len(fm.parameter_names)
    x = ca.MX.sym("x", nx)
    tau = ca.MX.sym("tau")  # absolute time carried as a state: one integrator for all steps
    y = ca.MX.sym("y", nx + nz)
    pv = ca.MX.sym("pv", nu + npar)
    u, p = pv[:nu], pv[nu:]
    res = fm.residual(tau, x, y[:nx], y[nx:], u, fm.constants, p)
    dae = {"x": ca.vertcat(x, tau), "z": y, "p": pv,
           "ode": ca.vertcat(y[:nx], 1), "alg": res}
    # Absolute tolerances per component [x; time; z]. The derivative unknowns in z are often
    # small differences of large terms (an anti-windup integrator at equilibrium: 1.7e4 - 1.7e4),
    # so their round-off exceeds 1e-12 and would stall IDAS's Newton convergence test; they
    # get atol_alg (they are out of the error test anyway, see suppress_algebraic).
    abstolv = [atol] * (nx + 1) + [max(atol, atol_alg)] * (nx + nz)
    opts = {"reltol": rtol, "abstolv": abstolv, "max_num_steps": 200000,
            "calc_ic": True, "max_step_size": dt,
            # Algebraic unknowns (incl. the derivative unknowns) follow from the states; keeping
            # them out of the error test avoids step failures on round-off-level values.
            "suppress_algebraic": True}
    tout = [dt] if grid is None else list(grid)
    return ca.integrator("ref", "idas", dae, 0.0, tout, opts)


def simulate_reference(
    mo_dir: Path | str,
    class_name: str,
    t_end: float,
    inputs: InputSpec | None = None,
    parameters: Mapping[str, float] | None = None,
    outputs: list[str] | None = None,
    dt_out: float = 1e-3,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> dict[str, np.ndarray]:
    """Integrate the flattened DAE of class_name with IDAS and return the requested outputs.

    inputs: name -> callable of time (or a constant); missing inputs use their start value (0).
        Sampled at each output time t_k and held over [t_k, t_k + dt_out).
    parameters: name -> value overrides (dependent parameters follow).
    outputs: variable names (any state, algebraic, alias, input or parameter name;
        default: the model's top-level outputs).
    Returns a dict with 'time' and one array per output, sampled on 0, dt_out, ..., t_end.
    """
    fm = load_model(mo_dir, class_name)
    inputs = dict(inputs or {})
    unknown = [k for k in inputs if k not in fm.input_names]
    if unknown:
        raise KeyError(f"{class_name}: unknown input(s) {unknown}; inputs are {fm.input_names}")
    if outputs is None:
        outputs = list(fm.output_names)
    for name in outputs:
        fm.resolve(name)

    p = fm.parameter_values(parameters)
    n_out = int(round(t_end / dt_out))
    if not math.isclose(n_out * dt_out, t_end, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError("t_end must be a multiple of dt_out")
    times = np.arange(n_out + 1) * dt_out

    def u_at(t: float) -> np.ndarray:
        u = fm._input_defaults.copy()
        for k, f in inputs.items():
            u[fm.input_names.index(k)] = float(f(t)) if callable(f) else float(f)
        return u

    x = fm.start_values(p)
    u0 = u_at(0.0)
    y = fm.solve_algebraic(0.0, x, u0, p)
    result = {name: np.empty(n_out + 1) for name in outputs}
    result["time"] = times

    def record(k, t, x, y, u):
        for name in outputs:
            result[name][k] = fm.evaluate(name, t, x, y, u, p)

    record(0, 0.0, x, y, u0)
    if n_out == 0:
        return result

    F = _make_integrator(fm, dt_out, rtol, atol)
    u = u0
    for k in range(1, n_out + 1):
        t0 = times[k - 1]
        x, y = _advance(fm, F, t0, dt_out, x, y, u, p, rtol, atol)
        u = u_at(times[k])
        y = fm.solve_algebraic(times[k], x, u, p, guess=y)
        record(k, times[k], x, y, u)
    return result


def _advance(fm, F, t0, dt, x, y, u, p, rtol, atol, depth=0):
    """One output interval with IDAS, restarted from a consistent point. IDAS's corrector can
    stall after a long history of steps across the kinks of min/max; a fresh start on the
    same interval (split in ten on a repeated failure) gets through."""
    nx = fm.n_states
    y = fm.solve_algebraic(t0, x, u, p, guess=y)
    try:
        sol = F(x0=np.concatenate([x, [t0]]), z0=y, p=np.concatenate([u, p]))
        return np.array(sol["xf"]).ravel()[:nx], np.array(sol["zf"]).ravel()
    except RuntimeError:
        if depth >= 3:
            raise
    h = dt / 10
    G = _make_integrator(fm, h, rtol, atol)
    for j in range(10):
        x, y = _advance(fm, G, t0 + j * h, h, x, y, u, p, rtol, atol, depth + 1)
    return x, y


# --------------------------------------------------------------------------- RK4 stability
def _rk4_amp(z: complex) -> float:
    return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def rk4_max_stable_step(eigenvalues) -> float:
    """Largest h with |R_RK4(h*lambda)| <= 1 for all eigenvalues (bisection per eigenvalue)."""
    h_max = math.inf
    for lam in np.asarray(eigenvalues, complex):
        if lam.real >= 0 and abs(lam) > 0:
            # Marginal or unstable mode: RK4 is stable only while |R| <= 1 (imaginary axis up
            # to 2.83/|lambda|); a mode with Re > 0 is physically unstable, ignore it here.
            if lam.real > 1e-9 * abs(lam):
                continue
        if abs(lam) == 0:
            continue
        lo, hi = 0.0, 10.0 / abs(lam)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _rk4_amp(mid * lam) <= 1.0 + 1e-12:
                lo = mid
            else:
                hi = mid
        h_max = min(h_max, lo)
    return h_max
