"""The equations sections: the ODE models' equilibrium, linearisation and Routh–Hurwitz conditions,
``--solve``, the closed forms the paper states (Eq. 3, Eq. 10), and the delay tyre's
characteristic function, D-subdivision curves and criterion (20)."""

from __future__ import annotations

import math

import numpy as np

from shimmy_fmu.equations import model_names

from .context import Context, guarded
from .document import Section, lazy_sympy, numeric_value


def ode_linear_section(ctx: Context, sec: Section) -> None:
    """Equilibrium, Jacobian, characteristic polynomial, Routh–Hurwitz (symbolic, or numbers)."""
    from shimmy_fmu.analysis import linear_stability
    from shimmy_fmu.analysis.symbolic import MAX_SYMBOLIC_STATES

    from .symcache import stability_report_cached as symbolic_stability_report
    sp = lazy_sympy()
    m = ctx.model
    lin = linear_stability(m, ctx.params)
    eq_txt = ", ".join(f"{k} = {v:.6g}" for k, v in lin.equilibrium.items())
    sec.p(f"Equilibrium (straight running): {eq_txt or 'the declared start state'}; at the report's "
          f"parameters it is {'asymptotically stable' if lin.stable else 'UNSTABLE'} "
          f"({lin.unstable_count} root(s) with positive real part; {lin.method}).")
    ctx.numeric["linear_stability"] = lin.to_dict()
    n = len(m.state_names())
    if n > MAX_SYMBOLIC_STATES:
        sec.note(f"{n} states: the characteristic polynomial of degree {n} is out of reach of symbolic "
                 f"elimination (limit {MAX_SYMBOLIC_STATES} states), so this section gives numbers: the "
                 f"rightmost eigenvalues of the exact (CasADi) Jacobian at the equilibrium.", "warn")
        ev = np.asarray(lin.eigenvalues)[:8]
        sec.table(["#", "Re λ [1/s]", "Im λ [rad/s]"],
                  [[i + 1, f"{z.real:.8g}", f"{z.imag:.8g}"] for i, z in enumerate(ev)],
                  caption="rightmost eigenvalues at the report's parameters")
        return
    r = symbolic_stability_report(m, {}, values=ctx.values)
    ctx.symbolic = r
    for b in r.branches:
        sec.note(f"Switch in the declaration: the condition below {'holds' if b.holds else 'does not hold'} at the "
                 f"equilibrium with the report's parameters, so the linearisation is that of the "
                 f"{'first' if b.holds else 'second'} branch of the switch. The other branch is not seen by the "
                 f"linear analysis.", "warn")
        cond = b.condition
        if isinstance(cond, sp.core.relational.Relational):
            sec.eq(cond.lhs, cond.rhs, rel={"<": "<", "<=": "≤", ">": ">", ">=": "≥"}.get(cond.rel_op, cond.rel_op),
                   label="switch condition")
    A = r.jacobian
    X = [sp.Symbol(s) for s in r.states]
    sec.p("Linearisation ẋ = A x about the equilibrium, A = ∂f/∂x exact (all parameters symbolic; "
          "the declaration's CasADi expressions translated to SymPy):")
    sec.eq(sp.Symbol("A"), A)
    lam = sp.Symbol("lambda")
    poly = sum(c * lam ** (n - i) for i, c in enumerate(r.charpoly))
    sec.p("Characteristic polynomial det(λI − A) = Σ a_k λ^k:")
    sec.eq(sp.Function("P")(lam), poly)
    for i, c in enumerate(r.charpoly[1:], start=1):
        ctx.add_form(f"a_{n - i}", c, f"coefficient of lambda^{n - i} of det(lambda I - A) (a_{n} = 1)",
                     "declaration (CasADi Jacobian -> SymPy)")
    sec.p("Routh–Hurwitz: the equilibrium is asymptotically stable iff every a_k > 0 and every Hurwitz "
          "minor Δ_k > 0; the boundary where a complex pair crosses (Hopf) is Δ_{n−1} = 0.")
    if n >= 2:
        sec.eq(sp.Symbol(f"Delta_{n - 1}"), r.hurwitz[n - 2])
        ctx.add_form(f"Delta_{n - 1}", r.hurwitz[n - 2], "Hurwitz minor; its zero is the Hopf boundary",
                     "Routh-Hurwitz on the declaration's linearisation")
    del X


def solve_boundary(ctx: Context, name: str) -> dict:
    """The stability boundary solved for one parameter at the report's other values, numbers first.

    Δ_{n−1} (the Hopf boundary) and a₀ = det(−A) (a real root at zero) of the symbolic linearisation get every
    other parameter's value substituted, which leaves functions of ``name`` alone; a polynomial numerator is
    solved by its companion matrix (all roots), anything else by a sign scan (2000 points) with Brent
    refinement.  Kept: real roots inside the declared bounds of ``name`` at which the numeric stability code
    (``linear_stability``) finds a root on the imaginary axis (|Re λ| ≤ 1e-6·|λ|) of the right kind.

    Returns:
        ``{"parameter", "roots": [{"value", "kind", "omega", "eigenvalue"}], "rejected": [...], "method"}``.
    """
    import sympy as sp
    from scipy.optimize import brentq

    from shimmy_fmu.analysis import linear_stability
    from shimmy_fmu.analysis.symbolic import MAX_SYMBOLIC_STATES

    from .symcache import stability_report_cached as symbolic_stability_report
    m = ctx.model
    if m.kind != "ode" or name not in m.parameters or len(m.state_names()) > MAX_SYMBOLIC_STATES:
        return _solve_numeric(ctx, name)
    r = ctx.symbolic or symbolic_stability_report(m, {}, values=ctx.values)
    ctx.symbolic = r
    target = r.symbols[name]
    sub = {r.symbols[k]: sp.Float(v, 17) for k, v in ctx.values.items() if k != name and k in r.symbols}
    n = len(r.charpoly) - 1
    p = m.parameters[name]
    lo = p.min if math.isfinite(p.min) else -1e6
    hi = p.max if math.isfinite(p.max) else 1e6
    found, rejected = [], []
    for kind, expr in (("hopf", r.hurwitz[n - 2] if n >= 2 else None), ("real", r.charpoly[-1])):
        if expr is None:
            continue
        e = sp.numer(sp.together(sp.expand(expr.xreplace(sub))))
        cands: list[float] = []
        try:
            poly = sp.Poly(e, target)
            coeffs = [complex(c) for c in poly.all_coeffs()]
            if poly.degree() >= 1:
                z = np.roots(coeffs)
                cands = [float(w.real) for w in z if abs(w.imag) <= 1e-9 * max(1.0, abs(w))]
        except (sp.PolynomialError, sp.GeneratorsNeeded, TypeError):
            f = sp.lambdify(target, e, "numpy")
            xs = np.linspace(lo if p.min_inclusive else lo + 1e-9 * max(1, abs(lo)), hi, 2000)
            with np.errstate(all="ignore"):
                ys = np.real(np.asarray(f(xs), dtype=complex))
            for i in range(len(xs) - 1):
                if np.isfinite(ys[i]) and np.isfinite(ys[i + 1]) and ys[i] * ys[i + 1] < 0:
                    cands.append(brentq(lambda t: float(np.real(f(t))), xs[i], xs[i + 1], xtol=1e-14))
        for c in cands:
            inside = (c > lo or (p.min_inclusive and c == lo)) and (c < hi or (p.max_inclusive and c == hi))
            if not inside:
                rejected.append({"value": c, "kind": kind, "why": f"outside the bounds {p.interval()}"})
                continue
            lin = linear_stability(m, {**{k: v for k, v in ctx.params.items() if k != name}, name: c})
            ev = np.asarray(lin.eigenvalues)
            scale = max(1.0, float(np.max(np.abs(ev))))
            on_axis = ev[np.abs(ev.real) <= 1e-6 * scale]
            ok = [z for z in on_axis if (abs(z.imag) > 1e-6 * scale) == (kind == "hopf")]
            if ok:
                z = max(ok, key=lambda z: z.imag)
                found.append({"value": c, "kind": kind, "omega": abs(z.imag), "eigenvalue": [z.real, z.imag]})
            else:
                rejected.append({"value": c, "kind": kind, "why": "no root on the imaginary axis there (a spurious "
                                                                  "factor: e.g. a pair of real roots ±r)"})
    found.sort(key=lambda d: d["value"])
    return {"parameter": name, "roots": found, "rejected": rejected,
            "method": "numbers substituted into the Routh-Hurwitz boundary, then a polynomial (companion matrix) "
                      "or transcendental (scan + Brent) solve; each root verified by linear_stability"}


def _on_axis(ctx: Context, name: str, value: float, kind: str):
    """The root on the imaginary axis at ``name = value`` (the stability code's spectrum), or None."""
    from shimmy_fmu.analysis import linear_stability
    lin = linear_stability(ctx.model, {**{k: v for k, v in ctx.params.items() if k != name}, name: value})
    ev = np.asarray(lin.eigenvalues)
    scale = max(1.0, float(np.max(np.abs(ev))))
    ok = [z for z in ev[np.abs(ev.real) <= 1e-6 * scale] if (abs(z.imag) > 1e-6 * scale) == (kind == "hopf")]
    return max(ok, key=lambda z: z.imag) if ok else None


def _solve_numeric(ctx: Context, name: str) -> dict:
    """The boundary in ``name`` where no polynomial exists (a DDE: D(iω; name) = 0 is transcendental; an ODE
    beyond symbolic elimination): every crossing of the parameter's admissible range (the declared bounds,
    a finite window of 1/20 … 20 times the value where a bound is infinite) by the stability code's scan and
    Newton refinement, each verified on the imaginary axis."""
    from shimmy_fmu.analysis import stability_boundaries
    line = ctx.model.line(name, {k: v for k, v in ctx.params.items() if k != name})
    d = float(ctx.all_values()[name])
    lo0, hi = line.parameter.min, line.parameter.max
    # a bound at 0 (a speed, a length): roots accumulate there (V -> 0), so start at 1/20 of the value
    lo = line.lower_bound(open_margin=1e-9) if math.isfinite(lo0) and lo0 > 0 else (
        d / 20 if d > 0 else (lo0 if math.isfinite(lo0) else -20 * max(abs(d), 1.0)))
    hi = hi if math.isfinite(hi) and hi <= 20 * max(abs(d), 1e-12) else (20 * d if d > 0 else 20.0)
    b = stability_boundaries(ctx.model, name, lo, hi, {k: v for k, v in ctx.params.items() if k != name})
    found, rejected = [], []
    for c in b.crossings:
        z = _on_axis(ctx, name, c.value, c.kind)
        if z is None:
            rejected.append({"value": c.value, "kind": c.kind, "why": "no root on the imaginary axis there"})
        else:
            found.append({"value": c.value, "kind": c.kind, "omega": abs(z.imag), "eigenvalue": [z.real, z.imag]})
    return {"parameter": name, "roots": found, "rejected": rejected, "range": [lo, hi],
            "method": f"the characteristic equation at the report's other values, solved in {name} ∈ [{lo:.4g}, "
                      f"{hi:.4g}] ({b.method}); each root verified by linear_stability"}


def solve_section(ctx: Context, sec: Section) -> None:
    """--solve NAME: the boundary solved for NAME with the report's other values substituted."""
    from .names import greek
    res = solve_boundary(ctx, ctx.solve_for)
    ctx.numeric["solve"] = res
    name = greek(ctx.solve_for)
    m = ctx.model
    par = m.parameters[ctx.solve_for] if ctx.solve_for in m.parameters else m.aliases[ctx.solve_for].as_parameter()
    if "range" in res:
        sec.p(f"The characteristic equation (transcendental: no polynomial in {name}) with every other parameter "
              f"at the report's value, solved for {name} ∈ [{res['range'][0]:.4g}, {res['range'][1]:.4g}] by the "
              f"stability code's scan and Newton refinement; kept are the solutions at which the spectrum has a "
              f"root on the imaginary axis.")
    else:
        sec.p(f"The Hopf boundary Δ_{len(ctx.symbolic.charpoly) - 2} = 0 and the real-root boundary a₀ = 0 with every "
              f"other parameter at the report's value substituted first, solved for {name}; kept are the real "
              f"solutions inside {par.interval()} at which the eigenvalues of the Jacobian have a root on the "
              f"imaginary axis.")
    u = par.unit
    u = "" if u in ("1", "") else f" {u}"
    wunit = "rad per T" if m.kind == "dde" else "rad/s"
    if res["roots"]:
        sec.table([name + (f" [{u.strip()}]" if u else ""), "boundary", f"ω [{wunit}]", "check: λ on the axis"],
                  [[f"{r['value']:.10g}", "Hopf (a pair ±iω)" if r["kind"] == "hopf" else "real root λ = 0",
                    f"{r['omega']:.6g}", f"{r['eigenvalue'][0]:.2e} + {r['eigenvalue'][1]:.6g}i"] for r in res["roots"]])
    else:
        sec.note(f"no stability boundary in {name} at the report's other parameters", "info")
    if res["rejected"]:
        sec.p("Rejected solutions: " + "; ".join(f"{name} = {r['value']:.6g} ({r['why']})" for r in res["rejected"]) + ".")


def rigid_closed_forms(ctx: Context, sec: Section) -> None:
    from .symcache import stability_report_cached as symbolic_stability_report
    sp = lazy_sympy()
    m = ctx.model
    r0 = symbolic_stability_report(m, {"d_p": 0, "d_psi": 0}, solve_for="l", values=ctx.values)
    S = r0.symbols
    l_cr = r0.boundary[0]
    sec.p("Without damping (d_p = d_ψ = 0) the Hopf boundary Δ₂ = 0 solved for the caster length:")
    sec.eq(sp.Symbol("l_cr"), l_cr, ref="Eq. (3)")
    ctx.add_form("l_cr", l_cr, "critical caster length of the undamped rigid wheel; stable iff l > l_cr "
                 "(independent of v and s)", "Eq. (3)")
    a1 = r0.charpoly[2]
    w2 = sp.simplify(a1.subs(S["l"], l_cr))
    sec.p("On the boundary the roots ±iω have ω² = a₁ (monic cubic with a₂a₁ = a₀):")
    sec.eq(sp.Symbol("omega_cr"), sp.sqrt(w2), ref="Eq. (3)")
    ctx.add_form("omega_cr", sp.sqrt(w2), "shimmy frequency [rad/s] at l = l_cr, undamped", "Eq. (3), Routh-Hurwitz")
    r1 = symbolic_stability_report(m, {"d_p": 0}, solve_for="l", values=ctx.values)
    if r1.boundary:
        sec.p("With torsional damping d_ψ only, the boundary depends on the speed v (Fig. 2):")
        sec.eq(sp.Symbol("l_b"), r1.boundary[0], ref="Fig. 2")
        ctx.add_form("l_boundary_torsional_damping", r1.boundary[0],
                     "caster length on the Hopf boundary with torsional damping d_psi (d_p = 0)", "Fig. 2")


def creep_closed_forms(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis.symbolic import saturation_threshold

    from .symcache import stability_report_cached as symbolic_stability_report
    sp = lazy_sympy()
    m = ctx.model
    q_sl = saturation_threshold(m, "q0_sl")
    if q_sl is not None:
        sec.p("The creep force saturates (full sliding of the contact line) at |q₀| = q₀ₛₗ; the law is continuous "
              "but has a kink there, and a q₀|q₀| term at q₀ = 0 (partial sliding) that is not twice "
              "differentiable. At the equilibrium q₀ = 0 < q₀ₛₗ: the linearisation below is that of the partial-"
              "sliding branch and is exact; the saturation acts only on large cycles.")
        sec.eq(sp.Symbol("q0_sl"), q_sl, ref="Eq. (6)")
        ctx.add_form("q0_sl", q_sl, "leading-edge deflection [m] at which the whole contact slides (saturation)",
                     "Eq. (6) (derived in the model's docstring)")
    r0 = symbolic_stability_report(m, {"kappa": 0}, solve_for="l", values=ctx.values)
    S = r0.symbols
    l_cr = r0.boundary[0]
    sec.p("Without contact damping (κ = 0) the Hopf boundary solved for l:")
    sec.eq(sp.Symbol("l_cr"), l_cr, ref="Eq. (10)")
    ctx.add_form("l_cr", l_cr, "critical caster length of the creep-force tyre without damping; stable iff l > l_cr",
                 "Eq. (10)")
    w2 = sp.factor(sp.simplify(r0.charpoly[2].subs(S["l"], l_cr)))
    sec.eq(sp.Symbol("omega_cr"), sp.sqrt(w2), ref="Eq. (10)")
    ctx.add_form("omega_cr", sp.sqrt(w2), "shimmy frequency [rad/s] at l = l_cr, kappa = 0", "Eq. (10), Routh-Hurwitz")
    r = ctx.symbolic or symbolic_stability_report(m, {}, values=ctx.values)
    v = r.symbols["v"]
    num = sp.numer(sp.together(r.hurwitz[1]))
    poly = sp.Poly(sp.expand(num), v)
    coeffs = poly.all_coeffs()
    while coeffs and coeffs[-1] == 0:           # Δ₂ ∝ v (A v² + B v + C): drop the factor v
        coeffs = coeffs[:-1]
    if len(coeffs) == 3:
        Aq, Bq, Cq = (sp.factor(c) for c in coeffs)
        g = sp.gcd_list([Aq, Bq, Cq])
        Aq, Bq, Cq = (sp.factor(sp.cancel(c / g)) for c in (Aq, Bq, Cq))
        sec.p("With contact damping κ > 0 the Hopf condition Δ₂ = 0 is a quadratic in the speed, A v² + B v + C = 0 "
              "(positive factors removed): the wheel is unstable for v₁ < v < v₂ when the roots are real and "
              "positive (Sec. 4, κ > 0 in Fig. 2), stable at every speed otherwise.")
        for name, c in (("A", Aq), ("B", Bq), ("C", Cq)):
            sec.eq(sp.Symbol(f"{name}_v"), c, label="speed band")
            ctx.add_form(f"v_band_{name}", c, f"coefficient {name} of A v^2 + B v + C = 0 (Hopf boundary in v)",
                         "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        disc = sp.sqrt(Bq**2 - 4 * Aq * Cq)
        v1, v2 = (-Bq - disc) / (2 * Aq), (-Bq + disc) / (2 * Aq)
        sec.eq(sp.Symbol("v_1"), (-sp.Symbol("B_v") - sp.sqrt(sp.Symbol("B_v")**2 - 4 * sp.Symbol("A_v")
                                   * sp.Symbol("C_v"))) / (2 * sp.Symbol("A_v")), label="speed band")
        sec.eq(sp.Symbol("v_2"), (-sp.Symbol("B_v") + sp.sqrt(sp.Symbol("B_v")**2 - 4 * sp.Symbol("A_v")
                                   * sp.Symbol("C_v"))) / (2 * sp.Symbol("A_v")), label="speed band")
        ctx.add_form("v_1", v1, "lower speed of the unstable band (Hopf boundary), real only if B^2 > 4AC",
                     "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        ctx.add_form("v_2", v2, "upper speed of the unstable band (Hopf boundary), real only if B^2 > 4AC",
                     "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        vv = [ctx.closed[-2].value, ctx.closed[-1].value]
        if all(x is not None for x in vv):
            sec.p(f"At the report's parameters: v₁ = {vv[0]:.6g} m/s, v₂ = {vv[1]:.6g} m/s.")
        else:
            sec.p("At the report's parameters the band formulas give no real positive v₁ < v₂ (B² < 4AC, B > 0, or "
                  "κ = 0, where A = 0 and Eq. (10) decides at every speed).")
        kap_c = ctx.view.chart_params.get("kappa")
        if kap_c and "kappa" not in ctx.params:   # the chart's damping, for comparison with the chart
            at = {**ctx.all_values(), "kappa": kap_c}
            v12 = [numeric_value(v1, at), numeric_value(v2, at)]
            sec.p(f"With the chart's κ = {kap_c:g} N s/m² (other parameters as reported): " + (
                f"v₁ = {v12[0]:.6g} m/s, v₂ = {v12[1]:.6g} m/s." if all(x is not None and x > 0 for x in v12)
                else "no unstable speed band at this caster length."))
    caveat = m.extras.get("hopf_caveat")
    txt = caveat({**ctx.values, "kappa": max(ctx.values.get("kappa", 0.0), 1.0)}) if caveat else None
    if txt:
        from .names import greek_text
        sec.note("Hopf caveat of the declaration (κ > 0): " + greek_text(txt.replace("q0", "q₀").replace("l_cr", "l_cr")),
                 "warn")


def delay_sections(ctx: Context) -> None:
    """Characteristic function from the declaration, D-subdivision in closed form, criterion (20)."""
    from .verdict import delay_characteristic
    sp = lazy_sympy()
    try:
        dc, _src = delay_characteristic(ctx)
    except Exception as exc:  # the symbolic derivation failed: say so, the numeric sections go on
        err = exc

        def fail(sec: Section) -> None:
            raise err
        guarded(ctx, "linearisation", "Linearisation and characteristic function", "Eqs. (11)–(17)", fail)
        return
    S = dc.symbols

    own = _src == ctx.model.name

    def lin(sec: Section) -> None:
        if not own:
            sec.p(f"Model {ctx.model.name} is the paper's Eq. (17): the torque (11) integrated over the fixed "
                  f"window τ ∈ [0, T], θ = −τ/T ∈ [−1, 0], T = 2a/v, the integrand expanded to third order. To "
                  f"first order in ψ the fixed and the exact moving window give the same integrand "
                  f"(l − x)q/a² = u(uψ − (L − 1)ψ(t + θ)), u = L − 1 − 2θ (the window moves only at second order), "
                  f"so its characteristic function is that of {_src}, derived from {_src}'s contact geometry as "
                  f"follows and checked below against this model's own linear part.")
        sec.p(f"Linearising the travelling-wave geometry (14)–(15) of {'the' if own else _src + '’s'} declaration "
              "(translated from CasADi to SymPy): ψ ↦ εψ, first order in ε gives l − x = s + (l − a), i.e. s = vτ = a − x, and")
        sec.eq(sp.Symbol("q_1"), dc.q_linear, ref="Eq. (15), linearised")
        sec.p("Inserting ψ(t) = e^(λt) (so ψ(t − τ) = e^(−λ(a − x)/v)) into the torque M = −c∫(l − x) q dx "
              "(Eq. 11) and the declared equation of motion for Ω gives the characteristic function in physical "
              "units (λ in 1/s):")
        lam_r = sp.Symbol("lambda")      # the declaration's symbol 'lam' printed as λ
        sec.eq(sp.Function("D_phys")(lam_r), dc.D_phys.subs(S["lam"], lam_r), ref="Eqs. (11)–(15)")
        sec.p("With λ = Λ/T, T = 2a/v, α² = 2ac(l² + a²/3)/I_A, V = 1/(αT), L = l/a, κ = dα/c and division by α², "
              "only Λ, L, V, κ remain (the paper's D(λ) after Eq. 17, with Λ per unit of the dimensionless time "
              "t/T; κ is our Kelvin–Voigt tread damping):")
        sec.eq(sp.Function("D")(S["Lambda"]), dc.D, ref="D(λ), Sec. 5")
        ctx.add_form("D", dc.D, f"characteristic function of the linearised {ctx.model.name}, dimensionless "
                     f"(time t/T)", "Sec. 5 (after Eq. 17), derived from the declaration's geometry (14)-(15) and "
                     "torque (11)" + ("" if own else f" of {_src} (same linear part)"))
        chk = dc.check if own else _own_check(ctx, dc)
        sec.p(f"Check against {'the' if own else 'this'} model's own linear DDE (its declared coefficients "
              f"m₂Λ² + m₁Λ + m₀ − ∫₋₁⁰ k(θ)e^(Λθ)dθ) at the report's parameters: max |ΔD| = {chk:.2e} on 5 test "
              f"values of Λ.")
        ctx.numeric["characteristic_check"] = chk
        sec.note("Window: the linearisation of the exact moving contact window (Eq. 14: the tip laid τ ago sits at "
                 "l − x = vτ cos ψ + (l − a) cos(ψ − ψ(t − τ))) is the fixed window τ = (a − x)/v, θ ∈ [−1, 0]. "
                 "So everything linear in this report — D(Λ), the chart, L(ω), V(ω), double-Hopf points — holds for "
                 "both the exact moving window and the paper's fixed-window Eq. (17).", "info")

    def bounds(sec: Section) -> None:
        sec.p("D-subdivision (κ = 0): on λ = iω the imaginary part of D vanishes for L = 1 (k(L) = 0) or for the "
              "caster length L(ω); the real part then gives V(ω). SymPy solves Im D(iω) = 0 for L:")
        sec.eq(sp.Symbol("L"), sp.Integer(1), ref="Eq. (10) with σ = 0", label="boundary L = 1 (ω = 1/V)")
        sec.eq(sp.Function("L")(S["omega"]), dc.L_of_omega, ref="Fig. 5")
        sec.eq(sp.Function("V")(S["omega"]), dc.V_of_omega, ref="Fig. 5")
        ctx.add_form("L_of_omega", dc.L_of_omega, "D-subdivision curve: caster length L at frequency omega "
                     "(omega in units of 1/T; kappa = 0)", "Fig. 5, from Im D(i omega) = 0")
        ctx.add_form("V_of_omega", dc.V_of_omega, "D-subdivision curve: speed V at frequency omega (real where "
                     "V^2 > 0; kappa = 0)", "Fig. 5, from Re D(i omega) = 0")
        ctx.add_form("V2_of_omega", dc.V2_of_omega, "V(omega)^2 from Re D(i omega) = 0 at L = L(omega)", "Fig. 5")
        ctx.add_form("L_boundary", sp.Integer(1) + 0 * S["V"], "the boundary L = 1 (l = a) for every V, with "
                     "omega = 1/V", "Sec. 5, Eq. (10) with sigma = 0")
        sec.p(f"The derived L(ω) agrees with the paper's printed 1 + 2(ω cos ω − sin ω)/(ω(1 − cos ω)): "
              f"SymPy simplifies the difference to {dc.paper_difference}.")
        sec.p("L(ω) has poles at ω = 2jπ; there V(ω) → 1/(2jπ): the lobes of the chart approach the speeds")
        j = sp.Symbol("j", positive=True, integer=True)
        sec.eq(sp.Symbol("V_j"), 1 / (2 * sp.pi * j), ref="Sec. 5, after Eq. (20)", label="asymptotes, L → ∞")
        ctx.add_form("V_asymptote", 1 / (2 * sp.pi * j), "speeds V_j (j = 1, 2, ...) that the stability lobes "
                     "approach as L -> infinity", "Sec. 5, after Eq. (20)")
        sec.p("Limits computed by SymPy: " + ", ".join(f"V(ω → {2 * k}π) = {_plain_text(v)}" for k, v in dc.limits)
              + ".")
        sec.p("As L → ∞ the characteristic function tends to")
        sec.eq(sp.Function("D_inf")(S["Lambda"]), dc.D_inf, ref="Eq. (19)")
        sec.p("which is V² times that of ẍ + c₀x = c₁∫₋₁⁰ x(t + θ)dθ (Eq. 19) with c₀ = c₁ = 1/V². Stépán's "
              "criterion (Eq. 20): the zero solution of (19) is asymptotically stable iff")
        c0, c1 = sp.symbols("c_0 c_1", real=True)
        crit = sp.And(sp.StrictLessThan(0, c1), sp.StrictLessThan(c1, c0), sp.Ne(c0, 4 * j**2 * sp.pi**2))
        sec.eq(sp.Symbol("stable"), crit, rel="⇔", ref="Eq. (20)")
        ctx.add_form("criterion_20", crit, "Stepan's criterion for x'' + c0 x = c1 int_{-1}^0 x(t+theta) dtheta: "
                     "stable iff this holds for every j = 1, 2, ...", "Eq. (20)")
        sec.p("At L = ∞, c₁ = c₀ violates the first condition (a root λ = 0: the lateral position of a wheel on an "
              "infinitely long caster is neutral) and c₀ = 4j²π² gives the critical speeds V = 1/(2jπ).")
        w1, w2 = sp.symbols("omega_1 omega_2", positive=True)
        sec.p("Double-Hopf points are where two D-subdivision curves cross: two frequencies at one (V, L),")
        sec.eq(dc.L_of_omega.subs(S["omega"], w1), dc.L_of_omega.subs(S["omega"], w2), label="double Hopf")
        sec.eq(dc.V2_of_omega.subs(S["omega"], w1), dc.V2_of_omega.subs(S["omega"], w2), label="double Hopf")

        import sympy
        Lf = sympy.lambdify(S["omega"], dc.L_of_omega, "numpy")
        V2f = sympy.lambdify(S["omega"], dc.V2_of_omega, "numpy")

        def check(p) -> str:   # the defining system at the numeric double-Hopf point (second method)
            o1, o2 = p.omega1, p.omega2
            return (f"|L(ω1) − L(ω2)| = {abs(Lf(o1) - Lf(o2)):.1e}, "
                    f"|V(ω1) − V| = {abs(math.sqrt(max(V2f(o1), 0)) - p.values.get('V', math.nan)):.1e}")
        ctx.numeric["_codim2_check"] = check

    guarded(ctx, "linearisation", "Linearisation and characteristic function", "Eqs. (11)–(17), D(λ)", lin)
    guarded(ctx, "boundaries", "Stability boundaries in closed form", "Fig. 5, Eqs. (19)–(20)", bounds)


def _plain_text(expr) -> str:
    """A small SymPy number or expression as prose: 1/(2*pi) -> 1/(2π)."""
    sp = lazy_sympy()
    return sp.sstr(expr).replace("*pi", "π").replace("pi", "π").replace("**", "^").replace("*", "·")


def _own_check(ctx: Context, dc) -> float:
    """max |D − D_model| at five Λ, D_model from the model's own declared linear DDE."""
    from shimmy_fmu.analysis.dde.linear import from_dict
    sp = lazy_sympy()
    S = dc.symbols
    dde = from_dict(ctx.model.extras["linear_dde"](ctx.values), ctx.model.name)
    av = ctx.all_values()
    Dn = dc.D.subs({S["L"]: av["L"], S["V"]: av["V"], S["kappa"]: av["kappa"]})
    return max(abs(complex(sp.N(Dn.subs(S["Lambda"], z))) - complex(dde.D(z)))
               for z in (0.3 + 1j, 1.7 + 4j, -0.2 + 9j, 2.5 - 1j, 0.8))


def delay_window_note(ctx: Context, sec: Section) -> None:
    if ctx.model.extras.get("window") == "fixed":
        sec.note(f"Which window each result is for: {ctx.model.name} is the paper's Eq. (17), the contact window "
                 "held fixed at θ ∈ [−1, 0] (τ ∈ [0, T]) and the integrand truncated at third order. Its linear "
                 "results (D(Λ), the chart, L(ω), V(ω), double-Hopf points) are those of the exact moving window "
                 "too; its Hopf coefficients l1 are this fixed-window model's, and the Hopf table gives the exact "
                 "moving window's l1 (model delay-tyre) beside them: the two differ, on the first lobe even in "
                 "sign. The simulations integrate Eq. (17) itself (pseudospectral method), not the contact "
                 "memory.", "info")
        return
    eq17 = "delay-tyre-eq17" in model_names()
    sec.note("Which window each result is for: the characteristic function, the chart, the D-subdivision curves and "
             "the double-Hopf points are linear results, identical for the exact moving contact window (Eqs. 14–16) "
             "and the fixed window of Eq. (17). The Hopf coefficients l1 are those of the model's cubic truncation "
             "derived from the exact moving window (the declaration's third-order expansion; the paper's f, g of "
             "Eq. 17 are garbled in our copy)"
             + ("; the column 'fixed window Eq. (17)' gives the l1 of model delay-tyre-eq17 at the same points. "
                if eq17 else "; the fixed-window model delay-tyre-eq17 is not installed, so no fixed-window l1 is "
                             "shown. ")
             + "The simulations use the exact contact-line memory (moving window).", "info")
