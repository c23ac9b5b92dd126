r"""Stability reports: the document a design review gets, built from one model declaration.

:func:`stability_report` gathers, for any registered or user-declared model,

* the equations of motion rendered from the declaration (CasADi -> SymPy, :mod:`shimmy_fmu.analysis.symbolic`);
* the parameter table (units, bounds, meanings, the paper's references);
* the equilibrium and its linearisation (ODE: Jacobian, characteristic polynomial, Routh–Hurwitz;
  switches decided on the branch active at the equilibrium) or the characteristic function (DDE,
  derived from the declared contact geometry);
* the stability conditions and boundaries in closed form where they exist (Eq. 3, Eq. 10, the damped
  speed band of the creep tyre, the D-subdivision curves L(ω), V(ω) of the delay tyre, their
  asymptotes and Stépán's criterion (20));
* numbers from the existing analyses: the stability chart with frequencies, Hopf points with l1,
  the orbit branch, double-Hopf points, a short simulation on each side of a boundary;
* a reproducibility footer.

Every section is computed on its own: one that fails says so (with the error) and the report goes
on.  :func:`write_report` writes ``index.html`` (self-contained, MathML that the browser draws
natively, figures beside it), ``report.md`` and ``report.json`` (the ``closed_forms`` contract:
``name``, ``expression`` (``sympy.sympify``-able with the listed ``symbols``), ``symbols``,
``meaning``, ``source``, plus ``value`` at the report's parameters).

Model-specific knowledge (which closed forms the paper states, chart windows) lives here in
:data:`VIEWS`, keyed by model name; a model without a view gets the generic treatment.
"""

from __future__ import annotations

import json
import math
import platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from shimmy_fmu.analysis.results import jsonable
from shimmy_fmu.equations import Model, get_model, model_names
from shimmy_fmu.errors import ParameterError


def _sp():
    import sympy
    return sympy


# ----------------------------------------------------------------------------------------------
# document model: sections of blocks, rendered by html.py and to_markdown
@dataclass
class Block:
    """One element of a section.  ``kind``: "p" (text), "eq" (equation: ``lhs``, ``rhs``, ``rel``,
    ``ref``, ``label``), "matrix", "table" (``headers``, ``rows``), "figure" (``path``, ``caption``),
    "note" (``level``: "info" | "warn" | "error", ``text``), "code"."""

    kind: str
    data: dict


@dataclass
class Section:
    """A titled part of the report; ``status`` is "ok" or the message of the analysis that failed."""

    id: str
    title: str
    ref: str = ""
    blocks: list[Block] = field(default_factory=list)
    status: str = "ok"

    def p(self, text: str) -> None:
        self.blocks.append(Block("p", {"text": text}))

    def note(self, text: str, level: str = "info") -> None:
        self.blocks.append(Block("note", {"text": text, "level": level}))

    def eq(self, lhs, rhs, *, ref: str = "", label: str = "", rel: str = "=", lhs_tex: str | None = None,
           lhs_mathml: str | None = None) -> None:
        self.blocks.append(Block("eq", {"lhs": lhs, "rhs": rhs, "rel": rel, "ref": ref, "label": label,
                                        "lhs_tex": lhs_tex, "lhs_mathml": lhs_mathml}))

    def table(self, headers: list[str], rows: list[list], caption: str = "") -> None:
        self.blocks.append(Block("table", {"headers": headers, "rows": rows, "caption": caption}))

    def figure(self, path: str, caption: str) -> None:
        self.blocks.append(Block("figure", {"path": path, "caption": caption}))


@dataclass
class ClosedForm:
    """A formula of the report (the ``closed_forms`` contract of ``report.json``)."""

    name: str
    expr: Any
    meaning: str
    source: str
    value: float | None = None

    def to_dict(self) -> dict:
        sp = _sp()
        syms = sorted(str(s) for s in self.expr.free_symbols)
        return {"name": self.name, "expression": sp.sstr(_plain(self.expr)), "symbols": syms,
                "meaning": self.meaning, "source": self.source, "value": self.value}


@dataclass
class StabilityReport:
    """The assembled report (see the module doc); ``numeric`` holds the JSON-ready analysis results."""

    model: str
    title: str
    description: str
    sections: list[Section]
    closed_forms: list[ClosedForm]
    numeric: dict[str, Any]
    parameters: dict[str, float]
    command: str
    versions: dict[str, str]
    runtime_s: float = 0.0
    files: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return jsonable({"model": self.model, "title": self.title, "description": self.description,
                         "parameters": self.parameters, "command": self.command, "versions": self.versions,
                         "runtime_s": self.runtime_s,
                         "closed_forms": [c.to_dict() for c in self.closed_forms],
                         "sections": [{"id": s.id, "title": s.title, "ref": s.ref, "status": s.status}
                                      for s in self.sections],
                         **self.numeric, "files": self.files})


def _plain(expr):
    """The expression with plain symbols (no assumptions), so that ``sympify`` of its string with the
    listed names gives back the same expression."""
    sp = _sp()
    return expr.xreplace({s: sp.Symbol(str(s)) for s in expr.free_symbols})


def _num(expr, values: Mapping[str, float]) -> float | None:
    sp = _sp()
    try:
        sub = {s: float(values[str(s)]) for s in expr.free_symbols if str(s) in values}
        z = complex(sp.N(expr.xreplace(sub)))
        return float(z.real) if abs(z.imag) <= 1e-12 * max(1.0, abs(z)) else None
    except (TypeError, ValueError, KeyError, AttributeError):   # a condition, not a number
        return None


# ----------------------------------------------------------------------------------------------
@dataclass
class View:
    """How a model is presented: chart window, continuation parameter, extra closed forms."""

    x: tuple | None = None              # chart axes (name, lo, hi, n)
    y: tuple | None = None
    chart_params: dict = field(default_factory=dict)   # e.g. damping that makes the chart interesting
    chart_title: str = ""
    chart_ref: str = ""
    vary: str | None = None             # the parameter of boundaries, Hopf points, orbits, simulations
    vary_range: tuple | None = None
    closed_forms: Callable | None = None   # (ctx) -> None: adds sections/closed forms
    t_sim: float | None = None          # simulated time on each side of the boundary [s]
    orbit_points: int = 25


class _Ctx:
    """What the section builders share: model, parameters, output folder, the document so far."""

    def __init__(self, model: Model, params: Mapping[str, float], out: Path | None, view: View, solve_for,
                 quick: bool = False):
        self.model, self.params, self.out, self.view, self.solve_for = model, dict(params), out, view, solve_for
        self.quick = quick
        self.values = model.resolve(params)
        self.sections: list[Section] = []
        self.closed: list[ClosedForm] = []
        self.numeric: dict[str, Any] = {}
        self.files: list[str] = []
        self.crossings: list = []        # Hopf crossings along view.vary (filled by the boundary section)
        self.symbolic = None

    def section(self, id: str, title: str, ref: str = "") -> Section:
        s = Section(id, title, ref)
        self.sections.append(s)
        return s

    def add_form(self, name, expr, meaning, source) -> ClosedForm:
        cf = ClosedForm(name, expr, meaning, source, _num(expr, self.all_values()))
        self.closed.append(cf)
        return cf

    def all_values(self) -> dict[str, float]:
        vals = dict(self.values)
        try:
            vals.update(self.model.alias_values(self.values))
        except Exception:   # an alias that cannot be evaluated at these values is just not listed
            pass
        return vals

    def figure_path(self, name: str) -> Path | None:
        if self.out is None:
            return None
        return self.out / f"{self.model.name.replace('-', '_')}_{name}.png"


def _guarded(ctx: _Ctx, id: str, title: str, ref: str, build: Callable[[Section], None]) -> Section:
    """Run one section builder; a failure becomes the section's status and a visible note."""
    sec = ctx.section(id, title, ref)
    t0 = time.time()
    try:
        build(sec)
    except Exception as exc:  # an analysis that fails at this point is reported, the report goes on
        sec.status = f"{type(exc).__name__}: {exc}"
        sec.note(f"This analysis failed at the report's parameters: {type(exc).__name__}: {exc}", "error")
    ctx.numeric.setdefault("section_runtime_s", {})[id] = round(time.time() - t0, 2)
    return sec


# ----------------------------------------------------------------------------------------------
# sections common to every model
def _model_section(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis.symbolic import model_equations
    m = ctx.model
    sec.p(m.description + ".")
    rows = [[n, m.states[n].unit, m.states[n].description] for n in m.state_names()]
    sec.table(["state", "unit", "meaning"], rows, caption=f"states of the default mode '{m.default_mode}'")
    for mode in m.modes.values():
        eqs = model_equations(m, mode.name)
        sec.p(f"Mode '{mode.name}'" + (f": {mode.description}" if mode.description else "")
              + (" (default; analysed below)." if mode.name == m.default_mode else "."))
        for e in eqs:
            if e.expr is None:
                sec.note(f"d{e.state}/dt: {e.note}", "info")
            else:
                sec.eq(e.lhs, e.expr, lhs_tex=e.lhs_tex, lhs_mathml=e.lhs_mathml, ref=_ref(mode.description))
        if mode.switching:
            sec.p("Switching functions (an event is a zero): " + ", ".join(mode.switching) + ".")
    if m.functionals:
        for f in m.functionals.values():
            sec.note(f"functional {f.name} [{f.unit}]: {f.description}")


def _ref(text: str) -> str:
    import re
    hits = re.findall(r"Eqs?\.?\s*\(?\d+[^)]*\)?", text or "")
    return hits[0] if hits else ""


def _parameter_section(ctx: _Ctx, sec: Section) -> None:
    m = ctx.model
    given = set(ctx.params)
    rows = []
    for p in m.parameters.values():
        rows.append([p.name, f"{ctx.values[p.name]:.6g}" + (" (given)" if p.name in given else ""), p.unit,
                     p.interval(), p.description, p.ref])
    alias_vals = ctx.all_values()
    for a in m.aliases.values():
        val = alias_vals.get(a.name)
        rows.append([a.name, ("—" if val is None else f"{val:.6g}") + (" (given)" if a.name in given else ""),
                     a.unit, a.as_parameter().interval(), f"{a.description} (alias: determines {a.determines})",
                     a.ref])
    sec.table(["name", "value", "unit", "allowed", "meaning", "paper"], rows)


def _ode_linear_section(ctx: _Ctx, sec: Section) -> None:
    """Equilibrium, Jacobian, characteristic polynomial, Routh–Hurwitz (symbolic, or numbers)."""
    from shimmy_fmu.analysis import linear_stability
    from shimmy_fmu.analysis.symbolic import MAX_SYMBOLIC_STATES, symbolic_stability_report
    sp = _sp()
    m = ctx.model
    lin = linear_stability(m, ctx.params)
    eq_txt = ", ".join(f"{k} = {v:.6g}" for k, v in lin.equilibrium.items())
    sec.p(f"Equilibrium (straight running): {eq_txt or 'the declared start state'}; at the report's "
          f"parameters it is {'asymptotically stable' if lin.stable else 'UNSTABLE'} "
          f"({lin.unstable_count} root(s) with positive real part; {lin.method}).")
    ctx.numeric["linear_stability"] = lin.to_dict()
    n = len(m.state_names())
    if n > MAX_SYMBOLIC_STATES:
        sec.note(f"{n} states: the characteristic polynomial of degree {n} is out of reach of symbolic "
                 f"elimination (limit {MAX_SYMBOLIC_STATES} states), so this section gives numbers: the "
                 f"rightmost eigenvalues of the exact (CasADi) Jacobian at the equilibrium.", "warn")
        ev = np.asarray(lin.eigenvalues)[:8]
        sec.table(["#", "Re λ [1/s]", "Im λ [rad/s]"],
                  [[i + 1, f"{z.real:.8g}", f"{z.imag:.8g}"] for i, z in enumerate(ev)],
                  caption="rightmost eigenvalues at the report's parameters")
        return
    r = symbolic_stability_report(m, {}, values=ctx.values)
    ctx.symbolic = r
    for b in r.branches:
        sec.note(f"Switch in the declaration ({b.where}): the condition {sp.sstr(b.condition)} "
                 f"{'holds' if b.holds else 'does not hold'} at the equilibrium with the report's parameters, "
                 f"so the linearisation is that of the {'first' if b.holds else 'second'} branch of the if_else. "
                 f"The other branch is not seen by the linear analysis.", "warn")
    A = r.jacobian
    X = [sp.Symbol(s) for s in r.states]
    sec.p("Linearisation ẋ = A x about the equilibrium, A = ∂f/∂x exact (all parameters symbolic; "
          "the declaration's CasADi expressions translated to SymPy):")
    sec.eq(sp.Symbol("A"), A)
    lam = sp.Symbol("lambda")
    poly = sum(c * lam ** (n - i) for i, c in enumerate(r.charpoly))
    sec.p("Characteristic polynomial det(λI − A) = Σ a_k λ^k:")
    sec.eq(sp.Function("P")(lam), poly)
    for i, c in enumerate(r.charpoly[1:], start=1):
        ctx.add_form(f"a_{n - i}", c, f"coefficient of lambda^{n - i} of det(lambda I - A) (a_{n} = 1)",
                     "declaration (CasADi Jacobian -> SymPy)")
    sec.p("Routh–Hurwitz: the equilibrium is asymptotically stable iff every a_k > 0 and every Hurwitz "
          "minor Δ_k > 0; the boundary where a complex pair crosses (Hopf) is Δ_{n−1} = 0.")
    if n >= 2:
        sec.eq(sp.Symbol(f"Delta_{n - 1}"), r.hurwitz[n - 2])
        ctx.add_form(f"Delta_{n - 1}", r.hurwitz[n - 2], "Hurwitz minor; its zero is the Hopf boundary",
                     "Routh-Hurwitz on the declaration's linearisation")
    del X


def _solve_section(ctx: _Ctx, sec: Section) -> None:
    """--solve NAME: the Hopf boundary Δ_{n-1} = 0 solved for NAME, the given parameters substituted."""
    from shimmy_fmu.analysis.symbolic import symbolic_stability_report
    sp = _sp()
    fixed = {k: v for k, v in ctx.params.items() if k in ctx.model.parameters and k != ctx.solve_for}
    r = symbolic_stability_report(ctx.model, fixed, solve_for=ctx.solve_for, values=ctx.values)
    sec.p(f"Δ_{len(r.charpoly) - 2} = 0 solved for {ctx.solve_for}"
          + (f" with {', '.join(f'{k} = {v:g}' for k, v in fixed.items())} substituted" if fixed else "")
          + " (positive solutions):")
    if not r.boundary:
        sec.note(f"no closed-form positive solution for {ctx.solve_for} (degree too high or none exists); "
                 f"the numeric boundary is in the chart and Hopf sections", "warn")
    for i, b in enumerate(r.boundary):
        sec.eq(sp.Symbol(f"{ctx.solve_for}_b"), b, label="--solve")
        ctx.add_form(f"{ctx.solve_for}_boundary_{i + 1}", b, f"{ctx.solve_for} on the Hopf boundary "
                     f"Delta_(n-1) = 0" + (f" with {fixed}" if fixed else ""), "--solve, Routh-Hurwitz")


def _view_axes(ctx: _Ctx) -> tuple[tuple, tuple]:
    v = ctx.view
    if v.x and v.y:
        return v.x, v.y
    names = [p for p in ctx.model.parameters.values() if p.name not in ctx.params][:2]
    if len(names) < 2:
        raise ParameterError("no two free parameters for a chart")

    def axis(p):
        d = ctx.values[p.name]
        lo, hi = (0.5 * d, 2.0 * d) if d > 0 else (max(p.min, 0.0) if math.isfinite(p.min) else -1.0, 1.0)
        return (p.name, lo, hi, 40)
    return axis(names[0]), axis(names[1])


def _chart_section(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.report.plots import plot_chart
    x, y = _view_axes(ctx)
    if ctx.quick:
        x, y = (*x[:3], min(x[3], 12)), (*y[:3], min(y[3], 12))
    params = {**ctx.view.chart_params, **ctx.params}
    for ax in (x, y):          # an axis replaces a given value of the same parameter
        params.pop(ax[0], None)
    opts = {"criticality": 0 if ctx.quick else 3} if ctx.model.kind == "dde" else {}
    chart = stability_chart(ctx.model, x, y, params, options=opts)
    d = chart.to_dict()
    ctx.numeric["chart"] = d
    fixed = ", ".join(f"{k} = {v:g}" for k, v in ctx.view.chart_params.items() if k not in ctx.params)
    sec.p(f"Number of characteristic roots with positive real part on a {x[3]} × {y[3]} grid of "
          f"{x[0]} ∈ [{x[1]:g}, {x[2]:g}] and {y[0]} ∈ [{y[1]:g}, {y[2]:g}]"
          + (f", with {fixed}" if fixed else "") + f"; method: {chart.method}.")
    counts = np.asarray(chart.unstable_count)
    sec.p(f"{int((counts == 0).sum())} of {counts.size} grid points are stable.")
    path = ctx.figure_path("chart")
    if path is not None:
        units = {n: p.unit for n, p in ctx.model.parameters.items()}
        units.update({n: a.unit for n, a in ctx.model.aliases.items()})
        plot_chart(chart, path, units=units, title=ctx.view.chart_title or f"{ctx.model.name}: stability chart")
        ctx.files.append(path.name)
        sec.figure(path.name, f"Stability chart{' (' + ctx.view.chart_ref + ')' if ctx.view.chart_ref else ''}: "
                   f"white = stable, shades = number of unstable roots"
                   + ("; upper panel: frequency ω/α along the boundaries, dashed = subcritical Hopf"
                      if any("omega_over_alpha" in c for c in chart.curves) else "") + ".")
    else:
        sec.note("figures are written only with --out DIR", "info")
    if chart.status != "ok":
        sec.note(chart.status, "warn")


def _vary(ctx: _Ctx) -> tuple[str, float, float]:
    v = ctx.view
    if v.vary and v.vary_range:
        return v.vary, v.vary_range[0], v.vary_range[1]
    name = _view_axes(ctx)[1]
    return name[0], name[1], name[2]


def _hopf_section(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis import hopf_normal_form, stability_boundaries
    vary, lo, hi = _vary(ctx)
    params = {k: v for k, v in ctx.params.items() if k != vary}
    bnd = stability_boundaries(ctx.model, vary, lo, hi, params)
    ctx.numeric["boundary"] = bnd.to_dict()
    sec.p(f"Stability crossings of {vary} ∈ [{lo:g}, {hi:g}] at the report's other parameters "
          f"({bnd.method}); at each Hopf crossing the first Lyapunov coefficient l1 of the cubic normal form.")
    rows, hopfs = [], []
    eq17 = "delay-tyre-eq17" in model_names() and ctx.model.name == "delay-tyre"
    limit = 2 if ctx.quick else MAX_HOPF_ROWS
    for c in bnd.crossings[:limit]:
        if c.kind != "hopf":
            rows.append([f"{c.value:.8g}", "0 (real root)", "—", "—", c.direction, "—", "—"])
            continue
        try:
            h = hopf_normal_form(ctx.model, vary, c.value, params)
        except Exception as exc:  # one failing point is shown as such
            rows.append([f"{c.value:.8g}", f"{c.omega:.6g}", "failed", str(exc)[:80], c.direction, "", ""])
            continue
        hopfs.append(h.to_dict())
        law = ("—" if h.cycle_side == "undetermined" else
               f"A({h.amplitude_of}) ≈ {h.amplitude_coefficient:.4g}·√|{vary} − {h.value:.6g}|, {h.cycle_side}")
        w_a = h.extra.get("omega_over_alpha")
        row = [f"{h.value:.8g}", f"{h.omega:.6g}" + (f" (ω/α = {w_a:.5g})" if w_a else ""), f"{h.l1:.4g}",
               h.criticality, c.direction, law, "ok" if h.status == "ok" else h.status]
        if eq17:
            try:
                h17 = hopf_normal_form(get_model("delay-tyre-eq17"), vary, c.value, params)
                row.append(f"{h17.l1:.4g} ({h17.criticality})")
            except Exception as exc:  # shown, not hidden
                row.append(f"failed: {exc}"[:60])
        rows.append(row)
        ctx.crossings.append(h)
    heads = [vary, "ω", "l1", "criticality", f"as {vary} grows", "amplitude law (cycle side)", "status"]
    if eq17:
        heads.append("l1, fixed window Eq. (17) (delay-tyre-eq17)")
    if len(bnd.crossings) > limit:
        sec.note(f"{len(bnd.crossings)} crossings; the first {limit} are analysed", "info")
    if rows:
        sec.table(heads, rows, caption="Hopf points (ω in rad/s of the model's time unit)")
    else:
        sec.note(f"no stability crossing of {vary} in [{lo:g}, {hi:g}]", "info")
    if hopfs:
        sec.p(f"Normalisation: {hopfs[0]['normalisation']}")
    ctx.numeric["hopf"] = hopfs


def _orbit_section(ctx: _Ctx, sec: Section) -> None:
    if ctx.model.kind != "ode":
        sec.note(f"Model {ctx.model.name} is of kind {ctx.model.kind}: its periodic orbits are continued through "
                 f"its spectral (method-of-lines) ODE, refined in the number of Chebyshev points until period and "
                 f"amplitude settle (shimmy_fmu.analysis.dde_orbits.delay_orbit_branch; several minutes, so not "
                 f"part of this report: python examples/delay_tyre_orbits.py).", "info")
        ctx.numeric["orbits"] = None
        return
    if not ctx.crossings:
        sec.note("no Hopf point to start from (see the Hopf section)", "info")
        return
    from shimmy_fmu.analysis.orbits import continue_orbits
    h = ctx.crossings[0]
    vary = h.parameter
    opts = dict(ctx.model.extras.get("orbit_options", {}))
    opts.setdefault("max_points", ctx.view.orbit_points)
    opts["max_points"] = min(opts["max_points"], 3 if ctx.quick else ctx.view.orbit_points)
    params = {k: v for k, v in ctx.params.items() if k != vary}
    br = continue_orbits(ctx.model, vary, h.value, None, params, options=opts)
    d = br.to_dict()
    ctx.numeric["orbits"] = {k: d[k] for k in d if k != "orbits"} | {
        "amplitudes": list(map(float, br.amplitudes())), "periods": list(map(float, br.periods()))}
    sec.p(f"Branch of periodic orbits from the Hopf point {vary} = {h.value:.6g} (collocation, pseudo-arclength "
          f"continuation, Floquet multipliers): {len(d['orbits'])} orbits; {d['status']}")
    path = ctx.figure_path("orbits")
    if path is not None and len(d["orbits"]):
        from shimmy_fmu.report.orbit_plots import plot_orbit_branch
        plot_orbit_branch(br, path, title=f"{ctx.model.name}: periodic orbits from the Hopf point")
        ctx.files.append(path.name)
        sec.figure(path.name, "Amplitude of the periodic orbits against the continuation parameter "
                   "(solid: stable, dashed: unstable; markers: folds, period doublings, limits).")


def _codim2_section(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis import codim2_points
    x, y = _view_axes(ctx)
    pts = codim2_points(ctx.model, x[:3], y[:3], {k: v for k, v in ctx.params.items() if k not in (x[0], y[0])})
    ctx.numeric["codim2"] = [p.to_dict() for p in pts]
    sec.p(f"Double-Hopf points (two boundary curves cross: two pairs of roots on the imaginary axis) in "
          f"{x[0]} ∈ [{x[1]:g}, {x[2]:g}], {y[0]} ∈ [{y[1]:g}, {y[2]:g}], Newton-refined.")
    check = ctx.numeric.get("_codim2_check")
    rows = []
    for p in pts:
        row = [f"{p.values[x[0]]:.6g}", f"{p.values[y[0]]:.6g}", f"{p.omega1:.6g}", f"{p.omega2:.6g}",
               f"{p.extra.get('omega1_over_alpha', float('nan')):.5g}",
               f"{p.extra.get('omega2_over_alpha', float('nan')):.5g}"]
        if check:
            row.append(check(p))
        rows.append(row)
    heads = [x[0], y[0], "ω1", "ω2", "ω1/α", "ω2/α"] + (["closed-form check"] if check else [])
    if rows:
        sec.table(heads, rows)
    else:
        sec.note("no double-Hopf point in the window", "info")


def _simulation_section(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis.simulate import simulate
    if not ctx.crossings:
        sec.note("no Hopf boundary to straddle (see the Hopf section)", "info")
        return
    h = ctx.crossings[0]
    vary, mu = h.parameter, h.value
    span = 2 * math.pi / max(h.omega, 1e-9)
    t_end = ctx.view.t_sim or 20 * span
    if ctx.model.kind == "dde":      # the DDE's ω is in units of 1/T
        t_end = ctx.view.t_sim or 15 * span * ctx.values.get("a", 1.0) * 2 / ctx.values.get("v", 1.0)
    if ctx.quick:
        t_end *= 0.2
    states = ctx.model.state_names()
    first = "psi" if "psi" in states else states[0]
    delta = 0.05 * abs(mu) if mu != 0 else 0.05
    runs = []
    for side, val in (("below", mu - delta), ("above", mu + delta)):
        params = {k: v for k, v in ctx.params.items() if k != vary}
        params[vary] = val
        r = simulate(ctx.model, params, init={first: 0.01}, t_end=t_end)
        y = np.asarray(r.states[first])
        runs.append((side, val, np.asarray(r.t), y, r.status))
    rows = []
    for side, val, t, y, status in runs:
        n4 = max(len(y) // 4, 1)    # skip the first quarter: the start excites fast decaying modes too
        a0, a1 = float(np.max(np.abs(y[n4:2 * n4]))), float(np.max(np.abs(y[-n4:])))
        trend = "grows" if a1 > 1.2 * a0 else "decays" if a1 < 0.8 * a0 else "stays"
        rows.append([f"{vary} = {val:.6g} ({side})", f"{a0:.3g}", f"{a1:.3g}", trend, status])
    sec.p(f"Simulation of the nonlinear model from {first}(0) = 0.01 for {t_end:.3g} s at {vary} = "
          f"{mu:.6g} ∓ 5 % (the first Hopf boundary of the table).")
    sec.table(["point", f"max |{first}|, second quarter", f"max |{first}|, last quarter", "amplitude", "status"],
              rows)
    ctx.numeric["simulation"] = [{"vary": vary, "value": val, "side": side, "t_end": t_end,
                                  "max_second_quarter": float(r[1]), "max_last_quarter": float(r[2])}
                                 for (side, val, *_), r in zip(runs, [(0, float(x[1]), float(x[2])) for x in rows])]
    path = ctx.figure_path("simulation")
    if path is not None:
        from shimmy_fmu.report.plots import plot_time_series
        plot_time_series([(f"{vary} = {val:.5g} ({side})", t, y) for side, val, t, y, _ in runs], path,
                         ylabel=f"{first} [{ctx.model.states[first].unit}]",
                         title=f"{ctx.model.name}: on each side of the boundary {vary} = {mu:.5g}")
        ctx.files.append(path.name)
        sec.figure(path.name, f"{first}(t) on each side of the stability boundary.")


# ----------------------------------------------------------------------------------------------
# model-specific closed forms (the paper's results), each checked by tests against other methods
def _rigid_closed_forms(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis.symbolic import symbolic_stability_report
    sp = _sp()
    m = ctx.model
    r0 = symbolic_stability_report(m, {"d_p": 0, "d_psi": 0}, solve_for="l", values=ctx.values)
    S = r0.symbols
    l_cr = r0.boundary[0]
    sec.p("Without damping (d_p = d_ψ = 0) the Hopf boundary Δ₂ = 0 solved for the caster length:")
    sec.eq(sp.Symbol("l_cr"), l_cr, ref="Eq. (3)")
    ctx.add_form("l_cr", l_cr, "critical caster length of the undamped rigid wheel; stable iff l > l_cr "
                 "(independent of v and s)", "Eq. (3)")
    a1 = r0.charpoly[2]
    w2 = sp.simplify(a1.subs(S["l"], l_cr))
    sec.p("On the boundary the roots ±iω have ω² = a₁ (monic cubic with a₂a₁ = a₀):")
    sec.eq(sp.Symbol("omega_cr"), sp.sqrt(w2), ref="Eq. (3)")
    ctx.add_form("omega_cr", sp.sqrt(w2), "shimmy frequency [rad/s] at l = l_cr, undamped", "Eq. (3), Routh-Hurwitz")
    r1 = symbolic_stability_report(m, {"d_p": 0}, solve_for="l", values=ctx.values)
    if r1.boundary:
        sec.p("With torsional damping d_ψ only, the boundary depends on the speed v (Fig. 2):")
        sec.eq(sp.Symbol("l_b"), r1.boundary[0], ref="Fig. 2")
        ctx.add_form("l_boundary_torsional_damping", r1.boundary[0],
                     "caster length on the Hopf boundary with torsional damping d_psi (d_p = 0)", "Fig. 2")


def _creep_closed_forms(ctx: _Ctx, sec: Section) -> None:
    from shimmy_fmu.analysis.symbolic import saturation_threshold, symbolic_stability_report
    sp = _sp()
    m = ctx.model
    q_sl = saturation_threshold(m, "q0_sl")
    if q_sl is not None:
        sec.p("The creep force saturates (full sliding of the contact line) at |q₀| = q₀ₛₗ; the law is continuous "
              "but has a kink there, and a q₀|q₀| term at q₀ = 0 (partial sliding) that is not twice "
              "differentiable. At the equilibrium q₀ = 0 < q₀ₛₗ: the linearisation below is that of the partial-"
              "sliding branch and is exact; the saturation acts only on large cycles.")
        sec.eq(sp.Symbol("q0_sl"), q_sl, ref="Eq. (6)")
        ctx.add_form("q0_sl", q_sl, "leading-edge deflection [m] at which the whole contact slides (saturation)",
                     "Eq. (6) (derived in the model's docstring)")
    r0 = symbolic_stability_report(m, {"kappa": 0}, solve_for="l", values=ctx.values)
    S = r0.symbols
    l_cr = r0.boundary[0]
    sec.p("Without contact damping (κ = 0) the Hopf boundary solved for l:")
    sec.eq(sp.Symbol("l_cr"), l_cr, ref="Eq. (10)")
    ctx.add_form("l_cr", l_cr, "critical caster length of the creep-force tyre without damping; stable iff l > l_cr",
                 "Eq. (10)")
    w2 = sp.factor(sp.simplify(r0.charpoly[2].subs(S["l"], l_cr)))
    sec.eq(sp.Symbol("omega_cr"), sp.sqrt(w2), ref="Eq. (10)")
    ctx.add_form("omega_cr", sp.sqrt(w2), "shimmy frequency [rad/s] at l = l_cr, kappa = 0", "Eq. (10), Routh-Hurwitz")
    r = ctx.symbolic or symbolic_stability_report(m, {}, values=ctx.values)
    v = r.symbols["v"]
    num = sp.numer(sp.together(r.hurwitz[1]))
    poly = sp.Poly(sp.expand(num), v)
    coeffs = poly.all_coeffs()
    while coeffs and coeffs[-1] == 0:           # Δ₂ ∝ v (A v² + B v + C): drop the factor v
        coeffs = coeffs[:-1]
    if len(coeffs) == 3:
        Aq, Bq, Cq = (sp.factor(c) for c in coeffs)
        g = sp.gcd_list([Aq, Bq, Cq])
        Aq, Bq, Cq = (sp.factor(sp.cancel(c / g)) for c in (Aq, Bq, Cq))
        sec.p("With contact damping κ > 0 the Hopf condition Δ₂ = 0 is a quadratic in the speed, A v² + B v + C = 0 "
              "(positive factors removed): the wheel is unstable for v₁ < v < v₂ when the roots are real and "
              "positive (Sec. 4, κ > 0 in Fig. 2), stable at every speed otherwise.")
        for name, c in (("A", Aq), ("B", Bq), ("C", Cq)):
            sec.eq(sp.Symbol(f"{name}_v"), c, label="speed band")
            ctx.add_form(f"v_band_{name}", c, f"coefficient {name} of A v^2 + B v + C = 0 (Hopf boundary in v)",
                         "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        disc = sp.sqrt(Bq**2 - 4 * Aq * Cq)
        v1, v2 = (-Bq - disc) / (2 * Aq), (-Bq + disc) / (2 * Aq)
        sec.eq(sp.Symbol("v_1"), (-sp.Symbol("B_v") - sp.sqrt(sp.Symbol("B_v")**2 - 4 * sp.Symbol("A_v")
                                   * sp.Symbol("C_v"))) / (2 * sp.Symbol("A_v")), label="speed band")
        sec.eq(sp.Symbol("v_2"), (-sp.Symbol("B_v") + sp.sqrt(sp.Symbol("B_v")**2 - 4 * sp.Symbol("A_v")
                                   * sp.Symbol("C_v"))) / (2 * sp.Symbol("A_v")), label="speed band")
        ctx.add_form("v_1", v1, "lower speed of the unstable band (Hopf boundary), real only if B^2 > 4AC",
                     "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        ctx.add_form("v_2", v2, "upper speed of the unstable band (Hopf boundary), real only if B^2 > 4AC",
                     "Routh-Hurwitz, Sec. 4 (kappa > 0)")
        vv = [ctx.closed[-2].value, ctx.closed[-1].value]
        if all(x is not None for x in vv):
            sec.p(f"At the report's parameters: v₁ = {vv[0]:.6g} m/s, v₂ = {vv[1]:.6g} m/s.")
        else:
            sec.p("At the report's parameters the band formulas give no real positive v₁ < v₂ (B² < 4AC, B > 0, or "
                  "κ = 0, where A = 0 and Eq. (10) decides at every speed).")
        kap_c = ctx.view.chart_params.get("kappa")
        if kap_c and "kappa" not in ctx.params:   # the chart's damping, for comparison with the chart
            at = {**ctx.all_values(), "kappa": kap_c}
            v12 = [_num(v1, at), _num(v2, at)]
            sec.p(f"With the chart's κ = {kap_c:g} N s/m² (other parameters as reported): " + (
                f"v₁ = {v12[0]:.6g} m/s, v₂ = {v12[1]:.6g} m/s." if all(x is not None and x > 0 for x in v12)
                else "no unstable speed band at this caster length."))
    caveat = m.extras.get("hopf_caveat")
    txt = caveat({**ctx.values, "kappa": max(ctx.values.get("kappa", 0.0), 1.0)}) if caveat else None
    if txt:
        sec.note("Hopf caveat of the declaration (κ > 0): " + txt, "warn")


def _delay_sections(ctx: _Ctx) -> None:
    """Characteristic function from the declaration, D-subdivision in closed form, criterion (20)."""
    from shimmy_fmu.analysis.symbolic import delay_tyre_characteristic
    sp = _sp()
    try:
        dc = delay_tyre_characteristic(ctx.model, ctx.values)
    except Exception as exc:  # the symbolic derivation failed: say so, the numeric sections go on
        err = exc

        def fail(sec: Section) -> None:
            raise err
        _guarded(ctx, "linearisation", "Linearisation and characteristic function", "Eqs. (11)–(17)", fail)
        return
    S = dc.symbols

    def lin(sec: Section) -> None:
        sec.p("Linearising the travelling-wave geometry (14)–(15) of the declaration (extras['geometry'], "
              "translated to SymPy): ψ ↦ εψ, first order in ε gives l − x = s + (l − a), i.e. s = vτ = a − x, and")
        sec.eq(sp.Symbol("q_1"), dc.q_linear, ref="Eq. (15), linearised")
        sec.p("Inserting ψ(t) = e^{λt} (so ψ(t − τ) = e^{−λ(a − x)/v}) into the torque M_contact = −c∫(l − x) q dx "
              "(Eq. 11) and the declared equation of motion for Ω gives the characteristic function in physical "
              "units:")
        sec.eq(sp.Function("D_phys")(S["lam"]), dc.D_phys, ref="Eqs. (11)–(15)")
        sec.p("With λ = Λ/T, T = 2a/v, α² = 2ac(l² + a²/3)/I_A, V = 1/(αT), L = l/a, κ = dα/c and division by α², "
              "only Λ, L, V, κ remain (the paper's D(λ) after Eq. 17; κ is our Kelvin–Voigt tread damping):")
        sec.eq(sp.Function("D")(S["Lambda"]), dc.D, ref="D(λ), Sec. 5")
        ctx.add_form("D", dc.D, "characteristic function of the linearised delay tyre, dimensionless (time t/T)",
                     "Sec. 5 (after Eq. 17), derived from the declaration's geometry (14)-(15) and torque (11)")
        sec.p(f"Check against the declaration's linear DDE (extras['linear_dde']) at the report's parameters: "
              f"max |ΔD| = {dc.check:.2e} on 5 test values of Λ.")
        ctx.numeric["characteristic_check"] = dc.check
        sec.note("Window: the linearisation of the exact moving contact window (Eq. 14: the tip laid τ ago sits at "
                 "l − x = vτ cos ψ + (l − a) cos(ψ − ψ(t − τ))) is the fixed window τ = (a − x)/v, θ ∈ [−1, 0]. "
                 "So everything linear in this report — D(Λ), the chart, L(ω), V(ω), double-Hopf points — holds for "
                 "both the exact moving window and the paper's fixed-window Eq. (17).", "info")

    def bounds(sec: Section) -> None:
        sec.p("D-subdivision (κ = 0): on λ = iω the imaginary part of D vanishes for L = 1 (k(L) = 0) or for the "
              "caster length L(ω); the real part then gives V(ω). SymPy solves Im D(iω) = 0 for L:")
        sec.eq(sp.Symbol("L"), sp.Integer(1), ref="Eq. (10) with σ = 0", label="boundary L = 1 (ω = 1/V)")
        sec.eq(sp.Function("L")(S["omega"]), dc.L_of_omega, ref="Fig. 5")
        sec.eq(sp.Function("V")(S["omega"]), dc.V_of_omega, ref="Fig. 5")
        ctx.add_form("L_of_omega", dc.L_of_omega, "D-subdivision curve: caster length L at frequency omega "
                     "(omega in units of 1/T; kappa = 0)", "Fig. 5, from Im D(i omega) = 0")
        ctx.add_form("V_of_omega", dc.V_of_omega, "D-subdivision curve: speed V at frequency omega (real where "
                     "V^2 > 0; kappa = 0)", "Fig. 5, from Re D(i omega) = 0")
        ctx.add_form("V2_of_omega", dc.V2_of_omega, "V(omega)^2 from Re D(i omega) = 0 at L = L(omega)", "Fig. 5")
        ctx.add_form("L_boundary", sp.Integer(1) + 0 * S["V"], "the boundary L = 1 (l = a) for every V, with "
                     "omega = 1/V", "Sec. 5, Eq. (10) with sigma = 0")
        sec.p(f"The derived L(ω) agrees with the paper's printed 1 + 2(ω cos ω − sin ω)/(ω(1 − cos ω)): "
              f"SymPy simplifies the difference to {dc.paper_difference}.")
        sec.p("L(ω) has poles at ω = 2jπ; there V(ω) → 1/(2jπ): the lobes of the chart approach the speeds")
        j = sp.Symbol("j", positive=True, integer=True)
        sec.eq(sp.Symbol("V_j"), 1 / (2 * sp.pi * j), ref="Sec. 5, after Eq. (20)", label="asymptotes, L → ∞")
        ctx.add_form("V_asymptote", 1 / (2 * sp.pi * j), "speeds V_j (j = 1, 2, ...) that the stability lobes "
                     "approach as L -> infinity", "Sec. 5, after Eq. (20)")
        sec.p("Limits computed by SymPy: " + ", ".join(f"V(ω → {2 * k}π) = {sp.sstr(v)}" for k, v in dc.limits) + ".")
        sec.p("As L → ∞ the characteristic function tends to")
        sec.eq(sp.Function("D_inf")(S["Lambda"]), dc.D_inf, ref="Eq. (19)")
        sec.p("which is V² times that of ẍ + c₀x = c₁∫₋₁⁰ x(t + θ)dθ (Eq. 19) with c₀ = c₁ = 1/V². Stépán's "
              "criterion (Eq. 20): the zero solution of (19) is asymptotically stable iff")
        c0, c1 = sp.symbols("c_0 c_1", real=True)
        crit = sp.And(sp.StrictLessThan(0, c1), sp.StrictLessThan(c1, c0), sp.Ne(c0, 4 * j**2 * sp.pi**2))
        sec.eq(sp.Symbol("stable"), crit, rel="⇔", ref="Eq. (20)")
        ctx.add_form("criterion_20", crit, "Stepan's criterion for x'' + c0 x = c1 int_{-1}^0 x(t+theta) dtheta: "
                     "stable iff this holds for every j = 1, 2, ...", "Eq. (20)")
        sec.p("At L = ∞, c₁ = c₀ violates the first condition (a root λ = 0: the lateral position of a wheel on an "
              "infinitely long caster is neutral) and c₀ = 4j²π² gives the critical speeds V = 1/(2jπ).")
        w1, w2 = sp.symbols("omega_1 omega_2", positive=True)
        sec.p("Double-Hopf points are where two D-subdivision curves cross: two frequencies at one (V, L),")
        sec.eq(dc.L_of_omega.subs(S["omega"], w1), dc.L_of_omega.subs(S["omega"], w2), label="double Hopf")
        sec.eq(dc.V2_of_omega.subs(S["omega"], w1), dc.V2_of_omega.subs(S["omega"], w2), label="double Hopf")

        import sympy
        Lf = sympy.lambdify(S["omega"], dc.L_of_omega, "numpy")
        V2f = sympy.lambdify(S["omega"], dc.V2_of_omega, "numpy")

        def check(p) -> str:   # the defining system at the numeric double-Hopf point (second method)
            o1, o2 = p.omega1, p.omega2
            return (f"|L(ω1) − L(ω2)| = {abs(Lf(o1) - Lf(o2)):.1e}, "
                    f"|V(ω1) − V| = {abs(math.sqrt(max(V2f(o1), 0)) - p.values.get('V', math.nan)):.1e}")
        ctx.numeric["_codim2_check"] = check

    _guarded(ctx, "linearisation", "Linearisation and characteristic function", "Eqs. (11)–(17), D(λ)", lin)
    _guarded(ctx, "boundaries", "Stability boundaries in closed form", "Fig. 5, Eqs. (19)–(20)", bounds)


def _delay_window_note(ctx: _Ctx, sec: Section) -> None:
    eq17 = "delay-tyre-eq17" in model_names()
    sec.note("Which window each result is for: the characteristic function, the chart, the D-subdivision curves and "
             "the double-Hopf points are linear results, identical for the exact moving contact window (Eqs. 14–16) "
             "and the fixed window of Eq. (17). The Hopf coefficients l1 are those of the model's cubic truncation "
             "derived from the exact moving window (extras['nonlinear_dde']; the paper's f, g of Eq. 17 are garbled "
             "in our copy)"
             + ("; the column 'fixed window Eq. (17)' gives the l1 of model delay-tyre-eq17 at the same points. "
                if eq17 else "; the fixed-window model delay-tyre-eq17 is not installed, so no fixed-window l1 is "
                             "shown. ")
             + "The simulations use the exact contact-line memory (moving window).", "info")


#: Hopf points analysed per report (the first crossings of the varied parameter)
MAX_HOPF_ROWS = 5

#: per-model presentation; models without an entry get the generic treatment
VIEWS: dict[str, View] = {
    "rigid-wheel": View(x=("v", 0.1, 10.0, 60), y=("l", 0.01, 0.3, 60), chart_params={"d_psi": 0.1},
                        chart_title="rigid-wheel: straight rolling, d_psi = 0.1 N m s/rad", chart_ref="Fig. 2",
                        vary="l", vary_range=(0.01, 0.5), closed_forms=_rigid_closed_forms, t_sim=15.0),
    "creep-tyre": View(x=("v", 0.1, 15.0, 60), y=("l", 0.05, 0.3, 60), chart_params={"kappa": 200.0},
                       chart_title="creep-tyre: straight rolling, kappa = 200 N s/m2", chart_ref="Sec. 4, Fig. 2",
                       vary="l", vary_range=(0.05, 0.5), closed_forms=_creep_closed_forms, t_sim=0.5,
                       orbit_points=15),
    "delay-tyre": View(x=("V", 0.02, 1.0, 60), y=("L", 0.0, 10.0, 60), chart_title="delay-tyre: stability chart "
                       "and vibration frequencies", chart_ref="Fig. 5", vary="L", vary_range=(0.0, 10.0)),
    "delay-tyre-mol": View(x=("V", 0.05, 1.0, 16), y=("L", 0.0, 6.0, 16), chart_title="delay-tyre-mol: stability "
                           "chart (eigenvalues of the method-of-lines ODE)", chart_ref="Fig. 5", vary="L",
                           vary_range=(0.5, 6.0), t_sim=1.0, orbit_points=0),
}
VIEWS["delay-tyre-eq17"] = VIEWS["delay-tyre"]


def _versions() -> dict[str, str]:
    from importlib import metadata
    out = {"python": platform.python_version()}
    for pkg in ("shimmy-fmu", "casadi", "sympy", "numpy", "scipy", "matplotlib"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def stability_report(model: Model | str, params: Mapping[str, float] | None = None, *,
                     solve_for: str | None = None, out: str | Path | None = None,
                     command: str | None = None, view: View | None = None, quick: bool = False) -> StabilityReport:
    """Build the stability report of a model (see the module doc).

    Args:
        model: a registered name or any :class:`Model` (user declarations get the generic treatment).
        params: parameter values (physical or aliases); the others take their defaults.
        solve_for: a parameter to solve the Hopf boundary for in closed form (ODE models).
        out: folder for the figures (PNG); without it no figure is drawn.
        command: the command line to print in the footer.
        view: override the presentation (chart window, continuation parameter).
        quick: coarse chart, two Hopf points, three orbits, short simulations (tests, ``demo --quick``);
            the closed forms are the same.

    Returns:
        The :class:`StabilityReport`; write it with :func:`write_report`.

    Raises:
        UnknownModelError, ParameterError: bad model, parameter or value (before any work is done).
    """
    t0 = time.time()
    m = get_model(model) if isinstance(model, str) else model
    params = dict(params or {})
    m.resolve(params)          # validates names and bounds: ParameterError before any work
    if solve_for is not None and solve_for not in m.parameters:
        raise ParameterError(f"--solve '{solve_for}' is not a parameter of model {m.name} "
                             f"(parameters: {', '.join(m.parameters)})")
    if solve_for is not None and m.kind != "ode":
        raise ParameterError(f"--solve is for ODE models (Routh-Hurwitz); model {m.name} is of kind {m.kind}: "
                             f"its boundaries are given in closed form as L(omega), V(omega)")
    outp = Path(out) if out is not None else None
    if outp is not None:
        outp.mkdir(parents=True, exist_ok=True)
    ctx = _Ctx(m, params, outp, view or VIEWS.get(m.name, View()), solve_for, quick)
    _guarded(ctx, "model", "Model and equations of motion", _ref(m.description), lambda s: _model_section(ctx, s))
    _guarded(ctx, "parameters", "Parameters", "", lambda s: _parameter_section(ctx, s))
    if m.kind == "ode":
        _guarded(ctx, "linearisation", "Equilibrium and linearisation", "", lambda s: _ode_linear_section(ctx, s))
        if ctx.view.closed_forms is not None:
            _guarded(ctx, "closed-forms", "Stability conditions in closed form", "",
                     lambda s: ctx.view.closed_forms(ctx, s))
        if solve_for:
            _guarded(ctx, "solve", f"Boundary solved for {solve_for}", "--solve", lambda s: _solve_section(ctx, s))
    elif m.kind == "dde" and "geometry" in m.extras:
        _delay_sections(ctx)
    else:
        sec = ctx.section("linearisation", "Linearisation")
        sec.note(f"model kind '{m.kind}' without a contact geometry: no symbolic characteristic function; "
                 f"the numeric sections follow", "warn")
    if m.kind == "dde":
        _guarded(ctx, "window", "Contact window of each result", "Eqs. (14)–(17)",
                 lambda s: _delay_window_note(ctx, s))
    _guarded(ctx, "chart", "Stability chart with frequencies", ctx.view.chart_ref, lambda s: _chart_section(ctx, s))
    _guarded(ctx, "hopf", "Hopf points and criticality", "Sec. 3–5", lambda s: _hopf_section(ctx, s))
    if ctx.view.orbit_points > 0 or m.kind != "ode":
        _guarded(ctx, "orbits", "Periodic orbits", "Fig. 2", lambda s: _orbit_section(ctx, s))
    else:
        sec = ctx.section("orbits", "Periodic orbits")
        sec.note(f"not computed for {m.name} in the report (continuation of a {len(m.state_names())}-state ODE takes "
                 f"longer than a report should): run 'shimmy-fmu orbits {m.name} ...'", "info")
    if m.kind == "dde":
        _guarded(ctx, "codim2", "Double-Hopf points", "Fig. 5, point P (Eq. 18)", lambda s: _codim2_section(ctx, s))
    else:
        sec = ctx.section("codim2", "Double-Hopf points")
        sec.note("codimension-two points are computed for DDE models (codim2_points); for this ODE model "
                 "see the Hurwitz minors above (a double Hopf needs two pairs on the axis)", "info")
        ctx.numeric["codim2"] = None
    _guarded(ctx, "simulation", "Simulation on each side of a boundary", "", lambda s: _simulation_section(ctx, s))
    ctx.numeric.pop("_codim2_check", None)
    title = f"Stability report: {m.name}"
    return StabilityReport(m.name, title, m.description, ctx.sections, ctx.closed, ctx.numeric,
                           {k: float(v) for k, v in ctx.all_values().items()},
                           command or f"shimmy-fmu report {m.name}", _versions(), time.time() - t0, ctx.files)


# ----------------------------------------------------------------------------------------------
def to_markdown(rep: StabilityReport) -> str:
    """The Markdown twin of the HTML page (formulas as LaTeX between $$)."""
    sp = _sp()
    lines = [f"# {rep.title}", "", rep.description + ".", ""]
    lines += ["Contents: " + ", ".join(f"[{s.title}](#{s.id})" for s in rep.sections), ""]
    for s in rep.sections:
        lines += [f'<a id="{s.id}"></a>', "", f"## {s.title}" + (f" ({s.ref})" if s.ref else ""), ""]
        for b in s.blocks:
            d = b.data
            if b.kind == "p":
                lines += [d["text"], ""]
            elif b.kind == "note":
                tag = {"warn": "Note", "error": "Failed", "info": "Info"}[d["level"]]
                lines += [f"> **{tag}:** {d['text']}", ""]
            elif b.kind == "eq":
                lhs = d["lhs_tex"] or sp.latex(d["lhs"])
                rel = {"=": "=", "⇔": r"\iff"}.get(d["rel"], d["rel"])
                tag = " ".join(x for x in (d["label"], d["ref"]) if x)
                lines += ["$$", f"{lhs} {rel} {sp.latex(d['rhs'])}" + (rf"\qquad\text{{({tag})}}" if tag else ""),
                          "$$", ""]
            elif b.kind == "table":
                if d["caption"]:
                    lines += [f"*{d['caption']}*", ""]
                lines += ["| " + " | ".join(str(h).replace("|", "\\|") for h in d["headers"]) + " |",
                          "|" + "---|" * len(d["headers"])]
                lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in d["rows"]]
                lines += [""]
            elif b.kind == "figure":
                lines += [f"![{d['caption']}]({d['path']})", "", f"*{d['caption']}*", ""]
    lines += ["## Reproducibility", "", f"Command: `{rep.command}`", "",
              "Parameters: " + ", ".join(f"{k} = {v:.8g}" for k, v in rep.parameters.items()), "",
              "Versions: " + ", ".join(f"{k} {v}" for k, v in rep.versions.items()), "",
              f"Computed in {rep.runtime_s:.1f} s.", ""]
    return "\n".join(lines)


def write_report(rep: StabilityReport, out: str | Path) -> list[Path]:
    """Write ``index.html``, ``report.md`` and ``report.json`` into ``out`` (figures are already there).

    Returns:
        The paths written, figures included."""
    from .html import to_html
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / f for f in rep.files]
    (out / "report.md").write_text(to_markdown(rep))
    (out / "report.json").write_text(json.dumps(rep.to_dict(), indent=1))
    (out / "index.html").write_text(to_html(rep))
    return files + [out / "report.md", out / "report.json", out / "index.html"]


def run_report_command(args, model: Model, params: Mapping[str, float], emit) -> int:
    """``shimmy-fmu report``: validate, build, write (``--out DIR``) or print the Markdown."""
    import shlex
    import sys
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise ParameterError(f"--out '{out}' exists and is not a folder; give a folder for index.html")
        try:
            out.mkdir(parents=True, exist_ok=True)
            probe = out / ".write-test"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            raise ParameterError(f"--out '{out}' is not writable ({exc.strerror}); give a folder you can write") \
                from None
    cmd = "shimmy-fmu " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["report"] else \
        f"shimmy-fmu report {model.name}" + "".join(f" -p {k}={v:g}" for k, v in params.items()) \
        + (f" --solve {args.solve}" if args.solve else "") + (f" --out {out}" if out else "")
    rep = stability_report(model, params, solve_for=args.solve, out=out, command=cmd)
    if out is not None:
        files = write_report(rep, out)
        emit(args, {"out": str(out), "files": [str(f) for f in files], "runtime_s": rep.runtime_s},
             f"wrote {out / 'index.html'} (+ report.md, report.json, {len(rep.files)} figures) in "
             f"{rep.runtime_s:.1f} s")
    else:
        emit(args, rep.to_dict(), to_markdown(rep))
    return 0


#: the models whose reports ``shimmy-fmu demo`` writes (into out/reports/<model>/)
DEMO_MODELS = ("rigid-wheel", "creep-tyre", "delay-tyre")


def demo_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """``shimmy-fmu demo``: the stability report of each of :data:`DEMO_MODELS` into ``out/reports/<model>/``."""
    files: list[Path] = []
    for name in DEMO_MODELS:
        d = Path(out) / "reports" / name
        rep = stability_report(name, out=d, quick=quick, command=f"shimmy-fmu report {name} --out {d}")
        files += write_report(rep, d)
        failed = [s.title for s in rep.sections if s.status != "ok"]
        say(f"report {name}: {d / 'index.html'} ({len(rep.closed_forms)} closed forms, {rep.runtime_s:.0f} s"
            + (f"; failed sections: {', '.join(failed)}" if failed else "") + ")")
    return files
