"""The compiled Dormand–Prince: one integrator for the FMUs and the in-process ``simulate`` (issue 6 §3).

``simulate`` runs eligible models (one mode, no switching events, constant inputs) through the C
integrator of :mod:`shimmy_fmu.runtime.dopri_c`, compiled from the same C source with the same
flags as the FMUs' (``build_fmu(stepper="auto")`` picks it for such models).  Truth here comes
from: closed-form solutions (the forced damped oscillator), an independent integrator (scipy's
DOP853 at tight tolerances), the Python Dormand–Prince (a second, independent implementation of
the same scheme), and — for FMU vs in-process — the identity of the code: the same C compiled
with the same flags, stepped on the same points, must give the same bits.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest

from shimmy_fmu.analysis.simulate import simulate
from shimmy_fmu.equations import ModelBuilder, get_model
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.fmu_build import build_fmu
from shimmy_fmu.runtime import dopri_c

CREEP_P = {"l": 0.19}
HAVE_CC = dopri_c.find_compiler() is not None
needs_cc = pytest.mark.skipif(not HAVE_CC, reason="no C compiler on this machine")


def _oscillator(with_switch: bool = False):
    """x'' + 2ζωx' + ω²x = u (a generic single-mode ODE with one input)."""
    b = ModelBuilder("osc-cstep-test", "forced damped oscillator x'' + 2 zeta w x' + w^2 x = u")
    w = b.parameter("w", unit="rad/s", default=2.0, min=0, min_inclusive=False, description="natural frequency")
    z = b.parameter("zeta", unit="1", default=0.1, min=0, description="damping ratio")
    u = b.input("u", unit="m/s2", description="forcing")
    x = b.state("x", unit="m", description="position", start=1.0)
    xd = b.state("xd", unit="m/s", description="velocity")
    b.mode("default", {x: xd, xd: -2 * z * w * xd - w ** 2 * x + u},
           switching={"x_zero": x} if with_switch else None)
    return b.build()


def _spec_of(fmu) -> dict:
    with zipfile.ZipFile(fmu) as z:
        name = next(n for n in z.namelist() if n.endswith("/spec.json"))
        return json.loads(z.read(name))


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A private compile cache for this module (the tests count compilations)."""
    d = tmp_path_factory.mktemp("shimmy_cache")
    mp = pytest.MonkeyPatch()
    mp.setenv("SHIMMY_FMU_CACHE", str(d))
    dopri_c.forget_loaded()
    yield d
    mp.undo()
    dopri_c.forget_loaded()


# -- (a) the C path and the Python path of simulate: one scheme, two implementations ----------------
@needs_cc
def test_c_and_python_stepper_solve_the_forced_oscillator(cache):
    """Closed form: with constant forcing u the solution from x(0) = 1, x'(0) = 0 is
    x = u/ω² + (1 − u/ω²) e^{−ζωt}(cos ω_d t + ζω/ω_d sin ω_d t), ω_d = ω√(1−ζ²).
    Both steppers at rtol 1e-10 (atol 1e-12) over 5 s (1.6 periods, ~300 steps): a global error of a
    few 1e-10, so 1e-8 is the tolerance (as in test_simulate).  The input reaches the C through its
    buffer (nu = 1 here, nu = 0 for creep-tyre)."""
    m = _oscillator()
    w, z, u = 2.0, 0.1, 0.3
    res = {}
    for st in ("c", "python"):
        r = simulate(m, t_end=5.0, inputs={"u": u},
                     options={"dt_out": 0.05, "rtol": 1e-10, "atol": 1e-12, "stepper": st})
        assert r.status == "ok" and r.extra["stepper"] == st
        res[st] = r
    t = res["c"].t
    wd = w * math.sqrt(1 - z * z)
    y0 = 1.0 - u / w ** 2
    x = u / w ** 2 + y0 * np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
    for st in ("c", "python"):
        np.testing.assert_allclose(res[st].states["x"], x, rtol=0, atol=1e-8)


@needs_cc
def test_c_and_python_stepper_agree_on_the_creep_tyre(cache):
    """creep-tyre (nonlinear creep law with partial sliding), ψ0 = 0.05, 0.5 s, default rtol 1e-8:
    both steppers against scipy's DOP853 at rtol 1e-12 (an independent integrator; it agrees with
    itself at rtol 1e-13 to 2e-11 rad) and against each other.  Tolerance 1e-5 of each state's
    range (1000·rtol): the creep law has kinks at |q0| = q0_sl that the error estimate of a
    5(4) pair does not see, so the global error is not proportional to rtol there — measured
    2.1e-6 (relative to the range) at rtol 1e-8 and 2.3e-6 at rtol 1e-9, the same for both
    steppers; smooth problems get the rtol-proportional tolerance (the oscillator above).
    The two implementations take the same steps (equal accepted-step counts: one tableau, one
    error norm, one controller; a wrong coefficient or controller rule changes the step sequence)."""
    from scipy.integrate import solve_ivp

    m = get_model("creep-tyre")
    T = 0.5
    res = {st: simulate(m, CREEP_P, init={"psi": 0.05}, t_end=T, options={"dt_out": 1e-3, "stepper": st})
           for st in ("c", "python")}
    assert res["c"].extra["stepper"] == "c" and res["python"].extra["stepper"] == "python"
    assert res["c"].extra["n_steps"] == res["python"].extra["n_steps"]
    f = m.rhs_function("creep")
    p = m.p_vector(m.resolve(CREEP_P))
    x0 = m.x_vector({"psi": 0.05})
    ref = solve_ivp(lambda t, x: np.array(f(x, [], p)).ravel(), (0, T), x0, method="DOP853", rtol=1e-12,
                    atol=1e-14, t_eval=res["c"].t)
    for i, k in enumerate(m.state_names("creep")):
        tol = 1e-5 * np.max(np.abs(ref.y[i]))
        assert np.max(np.abs(res["c"].states[k] - ref.y[i])) < tol, k
        assert np.max(np.abs(res["python"].states[k] - ref.y[i])) < tol, k
        assert np.max(np.abs(res["c"].states[k] - res["python"].states[k])) < tol, k


# -- (b) the FMU reproduces simulate bit for bit ------------------------------------------------------
def _fmpy_grid_run(fmu, start: dict, T: float, h: float, names: list[str], held: dict) -> np.ndarray:
    """fmpy low-level loop with stop time T on the grid t_k = k·h (the sample grid of simulate; the
    step sizes t_{k+1} − t_k are exact by Sterbenz's lemma, so the FMU's t + h lands on t_{k+1})."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="grid")
    s.instantiate()
    s.setupExperiment(startTime=0.0, stopTime=T)
    s.enterInitializationMode()
    for k, v in start.items():
        s.setReal([vr[k]], [float(v)])
    s.exitInitializationMode()
    n = int(round(T / h))
    grid = h * np.arange(n + 1)
    out = [vr[k] for k in names]
    rows = [s.getReal(out)]
    for k in range(n):
        for name, v in held.items():
            s.setReal([vr[name]], [float(v)])
        s.doStep(float(grid[k]), float(grid[k + 1] - grid[k]))
        rows.append(s.getReal(out))
    s.terminate()
    s.freeInstance()
    return np.array(rows)


@needs_cc
def test_creep_towed_fmu_reproduces_simulate_bit_for_bit(cache, tmp_path):
    """The default creep-tyre towed-wheel FMU (stepper "auto" -> "c") vs ``simulate`` (stepper
    "auto" -> "c"), 1 ms communication steps, v held at its start value, 1 s (past the onset of
    the mildly unstable growth, where the two Python/C implementations drift apart at ~1e-7).
    The issue asks 1e-9; here equality is asserted: both run the same C integrator source, compiled
    with the same flags (no FMA contraction), on the same step sequence (steps limited by the stop
    time = simulate's t_end, communication points on simulate's grid k·h, states read by the same
    dense output at the same points).  The right-hand sides are CasADi C of the declaration; the
    FMU's has the king-pin input substituted (v -> sqrt(v² + w²), ψ -> ψ − atan2(w, v),
    fmu_build/ports.py), which at w = 0 gives exactly v and ψ in IEEE arithmetic (√(v·v) = v,
    atan2(0, v) = +0), so every operation is the same IEEE operation."""
    r = build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path)
    sp = _spec_of(r.fmu)
    assert sp["stepper"] == "c"
    with zipfile.ZipFile(r.fmu) as z:
        doc = z.read("documentation/README.txt").decode()
    assert "the same compiled Dormand-Prince as the in-process simulation" in doc
    T, h = 1.0, 1e-3
    sim = simulate("creep-tyre", CREEP_P, init={"psi": 0.05}, t_end=T, options={"dt_out": h})
    assert sim.extra["stepper"] == "c" and sim.status == "ok"
    v = get_model("creep-tyre").resolve(CREEP_P)["v"]
    got = _fmpy_grid_run(r.fmu, {"psi_0": 0.05}, T, h, ["psi", "psi_dot", "q0"], {"v": v})
    assert np.array_equal(sim.t, h * np.arange(int(round(T / h)) + 1))
    want = np.c_[sim.states["psi"], sim.states["Omega"], sim.states["q0"]]
    assert np.array_equal(got, want)


@needs_cc
def test_creep_tyre_kind_fmu_with_the_compiled_stepper_steady_drift(tmp_path):
    """The tyre kind now defaults to the compiled stepper; its reference as in test_fmu_suite: constant
    forward speed V with yaw ψ, stationary Eq. (9) (q̇0 = 0 with V_y = −V sin ψ, V_x = V cos ψ) gives
    q0 = σ tan ψ; relaxation time σ/(V cos ψ) = 15 ms, so after 0.5 s the transient is e^{-33} and
    what remains is the error control (rtol 1e-8): tolerance 1e-7 relative."""
    from fmpy import simulate_fmu

    r = build_fmu("creep-tyre", CREEP_P, kind="tyre", out_dir=tmp_path)
    assert _spec_of(r.fmu)["stepper"] == "c"
    vals = get_model("creep-tyre").resolve(CREEP_P)
    psi = 0.01
    res = simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=1e-3, start_values={"vx": 10.0, "yaw": psi})
    assert res["q0"][-1] == pytest.approx(vals["sigma"] * math.tan(psi), rel=1e-7)


# -- (c) eligibility -----------------------------------------------------------------------------------
def test_ineligible_runs_fall_back_to_python_and_say_why(cache):
    """rigid-wheel (rolling/sliding modes and events), a mode with a switching function, and an input
    given as a function of time run the Python stepper under "auto", and ``extra`` says why."""
    r = simulate("rigid-wheel", init={"psi": 0.05}, t_end=0.05)
    assert r.extra["stepper"] == "python" and "switches between its modes" in r.extra["stepper_reason"]
    r = simulate(_oscillator(with_switch=True), t_end=0.1)
    assert r.extra["stepper"] == "python" and "switching events (x_zero)" in r.extra["stepper_reason"]
    r = simulate(_oscillator(), t_end=0.1, inputs={"u": lambda t: 0.1 * t})
    assert r.extra["stepper"] == "python" and "u are functions of time" in r.extra["stepper_reason"]
    r = simulate(_oscillator(), t_end=0.1, options={"stepper": "python"})
    assert r.extra["stepper"] == "python"


def test_stepper_c_on_an_ineligible_run_is_a_clear_error(cache):
    """stepper="c" where the compiled stepper cannot run: a ParameterError naming the reason."""
    with pytest.raises(ParameterError, match=r"stepper='c' cannot be used for model rigid-wheel: .*switches"):
        simulate("rigid-wheel", t_end=0.05, options={"stepper": "c"})
    with pytest.raises(ParameterError, match=r"stepper='c' cannot be used.*functions of time"):
        simulate(_oscillator(), t_end=0.1, inputs={"u": math.sin}, options={"stepper": "c"})
    with pytest.raises(ParameterError, match=r"'stepper' = 'fortran' is not one of 'auto', 'c', 'python'"):
        simulate("creep-tyre", t_end=0.1, options={"stepper": "fortran"})


def test_without_a_compiler_auto_is_python_and_c_is_an_error(cache, monkeypatch):
    """No compiler ($CC names none on PATH): "auto" runs Python and says so; "c" is a ParameterError."""
    monkeypatch.setenv("CC", "no-such-compiler-shimmy")
    r = simulate(_oscillator(), t_end=0.1)
    assert r.extra["stepper"] == "python" and "no C compiler" in r.extra["stepper_reason"]
    with pytest.raises(ParameterError, match="no C compiler"):
        simulate(_oscillator(), t_end=0.1, options={"stepper": "c"})


def test_build_fmu_auto_stepper_follows_eligibility(tmp_path):
    """build_fmu's default "auto": the rolling/sliding rigid wheel (modes, events, speed jump) gets the
    Python stepper; asking "c" for it is refused; an unknown stepper is refused."""
    r = build_fmu("rigid-wheel", out_dir=tmp_path)
    assert _spec_of(r.fmu)["stepper"] == "python"
    with pytest.raises(ParameterError, match="single-mode model without events"):
        build_fmu("rigid-wheel", out_dir=tmp_path, stepper="c")
    with pytest.raises(ParameterError, match="stepper 'fast' is not one of 'auto', 'c', 'python'"):
        build_fmu("creep-tyre", out_dir=tmp_path, stepper="fast")


# -- (d) the compile cache -------------------------------------------------------------------------------
@needs_cc
def test_the_compiled_integrator_is_compiled_once(tmp_path, monkeypatch):
    """In an empty cache directory: two simulate calls of one model (different parameter values:
    parameters are an input of the C, not part of it) run the compiler once; a new process (here:
    the per-process memo forgotten) finds the library in the cache and does not compile (the file is
    not rewritten); the cache holds the library and no temporary files; the results are the same."""
    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(tmp_path))
    dopri_c.forget_loaded()
    m = _oscillator()
    n0 = dopri_c.compile_count()
    a = simulate(m, t_end=0.5, inputs={"u": 0.1})
    b = simulate(m, {"w": 3.0}, t_end=0.5, inputs={"u": 0.1})
    assert a.extra["stepper"] == b.extra["stepper"] == "c"
    assert dopri_c.compile_count() == n0 + 1
    libs = sorted(tmp_path.iterdir())
    assert len(libs) == 1 and libs[0].suffix == ".so"
    mtime = libs[0].stat().st_mtime_ns
    dopri_c.forget_loaded()
    c = simulate(m, t_end=0.5, inputs={"u": 0.1})
    assert dopri_c.compile_count() == n0 + 1 and c.extra["stepper"] == "c"
    assert sorted(tmp_path.iterdir()) == libs and libs[0].stat().st_mtime_ns == mtime
    np.testing.assert_array_equal(a.states["x"], c.states["x"])
    dopri_c.forget_loaded()


@needs_cc
def test_an_unusable_cache_falls_back_or_recompiles(tmp_path, monkeypatch):
    """A cache directory that cannot be created (under a regular file): "auto" warns and runs the
    Python stepper, naming the directory; "c" is an AnalysisError with the remedy.  A damaged cached
    library (truncated to 0 bytes) is compiled afresh once and the result is the undamaged one's."""
    from shimmy_fmu.errors import AnalysisError

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(blocker / "cache"))
    dopri_c.forget_loaded()
    with pytest.warns(RuntimeWarning, match="compiled stepper is unavailable"):
        r = simulate(_oscillator(), t_end=0.1)
    assert r.extra["stepper"] == "python" and "SHIMMY_FMU_CACHE" in r.extra["stepper_reason"]
    with pytest.raises(AnalysisError, match="cannot be used.*SHIMMY_FMU_CACHE"):
        simulate(_oscillator(), t_end=0.1, options={"stepper": "c"})
    # the damaged file must come from another process: truncating a library this process has mapped
    # would kill it (SIGBUS), which is also why a library is never rewritten in place
    good = tmp_path / "cache"
    code = ("import sys; sys.path.insert(0, %r); from test_compiled_stepper import _oscillator; "
            "from shimmy_fmu.analysis.simulate import simulate; "
            "r = simulate(_oscillator(), t_end=0.5, inputs={'u': 0.1}); print(r.extra['stepper'], "
            "repr(float(r.states['x'][-1])))" % str(Path(__file__).parent))
    # cwd: not the repository root, whose source shimmy_fmu/ would shadow the installed package
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=str(tmp_path),
                         env={**os.environ, "SHIMMY_FMU_CACHE": str(good)}).stdout.split()
    assert out[0] == "c"
    (lib,) = good.iterdir()
    lib.write_bytes(b"")
    monkeypatch.setenv("SHIMMY_FMU_CACHE", str(good))
    dopri_c.forget_loaded()
    n0 = dopri_c.compile_count()
    b = simulate(_oscillator(), t_end=0.5, inputs={"u": 0.1})
    assert b.extra["stepper"] == "c" and dopri_c.compile_count() == n0 + 1 and lib.stat().st_size > 0
    assert float(b.states["x"][-1]) == float(out[1])
    dopri_c.forget_loaded()


# -- (d) no stop time: results do not depend on whether the host declares one ------------------------
def _caster_host_loop(fmu, stop_time, n: int, h: float, k_psi: float, k_y: float) -> np.ndarray:
    """fmpy loop over the caster-vehicle FMU with 'tyre' loads fed back from its outputs at every
    communication point (Mz = −k_psi·yaw, Fy = −k_y·y), so the inputs change at every point and the
    engine restarts there each time.  ``stop_time`` None: setupExperiment without one (t_stop = ∞)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="host")
    s.instantiate()
    if stop_time is None:
        s.setupExperiment(startTime=0.0)
    else:
        s.setupExperiment(startTime=0.0, stopTime=stop_time)
    s.enterInitializationMode()
    s.setReal([vr["Omega_0"]], [0.3])
    s.exitInitializationMode()
    rows = []
    for k in range(n):
        yaw, om, y = s.getReal([vr["yaw"], vr["yaw_rate"], vr["y"]])
        rows.append((yaw, om))
        s.setReal([vr["Mz"], vr["Fy"]], [-k_psi * yaw, -k_y * y])
        s.doStep(k * h, h)
    rows.append(tuple(s.getReal([vr["yaw"], vr["yaw_rate"]])))
    s.terminate()
    s.freeInstance()
    return np.array(rows)


@needs_cc
@pytest.mark.parametrize("stepper,runtime", [("c", "pythonfmu"), ("python", "pythonfmu"), ("c", "native")])
def test_caster_fmu_without_stop_time_matches_the_zero_order_hold_closed_form(tmp_path, stepper, runtime):
    """The caster vehicle (ψ' = Ω, Ω' = (−l·Fy + Mz)/I_A) under loads held over each 1 ms
    communication step: over a step the inputs are constant, so Ω' = a is constant and the exact
    solution is ψ₊ = ψ + Ω·h + a·h²/2, Ω₊ = Ω + a·h — a closed-form recursion (independent of the
    integrator), with a from the fed-back loads (Mz = −k·ψ, Fy = −k_y·y, y = −l·sin ψ).
    Dormand–Prince 5(4) and its 4th-order dense output are exact on quadratics, so the FMU must
    reproduce the recursion to rounding, with and without a stop time, and the two runs must agree
    likewise: tolerance 1e-13 on |Ω| <= 0.3 (~2000 ulps; rounding accumulated over 2000 steps is a
    few ulps × √2000; measured 9e-16 for all three FMUs).
    Before the step cap (integrator.H_MAX) the error estimate, exactly 0 up to rounding here, let the
    step grow tenfold per communication point to ~1e164 s with no stop time; the compiled stepper
    then returned ψ wrong by ~50 % (the dense output's θ = Δt/h underflows)."""
    from shimmy_fmu.harness.vehicle import caster_vehicle_model

    I_A, l, v = 0.5, 0.15, 0.68
    r = build_fmu(caster_vehicle_model(I_A=I_A, l=l, v=v), kind="generic", out_dir=tmp_path, stepper=stepper,
                  runtime=runtime)
    n, h, k_psi, k_y = 2000, 1e-3, 50.0, 400.0
    psi, om = 0.0, 0.3
    want = [(psi, om)]
    for _ in range(n):
        a = (-l * (-k_y * (-l * math.sin(psi))) + (-k_psi * psi)) / I_A
        psi, om = psi + om * h + 0.5 * a * h * h, om + a * h
        want.append((psi, om))
    want = np.array(want)
    free = _caster_host_loop(r.fmu, None, n, h, k_psi, k_y)
    stop = _caster_host_loop(r.fmu, n * h, n, h, k_psi, k_y)
    assert np.max(np.abs(stop - want)) < 1e-13
    assert np.max(np.abs(free - want)) < 1e-13
    assert np.max(np.abs(free - stop)) < 1e-13
