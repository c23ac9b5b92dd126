"""The simulation section: short runs of the nonlinear model at the design point and on each side of
the nearest stability boundary (the verdict's), so that the reader sees the verdict happen."""

from __future__ import annotations

import math

import numpy as np

from .context import Context
from .document import Section
from .names import greek


#: the string tyre's quick simulation settings (issue 20: the default step T/200 took ~50 s per report);
#: at the design point ω T ≈ 2.7 rad, so T/50 is ≈ 0.05 rad per step
STRING_QUICK = {"steps_per_T": 50, "n": 16, "rad_per_step": 0.05}


def _simulator(ctx: Context):
    """The nonlinear simulator of the model and what it integrates: the exact contact memory for the
    delay tyre, the PS-method ODE of the DDE itself for a DDE without it (delay-tyre-eq17)."""
    m = ctx.model
    if m.kind == "dde" and "M_contact" not in m.functionals and "nonlinear_dde" in m.extras:
        from shimmy_fmu.analysis.dde.ps import simulate_dde

        def run(params, init, t_end):
            return simulate_dde(m, params, init=init, t_end=t_end, options={"N": 24})
        return run, "the DDE itself by the pseudospectral method (PS-method ODE, N = 24 Chebyshev nodes)"
    if m.kind == "dde" and "M_memory" in m.functionals:
        from shimmy_fmu.analysis.dde.string_simulate import simulate as string_simulate

        def run(params, init, t_end):   # the report's quick path (see STRING_QUICK)
            vals = m.resolve(params)
            dt = min(2 * vals["a"] / vals["v"] / STRING_QUICK["steps_per_T"], vals["sigma"] / (2 * vals["v"]))
            return string_simulate(m, params, init=init, t_end=t_end, options={"dt": dt, "n": STRING_QUICK["n"]})
        return run, (f"the exact contact-line memory (leading-point path, shimmy_fmu.analysis.dde.string_simulate) "
                     f"with the report's quick settings: RK4 step T/{STRING_QUICK['steps_per_T']} (T = 2a/v; the "
                     f"default is T/200) and {STRING_QUICK['n']} Gauss nodes (default 32) -- at about "
                     f"{STRING_QUICK['rad_per_step']} rad of the shimmy oscillation per step RK4's relative error "
                     f"per period is below 1e-6, far below the ±5 % the runs compare, and the contact quadrature is "
                     f"exact to rounding for the smooth contact line of a small oscillation")
    from shimmy_fmu.analysis.simulate import simulate

    def run(params, init, t_end):
        return simulate(m, params, init=init, t_end=t_end)
    return run, ("the exact contact-line memory (moving window)" if m.kind == "dde" else "the nonlinear ODE")


def _target(ctx: Context):
    """(parameter, boundary value, ω in rad/s) of the nearest Hopf boundary of the verdict, else the first
    Hopf point of the Hopf table."""
    v = ctx.verdict or {}
    best = None
    for mg in v.get("margins", []):
        if mg.get("boundary") is not None and mg.get("kind") == "hopf" and mg.get("margin_percent") is not None:
            if best is None or abs(mg["margin_percent"]) < abs(best["margin_percent"]):
                best = mg
    T = v.get("least_stable_mode", {}).get("time_scale_s", 1.0) if ctx.model.kind == "dde" else 1.0
    if best is not None:
        return best["parameter"], best["boundary"], best["omega"] / T
    if ctx.crossings:
        h = ctx.crossings[0]
        return h.parameter, h.value, h.omega / T
    return None


def simulation_section(ctx: Context, sec: Section) -> None:
    run, what = _simulator(ctx)
    tgt = _target(ctx)
    mode = (ctx.verdict or {}).get("least_stable_mode", {})
    T = mode.get("time_scale_s", 1.0)
    w_design = abs(mode.get("eigenvalue", [0, 0])[1]) / T
    w = tgt[2] if tgt else w_design
    span = 2 * math.pi / max(w, 1e-9)
    t_end = ctx.view.t_sim or 20 * span
    if ctx.quick:
        t_end *= 0.2
    states = ctx.model.state_names()
    first = "psi" if "psi" in states else states[0]
    cases = [("design point", None, None)]
    if tgt:
        vary, mu, _ = tgt
        delta = 0.05 * abs(mu) if mu != 0 else 0.05
        cases += [("below the boundary", vary, mu - delta), ("above the boundary", vary, mu + delta)]
    runs = []
    for label, vary, val in cases:
        params = dict(ctx.params)
        if vary is not None:
            params = {k: v for k, v in params.items() if k != vary}
            params[vary] = val
        r = run(params, {first: 0.01}, t_end)
        runs.append((label, vary, val, np.asarray(r.t), np.asarray(r.states[first]), r.status))
    rows = []
    for label, vary, val, t, y, status in runs:
        n4 = max(len(y) // 4, 1)    # skip the first quarter: the start excites fast decaying modes too
        a0, a1 = float(np.max(np.abs(y[n4:2 * n4]))), float(np.max(np.abs(y[-n4:])))
        trend = "grows" if a1 > 1.2 * a0 else "decays" if a1 < 0.8 * a0 else "stays"
        point = "design point" if vary is None else f"{greek(vary)} = {val:.6g} ({label})"
        rows.append([point, f"{a0:.3g}", f"{a1:.3g}", trend, status])
    g = greek(first)
    sec.p(f"Simulation of {what} from {g}(0) = 0.01 rad for {t_end:.3g} s: at the design point"
          + (f", and at {greek(tgt[0])} = {tgt[1]:.6g} ∓ 5 % (the nearest stability boundary of the summary), the "
             f"other parameters at the design point" if tgt else "") + ".")
    sec.table(["point", f"max |{g}|, second quarter [rad]", f"max |{g}|, last quarter [rad]", "amplitude",
               "status"], rows)
    ctx.numeric["simulation"] = [{"vary": vary, "value": val, "case": label, "t_end": t_end,
                                  "max_second_quarter": float(row[1]), "max_last_quarter": float(row[2]),
                                  "trend": row[3]}
                                 for (label, vary, val, *_), row in zip(runs, rows)]
    path = ctx.figure_path("simulation")
    if path is not None:
        from shimmy_fmu.report.plots import plot_time_series
        plot_time_series([("design point" if vary is None else f"{greek(vary)} = {val:.5g} ({label})", t, y)
                          for label, vary, val, t, y, _ in runs], path,
                         ylabel=f"{g} [{ctx.model.states[first].unit}]",
                         title=f"{ctx.model.name}: design point" + (f" and the boundary {greek(tgt[0])} = {tgt[1]:.5g}"
                                                                    if tgt else ""))
        ctx.files.append(path.name)
        sec.figure(path.name, f"{g}(t) at the design point and on each side of the nearest stability boundary.")
