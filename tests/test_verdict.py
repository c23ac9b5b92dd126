r"""The shimmy verdict of co-simulation scenarios (shimmy_fmu.harness.verdict, issue 10 sec. 3 and 9)
against known answers, and sweeps on Dask against serial runs.

Known answers (independent of the code under test), issue 17's contract for each (the analysis
inside the stated interval, the interval at most 10x the actual error, the Richardson value within
0.1 % at 1 ms): see _check_budget.

* **Creep tyre on the caster** (examples/scenarios/creep_tyre_on_caster.toml): straight running
  loses stability at l_cr = a + σ = 0.2 m (Stépán 1998, Eq. 10), whatever the speed.
* **Delay tyre on the caster at L = 3** (examples/scenarios/delay_tyre_on_caster.toml): the first
  boundary of the linear DDE (17) by its D-subdivision closed form: with κ = 0,
  D(iω) = −V²ω² + 1 − k G(iω), G(λ) = (L − 1)(1 − e^{−λ})/λ − 2e^{−λ}/λ + 2(1 − e^{−λ})/λ²
  (tests/known_answers.py), so Im G(iω) = 0 fixes ω (not depending on V) and
  V² = (1 − k Re G(iω))/ω²; the first boundary is the largest such V (0.2098); in physical
  units v = 2aαV.  The tyre feeds through (its force depends on the current pose): first order.
* **The hand-written C caster** (examples/vehicles/kingpin_vehicle.c with -DRIGID_KINGPIN) with
  both tyres: the same two known answers.
* **Jacobi at 1 ms** (examples/scenarios/jacobi_coarse_step.toml): no sign change at either step
  (the coupling is unstable, not the wheel): no verdict, and the reason says the step decides.
* **k-section** on a synthetic growth rate with a known zero; the Dask verdict against the serial.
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


_TOWED = [["car.vx", "tyre.vx"], ["car.y", "tyre.y"], ["car.vy", "tyre.vy"], ["car.yaw", "tyre.yaw"],
          ["car.yaw_rate", "tyre.yaw_rate"], ["tyre.Fy", "car.Fy"], ["tyre.Mz", "car.Mz"]]


def _delay_v_cr(a=0.05, l=0.15, c=2.0e5, I_A=0.5):
    """The first D-subdivision boundary in physical units, v = 2aαV, α² = 2ac(l² + a²/3)/I_A."""
    V, _ = _delay_first_boundary(l / a)
    return 2 * a * math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A) * V


def _check_budget(v, truth, what):
    """The known-answer contract of issue 17 item 1: the truth inside onset ± uncertainty; the
    interval at most 10x the actual error of the onset; the Richardson value within 0.1 %."""
    d = v.to_dict()
    assert d["onset"] is not None, (what, d["reason"])
    err = abs(d["onset"] - truth)
    assert err <= d["uncertainty"], (what, d["onset"], truth, d["budget"])
    assert d["uncertainty"] <= 10 * err, (what, d["uncertainty"], err, d["budget"])
    ext = d["step_convergence"]["extrapolated"]
    assert abs(ext - truth) <= 1e-3 * abs(truth), (what, ext, truth)
    b = d["budget"]
    assert set(b) >= {"fit", "refinement", "step", "amplitude", "total"}
    assert b["total"] == pytest.approx(math.sqrt(sum(b[k] ** 2 for k in ("fit", "refinement", "step", "amplitude"))))
    assert d["amplitude_check"] is not None and d["checks"]["amplitude"] == "passed"
    json.dumps(d)   # the contract is JSON
    return d


def test_creep_tyre_on_caster_error_budget_holds_the_known_onset():
    """Stépán 1998 Eq. (10): l_cr = a + σ = 0.2 m for the creep tyre on the caster, whatever the
    speed.  Gauss–Seidel at 1 and 0.5 ms (coarse, so that the coupling step dominates the budget):
    measured error of the 0.5 ms onset 2.2e-5 m, stated 1.3e-4 (the factor of safety 3 times the
    first-order estimate 4.2e-5), Richardson value −1e-4 relative: the contract of _check_budget.
    The step error (2e-4 relative) is inside the default tolerance 0.1 %: status ok, no warning."""
    v = shimmy_verdict(SCEN / "creep_tyre_on_caster.toml", "car.l", 0.15, 0.3, steps=[1e-3, 5e-4])
    d = _check_budget(v, 0.2, "creep")
    assert v.status == "ok" and not v.warnings, (v.status, v.warnings)
    assert d["analytic"]["onset"] == pytest.approx(0.2, rel=1e-9)
    assert d["analytic"]["inside_interval"]
    assert d["step_convergence"]["assumed_order"] == 1   # the creep tyre's damping forces feed through
    assert all(c == "passed" for c in d["checks"].values())


def test_delay_tyre_on_caster_error_budget_holds_the_d_subdivision_onset():
    """L = 3: the first boundary V = 0.2098 from the D-subdivision closed form (module docstring),
    v_cr = 0.641087 m/s.  Gauss–Seidel at 1 and 0.5 ms: the tyre feeds through (order 1); the
    raw 0.5 ms onset is +1.16 % off (issue 17); the stated interval must hold it and be at most 10x
    that; the Richardson value within 0.1 % (measured +0.058 %).  The step error exceeds 0.1 %:
    the measured coarse-coupling warning names a step, status warning."""
    v_cr = _delay_v_cr()
    assert v_cr == pytest.approx(0.641087, abs=2e-6)
    v = shimmy_verdict(SCEN / "delay_tyre_on_caster.toml", "car.v", 0.55, 0.75, steps=[1e-3, 5e-4])
    d = _check_budget(v, v_cr, "delay")
    assert d["step_convergence"]["assumed_order"] == 1
    assert v.status == "warning" and d["checks"]["step"].startswith("failed")
    w = [x for x in v.warnings if "coupling too coarse" in x]
    assert w and "use step <=" in w[0]
    # the step it names reaches the tolerance by the first-order law: e(h) = e(h/2) * h / (h/2)
    hs = d["step_convergence"]["suggested_step"]
    e2 = abs(d["step_convergence"]["estimated_error"])
    assert e2 * hs / 5e-4 == pytest.approx(1e-3 * d["onset"], rel=1e-9)
    assert d["analytic"]["onset"] == pytest.approx(v_cr, rel=1e-6)


@pytest.fixture(scope="module")
def c_caster(tmp_path_factory):
    """The hand-written C vehicle (examples/vehicles/kingpin_vehicle.c) compiled with a rigid king
    pin: a vehicle FMU we did not generate from a declaration."""
    sys.path.insert(0, str(ROOT / "examples" / "vehicles"))
    import kingpin_c
    if kingpin_c.find_cc() is None:
        pytest.skip("no C compiler")
    return kingpin_c.build_kingpin_c(tmp_path_factory.mktemp("ccaster"), rigid=True)


def test_c_vehicle_fmu_error_budget_with_creep_and_delay_tyres(c_caster):
    """The C caster (its own RK4 integrator, its own modelDescription) with our creep tyre (truth:
    Eq. 10, 0.2 m) and with our delay tyre (truth: the D-subdivision v_cr), both at 1 and 0.5 ms:
    the contract of _check_budget for each; the analysis comparison is not made (the verdict
    does not know a C FMU), so the truths come from the closed forms here."""
    base = {"connections": _TOWED, "record": ["car.psi"]}
    creep = dict(base, experiment={"t_end": 0.3, "step": 1e-3, "algorithm": "gauss-seidel"},
                 fmus={"car": {"path": str(c_caster), "start": {"l": 0.21, "psi_0": 0.01, "v_0": 10.0, "I_A": 0.2}},
                       "tyre": {"model": "creep-tyre", "kind": "tyre", "params": {"a": 0.05, "sigma": 0.15}}})
    v = shimmy_verdict(creep, "car.l", 0.15, 0.3, steps=[1e-3, 5e-4])
    assert v.analytic is None
    _check_budget(v, 0.2, "C + creep")
    delay = dict(base, experiment={"t_end": 2.0, "step": 1e-3, "algorithm": "gauss-seidel"},
                 fmus={"car": {"path": str(c_caster), "start": {"l": 0.15, "v_0": 0.6, "Omega_0": 0.3, "I_A": 0.5}},
                       "tyre": {"model": "delay-tyre", "kind": "tyre", "params": {"a": 0.05, "c": 2.0e5}}})
    v = shimmy_verdict(delay, "car.v_0", 0.55, 0.75, steps=[1e-3, 5e-4])
    _check_budget(v, _delay_v_cr(), "C + delay")


def test_jacobi_too_coarse_gives_no_verdict():
    """Jacobi at 1 ms and 0.5 ms on the creep tyre (a one-step delay at ωh ≈ 0.2): the growth rate
    is positive over the whole range at both steps (the coupling, not the wheel, is unstable;
    the true onset 0.2 m is inside the range), so there is no verdict, and the reason says that
    the growth rates move with the step."""
    v = shimmy_verdict(SCEN / "jacobi_coarse_step.toml", "car.l", 0.15, 0.3, steps=[1e-3])
    assert v.status == "error" and v.onset is None
    assert "coupling step decides" in v.reason
    assert v.to_dict()["onset"] is None and v.to_dict()["reason"]


def test_skipped_check_is_a_warning():
    """Issue 17 item 2: a verdict whose amplitude check is skipped is not "ok"."""
    v = shimmy_verdict(SCEN / "creep_tyre_on_caster.toml", "car.l", 0.15, 0.3, steps=[1e-3, 5e-4],
                       amplitude_check=False)
    assert v.onset is not None and v.status == "warning"
    assert v.checks["amplitude"].startswith("skipped") and any("amplitude check was skipped" in w for w in v.warnings)


def test_vary_on_a_connected_input_is_refused():
    """--vary on an input a connection drives changes nothing: refused naming the connection."""
    from shimmy_fmu.errors import ParameterError
    with pytest.raises(ParameterError, match="driven by the connection tyre.Fy -> car.Fy"):
        shimmy_verdict(SCEN / "creep_tyre_on_caster.toml", "car.Fy", 0.0, 1.0)


def _cli(args, tmp_path, timeout=300):
    # not the checkout: its shimmy_fmu/ folder would shadow the installed package
    return subprocess.run([sys.executable, "-m", "shimmy_fmu.cli"] + args, capture_output=True, text=True,
                          timeout=timeout, cwd=tmp_path)


def test_cli_verdict_exit_status_and_json(tmp_path):
    """Exit status (issue 17 item 2): 0 ok; 1 a verdict with a warning (the delay tyre at 1/0.5 ms:
    the measured step error is above 0.1 %); 3 no verdict (no sign change: onset null with a
    reason).  The JSON carries the budget and the checks."""
    creep = str(SCEN / "creep_tyre_on_caster.toml")
    r = _cli(["verdict", creep, "--vary", "car.l", "--range", "0.15:0.3", "--steps", "1e-3,5e-4", "--json"], tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    d = json.loads(r.stdout)
    assert d["status"] == "ok" and d["interval"][0] <= 0.2 <= d["interval"][1] and d["budget"]["step"] > 0
    r = _cli(["verdict", str(SCEN / "delay_tyre_on_caster.toml"), "--vary", "car.v", "--range", "0.55:0.75",
              "--steps", "1e-3,5e-4"], tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stdout.startswith("warning: onset of shimmy at car.v") and "coupling too coarse" in r.stdout
    r = _cli(["verdict", creep, "--vary", "car.l", "--range", "0.22:0.3", "--steps", "1e-3", "--json"], tmp_path)
    assert r.returncode == 3, r.stdout + r.stderr
    d = json.loads(r.stdout)
    assert d["onset"] is None and "no sign change" in d["reason"] and len(d["growth"]) == 2


@pytest.mark.parametrize("bad, what", [
    (["--range", "0.3:0.1"], "--range '0.3:0.1'"),
    (["--range", "x"], "--range 'x'"),
    (["--steps", "-1"], "--steps '-1'"),
    (["--workers", "0"], "--workers 0"),
    (["--vary", "car.Fy"], "--vary 'car.Fy' is an input driven by the connection tyre.Fy -> car.Fy"),
    (["--vary", "car.nope"], "--vary 'car.nope': FMU 'car' has no variable or parameter 'nope'"),
    (["--vary", "bus.l"], "--vary 'bus.l': the scenario has no FMU 'bus'"),
    (["--range", "-10:10", "--vary", "car.Fy"], "--vary 'car.Fy'"),   # -10:10 parsed as the range
])
@pytest.mark.parametrize("as_json", [False, True])
def test_cli_verdict_bad_input_is_one_line_on_stderr(tmp_path, bad, what, as_json):
    """Issue 17 item 7: every bad input is one line on stderr naming the thing, exit 2, nothing on
    stdout; with --json the error is one JSON object on stderr."""
    args = ["verdict", str(SCEN / "creep_tyre_on_caster.toml"), "--vary", "car.l", "--range", "0.15:0.3"]
    for k in range(0, len(bad), 2):
        if bad[k] in args:
            args[args.index(bad[k]) + 1] = bad[k + 1]
        else:
            args += bad[k:k + 2]
    r = _cli(args + (["--json"] if as_json else []), tmp_path, timeout=120)
    assert r.returncode == 2 and r.stdout == "", (bad, r.stdout, r.stderr)
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    if as_json:
        d = json.loads(r.stderr)
        assert d["status"] == "bad-input" and what in d["errors"][0]
    else:
        assert r.stderr.startswith("shimmy-fmu: error:") and what in r.stderr, r.stderr


def test_cli_cosim_failed_run_leaves_nothing_stale(tmp_path):
    """Issue 17 item 7: a bad input writes nothing into --out (the folder is left as it was); a run
    replaces the previous run's files, and a file it does not write (the PNG of a run with fewer
    than two samples) is removed, not left from the earlier run."""
    out = tmp_path / "out"
    creep = str(SCEN / "creep_tyre_on_caster.toml")
    r = _cli(["cosim", creep, "--out", str(out)], tmp_path)
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.iterdir()} == {"results.csv", "summary.json", "time_histories.png"}
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    r = _cli(["cosim", creep, "--out", str(out), "--set", "car.nope=1", "--json"], tmp_path)
    assert r.returncode == 2 and r.stdout == "" and json.loads(r.stderr)["status"] == "bad-input"
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    # a run that an FMU stops at its first step (the C probe with fail_at: fmi2Error) keeps no
    # samples and draws no PNG: the old PNG must not stay beside the new summary
    from cosim_common import build_probe, compiler
    if compiler() is None:
        pytest.skip("no C compiler for the probe FMU")
    probe = build_probe(tmp_path / "fmus", "probe_stale")
    scen = tmp_path / "fails.toml"
    scen.write_text(f'''connections = [["a.y", "b.u"], ["b.y", "a.u"]]
[experiment]
t_end = 0.3
step = 0.01
[fmus.a]
path = "{probe}"
start = {{ x0 = 1.0 }}
[fmus.b]
path = "{probe}"
start = {{ fail_at = 0.005 }}
''')
    r = _cli(["cosim", str(scen), "--out", str(out)], tmp_path)
    assert r.returncode == 1 and r.stdout.startswith("error:"), r.stdout + r.stderr
    assert not (out / "time_histories.png").exists() and (out / "summary.json").exists()
    assert json.loads((out / "summary.json").read_text())["status"] == "error"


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


class _Synthetic:
    """An evaluator with a known growth rate σ(x) = 30 (0.2 − x) + 100 (0.2 − x)² (curved like the
    creep tyre's, zero at x = 0.2 exactly) and a fit error of 1e-3 1/s, the step and amplitude
    ignored: the search's arithmetic without co-simulations."""

    def __init__(self, k):
        self.workers = k
        self.calls = 0

    def __call__(self, points):
        from shimmy_fmu.harness.verdict import RunRate
        self.calls += 1
        return [RunRate(x, h, 30 * (0.2 - x) + 100 * (0.2 - x) ** 2, 1e-3, 190.0, "ok", amplitude=a)
                for x, h, a in points]


@pytest.mark.parametrize("k", [1, 2, 3])
def test_k_section_finds_the_known_zero(k):
    """Rounds of k points (issue 17 item 5): the onset of σ(x) (zero at 0.2) within its stated
    fit + refinement uncertainty for k = 1, 2, 3; with k ≥ 2 in fewer rounds than regula falsi
    alone (the point of running k at once)."""
    from shimmy_fmu.harness.verdict import find_onset
    serial = find_onset(_Synthetic(1), 0.15, 0.3, 1e-3, xtol=1.5e-5)
    ev = _Synthetic(k)
    s = find_onset(ev, 0.15, 0.3, 1e-3, xtol=1.5e-5)
    assert abs(s.onset - 0.2) <= s.uncertainty + 1e-12, (s.onset, s.uncertainty)
    assert s.uncertainty < 1e-4   # 1e-3 / slope 30 = 3.3e-5 per point
    assert ev.calls == s.rounds
    if k > 1:
        assert s.rounds < serial.rounds, (s.rounds, serial.rounds)
        assert len({r.value for r in s.runs}) == len(s.runs)   # no point run twice


def test_verdict_on_dask_equals_serial_within_uncertainty():
    """The verdict on a two-worker LocalCluster (k = 2 points per round, the tasks carrying the
    scenario and FMU files) against the serial one: the same onset within the stated uncertainty
    (the searches visit different points, so not bit for bit), fewer rounds."""
    pytest.importorskip("dask.distributed")
    from shimmy_fmu.harness import load_scenario
    from shimmy_fmu.harness.sweep import dask_evaluator

    s = load_scenario(SCEN / "creep_tyre_on_caster.toml")
    a = shimmy_verdict(s, "car.l", 0.15, 0.3, steps=[1e-3, 5e-4])
    ev, close = dask_evaluator(s, "car.l", workers=2)
    try:
        b = shimmy_verdict(s, "car.l", 0.15, 0.3, steps=[1e-3, 5e-4], evaluator=ev)
    finally:
        close()
    assert b.workers == 2 and a.workers == 1
    assert abs(a.onset - b.onset) <= min(a.uncertainty, b.uncertainty)
    assert b.interval[0] <= 0.2 <= b.interval[1] and b.status == "ok"
    assert b.rounds < a.rounds


def test_amplitude_check_without_anything_to_scale_is_skipped_and_said():
    """A scenario whose only perturbation is a tyre deflection (tyre.q0_0, unit m: not an angle)
    gives the amplitude check nothing to halve: the check is "skipped", the verdict a warning
    (issue 17 item 2), and the onset still the known 0.2 m (Eq. 10) inside its interval."""
    import tomllib
    data = tomllib.loads((SCEN / "creep_tyre_on_caster.toml").read_text())
    data.pop("perturbation")
    data["fmus"]["car"]["start"] = {"l": 0.21}
    data["fmus"]["tyre"]["start"] = {"q0_0": 1e-4}
    v = shimmy_verdict(data, "car.l", 0.15, 0.3, steps=[1e-3, 5e-4], base_dir=SCEN)
    assert v.checks["amplitude"].startswith("skipped: the scenario has no perturbation to scale"), v.checks
    assert v.status == "warning" and v.amplitude_check is None
    assert v.interval[0] <= 0.2 <= v.interval[1]


class _TwoSteps:
    """A synthetic evaluator with a step-dependent growth rate of known zero:
    σ_h(x) = f (30 (z_h − x) + 100 (z_h − x)²), z_h = 0.2 + c h (a first-order step error, the delay
    tyre's case), f = 1 at the coarse step h and ``fine_slope`` at finer steps, fit error 1e-3 1/s;
    half the perturbation adds 0.02 1/s (a known amplitude effect)."""

    def __init__(self, k, c=5.0, fine_slope=1.0, h=1e-3):
        self.workers, self.c, self.fine_slope, self.h = k, c, fine_slope, h
        self.calls = []

    def zero(self, h):
        return 0.2 + self.c * h

    def __call__(self, points):
        from shimmy_fmu.harness.verdict import RunRate
        self.calls.append(list(points))
        out = []
        for x, h, a in points:
            d = self.zero(h) - x
            f = 1.0 if h >= self.h else self.fine_slope
            out.append(RunRate(x, h, f * (30 * d + 100 * d * d) + 0.02 * (1 - a), 1e-3, 190.0, "ok", amplitude=a))
        return out


def _critical_path(calls, k):
    """The wall time of the rounds on k workers, a run costing 1/step (the cost of a co-simulation
    is its number of macro steps), placed longest first onto the least-loaded worker as the Dask
    evaluator places them; each round lasts as long as its busiest worker."""
    total = 0.0
    for r in calls:
        load = [0.0] * k
        for _, h, _ in sorted(r, key=lambda p: p[1]):
            load[load.index(min(load))] += 1.0 / h
        total += max(load)
    return total


@pytest.mark.parametrize("c", [5.0, -3.0, 40.0])
def test_parallel_steps_overlap_on_a_known_zero(c):
    """Issue 17 item 5, the schedule: with k = 2 the finer step's first run goes beside the coarse
    search's third round and its bracket comes from the zero predicted by that run; on a growth rate
    whose zero at each step is known (z_h = 0.2 + c h, _TwoSteps) each step's onset is within its
    stated uncertainty of z_h, and the rounds' critical path (runs costing 1/step) is at least 1.5x
    shorter than the serial search's total work (the target of issue 17).  Measured: c = 5 and −3
    (the onset moves by 1 % of the range between the steps): serial 6 rounds, 12 units of a coarse
    run, two workers 4 rounds, 6 units; c = 40 (13 % of the range): serial 11 rounds, 23 units,
    two workers 4 rounds, 6 units; at most one round more is allowed for it.  The amplitude run
    pairs a run of the coarse search at the same value and step."""
    from shimmy_fmu.harness.verdict import _search_steps
    serial, par = _TwoSteps(1, c), _TwoSteps(2, c)
    runs = {}
    for ev in (serial, par):
        out, amp = _search_steps(ev, ev.workers, 0.15, 0.3, [1e-3, 5e-4], 1.5e-5, 10, True)
        for srch in out:
            assert abs(srch.onset - ev.zero(srch.step)) <= srch.uncertainty, (ev.workers, srch.step, srch.onset)
            assert srch.uncertainty < 1e-4   # 1e-3 / slope 30 = 3.3e-5 per point
        near, half = amp
        assert near in out[0].runs and (near.value, near.step, near.amplitude) == (half.value, 1e-3, 1.0)
        assert half.amplitude == 0.5 and half.rate - near.rate == pytest.approx(0.01)
        runs[ev.workers] = sum(len(r) for r in ev.calls)
    work = sum(1.0 / h for r in serial.calls for _, h, _ in r)
    ratio = work / _critical_path(par.calls, 2)
    assert ratio >= 1.5, (ratio, [len(r) for r in par.calls])
    assert len(par.calls) <= (4 if abs(c) < 10 else 5), [len(r) for r in par.calls]
    assert runs[2] <= runs[1] + 1, runs   # parallel, not more work


@pytest.mark.parametrize("fine_slope, fallback", [(3.0, False), (0.3, True)])
def test_parallel_steps_when_the_prediction_misses(fine_slope, fallback, monkeypatch):
    """The finer step's growth rate 3 times (or 0.3 times) as steep as the coarse one's, so the zero
    predicted from the coarse curve's slope misses the ±ε bracket (by 2/3 and 7/3 of the predicted
    move, against ε = 0.2 of it): steeper, the run at x1 and the bracket's near end still straddle
    the zero (a narrower bracket); flatter, all three runs lie on one side and the search falls
    back to the bracket around the coarse onset (then the range).  Either way the onset is the
    known zero z_h within its uncertainty."""
    from shimmy_fmu.harness import verdict
    used = []
    orig = verdict._search_finer
    monkeypatch.setattr(verdict, "_search_finer", lambda *a, **kw: used.append(1) or orig(*a, **kw))
    ev = _TwoSteps(2, c=-20.0, fine_slope=fine_slope)
    out, _ = verdict._search_steps(ev, 2, 0.15, 0.3, [1e-3, 5e-4], 1.5e-5, 10, True)
    assert bool(used) == fallback
    for srch in out:
        assert abs(srch.onset - ev.zero(srch.step)) <= srch.uncertainty, (srch.step, srch.onset, srch.uncertainty)


@pytest.mark.parametrize("k", [1, 2])
def test_fit_part_covers_an_error_shared_by_neighbouring_runs(k):
    """Neighbouring runs' envelope fits see nearly the same transient, so their errors are alike,
    not independent: a growth rate σ(x) = 30 (0.2 − x) + e measured with the same error e = 1e-3
    1/s at every point (a linear curve: no interpolation error) puts the zero at 0.2 + e/30 exactly;
    the stated fit part (a standard error, before the coverage factor) must reach that shift,
    whatever the bracket's symmetry (as independent errors a symmetric bracket states e/(30 √2))."""
    from shimmy_fmu.harness.verdict import RunRate, find_onset

    class _Shared:
        workers = k

        def __call__(self, points):
            return [RunRate(x, h, 30 * (0.2 - x) + 1e-3, 1e-3, 190.0, "ok", amplitude=a) for x, h, a in points]

    s = find_onset(_Shared(), 0.15, 0.3, 1e-3, xtol=1.5e-5)
    assert s.onset == pytest.approx(0.2 + 1e-3 / 30, abs=1e-12)
    assert abs(s.onset - 0.2) <= s.fit * (1 + 1e-9), (s.onset - 0.2, s.fit)
