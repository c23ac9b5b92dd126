r"""Symbolic stability reports: the linearisation of a declaration in closed form.

The declaration's CasADi expressions are translated, instruction by instruction, into SymPy (which
simplifies, solves and prints formulas; CasADi does not).  From the exact Jacobian at the
equilibrium (the declared start state, with inputs at their start values) the report derives

* the Jacobian A(parameters) and the characteristic polynomial det(λI − A) = Σ a_k λ^k;
* the Routh–Hurwitz conditions (all a_k > 0 and the Hurwitz minors Δ_k > 0, a_n = 1 normalised);
* optionally the stability boundary solved for one parameter, with other parameters fixed
  (e.g. the undamped rigid wheel: Δ₂ = 0 solved for l gives Eq. (3), l_cr = R √(3 m_w/(2 m_c))).

SymPy is used because it is the standard, well-kept Python CAS; only this module imports it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import casadi as ca

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import AnalysisError, ParameterError


#: the largest ODE whose characteristic polynomial is expanded symbolically
MAX_SYMBOLIC_STATES = 6


def _sympy():
    import sympy
    return sympy


@dataclass
class BranchDecision:
    """A comparison of the declaration (``if_else``, ``fmin``-like switches) decided at the report's point.

    ``condition`` is the SymPy relational as written in the declaration (states at the equilibrium,
    parameters as symbols); ``holds`` is its value at the report's numeric parameter values, so the
    linearisation is the one of the branch that is active there."""

    condition: object
    holds: bool
    where: str = ""

    def to_dict(self) -> dict:
        return {"condition": str(self.condition), "holds": self.holds, "where": self.where}


def casadi_to_sympy(fn: ca.Function, inputs: list[list], *, decide: Mapping | None = None,
                    branches: list | None = None, opaque: Mapping[int, object] | None = None) -> list:
    """Evaluate an SX ``ca.Function`` on SymPy objects: ``inputs[i][k]`` is the k-th nonzero of input
    i.  Returns the list of outputs, each a list of SymPy expressions (dense, column-major).

    Comparisons (``<``, ``<=``, ``==``, ``!=``, and the logic operations on them) become SymPy
    relationals.  A comparison that SymPy cannot decide from the symbols' assumptions is decided at
    ``decide`` (a mapping SymPy symbol -> number, e.g. the report's parameter values) when given, and
    recorded in ``branches`` as a :class:`BranchDecision`; ``if_else`` then keeps only the active branch.
    Without ``decide`` an undecided ``if_else`` stays a ``Piecewise``.

    ``opaque`` maps an output index (of a scalar output) to a SymPy object that stands for that value
    wherever the other outputs use it (e.g. ``F_y(q0)`` for the creep law inside the equation of motion).

    Raises:
        AnalysisError: an operation without a SymPy translation.
    """
    sp = _sympy()
    unary = {ca.OP_NEG: lambda a: -a, ca.OP_SQRT: sp.sqrt, ca.OP_SQ: lambda a: a**2, ca.OP_SIN: sp.sin,
             ca.OP_COS: sp.cos, ca.OP_TAN: sp.tan, ca.OP_EXP: sp.exp, ca.OP_LOG: sp.log, ca.OP_FABS: sp.Abs,
             ca.OP_INV: lambda a: 1 / a, ca.OP_ASIN: sp.asin, ca.OP_ACOS: sp.acos, ca.OP_ATAN: sp.atan,
             ca.OP_SINH: sp.sinh, ca.OP_COSH: sp.cosh, ca.OP_TANH: sp.tanh, ca.OP_SIGN: sp.sign,
             ca.OP_TWICE: lambda a: 2 * a, ca.OP_ASSIGN: lambda a: a, ca.OP_FLOOR: sp.floor,
             ca.OP_CEIL: sp.ceiling}
    binary = {ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
              ca.OP_DIV: lambda a, b: a / b, ca.OP_POW: lambda a, b: a**b, ca.OP_CONSTPOW: lambda a, b: a**b,
              ca.OP_ATAN2: sp.atan2, ca.OP_FMIN: sp.Min, ca.OP_FMAX: sp.Max}
    relations = {ca.OP_LT: sp.StrictLessThan, ca.OP_LE: sp.LessThan, ca.OP_EQ: sp.Eq, ca.OP_NE: sp.Ne}

    def as_bool(c):
        """A truth value: Python bool when decided, else the SymPy Boolean."""
        if isinstance(c, bool):
            return c
        if isinstance(c, sp.logic.boolalg.Boolean):
            if c in (sp.true, sp.false):
                return bool(c)
            if decide is not None:
                val = bool(c.subs(decide))
                if branches is not None:
                    branches.append(BranchDecision(c, val, fn.name()))
                return val
            return c
        if c.is_number:
            return bool(c != 0)
        return sp.Ne(c, 0)

    def relation(op, a, b):
        r = relations[op](a, b)
        return as_bool(r)

    def if_else_zero(c, x):
        c = as_bool(c)
        if c is True:
            return x
        if c is False:
            return sp.Integer(0)
        return sp.Piecewise((x, c), (0, True))

    def logic(op, a, b=None):
        a = as_bool(a)
        b = as_bool(b) if b is not None else None
        if op == ca.OP_NOT:
            return (not a) if isinstance(a, bool) else sp.Not(a)
        if op == ca.OP_AND:
            return (a and b) if isinstance(a, bool) and isinstance(b, bool) else sp.And(a, b)
        return (a or b) if isinstance(a, bool) and isinstance(b, bool) else sp.Or(a, b)

    def numeric(v):
        """A decided truth value used in arithmetic is 0 or 1 (as in CasADi)."""
        if isinstance(v, bool):
            return sp.Integer(int(v))
        return v

    mark: dict[int, object] = {}
    needed: set[int] | None = None
    if opaque:   # which instruction computes each opaque output (CasADi reuses work slots: track writers)
        writer: dict[int, int] = {}
        srcs: dict[int, list[int]] = {}
        roots: list[int] = []
        for k in range(fn.n_instructions()):
            op = fn.instruction_id(k)
            i_in, i_out = fn.instruction_input(k), fn.instruction_output(k)
            if op == ca.OP_OUTPUT:
                if i_in[0] in writer:
                    if i_out[0] in opaque:
                        mark[writer[i_in[0]]] = opaque[i_out[0]]
                    else:
                        roots.append(writer[i_in[0]])
                continue
            n_args = 0 if op in (ca.OP_INPUT, ca.OP_CONST) else 1 if (op in unary or op == ca.OP_NOT) else 2
            srcs[k] = [writer[i] for i in i_in[:n_args] if i in writer]
            writer[i_out[0]] = k
        # only what the other outputs need: an opaque value's own computation is skipped
        needed, stack = set(), list(roots)
        while stack:
            k = stack.pop()
            if k in needed:
                continue
            needed.add(k)
            if k not in mark:
                stack.extend(srcs.get(k, []))
    work: dict[int, object] = {}
    outs = [[sp.Integer(0)] * fn.sparsity_out(i).numel() for i in range(fn.n_out())]
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        i_in, i_out = fn.instruction_input(k), fn.instruction_output(k)
        if needed is not None and op != ca.OP_OUTPUT and k not in needed:
            continue
        if k in mark:
            work[i_out[0]] = mark[k]
            continue
        if op == ca.OP_INPUT:
            work[i_out[0]] = inputs[i_in[0]][i_in[1]]
        elif op == ca.OP_OUTPUT:
            sp_out = fn.sparsity_out(i_out[0])
            rows, cols = sp_out.get_triplet()
            r, c = rows[i_out[1]], cols[i_out[1]]
            if opaque and i_out[0] in opaque:
                outs[i_out[0]][r + c * sp_out.size1()] = opaque[i_out[0]]
                continue
            outs[i_out[0]][r + c * sp_out.size1()] = numeric(work[i_in[0]])
        elif op == ca.OP_CONST:
            val = fn.instruction_constant(k)
            work[i_out[0]] = sp.nsimplify(val) if float(val).is_integer() or abs(val * 12 - round(val * 12)) < 1e-15 \
                else sp.Float(val)
        elif op in unary:
            work[i_out[0]] = unary[op](numeric(work[i_in[0]]))
        elif op in binary:
            work[i_out[0]] = binary[op](numeric(work[i_in[0]]), numeric(work[i_in[1]]))
        elif op in relations:
            work[i_out[0]] = relation(op, numeric(work[i_in[0]]), numeric(work[i_in[1]]))
        elif op == ca.OP_IF_ELSE_ZERO:
            work[i_out[0]] = if_else_zero(work[i_in[0]], numeric(work[i_in[1]]))
        elif op in (ca.OP_NOT, ca.OP_AND, ca.OP_OR):
            args = [work[i] for i in i_in[:1 if op == ca.OP_NOT else 2]]
            work[i_out[0]] = logic(op, *args)
        else:
            raise AnalysisError(f"CasADi operation {op} has no SymPy translation (instruction {k} of {fn.name()})")
    return outs


def _dag_size(expr, limit: int) -> int:
    """Number of distinct nodes of a SymPy expression (stops counting past ``limit``); unlike
    ``count_ops`` it does not walk shared subexpressions again, so it is safe on large graphs."""
    seen, stack = set(), [expr]
    while stack and len(seen) <= limit:
        e = stack.pop()
        if id(e) in seen:
            continue
        seen.add(id(e))
        stack.extend(getattr(e, "args", ()))
    return len(seen)


@dataclass
class SymbolicReport:
    """Closed-form linear stability of a model's equilibrium.

    ``jacobian`` (SymPy Matrix), ``charpoly`` (coefficients a_n..a_0 of det(λI − A), a_n = 1),
    ``hurwitz`` (the Routh–Hurwitz minors Δ_1..Δ_n; stable iff all a_k > 0 and all Δ_k > 0),
    ``boundary`` (solutions of Δ_{n-1} = 0 for ``solve_for``, if asked), ``fixed`` (substituted values)."""

    model: str
    states: list[str]
    jacobian: object
    charpoly: list
    hurwitz: list
    fixed: dict[str, float]
    solve_for: str | None = None
    boundary: list = field(default_factory=list)
    branches: list = field(default_factory=list)
    symbols: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        s = str
        return {"model": self.model, "states": self.states, "fixed": self.fixed,
                "jacobian": [[s(e) for e in row] for row in self.jacobian.tolist()],
                "charpoly": [s(c) for c in self.charpoly], "hurwitz": [s(h) for h in self.hurwitz],
                "solve_for": self.solve_for, "boundary": [s(b) for b in self.boundary],
                "branches": [b.to_dict() for b in self.branches]}

    def to_text(self) -> str:
        sp = _sympy()
        lam = sp.Symbol("lambda")
        n = len(self.charpoly) - 1
        lines = [f"Symbolic stability report: model {self.model}",
                 f"states: {', '.join(self.states)}; equilibrium: the declared start state",
                 f"fixed: {', '.join(f'{k}={v:g}' for k, v in self.fixed.items()) or 'none'}", "",
                 "Jacobian A:"]
        lines += [f"  {[sp.sstr(e) for e in row]}" for row in self.jacobian.tolist()]
        poly = sum(c * lam ** (n - i) for i, c in enumerate(self.charpoly))
        lines += ["", f"det(lambda I - A) = {sp.sstr(sp.collect(sp.expand(poly), lam))}", "",
                  "Routh-Hurwitz: stable iff every coefficient and every minor is positive:"]
        lines += [f"  a_{n - i} = {sp.sstr(c)}" for i, c in enumerate(self.charpoly)]
        lines += [f"  Delta_{k + 1} = {sp.sstr(h)}" for k, h in enumerate(self.hurwitz)]
        if self.solve_for:
            lines += ["", f"boundary Delta_{n - 1} = 0 solved for {self.solve_for}:"]
            lines += [f"  {self.solve_for} = {sp.sstr(b)}" for b in self.boundary] or ["  (no closed-form solution)"]
        return "\n".join(lines)


def _hurwitz_minors(coeffs: list) -> list:
    """Hurwitz minors Δ_1..Δ_n for a_n λ^n + ... + a_0 given as [a_n, ..., a_0]."""
    sp = _sympy()
    n = len(coeffs) - 1
    a = {n - i: c for i, c in enumerate(coeffs)}   # a[k]: coefficient of λ^k

    def entry(i, j):  # Hurwitz matrix H[i][j] = a_{n-(2j-i)} (1-based), 0 outside
        k = n - (2 * (j + 1) - (i + 1))
        return a.get(k, 0) if 0 <= k <= n else 0
    H = sp.Matrix(n, n, lambda i, j: entry(i, j))

    def minor(k):
        # for a rational function of the symbols factor() alone is canonical (numerator and denominator
        # factored over the rationals), so simplify() first changes nothing but the time (3-6x); anything
        # else (roots, functions of the symbols) is simplified first, as before
        d = H[:k, :k].det()
        return sp.factor(d if d.is_rational_function(*d.free_symbols) else sp.simplify(d))
    return [minor(k) for k in range(1, n + 1)]


def symbolic_stability_report(model: Model, fixed: Mapping[str, float] | None = None, *,
                              solve_for: str | None = None, mode: str | None = None,
                              values: Mapping[str, float] | None = None,
                              max_states: int = MAX_SYMBOLIC_STATES) -> SymbolicReport:
    """Closed-form linearisation, characteristic polynomial and Routh–Hurwitz conditions.

    A declaration with switches (``if_else``: e.g. the creep tyre's saturation of the creep force at
    full sliding) is linearised on the branch active at the equilibrium: every comparison SymPy cannot
    decide from the symbols' assumptions is decided at ``values`` and listed in ``branches``.

    Args:
        model: an ODE model.
        fixed: parameter values to substitute (e.g. ``{"d_p": 0, "d_psi": 0}``); others stay symbols.
        solve_for: a parameter symbol to solve the boundary Δ_{n-1} = 0 for (positive real solutions).
        mode: the mode to linearise (default mode).
        values: numeric values of every parameter (default ``model.resolve(fixed)``), used only to decide
            which branch of a switch is active.
        max_states: larger systems are refused (the symbolic determinant is out of reach).
    Raises:
        ParameterError: unknown parameter names.  AnalysisError: an operation SymPy cannot express, or
        more than ``max_states`` states (use the numeric analyses instead).
    """
    sp = _sympy()
    fixed = dict(fixed or {})
    for k in list(fixed) + ([solve_for] if solve_for else []):
        if k not in model.parameters:
            raise ParameterError(f"'{k}' is not a parameter of model {model.name} "
                                 f"(parameters: {', '.join(model.parameters)})")
    if model.kind != "ode":
        raise ParameterError(f"symbolic reports are for ODE models; model {model.name} is of kind {model.kind}")
    pos = {n: sp.Symbol(n, positive=True) if (p.min >= 0) else sp.Symbol(n, real=True)
           for n, p in model.parameters.items()}
    psyms = [sp.nsimplify(fixed[n]) if n in fixed else pos[n] for n in model.parameters]
    x0 = [sp.nsimplify(v) for v in model.x_vector(mode=mode)]
    n = len(x0)
    if n > max_states:
        raise AnalysisError(f"model {model.name} has {n} states: a symbolic characteristic polynomial of degree {n} "
                            f"is out of reach (limit {max_states}); use the numeric analyses (stability, chart)")
    u0 = [sp.nsimplify(v) for v in model.u_vector()]
    vals = dict(values) if values is not None else model.resolve(fixed)
    decide = {pos[k]: float(vals[k]) for k in model.parameters}
    branches: list = []
    J = casadi_to_sympy(model.jacobian_function(mode), [x0, u0, psyms], decide=decide, branches=branches)[0]
    A = sp.Matrix(n, n, lambda i, j: sp.simplify(J[i + j * n]))
    lam = sp.Symbol("lambda")
    poly = sp.Poly(sp.expand((lam * sp.eye(n) - A).det()), lam)
    coeffs = [sp.factor(sp.simplify(c)) for c in poly.all_coeffs()]
    minors = _hurwitz_minors(coeffs)
    boundary = []
    if solve_for and n >= 2:
        target = pos[solve_for]
        sols = sp.solve(sp.numer(sp.together(minors[n - 2])), target)
        boundary = [sp.simplify(s) for s in sols if s.is_positive is not False and s != 0]
    unique = []
    for b in branches:   # the same switch is met once per Jacobian entry: list it once
        if not any(str(b.condition) == str(u.condition) for u in unique):
            unique.append(b)
    return SymbolicReport(model.name, list(model.state_names(mode)), A, coeffs, minors, fixed, solve_for, boundary,
                          unique, pos)


# ---------------------------------------------------------------------------------------------
@dataclass
class EquationItem:
    """One equation of motion d(state)/dt = expr rendered from the declaration (``expr`` None: too large,
    ``note`` says why)."""

    state: str
    lhs: object
    lhs_tex: str
    lhs_mathml: str
    expr: object = None
    note: str = ""


#: expressions with more operations than this are not simplified or printed (they would not be read)
MAX_PRINTED_OPS = 160
#: auxiliary expressions with more CasADi instructions than this are shown as functions, F_y(q0)
OPAQUE_INSTRUCTIONS = 150
#: expressions up to this size get SymPy's full simplify (it takes seconds to minutes on larger ones)
SIMPLIFY_OPS = 120
#: at most this many equations of one mode are printed (a discretised PDE has many alike)
MAX_PRINTED_EQUATIONS = 6


def model_equations(model: Model, mode: str | None = None) -> list[EquationItem]:
    """The equations of motion of a mode as SymPy expressions, translated from the declaration.

    Parameters and functionals appear as symbols of their own names, inputs at their start values;
    switches stay ``Piecewise``.  Only the default mode's expressions are simplified (time).  A large auxiliary expression of the mode (more than :data:`OPAQUE_INSTRUCTIONS`
    CasADi instructions, e.g. the creep law) stands as a function of the states it depends on,
    ``F_y(q0)``.  Expressions still larger than :data:`MAX_PRINTED_OPS` are not printed (the item's
    ``note`` says so) and at most :data:`MAX_PRINTED_EQUATIONS` items carry an expression.
    """
    sp = _sympy()
    from sympy.printing.mathml import mathml
    m = model.mode(mode)
    pos = {n: sp.Symbol(n, positive=True) if p.min >= 0 else sp.Symbol(n, real=True)
           for n, p in model.parameters.items()}
    xs = model.x_sym(m.name)
    x = [sp.Symbol(n) for n in m.states]      # no assumptions: simplify is much faster on plain symbols
    # inputs at their start values (straight running: y_v = 0), functionals as symbols
    u = [sp.nsimplify(model.inputs[n].start) for n in model.inputs] + [sp.Symbol(n) for n in model.functionals]
    args = [xs, model.u_sym, model.p_sym]
    outs = list(m.rhs)
    opaque: dict[int, object] = {}
    for name, e in m.aux.items():
        e = ca.SX(e)
        if e.numel() != 1 or ca.Function("a", args, [e]).n_instructions() <= OPAQUE_INSTRUCTIONS:
            continue
        deps = [x[i] for i in range(len(x)) if ca.depends_on(e, xs[i])]
        if not deps:
            continue
        opaque[len(outs)] = sp.Function(name)(*deps)
        outs.append(e)
    fn = ca.Function(model._ident(m.name, "equations"), args, outs)
    f = casadi_to_sympy(fn, [x, u, [pos[n] for n in model.parameters]], opaque=opaque)
    items = []
    for k, name in enumerate(m.states):
        e = f[k][0]
        s = sp.Symbol(name)
        lhs_m = f'<mover accent="true">{mathml(s, printer="presentation")}<mo>&#x2D9;</mo></mover>'
        item = EquationItem(name, s, r"\dot{" + sp.latex(s) + "}", lhs_m)
        if k >= MAX_PRINTED_EQUATIONS:
            item.note = (f"equations {MAX_PRINTED_EQUATIONS + 1}–{len(m.states)} ({m.states[k]} … {m.states[-1]}) "
                         f"have the same form and are not printed")
            items.append(item)
            break
        size = _dag_size(e, 4 * MAX_PRINTED_OPS)
        if size > 4 * MAX_PRINTED_OPS:
            item.note = f"an expression of more than {4 * MAX_PRINTED_OPS} distinct terms, too large to print"
        else:
            ops = sp.count_ops(e)
            # a large system (a discretised PDE) is printed as translated: simplify would take minutes
            small = len(m.states) <= MAX_SYMBOLIC_STATES and m.name == model.default_mode
            e2 = e
            if small and ops <= 4 * MAX_PRINTED_OPS:
                e2 = sp.cancel(e)                   # cheap; full simplify only on what is already small
                e2 = sp.simplify(e2) if sp.count_ops(e2) <= SIMPLIFY_OPS else e2
            ops2 = sp.count_ops(e2)
            if ops2 > MAX_PRINTED_OPS:
                item.note = f"an expression of {ops2} operations, too large to print"
            else:
                item.expr = e2 if small else e2.xreplace({f: sp.Float(f, 6) for f in e2.atoms(sp.Float)})
        items.append(item)
    return items


def opaque_definitions(model: Model, mode: str | None = None) -> list[str]:
    """Names of the auxiliary expressions :func:`model_equations` shows as functions (too large to print)."""
    m = model.mode(mode)
    args = [model.x_sym(m.name), model.u_sym, model.p_sym]
    return [n for n, e in m.aux.items() if ca.SX(e).numel() == 1
            and ca.Function("a", args, [ca.SX(e)]).n_instructions() > OPAQUE_INSTRUCTIONS]


def saturation_threshold(model: Model, aux: str, mode: str | None = None):
    """An auxiliary expression of the declaration (e.g. the creep tyre's ``q0_sl``) at the equilibrium,
    translated to SymPy with symbolic parameters; None if the mode has no such auxiliary."""
    sp = _sympy()
    names = model.aux_names(mode)
    if aux not in names:
        return None
    pos = {n: sp.Symbol(n, positive=True) if p.min >= 0 else sp.Symbol(n, real=True)
           for n, p in model.parameters.items()}
    x0 = [sp.nsimplify(v) for v in model.x_vector(mode=mode)]
    u0 = [sp.nsimplify(v) for v in model.u_vector()]
    out = casadi_to_sympy(model.aux_function(mode), [x0, u0, [pos[n] for n in model.parameters]])[0]
    return sp.simplify(out[names.index(aux)])


@dataclass
class DelayCharacteristic:
    """The delay tyre's characteristic function and D-subdivision, derived symbolically.

    ``D_phys(lam)`` physical units; ``D(Lambda)`` dimensionless (time t/T); ``L_of_omega``,
    ``V2_of_omega``, ``V_of_omega``: the D-subdivision curves for κ = 0 (ω in units of 1/T);
    ``D_inf``: the limit L → ∞; ``limits``: [(j, lim_{ω→2jπ} V(ω))]; ``check``: max |D − D_decl|
    against the declaration's ``linear_dde`` at five values of Λ; ``paper_difference``: the simplified
    difference to the paper's printed L(ω)."""

    symbols: dict
    q_linear: object
    D_phys: object
    D: object
    L_of_omega: object
    V2_of_omega: object
    V_of_omega: object
    D_inf: object
    limits: list
    check: float
    paper_difference: object


def delay_tyre_characteristic(model: Model, values: Mapping[str, float] | None = None) -> DelayCharacteristic:
    """Derive D(λ) of the delay tyre from its declaration and solve D(iω) = 0 in closed form.

    The derivation uses the declaration only: the travelling-wave geometry ``extras["geometry"]``
    (Eqs. 14–15, CasADi -> SymPy), linearised in ψ; the torque integral of the functional
    ``M_contact`` = −c ∫_{−a}^{a} (l − x) q dx (Eq. 11, as the functional is declared); and the
    mode's equation for Ω̇ (CasADi -> SymPy, with M_contact as a symbol).  Then λ = Λ v/(2a) and the
    paper's groups (α, V, L, κ) give the dimensionless D(Λ), checked numerically against
    ``extras["linear_dde"]`` at ``values`` (defaults if None).

    Raises:
        AnalysisError: the model has no ``geometry`` / ``M_contact`` of the delay-tyre form.
    """
    sp = _sympy()
    for key in ("geometry", "linear_dde"):
        if key not in model.extras:
            raise AnalysisError(f"model {model.name} has no extras['{key}']: the characteristic function is derived "
                                f"from the delay tyre's contact geometry")
    if "M_contact" not in model.functionals:
        raise AnalysisError(f"model {model.name} has no functional M_contact (the torque of Eq. 11)")
    a, l, v, c, I_A = sp.symbols("a l v c I_A", positive=True)
    d = sp.Symbol("d", nonnegative=True)
    phys = {"a": a, "l": l, "v": v, "c": c, "I_A": I_A, "d": d}
    missing = [n for n in model.parameters if n not in phys]
    if missing:
        raise AnalysisError(f"model {model.name}: parameters {missing} are not those of the delay tyre (a, l, v, c, "
                            f"I_A, d)")
    s_, psi, lag, x, eps = sp.symbols("s psi psi_lag x epsilon", real=True)
    lam = sp.Symbol("lam")
    lmx, q = (o[0] for o in casadi_to_sympy(model.extras["geometry"], [[s_], [eps * psi], [eps * lag], [a], [l]]))
    lmx1 = sp.series(lmx, eps, 0, 2).removeO()
    q1 = sp.diff(q, eps).subs(eps, 0)
    s_sol = sp.solve(sp.Eq(lmx1, l - x), s_)[0]                         # s = v tau = a - x
    q_lin = sp.simplify(q1.subs(s_, s_sol))
    qh = q1.subs({s_: s_sol, psi: 1, lag: sp.exp(-lam * s_sol / v)})   # psi = e^{lam t}
    Mh = -c * sp.integrate(sp.expand((l - x) * qh), (x, -a, a), conds="none")
    X = sp.symbols("psi Omega", real=True)
    Msym = sp.Symbol("M_contact")
    u = [Msym if n == "M_contact" else sp.Integer(0) for n in list(model.inputs) + list(model.functionals)]
    f = casadi_to_sympy(model.rhs_function(), [list(X), u, [phys[n] for n in model.parameters]])[0]
    at0 = {X[0]: 0, X[1]: 0, Msym: 0}
    D_phys = sp.factor(lam**2 - sp.diff(f[1], X[1]).subs(at0) * lam - sp.diff(f[1], X[0]).subs(at0)
                         - sp.diff(f[1], Msym).subs(at0) * Mh)
    Lam, L, V, kap, al = sp.symbols("Lambda L V kappa alpha", positive=True)
    Dd = D_phys.subs(lam, Lam * v / (2 * a)).subs(I_A, 2 * a * c * (l**2 + a**2 / 3) / al**2)
    Dd = Dd.subs(d, kap * c / al).subs(v, 2 * a * al * V).subs(l, L * a)
    D = sp.factor(sp.cancel(sp.expand(Dd / al**2)))
    # numeric check against the declaration's own linear DDE (17): m2 Λ² + m1 Λ + m0 − ∫ kernel e^{Λθ}
    vals = model.resolve(values or {})
    lin = model.extras["linear_dde"](vals)
    th = sp.Symbol("theta")
    kern = sum(float(kc) * th**j for j, kc in enumerate(lin["kernel"]))
    Dlin = float(lin["m2"]) * Lam**2 + float(lin["m1"]) * Lam + float(lin["m0"]) \
        - sp.integrate(kern * sp.exp(Lam * th), (th, -float(lin["tau"]), 0), conds="none")
    av = model.alias_values(vals)
    Dn = D.subs({L: av["L"], V: av["V"], kap: av["kappa"]})
    check = max(abs(complex(sp.N((Dn - Dlin).subs(Lam, z)))) for z in (0.3 + 1j, 1.7 + 4j, -0.2 + 9j, 2.5 - 1j, 0.8))
    # D-subdivision, κ = 0, on λ = iω
    w = sp.Symbol("omega", positive=True)
    D0 = D.subs(kap, 0)
    Lr, Vr = sp.symbols("L V", real=True)
    Diw = sp.expand_complex(D0.subs({L: Lr, V: Vr}).subs(Lam, sp.I * w))
    re, im = sp.re(Diw), sp.im(Diw)
    # Im D(iω) is a polynomial in L with the factor L − 1 (k(L) = 0); the other factor is linear in L
    P = sp.Poly(sp.expand(sp.numer(sp.together(im))), Lr)
    quo, rem = sp.div(P, sp.Poly(Lr - 1, Lr))
    if not (rem.is_zero and quo.degree() == 1):
        raise AnalysisError(f"Im D(i omega) = 0 is not (L - 1) times a linear factor in L (degree {P.degree()}); "
                            f"the closed-form D-subdivision assumes the delay tyre's D(lambda)")
    c1_, c0_ = quo.all_coeffs()
    L_w = sp.simplify(sp.trigsimp(-c0_ / c1_))
    # Re D(iω) = 0 at L = L(ω) is linear in V²
    V2sym = sp.Symbol("V2")
    reV = sp.expand(sp.numer(sp.together(re.subs(Lr, L_w).subs(Vr, sp.sqrt(V2sym)))))
    PV = sp.Poly(reV, V2sym)
    if PV.degree() != 1:
        raise AnalysisError(f"Re D(i omega) = 0 is not linear in V^2 (degree {PV.degree()})")
    a1_, a0_ = PV.all_coeffs()
    V2 = sp.cancel(sp.trigsimp(-a0_ / a1_))   # the same form as simplify (cos 2ω terms), 3x faster
    V_w = sp.sqrt(V2)
    paper = 1 + 2 * (w * sp.cos(w) - sp.sin(w)) / (w * (1 - sp.cos(w)))
    diff = sp.simplify(L_w - paper)
    limits = [(j, sp.limit(V_w, w, 2 * j * sp.pi)) for j in (1, 2, 3)]
    D_inf = sp.simplify(sp.limit(D0, L, sp.oo))
    syms = {"a": a, "l": l, "v": v, "c": c, "I_A": I_A, "d": d, "lam": lam, "Lambda": Lam, "L": L, "V": V,
            "kappa": kap, "alpha": al, "omega": w, "x": x}
    return DelayCharacteristic(syms, q_lin, D_phys, D, L_w, V2, V_w, D_inf, limits, float(check), diff)
