r"""The shimmy verdict of co-simulation scenarios (shimmy_fmu.harness.verdict, issue 10 sec. 3 and 9)
against known answers, and sweeps on Dask against serial runs.

Known answers (independent of the code under test):

* **Creep tyre on the caster** (examples/scenarios/creep_tyre_on_caster.toml): straight running
  loses stability at l_cr = a + σ = 0.2 m (Stépán 1998, Eq. 10), whatever the speed.
  Gauss–Seidel at 0.1 ms moves it by +0.0003 % (issue 10); the growth-rate fits are good to
  ~3e-3 1/s against a slope dσ/dl ≈ −200 1/(s m), i.e. 1.5e-5 m: tolerance 0.1 % (2e-4 m).
* **Delay tyre on the caster at L = 3** (examples/scenarios/delay_tyre_on_caster.toml): the first
  boundary of the linear DDE (17) by its D-subdivision closed form: with κ = 0,
  D(iω) = −V²ω² + 1 − k G(iω), G(λ) = (L − 1)(1 − e^{−λ})/λ − 2e^{−λ}/λ + 2(1 − e^{−λ})/λ²
  (tests/known_answers.py), so Im G(iω) = 0 fixes ω (not depending on V) and
  V² = (1 − k Re G(iω))/ω²; the first boundary is the largest such V (0.2098, issue 10); in
  physical units v = 2aαV.  The co-simulation's Gauss–Seidel coupling has direct feedthrough
  (the tyre force depends on the current pose), so its error is first order in the step; the
  verdict runs at 1 ms and 0.5 ms (fast) and its Richardson value is compared within 0.5 %
  (measured: +0.06 %; the finer onset itself is +1.2 % off, which the test also checks against
  the first-order estimate 0.5 ms × 2.3 %/ms).
* **Jacobi at 1 ms** (examples/scenarios/jacobi_coarse_step.toml) is flagged by the master's
  coarse-step warning: the verdict refuses (status "error", no onset).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).parent))
from known_answers import tyre_D, tyre_k  # noqa: E402

from shimmy_fmu.harness.verdict import growth_rate, shimmy_verdict  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "examples" / "scenarios"


def test_growth_rate_of_a_damped_oscillation_is_exact():
    """y = 0.3 + A e^{σt} cos(ωt + φ): the half-cycle amplitudes grow exactly as e^{σt} (the offset
    cancels), up to the parabolic refinement of the extrema (error O((ωΔt)²)·σ/ω, here < 1e-4
    relative with 2000 samples per period); the fit error reported is at that level."""
    for sigma in (-3.0, 0.0, 2.5):
        t = np.linspace(0, 2.0, 40001)
        y = 0.3 + 0.01 * np.exp(sigma * t) * np.cos(60 * t + 0.4)
        g = growth_rate(t, y)
        assert g.status == "ok"
        assert abs(g.rate - sigma) < 1e-3 + 1e-4 * abs(sigma), (sigma, g)
        assert g.rate_error < 1e-3
        assert g.omega == pytest.approx(60, rel=1e-3)
    g = growth_rate(t, np.exp(-t))
    assert g.status != "ok" and "too few oscillations" in g.status


def _delay_first_boundary(L):
    """(V, ω) of the largest-V root of Im G(iω) = 0 (module docstring), ω in units of 1/T."""
    k = tyre_k(L)

    def G(w):
        lam = 1j * w
        e = np.exp(-lam)
        return (L - 1) * (1 - e) / lam - 2 * e / lam + 2 * (1 - e) / lam ** 2

    ws = np.linspace(0.05, 60, 20000)
    im = np.imag(G(ws))
    best = None
    for i in np.flatnonzero(np.sign(im[:-1]) != np.sign(im[1:])):
        w = brentq(lambda x: np.imag(G(x)), ws[i], ws[i + 1], xtol=1e-14)
        v2 = (1 - k * np.real(G(w))) / w ** 2
        if v2 > 0 and (best is None or v2 > best[0] ** 2):
            best = (math.sqrt(v2), w)
    V, w = best
    assert abs(tyre_D(1j * w, V, L)) < 1e-10
    return V, w


def test_creep_tyre_on_caster_onset_is_a_plus_sigma():
    """Paper Eq. (10): l_cr = a + σ = 0.2 m within 0.1 % (module docstring); two macro steps
    (0.2 and 0.1 ms) agree to 0.01 %; the in-process analysis reports the same boundary."""
    import tomllib

    data = tomllib.loads((SCEN / "creep_tyre_on_caster.toml").read_text())
    v = shimmy_verdict(data, "car.l", 0.15, 0.3, steps=[2e-4, 1e-4], base_dir=SCEN)
    d = v.to_dict()
    assert v.status in ("ok", "warning"), v.message
    assert d["onset"] == pytest.approx(0.2, rel=1e-3), d
    assert d["uncertainty"] < 2e-4
    assert abs(d["step_convergence"]["relative_change"]) < 1e-4
    assert d["analytic"]["onset"] == pytest.approx(0.2, rel=1e-9)
    rates = dict((round(x, 6), r) for x, r, e in d["growth"])
    assert all(set(g) <= set(d) for g in [("onset", "uncertainty", "parameter", "growth", "step_convergence",
                                           "warnings")])
    assert d["parameter"] == "car.l" and len(rates) >= 3
    json.dumps(d)   # the contract is JSON


def test_delay_tyre_on_caster_onset_is_the_d_subdivision_boundary():
    """L = 3: the first boundary V from the D-subdivision closed form (module docstring), in
    physical units v = 2aαV with α² = 2ac(l² + a²/3)/I_A; the Richardson value of the verdict at
    1 and 0.5 ms within 0.5 %; the finer onset within 1.2 × the first-order error estimate."""
    a, l, c, I_A = 0.05, 0.15, 2.0e5, 0.5
    V, _ = _delay_first_boundary(l / a)
    assert V == pytest.approx(0.2098, abs=1e-4)   # the value issue 10 quotes
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    v_cr = 2 * a * alpha * V
    v = shimmy_verdict(SCEN / "delay_tyre_on_caster.toml", "car.v", 0.58, 0.7, steps=[1e-3, 5e-4])
    d = v.to_dict()
    assert d["onset"] is not None, d
    ext = d["step_convergence"]["extrapolated"]
    assert ext == pytest.approx(v_cr, rel=5e-3), (ext, v_cr, d["step_convergence"])
    # first order: the finer onset is off by about as much as it moved from the coarser one
    err = d["onset"] - v_cr
    assert abs(err) < 1.5 * abs(d["step_convergence"]["change"]) + 5e-3 * v_cr
    assert d["analytic"]["onset"] == pytest.approx(v_cr, rel=1e-6)


def test_jacobi_too_coarse_gives_no_verdict():
    """Jacobi at 1 ms (the issue's wrong-verdict case): the master's coarse-step warning makes the
    verdict refuse, naming the step, instead of reporting an onset."""
    v = shimmy_verdict(SCEN / "jacobi_coarse_step.toml", "car.l", 0.15, 0.3, steps=[1e-3])
    assert v.status == "error" and v.onset is None
    assert "too coarse" in v.message
    assert v.to_dict()["onset"] is None and v.to_dict()["reason"]


def test_cli_verdict_json_and_bad_input(tmp_path):
    """`shimmy-fmu verdict ... --json` prints the contract (no sign change: onset null with a
    reason); bad input is one line and exit 2."""
    exe = [sys.executable, "-m", "shimmy_fmu.cli", "verdict"]
    r = subprocess.run(exe + [str(SCEN / "creep_tyre_on_caster.toml"), "--vary", "car.l", "--range", "0.22:0.3",
                              "--steps", "2e-4", "--json"], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)  # not the checkout: its shimmy_fmu/ folder would shadow the installed package
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["onset"] is None and "no sign change" in d["reason"] and len(d["growth"]) == 2
    for bad in (["--range", "0.3:0.1"], ["--range", "x"], ["--steps", "-1"]):
        args = [str(SCEN / "creep_tyre_on_caster.toml"), "--vary", "car.l", "--range", "0.1:0.3"]
        args = args[:3] + bad if bad[0] == "--range" else args + bad
        r = subprocess.run(exe + args, capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert r.returncode == 2 and r.stderr.startswith("shimmy-fmu: error:") and len(r.stderr.splitlines()) == 1, \
            (bad, r.stderr)


def test_sweep_on_two_worker_local_cluster_equals_serial():
    """Issue 10 sec. 3: a sweep is one task per run on a LocalCluster (two worker processes here);
    the scenario and FMU files travel with the tasks; results come back in order and equal the
    serial run's bit for bit (deterministic runs)."""
    pytest.importorskip("dask.distributed")
    from shimmy_fmu.harness.sweep import sweep

    vals = [0.21, 0.18, 0.2]
    scen = SCEN / "creep_tyre_on_caster.toml"
    serial = sweep(scen, "car.l", vals, 4e-4, serial=True)
    dist = sweep(scen, "car.l", vals, 4e-4, workers=2)
    assert [r.value for r in dist] == vals
    assert [(r.rate, r.rate_error, r.status) for r in dist] == [(r.rate, r.rate_error, r.status) for r in serial]
    assert serial[1].rate > 0 > serial[0].rate


def test_compiled_stepper_without_stop_time_matches_python():
    """The same co-simulation (delay tyre on the caster, Gauss–Seidel at 1 ms, v = 0.68 m/s) with the
    caster FMU built with the compiled and with the Python Dormand–Prince (both rtol 1e-8), the host
    passing no stop time: the growth rates must agree to their fit errors (two implementations of
    the same scheme, same step cap integrator.H_MAX).  Before the cap: −0.0550 (c) against −0.2681
    (python; also what the compiled stepper gave when a stop time was passed), the compiled
    stepper's step having grown to ~1e164 s without a stop time."""
    from shimmy_fmu.harness import load_scenario, run_scenario

    rates = []
    for stepper in ("c", "python"):
        s = load_scenario(SCEN / "delay_tyre_on_caster.toml", {"car.v": 0.68})
        s.experiment.step = 1e-3
        s.fmus["car"].stepper = stepper
        r = run_scenario(s)
        rates.append(growth_rate(r.time, r["car.psi"]))
    assert abs(rates[0].rate - rates[1].rate) < 5 * (rates[0].rate_error + rates[1].rate_error), rates
