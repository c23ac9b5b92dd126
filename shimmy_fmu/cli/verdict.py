"""``shimmy-fmu verdict``: the onset of shimmy along one FMU parameter of a co-simulation scenario.

    shimmy-fmu verdict SCENARIO.toml --vary FMU.PARAM --range LO:HI [--steps h,h/2] [--json]
                       [--signal FMU.VAR] [--scheduler ADDRESS | --workers N] [--max-runs N]

Output (``--json``, issue 10 sec. 9): ``{"onset", "uncertainty", "parameter", "growth": [[value,
rate, rate_error], ...], "step_convergence", "warnings": [...]}`` plus ``status``, ``message``,
``analytic`` (the in-process boundary where the analysis knows the wheel) and ``runs``;
``"onset": null`` with a ``reason`` when the growth rate does not change sign in the range.
Exit status: 0 a verdict (or no sign change), 1 no verdict (a run failed or the coupling is too
coarse: the message names the step to use), 2 bad input.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from shimmy_fmu.errors import ParameterError


def _range(text: str) -> tuple[float, float]:
    lo, sep, hi = text.partition(":")
    try:
        a, b = float(lo), float(hi)
    except ValueError:
        raise ParameterError(f"--range '{text}' is not LO:HI (two numbers)") from None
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

    src = Path(args.scenario)
    if not src.is_file():
        raise ParameterError(f"scenario file '{src}' does not exist")
    lo, hi = _range(args.range)
    steps = _steps(args.steps)
    evaluator, close = None, None
    try:
        s = load_scenario(src, allowed_dirs=args.allow_dir or [])     # loaded once, passed on
        if args.scheduler or args.workers:
            from shimmy_fmu.harness.sweep import dask_evaluator
            evaluator, close = dask_evaluator(s, args.vary, scheduler=args.scheduler, workers=args.workers,
                                              signal=args.signal)
        v = shimmy_verdict(s, args.vary, lo, hi, steps, signal=args.signal, max_runs=args.max_runs,
                           evaluator=evaluator)
    except ScenarioError as exc:
        for line in exc.lines():
            print(line)
        return 2
    finally:
        if close is not None:
            close()
    if args.json:
        print(json.dumps(v.to_dict(), indent=2, default=float))
    else:
        print(f"{v.status}: {v.message}")
        for val, rate, err in v.growth:
            print(f"  {args.vary} = {val:.6g}: growth rate {rate:+.5g} ± {err:.2g} 1/s")
        for w in v.warnings:
            print(f"  warning: {w}")
    return 1 if v.status == "error" else 0


def add_parsers(sub) -> None:
    """Register the ``verdict`` subcommand on the CLI's subparsers."""
    p = sub.add_parser("verdict", help="onset of shimmy along one FMU parameter of a co-simulation scenario")
    p.add_argument("scenario", metavar="SCENARIO.toml")
    p.add_argument("--vary", required=True, metavar="FMU.PARAM", help="the parameter to vary, e.g. car.v")
    p.add_argument("--range", required=True, metavar="LO:HI", help="its range; the growth rate must change sign in it")
    p.add_argument("--steps", metavar="H1,H2", default=None,
                   help="macro steps (default: the scenario's step and half of it)")
    p.add_argument("--signal", metavar="FMU.VAR", default=None,
                   help="recorded variable whose oscillation is fitted (default: the first recorded)")
    p.add_argument("--max-runs", type=int, default=10, metavar="N", help="runs per macro step at most (default 10)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on an existing Dask cluster (e.g. tcp://host:8786)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="run on a local Dask cluster of N worker processes")
    p.add_argument("--allow-dir", action="append", metavar="DIR",
                   help="a folder FMU paths may point into besides the scenario's own (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable output (the issue 10 contract)")
    p.set_defaults(func=cmd_verdict)
