"""Flattened DAE residual form -> explicit ODE  der(x) = f(t,x,u,p),  z = g(t,x,u,p).

The unknowns w = [der(x); z] are sorted into block lower-triangular form (matching +
strongly connected components, CasADi's btf). Each block must be linear in its own
unknowns (it may be nonlinear in unknowns solved before it); it is then solved
symbolically. A block nonlinear in its own unknowns is a nonlinear algebraic loop, and
an equation that no unknown can be matched to is a constraint between states (index > 1):
both are reported with the variables involved, because CasADi's Newton rootfinder cannot
be code-generated and index reduction is out of scope.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import StructuralError, UnsupportedConstruct
from .frontend import FlatModel, Variable


@dataclass
class ExplicitModel:
    flat: FlatModel
    x: ca.SX
    u: ca.SX
    p: ca.SX  # all parameters: independent first, then calculated
    n_p_independent: int
    xdot: ca.SX  # f(t, x, u, p)
    z: ca.SX  # g(t, x, u, p): every algebraic variable
    p_calc: ca.SX  # calculated parameters as functions of the independent ones
    x0: ca.SX  # state start values as functions of p (numbers where fixed)
    x0_calculated: list[bool]  # start given by a parameter expression / initial equation
    parameters: list[Variable]  # ordered like p

    @property
    def t(self) -> ca.SX:
        return self.flat.t


def _max_matching(adj: list[list[int]], n_cols: int) -> list[int]:
    """Row -> column maximum matching (augmenting paths); -1 when unmatched."""
    match_col = [-1] * n_cols
    match_row = [-1] * len(adj)

    def try_row(r: int, seen: set[int]) -> bool:
        for c in adj[r]:
            if c in seen:
                continue
            seen.add(c)
            if match_col[c] < 0 or try_row(match_col[c], seen):
                match_col[c], match_row[r] = r, c
                return True
        return False

    for r in range(len(adj)):
        try_row(r, set())
    return match_row


def _names(syms: ca.SX) -> list[str]:
    return [syms[i].name() for i in range(syms.numel())]


def _structural_diagnosis(flat: FlatModel, res: ca.SX, w: ca.SX, w_names: list[str]) -> str:
    sp = ca.jacobian(res, w).sparsity()
    rows, cols = sp.get_triplet()
    adj: list[list[int]] = [[] for _ in range(res.numel())]
    for r, c in zip(rows, cols):
        adj[r].append(c)
    match = _max_matching(adj, w.numel())
    lines = []
    for r, c in enumerate(match):
        if c >= 0:
            continue
        eq = str(res[r])
        involved = [v.name for v in flat.states if ca.depends_on(res[r], v.sym)]
        if not adj[r] and involved:
            lines.append(
                f"  equation 0 = {eq} constrains the states {', '.join(involved)} with no "
                "derivative or algebraic unknown left to solve for: this is a higher-index "
                "system (e.g. two inertias or masses coupled rigidly); put a compliance "
                "(spring-damper) between them or merge them into one state")
        else:
            lines.append(f"  equation 0 = {eq} has no unknown of its own (over-determined)")
    matched_cols = {c for c in match if c >= 0}
    free = [w_names[c] for c in range(w.numel()) if c not in matched_cols]
    if free:
        lines.append(f"  no equation determines: {', '.join(free)}")
    return "\n".join(lines)


def _order_blocks(sp: ca.Sparsity, n: int):
    """Blocks of the BTF, ordered so that each depends only on blocks before it."""
    nb, rowperm, colperm, rowblock, colblock, _, _ = sp.btf()
    blocks = [(list(rowperm[rowblock[k]:rowblock[k + 1]]), list(colperm[colblock[k]:colblock[k + 1]]))
              for k in range(nb)]
    col_block = np.empty(n, dtype=int)
    for k, (_, cols) in enumerate(blocks):
        col_block[cols] = k
    rows_t, cols_t = sp.get_triplet()
    deps: list[set[int]] = [set() for _ in blocks]
    row_block = {}
    for k, (rows, _) in enumerate(blocks):
        for r in rows:
            row_block[r] = k
    for r, c in zip(rows_t, cols_t):
        a, b = row_block[r], col_block[c]
        if a != b:
            deps[a].add(b)
    order, done = [], set()

    def visit(k: int) -> None:
        if k in done:
            return
        done.add(k)
        for d in deps[k]:
            visit(d)
        order.append(k)

    for k in range(len(blocks)):
        visit(k)
    return [blocks[k] for k in order]


def _vec(syms: list) -> ca.SX:
    return ca.vertcat(*syms) if syms else ca.SX(0, 1)


# The most unknowns (derivatives and algebraic variables) a model may have: solving the
# blocks takes time that grows with about the square of their number (a chain of 1000
# states: 2.6 s; 3000: 26 s), so a larger model is refused before it is tried.
MAX_UNKNOWNS = 3000


def make_explicit(flat: FlatModel) -> ExplicitModel:
    """The explicit ODE of a flat model: derivatives and algebraic variables solved block
    by block, parameters ordered independent first, start values of the states."""
    n = len(flat.states) + len(flat.algebraics)
    if n > MAX_UNKNOWNS:
        raise StructuralError(f"class '{flat.class_name}' has {n} unknowns ({len(flat.states)} states, "
                              f"{len(flat.algebraics)} algebraic variables); this compiler builds models of at most "
                              f"{MAX_UNKNOWNS} (its time grows with the square of the size): split the model into "
                              "FMUs that a master connects")
    x, u = _vec([v.sym for v in flat.states]), _vec([v.sym for v in flat.inputs])
    w = ca.vertcat(_vec([v.sym for v in flat.derivatives]), _vec([v.sym for v in flat.algebraics]))
    wv = _solve_unknowns(flat, w)
    xdot, zval = wv[: x.numel()], wv[x.numel():]
    indep, calc, calc_vals = _parameters(flat)
    p = ca.vertcat(_vec([v.sym for v in indep]), _vec([v.sym for v in calc]))
    x0, x0_calc = _state_starts(flat, x, u, w)
    for name, expr in (("derivatives", xdot), ("algebraic variables", zval)):
        stray = [s.name() for s in ca.symvar(expr)
                 if not any(ca.depends_on(s, g) for g in (x, u, p, flat.t) if g.numel())]
        if stray:
            raise StructuralError(f"class '{flat.class_name}': {name} depend on unsolved symbols {stray}")
    return ExplicitModel(
        flat=flat, x=x, u=u, p=p, n_p_independent=len(indep), xdot=xdot, z=zval,
        p_calc=calc_vals, x0=x0, x0_calculated=x0_calc, parameters=indep + calc)


def _solve_unknowns(flat: FlatModel, w: ca.SX) -> ca.SX:
    """The unknowns w (derivatives, then algebraic variables) as expressions of states,
    inputs, parameters and time: the residuals' blocks in dependency order, each linear
    in its own unknowns."""
    w_names = [f"der({v.name})" for v in flat.states] + [v.name for v in flat.algebraics]
    res = flat.residuals
    n = w.numel()
    if n == 0:
        raise StructuralError(f"class '{flat.class_name}' has no equations to simulate")
    J = ca.jacobian(res, w)
    if res.numel() != n or ca.sprank(J.sparsity()) < n:
        head = (f"is not balanced: {res.numel()} equations for {n} unknowns ({len(flat.states)} "
                f"derivatives, {len(flat.algebraics)} algebraic variables)" if res.numel() != n
                else "is structurally singular")
        raise StructuralError(f"class '{flat.class_name}' {head}:\n"
                              + _structural_diagnosis(flat, res, w, w_names))
    solved_syms: list[ca.SX] = []
    solved_vals: list[ca.SX] = []
    values: list[ca.SX | None] = [None] * n
    for rows, cols in _order_blocks(J.sparsity(), n):
        r_b = res[rows]
        if solved_syms:
            r_b = ca.substitute(r_b, ca.vertcat(*solved_syms), ca.vertcat(*solved_vals))
        w_b = w[cols]
        J_b = ca.jacobian(r_b, w_b)
        if ca.depends_on(J_b, w_b):
            names = [w_names[c] for c in cols]
            raise StructuralError(
                f"nonlinear algebraic loop in class '{flat.class_name}': the equations "
                f"{[str(res[r]) for r in rows]} are nonlinear in their unknowns {names}. "
                "The code-generated explicit ODE can only solve linear systems: make the "
                "relation explicit, or break the loop with a state (e.g. a fast first-order "
                "lag or a compliance)")
        _check_regular(flat, J_b, rows, [w_names[c] for c in cols])
        r0 = ca.substitute(r_b, w_b, ca.SX.zeros(w_b.shape))
        sol = -r0 / J_b if len(cols) == 1 else ca.solve(J_b, -r0)
        for k, c in enumerate(cols):
            values[c] = sol[k]
            solved_syms.append(w[c])
            solved_vals.append(sol[k])
    return ca.vertcat(*values)


def _start_values(flat: FlatModel) -> tuple[ca.SX, np.ndarray]:
    """Every symbol with a numeric start (time 0, states, inputs, parameters) and that start."""
    pairs = [(flat.t, 0.0)] + [(v.sym, float(v.start)) for v in flat.states + flat.inputs + flat.parameters
                               if isinstance(v.start, (int, float))]
    return _vec([s for s, _ in pairs]), np.array([x for _, x in pairs])


def _check_regular(flat: FlatModel, J_b: ca.SX, rows: list[int], names: list[str]) -> None:
    """Refuse a linear block whose matrix is singular at the start values: its equations
    do not determine their unknowns (e.g. y = z + x; z = y - x), and solving it would
    give inf, nan or an arbitrary answer. A matrix that needs a value without a numeric
    start is left to run time."""
    syms, values = _start_values(flat)
    if any(not any(ca.depends_on(s, syms[k]) for k in range(syms.numel())) for s in ca.symvar(J_b)):
        return
    m = np.array(ca.evalf(ca.substitute(J_b, syms, ca.DM(values))), dtype=float).reshape(J_b.shape)
    if not np.all(np.isfinite(m)):
        return
    rank = np.linalg.matrix_rank(m) if m.size else 0
    if rank < len(names):
        equations = [flat.equation_text[r] if r < len(flat.equation_text) else str(flat.residuals[r]) for r in rows]
        raise StructuralError(
            f"class '{flat.class_name}': the equations {equations} do not determine their unknowns {names}: "
            f"they are linear in them with a singular matrix (rank {rank} of {len(names)} at the start values), "
            "so some of them repeat or contradict the others. Remove the redundant equation or give the "
            "missing relation")


def _parameters(flat: FlatModel) -> tuple[list, list, ca.SX]:
    """(independent parameters (a numeric value), calculated ones (an expression), the
    calculated ones' values in independent parameters only); cyclic bindings refused."""
    indep = [v for v in flat.parameters if not isinstance(v.start, ca.SX)]
    calc = [v for v in flat.parameters if isinstance(v.start, ca.SX)]
    for v in calc:
        if ca.depends_on(v.start, v.sym):
            raise StructuralError(_self_binding(flat.class_name, v.name))
    calc_syms = _vec([v.sym for v in calc])
    calc_vals = _vec([v.start for v in calc])
    for _ in range(len(calc) + 1):
        if not calc or not ca.depends_on(calc_vals, calc_syms):
            return indep, calc, calc_vals
        calc_vals = ca.substitute(calc_vals, calc_syms, calc_vals)
    raise StructuralError(
        f"class '{flat.class_name}': parameter bindings are cyclic among "
        f"{[v.name for v in calc]}")


def _self_binding(class_name: str, name: str) -> str:
    comp, _, key = name.rpartition(".")
    if not comp:
        return f"class '{class_name}': parameter '{name}' is bound to itself"
    return (f"class '{class_name}': parameter '{name}' is bound to itself. A modification {comp}({key} = {key}) "
            f"means the enclosing class's {key} in Modelica (MLS 7.2.4), but pymoca 0.12 looks the right-hand "
            f"side up inside '{comp}' first: give the enclosing parameter another name than {comp}'s")


def _state_starts(flat: FlatModel, x: ca.SX, u: ca.SX, w: ca.SX) -> tuple[ca.SX, list[bool]]:
    """State start values: numbers, parameter expressions, or 'state = expr' initial
    equations; and which of them are calculated."""
    x0_list: list[ca.SX] = []
    x0_calc: list[bool] = []
    for v in flat.states:
        calculated = isinstance(v.start, ca.SX)
        x0_list.append(v.start if calculated else ca.SX(v.start if v.start is not None else 0.0))
        x0_calc.append(calculated)
    ir = flat.initial_residuals
    for k in range(ir.numel()):
        eq = ir[k]
        hit = [i for i, v in enumerate(flat.states) if ca.depends_on(eq, v.sym)]
        coeff = ca.jacobian(eq, x[hit[0]]) if len(hit) == 1 else None
        if (coeff is None or ca.depends_on(coeff, x) or ca.depends_on(eq, w) or ca.depends_on(eq, u)
                or not coeff.is_constant()):
            raise UnsupportedConstruct(
                f"initial equation 0 = {eq} in class '{flat.class_name}' is not supported: only "
                "'state = expression of parameters' initial equations are (or use the start "
                "attribute with fixed=true)")
        i = hit[0]
        x0_list[i] = ca.substitute(-(eq - coeff * x[i]) / coeff, x, ca.SX.zeros(x.shape))
        x0_calc[i] = True
    return _vec(x0_list), x0_calc
