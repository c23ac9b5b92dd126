"""The ``shimmy-fmu`` command line.  Human-readable output by default, ``--json`` for scripts.

Bad input (unknown model or parameter, a value out of bounds, a malformed range, a point where the
analysis fails) prints one line ``shimmy-fmu: error: ...`` on stderr and exits with status 2.
Set ``SHIMMY_FMU_DEBUG=1`` to see tracebacks of unexpected errors.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

from shimmy_fmu.errors import ParameterError, ShimmyError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2 (argparse prints usage too)
        self.exit(2, f"shimmy-fmu: error: {message} (see '{self.prog} --help')\n")


def _number(text: str, what: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise ParameterError(f"{what} '{text}' is not a number") from None
    if not math.isfinite(val):
        raise ParameterError(f"{what} '{text}' is not a finite number")
    return val


def _assignments(items: Sequence[str] | None, what: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"{what} '{item}' is not NAME=VALUE")
        if name in out:
            raise ParameterError(f"{what} '{name}' is given twice")
        out[name] = _number(value, f"value of {what} '{name}'")
    return out


def _range(text: str, what: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise ParameterError(f"{what} '{text}' is not LO:HI")
    lo, hi = (_number(p, what) for p in parts)
    if not lo < hi:
        raise ParameterError(f"{what} '{text}' is empty: need LO < HI")
    return lo, hi


def _axis(text: str, what: str, with_n: bool = True) -> tuple:
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name or len(parts) != (3 if with_n else 2):
        raise ParameterError(f"{what} '{text}' is not NAME=LO:HI{':N' if with_n else ''}")
    lo, hi = (_number(p, what) for p in parts[:2])
    if not lo < hi:
        raise ParameterError(f"{what} '{text}' is empty: need LO < HI")
    if not with_n:
        return name, lo, hi
    try:
        n = int(parts[2])
    except ValueError:
        raise ParameterError(f"{what} '{text}': N = '{parts[2]}' is not an integer") from None
    if not 2 <= n <= 2000:
        raise ParameterError(f"{what} '{text}': N = {n} is outside [2, 2000]")
    return name, lo, hi, n


def _model(name: str):
    from shimmy_fmu.equations import get_model
    return get_model(name)


def _emit(args, data: dict, text: str) -> None:
    if getattr(args, "json", False):
        from shimmy_fmu.analysis.results import jsonable
        print(json.dumps(jsonable(data), indent=2))
    else:
        print(text)


def _fmt_params(d: dict) -> str:
    return ", ".join(f"{k}={v:.6g}" for k, v in d.items() if isinstance(v, (int, float)))


def _units(model) -> dict[str, str]:
    u = {n: p.unit for n, p in model.parameters.items()}
    u.update({n: a.unit for n, a in model.aliases.items()})
    return u


def _out_path(text: str, allowed: tuple[str, ...]) -> Path:
    """Validate an output file name (its folder is made only when something is written)."""
    path = Path(text)
    if path.suffix.lower() not in allowed:
        raise ParameterError(f"--out '{text}' must end in {' or '.join(allowed)}")
    return path


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _count(minimum: int):
    """argparse type: an integer >= minimum."""
    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"{n} is below the smallest allowed value {minimum}")
        return n
    return parse


# ---------------------------------------------------------------------------------------------
def cmd_models(args) -> int:
    from shimmy_fmu.equations import get_model, model_names
    data = [get_model(n).describe() for n in model_names()]
    lines = []
    for d in data:
        lines.append(f"{d['name']}: {d['description']}")
        for p in d["parameters"]:
            lo = "-inf" if p["min"] is None else f"{p['min']:g}"
            hi = "inf" if p["max"] is None else f"{p['max']:g}"
            lines.append(f"  parameter {p['name']:<8} [{p['unit']}] default {p['default']:g} in "
                         f"{'[' if p['min_inclusive'] and p['min'] is not None else '('}{lo}, {hi}"
                         f"{']' if p['max_inclusive'] and p['max'] is not None else ')'}  {p['description']}")
        for a in d["aliases"]:
            lines.append(f"  alias     {a['name']:<8} [{a['unit']}] determines {a['determines']}  {a['description']}")
        for key in ("states", "inputs", "outputs"):
            if d[key]:
                lines.append(f"  {key}: " + ", ".join(f"{v['name']} [{v['unit']}]" for v in d[key]))
        lines.append("")
    _emit(args, data, "\n".join(lines).rstrip())
    return 0


def cmd_stability(args) -> int:
    from shimmy_fmu.analysis import linear_stability
    opts = {"n_roots": args.n_roots} if args.n_roots is not None else {}
    r = linear_stability(_model(args.model), _assignments(args.p, "parameter"), options=opts)
    d = r.to_dict()
    n_show = args.n_eig if args.n_roots is None else max(args.n_eig, len(r.eigenvalues))
    ev = "\n".join(f"  {z.real:+.10g} {z.imag:+.10g}i" for z in r.eigenvalues[:n_show])
    text = (f"model {r.model}: {'stable' if r.stable else 'UNSTABLE'} ({r.unstable_count} unstable)\n"
            f"parameters: {_fmt_params(r.parameters)}\nrightmost eigenvalues ({r.method}):\n{ev}"
            + ("" if r.status == "ok" else f"\n  {r.status}"))
    _emit(args, d, text)
    return 0


def cmd_boundary(args) -> int:
    from shimmy_fmu.analysis import stability_boundaries
    lo, hi = _range(args.range, "--range")
    opts = {"n_grid": args.n_grid} if args.n_grid is not None else {}
    r = stability_boundaries(_model(args.model), args.vary, lo, hi, _assignments(args.p, "parameter"), options=opts)
    rows = [f"  {args.vary} = {c.value:.12g}  omega = {c.omega:.10g}  {c.kind:<4}  {c.direction}"
            + (f"  omega/alpha = {c.extra['omega_over_alpha']:.6g}" if "omega_over_alpha" in c.extra else "")
            for c in r.crossings]
    text = f"model {r.model}: crossings of {args.vary} in [{lo:g}, {hi:g}]\n" + ("\n".join(rows) or f"  {r.status}")
    _emit(args, r.to_dict(), text)
    return 0


def cmd_hopf(args) -> int:
    from shimmy_fmu.analysis import hopf_normal_form
    r = hopf_normal_form(_model(args.model), args.vary, _number(args.near, "--near"),
                         _assignments(args.p, "parameter"))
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
    _emit(args, d, text)
    return 0


def cmd_chart(args) -> int:
    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.analysis.results import jsonable
    out = _out_path(args.out, (".png", ".json"))
    model = _model(args.model)
    x, y = _axis(args.x, "--x"), _axis(args.y, "--y")
    chart = stability_chart(model, x, y, _assignments(args.p, "parameter"), method=args.method)
    if out.suffix.lower() == ".json":
        _write(out, json.dumps(jsonable(chart.to_dict())))
    else:
        from shimmy_fmu.report.plots import plot_chart
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_chart(chart, out, units=_units(model))
    _emit(args, {"out": str(out), "method": chart.method, "status": chart.status},
          f"wrote {out} ({chart.method})")
    return 0


def cmd_simulate(args) -> int:
    from shimmy_fmu.analysis.simulate import simulate
    out = _out_path(args.out, (".csv",))
    t_end = _number(args.t_end, "--t-end")
    if t_end <= 0:
        raise ParameterError(f"--t-end {t_end:g} must be > 0")
    opts = {}
    if args.dt_out:
        opts["dt_out"] = _number(args.dt_out, "--dt-out")
    r = simulate(_model(args.model), _assignments(args.p, "parameter"), init=_assignments(args.init, "--init"),
                 t_end=t_end, options=opts)
    out.parent.mkdir(parents=True, exist_ok=True)
    r.to_csv(out)
    side = None
    if r.events:
        side = out.with_suffix(".events.json")
        from shimmy_fmu.analysis.results import jsonable
        side.write_text(json.dumps(jsonable(r.to_dict()), indent=2))
    _emit(args, {"out": str(out), "events": str(side) if side else None, "status": r.status,
                 "n_events": len(r.events)},
          f"wrote {out} ({len(r.t)} samples{f', {len(r.events)} events in {side}' if side else ''}); {r.status}")
    return 0


def cmd_codim2(args) -> int:
    from shimmy_fmu.analysis import codim2_points
    model = _model(args.model)
    x = _axis(args.x, "--x", with_n=False) if args.x else None
    y = _axis(args.y, "--y", with_n=False) if args.y else None
    if (x is None) != (y is None):
        raise ParameterError("give both --x and --y, or neither (default window)")
    if x is None:
        dflt = model.extras.get("codim2_window")
        if dflt is None:
            raise ParameterError(f"model {model.name} has no default window; give --x NAME=LO:HI --y NAME=LO:HI")
        x, y = dflt
    pts = codim2_points(model, x, y, _assignments(args.p, "parameter"))
    rows = [f"  {', '.join(f'{k}={v:.8g}' for k, v in pt.values.items())}  omega1 = {pt.omega1:.8g}  "
            f"omega2 = {pt.omega2:.8g}  {pt.kind}" for pt in pts]
    _emit(args, {"model": model.name, "points": [pt.to_dict() for pt in pts]},
          f"model {model.name}: {len(pts)} codimension-two point(s)\n" + "\n".join(rows))
    return 0


def cmd_orbits(args) -> int:
    from shimmy_fmu.analysis.orbits import continue_orbits
    from shimmy_fmu.analysis.results import jsonable
    out = _out_path(args.out, (".png", ".json"))
    model = _model(args.model)
    start = _number(args.start, "--from")
    stop = _number(args.stop, "--to") if args.stop is not None else None
    opts: dict[str, Any] = dict(model.extras.get("orbit_options", {}))  # the model's own defaults
    if args.intervals is not None:
        opts["intervals"] = args.intervals
    if args.max_points is not None:
        opts["max_points"] = args.max_points
    br = continue_orbits(model, args.vary, start, stop, _assignments(args.p, "parameter"), options=opts)
    if out.suffix.lower() == ".json":
        _write(out, json.dumps(jsonable(br.to_dict()), indent=2))
    else:
        from shimmy_fmu.report.orbit_plots import plot_orbit_branch
        out.parent.mkdir(parents=True, exist_ok=True)
        plot_orbit_branch(br, out)
    d = br.to_dict()
    _emit(args, {"out": str(out), "n_orbits": len(d["orbits"]), "status": d["status"]},
          f"wrote {out} ({len(d['orbits'])} orbits); {d['status']}")
    return 0


def cmd_poincare(args) -> int:
    from shimmy_fmu.analysis.chaos import poincare_study
    from shimmy_fmu.analysis.results import jsonable
    out = _out_path(args.out, (".png", ".json"))
    model = _model(args.model)
    opts: dict[str, Any] = {}
    if args.n_initial is not None:
        opts["n_initial"] = args.n_initial
    out.parent.mkdir(parents=True, exist_ok=True)
    opts["out"] = str(out.with_suffix(".runs.jsonl"))      # one line per trajectory, as they finish
    opts["progress"] = True
    r = poincare_study(model, _assignments(args.p, "parameter"), options=opts)
    if out.suffix.lower() == ".json":
        _write(out, json.dumps(jsonable(r.to_dict()), indent=2))
    else:
        from shimmy_fmu.report.chaos_plots import plot_poincare
        plot_poincare(r, out)
    _emit(args, {"out": str(out), "runs": opts["out"], "status": getattr(r, "status", "ok")},
          f"wrote {out} (runs in {opts['out']}); {getattr(r, 'status', 'ok')}")
    return 0


def cmd_build(args) -> int:
    from shimmy_fmu.fmu_build import build_fmu
    r = build_fmu(_model(args.model), _assignments(args.p, "parameter"), kind=args.kind, out_dir=args.out,
                  runtime=args.runtime)
    d = r.to_dict()
    _emit(args, d, str(d["fmu"]))
    return 0


def cmd_report(args) -> int:
    from shimmy_fmu.report.stability_report import run_report_command
    return run_report_command(args, _model(args.model), _assignments(args.p, "parameter"), _emit)


def cmd_demo(args) -> int:
    from shimmy_fmu.report.demo import run_demo
    files = run_demo(Path(args.out), quick=args.quick)
    _emit(args, {"out": args.out, "files": [str(f) for f in files]},
          "demo wrote:\n" + "\n".join(f"  {f}" for f in files))
    return 0


# ---------------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="shimmy-fmu", description="Shimmying towed wheels (Stépán 1998): models, stability, "
                                                 "Hopf normal forms, orbits, FMUs.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def common(p, model=True, js=True, params=True):
        if model:
            p.add_argument("model", help="model name (see 'shimmy-fmu models')")
        if params:
            p.add_argument("-p", action="append", metavar="NAME=VALUE", help="parameter value (repeatable)")
        if js:
            p.add_argument("--json", action="store_true", help="machine-readable output")

    p = sub.add_parser("models", help="list the models with parameters, states, inputs, outputs")
    common(p, model=False, params=False)
    p.set_defaults(func=cmd_models)

    p = sub.add_parser("stability", help="linear stability of straight running")
    common(p)
    p.add_argument("--n-eig", type=_count(1), default=8, help="eigenvalues to print (text output)")
    p.add_argument("--n-roots", type=_count(1), default=None, metavar="N",
                   help="at least the N rightmost roots (conjugates counted separately), complete; "
                        "status ok only when certified (DDE models; an ODE lists all eigenvalues)")
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("boundary", help="stability crossings along one parameter")
    common(p)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--range", required=True, metavar="LO:HI")
    p.add_argument("--n-grid", type=_count(2), default=None, help="scan points before Newton refinement")
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("hopf", help="Hopf point and first Lyapunov coefficient")
    common(p)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--near", required=True, metavar="VALUE")
    p.set_defaults(func=cmd_hopf)

    p = sub.add_parser("chart", help="two-parameter stability chart (PNG or JSON)")
    common(p)
    p.add_argument("--x", required=True, metavar="NAME=LO:HI:N")
    p.add_argument("--y", required=True, metavar="NAME=LO:HI:N")
    p.add_argument("--method", default=None, help="chart method (model-specific; default the fastest exact one)")
    p.add_argument("--out", required=True, metavar="FILE.png|FILE.json")
    p.set_defaults(func=cmd_chart)

    p = sub.add_parser("simulate", help="simulate the nonlinear model, write CSV")
    common(p)
    p.add_argument("--init", action="append", metavar="STATE=VALUE", help="initial state (repeatable)")
    p.add_argument("--t-end", required=True, metavar="T")
    p.add_argument("--dt-out", default=None, metavar="DT", help="output sample spacing [s]")
    p.add_argument("--out", required=True, metavar="FILE.csv")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("codim2", help="codimension-two (double Hopf) points of a chart")
    common(p)
    p.add_argument("--x", metavar="NAME=LO:HI")
    p.add_argument("--y", metavar="NAME=LO:HI")
    p.set_defaults(func=cmd_codim2)

    p = sub.add_parser("orbits", help="branch of periodic orbits from a Hopf point")
    common(p, js=True)
    p.add_argument("--vary", required=True, metavar="NAME")
    p.add_argument("--from", dest="start", required=True, metavar="VALUE")
    p.add_argument("--to", dest="stop", default=None, metavar="VALUE")
    p.add_argument("--intervals", type=_count(4), default=None, help="collocation mesh intervals")
    p.add_argument("--max-points", type=_count(1), default=None, help="largest number of orbits on the branch")
    p.add_argument("--out", required=True, metavar="FILE.json|FILE.png")
    p.set_defaults(func=cmd_orbits)

    p = sub.add_parser("poincare", help="rigid wheel: 1-D Poincaré map and transient lifetimes")
    common(p)
    p.add_argument("--n-initial", type=_count(1), default=None, help="number of initial conditions")
    p.add_argument("--out", required=True, metavar="FILE.json|FILE.png")
    p.set_defaults(func=cmd_poincare)

    p = sub.add_parser("build", help="build an FMI 2.0 co-simulation FMU")
    common(p)
    # no argparse choices: the kinds and which model has which are fmu_build.ports' (checked by build_fmu
    # before anything is written)
    p.add_argument("--kind", default="towed-wheel", metavar="KIND",
                   help="towed-wheel (default; every model), tyre (creep-tyre, delay-tyre) or generic (any "
                        "single-mode ODE declaration without functionals)")
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--runtime", default="pythonfmu", choices=("pythonfmu", "native"),
                   help="pythonfmu (default; the reference implementation, runs in a Python host) or native "
                        "(one C library, no Python: any FMI host, sources/ and win64 binaries)")
    p.set_defaults(func=cmd_build)

    p = sub.add_parser("report", help="stability report (HTML, Markdown, JSON): equations, closed-form "
                                      "boundaries, chart, Hopf points, orbits, simulations (every model)")
    common(p)
    p.add_argument("--solve", metavar="NAME", default=None, help="solve the stability boundary for NAME")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write DIR/index.html, report.md, report.json and figures (default: print the Markdown)")
    p.set_defaults(func=cmd_report)

    from shimmy_fmu.cli_branch import add_parser as add_branch
    add_branch(sub, common, _count)

    p = sub.add_parser("demo", help="the main job: charts, Hopf results and a summary into --out")
    p.add_argument("--out", default="out", metavar="DIR")
    p.add_argument("--quick", action="store_true", help="coarse grids (a fast check of the pipeline)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_demo)

    from shimmy_fmu.cli_cosim import add_cosim_parser  # co-simulation scenarios (own module)
    add_cosim_parser(sub)
    from shimmy_fmu.cli_verdict import add_verdict_parser  # shimmy verdict of a scenario (own module)
    add_verdict_parser(sub)
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except ShimmyError as exc:
        print(f"shimmy-fmu: error: {exc}".replace("\n", " "), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shimmy-fmu: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `... --json | head`: the reader left; stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the flush at exit must not raise again
        return 1
    except Exception as exc:  # an analysis that fails at this point: one line, exit 2
        if os.environ.get("SHIMMY_FMU_DEBUG"):
            raise
        print(f"shimmy-fmu: error: {args.command} failed: {type(exc).__name__}: {exc} "
              f"(set SHIMMY_FMU_DEBUG=1 for a traceback)".replace("\n", " "), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
