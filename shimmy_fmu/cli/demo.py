"""``shimmy-fmu demo``: the main job (:func:`shimmy_fmu.report.demo.run_demo`)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from shimmy_fmu.errors import ParameterError

from . import common as C


#: the thread-count variables of the BLAS/LAPACK libraries numpy and scipy load (OpenBLAS, MKL, OpenMP)
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def cmd_demo(args) -> int:
    # The demo runs its steps in one process per core (report/demo.py), so each takes one BLAS thread: with
    # OpenBLAS's own threads on top they oversubscribe the cores (measured on 2 cores, default demo, warm, in
    # four pairs one after the other: 15.65, 14.56, 13.74, 14.18 s wall and 27.3, 26.0, 24.8, 25.3 s CPU with
    # 2 threads; 13.67, 12.97, 13.13, 13.67 s and 24.3, 23.5, 23.5, 23.9 s with 1).  OpenBLAS reads the
    # variable when numpy loads, so only before that import; a value the user set is kept.
    if "numpy" not in sys.modules:
        for var in BLAS_THREADS:
            os.environ.setdefault(var, "1")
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
