"""``shimmy-fmu models``: the installed models with every parameter's unit, bounds and meaning."""

from __future__ import annotations

from . import common as C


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
    C.emit(args, data, "\n".join(lines).rstrip())
    return 0


def add_parsers(sub) -> None:
    """Register this module's subcommands on the CLI's subparsers."""
    p = sub.add_parser("models", help="list the models with parameters, states, inputs, outputs")
    C.add_common(p, model=False, params=False)
    p.set_defaults(func=cmd_models)
