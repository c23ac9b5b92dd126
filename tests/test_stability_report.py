r"""Stability reports (``shimmy-fmu report``): the closed forms of ``report.json`` against independent values.

Independent values used (none comes from the formulas under test):

* **Eq. (3)**, rigid wheel: the eigenvalues of the model's numeric Jacobian (CasADi AD of the
  declaration, evaluated in floating point by ``linear_stability``) at random parameters just above and
  below the reported l_cr (stable above, one unstable pair below), and the hand derivation in
  ``tests/known_answers.py``.
* **Eq. (10)**, creep tyre: l_cr = a + σ is the numeric boundary found by ``stability_boundaries``
  (eigenvalue scan + bisection) at random parameters; the damped speed band v₁ < v < v₂ are the
  crossings of the same scan along v.
* **D-subdivision**, delay tyre: at (V(ω), L(ω)) from the reported closed forms, λ = iω is a root of
  the independently written characteristic function ``known_answers.tyre_D`` (residual ~1e-12) and
  Newton on it from iω(1 + 1e-3) converges back to iω.
"""

from __future__ import annotations

import json
import math
import random

import numpy as np
import pytest
import sympy as sp

from known_answers import rigid_wheel_l_cr, tyre_D, tyre_root
from shimmy_fmu.analysis import linear_stability, stability_boundaries
from shimmy_fmu.cli import main
from shimmy_fmu.equations import get_model
from shimmy_fmu.report.stability_report import stability_report, to_markdown, write_report


# one worker runs this module (pytest-xdist --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("stability_reports")

#: every model whose report is tested as its reader sees it
MODELS = ("rigid-wheel", "creep-tyre", "delay-tyre", "delay-tyre-eq17", "delay-tyre-mol")


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """One quick report per model (closed forms are those of the full report), written as files; the
    symbolic derivations through the run's shared cache (tests/conftest.py ``symbolic_cache``: what another
    test derived is reused; the cache's own tests derive in folders of their own)."""
    out = {}
    for name in MODELS:
        d = tmp_path_factory.mktemp(name)
        rep = stability_report(name, out=d, quick=True)
        write_report(rep, d)
        out[name] = (d, json.loads((d / "report.json").read_text()))
    return out


def _form(data, name):
    forms = {c["name"]: c for c in data["closed_forms"]}
    assert name in forms, f"closed form {name} missing: {sorted(forms)}"
    c = forms[name]
    syms = {s: sp.Symbol(s) for s in c["symbols"]}
    expr = sp.sympify(c["expression"], locals=syms)
    assert {str(s) for s in expr.free_symbols} <= set(c["symbols"])
    return expr, syms


def test_every_closed_form_parses_with_its_symbols(reports):
    """The contract: each expression is sympify-able with the listed symbols and uses no others."""
    for name, (_, data) in reports.items():
        assert data["closed_forms"] or name == "delay-tyre-mol", name   # 34 states: numbers only
        for c in data["closed_forms"]:
            assert set(c) >= {"name", "expression", "symbols", "meaning", "source"}
            _form(data, c["name"])


def test_rigid_wheel_eq3_against_numeric_eigenvalues(reports):
    """Eq. (3) at five random parameter sets: 0.1 % above l_cr stable, 0.1 % below one unstable pair.
    (The real part of the critical pair moves by O(1e-3 ω) for a 0.1 % change: far above rounding.)"""
    expr, S = _form(reports["rigid-wheel"][1], "l_cr")
    rng = random.Random(3)
    model = get_model("rigid-wheel")
    for _ in range(5):
        p = {"m_c": rng.uniform(0.5, 5), "m_w": rng.uniform(0.5, 5), "R": rng.uniform(0.05, 0.4),
             "s": rng.uniform(500, 5e4), "v": rng.uniform(0.5, 20), "d_p": 0.0, "d_psi": 0.0}
        l_cr = float(expr.subs({S[k]: p[k] for k in S}))
        assert l_cr == pytest.approx(rigid_wheel_l_cr(p["R"], p["m_w"], p["m_c"]), rel=1e-12)
        assert linear_stability(model, {**p, "l": l_cr * 1.001}).unstable_count == 0
        assert linear_stability(model, {**p, "l": l_cr * 0.999}).unstable_count == 2


def test_creep_tyre_eq10_and_speed_band_against_numeric_boundary(reports):
    """l_cr = a + σ (Eq. 10) against the numeric boundary at random (a, σ, I_A, v) (1e-6 relative: the
    bisection tolerance); v₁, v₂ of the damped band against the crossings of v (κ = 200, l = 0.18 m: a band, about
    3 to 174 m/s, inside the declared speed range (0, 500] m/s; at l = 0.12 m v₂ is 766 m/s)."""
    data = reports["creep-tyre"][1]
    expr, S = _form(data, "l_cr")
    assert sp.simplify(expr - (S["a"] + S["sigma"])) == 0
    model = get_model("creep-tyre")
    rng = random.Random(5)
    for _ in range(3):
        p = {"a": rng.uniform(0.02, 0.1), "sigma": rng.uniform(0.05, 0.3), "I_A": rng.uniform(0.05, 1),
             "v": rng.uniform(2, 30), "kappa": 0.0}
        l_cr = float(expr.subs({S[k]: p[k] for k in S}))
        b = stability_boundaries(model, "l", 0.3 * l_cr, 3 * l_cr, p)
        hopf = [c.value for c in b.crossings if c.kind == "hopf"]
        assert len(hopf) == 1 and hopf[0] == pytest.approx(l_cr, rel=1e-6)
    vals = dict(model.resolve({"kappa": 200.0, "l": 0.18}))
    v1e, S1 = _form(data, "v_1")
    v2e, S2 = _form(data, "v_2")
    v1 = float(v1e.subs({S1[k]: vals[k] for k in S1}))
    v2 = float(v2e.subs({S2[k]: vals[k] for k in S2}))
    assert 0 < v1 < v2
    b = stability_boundaries(model, "v", 0.2 * v1, 2 * v2, {"kappa": 200.0, "l": 0.18})
    found = sorted(c.value for c in b.crossings if c.kind == "hopf")
    assert found == pytest.approx([v1, v2], rel=1e-6)


def test_delay_tyre_d_subdivision_against_roots_of_D(reports):
    """(V(ω), L(ω)) from report.json put λ = iω on the imaginary axis of the independently written
    D(λ) (residual < 1e-10 relative to the terms' size), and Newton on D from iω(1 + 1e-3) returns to
    iω (1e-9); the lobes' asymptotes are 1/(2jπ) and the L = 1 boundary has ω = 1/V."""
    data = reports["delay-tyre"][1]
    Le, SL = _form(data, "L_of_omega")
    Ve, SV = _form(data, "V_of_omega")
    w = SL["omega"]
    for om in (1.3, 2.9, 4.4, 7.5, 9.0, 14.0):
        L = float(Le.subs(w, om))
        V2 = float(sp.N(Ve.subs(SV["omega"], om) ** 2))
        if not (L > 0 and V2 > 0):
            continue
        V = math.sqrt(V2)
        res = tyre_D(1j * om, V, L)
        assert abs(res) < 1e-10 * (1 + V2 * om * om)
        root = tyre_root(1j * om * (1 + 1e-3), V, L)
        assert abs(root - 1j * om) < 1e-9 * om
    for V in (0.05, 0.3):   # L = 1: D = V²λ² + 1, root iω with ω = 1/V
        assert abs(tyre_D(1j / V, V, 1.0)) < 1e-12
    asym, SA = _form(data, "V_asymptote")
    j = SA["j"]
    assert [float(asym.subs(j, k)) for k in (1, 2, 3)] == pytest.approx([1 / (2 * math.pi * k) for k in (1, 2, 3)])
    near = [float(sp.N(Ve.subs(SV["omega"], 2 * math.pi * k * (1 + 1e-7)))) for k in (1, 2)]
    assert near == pytest.approx([1 / (2 * math.pi), 1 / (4 * math.pi)], rel=1e-5)


def test_delay_tyre_characteristic_function_against_known_answer(reports):
    """The derived dimensionless D(Λ) equals the hand-written D of tests/known_answers.py (with damping)."""
    D, S = _form(reports["delay-tyre"][1], "D")
    for V, L, kap, lam in ((0.2, 3.0, 0.0, 0.4 + 2j), (0.1, 5.5, 0.02, -0.3 + 7j), (0.7, 0.4, 0.01, 1.1 - 0.5j)):
        got = complex(sp.N(D.subs({S["V"]: V, S["L"]: L, S["kappa"]: kap, S["Lambda"]: lam})))
        assert abs(got - tyre_D(lam, V, L, kap)) < 1e-11 * (1 + abs(got))


def test_report_sections_and_window_statement(reports):
    """Every section present; the delay tyre states the window of each result."""
    for name, (d, data) in reports.items():
        ids = [s["id"] for s in data["sections"]]
        assert ids[0] == "summary", (name, ids)
        for need in ("model", "parameters", "linearisation", "chart", "hopf", "orbits", "codim2", "simulation"):
            assert need in ids, (name, need)
        assert all(s["status"] == "ok" for s in data["sections"]), (name, [s for s in data["sections"]
                                                                           if s["status"] != "ok"])
        assert (d / "index.html").exists() and (d / "report.md").exists()
        assert data["hopf"], name
    md = (reports["delay-tyre"][0] / "report.md").read_text()
    assert "moving" in md and "fixed window" in md
    assert "L(ω)" in md or "L_of_omega" in json.dumps(reports["delay-tyre"][1])
    # the creep tyre's switch is decided at the equilibrium and stated
    creep_md = (reports["creep-tyre"][0] / "report.md").read_text()
    assert "Switch in the declaration" in creep_md and "holds" in creep_md


def test_user_declared_models(tmp_path):
    """A user's damped oscillator gets closed forms (a_1 = d/m, a_0 = k/m by hand); a 7-state chain falls
    back to numbers and says so."""
    from shimmy_fmu.equations import ModelBuilder
    b = ModelBuilder("toy", "a damped oscillator")
    k = b.parameter("k", unit="N/m", default=1.0, min=0, min_inclusive=False, description="stiffness")
    dmp = b.parameter("d", unit="N.s/m", default=0.1, min=0, description="damping")
    m = b.parameter("m", unit="kg", default=1.0, min=0, min_inclusive=False, description="mass")
    x = b.state("x", unit="m", description="position")
    xd = b.state("xd", unit="m/s", description="velocity")
    b.mode("default", {x: xd, xd: (-k * x - dmp * xd) / m})
    rep = stability_report(b.build(), quick=True)
    forms = {c.name: c.expr for c in rep.closed_forms}
    K, D, M = sp.symbols("k d m", positive=True)
    assert sp.simplify(forms["a_1"].subs({s: sp.Symbol(str(s), positive=True) for s in forms["a_1"].free_symbols})
                       - D / M) == 0
    b = ModelBuilder("chain", "seven first-order lags")
    g = b.parameter("g", unit="1/s", default=1.0, min=0, min_inclusive=False, description="rate")
    xs = [b.state(f"x{i}", unit="1", description=f"lag {i}") for i in range(7)]
    b.mode("default", {xs[i]: -g * xs[i] + (xs[i - 1] if i else 0) for i in range(7)})
    rep = stability_report(b.build(), quick=True)
    text = json.dumps(rep.to_dict())
    lin = next(s for s in rep.sections if s.id == "linearisation")
    assert lin.status == "ok" and any("out of reach" in blk.data.get("text", "") for blk in lin.blocks)
    assert "eigenvalues" in text


@pytest.mark.parametrize("argv, needle", [
    (["report", "no-such-model"], "unknown model"),
    (["report", "rigid-wheel", "-p", "zz=1"], "zz"),
    (["report", "rigid-wheel", "-p", "l=-1"], "l"),
    (["report", "delay-tyre", "--solve", "zz"], "--solve"),
])
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shimmy-fmu: error:") and needle in err and "\n" not in err


def test_unwritable_out_is_one_line_exit_2(tmp_path, capsys):
    f = tmp_path / "a_file"
    f.write_text("x")
    assert main(["report", "rigid-wheel", "--out", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--out" in err and "\n" not in err


# ---------------------------------------------------------------------------------------------
# the pages in a real browser: Debian's chromium, headless, driven over the DevTools protocol
def _chromium():
    from shimmy_fmu.report.pdf import chromium
    return chromium()


class _Page:
    """A headless chromium with one page, driven over the Chrome DevTools protocol (websocket-client:
    a small pure-Python client; the protocol is the browser's own, so no driver binary is needed)."""

    def __init__(self, exe, tmp):
        import subprocess
        import time
        import urllib.request
        import websocket

        from shimmy_fmu.report.pdf import chromium_env
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp}", "--remote-debugging-port=0", "--remote-allow-origins=*",
             "--window-size=1280,1600", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=chromium_env())
        port_file = tmp / "DevToolsActivePort"
        for _ in range(300):
            if port_file.exists() and port_file.read_text().strip():
                break
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10).read())
        page = next(t for t in targets if t["type"] == "page")
        # skip_utf8_validation: the client's pure-Python UTF-8 check of every received frame took ~7 s CPU of
        # this module's screenshots and PDFs (base64 text); json.loads below still rejects a bad frame
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=30, suppress_origin=True,
                                              skip_utf8_validation=True)
        self.n, self.events = 0, []

    def call(self, method, **params):
        self.n += 1
        self.ws.send(json.dumps({"id": self.n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == self.n:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def wait_for(self, method):
        while not any(e.get("method") == method for e in self.events):
            self.events.append(json.loads(self.ws.recv()))

    def close(self):
        try:
            self.ws.close()
        finally:
            self.proc.terminate()
            self.proc.wait(timeout=20)


_PROBE = r"""JSON.stringify({
  mathml: typeof MathMLElement !== 'undefined',
  maths: [...document.querySelectorAll('math')].map(m => { const r = m.getBoundingClientRect();
                                                           return [r.width, r.height]; }),
  fracs: [...document.querySelectorAll('mfrac')].slice(0, 20).map(f => {
      const a = f.children[0].getBoundingClientRect(), b = f.children[1].getBoundingClientRect();
      return b.top >= a.bottom - 1; }),
  text: document.body.innerText,
  imgs: [...document.images].map(i => [i.getAttribute('src'), i.complete, i.naturalWidth]),
  links: [...document.querySelectorAll('a[href^="#"]')].map(a => [a.getAttribute('href'),
      !!document.getElementById(a.getAttribute('href').slice(1))])
})"""


def test_pages_in_headless_chromium(reports, tmp_path):
    """Each page loads from disk with no console error and no request other than its own files; every
    formula is laid out as MathML (nonzero boxes, numerators above denominators, no TeX source in the
    text), every image loads, every internal link has its target, and the screenshot is not blank."""
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium; .ci/run installs it)")
    pytest.importorskip("websocket", reason="websocket-client (the test extra) is not installed")
    import base64
    import io
    from matplotlib import image
    seen = {}
    prof = tmp_path / "profile"
    prof.mkdir()
    page = _Page(exe, prof)              # one browser, the pages one after the other (each its own events)
    try:
        for dom in ("Page", "Network", "Runtime", "Log"):
            page.call(f"{dom}.enable")
        for name, (d, _) in reports.items():
            page.events = []
            page.call("Page.navigate", url=(d / "index.html").resolve().as_uri())
            page.wait_for("Page.loadEventFired")
            probe = json.loads(page.call("Runtime.evaluate", expression=_PROBE, returnByValue=True)["result"]["value"])
            shot = base64.b64decode(page.call("Page.captureScreenshot", format="png")["data"])
            seen[name] = (probe, shot, list(page.events))
    finally:
        page.close()
    for name, (d, _) in reports.items():
        probe, shot, events = seen[name]
        requests = [e["params"]["request"]["url"] for e in events if e.get("method") == "Network.requestWillBeSent"]
        # one file: the page itself and its embedded (data:) figures, nothing else
        assert requests and all(u == (d / "index.html").resolve().as_uri() or u.startswith("data:image/png")
                                for u in requests), (name, requests)
        errors = [e for e in events if e.get("method") == "Runtime.exceptionThrown"
                  or (e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] == "error")
                  or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")
                  or e.get("method") == "Network.loadingFailed"]
        assert not errors, (name, errors)
        assert probe["mathml"], "this chromium has no MathML support"
        assert len(probe["maths"]) >= 5 and all(w > 0 and h > 0 for w, h in probe["maths"]), name
        assert probe["fracs"] and all(probe["fracs"]), name
        assert "\\frac" not in probe["text"] and "\\left" not in probe["text"] and "$$" not in probe["text"]
        assert probe["imgs"] and all(ok and w > 0 and src.startswith("data:image/png;base64,")
                                     for src, ok, w in probe["imgs"]), (name, [i[1:] for i in probe["imgs"]])
        assert probe["links"] and all(ok for _, ok in probe["links"]), (name, probe["links"])
        px = image.imread(io.BytesIO(shot))[..., :3]
        assert px.std() > 0.05 and (px.mean(axis=2) < 0.9).mean() > 0.02, f"{name}: blank screenshot"


def test_mathml_keeps_the_case_of_function_names():
    """SymPy's presentation printer lower-cases applied function names, which turned the report's
    L(ω) into l(ω), the caster length: the report's printer keeps the declared name (and its
    subscript)."""
    from shimmy_fmu.report.html import _mathml

    w = sp.Symbol("omega")
    assert "<mi>L</mi>" in _mathml(sp.Function("L")(w))
    assert "<msub><mi>D</mi><mi>phys</mi></msub>" in _mathml(sp.Function("D_phys")(w))
    assert "<mi>sin</mi>" in _mathml(sp.sin(w))


# ---------------------------------------------------------------------------------------------
# issue 21: the verdict, the charts at the report's parameters, --solve, Eq. (17), print and PDF

def _verdict(reports, name):
    data = reports[name][1]
    assert "verdict" in data and "linear_stability" in data, name
    return data["verdict"], data


@pytest.mark.parametrize("name", MODELS)
def test_summary_numbers_equal_the_analyses(reports, name):
    """The summary's numbers are those of linear_stability / stability_boundaries / hopf_normal_form for the
    same parameters (the same code path, so equal to rounding: 1e-12 relative), and its least-stable mode is
    the rightmost root with Im λ >= 0."""
    from shimmy_fmu.analysis import hopf_normal_form
    v, data = _verdict(reports, name)
    lin = linear_stability(name)
    assert v["state"] == ("stable" if lin.stable else "unstable")
    ev = [complex(*z) for z in data["linear_stability"]["eigenvalues"]]
    assert ev == pytest.approx(list(lin.eigenvalues), rel=1e-12, abs=1e-12)
    top = max((z for z in lin.eigenvalues if z.imag >= 0), key=lambda z: z.real)
    mode = v["least_stable_mode"]
    assert complex(*mode["eigenvalue"]) == pytest.approx(top, rel=1e-12)
    T = lin.extra.get("time_scale", 1.0) if get_model(name).kind == "dde" else 1.0
    assert mode["damping_ratio"] == pytest.approx(-top.real / abs(top), rel=1e-12)
    assert mode["frequency_hz"] == pytest.approx(top.imag / T / (2 * math.pi), rel=1e-12)
    assert v["margins"]
    for mg in v["margins"]:
        if mg.get("boundary") is None:
            continue
        lo, hi = mg["searched"]
        b = stability_boundaries(name, mg["parameter"], lo, hi, {})
        nearest = min(b.crossings, key=lambda c: abs(c.value - mg["design_value"]))
        assert mg["boundary"] == pytest.approx(nearest.value, rel=1e-12)
        assert mg["margin_percent"] == pytest.approx(100 * (nearest.value - mg["design_value"]) / mg["design_value"])
        h = mg.get("hopf")
        if h and "l1" in h:
            ref = hopf_normal_form(name, mg["parameter"], nearest.value, {})
            assert h["l1"] == pytest.approx(ref.l1, rel=1e-9, abs=1e-12) and h["criticality"] == ref.criticality


def test_summary_margins_against_closed_forms(reports):
    """Margins against formulas derived by hand: rigid wheel l_cr = R√(3m_w/(2m_c)) (Eq. 3) = 0.15 m at the
    defaults; creep tyre l_cr = a + σ (Eq. 10); delay tyre: at the L-margin's crossing (L_c, and V_c where the
    path meets it: V moves along L at fixed v) λ = iω is a root of the hand-written D (known_answers.tyre_D,
    residual ≤ 1e-9: the crossing is Newton-converged to ~1e-12), and the least-stable root is a root of it."""
    v, _ = _verdict(reports, "rigid-wheel")
    p = get_model("rigid-wheel").resolve({})
    ml = next(m for m in v["margins"] if m["parameter"] == "l")
    assert ml["boundary"] == pytest.approx(rigid_wheel_l_cr(p["R"], p["m_w"], p["m_c"]), rel=1e-9)
    v, _ = _verdict(reports, "creep-tyre")
    p = get_model("creep-tyre").resolve({})
    ml = next(m for m in v["margins"] if m["parameter"] == "l")
    assert ml["boundary"] == pytest.approx(p["a"] + p["sigma"], rel=1e-9)
    v, _ = _verdict(reports, "delay-tyre")
    m = get_model("delay-tyre")
    mL = next(x for x in v["margins"] if x["parameter"] == "L")
    Vc = m.alias_values(m.resolve({"L": mL["boundary"]}))["V"]
    assert abs(tyre_D(1j * mL["omega"], Vc, mL["boundary"])) < 1e-9
    lam = complex(*v["least_stable_mode"]["eigenvalue"])
    al = m.alias_values(m.resolve({}))
    assert abs(tyre_root(lam * (1 + 1e-4), al["V"], al["L"]) - lam) < 1e-10 * abs(lam)


@pytest.mark.parametrize("name, names", [("rigid-wheel", ("l", "v", "d_psi", "m_c")),
                                         ("delay-tyre", ("l", "v", "I_A", "L", "V"))])
def test_sensitivities_against_finite_differences(reports, name, names):
    """The exact sensitivities dRe λ/dp of the summary against central differences of linear_stability (an
    independent path: eigenvalues at p ± h, h = 1e-5 relative; truncation O(h²) and root error 1e-13/h give
    ≈ 1e-7 relative, so 1e-5 relative).  For L and V of the delay tyre the summary's derivative holds the
    other dimensionless groups and the time scale fixed: compared with the dimensionless root at fixed V (or
    L) and κ, divided by T."""
    v, _ = _verdict(reports, name)
    model = get_model(name)
    vals = {**model.resolve({}), **(model.alias_values(model.resolve({})) if model.aliases else {})}
    lam0 = complex(*v["least_stable_mode"]["eigenvalue"])
    rows = {r["parameter"]: r for r in v["sensitivities"]}
    for p in names:
        x = vals[p]
        h = 1e-5 * max(abs(x), 1e-3)
        fixed = {}
        if p in ("L", "V"):
            fixed = {q: vals[q] for q in ("L", "V", "kappa") if q != p}
        rs = []
        # central differences; at a parameter at its bound 0 (d_ψ) the one-sided second-order formula
        steps = (1, -1) if x != 0 else (0, 1, 2)
        for s in steps:
            r = linear_stability(model, {**fixed, p: x + s * h})
            key = "eigenvalues" if (p in ("L", "V") or model.kind == "ode") else "eigenvalues_per_second"
            ev = np.asarray(r.eigenvalues) if key == "eigenvalues" else np.asarray(r.extra[key])
            ref = lam0 if key == "eigenvalues" else lam0 / r.extra["time_scale"]
            rs.append(ev[np.argmin(np.abs(ev - ref))].real)
        fd = (rs[0] - rs[1]) / (2 * h) if x != 0 else (-3 * rs[0] + 4 * rs[1] - rs[2]) / (2 * h)
        if p in ("L", "V"):
            fd /= vals["a"] * 2 / vals["v"]
        got = rows[p]["dRe_dp"] if p in rows else 0.0
        assert got == pytest.approx(fd, rel=1e-5, abs=1e-9), (name, p)


def test_solve_numbers_first(tmp_path):
    """`report rigid-wheel -p m_c=20 --solve l`: one root, l = R√(3m_w/(2m_c)) = 0.0474341649 m (Eq. 3; the
    substituted quadratic is solved by its companion matrix, so 1e-12), verified on the axis, the negative
    and zero roots rejected, in < 10 s (it took 810 s); creep tyre κ = 200, l = 0.18 --solve v: the band
    v₁, v₂ equal the crossings found by stability_boundaries (1e-6: its bisection tolerance)."""
    import time
    t0 = time.time()
    rep = stability_report("rigid-wheel", {"m_c": 20.0}, solve_for="l", quick=True)
    res = rep.numeric["solve"]
    assert rep.numeric["section_runtime_s"]["solve"] < 10 and time.time() - t0 < 60
    assert [r["value"] for r in res["roots"]] == pytest.approx([rigid_wheel_l_cr(0.1, 3.0, 20.0)], rel=1e-12)
    assert res["roots"][0]["kind"] == "hopf" and abs(res["roots"][0]["eigenvalue"][0]) < 1e-8
    assert all(r["value"] <= 0 for r in res["rejected"])
    rep = stability_report("creep-tyre", {"kappa": 200.0, "l": 0.18}, solve_for="v", quick=True)
    got = [r["value"] for r in rep.numeric["solve"]["roots"]]
    b = stability_boundaries("creep-tyre", "v", 0.5, 400, {"kappa": 200.0, "l": 0.18})
    assert got == pytest.approx(sorted(c.value for c in b.crossings if c.kind == "hopf"), rel=1e-6)


def test_charts_at_the_report_parameters(tmp_path):
    """The chart is drawn at the report's parameters (here d_ψ = 0.3, not a hard-coded 0.1); the ODE
    boundary points lie on the closed form: with d_p = d_ψ = 0 every point has l = l_cr of Eq. (3) (1e-8 m:
    30 bisections of a 0.005 m cell), and the counts that occur are even (conjugate pairs)."""
    rep = stability_report("rigid-wheel", {"d_psi": 0.3}, quick=True)
    assert rep.numeric["chart"]["parameters"]["d_psi"] == 0.3
    rep = stability_report("rigid-wheel", quick=True)
    ch = rep.numeric["chart"]
    pts = [y for c in ch["curves"] for y in c["y"]]
    assert pts and max(abs(y - 0.15) for y in pts) < 1e-8
    assert all(int(k) % 2 == 0 for row in ch["unstable_count"] for k in row)


def test_chart_grid_and_marks(reports):
    """Grid values are round (L = 1 and the design's V, L on the grid of the full view), the design point
    and the paper's P are where they should be: P at V = 0.1319 (Eq. 18, four digits)."""
    from shimmy_fmu.report.stability_report import VIEWS
    for name in ("delay-tyre", "delay-tyre-eq17"):
        _, _, _, n = VIEWS[name].y
        ys = np.linspace(VIEWS[name].y[1], VIEWS[name].y[2], n)
        assert np.min(np.abs(ys - 1.0)) < 1e-12 and np.min(np.abs(ys - 3.0)) < 1e-12
        ys = reports[name][1]["chart"]["y"]["values"]
        assert np.min(np.abs(np.asarray(ys) - 1.0)) < 1e-12          # the quick grid too
        P = max(reports[name][1]["codim2"], key=lambda p: p["V"])
        assert P["V"] == pytest.approx(0.1319, abs=5e-5)


def test_eq17_report_complete(reports):
    """delay-tyre-eq17: every section ok (the simulation integrates Eq. 17 by the PS-method), its own D
    checked against its declared linear part (1e-12), the chart titled with its name, and on the first lobe
    (V-margin at L = 3) its l1 equals DDE-BIFTOOL's −0.766 on Eq. (17) (three digits, tests/
    test_delay_tyre_eq17.py) with the exact window's (subcritical) beside it."""
    d, data = reports["delay-tyre-eq17"]
    assert all(s["status"] == "ok" for s in data["sections"])
    assert data["characteristic_check"] < 1e-12
    assert any(c["name"] == "D" for c in data["closed_forms"])
    md = (d / "report.md").read_text()
    assert "delay-tyre-eq17 (fixed window" in json.dumps(data) or "fixed window" in md
    assert "not a delay-tyre declaration" not in md
    mV = next(m for m in data["verdict"]["margins"] if m["parameter"] == "V")
    assert mV["hopf"]["l1"] == pytest.approx(-0.766, abs=5e-4) and mV["hopf"]["criticality"] == "supercritical"
    assert mV["hopf"]["exact_window"]["criticality"] == "subcritical"
    assert "l1, exact moving window (model delay-tyre)" in md


def _prose(md: str) -> str:
    """report.md without its display formulas ($$ … $$) and code spans."""
    import re
    md = re.sub(r"\$\$.*?\$\$", "", md, flags=re.S)
    return re.sub(r"`[^`]*`", "", md)


@pytest.mark.parametrize("name", MODELS)
def test_markdown_is_commonmark_and_prose_is_for_readers(reports, name):
    """report.md parses as CommonMark (markdown-it-py) with no literal * left in the rendered text (every *
    is emphasis), balanced parentheses in every paragraph, no code identifiers (lam, extras[…], if_else) and
    λ, ψ written as letters."""
    mdit = pytest.importorskip("markdown_it", reason="markdown-it-py (the test extra) is not installed")
    import re
    d, data = reports[name]
    md = (d / "report.md").read_text()
    prose = _prose(md)
    tokens = mdit.MarkdownIt("commonmark").enable("table").parse(prose)
    text = [t.content for t in tokens if t.type == "inline"]
    for t in text:
        rendered = mdit.MarkdownIt("commonmark").enable("table").renderInline(t)
        plain = re.sub(r"<[^>]+>", "", rendered)
        assert "*" not in plain, (name, t[:200])
        # intervals (0, 10] and [0, inf) are not parentheses to balance
        plain = re.sub(r"[\(\[]\s*[-+\w.]+\s*,\s*[-+\w.]+\s*[\)\]]", "", plain)
        assert plain.count("(") == plain.count(")"), (name, plain[:300])
    for bad in ("extras[", "if_else", " lam ", "lam)", "(lam", "omega_over_alpha", "codim2_points"):
        assert bad not in prose, (name, bad)


def test_parameter_error_writes_nothing(tmp_path, capsys):
    """A bad parameter is reported before anything is written: no --out folder is left behind."""
    out = tmp_path / "never"
    assert main(["report", "rigid-wheel", "-p", "l=-1", "--out", str(out)]) == 2
    assert not out.exists()
    assert main(["report", "rigid-wheel", "--solve", "zz", "--out", str(out)]) == 2
    assert not out.exists()
    capsys.readouterr()


def test_section_times_in_report_json(reports):
    """report.json times every section (the summary included)."""
    for name, (_, data) in reports.items():
        ids = {s["id"] for s in data["sections"]}
        assert ids <= set(data["section_runtime_s"]), name


def test_pdf_skipped_without_chromium(tmp_path, capsys, monkeypatch):
    """--pdf where no Chromium is installed: the report is written and one line says why there is no PDF."""
    import shimmy_fmu.report.pdf as pdf
    monkeypatch.setattr(pdf, "chromium", lambda: None)
    out = tmp_path / "r"
    from shimmy_fmu.report.stability_report import layout
    rep = stability_report("rigid-wheel", out=out, quick=True)
    with pytest.raises(pdf.PdfUnavailable, match="chromium is not installed"):
        layout.write_report(rep, out, pdf="A4")
    assert (out / "index.html").exists() and not (out / "report.pdf").exists()


_OVERFLOW = r"""JSON.stringify([...document.querySelectorAll('math')].map(m => {
  const r = m.getBoundingClientRect(), box = m.closest('.eq') || m.parentElement, c = box.getBoundingClientRect();
  return [r.left >= c.left - 1 && r.right <= c.right + 1, Math.round(r.width), Math.round(c.width),
          (m.textContent || '').slice(0, 40)]; }))"""


def test_print_and_pdf_in_headless_chromium(reports, tmp_path):
    """As printed: at the A4 text width (182 mm = 688 CSS px) under print media no MathML box exceeds its
    container (on screen neither), the sidebar is hidden, and Chromium's printToPDF at A4 gives a multi-page
    PDF whose pages carry page numbers (pdftotext, when poppler is installed) and whose first page is not
    blank; the screenshots and PDFs are kept in the test's tmp folder for a look."""
    exe = _chromium()
    if exe is None:
        pytest.skip("chromium is not installed (Debian: apt-get install -y chromium)")
    pytest.importorskip("websocket", reason="websocket-client (the test extra) is not installed")
    import base64
    import shutil
    import subprocess
    seen = {}
    prof = tmp_path / "profile-print"
    prof.mkdir()
    page = _Page(exe, prof)              # one browser, the pages one after the other
    try:
        page.call("Page.enable")
        for name, (d, _) in reports.items():
            page.events = []
            page.call("Emulation.setEmulatedMedia", media="")       # no emulation, as a fresh page
            page.call("Page.navigate", url=(d / "index.html").resolve().as_uri())
            page.wait_for("Page.loadEventFired")
            screen = json.loads(page.call("Runtime.evaluate", expression=_OVERFLOW, returnByValue=True)["result"]["value"])
            (tmp_path / f"{name}-screen.png").write_bytes(base64.b64decode(
                page.call("Page.captureScreenshot", format="png")["data"]))
            page.call("Emulation.setEmulatedMedia", media="print")
            page.call("Emulation.setDeviceMetricsOverride", width=688, height=1000, deviceScaleFactor=1, mobile=False)
            page.call("Runtime.evaluate", expression="window.dispatchEvent(new Event('resize'))")
            printed = json.loads(page.call("Runtime.evaluate", expression=_OVERFLOW, returnByValue=True)["result"]["value"])
            nav = page.call("Runtime.evaluate", expression="getComputedStyle(document.querySelector('nav')).display",
                            returnByValue=True)["result"]["value"]
            page.call("Emulation.clearDeviceMetricsOverride")
            pdf = base64.b64decode(page.call("Page.printToPDF", paperWidth=8.27, paperHeight=11.69,
                                             preferCSSPageSize=False, printBackground=True)["data"])
            seen[name] = (screen, printed, nav, pdf)
    finally:
        page.close()
    for name in reports:
        screen, printed, nav, pdf = seen[name]
        assert screen and all(ok for ok, *_ in screen), (name, [x for x in screen if not x[0]][:5])
        assert printed and all(ok for ok, *_ in printed), (name, [x for x in printed if not x[0]][:5])
        assert nav == "none", name
        f = tmp_path / f"{name}-A4.pdf"
        f.write_bytes(pdf)
        assert pdf.startswith(b"%PDF") and pdf.count(b"/Type /Page") - pdf.count(b"/Type /Pages") >= 3, name
        if shutil.which("pdftotext"):
            txt = subprocess.run(["pdftotext", str(f), "-"], capture_output=True, text=True).stdout
            assert "page 1" in txt and "page 2" in txt and "Executive summary" in txt, name
        if shutil.which("pdftoppm"):
            subprocess.run(["pdftoppm", "-r", "40", "-f", "1", "-l", "1", "-png", str(f), str(tmp_path / name)],
                           check=True)
            from matplotlib import image
            png = next(tmp_path.glob(f"{name}*-1.png"))
            px = image.imread(str(png))[..., :3]
            assert px.std() > 0.05, f"{name}: blank first PDF page"


def test_pdf_with_a_long_temporary_folder(tmp_path, monkeypatch):
    """Chromium aborts ("Socket path too long") when its temporary folder's path leaves no room for its
    singleton socket within a Unix socket's 107 bytes; with TMPDIR 80 bytes long (a nested temporary
    folder, as under pytest in a benchmark's folder) the PDF is still printed, one page of the text given."""
    import tempfile

    import shimmy_fmu.report.pdf as pdf
    if pdf.chromium() is None:
        pytest.skip("chromium is not installed")
    deep = tmp_path / ("t" * max(1, 80 - len(str(tmp_path)) - 1))
    deep.mkdir()
    assert len(str(deep)) > pdf.MAX_CHROMIUM_TMPDIR
    monkeypatch.setenv("TMPDIR", str(deep))
    monkeypatch.setattr(tempfile, "tempdir", str(deep))
    out = pdf.html_to_pdf("<html><body><p>shimmy</p></body></html>", tmp_path / "one.pdf")
    data = out.read_bytes()
    assert data.startswith(b"%PDF") and data.count(b"/Type /Page") - data.count(b"/Type /Pages") == 1


@pytest.mark.parametrize("paper, size", [("A4", (595.9, 841.9)), ("Letter", (612.0, 792.0))])
def test_cli_pdf(tmp_path, capsys, paper, size):
    """`report --out DIR --pdf PAPER` prints DIR/report.pdf through headless Chromium at that paper size
    (the MediaBox, ±1 pt) or, without Chromium, says so (the other test).  `--quick` (a first look, the
    same closed forms): the page size does not depend on the chart's resolution."""
    if _chromium() is None:
        pytest.skip("chromium is not installed")
    import re
    out = tmp_path / "r"
    assert main(["report", "creep-tyre", "--out", str(out), "--pdf", paper, "--quick"]) == 0
    msg = capsys.readouterr().out
    assert "report.pdf" in msg
    pdf = (out / "report.pdf").read_bytes()
    box = re.search(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)\s*\]", pdf)
    assert box and float(box.group(1)) == pytest.approx(size[0], abs=1) and \
        float(box.group(2)) == pytest.approx(size[1], abs=1)


def test_summary_on_the_boundary_and_unstable():
    """At l = l_cr of Eq. (3) the rigid wheel is on the boundary (the critical pair's real part is rounding,
    ≤ 1e-9·|λ|); at l = 0.1 m < l_cr it is unstable with one pair, and its l-margin is +0.05 m (+50 %), the
    distance up to l_cr."""
    p = get_model("rigid-wheel").resolve({})
    l_cr = rigid_wheel_l_cr(p["R"], p["m_w"], p["m_c"])
    rep = stability_report("rigid-wheel", {"l": l_cr}, quick=True)
    assert rep.numeric["verdict"]["state"] == "on the boundary"
    rep = stability_report("rigid-wheel", {"l": 0.1}, quick=True)
    v = rep.numeric["verdict"]
    assert v["state"] == "unstable" and v["unstable_count"] == 2
    ml = next(m for m in v["margins"] if m["parameter"] == "l")
    assert ml["margin"] == pytest.approx(l_cr - 0.1, rel=1e-9) and ml["margin_percent"] == pytest.approx(50.0)
    md = to_markdown(rep)
    assert "UNSTABLE at the design point (l = 0.1)" in md


def test_symbolic_cache_gives_the_derivation(tmp_path, monkeypatch):
    """The cached characteristic function is the derivation itself: every expression's srepr equal (exact),
    the value check recomputed at the given values equal to the derivation's (1e-15 absolute: the same
    floating-point evaluation).  The first call, into an empty cache, returns the derivation
    (delay_tyre_characteristic's own result, ``cached`` False), so it is the reference (as in the ODE test
    below; a third derivation cost ~5 s and compared the same objects)."""
    from shimmy_fmu.analysis.symbolic import DelayCharacteristic
    from shimmy_fmu.report.stability_report.symcache import delay_characteristic_cached
    monkeypatch.setenv("SHIMMY_FMU_SYMBOLIC_CACHE", str(tmp_path))
    m = get_model("delay-tyre")
    ref = delay_characteristic_cached(m, {"L": 2.0})
    b = delay_characteristic_cached(m, {"L": 2.0})
    assert isinstance(ref, DelayCharacteristic) and not ref.cached and b.cached
    for k in ("q_linear", "D_phys", "D", "L_of_omega", "V2_of_omega", "V_of_omega", "D_inf", "paper_difference"):
        assert sp.srepr(getattr(b, k)) == sp.srepr(getattr(ref, k)), k
    assert b.limits == ref.limits and abs(b.check - ref.check) < 1e-15


def test_ode_symbolic_cache_gives_the_derivation(tmp_path, monkeypatch):
    """The ODE models' cached derivations are the derivations themselves: the first call derives
    (symbolic_stability_report, model_equations) and stores; the second reads the entry, and its Jacobian,
    det(λI − A), Hurwitz minors, boundary, symbols and the switch decisions of the creep tyre's
    linearisation (its creep law's saturation) have srepr equal to the derivation's (exact); so have the
    equations of motion.  An entry whose recorded switch decision no longer holds at the values asked
    (here: the stored decision flipped by hand) is not used: the derivation runs again."""
    import json as _json

    import shimmy_fmu.analysis.symbolic as symbolic
    from shimmy_fmu.report.stability_report.symcache import model_equations_cached, stability_report_cached
    monkeypatch.setenv("SHIMMY_FMU_SYMBOLIC_CACHE", str(tmp_path))
    m = get_model("creep-tyre")
    vals = m.resolve({})
    # l and a symbolic: a small derivation that still decides a switch (the creep law at q0 = 0) at vals
    fixed = {k: v for k, v in vals.items() if k not in ("l", "a")}
    a = stability_report_cached(m, fixed, solve_for="l", values=vals)
    b = stability_report_cached(m, fixed, solve_for="l", values=vals)
    assert not a.cached and b.cached and a.branches
    assert sp.srepr(b.jacobian) == sp.srepr(a.jacobian)
    for k in ("charpoly", "hurwitz", "boundary"):
        assert [sp.srepr(e) for e in getattr(b, k)] == [sp.srepr(e) for e in getattr(a, k)], k
    assert [(sp.srepr(x.condition), x.holds) for x in b.branches] == \
        [(sp.srepr(x.condition), x.holds) for x in a.branches]
    assert b.symbols == a.symbols and b.states == a.states and b.fixed == a.fixed == fixed and b.boundary
    (f,) = [p for p in tmp_path.iterdir() if p.name.startswith("ode-stability-")]
    raw = _json.loads(f.read_text())
    for row in raw["D"]:
        if row[0] == "branches":
            row[1][0][1] = not row[1][0][1]       # the decision the entry was derived with, flipped
    f.write_text(_json.dumps(raw))
    calls = []
    monkeypatch.setattr(symbolic, "symbolic_stability_report", lambda *a_, **k_: calls.append(1) or a)
    c = stability_report_cached(m, fixed, solve_for="l", values=vals)
    assert calls == [1] and not c.cached
    e1, e2 = model_equations_cached(m), model_equations_cached(m)
    assert [(e.state, sp.srepr(e.expr), e.lhs_tex, e.lhs_mathml, e.note) for e in e2] == \
        [(e.state, sp.srepr(e.expr), e.lhs_tex, e.lhs_mathml, e.note) for e in e1]
    assert len([p for p in tmp_path.iterdir() if p.name.startswith("ode-equations-")]) == 1


def test_solve_transcendental_delay_tyre():
    """--solve on the delay tyre (D(iω) = 0 is transcendental in L): L = 1 exactly (k(L) = 0, Eq. 10 with
    σ = 0) is among the roots, and at every root (L_c, with V_c where the path meets it) λ = iω is a root of
    the hand-written D of known_answers (1e-9: Newton-converged crossings)."""
    rep = stability_report("delay-tyre", solve_for="L", quick=True)
    res = rep.numeric["solve"]
    vals = [r["value"] for r in res["roots"]]
    assert min(abs(v - 1.0) for v in vals) < 1e-12 and not res["rejected"]
    m = get_model("delay-tyre")
    for r in res["roots"][:6]:
        Vc = m.alias_values(m.resolve({"L": r["value"]}))["V"]
        assert abs(tyre_D(1j * r["omega"], Vc, r["value"])) < 1e-9, r
