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

import pytest
import sympy as sp

from known_answers import rigid_wheel_l_cr, tyre_D, tyre_root
from shimmy_fmu.analysis import linear_stability, stability_boundaries
from shimmy_fmu.cli import main
from shimmy_fmu.equations import get_model
from shimmy_fmu.report.stability_report import stability_report, write_report


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """One quick report per model (closed forms are those of the full report), written as files."""
    out = {}
    for name in ("rigid-wheel", "creep-tyre", "delay-tyre"):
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
        assert data["closed_forms"], name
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
        for need in ("model", "parameters", "linearisation", "chart", "hopf", "orbits", "codim2", "simulation"):
            assert need in ids, (name, need)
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
    (["report", "delay-tyre", "--solve", "L"], "--solve"),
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
    import shutil
    return shutil.which("chromium") or shutil.which("chromium-browser")


class _Page:
    """A headless chromium with one page, driven over the Chrome DevTools protocol (websocket-client:
    a small pure-Python client; the protocol is the browser's own, so no driver binary is needed)."""

    def __init__(self, exe, tmp):
        import subprocess
        import time
        import urllib.request
        import websocket
        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp}", "--remote-debugging-port=0", "--remote-allow-origins=*",
             "--window-size=1280,1600", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = tmp / "DevToolsActivePort"
        for _ in range(300):
            if port_file.exists() and port_file.read_text().strip():
                break
            time.sleep(0.1)
        port = int(port_file.read_text().split()[0])
        targets = json.loads(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10).read())
        page = next(t for t in targets if t["type"] == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=30, suppress_origin=True)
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
    for name, (d, _) in reports.items():
        prof = tmp_path / f"profile-{name}"
        prof.mkdir()
        page = _Page(exe, prof)
        try:
            for dom in ("Page", "Network", "Runtime", "Log"):
                page.call(f"{dom}.enable")
            url = (d / "index.html").resolve().as_uri()
            page.call("Page.navigate", url=url)
            page.wait_for("Page.loadEventFired")
            probe = json.loads(page.call("Runtime.evaluate", expression=_PROBE, returnByValue=True)["result"]["value"])
            shot = base64.b64decode(page.call("Page.captureScreenshot", format="png")["data"])
            events = list(page.events)
        finally:
            page.close()
        requests = [e["params"]["request"]["url"] for e in events if e.get("method") == "Network.requestWillBeSent"]
        assert requests and all(u.startswith(d.resolve().as_uri()) for u in requests), (name, requests)
        errors = [e for e in events if e.get("method") == "Runtime.exceptionThrown"
                  or (e.get("method") == "Runtime.consoleAPICalled" and e["params"]["type"] == "error")
                  or (e.get("method") == "Log.entryAdded" and e["params"]["entry"]["level"] == "error")
                  or e.get("method") == "Network.loadingFailed"]
        assert not errors, (name, errors)
        assert probe["mathml"], "this chromium has no MathML support"
        assert len(probe["maths"]) >= 5 and all(w > 0 and h > 0 for w, h in probe["maths"]), name
        assert probe["fracs"] and all(probe["fracs"]), name
        assert "\\frac" not in probe["text"] and "\\left" not in probe["text"] and "$$" not in probe["text"]
        assert probe["imgs"] and all(ok and w > 0 for _, ok, w in probe["imgs"]), (name, probe["imgs"])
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
