"""``shimmy-fmu demo``: the main job (:func:`shimmy_fmu.report.demo.run_demo`)."""

from __future__ import annotations

from pathlib import Path

from . import common as C


def cmd_demo(args) -> int:
    from shimmy_fmu.report.demo import run_demo
    files = run_demo(Path(args.out), quick=args.quick)
    C.emit(args, {"out": args.out, "files": [str(f) for f in files]},
          "demo wrote:\n" + "\n".join(f"  {f}" for f in files))
    return 0


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("demo", help="the main job: charts, Hopf results and a summary into --out")
    p.add_argument("--out", default="out", metavar="DIR")
    p.add_argument("--quick", action="store_true", help="coarse grids (a fast check of the pipeline)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_demo)
