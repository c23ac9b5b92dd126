r"""The executive summary a design review reads first: is the design point stable, by how much, and
what would move it further from shimmy.

:func:`design_verdict` computes, at the report's parameters,

* the linear stability of straight running (``linear_stability``), the least-stable mode (rightmost
  root with Im λ ≥ 0), its damping ratio ζ = −Re λ/|λ| and its frequency (Hz, and in the model's own
  time unit: per second for the ODE models, per dimensionless time T = 2a/v for the delay tyres);
* the margin to the nearest stability boundary along each varied parameter (the chart's axes and the
  continuation parameter): ``stability_boundaries`` over the chart's range (widened to contain the
  design value), the nearest crossing, its distance (value and %), and there the Hopf normal form
  (``hopf_normal_form``: criticality, l1, the amplitude law A ≈ c·√|μ − μ_c| of the cycle);
* the sensitivities of the leading root's real part to every parameter, exact:

  - ODE: dλ/dp = wᴴ (∂J/∂p + ∂J/∂x·dx₀/dp) q / (wᴴ q) from the declaration's CasADi Jacobians
    (the analysis backend's own formula, :meth:`shimmy_fmu.analysis.ode._Problem.dlambda`);
  - DDE: dλ/dp = −(∂D/∂p)/(∂D/∂λ) at the root, with D the characteristic function derived
    symbolically from the declaration (physical D(λ) for the physical parameters, the dimensionless
    D(Λ) for L, V, κ; SymPy derivatives, so exact).

The result is a plain dict (``report.json``'s ``verdict``) that :func:`verdict_section` renders.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .context import Context
from .document import Section
from .names import greek, greek_text, least_stable as _least_stable, pretty_unit  # noqa: F401 (re-exported)

#: |Re λ| ≤ ON_BOUNDARY·|λ| counts as "on the boundary" (the roots are accurate to ~1e-12 relative;
#: 1e-9 leaves room for a design point given to 9 digits, e.g. a value copied from the boundary table)
ON_BOUNDARY = 1e-9




def _axes(ctx: Context) -> list[tuple[str, float, float]]:
    from .chart import view_axes
    out: list[tuple[str, float, float]] = []
    try:
        x, y = view_axes(ctx)
        out += [(x[0], x[1], x[2]), (y[0], y[1], y[2])]
    except Exception:  # a model without two free parameters has no chart axes: margins along vary only
        pass
    v = ctx.view
    if v.vary and v.vary_range and v.vary not in [a[0] for a in out]:
        out.append((v.vary, v.vary_range[0], v.vary_range[1]))
    return out


def _search_range(ctx: Context, name: str, lo: float, hi: float, d: float) -> tuple[float, float]:
    line = ctx.model.line(name, {k: v for k, v in ctx.params.items() if k != name})
    lo, hi = min(lo, 0.5 * d) if d > 0 else lo, max(hi, 2.0 * d) if d > 0 else hi
    lo = max(lo, line.lower_bound(open_margin=1e-9))
    hi = min(hi, line.parameter.max)
    return lo, hi


def _margin(ctx: Context, name: str, lo: float, hi: float) -> dict[str, Any]:
    from shimmy_fmu.analysis import hopf_normal_form, stability_boundaries
    vals = ctx.all_values()
    d = float(vals[name])
    lo, hi = _search_range(ctx, name, lo, hi, d)
    params = {k: v for k, v in ctx.params.items() if k != name}
    bnd = stability_boundaries(ctx.model, name, lo, hi, params)
    out: dict[str, Any] = {"parameter": name, "design_value": d, "searched": [lo, hi], "unit": _unit(ctx, name),
                           "method": bnd.method}
    if not bnd.crossings:
        out.update(boundary=None, text=f"no boundary for {greek(name)} in [{lo:.4g}, {hi:.4g}]"
                                       f"{_fmt_unit(out['unit'])}")
        return out
    c = min(bnd.crossings, key=lambda c: abs(c.value - d))
    out.update(boundary=c.value, kind=c.kind, direction=c.direction, margin=c.value - d,
               margin_percent=100.0 * (c.value - d) / d if d != 0 else None, omega=c.omega)
    if c.kind == "hopf":
        try:
            h = hopf_normal_form(ctx.model, name, c.value, params)
            side = "above" if d > h.value else "below"
            out["hopf"] = {"value": h.value, "omega": h.omega, "l1": h.l1, "criticality": h.criticality,
                           "amplitude_coefficient": h.amplitude_coefficient, "amplitude_of": h.amplitude_of,
                           "cycle_side": h.cycle_side, "design_side": side, "status": h.status}
            if h.cycle_side == side and math.isfinite(h.amplitude_coefficient):
                out["hopf"]["amplitude_at_design"] = h.amplitude_coefficient * math.sqrt(abs(d - h.value))
            base = ctx.model.extras.get("base_model") if ctx.model.extras.get("window") == "fixed" else None
            if base:      # Eq. (17): the exact moving window's l1 at the same point, beside this model's
                hb = hopf_normal_form(base, name, c.value, params)
                out["hopf"]["exact_window"] = {"model": base, "l1": hb.l1, "criticality": hb.criticality}
        except Exception as exc:  # the margin stands without the normal form; say why it is missing
            out["hopf"] = {"status": f"failed: {type(exc).__name__}: {exc}"}
    return out


def _unit(ctx: Context, name: str) -> str:
    m = ctx.model
    u = m.parameters[name].unit if name in m.parameters else m.aliases[name].unit if name in m.aliases else ""
    return "" if u in ("1", "") else u


def _ode_sensitivities(ctx: Context, lam0: complex) -> tuple[dict[str, complex], str]:
    from shimmy_fmu.analysis.ode import _eig_lr, _Problem
    out = {}
    names = [n for n in ctx.model.parameters] + [a for a in ctx.model.aliases]
    for name in names:
        try:
            fixed = {k: v for k, v in ctx.params.items() if k != name}
            pr = _Problem(ctx.model, fixed, name, None, {})
            mu = float(ctx.all_values()[name])
            vals, p, x0, A = pr.point(mu)
            lam, q, w = _eig_lr(A, lam0)
            with np.errstate(invalid="ignore", divide="ignore"):   # a defective root: wᴴq = 0, no derivative
                dl = pr.dlambda(mu, x0, p, A, lam, q, w)
            if np.isfinite(dl):
                out[name] = dl
        except Exception:   # a name that cannot move alone (e.g. an alias and its parameter both given)
            continue
    return out, ("exact: dλ/dp = wᴴ(∂J/∂p + ∂J/∂x·dx₀/dp)q/(wᴴq) from the declaration's CasADi Jacobians "
                 "(q, w right and left eigenvectors)")


def delay_characteristic(ctx: Context):
    """The symbolic D of a delay-tyre declaration (the exact model's for delay-tyre-eq17, whose linear
    part it is: checked against the model's own linear DDE), or None for other DDE models."""
    from shimmy_fmu.equations import get_model

    from .symcache import delay_characteristic_cached as delay_tyre_characteristic
    if ctx.delay_char is not None:
        return ctx.delay_char
    m = ctx.model
    if "geometry" in m.extras:
        ctx.delay_char = delay_tyre_characteristic(m, ctx.values), m.name
    elif m.name == "delay-tyre-eq17":
        ctx.delay_char = delay_tyre_characteristic(get_model("delay-tyre"), ctx.values), "delay-tyre"
    else:
        ctx.delay_char = None, None
    return ctx.delay_char


def _dde_sensitivities(ctx: Context, Lam0: complex, T: float) -> tuple[dict[str, complex], str]:
    import sympy as sp
    try:
        dc, src = delay_characteristic(ctx)
    except Exception:  # a DDE whose D is not derived symbolically (e.g. the string tyre): the generic path
        dc, src = None, None
    out: dict[str, complex] = {}
    if dc is None:
        from shimmy_fmu.analysis.dde.locate import _Problem
        pr = _Problem(ctx.model, ctx.params)
        dde, _ = pr.dde()
        dDl = complex(dde.dD(Lam0))
        for name in list(ctx.model.parameters) + list(ctx.model.aliases):
            try:
                over = {name: float(ctx.all_values()[name])}
                out[name] = -complex(pr.dD_dpar(Lam0, over, name)) / dDl / T
            except Exception:  # a name that cannot move alone
                continue
        return out, "dλ/dp = −(∂D/∂p)/(∂D/∂λ), ∂D/∂p by central differences of the declared coefficients"
    S = dc.symbols
    vals = ctx.all_values()
    lam_s = S["lam"]
    phys = [n for n in ("a", "l", "v", "c", "I_A", "d") if n in ctx.model.parameters]
    sub = {S[n]: vals[n] for n in phys}
    lam_phys = Lam0 / T
    Dl = complex(sp.N(sp.diff(dc.D_phys, lam_s).subs(sub).subs(lam_s, lam_phys)))
    for n in phys:
        dp = complex(sp.N(sp.diff(dc.D_phys, S[n]).subs(sub).subs(lam_s, lam_phys)))
        out[n] = -dp / Dl                      # per second per unit of n
    Lam = S["Lambda"]
    gsub = {S[g]: vals[g] for g in ("L", "V", "kappa") if g in vals}
    DL = complex(sp.N(sp.diff(dc.D, Lam).subs(gsub).subs(Lam, Lam0)))
    for g in ("L", "V", "kappa"):
        if g in vals:
            dg = complex(sp.N(sp.diff(dc.D, S[g]).subs(gsub).subs(Lam, Lam0)))
            out[g] = -dg / DL / T              # dΛ/dg per T, as 1/s (others fixed among L, V, κ and T)
    note = ("exact: dλ/dp = −(∂D/∂p)/(∂D/∂λ) at the root, D the characteristic function derived symbolically "
            f"from the declaration of {src}" + (" (same linear part)" if src != ctx.model.name else "")
            + "; physical parameters through D(λ) in 1/s, the dimensionless L, V, κ through D(Λ) "
              "(the other two of L, V, κ and the time scale T held fixed)")
    return out, note


def design_verdict(ctx: Context) -> dict[str, Any]:
    """The verdict block of ``report.json`` (see the module doc)."""
    from shimmy_fmu.analysis import linear_stability
    m = ctx.model
    lin = linear_stability(m, ctx.params)
    ctx.numeric["linear_stability"] = lin.to_dict()
    dde = m.kind == "dde"
    T = float(lin.extra.get("time_scale", 1.0)) if dde else 1.0
    lam = _least_stable(lin.eigenvalues)
    mag = abs(lam)
    zeta = -lam.real / mag if mag > 0 else float("nan")
    if abs(lam.real) <= ON_BOUNDARY * max(mag, 1e-300) or lin.status.startswith("incomplete") and lam.real == 0:
        state = "on the boundary"
    else:
        state = "stable" if lin.stable else "unstable"
    own_unit = "1/T (T = 2a/v, the dimensionless time)" if dde else "1/s"
    mode = {"eigenvalue": [lam.real, lam.imag], "eigenvalue_unit": own_unit,
            "eigenvalue_per_second": [lam.real / T, lam.imag / T],
            "damping_ratio": zeta, "frequency_hz": abs(lam.imag) / T / (2 * math.pi),
            "omega_own_unit": abs(lam.imag), "time_scale_s": T, "kind": "oscillatory" if lam.imag > 0 else "real"}
    margins = []
    for name, lo, hi in _axes(ctx):
        try:
            margins.append(_margin(ctx, name, lo, hi))
        except Exception as exc:  # shown in the table, the verdict goes on
            margins.append({"parameter": name, "boundary": None, "text": f"failed: {type(exc).__name__}: {exc}"})
    sens, how = (_dde_sensitivities(ctx, lam, T) if dde else _ode_sensitivities(ctx, lam))
    vals = ctx.all_values()
    rows = []
    for name, dl in sens.items():
        v = float(vals.get(name, math.nan))
        rel = dl.real * v if v != 0 else None       # Re λ change per unit relative change (1/s)
        if abs(dl.real) < 1e-14 * max(1.0, abs(lam)) / T:
            continue
        rows.append({"parameter": name, "value": v, "unit": _unit(ctx, name), "dRe_dp": dl.real, "dIm_dp": dl.imag,
                     "dRe_dlnp": rel})
    rows.sort(key=lambda r: -abs(r["dRe_dlnp"] if r["dRe_dlnp"] is not None else 0.0))
    # the changes that most increase the margin: the largest decrease of Re λ for a 10 % change
    best = [r for r in rows if r["dRe_dlnp"] is not None][:2]
    advice = []
    for r in best:
        sign = -1 if r["dRe_dlnp"] > 0 else 1
        dre = -abs(r["dRe_dlnp"]) * 0.1
        new = complex(lam.real / T + dre, lam.imag / T)
        advice.append({"parameter": r["parameter"], "change": "decrease" if sign < 0 else "increase",
                       "by_percent": 10.0, "dRe_per_second": dre,
                       "damping_ratio_after": -new.real / abs(new) if abs(new) else None})
    zero = [r for r in rows if r["dRe_dlnp"] is None and r["dRe_dp"] < 0]
    return {"state": state, "stable": bool(lin.stable), "unstable_count": int(lin.unstable_count),
            "least_stable_mode": mode, "margins": margins, "sensitivities": rows, "sensitivity_method": how,
            "advice": advice, "add_from_zero": [{"parameter": r["parameter"], "dRe_dp": r["dRe_dp"], "unit": r["unit"]}
                                                 for r in zero],
            "linear_stability_method": lin.method, "linear_stability_status": lin.status}


# -- rendering ------------------------------------------------------------------------------------------



def _fmt_unit(u: str) -> str:
    return f" {pretty_unit(u)}" if u else ""


def verdict_section(ctx: Context, sec: Section) -> None:
    v = design_verdict(ctx)
    ctx.numeric["verdict"] = v
    ctx.verdict = v
    mode = v["least_stable_mode"]
    dde = ctx.model.kind == "dde"
    lam = complex(*mode["eigenvalue"])
    unit = "1/T" if dde else "1/s"
    head = {"stable": "STABLE", "unstable": "UNSTABLE", "on the boundary": "ON THE STABILITY BOUNDARY"}[v["state"]]
    given = ", ".join(f"{greek(k)} = {val:g}" for k, val in ctx.params.items()) or "the declared defaults"
    txt = (f"{head} at the design point ({given}): straight running is "
           + {"stable": "asymptotically stable, a small disturbance decays",
              "unstable": f"unstable, a small disturbance grows ({v['unstable_count']} roots with positive real part)",
              "on the boundary": "on the stability boundary (a root pair on the imaginary axis)"}[v["state"]] + ".")
    sec.verdict(txt, "ok" if v["state"] == "stable" else "error" if v["state"] == "unstable" else "warn")
    osc = mode["kind"] == "oscillatory"
    ts = (f" (time unit T = 2a/v = {mode['time_scale_s']:.4g} s)" if dde else "")
    sec.p(f"Least-stable mode: λ = {lam.real:.4g} {'±' if osc else ''}"
          + (f" {abs(lam.imag):.4g}i" if osc else "") + f" {unit}{ts}; damping ratio ζ = −Re λ/|λ| = "
          f"{mode['damping_ratio']:.4g}" + (f"; frequency {mode['frequency_hz']:.4g} Hz (ω = {abs(lam.imag):.4g} rad "
                                          f"per {'T' if dde else 's'})" if osc else "; a real (non-oscillating) mode")
          + (f"; in seconds λ = {lam.real / mode['time_scale_s']:.4g} ± {abs(lam.imag) / mode['time_scale_s']:.4g}i 1/s"
             if dde and osc else "") + ".")
    rows = []
    for mg in v["margins"]:
        name = greek(mg["parameter"])
        if mg.get("boundary") is None:
            rows.append([name, f"{mg.get('design_value', float('nan')):.4g}{_fmt_unit(mg.get('unit', ''))}", "—", "—",
                         greek_text(mg.get("text", "")), "—"])
            continue
        pct = mg.get("margin_percent")
        h = mg.get("hopf") or {}
        if mg["kind"] != "hopf":
            law = "real root crosses zero (divergence, no cycle)"
        elif "criticality" not in h:
            law = h.get("status", "—")
        else:
            law = _amplitude_sentence(mg, h, v["state"])
        rows.append([name, f"{mg['design_value']:.4g}{_fmt_unit(mg['unit'])}",
                     f"{mg['boundary']:.6g}{_fmt_unit(mg['unit'])}",
                     f"{mg['margin']:+.4g}{_fmt_unit(mg['unit'])}" + (f" ({pct:+.1f} %)" if pct is not None else ""),
                     f"{mg['direction']} as {name} grows", law])
    if rows:
        sec.table(["parameter", "design value", "nearest boundary", "margin", "crossing", "Hopf criticality there"],
                  rows, caption="Margin to the nearest stability boundary along each varied parameter (the others "
                                "at the design point)")
    adv = v["advice"]
    if adv:
        parts = []
        for a in adv:
            u = unit if not dde else "1/s"
            parts.append(f"{a['change']} {greek(a['parameter'])} (a 10 % change moves Re λ by {a['dRe_per_second']:.3g} "
                         f"{u}" + (f", ζ to {a['damping_ratio_after']:.3g}" if a['damping_ratio_after'] is not None
                                  else "") + ")")
        sec.p("What to change: the parameter changes that most increase the margin (largest decrease of the "
              "least-stable root's real part per 10 % change, linear estimate) are: " + "; ".join(parts) + ".")
    if v["add_from_zero"]:
        sec.p("Parameters now zero that would help: " + ", ".join(
            f"{greek(z['parameter'])} (∂Re λ/∂{greek(z['parameter'])} = {z['dRe_dp']:.3g} 1/s per "
            f"{pretty_unit(z['unit']) or 'unit'})" for z in v["add_from_zero"]) + ".")
    if not v["sensitivities"]:
        sec.note("No sensitivities: the least-stable root is not simple (a repeated, defective root has no "
                 "derivative) or no parameter moves it.", "info")
    if v["sensitivities"]:
        sec.table(["parameter", "value", "∂Re λ/∂p [1/s per unit]", "p·∂Re λ/∂p [1/s]", "∂Im λ/∂p [rad/s per unit]"],
                  [[greek(r["parameter"]), f"{r['value']:.4g}{_fmt_unit(r['unit'])}", f"{r['dRe_dp']:.4g}",
                    "—" if r["dRe_dlnp"] is None else f"{r['dRe_dlnp']:.4g}", f"{r['dIm_dp']:.4g}"]
                   for r in v["sensitivities"]],
                  caption="Sensitivities of the least-stable root, " + v["sensitivity_method"])


def _amplitude_sentence(mg: dict, h: dict, state: str) -> str:
    crit = h["criticality"]
    of = greek(h.get("amplitude_of", "psi"))
    name = greek(mg["parameter"])
    if crit == "degenerate":
        return "degenerate (l1 = 0 to rounding: the cubic normal form does not decide)"
    law = f"A({of}) ≈ {h['amplitude_coefficient']:.3g}·√|{name} − {h['value']:.5g}| rad on the {h['cycle_side']} side"
    amp = h.get("amplitude_at_design")
    at = (f"; at the design point A ≈ {amp:.3g} rad ({math.degrees(amp):.3g}°)" if amp is not None else "")
    same = h["cycle_side"] == h["design_side"]
    if crit == "subcritical":
        what = ("an unstable cycle surrounds the stable equilibrium: disturbances larger than A grow" if same else
                "no small cycle on the design side: past this boundary a disturbance grows to a large amplitude "
                "(hard loss of stability)" if state == "unstable" else
                "no small cycle on the design side: once the boundary is crossed, shimmy jumps to a large amplitude")
    else:
        what = ("a stable cycle: shimmy settles at amplitude A" if same else
                "beyond the boundary shimmy starts softly, with amplitude A")
    ex = h.get("exact_window")
    exs = (f" [exact moving window ({ex['model']}): l1 = {ex['l1']:.3g}, {ex['criticality']}]" if ex else "")
    st = h.get("status", "ok")
    if st != "ok":   # the declaration says l1 does not decide here: lead with that, then the cubic result
        return (f"not decided by l1 at {name} = {h['value']:.5g}: {greek_text(st.removeprefix('warning: ').rstrip('.'))}. "
                f"The cubic normal form alone gives {crit} (l1 = {h['l1']:.3g}){exs}; {law}")
    return (f"{crit} at {name} = {h['value']:.5g} (l1 = {h['l1']:.3g}){exs}: {what}; {law}{at} (normal-form estimate, "
            f"reliable near the boundary only)")
