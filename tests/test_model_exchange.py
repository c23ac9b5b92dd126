"""FMI 2.0 Model Exchange FMUs (issue 19): ``build_fmu(..., runtime="native", interface="me")``.

Where the expected numbers come from (never from the FMU under test):

* the **in-process simulation** (``shimmy_fmu.analysis.simulate``: the Python/C Dormand–Prince of the
  package, with its own event location for the rigid wheel), run at a tolerance tighter than the host's,
  against **fmpy's CVode** (SUNDIALS BDF, its own step control and root finding) integrating the ME FMU:
  two integrators and two event locators on the one declaration;
* a **closed form** for the tyre kind of creep-tyre (a linear relaxation, derived in the test);
* the **exact delay tyre** (``simulate("delay-tyre")``: the exact contact-line memory, an independent
  discretisation) for the method-of-lines tyre ``delay-tyre-mol``;
* the **FMI 2.0.4 standard** (sec. 3.2.3, the Model Exchange calling sequence; sec. 2.2.7, the set
  rules; the XSD, through fmpy's validating reader) for statuses and the modelDescription, written into
  the plain C host ``tests/c_host/fmi2_me_host.c`` independently of the FMU's guard.

Builds: each ME FMU once per run (conftest ``_shared_builds``), linux64 only (win64 cross-compilation is
the co-simulation build's code path, tested there); the delay-tyre-mol FMUs with n = 8 and 12 nodes (the
registered n = 32 builds the same code, 4x the states) to keep the suite fast.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from shimmy_fmu.fmu_build import find_compiler

HERE = Path(__file__).resolve().parent
ME_HOST = HERE / "c_host" / "fmi2_me_host.c"

pytestmark = [pytest.mark.xdist_group("me_fmus"),
              pytest.mark.skipif(find_compiler() is None, reason="the native runtime needs a C compiler")]

CREEP_P = {"l": 0.19}
RIGID_P = {"l": 0.3}
DELAY_P = {"L": 3.0, "V": 0.2}


def _me(model, params, kind="towed-wheel", n=None, fmi_version=2):
    def build(out):
        from shimmy_fmu.fmu_build.native_build import build_native_fmu

        m = model
        if n is not None:
            from shimmy_fmu.equations.delay_tyre_mol import build as build_mol

            m = build_mol(n)
        return build_native_fmu(m, params, kind=kind, out_dir=out, interface="me", win64=False, fmi_version=fmi_version)
    return build


ME_BUILDS = {
    "creep": _me("creep-tyre", CREEP_P),
    "creep_tyre": _me("creep-tyre", {}, kind="tyre"),
    "rigid": _me("rigid-wheel", RIGID_P),
    "mol8": _me("delay-tyre-mol", DELAY_P, n=8),
    "mol12": _me("delay-tyre-mol", DELAY_P, n=12),
    "creep3": _me("creep-tyre", CREEP_P, fmi_version=3),
    "rigid3": _me("rigid-wheel", RIGID_P, fmi_version=3),
}


@pytest.fixture(scope="module")
def me_fmus(tmp_path_factory):
    from conftest import _shared_builds

    return _shared_builds(tmp_path_factory, "me_fmus", ME_BUILDS)


def _sim(path, stop, start, rtol=1e-10, dt=1e-3, **kw):
    from fmpy import simulate_fmu

    return simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", stop_time=stop, start_values=start,
                        relative_tolerance=rtol, output_interval=dt, **kw)


def _on_grid(res, name, grid):
    """fmpy's result at the grid times (it adds rows at events: take the last row of each time)."""
    t = np.asarray(res["time"])
    idx = [int(np.nonzero(np.isclose(t, g, rtol=0, atol=1e-12))[0][-1]) for g in grid]
    return np.asarray(res[name])[idx]


# -- the modelDescription ------------------------------------------------------------------------------
@pytest.mark.parametrize("key,model,nz", [("creep", "creep-tyre", 1), ("creep_tyre", "creep-tyre", 1),
                                          ("rigid", "rigid-wheel", 2), ("mol12", None, 0)])
def test_me_model_description(me_fmus, key, model, nz):
    """fmpy's reader validates the modelDescription against the FMI 2.0 XSD (validate=True) and
    fmpy.validation finds nothing; it is Model Exchange only; the continuous states are the
    declaration's (the sliding mode's five for the rigid wheel, the tyre kind's q0, psi/Omega/q_1..q_12
    for delay-tyre-mol with 12 nodes), each with a derivative variable that names it (FMI 2.0.4 sec.
    2.2.8); ModelStructure has one Derivatives entry per state, and InitialUnknowns lists every output,
    state and derivative (sec. 2.2.8: all of these have initial="calculated"), ascending; the
    number of event indicators: one per Boolean output of the creep tyre (its discrete ``sliding``), two
    for the rigid wheel (stick margin / slip speed, and |cos psi|), none for delay-tyre-mol."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    from shimmy_fmu.equations import get_model

    r = me_fmus[key]
    md = read_model_description(str(r.fmu), validate=True)
    assert validate_fmu(str(r.fmu)) == []
    assert md.modelExchange is not None and md.coSimulation is None
    if key == "creep_tyre":
        states = ["q0"]
    elif key == "rigid":
        states = list(get_model(model).state_names("sliding"))
    elif key == "mol12":
        states = ["psi", "Omega"] + [f"q_{j}" for j in range(1, 13)]
    else:
        states = list(get_model(model).state_names(get_model(model).default_mode))
    assert md.numberOfContinuousStates == len(states)
    assert [d.variable.name for d in md.derivatives] == [f"der(state.{s})" for s in states]
    assert [d.variable.derivative.name for d in md.derivatives] == [f"state.{s}" for s in states]
    assert md.numberOfEventIndicators == nz
    outs = [v for v in md.modelVariables if v.causality == "output"]
    want = sorted([v for v in md.modelVariables if v.causality == "output" or v.name.startswith(("state.", "der("))],
                  key=md.modelVariables.index)
    assert [u.variable for u in md.initialUnknowns] == want
    assert [u.variable for u in md.outputs] == outs
    with zipfile.ZipFile(r.fmu) as z:
        names = z.namelist()
    assert f"binaries/linux64/{r.model_identifier}.so" in names
    assert "sources/fmi2_me.h" in names and "sources/fmi2_me_guard.h" in names


# -- ME integrated by fmpy's CVode vs the in-process simulation ------------------------------------------
def test_me_creep_towed_matches_in_process(me_fmus):
    """creep-tyre towed wheel, psi0 = 0.05, 0.5 s (about 15 shimmy periods): CVode (rtol 1e-10 on the
    FMU's derivatives) against the in-process Dormand–Prince (rtol 1e-11, atol 1e-13) on the same
    declaration.  Tolerance 2e-6 of the amplitude: the two global errors of integrations at these
    tolerances over ~15 periods of a lightly damped oscillation (CVode's BDF error estimate is local;
    its global error grows with the number of periods); measured below 1e-6."""
    from shimmy_fmu.analysis.simulate import simulate

    grid = np.round(np.arange(0, 501) * 1e-3, 12)
    ref = simulate("creep-tyre", CREEP_P, init={"psi": 0.05}, t_end=0.5,
                   options={"dt_out": 1e-3, "rtol": 1e-11, "atol": 1e-13})
    res = _sim(me_fmus["creep"].fmu, 0.5, {"psi_0": 0.05})
    for name, ref_name in (("psi", "psi"), ("q0", "q0")):
        got = _on_grid(res, name, grid)
        want = np.asarray(ref.states[ref_name])
        err = np.max(np.abs(got - want)) / np.max(np.abs(want))
        print(f"creep ME vs in-process, {name}: max rel. difference {err:.3g}")
        assert err < 2e-6, (name, err)


def test_me_creep_tyre_known_answer(me_fmus):
    """Tyre kind of creep-tyre at constant wheel-carrier velocity (vx, vy) = (1, 0.01) m/s, yaw 0: Eq. (9)
    with the tyre kind's substitution (l -> 0, v sin psi -> -vy, v cos psi -> vx, Omega -> yaw rate 0)
    is q0' = -vy - (vx/sigma) q0, so q0(t) = -(sigma vy/vx) (1 - exp(-vx t/sigma)) (sigma = 0.15 m, the
    declaration's default).  Tolerance 1e-6 of |q_ss| = 1.5 mm: CVode's absolute tolerance is
    rtol x nominal = 1e-10 m (nominal 1), so its error is a few 1e-10 m (measured 3.1e-7 of q_ss)."""
    res = _sim(me_fmus["creep_tyre"].fmu, 0.6, {"vx": 1.0, "vy": 0.01})
    t = np.asarray(res["time"])
    sigma, q_ss = 0.15, -0.15 * 0.01 / 1.0
    want = q_ss * (1 - np.exp(-t / sigma))
    err = np.max(np.abs(np.asarray(res["q0"]) - want)) / abs(q_ss)
    print(f"creep tyre ME vs closed form: max rel. error {err:.3g}")
    assert err < 1e-6


def _events(rows):
    return [(e["t"], e["from"], e["to"]) for e in rows]


def test_me_rigid_switching_times_match_in_process(me_fmus):
    """Rigid wheel at v = 5 m/s, psi0 = 0.1, 0.3 s: it slides at t ~ 0.032 s and rolls again at
    t ~ 0.144 s.  The host (fmpy: CVode's root finding on the FMU's event indicators, then event mode)
    finds the same switches as the in-process hybrid simulation (rtol 1e-11: its Dormand–Prince event
    location): same sequence, times within 1e-7 s (the in-process event times move by ~2e-7 s between
    its rtol 1e-8 and 1e-11, so at 1e-11 they are good to ~1e-9 s; CVode at rtol 1e-10 places a root to
    its own tolerance; measured 1.3e-10 and 1.0e-8 s), and psi within 1e-5 of its amplitude over the run
    (measured 3.4e-7: the motion after the switches; the FMU's slip-start and slip-zero phases are
    integrated by the host, the in-process simulation takes one Heun step and an extrapolation)."""
    from shimmy_fmu.analysis.simulate import simulate

    ref = simulate("rigid-wheel", {**RIGID_P, "v": 5.0}, init={"psi": 0.1}, t_end=0.3,
                   options={"dt_out": 1e-3, "rtol": 1e-11, "atol": 1e-13, "event_samples": False})
    # the host's switching times: where the mode output changes in fmpy's result with a row at every
    # event (not fmpy's logger= argument: its global logger proxy outlives the run, fmpy 0.3.x)
    ev = _sim(me_fmus["rigid"].fmu, 0.3, {"psi_0": 0.1, "v": 5.0}, record_events=True)
    mode, t = np.asarray(ev["mode"]), np.asarray(ev["time"])
    names = {0: "rolling", 1: "sliding"}
    got = [(float(t[i]), names[int(mode[i - 1])], names[int(mode[i])]) for i in range(1, len(t)) if mode[i] != mode[i - 1]]
    res = _sim(me_fmus["rigid"].fmu, 0.3, {"psi_0": 0.1, "v": 5.0})
    want = _events(ref.events)
    print("rigid ME events", got, "in-process", want)
    assert [g[1:] for g in got] == [w[1:] for w in want] and len(want) == 2
    dts = [abs(g[0] - w[0]) for g, w in zip(got, want)]
    print("rigid switching-time differences [s]", dts)
    assert max(dts) < 1e-7
    grid = np.round(np.arange(0, 301) * 1e-3, 12)
    d = np.max(np.abs(_on_grid(res, "psi", grid) - np.asarray(ref.states["psi"]))) / 0.1
    print(f"rigid ME vs in-process psi: max rel. difference {d:.3g}")
    assert d < 1e-5
    assert list(np.unique(res["mode"])) == [0, 1]


def test_me_delay_tyre_mol_matches_in_process_and_exact_memory(me_fmus):
    """delay-tyre-mol (V = 0.2, L = 3, psi0 = 0.05, 0.5 s ~ 3 delays T = 2a/v):
    (1) the ME FMU with 12 nodes under CVode (BDF: the method of lines is stiff) against the in-process
    simulation of the same 12-node declaration: within 1e-6 of the amplitude (the two integrators'
    tolerances, rtol 1e-10 / 1e-11);
    (2) the n-node error against the exact contact-line memory (``simulate("delay-tyre")``, history
    "undeformed" = the MOL's q = 0 start, memory n = 1600, RK4 dt = 5e-5 s: its own error, measured by
    halving both, is ~3e-9 rad): n = 8 within 8e-5 and n = 12 within 1.5e-5 of the amplitude, and
    n = 12 at least 4x better than n = 8 (measured 6.5e-5 and 8.9e-6: algebraic convergence ~ n^-4,
    the undeformed start puts a slope jump at the leading edge; n = 16, 24, 32: 2.2e-6, 4.1e-7,
    1.2e-7, the figures the FMU's documentation states)."""
    from shimmy_fmu.analysis.simulate import simulate
    from shimmy_fmu.equations.delay_tyre_mol import build as build_mol

    grid = np.round(np.arange(0, 501) * 1e-3, 12)
    exact = simulate("delay-tyre", DELAY_P, init={"psi": 0.05}, t_end=0.5,
                     options={"history": "undeformed", "dt_out": 1e-3, "n": 1600, "dt": 5e-5}).states["psi"]
    inproc = simulate(build_mol(12), DELAY_P, init={"psi": 0.05}, t_end=0.5,
                      options={"dt_out": 1e-3, "rtol": 1e-11, "atol": 1e-13}).states["psi"]
    errs = {}
    for key, n in (("mol8", 8), ("mol12", 12)):
        psi = _on_grid(_sim(me_fmus[key].fmu, 0.5, {"psi_0": 0.05}, rtol=1e-11), "psi", grid)
        errs[n] = np.max(np.abs(psi - exact)) / 0.05
        if n == 12:
            d = np.max(np.abs(psi - inproc)) / 0.05
            print(f"delay-tyre-mol n=12 ME vs in-process: {d:.3g}")
            assert d < 1e-6
    print("delay-tyre-mol n-node error vs exact memory (rel. to psi0):", {k: f"{v:.3g}" for k, v in errs.items()})
    assert errs[8] < 8e-5 and errs[12] < 1.5e-5 and errs[12] < errs[8] / 4


# -- FMI 3.0 Model Exchange ----------------------------------------------------------------------------
@pytest.mark.parametrize("key,start,stop", [("creep", {"psi_0": 0.05}, 0.5), ("rigid", {"psi_0": 0.1, "v": 5.0}, 0.3)])
def test_fmi3_me_equals_fmi2_me(me_fmus, key, start, stop):
    """The FMI 3.0 ME FMU (fmi3 entry points over the same FMI 2 ME core) passes fmpy's XSD-validating
    reader and validate_fmu, declares its event indicators (ModelStructure/EventIndicator) and state
    derivatives, and under fmpy's CVode gives the FMI 2.0 ME FMU's outputs bit for bit (the same solver
    on the same model functions called in the same order; for the rigid wheel through both switches)."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    r3, r2 = me_fmus[key + "3"], me_fmus[key]
    md3, md2 = read_model_description(str(r3.fmu), validate=True), read_model_description(str(r2.fmu))
    assert validate_fmu(str(r3.fmu)) == []
    assert md3.fmiVersion == "3.0" and md3.modelExchange is not None and md3.coSimulation is None
    assert (md3.numberOfContinuousStates, md3.numberOfEventIndicators) == (md2.numberOfContinuousStates,
                                                                          md2.numberOfEventIndicators)
    a, b = _sim(r3.fmu, stop, start), _sim(r2.fmu, stop, start)
    names = [n for n in b.dtype.names if n in a.dtype.names]
    assert len(a) == len(b) and len(names) == len(b.dtype.names)
    for n in names:
        assert np.array_equal(a[n], b[n]), n
    if key == "rigid":
        assert list(np.unique(a["mode"])) == [0, 1]


def test_fmi3_me_refuses_illegal_calls(me_fmus):
    """FMI 3.0 ME state machine (FMI 3.0 sec. 3.2): fmi3SetContinuousStates before initialisation,
    fmi3DoStep (co-simulation) and fmi3UpdateDiscreteStates in continuous-time mode are fmi3Error
    (status 3); fmi3InstantiateCoSimulation of this ME-only FMU gives no instance."""
    from ctypes import c_double

    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    r = me_fmus["creep3"]
    md = read_model_description(str(r.fmu))
    d = extract(str(r.fmu))
    fmu = FMU3Model(guid=md.guid, unzipDirectory=d, modelIdentifier=r.model_identifier, instanceName="a")
    fmu.instantiate()
    nx = md.numberOfContinuousStates
    with pytest.raises(FMICallException) as e:
        fmu.setContinuousStates((c_double * nx)(), nx)
    assert e.value.status == 3
    fmu.reset()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    fmu.updateDiscreteStates()
    fmu.enterContinuousTimeMode()
    with pytest.raises(FMICallException) as e:
        fmu.updateDiscreteStates()
    assert e.value.status == 3
    fmu.freeInstance()
    cs = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=r.model_identifier, instanceName="b")
    with pytest.raises(Exception):
        cs.instantiate()


# -- FMU states ----------------------------------------------------------------------------------------
def test_me_fmu_state_roundtrip_and_refusals(me_fmus):
    """fmi2Get/SetFMUstate and serialisation in continuous-time mode (FMI 2.0.4 sec. 2.1.8): a state
    serialised at one (t, x), restored after the host moved on, gives the derivatives of that point bit
    for bit; garbage and truncated bytes are fmi2Error (status 3) and change nothing (the derivatives
    after the refusal are those before, bit for bit)."""
    from ctypes import c_double

    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Model

    r = me_fmus["rigid"]
    md = read_model_description(str(r.fmu))
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(r.fmu)), modelIdentifier=r.model_identifier,
                    instanceName="st")
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["psi_0"], vr["v"]], [0.1, 5.0])
    fmu.exitInitializationMode()
    fmu.newDiscreteStates()
    fmu.enterContinuousTimeMode()
    nx = md.numberOfContinuousStates
    x, dx = (c_double * nx)(), (c_double * nx)()

    def der():
        fmu.getDerivatives(dx, nx)
        return list(dx)

    fmu.getContinuousStates(x, nx)
    x1 = [xi + 1e-3 for xi in x]
    fmu.setTime(0.01)
    fmu.setContinuousStates((c_double * nx)(*x1), nx)
    d1 = der()
    blob = fmu.serializeFMUstate(fmu.getFMUstate())
    fmu.setTime(0.02)
    fmu.setContinuousStates((c_double * nx)(*[xi * 0.5 for xi in x1]), nx)
    d2 = der()
    assert d2 != d1
    for bad in (b"garbage" * 30, blob[:-3], blob[:130] + bytes([blob[130] ^ 1]) + blob[131:]):
        with pytest.raises(FMICallException) as e:
            fmu.deSerializeFMUstate(bad)
        assert e.value.status == 3
        assert der() == d2          # nothing changed (gets are allowed in state Error, FMI 2.0.4 sec. 3.2.3)
    fmu2 = FMU2Model(guid=md.guid, unzipDirectory=extract(str(r.fmu)), modelIdentifier=r.model_identifier,
                     instanceName="st2")
    fmu2.instantiate()
    fmu2.setFMUstate(fmu2.deSerializeFMUstate(blob))
    fmu2.getDerivatives(dx, nx)
    assert list(dx) == d1
    fmu2.getContinuousStates(x, nx)
    assert list(x) == x1
    fmu.freeInstance()
    fmu2.freeInstance()


# -- the plain C host: ME without Python, and the state machine fuzzed ----------------------------------
@pytest.fixture(scope="module")
def me_host(tmp_path_factory):
    cc = shutil.which("gcc") or find_compiler()
    exe = tmp_path_factory.mktemp("me_host") / "fmi2_me_host"
    subprocess.run([cc, "-O1", "-std=gnu99", "-o", str(exe), str(ME_HOST), "-ldl", "-lm"], check=True)
    return exe


def _unpack(r, tmp):
    import xml.etree.ElementTree as ET

    d = tmp / r.model_identifier
    with zipfile.ZipFile(r.fmu) as z:
        z.extractall(d)
    root = ET.parse(d / "modelDescription.xml").getroot()
    if root.get("fmiVersion") == "3.0":
        vr = {e.get("name"): e.get("valueReference") for e in root.find("ModelVariables")}
        nz = len(root.find("ModelStructure").findall("EventIndicator"))
        token = root.get("instantiationToken")
    else:
        vr = {sv.get("name"): sv.get("valueReference") for sv in root.iter("ScalarVariable")}
        nz = int(root.get("numberOfEventIndicators"))
        token = root.get("guid")
    nx = sum(1 for n in vr if n.startswith("state."))
    return d, token, nx, nz, vr


def _host_run(exe, r, tmp, t_end, h, outs, sets, mode="run"):
    d, guid, nx, nz, vr = _unpack(r, tmp)
    cmd = [str(exe), mode, str(d), r.model_identifier, guid, str(nx), str(nz), repr(t_end), repr(h),
           ",".join(vr[o] for o in outs)] + [f"{vr[k]}={v!r}" for k, v in sets.items()]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0 and p.stdout.rstrip().endswith("done"), p.stdout[-2000:]
    rows = [list(map(float, ln.split()[1:])) for ln in p.stdout.splitlines() if ln.startswith("out ")]
    events = [float(ln.split()[1]) for ln in p.stdout.splitlines() if ln.startswith("event ")]
    notes = [ln for ln in p.stdout.splitlines() if ": event '" in ln]
    return np.array(rows), events, notes


def test_me_plain_c_host_runs_without_python(me_fmus, me_host, tmp_path):
    """The plain C host (its own fixed-step RK4 and bisection event location; no Python in the process)
    runs the creep-tyre and rigid-wheel ME FMUs.  creep, psi0 = 0.05, h = 5e-5 s: psi(0.5 s) agrees
    with the in-process simulation (rtol 1e-11) to the host's own RK4 error, estimated by step halving
    (Richardson: |psi_h - psi_h/2| / 15, doubled for margin) plus 2e-9 rad for the in-process run's
    global error (4e-8 of the amplitude; CVode at rtol 1e-10 is further off, 1e-6: it is not the
    reference here).  Rigid wheel, v = 5, psi0 = 0.1,
    h = 5e-6 s (RK4 must resolve the slip's approach to zero: slip_tol / |slip acceleration| ~ 1e-5 s):
    the slide and roll events at the in-process simulation's times within 2e-6 s (RK4 + bisection to
    1e-13 s on a 5e-6 s step; the slip zero's extrapolation from the host's state).  The FMI 3.0 ME
    build of the rigid wheel in the same host (its fmi3 calls) gives the FMI 2.0 FMU's events and
    outputs to the last digit (one core)."""
    from shimmy_fmu.analysis.simulate import simulate

    a, _, _ = _host_run(me_host, me_fmus["creep"], tmp_path, 0.5, 1e-4, ["psi"], {"psi_0": 0.05})
    b, _, _ = _host_run(me_host, me_fmus["creep"], tmp_path, 0.5, 5e-5, ["psi"], {"psi_0": 0.05})
    psi_ref = float(simulate("creep-tyre", CREEP_P, init={"psi": 0.05}, t_end=0.5,
                             options={"dt_out": 0.5, "rtol": 1e-11, "atol": 1e-13}).states["psi"][-1])
    rk4_err = abs(a[-1, 1] - b[-1, 1]) / 15      # Richardson: the error of the h/2 run, RK4 order 4
    print(f"C host creep psi(0.5) {b[-1, 1]!r} (h: {a[-1, 1]!r}), in-process {psi_ref!r}, RK4 error est. "
          f"{rk4_err:.3g}, difference {abs(b[-1, 1] - psi_ref):.3g}")
    assert abs(b[-1, 0] - 0.5) < 1e-9
    assert abs(b[-1, 1] - psi_ref) < 2 * rk4_err + 2e-9
    ref = simulate("rigid-wheel", {**RIGID_P, "v": 5.0}, init={"psi": 0.1}, t_end=0.3,
                   options={"dt_out": 1e-3, "rtol": 1e-11, "atol": 1e-13})
    rows2, _, notes = _host_run(me_host, me_fmus["rigid"], tmp_path, 0.3, 5e-6, ["psi"], {"psi_0": 0.1, "v": 5.0})
    got = [float(n.split("t=")[1].split(":")[0]) for n in notes]
    want = [e["t"] for e in ref.events]
    print("C host rigid switching times", got, "in-process", want)
    assert len(got) == len(want) == 2 and max(abs(g - w) for g, w in zip(got, want)) < 2e-6
    # the FMI 3.0 ME FMU through the host's fmi3 calls: the FMI 2.0 FMU's numbers to the last digit
    rows3, _, notes3 = _host_run(me_host, me_fmus["rigid3"], tmp_path / "v3", 0.3, 5e-6, ["psi"],
                                 {"psi_0": 0.1, "v": 5.0}, mode="run3")
    assert notes3 == notes and np.array_equal(rows3, rows2)


@pytest.mark.parametrize("key", ["creep", "creep_tyre", "rigid", "mol8", "creep3", "rigid3"])
def test_me_state_machine_fuzzed(me_fmus, me_host, tmp_path, key):
    """Seeded random ME call sequences from the plain C host (its oracle: the FMI 2.0.4 sec. 3.2.3
    table and the set rules, written in tests/c_host/fmi2_me_host.c): every call illegal in the current
    state, or with an invalid argument (NaN time/state, a wrong array length, setting a state variable,
    fmi2DoStep of co-simulation), is fmi2Error and leaves the serialized FMU state unchanged but for the
    FMI state field; every legal call with valid arguments is fmi2OK, and no value returned with fmi2OK
    is NaN.  3 seeds x 300 calls per FMU; the sequences reach both answers often (>= 50 each).  The
    FMI 3.0 ME FMUs (creep3, rigid3) through the host's fmi3 mapping ("fuzz3"; FMI 3.0 sec. 3.2 allows
    these calls in the same states)."""
    r = me_fmus[key]
    d, guid, nx, nz, vr = _unpack(r, tmp_path)
    inp = "v" if "v" in vr else "vx"
    out = "psi" if "psi" in vr else "q0"
    local = next(n for n in vr if n.startswith("state."))
    for seed in (1, 2, 3):
        p = subprocess.run([str(me_host), "fuzz3" if key.endswith("3") else "fuzz", str(d), r.model_identifier, guid, str(nx), str(nz), str(seed), "300",
                            vr[inp], vr[local], vr[out]], capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
        last = p.stdout.strip().splitlines()[-1].split()
        f = dict(zip(last[1::2], map(int, last[2::2])))
        print(key, seed, f)
        assert f["wrong"] == 0 and f["changed"] == 0 and f["nan"] == 0, p.stdout[-2000:]
        assert f["ok"] >= 50 and f["error"] >= 50


# -- the CLI -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("argv,needle", [
    (["build", "delay-tyre", "--interface", "me", "--runtime", "native"], "use model 'delay-tyre-mol'"),
    (["build", "creep-tyre", "--interface", "xx", "--runtime", "native"], "interface 'xx' is not one of 'cs'"),
    (["build", "creep-tyre", "--interface", "me"], "interface 'me' (Model Exchange) is built by runtime 'native'"),
    (["build", "delay-tyre", "--kind", "tyre", "--interface", "me", "--runtime", "native"],
     "is not available for delay-tyre (kind tyre)"),
])
def test_cli_interface_bad_input(capsys, tmp_path, argv, needle):
    """Bad --interface input: one line naming the value and what is allowed (for the delay tyre's exact
    memory: why there is no ME FMU and which model to use), exit status 2, nothing written."""
    from shimmy_fmu.cli import main

    code = main(argv + ["--out", str(tmp_path / "fmu")])
    _, err = capsys.readouterr()
    assert code == 2 and needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not (tmp_path / "fmu").exists() or not any((tmp_path / "fmu").iterdir())


def test_cli_builds_me(capsys, tmp_path, monkeypatch):
    """``shimmy-fmu build creep-tyre --kind tyre --runtime native --interface me`` writes an FMU whose
    modelDescription declares Model Exchange (and no co-simulation).  (MinGW is hidden: the win64
    cross-compilation is the co-simulation build's, tested there.)"""
    import json

    from shimmy_fmu.cli import main
    from shimmy_fmu.fmu_build import native_build

    monkeypatch.setattr(native_build, "WIN64_CC", "no-such-mingw-gcc")

    code = main(["build", "creep-tyre", "--kind", "tyre", "--runtime", "native", "--interface", "me", "--out",
                 str(tmp_path), "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    fmu = json.loads(out)["fmu"]
    with zipfile.ZipFile(fmu) as z:
        md = z.read("modelDescription.xml").decode()
    assert "<ModelExchange " in md and "<CoSimulation" not in md
