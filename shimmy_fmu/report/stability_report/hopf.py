"""The Hopf sections: Hopf points along the view's parameter with l1 and criticality, the branch of
periodic orbits, and the double-Hopf points of DDE models."""

from __future__ import annotations

from shimmy_fmu.equations import get_model, model_names

from .chart import view_axes
from .context import Context
from .document import Section
from .names import greek, greek_text


def varied(ctx: Context) -> tuple[str, float, float]:
    v = ctx.view
    if v.vary and v.vary_range:
        return v.vary, v.vary_range[0], v.vary_range[1]
    name = view_axes(ctx)[1]
    return name[0], name[1], name[2]


#: Hopf points analysed per report (the first crossings of the varied parameter)
MAX_HOPF_ROWS = 5


def hopf_section(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis import hopf_normal_form, stability_boundaries
    vary, lo, hi = varied(ctx)
    params = {k: v for k, v in ctx.params.items() if k != vary}
    bnd = stability_boundaries(ctx.model, vary, lo, hi, params)
    ctx.numeric["boundary"] = bnd.to_dict()
    sec.p(f"Stability crossings of {vary} ∈ [{lo:g}, {hi:g}] at the report's other parameters "
          f"({bnd.method}); at each Hopf crossing the first Lyapunov coefficient l1 of the cubic normal form.")
    rows, hopfs = [], []
    # the other window beside this model's l1: Eq. (17) beside the exact model, the exact beside Eq. (17)
    other = None
    if ctx.model.name == "delay-tyre" and "delay-tyre-eq17" in model_names():
        other = ("delay-tyre-eq17", "l1, fixed window Eq. (17) (model delay-tyre-eq17)")
    elif ctx.model.extras.get("window") == "fixed" and ctx.model.extras.get("base_model") in model_names():
        other = (ctx.model.extras["base_model"], f"l1, exact moving window (model {ctx.model.extras['base_model']})")
    dde = ctx.model.kind == "dde"
    alias_cols = [a for a in ctx.model.aliases if a != vary] if dde else []
    # the string tyre's Hopf analysis (analysis/dde/string_hopf.py) works in physical time
    wunit = "rad per T" if dde and "M_memory" not in ctx.model.functionals else "rad/s"
    limit = 2 if ctx.quick else MAX_HOPF_ROWS
    for c in bnd.crossings[:limit]:
        if c.kind != "hopf":
            rows.append([f"{c.value:.8g}"] + ["—"] * len(alias_cols) + ["0 (real root)", "—", "—", c.direction, "—",
                                                                         "—"])
            continue
        try:
            h = hopf_normal_form(ctx.model, vary, c.value, params)
        except Exception as exc:  # one failing point is shown as such
            rows.append([f"{c.value:.8g}"] + ["—"] * len(alias_cols) + [f"{c.omega:.6g}", "failed", str(exc)[:80],
                                                                         c.direction, "", ""])
            continue
        hopfs.append(h.to_dict())
        law = ("—" if h.cycle_side == "undetermined" else
               f"A({greek(h.amplitude_of)}) ≈ {h.amplitude_coefficient:.4g}·√|{greek(vary)} − {h.value:.6g}| rad, "
               f"{h.cycle_side}")
        w_a = h.extra.get("omega_over_alpha")
        row = ([f"{h.value:.8g}"] + [f"{h.extra.get(a, h.parameters.get(a, float('nan'))):.6g}" for a in alias_cols]
               + [f"{h.omega:.6g}" + (f" (ω/α = {w_a:.5g})" if w_a else ""), f"{h.l1:.4g}",
                  f"{h.criticality} at {greek(vary)} = {h.value:.5g}" + (" (cubic normal form; see the caveat in the "
                                                                         "status)" if h.status != "ok" else ""),
                  c.direction, law, "ok" if h.status == "ok" else greek_text(h.status)])
        if other:
            try:
                h17 = hopf_normal_form(get_model(other[0]), vary, c.value, params)
                row.append(f"{h17.l1:.4g} ({h17.criticality})")
            except Exception as exc:  # shown, not hidden
                row.append(f"failed: {exc}"[:60])
        rows.append(row)
        ctx.crossings.append(h)
    heads = ([greek(vary)] + [greek(a) for a in alias_cols]
             + [f"ω [{wunit}]", "l1", "criticality", f"as {greek(vary)} grows", "amplitude law (cycle side)",
                "status"])
    if other:
        heads.append(other[1])
    if len(bnd.crossings) > limit:
        sec.note(f"{len(bnd.crossings)} crossings; the first {limit} are analysed", "info")
    if rows:
        sec.table(heads, rows, caption=f"Hopf points (ω in {wunit}" + (", T = 2a/v the dimensionless time unit; ω/α "
                  "is the frequency relative to the natural frequency α" if dde else "") + ")")
        phys = ctx.model.aliases[vary].determines if vary in ctx.model.aliases else vary
        moving = [a for a in alias_cols if phys in _determined_by(ctx, a)]
        if moving:
            sec.p(_why_moving(ctx, vary, moving))
    else:
        sec.note(f"no stability crossing of {vary} in [{lo:g}, {hi:g}]", "info")
    if hopfs:
        sec.p(f"Normalisation: {hopfs[0]['normalisation']}")
    ctx.numeric["hopf"] = hopfs


def _determined_by(ctx: Context, alias: str) -> set[str]:
    """The physical parameters an alias depends on (numerically: those whose change moves it)."""
    m = ctx.model
    vals = dict(ctx.values)
    base = m.alias_values(vals)[alias]
    out = set()
    for n, v in vals.items():
        h = 1e-6 * max(abs(v), 1e-6)
        try:
            if abs(m.alias_values({**vals, n: v + h})[alias] - base) > 1e-12 * max(1.0, abs(base)):
                out.add(n)
        except Exception:  # a value outside the alias's domain: not a dependency we can show
            continue
    return out


def _why_moving(ctx: Context, vary: str, moving: list[str]) -> str:
    m = ctx.model
    phys = m.aliases[vary].determines if vary in m.aliases else vary
    txt = (f"Why {', '.join(greek(a) for a in moving)} change{'s' if len(moving) == 1 else ''} along the path: "
           f"{greek(vary)} is varied by changing the physical parameter {phys}, the other physical parameters fixed; ")
    if "V" in moving and phys == "l":
        txt += ("V = 1/(αT) = v/(2aα) depends on l through the natural frequency α² = 2ac(l² + a²/3)/I_A, so at a "
                "fixed towing speed v the dimensionless speed V falls as the caster grows.")
    else:
        txt += f"{', '.join(greek(a) for a in moving)} depend{'s' if len(moving) == 1 else ''} on {phys} too."
    return txt


def orbit_section(ctx: Context, sec: Section) -> None:
    if ctx.model.kind != "ode":
        sec.note(f"{ctx.model.name} is a delay equation: its periodic orbits are continued through its spectral "
                 f"(method-of-lines) ODE, refined in the number of Chebyshev points until period and amplitude "
                 f"settle. That takes several minutes, so it is not part of this report; run "
                 f"'python examples/delay_tyre_orbits.py'.", "info")
        ctx.numeric["orbits"] = None
        return
    if not ctx.crossings:
        sec.note("no Hopf point to start from (see the Hopf section)", "info")
        return
    from shimmy_fmu.analysis.orbits import continue_orbits
    h = ctx.crossings[0]
    vary = h.parameter
    opts = dict(ctx.model.extras.get("orbit_options", {}))
    opts.setdefault("max_points", ctx.view.orbit_points)
    opts["max_points"] = min(opts["max_points"], 3 if ctx.quick else ctx.view.orbit_points)
    params = {k: v for k, v in ctx.params.items() if k != vary}
    br = continue_orbits(ctx.model, vary, h.value, None, params, options=opts)
    d = br.to_dict()
    ctx.numeric["orbits"] = {k: d[k] for k in d if k != "orbits"} | {
        "amplitudes": list(map(float, br.amplitudes())), "periods": list(map(float, br.periods()))}
    sec.p(f"Branch of periodic orbits from the Hopf point {vary} = {h.value:.6g} (collocation, pseudo-arclength "
          f"continuation, Floquet multipliers): {len(d['orbits'])} orbits; {d['status']}")
    path = ctx.figure_path("orbits")
    if path is not None and len(d["orbits"]):
        from shimmy_fmu.report.orbit_plots import plot_orbit_branch
        plot_orbit_branch(br, path, title=f"{ctx.model.name}: periodic orbits from the Hopf point")
        ctx.files.append(path.name)
        sec.figure(path.name, "Amplitude of the periodic orbits against the continuation parameter "
                   "(solid: stable, dashed: unstable; markers: folds, period doublings, limits).")


def codim2_section(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis import codim2_points
    x, y = view_axes(ctx)
    if isinstance(ctx.codim2, Exception):
        raise ctx.codim2
    pts = ctx.codim2 if ctx.codim2 is not None else codim2_points(
        ctx.model, x[:3], y[:3], {k: v for k, v in ctx.params.items() if k not in (x[0], y[0])})
    ctx.numeric["codim2"] = [p.to_dict() for p in pts]
    sec.p(f"Double-Hopf points (two boundary curves cross: two pairs of roots on the imaginary axis) in "
          f"{x[0]} ∈ [{x[1]:g}, {x[2]:g}], {y[0]} ∈ [{y[1]:g}, {y[2]:g}], Newton-refined.")
    check = ctx.numeric.get("_codim2_check")
    rows = []
    for p in pts:
        row = [f"{p.values[x[0]]:.6g}", f"{p.values[y[0]]:.6g}", f"{p.omega1:.6g}", f"{p.omega2:.6g}",
               f"{p.extra.get('omega1_over_alpha', float('nan')):.5g}",
               f"{p.extra.get('omega2_over_alpha', float('nan')):.5g}"]
        if check:
            row.append(check(p))
        rows.append(row)
    unit = "rad per T" if ctx.model.kind == "dde" else "rad/s"
    heads = [greek(x[0]), greek(y[0]), f"ω1 [{unit}]", f"ω2 [{unit}]", "ω1/α", "ω2/α"] + (
        ["closed-form check"] if check else [])
    if rows:
        top = max(pts, key=lambda p: p.values.get(x[0], 0.0))
        sec.p(f"The point of the largest {greek(x[0])}, {greek(x[0])} = {top.values[x[0]]:.5g}, "
              f"{greek(y[0])} = {top.values[y[0]]:.5g}, is the paper's P (Eq. 18: V = 0.1319), marked P in the chart: "
              f"there the two frequencies are ω/α = {top.extra.get('omega1_over_alpha', float('nan')):.3g} and "
              f"{top.extra.get('omega2_over_alpha', float('nan')):.3g} (the paper: one somewhat above the natural "
              f"frequency α, the other about half of it)." if ctx.model.name.startswith("delay-tyre") else "")
        sec.table(heads, rows)
    else:
        sec.note("no double-Hopf point in the window", "info")
