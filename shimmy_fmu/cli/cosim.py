"""``shimmy-fmu cosim``: run a co-simulation scenario (TOML or SSP), or export it as SSP.

    shimmy-fmu cosim SCENARIO.toml --out DIR [--set fmu.name=value ...] [--json] [--progress]
    shimmy-fmu cosim SCENARIO.toml --export-ssp FILE.ssp
    shimmy-fmu cosim FILE.ssp --out DIR

Exit status: 0 the run finished ("ok" or "warning"), 1 an FMU stopped the run ("error"), 2 bad
input (a file, a value, a path, or a scenario that fails validation: every problem printed on
stderr, one line each; with ``--json`` one JSON object on stderr).  Bad input writes nothing into
``--out``.  A run first removes the previous run's files in DIR (``results.csv``, ``summary.json``,
the PNG), then streams its CSV there as it goes and writes the rest at the end: a file the new run
does not write (e.g. the PNG of a run that stopped at once) is gone, never left stale, and a
killed run leaves its CSV up to there.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from shimmy_fmu.errors import ParameterError, ShimmyError

from . import common as C


def _value(text: str, what: str):
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    try:
        val = float(text)
    except ValueError:
        raise ParameterError(f"{what} '{text}' is not a number (or true/false)") from None
    if not math.isfinite(val):
        raise ParameterError(f"{what} '{text}' is not a finite number")
    return val


def _sets(items) -> dict:
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or "." not in name or name.startswith(".") or name.endswith("."):
            raise ParameterError(f"--set '{item}' is not FMU.NAME=VALUE")
        if name in out:
            raise ParameterError(f"--set '{name}' is given twice")
        out[name] = _value(value, f"value of --set '{name}'")
    return out


def cmd_cosim(args) -> int:
    from shimmy_fmu.harness import ScenarioError, load_scenario, run_scenario, validate_scenario

    try:
        src = Path(args.scenario)
        if not src.is_file():
            raise ParameterError(f"scenario file '{src}' does not exist")
        if src.suffix.lower() not in (".toml", ".ssp"):
            raise ParameterError(f"scenario '{src}' must be a .toml scenario or an .ssp file")
        if args.export_ssp is None and args.out is None:
            raise ParameterError("give --out DIR for the results (or --export-ssp FILE.ssp)")
        if args.out is not None and Path(args.out).exists() and not Path(args.out).is_dir():
            raise ParameterError(f"--out '{args.out}' exists and is not a folder")
        s = load_scenario(src, overrides=_sets(args.set))
        if args.export_ssp is not None:
            from shimmy_fmu.harness.ssp import export_ssp
            dest = Path(args.export_ssp)
            if dest.suffix.lower() != ".ssp":
                raise ParameterError(f"--export-ssp '{dest}' must end in .ssp")
            info = export_ssp(s, dest)
            _print(args, {"status": "ok", "ssp": str(dest), "warnings": info.get("warnings", [])},
                   f"wrote {dest}" + "".join(f"\n  {w}" for w in info.get("warnings", [])))
            return 0
        problems = validate_scenario(s)
        if any(p.severity == "error" for p in problems):
            raise ScenarioError(problems, str(src))
    except ScenarioError as exc:
        return C.bad_input(args, exc.lines(), [p.to_dict() for p in exc.problems])
    except ShimmyError as exc:
        return C.bad_input(args, [f"shimmy-fmu: error: {exc}".replace("\n", " ")])
    out = Path(args.out)
    # the previous run's files go before this run writes (validation passed): a run that stops
    # early never leaves an older PNG or summary beside its own CSV
    for k in ("csv", "plot", "summary"):
        old = out / s.output[k]
        if old.is_file() or old.is_symlink():
            old.unlink()
    r = run_scenario(s, out_dir=out, progress=args.progress or sys.stderr.isatty())
    csv = r.csv
    plot = r.extra.get("plot")
    d = {"status": r.status, "message": r.message, "warnings": r.warnings, "csv": csv, "steps": r.steps,
         "wall_s": r.wall_s, "summary": str(out / s.output["summary"]), "plot": plot}
    text = (f"{r.status}: {r.message} ({r.steps} steps, {r.wall_s:.2f} s)\n  csv: {csv}\n  summary: {d['summary']}"
            + (f"\n  plot: {plot}" if plot else "") + "".join(f"\n  {w}" for w in r.warnings))
    _print(args, d, text)
    return 1 if r.status == "error" else 0


def _print(args, data: dict, text: str) -> None:
    if args.json:
        print(json.dumps(data, indent=2, default=float))
    else:
        print(text)


def add_parsers(sub) -> None:
    """Register the ``cosim`` subcommand on the CLI's subparsers."""
    p = sub.add_parser("cosim", help="run a co-simulation scenario (TOML or SSP); CSV, PNG, summary.json")
    p.add_argument("scenario", metavar="SCENARIO.toml|FILE.ssp")
    p.add_argument("--out", metavar="DIR", default=None, help="folder for results.csv, summary.json and the PNG")
    p.add_argument("--set", action="append", metavar="FMU.NAME=VALUE",
                   help="parameter or start value (repeatable; overrides the scenario)")
    p.add_argument("--json", action="store_true", help="machine-readable output (errors: JSON on stderr)")
    p.add_argument("--progress", action="store_true", help="progress bar on stderr even when it is not a terminal")
    p.add_argument("--export-ssp", metavar="FILE.ssp", default=None, help="write the scenario as SSP 1.0 and stop")
    p.add_argument("--allow-dir", action="append", metavar="DIR",
                   help="accepted and ignored: a scenario may name any FMU path (kept so old command lines run)")
    p.set_defaults(func=cmd_cosim)
