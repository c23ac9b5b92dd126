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


def chart_section(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.report.plots import plot_chart
    x, y = view_axes(ctx)
    if ctx.quick:
        x, y = (*x[:3], min(x[3], 12)), (*y[:3], min(y[3], 12))
    params = {**ctx.view.chart_params, **ctx.params}
    for ax in (x, y):          # an axis replaces a given value of the same parameter
        params.pop(ax[0], None)
    opts = {"criticality": 0 if ctx.quick else 3} if ctx.model.kind == "dde" else {}
    chart = stability_chart(ctx.model, x, y, params, options=opts)
    d = chart.to_dict()
    ctx.numeric["chart"] = d
    fixed = ", ".join(f"{k} = {v:g}" for k, v in ctx.view.chart_params.items() if k not in ctx.params)
    sec.p(f"Number of characteristic roots with positive real part on a {x[3]} × {y[3]} grid of "
          f"{x[0]} ∈ [{x[1]:g}, {x[2]:g}] and {y[0]} ∈ [{y[1]:g}, {y[2]:g}]"
          + (f", with {fixed}" if fixed else "") + f"; method: {chart.method}.")
    counts = np.asarray(chart.unstable_count)
    sec.p(f"{int((counts == 0).sum())} of {counts.size} grid points are stable.")
    path = ctx.figure_path("chart")
    if path is not None:
        units = {n: p.unit for n, p in ctx.model.parameters.items()}
        units.update({n: a.unit for n, a in ctx.model.aliases.items()})
        plot_chart(chart, path, units=units, title=ctx.view.chart_title or f"{ctx.model.name}: stability chart")
        ctx.files.append(path.name)
        sec.figure(path.name, f"Stability chart{' (' + ctx.view.chart_ref + ')' if ctx.view.chart_ref else ''}: "
                   f"white = stable, shades = number of unstable roots"
                   + ("; upper panel: frequency ω/α along the boundaries, dashed = subcritical Hopf"
                      if any("omega_over_alpha" in c for c in chart.curves) else "") + ".")
    else:
        sec.note("figures are written only with --out DIR", "info")
    if chart.status != "ok":
        sec.note(chart.status, "warn")
