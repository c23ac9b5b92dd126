r"""Stability reports: the document a design review gets, built from one model declaration.

:func:`stability_report` gathers, for any registered or user-declared model,

* an **executive summary first** (:mod:`.verdict`): stable / unstable / on the boundary at the design
  point, the least-stable mode (damping ratio, frequency in Hz and in the model's own time unit), the
  margin to the nearest boundary along each varied parameter with the Hopf criticality and amplitude law
  there, and the parameter changes that most increase the margin (exact sensitivities of the leading
  root); ``report.json``'s ``verdict`` and ``linear_stability`` blocks;
* the equations of motion rendered from the declaration (CasADi -> SymPy, :mod:`shimmy_fmu.analysis.symbolic`);
* the parameter table (units, bounds, meanings, the paper's references);
* the equilibrium and its linearisation (ODE: Jacobian, characteristic polynomial, Routh–Hurwitz;
  switches decided on the branch active at the equilibrium) or the characteristic function (DDE,
  derived from the declared contact geometry; Eq. (17)'s fixed-window model checked against its own
  linear part);
* the stability conditions and boundaries in closed form where they exist (Eq. 3, Eq. 10, the damped
  speed band of the creep tyre, the D-subdivision curves L(ω), V(ω) of the delay tyre, their
  asymptotes and Stépán's criterion (20)); ``--solve NAME`` solves the boundary for NAME with the
  numbers substituted first;
* numbers from the existing analyses at the report's parameters: the stability chart (design point and
  the double-Hopf point P marked, exact boundary curves) with frequencies, the damping ratio against
  speed along the design line, Hopf points with l1, the orbit branch, double-Hopf points, simulations at
  the design point and across the nearest boundary;
* a reproducibility footer and the time spent per section (``report.json``'s ``section_runtime_s``).

Every section is computed on its own: one that fails says so (with the error) and the report goes
on.  :func:`write_report` writes ``index.html`` (one file: figures embedded as data URIs, MathML that
the browser draws natively, a print style sheet for A4 and Letter), ``report.md``, ``report.json``
(the ``closed_forms`` contract: ``name``, ``expression`` (``sympy.sympify``-able with the listed
``symbols``), ``symbols``, ``meaning``, ``source``, plus ``value`` at the report's parameters) and, with
``pdf=``, ``report.pdf`` through headless Chromium (:mod:`shimmy_fmu.report.pdf`).

Model-specific knowledge (which closed forms the paper states, chart windows) lives here in
:data:`VIEWS`, keyed by model name; a model without a view gets the generic treatment.

One module per part of the document: :mod:`.document` (the document model), :mod:`.context` (what
the builders share), :mod:`.verdict` (the executive summary), :mod:`.summary` (model, parameters,
versions), :mod:`.equations` (linearisation, closed forms, ``--solve``), :mod:`.chart`, :mod:`.hopf`
(Hopf points, orbits, double Hopf), :mod:`.simulation` and :mod:`.layout` (Markdown, the files
written); this module assembles them.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Callable, Mapping

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError

from .chart import chart_section
from .context import Context, View, guarded
from .document import Block, ClosedForm, Section, StabilityReport
from .equations import (creep_closed_forms, delay_sections, delay_window_note, ode_linear_section,
                        rigid_closed_forms, solve_section)
from .hopf import MAX_HOPF_ROWS, codim2_section, hopf_section, orbit_section
from .layout import to_markdown, write_report
from .simulation import simulation_section
from .string_report import string_sections, string_window_note
from .verdict import verdict_section
from .summary import model_section, paper_ref, parameter_section, versions

#: per-model presentation; models without an entry get the generic treatment
VIEWS: dict[str, View] = {
    "rigid-wheel": View(x=("v", 0.1, 10.0, 100), y=("l", 0.01, 0.3, 59),
                        chart_title="rigid-wheel: straight rolling at the report's parameters", chart_ref="Fig. 2",
                        vary="l", vary_range=(0.01, 0.5), closed_forms=rigid_closed_forms, t_sim=8.0,
                        orbit_points=15),
    "creep-tyre": View(x=("v", 0.5, 15.0, 59), y=("l", 0.05, 0.3, 51),
                       chart_title="creep-tyre: straight rolling at the report's parameters", chart_ref="Sec. 4, Fig. 2",
                       vary="l", vary_range=(0.05, 0.5), closed_forms=creep_closed_forms, t_sim=0.5,
                       orbit_points=15),
    "delay-tyre": View(x=("V", 0.02, 1.0, 99), y=("L", 0.0, 10.0, 81), chart_title="delay-tyre: stability chart "
                       "and vibration frequencies", chart_ref="Fig. 5", vary="L", vary_range=(0.0, 10.0)),
    # the string tyre: the chart in (v, l) shows the low-speed lobes and the high-speed boundary l = a + sigma
    "string-tyre": View(x=("v", 0.5, 15.0, 59), y=("l", 0.05, 0.5, 46), chart_title="string-tyre: stability chart "
                        "(lobes at low speed, l = a + sigma at high speed)", chart_ref="Takacs et al. 2009",
                        vary="l", vary_range=(0.05, 0.5), orbit_points=0),
    "delay-tyre-mol": View(x=("V", 0.05, 1.0, 20), y=("L", 0.0, 6.0, 25), chart_title="delay-tyre-mol: stability "
                           "chart (eigenvalues of the method-of-lines ODE)", chart_ref="Fig. 5", vary="L",
                           vary_range=(0.5, 6.0), t_sim=1.0, orbit_points=0,
                           reference_model="delay-tyre"),
}


VIEWS["delay-tyre-eq17"] = dataclasses.replace(VIEWS["delay-tyre"], chart_title="delay-tyre-eq17 (fixed window, "
                                               "Eq. 17): stability chart and vibration frequencies")


def stability_report(model: Model | str, params: Mapping[str, float] | None = None, *,
                     solve_for: str | None = None, out: str | Path | None = None,
                     command: str | None = None, view: View | None = None, quick: bool = False) -> StabilityReport:
    """Build the stability report of a model (see the module doc).

    Args:
        model: a registered name or any :class:`Model` (user declarations get the generic treatment).
        params: parameter values (physical or aliases); the others take their defaults.
        solve_for: a parameter (or alias) to solve the stability boundary for, the other values substituted
            first (ODE: Routh–Hurwitz polynomial; DDE and large ODEs: the transcendental D(iω) = 0 by Newton).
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
    if solve_for is not None and solve_for not in m.parameters and solve_for not in m.aliases:
        raise ParameterError(f"--solve '{solve_for}' is not a parameter of model {m.name} "
                             f"(parameters: {', '.join(m.parameters)})")
    outp = Path(out) if out is not None else None
    if outp is not None:
        outp.mkdir(parents=True, exist_ok=True)
    ctx = Context(m, params, outp, view or VIEWS.get(m.name, View()), solve_for, quick)
    guarded(ctx, "summary", "Executive summary: the design point", "", lambda s: verdict_section(ctx, s))
    guarded(ctx, "model", "Model and equations of motion", paper_ref(m.description), lambda s: model_section(ctx, s))
    guarded(ctx, "parameters", "Parameters", "", lambda s: parameter_section(ctx, s))
    if m.kind == "ode":
        guarded(ctx, "linearisation", "Equilibrium and linearisation", "", lambda s: ode_linear_section(ctx, s))
        if ctx.view.closed_forms is not None:
            guarded(ctx, "closed-forms", "Stability conditions in closed form", "",
                     lambda s: ctx.view.closed_forms(ctx, s))
    elif m.kind == "dde" and "characteristic" in m.extras and "M_memory" in m.functionals:
        string_sections(ctx)       # the string tyre: D(lambda) in closed form (no ODE Jacobian)
    elif m.kind == "dde" and (("geometry" in m.extras and "M_contact" in m.functionals)
                              or m.extras.get("window") == "fixed"):
        delay_sections(ctx)
    else:
        sec = ctx.section("linearisation", "Linearisation")
        sec.note(f"no symbolic characteristic function is derived for {m.name} (the derivation is written for "
                 f"the delay tyre's contact memory); the numeric sections follow", "warn")
    if solve_for:
        guarded(ctx, "solve", f"Boundary solved for {solve_for}", "--solve", lambda s: solve_section(ctx, s))
    if m.kind == "dde" and "M_memory" in m.functionals:
        guarded(ctx, "window", "Which model each result is for", "", lambda s: string_window_note(ctx, s))
    elif m.kind == "dde":
        guarded(ctx, "window", "Contact window of each result", "Eqs. (14)–(17)",
                 lambda s: delay_window_note(ctx, s))
    guarded(ctx, "chart", "Stability chart with frequencies", ctx.view.chart_ref, lambda s: chart_section(ctx, s))
    guarded(ctx, "hopf", "Hopf points and criticality", "Sec. 3–5", lambda s: hopf_section(ctx, s))
    if ctx.view.orbit_points > 0 or m.kind != "ode":
        guarded(ctx, "orbits", "Periodic orbits", "Fig. 2", lambda s: orbit_section(ctx, s))
    else:
        sec = ctx.section("orbits", "Periodic orbits")
        sec.note(f"not computed for {m.name} in the report (continuation of a {len(m.state_names())}-state ODE takes "
                 f"longer than a report should): run 'shimmy-fmu orbits {m.name} ...'", "info")
    if m.kind == "dde":
        guarded(ctx, "codim2", "Double-Hopf points", "Fig. 5, point P (Eq. 18)", lambda s: codim2_section(ctx, s))
    else:
        sec = ctx.section("codim2", "Double-Hopf points")
        sec.note("codimension-two points are computed for the DDE models; for this ODE model "
                 "see the Hurwitz minors above (a double Hopf needs two pairs on the axis)", "info")
        ctx.numeric["codim2"] = None
    guarded(ctx, "simulation", "Simulations at the design point and across the nearest boundary", "", lambda s: simulation_section(ctx, s))
    ctx.numeric.pop("_codim2_check", None)
    for sec in ctx.sections:     # a section that only states a fact took no computing time
        ctx.numeric.setdefault("section_runtime_s", {}).setdefault(sec.id, 0.0)
    title = f"Stability report: {m.name}"
    return StabilityReport(m.name, title, m.description, ctx.sections, ctx.closed, ctx.numeric,
                           {k: float(v) for k, v in ctx.all_values().items()},
                           command or f"shimmy-fmu report {m.name}", versions(), time.time() - t0, ctx.files)


def run_report_command(args, model: Model, params: Mapping[str, float], emit) -> int:
    """``shimmy-fmu report``: validate, build, write (``--out DIR``, ``--pdf``) or print the Markdown.

    Every input is checked before anything is written: a bad parameter leaves no (empty) ``--out`` folder."""
    import shlex
    import sys
    model.resolve(params)                    # ParameterError before any folder is made
    if args.solve is not None and args.solve not in model.parameters and args.solve not in model.aliases:
        raise ParameterError(f"--solve '{args.solve}' is not a parameter of model {model.name} "
                             f"(parameters: {', '.join(model.parameters)})")
    pdf = getattr(args, "pdf", None)
    out = Path(args.out) if args.out else None
    if pdf and out is None:
        raise ParameterError("--pdf needs --out DIR (the PDF is written as DIR/report.pdf)")
    if out is not None:
        if out.exists() and not out.is_dir():
            raise ParameterError(f"--out '{out}' exists and is not a folder; give a folder for index.html")
        made = not out.exists()
        try:
            out.mkdir(parents=True, exist_ok=True)
            probe = out / ".write-test"
            probe.write_text("")
            probe.unlink()
        except OSError as exc:
            if made and out.exists() and not any(out.iterdir()):
                out.rmdir()
            raise ParameterError(f"--out '{out}' is not writable ({exc.strerror}); give a folder you can write") \
                from None
    cmd = "shimmy-fmu " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:2] == ["report"] else \
        f"shimmy-fmu report {model.name}" + "".join(f" -p {k}={v:g}" for k, v in params.items()) \
        + (f" --solve {args.solve}" if args.solve else "") + (f" --out {out}" if out else "")
    rep = stability_report(model, params, solve_for=args.solve, out=out, command=cmd,
                           quick=bool(getattr(args, "quick", False)))
    if out is not None:
        from shimmy_fmu.report.pdf import PdfUnavailable
        note = ""
        try:
            files = write_report(rep, out, pdf=pdf)
        except PdfUnavailable as exc:
            files = write_report(rep, out)
            note = f"; {exc}"
        emit(args, {"out": str(out), "files": [str(f) for f in files], "runtime_s": rep.runtime_s,
                    "pdf": next((str(f) for f in files if f.suffix == ".pdf"), None)},
             f"wrote {out / 'index.html'} (+ report.md, report.json, {len(rep.files)} figures"
             + (", report.pdf" if any(f.suffix == ".pdf" for f in files) else "") + f") in {rep.runtime_s:.1f} s"
             + note)
    else:
        emit(args, rep.to_dict(), to_markdown(rep))
    return 0


#: the models whose reports ``shimmy-fmu demo`` writes (into out/reports/<model>/)
DEMO_MODELS = ("rigid-wheel", "creep-tyre", "delay-tyre")


def demo_report(name: str, out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """``shimmy-fmu demo``: the stability report of model ``name`` into ``out/reports/<name>/``."""
    d = Path(out) / "reports" / name
    rep = stability_report(name, out=d, quick=quick, command=f"shimmy-fmu report {name} --out {d}")
    files = write_report(rep, d)
    failed = [s.title for s in rep.sections if s.status != "ok"]
    say(f"report {name}: {d / 'index.html'} ({len(rep.closed_forms)} closed forms, {rep.runtime_s:.0f} s"
        + (f"; failed sections: {', '.join(failed)}" if failed else "") + ")")
    return files


def demo_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """The stability report of each of :data:`DEMO_MODELS` into ``out/reports/<model>/`` (one after the
    other; ``shimmy-fmu demo`` runs :func:`demo_report` per model in parallel processes)."""
    files: list[Path] = []
    for name in DEMO_MODELS:
        files += demo_report(name, out, say, quick)
    return files


__all__ = ["stability_report", "write_report", "to_markdown", "run_report_command", "demo_section", "demo_report", "DEMO_MODELS",
           "StabilityReport", "Section", "Block", "ClosedForm", "View", "VIEWS", "MAX_HOPF_ROWS"]
