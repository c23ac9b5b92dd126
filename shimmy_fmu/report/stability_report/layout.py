"""Writing a report: the Markdown twin of the HTML page (:func:`to_markdown`) and the three files
(:func:`write_report`: ``index.html`` from :mod:`shimmy_fmu.report.html`, ``report.md``, ``report.json``)."""

from __future__ import annotations

import json
from pathlib import Path

from .document import StabilityReport, lazy_sympy


def to_markdown(rep: StabilityReport) -> str:
    """The Markdown twin of the HTML page (formulas as LaTeX between $$)."""
    sp = lazy_sympy()
    lines = [f"# {rep.title}", "", rep.description + ".", ""]
    lines += ["Contents: " + ", ".join(f"[{s.title}](#{s.id})" for s in rep.sections), ""]
    for s in rep.sections:
        lines += [f'<a id="{s.id}"></a>', "", f"## {s.title}" + (f" ({s.ref})" if s.ref else ""), ""]
        for b in s.blocks:
            d = b.data
            if b.kind == "p":
                lines += [d["text"], ""]
            elif b.kind == "verdict":
                lines += [f"**{d['text']}**", ""]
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


def write_report(rep: StabilityReport, out: str | Path, *, pdf: str | None = None) -> list[Path]:
    """Write ``index.html`` (one file: figures embedded), ``report.md`` and ``report.json`` into ``out``
    (the figures are already there, for report.md), and with ``pdf`` = "A4" or "Letter" also
    ``report.pdf`` through headless Chromium.

    Returns:
        The paths written, figures included.

    Raises:
        shimmy_fmu.report.pdf.PdfUnavailable: ``pdf`` asked for and no Chromium (the other files are written).
    """
    from ..html import to_html
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / f for f in rep.files]
    (out / "report.md").write_text(to_markdown(rep))
    (out / "report.json").write_text(json.dumps(rep.to_dict(), indent=1))
    (out / "index.html").write_text(to_html(rep, base=out))
    files += [out / "report.md", out / "report.json", out / "index.html"]
    if pdf:
        from ..pdf import html_to_pdf
        files.append(html_to_pdf(to_html(rep, base=out, paper=pdf), out / "report.pdf"))
    return files
