"""Fast evaluation of CasADi SX functions from Python: the SX algorithm translated once into
straight-line Python on floats (a CasADi call from Python costs ~100 µs; this ~5 µs).

Used by the ODE simulator (:mod:`.simulate`) and the delay-tyre simulator (:mod:`.dde.simulate`);
a module of its own so that neither imports the other for it.
"""

from __future__ import annotations

import math
from typing import Callable

import casadi as ca
import numpy as np

_UNARY = {
    "OP_SIN": "_m.sin({0})", "OP_COS": "_m.cos({0})", "OP_TAN": "_m.tan({0})", "OP_EXP": "_m.exp({0})",
    "OP_LOG": "_m.log({0})", "OP_SQRT": "_m.sqrt({0})", "OP_SQ": "({0}*{0})", "OP_TWICE": "(2.0*{0})",
    "OP_NEG": "(-{0})", "OP_INV": "(1.0/{0})", "OP_FABS": "abs({0})", "OP_ASIN": "_m.asin({0})",
    "OP_ACOS": "_m.acos({0})", "OP_ATAN": "_m.atan({0})", "OP_SINH": "_m.sinh({0})", "OP_COSH": "_m.cosh({0})",
    "OP_TANH": "_m.tanh({0})", "OP_FLOOR": "float(_m.floor({0}))", "OP_CEIL": "float(_m.ceil({0}))",
    "OP_SIGN": "(({0} > 0) - ({0} < 0) + 0.0)", "OP_NOT": "float(not {0})", "OP_ASSIGN": "{0}",
    "OP_LOG1P": "_m.log1p({0})", "OP_EXPM1": "_m.expm1({0})", "OP_ERF": "_m.erf({0})",
}
_BINARY = {
    "OP_ADD": "({0}+{1})", "OP_SUB": "({0}-{1})", "OP_MUL": "({0}*{1})", "OP_DIV": "({0}/{1})",
    "OP_POW": "_m.pow({0},{1})", "OP_CONSTPOW": "_m.pow({0},{1})", "OP_ATAN2": "_m.atan2({0},{1})",
    "OP_FMIN": "min({0},{1})", "OP_FMAX": "max({0},{1})", "OP_LT": "float({0}<{1})", "OP_LE": "float({0}<={1})",
    "OP_EQ": "float({0}=={1})", "OP_NE": "float({0}!={1})", "OP_AND": "float(bool({0}) and bool({1}))",
    "OP_OR": "float(bool({0}) or bool({1}))", "OP_IF_ELSE_ZERO": "({1} if {0} else 0.0)",
    "OP_COPYSIGN": "_m.copysign({0},{1})", "OP_HYPOT": "_m.hypot({0},{1})", "OP_FMOD": "_m.fmod({0},{1})",
}
_OPS = {getattr(ca, k): k for k in dir(ca) if k.startswith("OP_")}


def _python_source(fun: ca.Function) -> str | None:
    lines = [f"def _f({', '.join(f'a{i}' for i in range(fun.n_in()))}):"]
    outs = []
    for j in range(fun.n_out()):
        sp = fun.sparsity_out(j)
        outs.append(None if sp.is_dense() else sp.find())
        lines.append(f"    o{j} = [0.0]*{sp.numel()}")
    for k in range(fun.n_instructions()):
        op = _OPS.get(fun.instruction_id(k), "?")
        o, i = fun.instruction_output(k), fun.instruction_input(k)
        if op == "OP_INPUT":
            lines.append(f"    w{o[0]} = a{i[0]}[{i[1]}]")
        elif op == "OP_OUTPUT":
            idx = o[1] if outs[o[0]] is None else outs[o[0]][o[1]]
            lines.append(f"    o{o[0]}[{idx}] = w{i[0]}")
        elif op == "OP_CONST":
            c = float(fun.instruction_constant(k))
            lines.append(f"    w{o[0]} = {c!r}" if math.isfinite(c) else f"    w{o[0]} = float('{c}')")
        elif op in _UNARY:
            lines.append(f"    w{o[0]} = " + _UNARY[op].format(f"w{i[0]}"))
        elif op in _BINARY:
            lines.append(f"    w{o[0]} = " + _BINARY[op].format(f"w{i[0]}", f"w{i[1]}"))
        else:
            return None
    lines.append("    return [" + ", ".join(f"o{j}" for j in range(fun.n_out())) + "]")
    return "\n".join(lines)


def fast_function(fun: ca.Function) -> Callable[..., list]:
    """A fast Python equivalent of the SX function ``fun`` (dense vector inputs).

    The SX algorithm is translated once into straight-line Python on floats.  Arithmetic exceptions
    (division by zero, sqrt of a negative number) fall back to CasADi, so inf/NaN results match it.

    Args:
        fun: a CasADi SX function.

    Returns:
        ``call(*args) -> list`` of flat lists, one per output (column-major); arguments are sequences
        of floats.
    """
    def via_casadi(*args):
        res = fun.call([ca.DM(list(a)) if len(a) else ca.DM(0, 1) for a in args])
        return [np.asarray(r.full(), dtype=float).ravel(order="F").tolist() for r in res]

    src = _python_source(fun) if fun.is_a("SXFunction") else None
    if src is None:
        return via_casadi
    ns: dict = {"_m": math}
    exec(compile(src, f"<fast {fun.name()}>", "exec"), ns)
    fast = ns["_f"]

    def call(*args):
        try:
            return fast(*args)
        except (ZeroDivisionError, ValueError, OverflowError):
            return via_casadi(*args)

    return call
