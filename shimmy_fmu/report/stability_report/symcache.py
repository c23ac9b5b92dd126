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
