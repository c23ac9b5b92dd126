"""The ``shimmy-fmu`` command line.  Human-readable output by default, ``--json`` for scripts.

One module per command group (:mod:`.models`, :mod:`.analysis`, :mod:`.branch`, :mod:`.build`,
:mod:`.report`, :mod:`.demo`, :mod:`.cosim`, :mod:`.verdict`), each registering its subcommands with
``add_parsers(sub)``; what they share (argument parsers, output helpers) is :mod:`.common`.  No
command module imports another.

Bad input (unknown model or parameter, a value out of bounds, a malformed range, a point where the
analysis fails) prints one line ``shimmy-fmu: error: ...`` on stderr and exits with status 2.
Set ``SHIMMY_FMU_DEBUG=1`` to see tracebacks of unexpected errors.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from shimmy_fmu.errors import ShimmyError

from . import analysis, branch, build, cosim, demo, models, report, verdict
from .common import Parser

#: the command groups in the order ``shimmy-fmu --help`` lists them
COMMAND_MODULES = (models, analysis, build, report, branch, demo, cosim, verdict)


def build_parser() -> argparse.ArgumentParser:
    """The ``shimmy-fmu`` argument parser with every subcommand."""
    ap = Parser(prog="shimmy-fmu", description="Shimmying towed wheels (Stépán 1998): models, stability, "
                                                "Hopf normal forms, orbits, FMUs.")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for mod in COMMAND_MODULES:
        mod.add_parsers(sub)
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

