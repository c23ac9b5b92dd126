"""The string tyre's report sections (issue 20): the closed-form D(λ) and boundaries of report.json.

Expected numbers from elsewhere than the report code: the DDE backend's Newton-refined Hopf crossing
(``stability_boundaries``, which works on the declaration's scaled third-order DDE ``linear_dde``, not
on the report's SymPy expression) must be a root of the report's D(λ); and the boundary l = a + σ of
every speed (module docstring of equations/string_tyre.py: the memory term vanishes there) must carry
the root iω_b of the report's ω_b.
"""

from __future__ import annotations


from shimmy_fmu.equations import get_model
from shimmy_fmu.report.stability_report import VIEWS
from shimmy_fmu.report.stability_report.context import Context
from shimmy_fmu.report.stability_report.string_report import string_sections


def _forms(ctx):
    out = {}
    for cf in ctx.closed:
        syms = {str(s): s for s in cf.expr.free_symbols}
        out[cf.name] = (cf.expr, syms)
    return out


def test_string_report_D_vanishes_at_the_backends_crossing_and_on_l_equal_a_plus_sigma():
    """The report's D(λ) (a SymPy expression) at the Hopf crossing in l ∈ [0.25, 0.4] found by the DDE
    backend (v = 5 m/s, others default; the crossing near l = 0.3258): |D(iω)| below 1e-8 of the size of
    its terms c·K0 (Newton converges the crossing to ~1e-13; D's terms are O(c l² a) ≈ 2e3 N m).  On
    l = a + σ = 0.2 its root is iω_b with the report's ω_b (same tolerance).  Both sections are ok."""
    from shimmy_fmu.analysis import stability_boundaries

    m = get_model("string-tyre")
    ctx = Context(m, {}, None, VIEWS["string-tyre"], None, quick=True)
    string_sections(ctx)
    assert [s.status for s in ctx.sections] == ["ok", "ok"]
    forms = _forms(ctx)
    D, S = forms["D"]
    vals = m.resolve({})
    bnd = stability_boundaries(m, "l", 0.25, 0.4)
    hopf = [c for c in bnd.crossings if c.kind == "hopf"]
    assert len(hopf) == 1 and abs(hopf[0].value - 0.3258) < 1e-3
    T = 2 * vals["a"] / vals["v"]
    w = hopf[0].omega / T        # the backend's ω is per unit of T = 2a/v
    at = {S[n]: vals[n] for n in S if n not in ("lambda", "l")}
    scale = vals["c"] * 0.02
    d = complex(D.subs(at).subs({S["l"]: hopf[0].value, S["lambda"]: 1j * w}).evalf(30))
    assert abs(d) < 1e-8 * scale, d
    lb, Sb = forms["l_boundary"]
    assert abs(float(lb.subs({Sb[n]: vals[n] for n in Sb})) - (vals["a"] + vals["sigma"])) < 1e-15
    wb, Sw = forms["omega_boundary"]
    wbv = float(wb.subs({Sw[n]: vals[n] for n in Sw}))
    d2 = complex(D.subs(at).subs({S["l"]: vals["a"] + vals["sigma"], S["lambda"]: 1j * wbv}).evalf(30))
    assert abs(d2) < 1e-8 * scale, d2
    assert ctx.numeric["characteristic_check"] < 1e-12
