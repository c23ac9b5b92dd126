"""The stability-chart section (unstable-root counts with frequencies, in the view's window)."""

from __future__ import annotations

import math

import numpy as np

from shimmy_fmu.errors import ParameterError

from .context import Context
from .document import Section


def view_axes(ctx: Context) -> tuple[tuple, tuple]:
    v = ctx.view
    if v.x and v.y:
        return v.x, v.y
    names = [p for p in ctx.model.parameters.values() if p.name not in ctx.params][:2]
    if len(names) < 2:
        raise ParameterError("no two free parameters for a chart")

    def axis(p):
        d = ctx.values[p.name]
        lo, hi = (0.5 * d, 2.0 * d) if d > 0 else (max(p.min, 0.0) if math.isfinite(p.min) else -1.0, 1.0)
        return (p.name, lo, hi, 40)
    return axis(names[0]), axis(names[1])


def coarse(ax: tuple, most: int) -> tuple:
    """The axis with at most ``most`` values, keeping every value on the original grid (the step is
    multiplied by an integer that divides the number of intervals), so round values stay on it."""
    name, lo, hi, n = ax
    n = int(n)
    if n <= most:
        return ax
    k = next(k for k in range(2, n) if (n - 1) % k == 0 and (n - 1) // k + 1 <= most) \
        if any((n - 1) % k == 0 and (n - 1) // k + 1 <= most for k in range(2, n)) else None
    return (name, lo, hi, (n - 1) // k + 1) if k else (name, lo, hi, most)


def _criticality(ctx: Context, chart, params) -> None:
    """Criticality along the DDE chart's boundary curves: the Hopf normal form at three points of each of
    the curves of the first two lobes (the boundaries a design meets), at one point of the L = 1 line
    (degenerate all along: l1 = 0) and of the narrow lobes at small V (where the criticality matters
    less and each point costs ~0.1 s)."""
    from shimmy_fmu.analysis.dde.backend import _add_criticality
    near = [c for c in chart.curves if 1 <= c.get("lobe", 0) <= 2]
    far = [c for c in chart.curves if c.get("lobe", 0) > 2 or c.get("lobe", 0) == 0]   # L = 1: degenerate
    _add_criticality(ctx.model, params, chart.x_name, chart.y_name, near, 3)
    _add_criticality(ctx.model, params, chart.x_name, chart.y_name, far, 1)


def _design(ctx: Context, x: tuple, y: tuple) -> tuple[float, float] | None:
    vals = ctx.all_values()
    try:
        return float(vals[x[0]]), float(vals[y[0]])
    except KeyError:
        return None


def chart_section(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis import codim2_points, stability_chart
    from shimmy_fmu.report.plots import plot_chart
    from .names import greek
    x, y = view_axes(ctx)
    if ctx.quick:
        x, y = coarse(x, 13), coarse(y, 13)
    params = dict(ctx.params)
    for ax in (x, y):          # an axis replaces a given value of the same parameter
        params.pop(ax[0], None)
    m = ctx.model
    opts = {} if m.kind == "dde" else {"boundaries": True}
    chart = stability_chart(m, x, y, params, options=opts)
    if m.kind == "dde" and not ctx.quick:
        _criticality(ctx, chart, params)
    d = chart.to_dict()
    ctx.numeric["chart"] = d
    design = _design(ctx, x, y)
    marks = []
    if m.kind == "dde":
        try:
            ctx.codim2 = codim2_points(m, x[:3], y[:3], params)
            # the paper's P (Eq. 18, V = 0.1319) is the double Hopf of the first two lobes: the largest V;
            # the others (lobes at smaller V) get a marker without a label
            top = max(range(len(ctx.codim2)), key=lambda i: ctx.codim2[i].values.get(x[0], 0.0), default=None)
            for i, p in enumerate(ctx.codim2):
                marks.append((p.values[x[0]], p.values[y[0]], "P" if i == top else ""))
        except Exception as exc:  # the chart stands without the points; the codim2 section reports it
            ctx.codim2 = exc
    reference = None
    if ctx.view.reference_model and not ctx.quick:
        try:   # the exact boundaries of the model this one discretises, for comparison (second method)
            reference = stability_chart(ctx.view.reference_model, (*x[:3], 2), (*y[:3], 2), params).curves
        except Exception as exc:  # the chart stands without the comparison; say so
            sec.note(f"the boundaries of {ctx.view.reference_model} could not be drawn: {exc}", "warn")
    fixed = ", ".join(f"{greek(k)} = {v:g}" for k, v in chart.parameters.items() if isinstance(v, (int, float)))
    dx, dy = (x[2] - x[1]) / (x[3] - 1), (y[2] - y[1]) / (y[3] - 1)
    sec.p(f"Number of characteristic roots with positive real part on a {x[3]} × {y[3]} grid of "
          f"{greek(x[0])} ∈ [{x[1]:g}, {x[2]:g}] (step {dx:.4g}) and {greek(y[0])} ∈ [{y[1]:g}, {y[2]:g}] "
          f"(step {dy:.4g}), each cell centred on its grid value, at the report's other parameters ({fixed}); "
          f"method: {chart.method}.")
    counts = np.asarray(chart.unstable_count)
    sec.p(f"{int((counts == 0).sum())} of {counts.size} grid points are stable; counts that occur: "
          f"{', '.join(str(int(k)) for k in np.unique(counts))}"
          + (" (even: the roots of a real system come in conjugate pairs, and no real root crosses here)"
             if all(int(k) % 2 == 0 for k in np.unique(counts)) else "") + ".")
    how = ("The boundary curves are exact: for κ = 0 the D-subdivision curves L(ω), V(ω) evaluated point by point, "
           "with damping the zero set of D(iω; V, L) traced by pseudo-arclength continuation"
           if m.kind == "dde" and "dde_chart" in m.extras else
           f"The boundary curves are exact: the zero set of D(iω; {greek(x[0])}, {greek(y[0])}) (the D-subdivision "
           f"curves) traced by pseudo-arclength continuation from the grid's count changes"
           if m.kind == "dde" else
           "The boundary points are exact: wherever the count changes between neighbouring grid points, the point "
           "between them where a root's real part is zero, by bisection on the exact Jacobian's eigenvalues")
    sec.p(how + (f"; the star is the design point ({greek(x[0])} = {design[0]:.4g}, {greek(y[0])} = {design[1]:.4g})"
                 if design else "") + ("; P marks the double-Hopf point(s) of the last section" if marks else "") + ".")
    path = ctx.figure_path("chart")
    if path is not None:
        units = {n: p.unit for n, p in m.parameters.items()}
        units.update({n: a.unit for n, a in m.aliases.items()})
        plot_chart(chart, path, units=units, title=ctx.view.chart_title or f"{m.name}: stability chart",
                   design=design, marks=marks, labels={n: greek(n) for n in list(m.parameters) + list(m.aliases)},
                   reference=reference, reference_label=f"{ctx.view.reference_model} (exact DDE boundary)")
        ctx.files.append(path.name)
        sec.figure(path.name, f"Stability chart{' (' + ctx.view.chart_ref + ')' if ctx.view.chart_ref else ''}: "
                   f"white = stable, shades = number of unstable roots; star = design point"
                   + ("; P = double Hopf" if marks else "")
                   + (f"; grey lines: the exact boundaries of {ctx.view.reference_model} (D-subdivision), which "
                      f"this discretisation approximates" if reference else "")
                   + ("; upper panel: frequency ω/α along the boundaries, dashed = subcritical Hopf"
                      if any("omega_over_alpha" in c for c in chart.curves) else "") + ".")
    else:
        sec.note("figures are written only with --out DIR", "info")
    if chart.status != "ok":
        sec.note(chart.status, "warn")
    _damping_along_speed(ctx, sec, x)


def _speed_name(ctx: Context, x: tuple) -> str | None:
    if x[0] in ("V", "v"):
        return x[0]
    for n in ("V", "v"):
        if n in ctx.model.parameters or n in ctx.model.aliases:
            return n
    return None


def _damping_along_speed(ctx: Context, sec: Section, x: tuple) -> None:
    """ζ and the frequency of the least-stable mode along the speed through the design point."""
    from shimmy_fmu.analysis import linear_stability
    from shimmy_fmu.report.plots import plot_damping
    from .names import greek, least_stable as _least_stable
    name = _speed_name(ctx, x)
    if name is None:
        return
    lo, hi = (x[1], x[2]) if x[0] == name else (0.2 * ctx.all_values()[name], 3 * ctx.all_values()[name])
    n = 25 if ctx.quick else 80
    vs = np.linspace(lo, hi, n)
    params = {k: v for k, v in ctx.params.items() if k != name}
    zeta, freq = [], []
    for v in vs:
        r = linear_stability(ctx.model, {**params, name: float(v)}, options={"n_roots": 4} if ctx.model.kind == "dde"
                             else None)
        ev = np.asarray(r.eigenvalues)
        osc = ev[ev.imag > 1e-9 * np.maximum(1.0, np.abs(ev))]   # shimmy is the least-stable oscillation
        lam = complex(osc[np.argmax(osc.real)]) if len(osc) else _least_stable(ev)
        T = float(r.extra.get("time_scale", 1.0)) if ctx.model.kind == "dde" else 1.0
        zeta.append(-lam.real / abs(lam) if abs(lam) else math.nan)
        freq.append(abs(lam.imag) / T / (2 * math.pi))
    zeta, freq = np.array(zeta), np.array(freq)
    cross = [float(vs[i] - zeta[i] * (vs[i + 1] - vs[i]) / (zeta[i + 1] - zeta[i]))
             for i in range(n - 1) if zeta[i] * zeta[i + 1] < 0]
    ctx.numeric["damping_along_speed"] = {"parameter": name, "values": vs, "damping_ratio": zeta,
                                          "frequency_hz": freq, "sign_changes": cross}
    d = ctx.all_values()[name]
    sec.p(f"Along the design line ({greek(name)} varied, everything else at the design point) the least-stable "
          f"oscillating mode's damping ratio ζ ranges over [{np.nanmin(zeta):.3g}, {np.nanmax(zeta):.3g}]"
          + (f" and changes sign near {greek(name)} = " + ", ".join(f"{c:.4g}" for c in cross) if cross
             else " and keeps its sign") + ".")
    path = ctx.figure_path("damping")
    if path is not None:
        unit = ctx.model.parameters[name].unit if name in ctx.model.parameters else ctx.model.aliases[name].unit
        plot_damping(vs, zeta, freq, path, xlabel=f"{greek(name)}" + (f" [{unit}]" if unit not in ("1", "") else ""),
                     design=d if lo <= d <= hi else None, boundaries=cross,
                     title=f"{ctx.model.name}: damping ratio and frequency of the least-stable mode")
        ctx.files.append(path.name)
        sec.figure(path.name, f"Damping ratio ζ = −Re λ/|λ| (upper; below zero: unstable) and frequency (lower) of "
                   f"the least-stable oscillating mode (a shimmy mode; real roots are left out) against {greek(name)}, "
                   f"the other parameters at the design point; gold line: the design point.")
