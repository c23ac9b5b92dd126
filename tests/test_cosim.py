"""The co-simulation master (issue 10 sec. 2): exchange semantics of Jacobi, Gauss–Seidel and
iterative coupling against exact recurrences; the towed wheel as two FMUs against the in-process
simulation; order independence of Jacobi; the coarse-coupling warning; FMU log formatting and
status handling; CSV streaming that survives a killed run.

FMUs: "probe" (tests/c_fmu/probe.c, an exactly stepped first-order lag
x(t+h) = u + (x - u) e^{-h/tau}, y = x, z = gain*u) gives closed-form answers; the creep tyre
(tyre FMU) and the caster vehicle (generic FMU) make the towed wheel of Stepan 1998 Sec. 4."""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cosim_common import build_probe, compiler, probe_scenario, scenario_cache, towed

from shimmy_fmu.harness import load_scenario, run_scenario, validate_scenario

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler (cc/gcc) for the probe test FMU")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return scenario_cache(tmp_path_factory)


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    if compiler() is None:
        pytest.skip("no C compiler for the probe FMU")
    d = tmp_path_factory.mktemp("probe")
    return build_probe(d, "probe_c")


def _run(d, cache=None, base_dir=None, **kw):
    return run_scenario(load_scenario(d, cache_dir=cache, base_dir=base_dir), **kw)


# -- exchange semantics, exact -------------------------------------------------------------------
def _lag(x, u, e):
    return u + (x - u) * e


@needs_cc
def test_jacobi_and_gauss_seidel_exchange_semantics(probe):
    """Two probes in a loop (a.y -> b.u, b.y -> a.u), tau = 0.1, h = 0.01, x_a(0) = 1.  With
    e = exp(-h/tau) the schemes are exact recurrences (the probe steps its lag exactly):
    Jacobi    xa' = lag(xa, xb), xb' = lag(xb, xa)           (both read the previous point)
    G.-S. a,b xa' = lag(xa, xb), xb' = lag(xb, xa')          (b reads a's new output)
    The harness must reproduce them to rounding (1e-15)."""
    e = math.exp(-0.01 / 0.1)
    n = 30
    for alg in ("jacobi", "gauss-seidel"):
        d = probe_scenario(probe, probe, [["a.y", "b.u"], ["b.y", "a.u"]], start_a={"x0": 1.0}, algorithm=alg,
                           order=["a", "b"])
        d["record"] = ["a.y", "b.y"]
        r = _run(d, base_dir=probe.parent)
        xa, xb = [1.0], [0.0]
        for _ in range(n):
            a1 = _lag(xa[-1], xb[-1], e)
            b1 = _lag(xb[-1], xb and (xa[-1] if alg == "jacobi" else a1), e)
            xa.append(a1)
            xb.append(b1)
        assert r.status == "ok", r.warnings
        assert np.allclose(r["a.y"], xa, rtol=0, atol=1e-15) and np.allclose(r["b.y"], xb, rtol=0, atol=1e-15), alg


@needs_cc
def test_iterative_coupling_reaches_the_implicit_fixed_point(probe):
    """Iterative coupling holding end values solves, per step, xa' = lag(xa, xb'), xb' = lag(xb, xa'):
    a 2x2 linear system, xa' = (xa e + (1-e)(xb e + (1-e) xa')) ... solved here in closed form:
    xa' = (e xa + (1-e) e xb) / (1 - (1-e)^2), xb' = e xb + (1-e) xa'.  The fixed-point iteration
    converges linearly with rate (1-e)^2 ~ 0.009, so tolerance 1e-12 is met in a few iterations;
    the samples agree to 1e-11."""
    e = math.exp(-0.01 / 0.1)
    d = probe_scenario(probe, probe, [["a.y", "b.u"], ["b.y", "a.u"]], start_a={"x0": 1.0}, algorithm="iterative",
                       tolerance=1e-12, abs_tolerance=1e-14)
    d["record"] = ["a.y", "b.y"]
    r = _run(d, base_dir=probe.parent)
    xa, xb = [1.0], [0.0]
    for _ in range(30):
        a1 = (e * xa[-1] + (1 - e) * e * xb[-1]) / (1 - (1 - e) ** 2)
        xb.append(e * xb[-1] + (1 - e) * a1)
        xa.append(a1)
    assert r.status == "ok", r.warnings
    assert np.allclose(r["a.y"], xa, atol=1e-11) and np.allclose(r["b.y"], xb, atol=1e-11)
    its = [it for _, it, _ in r.extra["residuals"]]
    assert len(its) == 30 and min(its) >= 2 and r.extra["not_converged"] == 0
    assert all(res <= 1.0 for _, _, res in r.extra["residuals"])


@needs_cc
def test_perturbation_step_on_an_unconnected_input(probe):
    """u = 0 (start) plus a step of 2 from t = 0.1: y = 0 up to 0.1, then 2 (1 - e^{-(t - 0.1)/tau})
    exactly (tau = 0.1; the step starts on a communication point)."""
    d = probe_scenario(probe)
    d["perturbation"] = {"input": "a.u", "shape": "step", "amplitude": 2.0, "t_start": 0.1}
    d["record"] = ["a.y"]
    r = _run(d, base_dir=probe.parent)
    t = r.time
    ref = np.where(t <= 0.1 + 1e-12, 0.0, 2 * (1 - np.exp(-(t - 0.1) / 0.1)))
    assert np.allclose(r["a.y"], ref, atol=1e-13)
    assert any(p.rule == "unconnected" and "perturbation" in p.message
               for p in validate_scenario(load_scenario(d, base_dir=probe.parent)))


# -- the towed wheel -----------------------------------------------------------------------------
def _monolithic(l, psi0, T):
    from shimmy_fmu.analysis.simulate import simulate
    return simulate("creep-tyre", {"l": l}, init={"psi": psi0}, t_end=T,
                    options={"dt_out": 5e-5, "rtol": 1e-10, "atol": 1e-12})


def _err(r, ref):
    j = np.searchsorted(ref.t, r.time - 1e-12)
    assert np.allclose(ref.t[j], r.time, atol=1e-12)
    return float(np.max(np.abs(r["car.psi"] - ref.states["psi"][j])))


def test_gauss_seidel_reproduces_the_in_process_towed_wheel(cache):
    """Creep tyre FMU + caster FMU, Gauss–Seidel, against the monolithic in-process simulation of
    the same towed wheel (creep-tyre model, l = 0.21, psi(0) = 0.01; a second method: one ODE, one
    integrator at rtol 1e-10).  The coupling error is first order in the step (held inputs):
    halving h halves it (observed order 1 +- 0.25), and at h = 5e-5 it is below 1 % of psi(0)."""
    T = 0.1
    ref = _monolithic(0.21, 0.01, T)
    errs = {}
    for h in (1e-4, 5e-5):
        r = _run(towed("gauss-seidel", h, T, l=0.21, psi0=0.01), cache)
        assert r.status == "ok", r.warnings
        errs[h] = _err(r, ref)
    order = math.log(errs[1e-4] / errs[5e-5]) / math.log(2)
    assert abs(order - 1) < 0.25, errs
    assert errs[5e-5] < 1e-4


def test_iterative_midpoint_is_second_order_gauss_seidel_first(cache):
    """Iterative coupling with midpoint inputs cancels the held-input error to first order: against
    the monolithic simulation (as above; FMU tolerances 1e-12 so that the coupling error is what
    is measured) its error falls 4x per halving of h (observed order >= 1.6), Gauss–Seidel's 2x
    (order 1 +- 0.3), over the first 6 ms.  Only there: after the tyre's first non-smooth
    transition of its contact law both are first order (an event inside a macro step is missed
    by O(h) by any input-holding scheme; measured, not asserted).  Every macro step converges."""
    T = 0.006
    ref = _monolithic(0.21, 0.01, T)
    tight = {"rtol": 1e-12, "atol": 1e-14}
    e = {}
    for alg, kw in (("gauss-seidel", {}), ("iterative", {"inputs": "midpoint", "tolerance": 1e-10,
                                                         "abs_tolerance": 1e-12})):
        for h in (2e-4, 1e-4):
            d = towed(alg, h, T, l=0.21, tyre_start=tight, **kw)
            d["fmus"]["car"]["start"].update(tight)
            r = _run(d, cache)
            if alg == "iterative":
                assert r.extra["not_converged"] == 0 and min(x for _, x, _ in r.extra["residuals"]) >= 2
            e[alg, h] = _err(r, ref)
    o_gs = math.log2(e["gauss-seidel", 2e-4] / e["gauss-seidel", 1e-4])
    o_it = math.log2(e["iterative", 2e-4] / e["iterative", 1e-4])
    assert abs(o_gs - 1) < 0.3 and o_it > 1.6, e
    assert e["iterative", 1e-4] < 0.1 * e["gauss-seidel", 1e-4], e


def test_jacobi_does_not_depend_on_the_fmu_order(cache):
    """With direct feedthrough (tyre damping kappa = 500 makes Fy depend on the yaw rate input) an
    exchange that reads and writes FMU by FMU depends on the order.  Jacobi reads every output
    before setting any input: swapping the FMUs gives bit-identical results.  (Gauss–Seidel's
    order does matter: the two orders differ, which shows the test can see an order effect.)"""
    runs = [_run(towed("jacobi", 1e-4, 0.05, l=0.21, tyre_start={"kappa": 500.0}, first=f), cache)
            for f in ("car", "tyre")]
    for k in ("car.psi", "car.Omega", "tyre.Fy"):
        assert np.array_equal(runs[0][k], runs[1][k]), k
    gs = [_run(towed("gauss-seidel", 1e-4, 0.05, l=0.21, tyre_start={"kappa": 500.0}, order=o), cache)
          for o in (["car", "tyre"], ["tyre", "car"])]
    amp = np.max(np.abs(gs[0]["car.psi"]))
    assert np.max(np.abs(gs[0]["car.psi"] - gs[1]["car.psi"])) > 1e-4 * amp


def test_gauss_seidel_order_comes_from_the_feedthrough_graph(cache):
    """The caster's outputs depend on its state only, the tyre's force on its inputs: the derived
    order steps the caster first whatever the declaration order."""
    s = load_scenario(towed("gauss-seidel", first="tyre"), cache_dir=cache)
    validate_scenario(s)
    assert s._info["plan"]["order"] == ["car", "tyre"]
    assert s._info["plan"]["backward_feedthrough"] is False


def test_coarse_coupling_is_flagged_for_jacobi_at_1ms_not_gauss_seidel_at_01ms(cache):
    """l = 0.21 > l_cr = a + sigma = 0.2 (paper Eq. 10): straight running is stable, the linearised
    model's rightmost eigenvalues are -1.89 +- 198.8i (linear_stability, a second method).
    Jacobi at 1 ms makes the co-simulated wheel grow (the wrong verdict) and must say the step is
    too coarse (omega h ~ 0.2 rad of loop delay); Gauss–Seidel at 0.1 ms (phase error
    (omega h)^2/2 ~ 2e-4 rad) must not, and its estimated dominant frequency is the eigenvalue's
    imaginary part within 3 % (FFT of 0.3 s: bins of 21 rad/s, refined by parabolic
    interpolation).  The harness knows this pair (analytic_omega, from linear_stability); the
    estimate from the response alone must reach the same verdicts."""
    from shimmy_fmu.harness.cosim import analytic_omega, coarse_step_problem
    from shimmy_fmu.analysis import linear_stability

    lam = linear_stability("creep-tyre", {"l": 0.21}).eigenvalues[0]
    assert lam.real < 0
    jac = _run(towed("jacobi", 1e-3, 0.3, l=0.21, psi0=0.002), cache)
    psi = jac["car.psi"]
    assert np.max(np.abs(psi[-50:])) > 2 * np.max(np.abs(psi[:50]))     # grows: the wrong verdict
    assert jac.status == "warning" and jac.extra.get("coarse_step")
    w = [x for x in jac.warnings if "[coarse-step]" in x]
    assert len(w) == 1 and "use step <=" in w[0]
    gs = _run(towed("gauss-seidel", 1e-4, 0.3, l=0.21, psi0=0.002), cache)
    assert not gs.extra.get("coarse_step") and not [x for x in gs.warnings if "coarse" in x]
    s_gs = load_scenario(towed("gauss-seidel", 1e-4, 0.3, l=0.21), cache_dir=cache)
    assert analytic_omega(s_gs) == pytest.approx(abs(lam.imag), rel=1e-12)
    assert gs.extra["omega_estimated"] == pytest.approx(abs(lam.imag), rel=0.03)
    s_j = load_scenario(towed("jacobi", 1e-3, 0.3, l=0.21), cache_dir=cache)
    validate_scenario(s_j)
    validate_scenario(s_gs)
    assert coarse_step_problem(s_j, jac.extra["omega_estimated"], "estimated") is not None
    assert coarse_step_problem(s_gs, gs.extra["omega_estimated"], "estimated") is None


# -- FMU messages and status -----------------------------------------------------------------------
@needs_cc
def test_fmu_messages_are_formatted_warnings_counted_errors_stop(probe):
    """probe logs printf-style messages with arguments (probe.c): a warning at warn_at (and returns
    fmi2Warning), an error at fail_at (fmi2Error), a discard at discard_at (fmi2Discard).  The log holds the formatted text, a warning
    raises the status to "warning", the error stops the run naming FMU, call and time and keeps
    the samples up to there."""
    conn = [["a.y", "b.u"], ["b.y", "a.u"]]
    d = probe_scenario(probe, probe, conn, start_a={"x0": 1.0, "warn_at": 0.095})
    r = _run(d, base_dir=probe.parent)
    assert r.status == "warning"
    msgs = [m for inst, st, _, m in r.log if inst == "a" and st == 1]
    assert msgs == ["step 10: t = 0.1000 reached warn_at = 0.095 (x = %.6g)" % r["a.y"][10]]
    assert any("FMU 'a': 1 call(s) returned fmi2Warning, 1 warning message(s)" in w for w in r.warnings)
    d = probe_scenario(probe, probe, conn, start_a={"x0": 1.0}, start_b={"fail_at": 0.245})
    r = _run(d, base_dir=probe.parent)
    assert r.status == "error"
    assert "FMU 'b': fmi2DoStep returned fmi2Error at t=0.24" in r.message
    assert "step 25 from t = 0.2400" in r.message and "%" not in r.message
    assert r.time[-1] == pytest.approx(0.24) and len(r.time) == 25 and np.all(np.isfinite(r["a.y"]))
    d = probe_scenario(probe, probe, conn, start_a={"x0": 1.0, "discard_at": 0.145})
    r = _run(d, base_dir=probe.parent)
    assert r.status == "error" and "FMU 'a': fmi2DoStep returned fmi2Discard at t=0.14" in r.message
    assert "step 15 from t = 0.1400 discarded (discard_at = 0.145)" in r.message and len(r.time) == 15


@needs_cc
def test_output_interval_samples_every_kth_step(probe):
    """output_interval = 5 steps: the samples are every fifth of the full run's, at t = 5 k h."""
    conn = [["a.y", "b.u"], ["b.y", "a.u"]]
    full = _run(probe_scenario(probe, probe, conn, start_a={"x0": 1.0}), base_dir=probe.parent)
    every = _run(probe_scenario(probe, probe, conn, start_a={"x0": 1.0}, output_interval=0.05), base_dir=probe.parent)
    assert np.allclose(every.time, full.time[::5], rtol=0, atol=1e-15)
    assert np.array_equal(every["a.y"], full["a.y"][::5]) and every.steps == full.steps == 30


# -- CSV streaming -------------------------------------------------------------------------------
@needs_cc
def test_csv_is_streamed_and_a_killed_run_leaves_usable_data(probe, tmp_path):
    """A long run in a subprocess is killed (SIGKILL) once its CSV holds 2000 rows: the rows written
    are complete (except possibly the last line) and are the known answer y = 1 - e^{-t/tau}
    (u = 1, tau = 100; the probe steps exactly, rounding aside) at t = k h."""
    shutil.copy(probe, tmp_path / "probe.fmu")
    (tmp_path / "long.toml").write_text(
        'record = ["a.y"]\n[experiment]\nt_end = 1e5\nstep = 1e-3\nalgorithm = "jacobi"\n'
        '[fmus.a]\npath = "probe.fmu"\nstart = { u = 1.0, tau = 100.0 }\n')
    out = tmp_path / "o"
    p = subprocess.Popen([sys.executable, "-m", "shimmy_fmu.cli", "cosim", str(tmp_path / "long.toml"), "--out",
                          str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    csv = out / "results.csv"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline:
            if csv.exists() and csv.read_text().count("\n") > 2000:
                break
            time.sleep(0.2)
    finally:
        os.kill(p.pid, signal.SIGKILL)
        p.wait()
    assert p.returncode == -signal.SIGKILL
    text = csv.read_text()
    lines = text.split("\n")
    assert lines[0] == "time,a.y"
    rows = [ln for ln in lines[1:-1]]            # the last element is "" or a partial line
    data = np.array([[float(x) for x in ln.split(",")] for ln in rows])
    assert len(data) > 2000
    k = np.arange(len(data))
    assert np.allclose(data[:, 0], k * 1e-3, rtol=0, atol=1e-12)
    # the recurrence is exact up to a few ulps per step: n steps, |y| <= 1 -> atol n * 1e-15
    assert np.allclose(data[:, 1], 1 - np.exp(-data[:, 0] / 100.0), rtol=0, atol=len(data) * 1e-15)


@needs_cc
def test_adaptive_macro_steps_follow_the_coupling_residual(probe):
    """Adaptive iterative coupling on the probe loop: the step shrinks where the coupled inputs change
    fast (the start, a.y jumping from 1 towards b.y) and grows later, within [min_step, max_step];
    every accepted step is the implicit fixed point of that step's size (closed form of
    test_iterative_coupling_reaches_the_implicit_fixed_point with e = exp(-h_k/tau)), to 1e-10."""
    d = probe_scenario(probe, probe, [["a.y", "b.u"], ["b.y", "a.u"]], start_a={"x0": 1.0}, algorithm="iterative",
                       adaptive={"tolerance": 0.05, "min_step": 1e-3, "max_step": 0.05}, t_end=1.0, step=0.01,
                       tolerance=1e-12, abs_tolerance=1e-14, max_iterations=60)
    d["record"] = ["a.y", "b.y"]
    r = _run(d, base_dir=probe.parent)
    assert r.status == "ok", r.warnings
    hs = np.diff(r.time)
    assert r.time[-1] == pytest.approx(1.0, abs=1e-12)
    assert hs.min() == pytest.approx(1e-3) and hs.max() == pytest.approx(0.05) and hs[0] < hs[-1]
    xa, xb = r["a.y"], r["b.y"]
    for k, h in enumerate(hs):
        e = math.exp(-h / 0.1)
        a1 = (e * xa[k] + (1 - e) * e * xb[k]) / (1 - (1 - e) ** 2)
        assert xa[k + 1] == pytest.approx(a1, abs=1e-10) and xb[k + 1] == pytest.approx(e * xb[k] + (1 - e) * a1,
                                                                                        abs=1e-10)


def test_progress_bar_shows_only_after_its_delay(capsys):
    """The bar is silent during its delay (short runs print nothing) and then writes one
    carriage-returned line on stderr with the fraction of the run done."""
    from shimmy_fmu.harness.cosim import _Progress

    p = _Progress(True, 0.0, 2.0, after=3600.0)
    p.update(1.0)
    p.close()
    assert capsys.readouterr().err == ""
    p = _Progress(True, 0.0, 2.0, after=0.0)
    p.update(1.0)
    p.close()
    err = capsys.readouterr().err
    assert err.startswith("\rcosim [") and " 50.0%" in err and err.endswith("\n")


def test_model_validity_is_reported_in_the_summary(tmp_path):
    """Issue 17 item 8: a run that leaves the models' domain says so.  The creep tyre on the caster
    far inside the unstable region (l = 0.12 m < a + σ, ψ0 = 0.2 rad): the tyre saturates (its
    friction_use output reaches 1: the sliding zone covers the whole contact, creep-tyre
    docstring) and the caster turns across the direction of travel and spins (|ψ| > π/2); both
    are warnings in the result and in summary.json, with the time they started.  The stable
    case (l = 0.21 m, ψ0 = 0.01) stays small-slip: no such warning."""
    import json
    from pathlib import Path
    scen = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "creep_tyre_on_caster.toml"
    s = load_scenario(scen, {"car.l": 0.12, "car.psi_0": 0.2})
    s.experiment.t_end = 1.0
    r = run_scenario(s, out_dir=tmp_path / "bad")
    v = [w for w in r.warnings if w.startswith("[validity]")]
    assert any("tyre.friction_use: full sliding over the whole contact" in w for w in v), v
    assert any("car.psi: |angle| reached" in w and "spins" in w for w in v), v
    assert len([w for w in v if "angle" in w]) == 1     # psi and yaw are one angle: said once
    assert r.status == "warning"
    summ = json.loads((tmp_path / "bad" / "summary.json").read_text())
    assert any("[validity]" in w for w in summ["warnings"]) and summ["validity"]["tyre.friction_use"]["max"] == 1.0
    ok = run_scenario(load_scenario(scen))
    assert not [w for w in ok.warnings if "[validity]" in w]
    assert ok.extra["validity"]["tyre.friction_use"]["max"] < 0.2
