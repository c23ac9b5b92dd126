"""The analysis commands: ``stability``, ``boundary``, ``hopf``, ``chart``, ``simulate``, ``codim2``,
``orbits``, ``poincare`` (each a thin layer over :mod:`shimmy_fmu.analysis`)."""

from __future__ import annotations

import json
from typing import Any

from shimmy_fmu.errors import ParameterError

from . import common as C


def cmd_stability(args) -> int:
    from shimmy_fmu.analysis import linear_stability
    opts = {"n_roots": args.n_roots} if args.n_roots is not None else {}
    r = linear_stability(C.model(args.model), C.assignments(args.p, "parameter"), options=opts)
    d = r.to_dict()
    n_show = args.n_eig if args.n_roots is None else max(args.n_eig, len(r.eigenvalues))
    ev = "\n".join(f"  {z.real:+.10g} {z.imag:+.10g}i" for z in r.eigenvalues[:n_show])
    text = (f"model {r.model}: {'stable' if r.stable else 'UNSTABLE'} ({r.unstable_count} unstable)\n"
            f"parameters: {C.fmt_params(r.parameters)}\nrightmost eigenvalues ({r.method}):\n{ev}"
            + ("" if r.status == "ok" else f"\n  {r.status}"))
    C.emit(args, d, text)
    return 0


def cmd_boundary(args) -> int:
    from shimmy_fmu.analysis import stability_boundaries
    lo, hi = C.value_range(args.range, "--range")
    opts = {"n_grid": args.n_grid} if args.n_grid is not None else {}
    import warnings
    with warnings.catch_warnings():   # a coarse --n-grid is said in the status (printed below), once
        warnings.simplefilter("ignore", RuntimeWarning)
        r = stability_boundaries(C.model(args.model), args.vary, lo, hi, C.assignments(args.p, "parameter"),
                                 options=opts)
    rows = [f"  {args.vary} = {c.value:.12g}  omega = {c.omega:.10g}  {c.kind:<4}  {c.direction}"
            + (f"  omega/alpha = {c.extra['omega_over_alpha']:.6g}" if "omega_over_alpha" in c.extra else "")
            for c in r.crossings]
    text = f"model {r.model}: crossings of {args.vary} in [{lo:g}, {hi:g}]\n" + ("\n".join(rows) or f"  {r.status}")
    if rows and r.status != "ok":
        text += f"\n  status: {r.status}"
    C.emit(args, r.to_dict(), text)
    return 0


def cmd_hopf(args) -> int:
    from shimmy_fmu.analysis import hopf_normal_form
    r = hopf_normal_form(C.model(args.model), args.vary, C.number(args.near, "--near"),
                         C.assignments(args.p, "parameter"))
    from shimmy_fmu.analysis.results import jsonable
    d = r.to_dict()
    d["extra"] = jsonable(dict(r.extra))     # the Python result's extra block, as one object
    w_a = f" (omega/alpha = {r.extra['omega_over_alpha']:.8g})" if "omega_over_alpha" in r.extra else ""
    if r.cycle_side == "undetermined":
        cycle = "  degenerate (Re c1 = 0): the cubic normal form gives neither the cycle's side nor its amplitude\n"
    else:
        cycle = (f"  cycle exists {r.cycle_side} {r.parameter} = {r.value:.6g}; amplitude of {r.amplitude_of} ~ "
                 f"{r.amplitude_coefficient:.6g} * sqrt(|{r.parameter} - {r.value:.6g}|)\n")
    text = (f"model {r.model}: Hopf point {r.parameter} = {r.value:.12g}, omega = {r.omega:.10g}{w_a}\n"
            f"  l1 = {r.l1:.6g} ({r.criticality}); c1 = {r.c1.real:.6g} {r.c1.imag:+.6g}i; "
            f"d lambda/d {r.parameter} = {r.dlambda.real:.6g} {r.dlambda.imag:+.6g}i\n"
            + cycle + f"  normalisation: {r.normalisation}" + ("" if r.status == "ok" else f"\n  {r.status}"))
    C.emit(args, d, text)
    return 0


def cmd_chart(args) -> int:
    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.analysis.results import jsonable
    out = C.out_path(args.out, (".png", ".json"))
    model = C.model(args.model)
    x, y = C.axis(args.x, "--x"), C.axis(args.y, "--y")
    chart = stability_chart(model, x, y, C.assignments(args.p, "parameter"), method=args.method)
    if out.suffix.lower() == ".json":
        C.write(out, json.dumps(jsonable(chart.to_dict())))
    else:
        from shimmy_fmu.report.plots import plot_chart
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_chart(chart, out, units=C.units(model))
    C.emit(args, {"out": str(out), "method": chart.method, "status": chart.status},
           f"wrote {out} ({chart.method})")
    return 0


def cmd_simulate(args) -> int:
    from shimmy_fmu.analysis.simulate import simulate
    out = C.out_path(args.out, (".csv",))
    t_end = C.number(args.t_end, "--t-end")
    if t_end <= 0:
        raise ParameterError(f"--t-end {t_end:g} must be > 0")
    opts = {}
    if args.dt_out:
        opts["dt_out"] = C.number(args.dt_out, "--dt-out")
    r = simulate(C.model(args.model), C.assignments(args.p, "parameter"), init=C.assignments(args.init, "--init"),
                 t_end=t_end, options=opts)
    out.parent.mkdir(parents=True, exist_ok=True)
    r.to_csv(out)
    side = None
    if r.events:
        side = out.with_suffix(".events.json")
        from shimmy_fmu.analysis.results import jsonable
        side.write_text(json.dumps(jsonable(r.to_dict()), indent=2))
    C.emit(args, {"out": str(out), "events": str(side) if side else None, "status": r.status,
                  "n_events": len(r.events)},
           f"wrote {out} ({len(r.t)} samples{f', {len(r.events)} events in {side}' if side else ''}); {r.status}")
    return 0


def cmd_codim2(args) -> int:
    from shimmy_fmu.analysis import codim2_points
    model = C.model(args.model)
    x = C.axis(args.x, "--x", with_n=False) if args.x else None
    y = C.axis(args.y, "--y", with_n=False) if args.y else None
    if (x is None) != (y is None):
        raise ParameterError("give both --x and --y, or neither (default window)")
    if x is None:
        dflt = model.extras.get("codim2_window")
        if dflt is None:
            raise ParameterError(f"model {model.name} has no default window; give --x NAME=LO:HI --y NAME=LO:HI")
        x, y = dflt
    pts = codim2_points(model, x, y, C.assignments(args.p, "parameter"))
    rows = [f"  {', '.join(f'{k}={v:.8g}' for k, v in pt.values.items())}  omega1 = {pt.omega1:.8g}  "
            f"omega2 = {pt.omega2:.8g}  {pt.kind}" for pt in pts]
    C.emit(args, {"model": model.name, "points": [pt.to_dict() for pt in pts]},
           f"model {model.name}: {len(pts)} codimension-two point(s)\n" + "\n".join(rows))
    return 0


def cmd_orbits(args) -> int:
    from shimmy_fmu.analysis.orbits import continue_orbits
    from shimmy_fmu.analysis.results import jsonable
    out = C.out_path(args.out, (".png", ".json"))
    model = C.model(args.model)
    start = C.number(args.start, "--from")
    stop = C.number(args.stop, "--to") if args.stop is not None else None
    opts: dict[str, Any] = dict(model.extras.get("orbit_options", {}))  # the model's own defaults
    if args.intervals is not None:
        opts["intervals"] = args.intervals
    if args.max_points is not None:
        opts["max_points"] = args.max_points
    br = continue_orbits(model, args.vary, start, stop, C.assignments(args.p, "parameter"), options=opts)
    if out.suffix.lower() == ".json":
        C.write(out, json.dumps(jsonable(br.to_dict()), indent=2))
    else:
        from shimmy_fmu.report.orbit_plots import plot_orbit_branch
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_orbit_branch(br, out)
    d = br.to_dict()
    C.emit(args, {"out": str(out), "n_orbits": len(d["orbits"]), "status": d["status"]},
           f"wrote {out} ({len(d['orbits'])} orbits); {d['status']}")
    return 0


def cmd_poincare(args) -> int:
    from shimmy_fmu.analysis.chaos import poincare_study
    from shimmy_fmu.analysis.results import jsonable
    out = C.out_path(args.out, (".png", ".json"))
    model = C.model(args.model)
    opts: dict[str, Any] = {}
    if args.n_initial is not None:
        opts["n_initial"] = args.n_initial
    out.parent.mkdir(parents=True, exist_ok=True)
    opts["out"] = str(out.with_suffix(".runs.jsonl"))      # one line per trajectory, as they finish
    opts["progress"] = True
    r = poincare_study(model, C.assignments(args.p, "parameter"), options=opts)
    if out.suffix.lower() == ".json":
        C.write(out, json.dumps(jsonable(r.to_dict()), indent=2))
    else:
        from shimmy_fmu.report.chaos_plots import plot_poincare
        plot_poincare(r, out)
    C.emit(args, {"out": str(out), "runs": opts["out"], "status": getattr(r, "status", "ok")},
           f"wrote {out} (runs in {opts['out']}); {getattr(r, 'status', 'ok')}")
    return 0


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("stability", help="linear stability of straight running")
    C.add_common(p)
    p.add_argument("--n-eig", type=C.count(1), default=8, help="eigenvalues to print (text output)")
    p.add_argument("--n-roots", type=C.count(1), default=None, metavar="N",
                   help="at least the N rightmost roots (conjugates counted separately), complete; "
                        "status ok only when certified (DDE models; an ODE lists all eigenvalues)")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("boundary", help="stability crossings along one parameter")
    C.add_common(p)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--range", required=True, metavar="LO:HI")
    p.add_argument("--n-grid", type=C.count(2), default=None, help="scan points before Newton refinement")
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("hopf", help="Hopf point and first Lyapunov coefficient")
    C.add_common(p)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--near", required=True, metavar="VALUE")
    p.set_defaults(func=cmd_hopf)

    p = sub.add_parser("chart", help="two-parameter stability chart (PNG or JSON)")
    C.add_common(p)
    p.add_argument("--x", required=True, metavar="NAME=LO:HI:N")
    p.add_argument("--y", required=True, metavar="NAME=LO:HI:N")
    p.add_argument("--method", default=None, help="chart method (model-specific; default the fastest exact one)")
    p.add_argument("--out", required=True, metavar="FILE.png|FILE.json")
    p.set_defaults(func=cmd_chart)

    p = sub.add_parser("simulate", help="simulate the nonlinear model, write CSV")
    C.add_common(p)
    p.add_argument("--init", action="append", metavar="STATE=VALUE", help="initial state (repeatable)")
    p.add_argument("--t-end", required=True, metavar="T")
    p.add_argument("--dt-out", default=None, metavar="DT", help="output sample spacing [s]")
    p.add_argument("--out", required=True, metavar="FILE.csv")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("codim2", help="codimension-two (double Hopf) points of a chart")
    C.add_common(p)
    p.add_argument("--x", metavar="NAME=LO:HI")
    p.add_argument("--y", metavar="NAME=LO:HI")
    p.set_defaults(func=cmd_codim2)

    p = sub.add_parser("orbits", help="branch of periodic orbits from a Hopf point")
    C.add_common(p, js=True)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--from", dest="start", required=True, metavar="VALUE")
    p.add_argument("--to", dest="stop", default=None, metavar="VALUE")
    p.add_argument("--intervals", type=C.count(4), default=None, help="collocation mesh intervals")
    p.add_argument("--max-points", type=C.count(1), default=None, help="largest number of orbits on the branch")
    p.add_argument("--out", required=True, metavar="FILE.json|FILE.png")
    p.set_defaults(func=cmd_orbits)

    p = sub.add_parser("poincare", help="rigid wheel: 1-D Poincaré map and transient lifetimes")
    C.add_common(p)
    p.add_argument("--n-initial", type=C.count(1), default=None, help="number of initial conditions")
    p.add_argument("--out", required=True, metavar="FILE.json|FILE.png")
    p.set_defaults(func=cmd_poincare)
