"""``shimmy-fmu report``: the HTML/Markdown/JSON stability report of a model (:mod:`shimmy_fmu.report.stability_report`)."""

from __future__ import annotations

from . import common as C


def cmd_report(args) -> int:
    from shimmy_fmu.report.stability_report import run_report_command
    return run_report_command(args, C.model(args.model), C.assignments(args.p, "parameter"), C.emit)


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("report", help="stability report (HTML, Markdown, JSON): equations, closed-form "
                                      "boundaries, chart, Hopf points, orbits, simulations (every model)")
    C.add_common(p)
    p.add_argument("--solve", metavar="NAME", default=None, help="solve the stability boundary for NAME")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write DIR/index.html, report.md, report.json and figures (default: print the Markdown)")
    p.add_argument("--pdf", nargs="?", const="A4", choices=("A4", "Letter"), default=None, metavar="PAPER",
                   help="also print DIR/report.pdf with headless Chromium (PAPER: A4, the default, or Letter); "
                        "skipped with a message where Chromium is not installed")
    p.add_argument("--quick", action="store_true",
                   help="a first look: coarse chart, two Hopf points, three orbits, short simulations (the closed "
                        "forms and the verdict are those of the full report)")
    p.set_defaults(func=cmd_report)
