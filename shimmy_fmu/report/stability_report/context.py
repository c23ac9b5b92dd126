"""What every section builder shares: the model's presentation (:class:`View`), the build
:class:`Context` (model, parameters, output folder, the document so far) and :func:`guarded`, which
runs one builder so that a failing analysis becomes that section's status and the report goes on."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

from shimmy_fmu.equations import Model

from .document import ClosedForm, Section, numeric_value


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
    reference_model: str | None = None  # a model whose exact chart boundaries are drawn over this chart's


class Context:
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
        self.delay_char = None           # (DelayCharacteristic, source model) once derived (verdict, equations)
        self.verdict = None
        self.codim2 = None               # the double-Hopf points once computed (chart, codim2 section)

    def section(self, id: str, title: str, ref: str = "") -> Section:
        s = Section(id, title, ref)
        self.sections.append(s)
        return s

    def add_form(self, name, expr, meaning, source) -> ClosedForm:
        cf = ClosedForm(name, expr, meaning, source, numeric_value(expr, self.all_values()))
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


def guarded(ctx: Context, id: str, title: str, ref: str, build: Callable[[Section], None]) -> Section:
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
