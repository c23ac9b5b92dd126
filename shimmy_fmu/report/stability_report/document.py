"""The report as a document: sections of blocks (text, equations, tables, figures, notes), the
closed forms of ``report.json`` and the assembled :class:`StabilityReport`; rendered by :mod:`.layout`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

from shimmy_fmu.analysis.results import jsonable



def lazy_sympy():
    import sympy
    return sympy


@dataclass
class Block:
    """One element of a section.  ``kind``: "p" (text), "eq" (equation: ``lhs``, ``rhs``, ``rel``,
    ``ref``, ``label``), "matrix", "table" (``headers``, ``rows``), "figure" (``path``, ``caption``),
    "note" (``level``: "info" | "warn" | "error", ``text``), "verdict" (the summary's headline), "code"."""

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

    def verdict(self, text: str, level: str = "ok") -> None:
        """The headline of the executive summary (``level``: "ok" stable, "warn" on the boundary, "error")."""
        self.blocks.append(Block("verdict", {"text": text, "level": level}))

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
        sp = lazy_sympy()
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
    sp = lazy_sympy()
    return expr.xreplace({s: sp.Symbol(str(s)) for s in expr.free_symbols})


def numeric_value(expr, values: Mapping[str, float]) -> float | None:
    sp = lazy_sympy()
    try:
        sub = {s: float(values[str(s)]) for s in expr.free_symbols if str(s) in values}
        z = complex(sp.N(expr.xreplace(sub)))
        return float(z.real) if abs(z.imag) <= 1e-12 * max(1.0, abs(z)) else None
    except (TypeError, ValueError, KeyError, AttributeError):   # a condition, not a number
        return None
