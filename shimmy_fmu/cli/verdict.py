"""``shimmy-fmu verdict``: the onset of shimmy along one FMU parameter of a co-simulation scenario.

    shimmy-fmu verdict SCENARIO.toml --vary FMU.PARAM --range LO:HI [--steps H1,H2] [--json]
                       [--signal FMU.VAR] [--scheduler ADDRESS | --workers N] [--max-runs N]
                       [--step-tolerance F] [--no-amplitude-check]

Output (``--json``): ``{"onset", "uncertainty", "interval", "budget": {"fit", "refinement",
"step", "amplitude", "total"}, "parameter", "growth": [[value, rate, rate_error], ...],
"step_convergence": {..., "extrapolated", "estimated_error", "assumed_order"}, "checks",
"warnings", "status", "message", "analytic", "runs", "rounds", "schedule"}`` (``schedule``: each
round's runs as [value, step, amplitude]; on Dask a round's runs run at once); ``"onset": null``
with a ``reason`` when there is no verdict (:mod:`shimmy_fmu.harness.verdict` explains every part).

Exit status:
    0  a verdict, every check ran and passed (status "ok");
    1  a verdict with warnings (status "warning": a check failed or was skipped, e.g. the coupling
       step is too coarse for the stated tolerance — the warning names the step to use);
    2  bad input (a file, a value, a parameter name, a scenario that fails validation): one line
       per problem on stderr (``--json``: one JSON object on stderr);
    3  no verdict (no sign change of the growth rate in the range, a run that failed).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from shimmy_fmu.errors import ParameterError, ShimmyError

from . import common as C


def _range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        a, b = float(lo), float(hi)
    except ValueError:
        raise ParameterError(f"--range '{text}' is not LO:HI (two numbers, e.g. 0.15:0.3 or -10:10)") from None
    if not sep or not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ParameterError(f"--range '{text}' is not LO:HI with finite LO < HI")
    return a, b


def _steps(text: str | None) -> list[float] | None:
    if text is None:
        return None
    out = []
    for item in text.split(","):
        try:
            h = float(item)
        except ValueError:
            raise ParameterError(f"--steps '{text}': '{item}' is not a number; give e.g. 1e-4,5e-5") from None
        if not (math.isfinite(h) and h > 0):
            raise ParameterError(f"--steps '{text}': macro step {item} is not a positive number")
        out.append(h)
    return out


def cmd_verdict(args) -> int:
    from shimmy_fmu.harness import ScenarioError, load_scenario
    from shimmy_fmu.harness.verdict import shimmy_verdict

    evaluator, close = None, None
    try:
        src = Path(args.scenario)
        if not src.is_file():
            raise ParameterError(f"scenario file '{src}' does not exist")
        lo, hi = _range(args.range)
        steps = _steps(args.steps)
        if args.workers is not None and args.workers < 1:
            raise ParameterError(f"--workers {args.workers}: need at least 1 worker process (omit it to run serially)")
        if args.max_runs < 3:
            raise ParameterError(f"--max-runs {args.max_runs}: need at least 3 (two range ends and one refinement)")
        if not (0 < args.step_tolerance < 1):
            raise ParameterError(f"--step-tolerance {args.step_tolerance:g} is not a fraction in (0, 1), e.g. 1e-3")
        s = load_scenario(src)     # loaded once, passed on
        if args.scheduler or args.workers:
            from shimmy_fmu.harness.sweep import dask_evaluator
            evaluator, close = dask_evaluator(s, args.vary, scheduler=args.scheduler, workers=args.workers,
                                              signal=args.signal)
        v = shimmy_verdict(s, args.vary, lo, hi, steps, signal=args.signal, max_runs=args.max_runs,
                           evaluator=evaluator, step_tolerance=args.step_tolerance,
                           amplitude_check=not args.no_amplitude_check)
    except ScenarioError as exc:
        return C.bad_input(args, exc.lines(), [p.to_dict() for p in exc.problems])
    except ShimmyError as exc:
        return C.bad_input(args, [f"shimmy-fmu: error: {exc}".replace("\n", " ")])
    finally:
        if close is not None:
            close()
    if args.json:
        print(json.dumps(v.to_dict(), indent=2, default=float))
    else:
        print(f"{v.status}: {v.message}")
        b = v.budget
        if b:
            sc = v.step_convergence or {}

            def g(x, fmt=".2g"):
                return "n/a" if x is None else format(x, fmt)
            print(f"  interval [{v.interval[0]:.6g}, {v.interval[1]:.6g}]; budget: fit {g(b['fit'])}, refinement "
                  f"{g(b['refinement'])}, step {g(b['step'])}, amplitude {g(b['amplitude'])} (measured "
                  f"{g(b['amplitude_measured'], '+.2g')})"
                  + (f"; extrapolated onset {sc['extrapolated']:.6g} (order {sc['assumed_order']})"
                     if sc.get("extrapolated") is not None else ""))
        for val, rate, err in v.growth:
            print(f"  {args.vary} = {val:.6g}: growth rate {rate:+.5g} ± {err:.2g} 1/s")
        for w in v.warnings:
            print(f"  warning: {w}")
        for n in (v.budget or {}).get("notes", []):
            print(f"  note: {n}")
    if v.onset is None:
        return 3
    return 0 if v.status == "ok" else 1


def add_parsers(sub) -> None:
    """Register the ``verdict`` subcommand on the CLI's subparsers."""
    p = sub.add_parser("verdict", help="onset of shimmy along one FMU parameter of a co-simulation scenario")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("--vary", required=True, metavar="FMU.PARAM", help="the parameter to vary, e.g. car.v")
    p.add_argument("--range", required=True, metavar="LO:HI", help="its range; the growth rate must change sign in it")
    p.add_argument("--steps", metavar="H1,H2", default=None,
                   help="macro steps (default: the scenario's step h and h/2; one step H means H and H/2)")
    p.add_argument("--signal", metavar="FMU.VAR", default=None,
                   help="recorded variable whose oscillation is fitted (default: the first recorded)")
    p.add_argument("--max-runs", type=int, default=10, metavar="N", help="runs per macro step at most (default 10)")
    p.add_argument("--step-tolerance", type=float, default=1e-3, metavar="F",
                   help="warn when the estimated coupling-step error exceeds this fraction of the onset (default 1e-3)")
    p.add_argument("--no-amplitude-check", action="store_true",
                   help="skip the run at half the perturbation (the verdict is then a warning)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on an existing Dask cluster (e.g. tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run on a local Dask cluster of N >= 1 worker processes (N points per round)")
    p.add_argument("--allow-dir", action="append", metavar="DIR",
                   help="accepted and ignored: a scenario may name any FMU path (kept so old command lines run)")
    p.add_argument("--json", action="store_true", help="machine-readable output (errors: JSON on stderr)")
    p.set_defaults(func=cmd_verdict)
