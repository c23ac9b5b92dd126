"""``shimmy-fmu branch``: continuation of a Hopf branch in two parameters .

    shimmy-fmu branch MODEL --hopf --from P1=X,P2=Y --vary P2 --to Z [-p NAME=VALUE ...] [--json] [--out F]

JSON: ``{"points": [{P1, P2, "omega", "l1", "criticality", ...}, ...], "special_points": [{"kind", ...}],
"model": ..., "model_description": ..., "status": ...}`` (:class:`~shimmy_fmu.analysis.branch.HopfBranch`).
``--out FILE.json`` writes the same JSON, ``--out FILE.png`` a plot of the branch.
"""

from __future__ import annotations

import json
from typing import Any

from shimmy_fmu.errors import ParameterError

from . import common as C


def _from(text: str) -> dict[str, float]:
    """--from P1=X,P2=Y[,omega=W]: the shared NAME=VALUE parser of the CLI, then the branch's rule."""
    out = C.assignments(text.split(","), "--from")
    if len(out) not in (2, 3) or (len(out) == 3 and "omega" not in out):
        raise ParameterError(f"--from '{text}' must give the two parameters of the branch (and optionally "
                             f"omega), e.g. --from V=0.2185,L=2")
    return out


def cmd_branch(args) -> int:
    from shimmy_fmu.analysis.branch import hopf_branch
    from shimmy_fmu.analysis.results import jsonable

    if not args.hopf:
        raise ParameterError("give --hopf (the only kind of branch so far: Hopf points in two parameters)")
    out = C.out_path(args.out, (".json", ".png")) if args.out else None
    start = _from(args.start)
    to = C.number(args.to, "--to")
    opts: dict[str, Any] = {}
    if args.max_points is not None:
        opts["max_points"] = args.max_points
    b = hopf_branch(C.model(args.model), start, args.vary, to, C.assignments(args.p, "parameter"),
                    options=opts)
    d = b.to_dict()
    if out is not None:
        if out.suffix.lower() == ".json":
            C.write(out, json.dumps(jsonable(d), indent=2))
        else:
            from shimmy_fmu.report.branch_plots import plot_hopf_branch
            out.parent.mkdir(parents=True, exist_ok=True)
            plot_hopf_branch(b, out)
    p1, p2 = b.names
    rows = [f"  {p1} = {p[p1]:.10g}  {p2} = {p[p2]:.10g}  omega = {p['omega']:.10g}  l1 = {p['l1']:.6g}  "
            f"{p['criticality']}" for p in b.points[:: max(1, len(b.points) // 20)]]
    sp = [f"  {s['kind']}: " + ", ".join(f"{k} = {v:.10g}" if isinstance(v, float) else f"{k} = {v}"
                                         for k, v in s.items() if k != "kind") for s in b.special_points]
    text = (f"model {b.model}: Hopf branch in ({p1}, {p2}), {len(b.points)} points, "
            f"{b.extra['points_per_second']:.0f} points/s; {b.status}\n" + "\n".join(rows)
            + ("\nspecial points:\n" + "\n".join(sp) if sp else "\nno special points")
            + (f"\nwrote {out}" if out else ""))
    C.emit(args, d, text)
    return 0


def add_parsers(sub) -> None:
    """Register the ``branch`` subcommand on the CLI's subparsers."""
    p = sub.add_parser("branch", help="continue a Hopf branch in two parameters (l1, folds, double Hopf, "
                                      "Bautin, asymptotes)")
    C.add_common(p)
    p.add_argument("--hopf", action="store_true", help="a branch of Hopf points (required; the only kind)")
    p.add_argument("--from", dest="start", required=True, metavar="P1=X,P2=Y",
                   help="a point near the branch (optionally omega=W to select a lobe)")
    p.add_argument("--vary", required=True, metavar="P2", help="the parameter driven to --to")
    p.add_argument("--to", required=True, metavar="Z")
    p.add_argument("--max-points", type=C.count(2), default=None)
    p.add_argument("--out", default=None, metavar="FILE.json|FILE.png")
    p.set_defaults(func=cmd_branch)
