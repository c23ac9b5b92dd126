"""FMI 2.0 co-simulation FMUs of every model (issue 6): build, validity, agreement, state, robustness.

Every FMU is built once per session (fixture ``fmus`` in conftest.py, shared with
test_fmu_errors.py).  The expected values come from
*outside* the FMU: the in-process simulations (``simulate``, ``dde_simulate``: the same
equations evaluated by a different code path — CasADi's own evaluation in Python instead of the
generated C inside the FMU), closed-form steady states derived in the docstrings, the FMI
validators (fmpy, fmu-manipulation-toolbox) and a second importer (libcosimpy).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmpy import read_model_description, simulate_fmu  # noqa: E402

from shimmy_fmu.fmu_build import build_fmu  # noqa: E402

from fmu_common import CREEP_P, DELAY_P, RIGID_P, Loop  # noqa: E402  (fixture ``fmus``: conftest.py)


def _grid_after_events(sim):
    """Indices of the last sample at each distinct time (the state after an event)."""
    t = np.asarray(sim.t)
    last = np.r_[t[1:] != t[:-1], True]
    return np.nonzero(last)[0]


# -- 1. build, validity, metadata ----------------------------------------------------------------
def test_build_result_and_file_name(fmus):
    """build_fmu writes out_dir/<ModelIdentifier>.fmu and reports what it did (issue 6 §1)."""
    r = fmus["rigid"]
    d = r.to_dict()
    assert Path(d["fmu"]).name == "shimmy_rigid_wheel_towed_wheel.fmu" and Path(d["fmu"]).exists()
    assert d["model"] == "rigid-wheel" and d["kind"] == "towed-wheel" and d["compiled"] is True and d["compiler"]
    assert read_model_description(d["fmu"]).coSimulation.modelIdentifier == "shimmy_rigid_wheel_towed_wheel"


@pytest.mark.parametrize("key", ["rigid", "creep", "creep_tyre", "delay", "delay_tyre", "creep_c"])
def test_validators_accept_every_fmu(fmus, key):
    """fmpy.validation.validate_fmu returns no problem and ``fmutool -check`` passes (issue 6 §4)."""
    from fmpy.validation import validate_fmu

    path = str(fmus[key].fmu)
    assert validate_fmu(path) == []
    exe = Path(sys.executable).with_name("fmutool")
    r = subprocess.run([str(exe), "-input", path, "-check"], capture_output=True, text=True, timeout=120)
    text = r.stdout + r.stderr
    assert r.returncode == 0, text
    assert "compliant with FMI-2.0" in text and "No semantic error" in text, text


@pytest.mark.parametrize("key", ["rigid", "creep", "creep_tyre", "delay", "delay_tyre"])
def test_metadata_complete(fmus, key):
    """Units on every Real (declared in UnitDefinitions), descriptions, start values, DefaultExperiment,
    log categories, capability flags and InitialUnknowns = outputs (issue 6 §4), read back by fmpy."""
    md = read_model_description(str(fmus[key].fmu))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit and v.unit in units, v.name
        if v.causality in ("parameter", "input"):
            assert v.start is not None, v.name
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    assert md.defaultExperiment is not None and md.defaultExperiment.stepSize
    outs = {v.name for v in md.outputs and [o.variable for o in md.outputs]}
    assert {u.variable.name for u in md.initialUnknowns} == outs
    with zipfile.ZipFile(fmus[key].fmu) as z:
        names = z.namelist()
        assert "documentation/index.html" in names
        doc = z.read("documentation/index.html").decode()
        xml = z.read("modelDescription.xml").decode()
    assert "LD_PRELOAD" in doc and fmus[key].kind in doc
    assert "<LogCategories>" in xml
    assert not any(n.startswith("binaries/win64") for n in names)  # the compiled C is linux-only


def test_parameter_start_values_are_the_build_parameters(fmus):
    """``params`` become the parameter start values (issue 6 §1); aliases resolve to physical values
    (delay-tyre: L = 3 -> l = 3a, a = 0.05 m by default)."""
    md = read_model_description(str(fmus["rigid"].fmu))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["l"]) == 0.3 and float(start["m_c"]) == 2.0
    md = read_model_description(str(fmus["delay"].fmu))
    start = {v.name: float(v.start) for v in md.modelVariables if v.start is not None}
    assert start["l"] == pytest.approx(3 * start["a"], rel=1e-15)


def test_output_dependencies_are_honest(fmus):
    """Dependencies derived from the expressions (issue 6 §4).  rigid-wheel: ψ and ψ̇ are states
    (no feedthrough); F_y = s(p − y_v) + d_p(ṗ − ẏ_v) with ṗ = v tan ψ + lΩ/cos ψ (Eq. 2) depends
    on y_v, y_v_dot and v.  creep tyre: Fy, Mz do not depend on the position y (no memory)."""
    md = read_model_description(str(fmus["rigid"].fmu))
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert deps["psi"] == set() and deps["mode"] == set()
    assert deps["F_y"] == {"v", "y_v", "y_v_dot"}
    md = read_model_description(str(fmus["creep_tyre"].fmu))
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert "y" not in deps["Fy"] and "yaw" in deps["Fy"]
    md = read_model_description(str(fmus["delay_tyre"].fmu))
    deps = {o.variable.name: {d.name for d in (o.dependencies or [])} for o in md.outputs}
    assert deps["Fy"] == {"y", "yaw"}


def test_contact_tolerances_match_simulate():
    """The FMU's contact-rule tolerances are those of the in-process simulation (one source of truth
    is asserted here because fmu_build does not import the analysis layer)."""
    from shimmy_fmu.analysis.simulate import _OPTION_DEFAULTS
    from shimmy_fmu.fmu_build.ports import CONTACT_DEFAULTS

    assert {k: _OPTION_DEFAULTS[k] for k in CONTACT_DEFAULTS} == CONTACT_DEFAULTS


# -- 2. agreement with the in-process simulations ------------------------------------------------------
def test_rigid_wheel_rolling_reproduces_simulate(fmus):
    """Vehicle side at rest: the FMU reproduces ``simulate`` to 1e-9 (issue 6 §2).  Same integrator
    code and tolerances; the FMU's outputs at communication points come from the dense output without
    restarting, so the step sequence is the in-process one."""
    from shimmy_fmu.analysis.simulate import simulate

    T = 1.0
    sim = simulate("rigid-wheel", RIGID_P, init={"psi": 0.05}, t_end=T, options={"dt_out": 0.01})
    res = simulate_fmu(str(fmus["rigid"].fmu), stop_time=T, output_interval=0.01, start_values={"psi_0": 0.05})
    i = np.searchsorted(sim.t, res["time"] - 1e-12)
    assert np.max(np.abs(sim.t[i] - res["time"])) < 1e-12
    assert np.max(np.abs(sim.states["psi"][i] - res["psi"])) < 1e-9
    assert np.max(np.abs(sim.states["Omega"][i] - res["psi_dot"])) < 1e-9
    assert np.max(np.abs(sim.states["p"][i] - res["p"])) < 1e-9


def test_rigid_wheel_hybrid_reproduces_simulate(fmus):
    """Rolling/sliding switching inside the FMU (low friction, large initial angle) reproduces the
    in-process hybrid simulation to 1e-9, including the mode sequence (parameters set at run time)."""
    from shimmy_fmu.analysis.simulate import simulate

    P = dict(RIGID_P, mu_s=0.2, mu_d=0.1)
    T = 0.4
    sim = simulate("rigid-wheel", P, init={"psi": 0.3}, t_end=T, options={"dt_out": 0.01})
    assert len(sim.events) >= 3 and sim.status == "ok"
    res = simulate_fmu(str(fmus["rigid"].fmu), stop_time=T, output_interval=0.01,
                       start_values={"psi_0": 0.3, "mu_s": 0.2, "mu_d": 0.1})
    k = _grid_after_events(sim)
    ts = sim.t[k]
    i = k[np.searchsorted(ts, res["time"] - 1e-12)]
    assert np.max(np.abs(sim.states["psi"][i] - res["psi"])) < 1e-9
    assert np.max(np.abs(sim.states["Omega"][i] - res["psi_dot"])) < 1e-9
    modes = np.array([0 if m == "rolling" else 1 for m in np.asarray(sim.mode)[i]])
    assert np.array_equal(modes, res["mode"]) and 1 in modes


def test_creep_tyre_towed_reproduces_simulate(fmus):
    """creep-tyre towed-wheel FMU vs ``simulate`` to 1e-9 (same integrator and tolerances)."""
    from shimmy_fmu.analysis.simulate import simulate

    T = 0.5
    sim = simulate("creep-tyre", CREEP_P, init={"psi": 0.05}, t_end=T, options={"dt_out": 0.01})
    res = simulate_fmu(str(fmus["creep"].fmu), stop_time=T, output_interval=0.01, start_values={"psi_0": 0.05})
    for a, b in (("psi", "psi"), ("Omega", "psi_dot"), ("q0", "q0")):
        assert np.max(np.abs(sim.states[a] - res[b])) < 1e-9


def test_delay_tyre_towed_reproduces_dde_simulate(fmus):
    """delay-tyre towed-wheel FMU (memory inside) vs ``dde_simulate`` to 1e-9: the same RK4 and memory
    code; the communication step is 10 in-process steps, cut into 10 sub-steps by ``dt_max``."""
    from shimmy_fmu.analysis.dde.simulate import simulate

    T = 0.2
    sim = simulate("delay-tyre", DELAY_P, init={"psi": 0.02}, t_end=T)
    dt = sim.extra["dt"]
    h = 10 * dt
    res = simulate_fmu(str(fmus["delay"].fmu), stop_time=T, output_interval=h, step_size=h,
                       start_values={"psi_0": 0.02, "dt_max": dt * (1 + 1e-9)})
    j = np.searchsorted(sim.t, res["time"] - 1e-12)
    assert np.max(np.abs(sim.t[j] - res["time"])) < 1e-12
    assert np.max(np.abs(sim.states["psi"][j] - res["psi"])) < 1e-9
    assert np.max(np.abs(sim.outputs["M_contact"][j] - res["M_contact"])) < 1e-9 * 1e3


def test_any_communication_step_gives_the_same_trajectory(fmus):
    """canHandleVariableCommunicationStepSize is honest: random step sizes and a fixed 1 ms step give
    the same ψ at common times (the integration is not disturbed by communication points: equal to
    rounding of the dense-output evaluation)."""
    rng = np.random.default_rng(1)
    a = Loop(fmus["rigid"].fmu, stop=0.5)
    a.init(psi_0=0.05)
    b = Loop(fmus["rigid"].fmu, "b", stop=0.5)
    b.init(psi_0=0.05)
    for _ in range(50):
        a.step(0.01)
        n = int(rng.integers(1, 6))
        cuts = np.sort(rng.uniform(0, 0.01, n - 1))
        steps = np.diff(np.r_[0.0, cuts, 0.01])
        t_target = a.t
        for h in steps[:-1]:
            b.step(float(h))
        b.step(t_target - b.t)
        assert abs(a.get("psi")[0] - b.get("psi")[0]) < 1e-13
    a.close()
    b.close()


# -- 3. state: rollback bit for bit --------------------------------------------------------------------
@pytest.mark.parametrize("key,start,inputs", [
    ("rigid", {"psi_0": 0.3, "mu_s": 0.2, "mu_d": 0.1}, {}),
    ("creep", {"psi_0": 0.05}, {}),
    ("creep_tyre", {}, {"vx": 10.0, "yaw": 0.01}),
    ("delay", {"psi_0": 0.02}, {}),
    ("delay_tyre", {}, {"vx": 1.0, "yaw": 0.02, "yaw_rate": 0.1}),
    ("creep_c", {"psi_0": 0.05}, {}),
])
def test_rollback_reproduces_outputs_bit_for_bit(fmus, key, start, inputs):
    """getFMUstate / setFMUstate / (de)serialise keep ALL hidden state (integrator, mode, time, memory):
    re-stepping after a restore reproduces every output exactly, also when one state is restored
    twice and after a serialisation round trip (issue 6 §3)."""
    L = Loop(fmus[key].fmu)
    L.init(**start, **inputs)
    outs = [v.name for v in L.md.modelVariables if v.causality == "output" and v.type == "Real"]
    h = 2e-3

    def run(n):
        rows = []
        for i in range(n):
            if "yaw_rate" in inputs:  # keep pose inputs consistent with the rates
                L.set(yaw=inputs["yaw"] + inputs["yaw_rate"] * L.t)
            L.step(h)
            rows.append(L.get(*outs))
        return np.array(rows)

    run(40)
    st = L.s.getFMUstate()
    t_saved = L.t
    ref = run(60)
    for _ in range(2):
        L.s.setFMUstate(st)
        L.t = t_saved
        assert np.array_equal(run(60), ref)
    blob = L.s.serializeFMUstate(st)
    st2 = L.s.deSerializeFMUstate(blob)
    L.s.setFMUstate(st2)
    L.t = t_saved
    assert np.array_equal(run(60), ref)
    L.s.freeFMUstate(st)
    L.s.freeFMUstate(st2)
    L.close()


# -- 4. robustness: tests/test_fmu_errors.py (fmi2Error for bad parameters, non-finite inputs, failing
#    steps, wrong times; the host survives; the C host) ---------------------------------------------


# -- 5. unique code per build, no host shimmy_fmu ----------------------------------------------------
_CHILD = textwrap.dedent('''
    import json, sys
    if len(sys.argv) > 5:
        sys.path.insert(0, sys.argv[5]); import shimmy_fmu  # a different shimmy_fmu imported by the host
    from fmpy import read_model_description, extract
    from fmpy.fmi2 import FMU2Slave
    def open_(path, name, start):
        md = read_model_description(path)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate(); s.setupExperiment(startTime=0.0, stopTime=0.5); s.enterInitializationMode()
        for k, v in start.items():
            s.setReal([vr[k]], [v])
        s.exitInitializationMode()
        return s, vr
    a1 = open_(sys.argv[1], "a1", {"psi_0": 0.05})
    a2 = open_(sys.argv[1], "a2", {"psi_0": 0.05})
    b = open_(sys.argv[2], "b", {"psi_0": 0.05})
    c = open_(sys.argv[3], "c", {"psi_0": 0.05})
    d = open_(sys.argv[4], "d", {"vx": 1.0, "yaw": 0.02})
    t = 0.0
    for i in range(50):
        for s, vr in (a1, a2, b, c, d):
            s.doStep(t, 0.01)
        t += 0.01
    out = {k: s.getReal([vr["psi" if "psi" in vr else "Fy"]])[0] for k, (s, vr) in
           zip(["a1", "a2", "b", "c", "d"], (a1, a2, b, c, d))}
    out["modules"] = sorted({m.split(".")[0] for m in sys.modules if m.startswith("shimmy")})
    out["host_shimmy"] = getattr(sys.modules.get("shimmy_fmu"), "__file__", None)
    print(json.dumps(out))
''')


def _child(args, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", _CHILD, *map(str, args)], capture_output=True, text=True,
                       cwd=str(tmp_path), env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_fmus_side_by_side_in_a_fresh_process(fmus, tmp_path):
    """Two instances of one FMU, a second build of the same model, FMUs of other models, all in one
    process that never imported shimmy_fmu: each runs its own uniquely named code (issue 6 §3).
    Expected: identical builds and instances agree exactly; the rigid wheel equals ``simulate``
    (to 1e-9, as above); no module named shimmy_fmu is imported by the FMUs."""
    from shimmy_fmu.analysis.simulate import simulate

    second = build_fmu("rigid-wheel", RIGID_P, out_dir=tmp_path / "second")
    assert second.build_tag != fmus["rigid"].build_tag
    out = _child([fmus["rigid"].fmu, second.fmu, fmus["creep"].fmu, fmus["delay_tyre"].fmu], tmp_path)
    assert out["a1"] == out["a2"] == out["b"]
    sim = simulate("rigid-wheel", RIGID_P, init={"psi": 0.05}, t_end=0.5, options={"dt_out": 0.5})
    assert out["a1"] == pytest.approx(sim.states["psi"][-1], abs=1e-9)
    assert "shimmy_fmu" not in out["modules"] and out["host_shimmy"] is None
    assert sum(m.startswith("shimmy_rt_") for m in out["modules"]) == 4


def test_fmu_ignores_a_different_shimmy_fmu_in_the_host(fmus, tmp_path):
    """A host that imported another 'shimmy_fmu' (here a decoy whose runtime integrator is broken)
    still runs the FMU's own bundled code: same numbers as in a clean process."""
    decoy = tmp_path / "decoy"
    (decoy / "shimmy_fmu" / "runtime").mkdir(parents=True)
    (decoy / "shimmy_fmu" / "__init__.py").write_text("DECOY = True\n")
    (decoy / "shimmy_fmu" / "runtime" / "__init__.py").write_text("")
    (decoy / "shimmy_fmu" / "runtime" / "integrator.py").write_text("raise ImportError('decoy integrator')\n")
    (decoy / "shimmy_fmu" / "errors.py").write_text("raise ImportError('decoy errors')\n")
    args = [fmus["rigid"].fmu, fmus["rigid"].fmu, fmus["creep"].fmu, fmus["delay_tyre"].fmu]
    clean = _child(args, tmp_path)
    dirty = _child(args + [decoy], tmp_path)
    assert dirty["host_shimmy"].startswith(str(decoy))
    for k in ("a1", "c", "d"):
        assert dirty[k] == clean[k]


# -- 6. independent importers ------------------------------------------------------------------------
def _libcosim_run(path, start, t_end, h, names):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=str(path), instance_name="x"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    for k, v in start.items():
        ex.real_initial_value(i, vr[k], float(v))
    ex.simulate_until(int(round(t_end * 1e9)))
    return obs.last_real_values(i, [vr[n] for n in names])


@pytest.mark.parametrize("key,start,names", [
    ("rigid", {"psi_0": 0.05}, ["psi", "psi_dot", "F_y"]),
    ("creep", {"psi_0": 0.05}, ["psi", "q0"]),
    ("creep_tyre", {"vx": 10.0, "yaw": 0.01}, ["Fy", "Mz", "q0"]),
    ("delay", {"psi_0": 0.02}, ["psi", "M_contact"]),
    ("delay_tyre", {"vx": 1.0, "yaw": 0.02}, ["Fy", "Mz"]),
])
def test_libcosimpy_and_fmpy_agree(fmus, key, start, names):
    """libcosimpy (OSP's C++ master on FMI Library) and fmpy's low-level loop run the same FMU with
    the same step and no stop time: results agree to rounding (1e-12 relative), and fmpy's
    ``simulate_fmu`` agrees with both (it passes a stop time, which only ends the last internal step
    exactly there: agreement to the integrator tolerance, 1e-7 relative)."""
    T, h = 0.2, 1e-3
    lc = _libcosim_run(fmus[key].fmu, start, T, h, names)
    L = Loop(fmus[key].fmu, stop=None)
    L.init(**start)
    for _ in range(int(round(T / h))):
        L.step(h)
    fl = L.get(*names)
    L.close()
    for a, b in zip(lc, fl):
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15)
    res = simulate_fmu(str(fmus[key].fmu), stop_time=T, output_interval=h, start_values=start)
    for n, b in zip(names, fl):
        assert res[n][-1] == pytest.approx(b, rel=1e-7, abs=1e-9)


# -- 7. tyre kinds: closed-form steady states ----------------------------------------------------------
def test_creep_tyre_steady_drift_and_standstill(fmus):
    """Constant forward speed V along ground x with the wheel yawed by ψ: the stationary Eq. (9)
    (q̇0 = 0 with V_y = −V sin ψ, V_x = V cos ψ) gives q0 = σ tan ψ; Fy, Mz are then the
    declaration's creep law at that q0 (H4's law; what the FMU adds is the kinematics).  The
    relaxation time σ/(V cos ψ) = 15 ms, so after 0.5 s the transient is e^{-33}; what remains is the
    integrator's error control (rtol 1e-8, atol 1e-10 on q0 ≈ 1.5e-3 m): tolerance 1e-7 relative.
    At standstill (zero velocities) q̇0 = 0: the deformation and forces are frozen exactly."""
    import casadi as ca

    from shimmy_fmu.equations import get_model
    from shimmy_fmu.equations.creep_tyre import creep_force_moment

    vals = get_model("creep-tyre").resolve(CREEP_P)
    psi = 0.01
    L = Loop(fmus["creep_tyre"].fmu)
    L.init(vx=10.0, yaw=psi)
    for _ in range(500):
        L.step(1e-3)
    q0, Fy, Mz = L.get("q0", "Fy", "Mz")
    q0_ss = vals["sigma"] * math.tan(psi)
    assert q0 == pytest.approx(q0_ss, rel=1e-7)
    cm = creep_force_moment(q0_ss, vals["a"], vals["sigma"], vals["c"], vals["N"], vals["mu_d"])
    assert Fy == pytest.approx(float(ca.evalf(cm["F_y"])), rel=2e-7)
    assert Mz == pytest.approx(-float(ca.evalf(cm["M_z"])), rel=2e-7)
    L.set(vx=0.0, vy=0.0, yaw_rate=0.0)
    before = L.get("q0", "Fy", "Mz")
    for _ in range(100):
        L.step(1e-2)
    assert L.get("q0", "Fy", "Mz") == before
    L.close()


def test_delay_tyre_steady_drift_and_standstill(fmus):
    """Wheel rolling along ground x at V with heading ψ (σ = 0): the stuck tips lie on the straight
    path of the leading edge, so in wheel axes q(x) = (a − x) tan ψ and
    Fy = c∫q dx = 2a²c tan ψ, Mz = c∫x q dx = −(2/3)a³c tan ψ, exact for the memory's polyline once
    the leading edge has rolled more than 2a (here 0.3 m of rolling vs 2a = 0.1 m).  At standstill
    nothing is laid or sheared: the forces stay exactly."""
    from shimmy_fmu.equations import get_model

    vals = get_model("delay-tyre").resolve(DELAY_P)
    a, c, psi = vals["a"], vals["c"], 0.02
    L = Loop(fmus["delay_tyre"].fmu)
    L.init(vx=1.0, yaw=psi)
    for _ in range(300):
        L.step(1e-3)
    Fy, Mz = L.get("Fy", "Mz")
    assert Fy == pytest.approx(2 * a * a * c * math.tan(psi), rel=1e-9)
    assert Mz == pytest.approx(-2 / 3 * a**3 * c * math.tan(psi), rel=1e-9)
    L.set(vx=0.0)
    before = L.get("Fy", "Mz")
    for _ in range(100):
        L.step(1e-2)
    assert L.get("Fy", "Mz") == before
    L.close()


def test_towing_speed_change_at_straight_running_excites_nothing(fmus):
    """Symmetry: at ψ = Ω = p = 0 with the vehicle side at rest a change of the towing speed v
    cannot start a lateral motion (the jump law ΔΩ = −Gᵀ(M g₀ + B)Δv/(GᵀMG) vanishes: at ψ = 0 v only
    enters the forward velocity components, orthogonal to the lateral ones)."""
    L = Loop(fmus["rigid"].fmu)
    L.init()
    for k in range(20):
        L.set(v=1.0 + 0.1 * k)
        L.step(0.01)
    assert L.get("psi", "psi_dot", "p", "F_y") == [0.0, 0.0, 0.0, 0.0]
    L.close()


def test_contact_memory_bounded_over_long_runs(fmus):
    """Bounded memory (issue 6 §3): the serialised FMU state (which holds the whole contact memory)
    has the same size after 1000 and after 20000 steps of rolling, up to the few points by which the
    kept window fluctuates (±8 points of 14 numbers, i.e. a few kB)."""
    L = Loop(fmus["delay_tyre"].fmu)
    L.init(vx=1.0, yaw=0.02)
    sizes = []
    for n in (1000, 20000):
        while L.t < n * 1e-3 - 1e-9:
            L.step(1e-3)
        st = L.s.getFMUstate()
        sizes.append(len(L.s.serializeFMUstate(st)))
        L.s.freeFMUstate(st)
    assert abs(sizes[1] - sizes[0]) < 8 * 14 * 30
    L.close()


# -- 8. fallback without a C compiler ------------------------------------------------------------------
def test_no_compiler_fallback_runs_and_agrees(fmus, tmp_path):
    """Without a compiler the build says so and stores CasADi serialisations (casadi needed at run
    time); the FMU gives the compiled FMU's results (same SX algorithm evaluated by CasADi's virtual
    machine instead of C: equal to rounding, amplified at most mildly over 0.5 s of stable motion)."""
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        r = build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path, compiler=None)
    assert r.compiled is False and any("casadi" in n for n in r.notes)
    with zipfile.ZipFile(r.fmu) as z:
        assert "casadi" in z.read("resources/requirements.txt").decode()
    a = simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=0.01, start_values={"psi_0": 0.05})
    b = simulate_fmu(str(fmus["creep"].fmu), stop_time=0.5, output_interval=0.01, start_values={"psi_0": 0.05})
    assert np.max(np.abs(a["psi"] - b["psi"])) < 1e-10


def test_unknown_kind_and_parameter_are_clear_errors(tmp_path):
    """Bad input to build_fmu raises ParameterError naming the thing and the choices."""
    from shimmy_fmu.errors import ParameterError

    with pytest.raises(ParameterError, match="no FMU of kind 'tyre'.*towed-wheel"):
        build_fmu("rigid-wheel", kind="tyre", out_dir=tmp_path)
    with pytest.raises(ParameterError, match="'q' is not a parameter"):
        build_fmu("rigid-wheel", {"q": 1}, out_dir=tmp_path)


def test_towing_speed_ramp_follows_the_varying_speed_equations(fmus):
    """A towing-speed ramp v(t) = 1 + 2t m/s (FMI: v constant over each step, here its value at the
    step's midpoint) against an independent formulation: the rolling equations with the v̇ terms of
    Lagrange's equations, Gᵀ(M q̈ + h − Q + B v̇) = 0 with q̈ = G Ω̇ + a₀ + g₀ v̇ (q̇ = G Ω + g₀ v,
    B = ∂²T/∂q̇∂v), integrated by scipy's solve_ivp at rtol 1e-11 with v(t) continuous.  The FMU
    instead applies the momentum-conserving jump at each step (ports.py), a different
    discretisation of the same physics: the error must shrink with the step (measured at 4 and
    1 ms) and be small (the midpoint hold makes it second order: tolerance 1e-5 rad at 1 ms for a
    response of ~0.05 rad).  Sanity: at v̇ = 0 the formula is the declared rolling Ω̇."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    from shimmy_fmu.equations import get_model
    from shimmy_fmu.equations.rigid_wheel import lagrangian_parts

    m = get_model("rigid-wheel")
    S = {n: p.symbol for n, p in m.parameters.items()}
    S.update({n: s.symbol for n, s in m.states.items()})
    S.update({n: u.symbol for n, u in m.inputs.items()})
    vdot = ca.SX.sym("vdot")
    phi, dp, dphi = ca.SX.sym("phi"), ca.SX.sym("dp"), ca.SX.sym("dphi")
    par = {k: S[k] for k in ("m_c", "m_w", "R", "l", "s", "d_p", "d_psi", "v", "y_v", "y_v_dot")}
    lp = lagrangian_parts(S["psi"], S["p"], phi, S["Omega"], dp, dphi, par)
    dep = ca.vertcat(dp, dphi)
    sol = -ca.solve(ca.jacobian(lp["vP"], dep), ca.substitute(lp["vP"], dep, ca.DM.zeros(2)))

    def sub(e):
        return ca.substitute(e, dep, sol)

    qd = sub(lp["qd"])
    G, g0 = ca.jacobian(qd, S["Omega"]), ca.jacobian(qd, S["v"])
    a0 = ca.mtimes(ca.jacobian(qd, lp["q"]), qd)
    M, h, Q = sub(lp["M"]), sub(lp["h"]), sub(lp["Q"])
    B = sub(ca.jacobian(ca.gradient(lp["T"], lp["qd"]), S["v"]))
    Om_dot = -ca.mtimes(G.T, ca.mtimes(M, a0 + g0 * vdot) + h - Q + B * vdot) / ca.mtimes(G.T, ca.mtimes(M, G))
    x = ca.vertcat(S["psi"], S["Omega"], S["p"])
    vals = m.resolve(RIGID_P)
    pv = [vals[n] for n in m.parameters]
    f = ca.Function("f", [x, vdot, m.u_sym, m.p_sym], [ca.vertcat(S["Omega"], Om_dot, sol[0])])
    # sanity: at v̇ = 0 this is the declared rolling right-hand side
    x0 = [0.05, 0.3, 0.01]
    assert np.allclose(np.array(f(x0, 0.0, [0, 0], pv)).ravel(),
                       np.array(m.rhs_function("rolling")(x0, [0, 0], pv)).ravel(), rtol=1e-12, atol=1e-12)
    p_idx = list(m.parameters).index("v")

    def rhs(t, y):
        pp = list(pv)
        pp[p_idx] = 1.0 + 2.0 * t
        return np.array(f(y, 2.0, [0, 0], pp)).ravel()

    T = 0.4
    ref = solve_ivp(rhs, (0, T), [0.05, 0.0, 0.0], rtol=1e-11, atol=1e-13)
    errs = []
    for hstep in (4e-3, 1e-3):
        L = Loop(fmus["rigid"].fmu, stop=T)
        L.init(psi_0=0.05)
        while L.t < T - 1e-12:
            L.set(v=1.0 + 2.0 * (L.t + hstep / 2))
            L.step(hstep)
        errs.append(abs(L.get("psi")[0] - ref.y[0, -1]))
        L.close()
    # second order: 4x smaller step -> ~16x smaller error (measured 1.7e-6 -> 1.0e-7)
    assert errs[0] / errs[1] > 10 and errs[1] < 1e-5


def test_compiled_stepper_reproduces_simulate(fmus):
    """stepper="c" (the compiled Dormand–Prince, which the in-process simulation runs too for this
    model) reproduces simulate to the issue's 1e-9 through fmpy's simulate_fmu (bit for bit in
    tests/test_compiled_stepper.py, where the FMU's stop time is simulate's t_end), and is comm-step
    independent: 1 ms and 10 ms steps agree to 1e-12 (the inputs do not change, so the integrator
    never restarts and the outputs are its dense output; 1e-12 allows for the interpolation's rounding)."""
    from shimmy_fmu.analysis.simulate import simulate

    T = 0.5
    sim = simulate("creep-tyre", CREEP_P, init={"psi": 0.05}, t_end=T, options={"dt_out": 0.01})
    res = simulate_fmu(str(fmus["creep_c"].fmu), stop_time=T, output_interval=0.01, start_values={"psi_0": 0.05})
    for a, b in (("psi", "psi"), ("Omega", "psi_dot"), ("q0", "q0")):
        assert np.max(np.abs(sim.states[a] - res[b])) < 1e-9
    fine = simulate_fmu(str(fmus["creep_c"].fmu), stop_time=T, output_interval=0.01, step_size=1e-3,
                        start_values={"psi_0": 0.05})
    assert np.max(np.abs(fine["psi"][::1] - res["psi"])) < 1e-12


def test_compiled_stepper_is_refused_for_hybrid_models(tmp_path):
    """The C stepper has no events: asking for it on the rolling/sliding wheel is a clear error."""
    from shimmy_fmu.errors import ParameterError

    with pytest.raises(ParameterError, match="single-mode model without events"):
        build_fmu("rigid-wheel", out_dir=tmp_path, stepper="c")


def test_harness_reports_a_failing_fmu_and_keeps_the_results(fmus):
    """cosimulate stops at a refused step with a status naming the time and the FMU's message (the
    delay tyre passing |ψ| = π/2, as in test_failing_step...) and returns the samples up to there."""
    from shimmy_fmu.harness import cosimulate

    r = cosimulate({"w": fmus["delay"].fmu}, [], t_end=0.05, step=1e-3,
                   start_values={"w": {"psi_0": 1.0, "Omega_0": 200.0}})
    assert r.status == "error" and r.message.startswith("stopped at t=") and "reached pi/2" in r.message
    assert 0 < len(r.t) < 51 and np.all(np.isfinite(r["w.psi"]))
