"""The simulation section: short runs of the nonlinear model on each side of a stability boundary."""

from __future__ import annotations

import math

import numpy as np

from .context import Context
from .document import Section


def simulation_section(ctx: Context, sec: Section) -> None:
    from shimmy_fmu.analysis.simulate import simulate
    if not ctx.crossings:
        sec.note("no Hopf boundary to straddle (see the Hopf section)", "info")
        return
    h = ctx.crossings[0]
    vary, mu = h.parameter, h.value
    span = 2 * math.pi / max(h.omega, 1e-9)
    t_end = ctx.view.t_sim or 20 * span
    if ctx.model.kind == "dde":      # the DDE's ω is in units of 1/T
        t_end = ctx.view.t_sim or 15 * span * ctx.values.get("a", 1.0) * 2 / ctx.values.get("v", 1.0)
    if ctx.quick:
        t_end *= 0.2
    states = ctx.model.state_names()
    first = "psi" if "psi" in states else states[0]
    delta = 0.05 * abs(mu) if mu != 0 else 0.05
    runs = []
    for side, val in (("below", mu - delta), ("above", mu + delta)):
        params = {k: v for k, v in ctx.params.items() if k != vary}
        params[vary] = val
        r = simulate(ctx.model, params, init={first: 0.01}, t_end=t_end)
        y = np.asarray(r.states[first])
        runs.append((side, val, np.asarray(r.t), y, r.status))
    rows = []
    for side, val, t, y, status in runs:
        n4 = max(len(y) // 4, 1)    # skip the first quarter: the start excites fast decaying modes too
        a0, a1 = float(np.max(np.abs(y[n4:2 * n4]))), float(np.max(np.abs(y[-n4:])))
        trend = "grows" if a1 > 1.2 * a0 else "decays" if a1 < 0.8 * a0 else "stays"
        rows.append([f"{vary} = {val:.6g} ({side})", f"{a0:.3g}", f"{a1:.3g}", trend, status])
    sec.p(f"Simulation of the nonlinear model from {first}(0) = 0.01 for {t_end:.3g} s at {vary} = "
          f"{mu:.6g} ∓ 5 % (the first Hopf boundary of the table).")
    sec.table(["point", f"max |{first}|, second quarter", f"max |{first}|, last quarter", "amplitude", "status"],
              rows)
    ctx.numeric["simulation"] = [{"vary": vary, "value": val, "side": side, "t_end": t_end,
                                  "max_second_quarter": float(r[1]), "max_last_quarter": float(r[2])}
                                 for (side, val, *_), r in zip(runs, [(0, float(x[1]), float(x[2])) for x in rows])]
    path = ctx.figure_path("simulation")
    if path is not None:
        from shimmy_fmu.report.plots import plot_time_series
        plot_time_series([(f"{vary} = {val:.5g} ({side})", t, y) for side, val, t, y, _ in runs], path,
                         ylabel=f"{first} [{ctx.model.states[first].unit}]",
                         title=f"{ctx.model.name}: on each side of the boundary {vary} = {mu:.5g}")
        ctx.files.append(path.name)
        sec.figure(path.name, f"{first}(t) on each side of the stability boundary.")
