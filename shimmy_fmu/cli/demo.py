"""``shimmy-fmu demo``: the main job (:func:`shimmy_fmu.report.demo.run_demo`)."""

from __future__ import annotations

from pathlib import Path

from shimmy_fmu.errors import ParameterError

from . import common as C


def cmd_demo(args) -> int:
    from shimmy_fmu.report.demo import run_demo
    if args.quick and args.full:
        raise ParameterError("give --quick or --full, not both")
    files = run_demo(Path(args.out), quick=args.quick, full=args.full, workers=args.workers)
    C.emit(args, {"out": args.out, "files": [str(f) for f in files]},
           "demo wrote:\n" + "\n".join(f"  {f}" for f in files))
    return 0


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("demo", help="the main job: charts, Hopf results and a summary into --out")
    p.add_argument("--out", default="out", metavar="DIR")
    p.add_argument("--quick", action="store_true", help="coarse grids (a fast check of the pipeline)")
    p.add_argument("--full", action="store_true",
                   help="every chart of the paper (the default is a first look: one tread-damping chart of four)")
    p.add_argument("--workers", type=C.count(1), default=None, metavar="N",
                   help="processes for the demo's independent steps (default: the machine's cores)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=cmd_demo)
