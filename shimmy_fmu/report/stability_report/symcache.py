"""A disk cache of the delay tyre's symbolic characteristic function (the report's slowest step).

:func:`shimmy_fmu.analysis.symbolic.delay_tyre_characteristic` derives D(λ) and the D-subdivision
curves from the declaration with SymPy (integration, simplification, limits: 3–4 s, most of a delay
tyre report).  The result depends only on the declaration and the code, not on the parameter values
(those enter only the numeric check against the declared linear DDE), so it is kept as SymPy ``srepr``
text in ``$SHIMMY_FMU_SYMBOLIC_CACHE`` (default: ``symbolic/`` in the project's cache folder,
``$SHIMMY_FMU_CACHE`` or ``~/.cache/shimmy-fmu``) under a key that hashes the model's geometry and
right-hand side (CasADi serialisations), the source of the derivation and the SymPy version: any
change of those derives afresh.  ``SHIMMY_FMU_SYMBOLIC_CACHE=off`` disables it.  The check is
recomputed at the report's values every time, exactly as the derivation does it.

The ODE models' derivations are kept the same way (:func:`stability_report_cached`: the CasADi Jacobian
translated to SymPy, det(λI − A) and the Hurwitz minors, 2–6 s a report; :func:`model_equations_cached`:
the simplified equations of motion, 1–4 s): keyed by the CasADi serialisation of what they translate, the
arguments, the source of :mod:`shimmy_fmu.analysis.symbolic` and the SymPy version.  A linearisation that
decided a switch of the declaration at the report's values (:class:`~shimmy_fmu.analysis.symbolic.
BranchDecision`) is reused only when every such condition decides the same way at the new values.
"""

from __future__ import annotations

import hashlib
import inspect
import json
import os
from pathlib import Path
from typing import Mapping

_FIELDS = ("q_linear", "D_phys", "D", "L_of_omega", "V2_of_omega", "V_of_omega", "D_inf", "paper_difference")


def cache_dir() -> Path | None:
    """The folder of the cached derivations, or None when ``SHIMMY_FMU_SYMBOLIC_CACHE=off``."""
    env = os.environ.get("SHIMMY_FMU_SYMBOLIC_CACHE", "")
    if env.lower() in ("off", "0", "no", "none"):
        return None
    if env:
        return Path(env)
    root = os.environ.get("SHIMMY_FMU_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "shimmy-fmu") / "symbolic"


def _key(model) -> str:
    import sympy

    from shimmy_fmu.analysis import symbolic
    h = hashlib.sha256()
    h.update(model.name.encode())
    h.update(model.extras["geometry"].serialize().encode())
    h.update(model.rhs_function().serialize().encode())
    h.update(inspect.getsource(symbolic.delay_tyre_characteristic).encode())
    h.update(inspect.getsource(symbolic.casadi_to_sympy).encode())
    h.update(sympy.__version__.encode())
    return h.hexdigest()[:32]


def _check(model, D, S, values) -> float:
    """max |D − D_decl| at five Λ (the derivation's own check, at these values)."""
    import sympy as sp
    vals = model.resolve(values or {})
    lin = model.extras["linear_dde"](vals)
    th = sp.Symbol("theta")
    Lam = S["Lambda"]
    kern = sum(float(kc) * th**j for j, kc in enumerate(lin["kernel"]))
    Dlin = float(lin["m2"]) * Lam**2 + float(lin["m1"]) * Lam + float(lin["m0"]) \
        - sp.integrate(kern * sp.exp(Lam * th), (th, -float(lin["tau"]), 0), conds="none")
    av = model.alias_values(vals)
    Dn = D.subs({S["L"]: av["L"], S["V"]: av["V"], S["kappa"]: av["kappa"]})
    return max(abs(complex(sp.N((Dn - Dlin).subs(Lam, z)))) for z in (0.3 + 1j, 1.7 + 4j, -0.2 + 9j, 2.5 - 1j, 0.8))


def delay_characteristic_cached(model, values: Mapping[str, float] | None = None):
    """:func:`~shimmy_fmu.analysis.symbolic.delay_tyre_characteristic`, from the disk cache when it holds
    this declaration's derivation (``cached`` attribute True), else derived and stored."""
    import sympy as sp

    from shimmy_fmu.analysis.symbolic import DelayCharacteristic, delay_tyre_characteristic
    d = cache_dir()
    f = None
    if d is not None:
        try:
            f = d / f"delay-characteristic-{_key(model)}.json"
            if f.exists():
                raw = json.loads(f.read_text())
                S = {k: sp.sympify(v) for k, v in raw["symbols"].items()}     # srepr text: exact, assumptions kept
                fields = {k: sp.sympify(raw[k]) for k in _FIELDS}
                limits = [(j, sp.sympify(v)) for j, v in raw["limits"]]
                dc = DelayCharacteristic(S, fields["q_linear"], fields["D_phys"], fields["D"], fields["L_of_omega"],
                                         fields["V2_of_omega"], fields["V_of_omega"], fields["D_inf"], limits,
                                         _check(model, fields["D"], S, values), fields["paper_difference"])
                dc.cached = True
                return dc
        except Exception:  # an unreadable or stale entry: derive afresh (and overwrite it below)
            pass
    dc = delay_tyre_characteristic(model, values)
    dc.cached = False
    if f is not None:
        try:
            f.parent.mkdir(parents=True, exist_ok=True)
            raw = {"symbols": {k: sp.srepr(v) for k, v in dc.symbols.items()},
                   "limits": [(int(j), sp.srepr(v)) for j, v in dc.limits]}
            raw.update({k: sp.srepr(getattr(dc, k)) for k in _FIELDS})
            tmp = f.with_suffix(".tmp")
            tmp.write_text(json.dumps(raw))
            tmp.replace(f)
        except OSError:   # a read-only home: no cache, same result
            pass
    return dc


# ---------------------------------------------------------------------------------------------------
# the ODE models' derivations
def _source_hash() -> bytes:
    from shimmy_fmu.analysis import symbolic
    return hashlib.sha256(Path(symbolic.__file__).read_bytes()).digest()


def _encode(x):
    """JSON of a derivation's result: SymPy objects as ``srepr`` text (exact, assumptions kept)."""
    import sympy as sp
    if isinstance(x, sp.MatrixBase):
        return {"M": [x.rows, x.cols, [sp.srepr(e) for e in x]]}
    if isinstance(x, sp.Basic):
        return {"S": sp.srepr(x)}
    if isinstance(x, (list, tuple)):
        return [_encode(e) for e in x]
    if isinstance(x, dict):
        return {"D": [[k, _encode(v)] for k, v in x.items()]}
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    raise TypeError(f"cannot cache a {type(x).__name__}")


def _decode(x):
    """The inverse of :func:`_encode`.  The text is read with SymPy's evaluation off: the stored trees were
    evaluated when they were derived, and re-evaluating one can restructure it (a number times a sum is
    distributed), so the tree read is the tree stored."""
    import sympy as sp
    with sp.evaluate(False):
        return _decode_tree(x)


def _decode_tree(x):
    import sympy as sp
    if isinstance(x, list):
        return [_decode_tree(e) for e in x]
    if isinstance(x, dict):
        if "M" in x:
            r, c, es = x["M"]
            return sp.Matrix(r, c, [sp.sympify(e) for e in es])
        if "S" in x:
            return sp.sympify(x["S"])
        return {k: _decode_tree(v) for k, v in x["D"]}
    return x


def _memo(kind: str, parts: list[bytes], compute, valid=lambda value: True):
    """``compute()`` through the disk cache: the entry ``kind-<hash of parts>.json``; a stale, unreadable or
    (by ``valid``) inapplicable entry is derived afresh and overwritten.  Returns (value, from the cache)."""
    import sympy
    d = cache_dir()
    f = None
    if d is not None:
        h = hashlib.sha256()
        for part in [kind.encode(), _source_hash(), sympy.__version__.encode(), *parts]:
            h.update(hashlib.sha256(part).digest())
        f = d / f"{kind}-{h.hexdigest()[:32]}.json"
        try:
            if f.exists():
                value = _decode(json.loads(f.read_text()))
                if valid(value):
                    return value, True
        except Exception:  # an unreadable or stale entry: derive afresh (and overwrite it below)
            pass
    value = compute()
    if f is not None:
        try:
            f.parent.mkdir(parents=True, exist_ok=True)
            tmp = f.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(_encode(value)))
            tmp.replace(f)
        except (OSError, TypeError):   # a read-only home, or a result the cache cannot hold: no cache
            pass
    return value, False


def _model_parts(model, functions) -> list[bytes]:
    """What a derivation from the declaration depends on besides its arguments: the model's name, its
    parameters with the sign assumption their bounds give, inputs (start values), functionals, states
    and the CasADi serialisation of the functions translated."""
    pars = [(n, p.min >= 0) for n, p in model.parameters.items()]
    return [model.name.encode(), repr(pars).encode(),
            repr([(n, float(i.start)) for n, i in model.inputs.items()]).encode(),
            repr(list(model.functionals)).encode()] + [f.serialize().encode() for f in functions]


def stability_report_cached(model, fixed=None, *, solve_for=None, mode=None, values=None):
    """:func:`~shimmy_fmu.analysis.symbolic.symbolic_stability_report` through the disk cache (attribute
    ``cached``).  An entry is used only if each switch condition its linearisation decided at the
    values of its derivation decides the same way at ``values`` (the translation then takes the same
    branches, so the result is the same)."""
    from shimmy_fmu.analysis.symbolic import BranchDecision, SymbolicReport, symbolic_stability_report
    fixed = dict(fixed or {})

    def compute():
        r = symbolic_stability_report(model, fixed, solve_for=solve_for, mode=mode, values=values)
        return {"model": r.model, "states": r.states, "jacobian": r.jacobian, "charpoly": r.charpoly,
                "hurwitz": r.hurwitz, "boundary": r.boundary, "symbols": r.symbols,
                "branches": [[b.condition, b.holds, b.where] for b in r.branches]}

    def valid(v):
        vals = dict(values) if values is not None else model.resolve(fixed)
        decide = {v["symbols"][k]: float(vals[k]) for k in model.parameters}
        return all(bool(cond.subs(decide)) == holds for cond, holds, _ in v["branches"])

    try:
        parts = _model_parts(model, [model.jacobian_function(mode)]) + [
            repr(model.x_vector(mode=mode)).encode(), repr(model.u_vector()).encode(),
            repr(sorted((k, float(v)) for k, v in fixed.items())).encode(), repr((solve_for, mode)).encode()]
    except Exception:   # a model the key cannot describe: no cache (the derivation raises what it raises)
        r = symbolic_stability_report(model, fixed, solve_for=solve_for, mode=mode, values=values)
        r.cached = False
        return r
    v, hit = _memo("ode-stability", parts, compute, valid)
    r = SymbolicReport(v["model"], v["states"], v["jacobian"], v["charpoly"], v["hurwitz"], fixed, solve_for,
                       v["boundary"], [BranchDecision(c, h, w) for c, h, w in v["branches"]], v["symbols"])
    r.cached = hit
    return r


def model_equations_cached(model, mode=None):
    """:func:`~shimmy_fmu.analysis.symbolic.model_equations` through the disk cache."""
    from shimmy_fmu.analysis.symbolic import EquationItem, model_equations
    m = model.mode(mode)

    def compute():
        return [[e.state, e.lhs, e.lhs_tex, e.lhs_mathml, e.expr, e.note] for e in model_equations(model, mode)]

    try:
        parts = _model_parts(model, [model.rhs_function(m.name), model.aux_function(m.name)]) + [
            repr((m.name, list(m.states), list(m.aux), model.default_mode)).encode()]
    except Exception:
        return model_equations(model, mode)
    v, _ = _memo("ode-equations", parts, compute)
    return [EquationItem(*row) for row in v]
