"""The sections every report opens with: the model and its equations of motion, the parameter table,
and the reproducibility data (package versions)."""

from __future__ import annotations

import platform

from .context import Context
from .document import Section


def model_section(ctx: Context, sec: Section) -> None:
    from .symcache import model_equations_cached as model_equations
    m = ctx.model
    sec.p(m.description + ".")
    from .names import greek, greek_text, pretty_unit
    rows = [[greek(n), pretty_unit(m.states[n].unit), greek_text(m.states[n].description)] for n in m.state_names()]
    sec.table(["state", "unit", "meaning"], rows, caption=f"states of the default mode '{m.default_mode}'")
    for mode in m.modes.values():
        eqs = model_equations(m, mode.name)
        sec.p(f"Mode '{mode.name}'" + (f": {mode.description}" if mode.description else "")
              + (" (default; analysed below)." if mode.name == m.default_mode else "."))
        for e in eqs:
            if e.expr is None:
                sec.note(f"d{e.state}/dt: {e.note}", "info")
            else:
                sec.eq(e.lhs, e.expr, lhs_tex=e.lhs_tex, lhs_mathml=e.lhs_mathml, ref=paper_ref(mode.description))
        if mode.switching:
            sec.p("Switching functions (an event is a zero): " + ", ".join(mode.switching) + ".")
    if m.functionals:
        for f in m.functionals.values():
            sec.note(f"{f.name} [{pretty_unit(f.unit)}] is a functional of the history: "
                     f"{greek_text(f.description.split('; supplied by')[0])}")


def paper_ref(text: str) -> str:
    """The first equation reference of a description, balanced: "Eq. (2)" or "Eqs. (11)–(13)"."""
    import re
    m = re.search(r"Eqs?\.?\s*\(?(\d+)\)?(?:\s*[–-]\s*\(?(\d+)\)?)?", text or "")
    if not m:
        return ""
    return f"Eqs. ({m.group(1)})–({m.group(2)})" if m.group(2) else f"Eq. ({m.group(1)})"


def parameter_section(ctx: Context, sec: Section) -> None:
    from .names import greek, greek_text, pretty_unit
    m = ctx.model
    given = set(ctx.params)
    rows = []
    for p in m.parameters.values():
        rows.append([greek(p.name), f"{ctx.values[p.name]:.6g}" + (" (given)" if p.name in given else ""),
                     pretty_unit(p.unit), p.interval(), greek_text(p.description), p.ref])
    alias_vals = ctx.all_values()
    for a in m.aliases.values():
        val = alias_vals.get(a.name)
        rows.append([greek(a.name), ("—" if val is None else f"{val:.6g}") + (" (given)" if a.name in given else ""),
                     pretty_unit(a.unit), a.as_parameter().interval(),
                     f"{greek_text(a.description)} (dimensionless group; setting it sets {a.determines})", a.ref])
    sec.table(["name", "value", "unit", "allowed", "meaning", "paper"], rows)


def versions() -> dict[str, str]:
    from importlib import metadata
    out = {"python": platform.python_version()}
    for pkg in ("shimmy-fmu", "casadi", "sympy", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out
