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


def _sympy():
    import sympy
    return sympy


def casadi_to_sympy(fn: ca.Function, inputs: list[list]) -> list:
    """Evaluate an SX ``ca.Function`` on SymPy objects: ``inputs[i][k]`` is the k-th nonzero of input
    i.  Returns the list of outputs, each a list of SymPy expressions (dense, column-major)."""
    sp = _sympy()
    unary = {ca.OP_NEG: lambda a: -a, ca.OP_SQRT: sp.sqrt, ca.OP_SQ: lambda a: a**2, ca.OP_SIN: sp.sin,
             ca.OP_COS: sp.cos, ca.OP_TAN: sp.tan, ca.OP_EXP: sp.exp, ca.OP_LOG: sp.log, ca.OP_FABS: sp.Abs,
             ca.OP_INV: lambda a: 1 / a, ca.OP_ASIN: sp.asin, ca.OP_ACOS: sp.acos, ca.OP_ATAN: sp.atan,
             ca.OP_SINH: sp.sinh, ca.OP_COSH: sp.cosh, ca.OP_TANH: sp.tanh, ca.OP_SIGN: sp.sign,
             ca.OP_TWICE: lambda a: 2 * a, ca.OP_ASSIGN: lambda a: a}
    binary = {ca.OP_ADD: lambda a, b: a + b, ca.OP_SUB: lambda a, b: a - b, ca.OP_MUL: lambda a, b: a * b,
              ca.OP_DIV: lambda a, b: a / b, ca.OP_POW: lambda a, b: a**b, ca.OP_CONSTPOW: lambda a, b: a**b,
              ca.OP_ATAN2: sp.atan2, ca.OP_FMIN: sp.Min, ca.OP_FMAX: sp.Max,
              ca.OP_IF_ELSE_ZERO: lambda c, x: sp.Piecewise((x, sp.Ne(c, 0)), (0, True))}
    work: dict[int, object] = {}
    outs = [[sp.Integer(0)] * fn.sparsity_out(i).numel() for i in range(fn.n_out())]
    for k in range(fn.n_instructions()):
        op = fn.instruction_id(k)
        i_in, i_out = fn.instruction_input(k), fn.instruction_output(k)
        if op == ca.OP_INPUT:
            work[i_out[0]] = inputs[i_in[0]][i_in[1]]
        elif op == ca.OP_OUTPUT:
            sp_out = fn.sparsity_out(i_out[0])
            rows, cols = sp_out.get_triplet()
            r, c = rows[i_out[1]], cols[i_out[1]]
            outs[i_out[0]][r + c * sp_out.size1()] = work[i_in[0]]
        elif op == ca.OP_CONST:
            val = fn.instruction_constant(k)
            work[i_out[0]] = sp.nsimplify(val) if float(val).is_integer() or abs(val * 12 - round(val * 12)) < 1e-15 \
                else sp.Float(val)
        elif op in unary:
            work[i_out[0]] = unary[op](work[i_in[0]])
        elif op in binary:
            work[i_out[0]] = binary[op](work[i_in[0]], work[i_in[1]])
        else:
            raise AnalysisError(f"CasADi operation {op} has no SymPy translation (instruction {k} of {fn.name()})")
    return outs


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

    def to_dict(self) -> dict:
        s = str
        return {"model": self.model, "states": self.states, "fixed": self.fixed,
                "jacobian": [[s(e) for e in row] for row in self.jacobian.tolist()],
                "charpoly": [s(c) for c in self.charpoly], "hurwitz": [s(h) for h in self.hurwitz],
                "solve_for": self.solve_for, "boundary": [s(b) for b in self.boundary]}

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
    return [sp.factor(sp.simplify(H[:k, :k].det())) for k in range(1, n + 1)]


def symbolic_stability_report(model: Model, fixed: Mapping[str, float] | None = None, *,
                              solve_for: str | None = None, mode: str | None = None) -> SymbolicReport:
    """Closed-form linearisation, characteristic polynomial and Routh–Hurwitz conditions.

    Args:
        model: an ODE model.
        fixed: parameter values to substitute (e.g. ``{"d_p": 0, "d_psi": 0}``); others stay symbols.
        solve_for: a parameter symbol to solve the boundary Δ_{n-1} = 0 for (positive real solutions).
        mode: the mode to linearise (default mode).
    Raises:
        ParameterError: unknown parameter names.  AnalysisError: an operation SymPy cannot express.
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
    u0 = [sp.nsimplify(v) for v in model.u_vector()]
    J = casadi_to_sympy(model.jacobian_function(mode), [x0, u0, psyms])[0]
    n = len(x0)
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
    return SymbolicReport(model.name, list(model.state_names(mode)), A, coeffs, minors, fixed, solve_for, boundary)
