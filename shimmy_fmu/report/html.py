"""The HTML page of a stability report: one self-contained file, formulas as MathML.

Formulas are SymPy's presentation MathML, which Chromium (since 109), Firefox and Safari draw natively
(MathML Core): nothing is vendored, no font or style sheet is fetched; the CSS is inline and the
figures are embedded as ``data:`` URIs, so the page is one file that can be mailed.  This was chosen
over KaTeX because it needs no fonts, so the page cannot fail to load them offline.

Long formulas: a sum longer than :data:`BREAK_CHARS` characters is broken at its top-level + and −
into left-aligned rows (MathML Core has no automatic line breaking); what is still wider than its box
(a matrix, a long product) is scaled down to fit by a ten-line inline script, on load and before
printing (without script the box scrolls on screen).  Print: A4 or Letter (``@page`` size auto, or
fixed by :func:`to_html`'s ``paper``), no sidebar, page numbers in the page margin, sections and
figures not split across pages where avoidable.
"""

from __future__ import annotations

import html
import re

_CSS = """
:root { --ink:#1d2733; --muted:#5b6675; --rule:#d9dee5; --accent:#1f4e79; --bg:#ffffff; --panel:#f5f7fa; }
* { box-sizing: border-box; }
body { margin:0; font: 15px/1.55 "DejaVu Sans", "Segoe UI", Helvetica, Arial, sans-serif; color:var(--ink);
       background:var(--bg); }
header { background:var(--accent); color:#fff; padding:22px 40px 18px; }
header h1 { margin:0 0 4px; font-size:24px; font-weight:600; letter-spacing:.2px; }
header p { margin:0; opacity:.9; }
.layout { display:flex; align-items:flex-start; }
nav { position:sticky; top:0; width:250px; flex:none; padding:18px 16px 18px 28px; font-size:13.5px;
      border-right:1px solid var(--rule); min-height:100vh; background:var(--panel); }
nav b { display:block; margin-bottom:6px; color:var(--muted); text-transform:uppercase; font-size:11.5px;
        letter-spacing:.6px; }
nav a { display:block; color:var(--accent); text-decoration:none; padding:3px 0; }
nav a:hover { text-decoration:underline; }
nav .bad { color:#a3262a; }
main { padding:10px 44px 40px; max-width:1050px; min-width:0; }
section { border-bottom:1px solid var(--rule); padding:6px 0 14px; }
h2 { font-size:19px; color:var(--accent); margin:22px 0 8px; font-weight:600; }
h2 .ref { font-size:13px; color:var(--muted); font-weight:400; margin-left:8px; }
.eq { display:flex; align-items:center; gap:16px; margin:10px 0; padding:8px 14px; background:var(--panel);
      border-left:3px solid var(--accent); overflow-x:auto; }
.eq math { font-size:17px; flex:1 1 auto; }
.eq .tag { flex:none; color:var(--muted); font-size:12.5px; white-space:nowrap; }
mtable.mat { border-left:1.5px solid var(--ink); border-right:1.5px solid var(--ink); padding:2px 6px; }
mtable.mat mtd { padding:4px 8px; }
table { border-collapse:collapse; margin:10px 0 14px; font-size:13.5px; width:100%; }
caption { caption-side:top; text-align:left; color:var(--muted); font-size:12.5px; padding-bottom:4px; }
th, td { border-bottom:1px solid var(--rule); padding:5px 8px; text-align:left; vertical-align:top; }
th { background:var(--panel); font-weight:600; }
figure { margin:12px 0; }
figure img { max-width:100%; border:1px solid var(--rule); }
figcaption { color:var(--muted); font-size:13px; margin-top:4px; }
.note { margin:10px 0; padding:8px 12px; border-radius:3px; font-size:14px; }
.note.info { background:#eef4fb; border-left:3px solid #4a7ab5; }
.note.warn { background:#fff6e5; border-left:3px solid #d08a00; }
.note.error { background:#fdecec; border-left:3px solid #a3262a; }
.verdict { margin:12px 0; padding:12px 16px; font-size:16.5px; font-weight:600; border-radius:4px; }
.verdict.ok { background:#e7f5ea; border-left:5px solid #2e7d32; }
.verdict.warn { background:#fff6e5; border-left:5px solid #d08a00; }
.verdict.error { background:#fdecec; border-left:5px solid #a3262a; }
footer { padding:14px 44px 30px 294px; color:var(--muted); font-size:12.5px; }
footer code { background:var(--panel); padding:1px 4px; word-break:break-all; }
mtable.lines mtd { padding:1px 0; }
@page { margin:16mm 14mm 18mm 14mm;
        @bottom-center { content:"page " counter(page); font:9pt "DejaVu Sans", sans-serif;
                         color:#5b6675; } }
@media print {
  body { font-size:10.5pt; }
  header { background:none; color:var(--ink); padding:0 0 6px; border-bottom:2px solid var(--accent); }
  header h1 { color:var(--accent); }
  nav { display:none; }
  .layout { display:block; }
  main { padding:0; max-width:none; }
  footer { padding:10px 0 0; }
  .eq { overflow:visible; break-inside:avoid; }
  .eq math { font-size:14px; }
  figure, table, .verdict { break-inside:avoid; }
  h2 { break-after:avoid; }
  figure img { max-height:200mm; }
}
"""

#: a sum whose SymPy string is longer than this is broken into rows at its top-level + and −
BREAK_CHARS = 90

_FIT = """<script>
(function () {  // scale a formula that is still wider than its box (after the server-side line breaks)
  function fit() {
    document.querySelectorAll('.eq').forEach(function (box) {
      var m = box.querySelector('math'); if (!m) return;
      m.style.zoom = 1;
      var tag = box.querySelector('.tag'), avail = box.clientWidth - 30 - (tag ? tag.offsetWidth + 16 : 0);
      var w = m.getBoundingClientRect().width;
      if (w > avail && avail > 0) m.style.zoom = (avail / w).toFixed(3);
    });
  }
  window.addEventListener('load', fit); window.addEventListener('beforeprint', fit);
  window.addEventListener('afterprint', fit); window.addEventListener('resize', fit);
  if (window.matchMedia) window.matchMedia('print').addEventListener('change', fit);
})();
</script>"""


def _mathml(expr) -> str:
    """Presentation MathML of a SymPy object, with the named entities Chromium may lack replaced."""
    import sympy as sp
    from sympy.core.function import AppliedUndef
    from sympy.printing.mathml import MathMLPresentationPrinter

    class _Printer(MathMLPresentationPrinter):
        def _print_Function(self, e):
            if not isinstance(e, AppliedUndef):
                return super()._print_Function(e)
            # SymPy lower-cases the names of applied functions (L(ω) would show as l(ω), the caster
            # length): print the name as the symbol it is (D_phys -> D with subscript phys)
            mrow = self.dom.createElement("mrow")
            mrow.appendChild(self._print(sp.Symbol(e.func.__name__)))
            mrow.appendChild(self._paren_comma_separated(*e.args))
            return mrow

    out = _Printer().doprint(expr)
    out = out.replace("&dd;", "d").replace("&ExponentialE;", "e").replace("&ImaginaryI;", "i")
    out = out.replace("&InvisibleTimes;", "&#x2062;").replace("&#x2062;", "")
    # fences do not stretch without an OpenType MATH font: draw a matrix's brackets with CSS borders
    out = out.replace("<mo>[</mo><mtable>", '<mtable class="mat">').replace("</mtable><mo>]</mo>", "</mtable>")
    return re.sub(r"&([A-Za-z]+);", lambda m: html.unescape(m.group(0)), out)


def _lines(rhs) -> list[list]:
    """The rows of a long sum: its top-level terms grouped so that each row's text is at most
    BREAK_CHARS characters; one row for anything else."""
    import sympy as sp
    if not isinstance(rhs, sp.Basic) or len(sp.sstr(rhs)) <= BREAK_CHARS:
        return [[rhs]]
    if not isinstance(rhs, sp.Add):   # one long fraction or product: its expanded sum breaks into rows
        try:
            ex = sp.expand(rhs)
        except Exception:  # not expandable (a matrix, a relation): one row, scaled to fit by the script
            return [[rhs]]
        if not isinstance(ex, sp.Add) or len(ex.args) > 40:
            return [[rhs]]
        rhs = ex
    rows, cur, n = [], [], 0
    for t in sp.Add.make_args(rhs):
        k = len(sp.sstr(t))
        if cur and n + k > BREAK_CHARS:
            rows.append(cur)
            cur, n = [], 0
        cur.append(t)
        n += k
    rows.append(cur)
    return rows


def _row_mathml(terms, first: bool) -> str:
    """One row of a broken sum: its terms, with a leading + or − on every row but the first."""
    import sympy as sp
    out = []
    for i, t in enumerate(terms):
        neg = t.could_extract_minus_sign()
        body = _mathml(-t if neg else t)
        if i == 0 and first:
            out.append(("<mo>−</mo>" if neg else "") + body)
        else:
            out.append(("<mo>−</mo>" if neg else "<mo>+</mo>") + body)
    del sp
    return "<mrow>" + "".join(out) + "</mrow>"


def _eq(d: dict) -> str:
    lhs = d["lhs_mathml"] or _mathml(d["lhs"])
    rel = {"=": "=", "⇔": "&#x21D4;"}.get(d["rel"], html.escape(d["rel"]))
    tag = " · ".join(html.escape(x) for x in (d["label"], d["ref"]) if x)
    rows = _lines(d["rhs"])
    if len(rows) == 1:
        body = f"<mrow>{lhs}<mo>{rel}</mo>{_mathml(d['rhs'])}</mrow>"
    else:   # lhs = first row, then the other rows under it (aligned after the relation)
        trs = [f"<mtr><mtd><mrow>{lhs}<mo>{rel}</mo></mrow></mtd><mtd>{_row_mathml(rows[0], True)}</mtd></mtr>"]
        trs += [f"<mtr><mtd></mtd><mtd>{_row_mathml(r, False)}</mtd></mtr>" for r in rows[1:]]
        body = '<mtable class="lines" columnalign="right left">' + "".join(trs) + "</mtable>"
    return (f'<div class="eq"><math display="block">{body}</math>'
            + (f'<span class="tag">{tag}</span>' if tag else "") + "</div>")


def _img_src(path: str, base) -> str:
    """The figure as a data: URI (the page is one file), or its relative path if it cannot be read."""
    import base64
    from pathlib import Path
    if base is None:
        return path
    f = Path(base) / path
    try:
        return "data:image/png;base64," + base64.b64encode(f.read_bytes()).decode("ascii")
    except OSError:
        return path


def _block(b, base=None) -> str:
    d = b.data
    if b.kind == "p":
        return f"<p>{html.escape(d['text'])}</p>"
    if b.kind == "note":
        return f'<div class="note {d["level"]}">{html.escape(d["text"])}</div>'
    if b.kind == "verdict":
        return f'<div class="verdict {d["level"]}">{html.escape(d["text"])}</div>'
    if b.kind == "eq":
        return _eq(d)
    if b.kind == "table":
        cap = f"<caption>{html.escape(d['caption'])}</caption>" if d["caption"] else ""
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in d["headers"])
        rows = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in d["rows"])
        return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>"
    if b.kind == "figure":
        return (f'<figure><img src="{html.escape(_img_src(d["path"], base))}" alt="{html.escape(d["caption"])}">'
                f'<figcaption>{html.escape(d["caption"])}</figcaption></figure>')
    return f"<pre>{html.escape(str(d))}</pre>"


def to_html(rep, base=None, paper: str | None = None) -> str:
    """The page of a :class:`~shimmy_fmu.report.stability_report.StabilityReport`.

    Args:
        rep: the report.
        base: the folder the figures are in; they are embedded as data: URIs (without it: relative links).
        paper: "A4" or "Letter" fixes the printed page size (default: the printer's).
    """
    nav = "".join(f'<a href="#{s.id}"{" class=bad" if s.status != "ok" else ""}>{html.escape(s.title)}</a>'
                  for s in rep.sections) + '<a href="#reproducibility">Reproducibility</a>'
    body = []
    for s in rep.sections:
        ref = f'<span class="ref">{html.escape(s.ref)}</span>' if s.ref else ""
        body.append(f'<section id="{s.id}"><h2>{html.escape(s.title)}{ref}</h2>'
                    + "".join(_block(b, base) for b in s.blocks) + "</section>")
    params = ", ".join(f"{html.escape(k)} = {v:.8g}" for k, v in rep.parameters.items())
    vers = ", ".join(f"{html.escape(k)} {html.escape(v)}" for k, v in rep.versions.items())
    foot = (f'<footer id="reproducibility"><b>Reproducibility.</b> Command: <code>{html.escape(rep.command)}</code><br>'
            f"Parameters: {params}<br>Versions: {vers}<br>Computed in {rep.runtime_s:.1f} s. "
            f"Closed forms and numbers: report.json; Markdown twin: report.md.</footer>")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><title>{html.escape(rep.title)}"
            f"</title><style>{_CSS}" + (f"@page {{ size:{paper}; }}" if paper else "") + f"</style>{_FIT}</head><body><header><h1>{html.escape(rep.title)}</h1>"
            f"<p>{html.escape(rep.description)}. After G. Stépán (1998), Delay, nonlinear oscillations and shimmying "
            f"wheels.</p></header><div class=\"layout\"><nav><b>Contents</b>{nav}</nav><main>"
            + "".join(body) + f"</main></div>{foot}</body></html>\n")
