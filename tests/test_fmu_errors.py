"""FMU errors (issue 6 §5) and a host that is not a Python program (issue 6 §7).

pythonfmu 0.7.0 alone cannot return fmi2Error; the FMI status shim (:mod:`shimmy_fmu.fmu_build.shim`)
that every compiled build puts in front of its wrapper does.  The expected statuses are the FMI
2.0 standard's (fmi2Error = 3 for an invalid parameter or input, §2.1.3), the bounds in the expected
messages are the declaration's, and the numbers a C host prints are compared with an independent
importer (fmpy's low-level loop) running the same FMU.  Whatever can crash a process runs in a
subprocess that must print "alive" at its end.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import sysconfig
import textwrap
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException

from shimmy_fmu.equations import get_model
from shimmy_fmu.fmu_build import build_fmu, find_compiler

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmu_common import CREEP_P, Loop, refuse  # noqa: E402  (fixture ``fmus``: conftest.py)

HOST_C = Path(__file__).resolve().parent / "c_host" / "fmi2_host.c"


def _twins(fmu, **init):
    """The instance under test and its untouched twin, both initialised with ``init``."""
    A, B = Loop(fmu, "a"), Loop(fmu, "b")
    A.init(**init)
    B.init(**init)
    return A, B


def _step_both(A, B, n, h=0.01):
    """n equal steps of the instance under test and of its twin."""
    for _ in range(n):
        A.step(h)
        B.step(h)


def _bounds(model: str, name: str) -> str:
    """The declared interval of a parameter, written as the FMU's messages write it."""
    from shimmy_fmu.fmu_build.spec import inclusive_bound

    p = get_model(model).parameters[name]
    # FMI bounds are inclusive: the FMU declares and checks an exclusive bound as the inclusive one just
    # inside it (fmu_build/spec.py inclusive_bound, issue 18)
    lo_v = p.min if p.min_inclusive or not math.isfinite(p.min) else inclusive_bound(p.min, +1, p.default)
    hi_v = p.max if p.max_inclusive or not math.isfinite(p.max) else inclusive_bound(p.max, -1, p.default)
    lo = f"{lo_v:g}" if math.isfinite(lo_v) else "-inf"
    hi = f"{hi_v:g}" if math.isfinite(hi_v) else "inf"
    return ("[" if math.isfinite(lo_v) else "(") + f"{lo}, {hi}" + ("]" if math.isfinite(hi_v) else ")")


def _run(code: str, *args, env=None, timeout=300):
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=env)
    return r


# -- the shim is there, and the modelDescription is pythonfmu's ----------------------------------------
def test_compiled_builds_carry_the_status_shim(fmus):
    """binaries/linux64/<id>.so is the shim (it exports the 34 functions of FMI 2.0 for co-simulation
    and needs no libpython), pythonfmu's wrapper sits beside it as <id>_pythonfmu.so (the standard
    allows extra files there)."""
    r = fmus["rigid"]
    with zipfile.ZipFile(r.fmu) as z:
        names = z.namelist()
        shim = z.read(f"binaries/linux64/{r.model_identifier}.so")
    assert f"binaries/linux64/{r.model_identifier}_pythonfmu.so" in names
    assert b"_Py_NoneStruct" not in shim and b"fmi2DeSerializeFMUstate" in shim


# -- §5: fmi2Error ------------------------------------------------------------------------------------
_BAD_PARAMETER = '''
    import json, sys
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, \\
        fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
    from fmpy import calloc, free
    path, name, value = sys.argv[1], sys.argv[2], float(sys.argv[3])
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bad")
    log = []
    cbs = fmi2CallbackFunctions()
    cbs.logger = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: log.append([st, msg.decode()]))
    cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    s.instantiate(loggingOn=True, callbacks=cbs)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr[name]], [value])
    out = {}
    for what, call in (("exit", s.exitInitializationMode), ("step", lambda: s.doStep(0.0, 1e-3))):
        try:
            call()
            out[what] = 0
        except FMICallException as e:
            out[what] = e.status
    s.freeInstance()
    out["log"] = log
    print(json.dumps(out))
    print("alive")
'''


def test_bad_parameter_is_fmi2Error_and_the_host_survives(fmus):
    """m_c = −1 kg is outside the declared interval of a mass: fmi2ExitInitializationMode answers
    fmi2Error (3) with a logged message naming parameter, value and bounds, the next fmi2DoStep is
    fmi2Error too, fmi2FreeInstance works and the process lives to print "alive"."""
    r = _run(_BAD_PARAMETER, fmus["rigid"].fmu, "m_c", -1.0)
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == "alive"
    out = json.loads(lines[-2])
    assert out["exit"] == 3 and out["step"] == 3
    expected = f"parameter 'm_c' = -1.0 is outside {_bounds('rigid-wheel', 'm_c')}"
    assert expected == f"parameter 'm_c' = -1.0 is outside [{1e-9 * get_model('rigid-wheel').parameters['m_c'].default:g}, 10000]"
    assert any(st == 3 and expected in msg for st, msg in out["log"])


def test_reset_after_a_bad_parameter_starts_afresh(fmus):
    """After fmi2Error at initialisation, fmi2Reset (allowed after fmi2Error, FMI 2.0 §2.1.6) gives a
    fresh instance: with good start values it runs exactly like an untouched twin (bit for bit)."""
    A = Loop(fmus["rigid"].fmu, "a")
    A.set(m_c=-1.0)
    with pytest.raises(FMICallException) as e:
        A.s.exitInitializationMode()
    assert e.value.status == 3
    A.s.reset()
    A.s.setupExperiment(startTime=0.0)
    A.s.enterInitializationMode()
    A.init(psi_0=0.05)
    B = Loop(fmus["rigid"].fmu, "b")
    B.init(psi_0=0.05)
    _step_both(A, B, 10)
    assert A.get("psi", "psi_dot") == B.get("psi", "psi_dot")
    A.close()
    B.close()


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nonfinite_input_is_fmi2Error_and_not_taken(fmus, bad):
    """A non-finite input value: fmi2SetReal answers fmi2Error with a message naming the variable;
    no value of that call is taken (also not the finite one beside it).  Expected: after a finite
    value the run equals an untouched twin bit for bit (same code, same inputs: exact equality is
    the only honest tolerance)."""
    A, B = _twins(fmus["rigid"].fmu, psi_0=0.05)
    _step_both(A, B, 5)
    assert refuse(A, lambda: A.s.setReal([A.vr["y_v_dot"], A.vr["y_v"]], [1e-3, bad])) == 3
    assert "variable 'y_v'" in A.messages() and "must be a finite number" in A.messages()
    A.set(y_v=0.0)
    _step_both(A, B, 5)
    assert A.get("psi", "psi_dot", "F_y") == B.get("psi", "psi_dot", "F_y")
    A.close()
    B.close()


#: the value reference reserved for the status channel between the shim and the slave (documented)
RESERVED_VR = 0x7FFFFFF0


def test_nonexistent_value_reference_is_fmi2Error(fmus):
    """FMI 2.0 (§2.1.7, §2.1.3): a value reference not in the modelDescription is an invalid
    argument, i.e. fmi2Error.  The FMU's value references are 0..n-1 with n the number of
    ScalarVariables of its modelDescription; n itself, 2^32 - 1 (which reached Python as -1 and read
    the last variable) and the reserved 0x7FFFFFF0 are refused by each of the six get/set functions
    with a message naming the value reference and the valid range, a refused fmi2SetReal takes no
    value (also not the valid one beside it): afterwards the run equals an untouched twin bit for
    bit (same code, same inputs: exact equality is the only honest tolerance)."""
    A, B = _twins(fmus["rigid"].fmu, psi_0=0.05)
    n = len(A.md.modelVariables)
    assert sorted(A.vr.values()) == list(range(n))
    calls = {"fmi2GetReal": lambda v: A.s.getReal([A.vr["psi"], v]),
             "fmi2GetInteger": lambda v: A.s.getInteger([v]),
             "fmi2GetBoolean": lambda v: A.s.getBoolean([v]),
             "fmi2SetReal": lambda v: A.s.setReal([A.vr["y_v"], v], [1e-3, 1.0]),
             "fmi2SetInteger": lambda v: A.s.setInteger([v], [1]),
             "fmi2SetBoolean": lambda v: A.s.setBoolean([v], [True])}
    for bad in (n, 0xFFFFFFFF, RESERVED_VR):
        for what, call in calls.items():
            del A.log[:]
            assert refuse(A, lambda: call(bad)) == 3, (what, bad)
            assert f"{what}: value reference {bad} does not exist" in A.messages()
            assert f"0..{n - 1}" in A.messages()
    _step_both(A, B, 5)
    assert A.get("psi", "psi_dot", "F_y") == B.get("psi", "psi_dot", "F_y")
    A.close()
    B.close()


def test_model_failure_in_a_step_is_fmi2Error_until_a_state_is_restored(fmus):
    """The delay-tyre towed wheel with ψ₀ = 1 rad spinning at 200 rad/s passes |ψ| = π/2, where the
    model ends (the wheel across the towing direction; dde_simulate stops there too): the step
    answers fmi2Error with the traceback logged, later steps answer fmi2Error, and after
    fmi2SetFMUstate (FMI 2.0 §2.1.3: the way on after an error) steps succeed again."""
    L = Loop(fmus["delay"].fmu)
    L.init(psi_0=1.0, Omega_0=200.0)
    st = L.s.getFMUstate()
    with pytest.raises(FMICallException) as e:
        for _ in range(100):
            L.step(1e-3)
    assert e.value.status == 3
    msg = L.messages()
    assert "reached pi/2" in msg and "Traceback" in msg
    with pytest.raises(FMICallException) as e:
        L.s.doStep(currentCommunicationPoint=L.t, communicationStepSize=1e-3)
    assert e.value.status == 3 and "an earlier step failed" in L.messages()
    L.s.setFMUstate(st)
    L.t = 0.0
    L.step(1e-4)
    assert math.isfinite(L.get("psi")[0])
    L.s.freeFMUstate(st)
    L.close()


def test_step_at_the_wrong_time_or_size_is_fmi2Error_and_harmless(fmus):
    """fmi2DoStep with a non-positive step or from a time the FMU is not at answers fmi2Error with a
    message and leaves the state alone: the run then equals an untouched twin bit for bit."""
    A, B = _twins(fmus["creep"].fmu, psi_0=0.05)
    _step_both(A, B, 1)
    for t, h in ((A.t, 0.0), (A.t, -1e-3), (A.t + 0.5, 1e-3)):
        assert refuse(A, lambda: A.s.doStep(currentCommunicationPoint=t, communicationStepSize=h)) == 3
    assert "must be a finite number > 0" in A.messages() and "but the FMU is at t=" in A.messages()
    _step_both(A, B, 5)
    assert A.get("psi", "q0") == B.get("psi", "q0")
    A.close()
    B.close()


_INJECTED = '''
    import glob, sys
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    path = sys.argv[1]
    md = read_model_description(path)
    d = str(extract(path))
    # an exception escaping the slave (ours never lets one escape; this one is injected)
    with open(glob.glob(d + "/resources/shimmy_rt_*/fmu_slave.py")[0], "a") as fh:
        fh.write("\\n\\ndef slave_do_step(self, current_time, step_size):\\n    raise RuntimeError('injected')\\n")
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="f")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    for _ in range(2):
        try:
            s.doStep(0.0, 0.01)
        except FMICallException as e:
            print("status", e.status)
    s.freeInstance()
    print("alive")
'''


def test_fatal_error_does_not_take_the_host_down(fmus):
    """An exception that escapes the Python slave is fmi2Fatal (pythonfmu); the next call would
    reach pythonfmu's half-destroyed instance (measured: segmentation fault), so the shim answers
    every later call with fmi2Fatal itself and fmi2FreeInstance frees only its own part: the
    process lives."""
    r = _run(_INJECTED, fmus["rigid"].fmu)
    assert r.returncode == 0, r.stderr[-3000:]
    mine = [ln for ln in r.stdout.splitlines() if ln.startswith(("status", "alive"))]  # fmpy prints the log too
    assert mine == ["status 4", "status 4", "alive"]
    assert "only fmi2FreeInstance is allowed" in r.stdout


_LIBCOSIM = '''
    import sys
    from fmpy import read_model_description
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.WARNING)
    path, name, value = sys.argv[1], sys.argv[2], float(sys.argv[3])
    vr = {v.name: v.valueReference for v in read_model_description(path).modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(1e6))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="x"))
    ex.add_observer(CosimObserver.create_last_value())
    ex.real_initial_value(i, vr[name], value)
    print("simulate_until", ex.simulate_until(int(1e8)), flush=True)
    del ex
    print("alive")
'''


def test_libcosimpy_reports_failure_and_survives(fmus):
    """libcosim aborts the process on an fmi2Error during initialisation (it calls
    fmi2ExitInitializationMode in a worker thread without catching: measured, libcosimpy 0.0.6),
    so when the calling host is libcosim the shim answers that error with fmi2Warning and the first
    fmi2DoStep with fmi2Error, which libcosim reports: simulate_until returns False, the process lives, and the
    reason (parameter, value, bounds) is in libcosim's log."""
    r = _run(_LIBCOSIM, fmus["rigid"].fmu, "m_c", -1.0)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    mine = [ln for ln in r.stdout.splitlines() if ln.startswith(("simulate_until", "alive"))]  # libcosim logs too
    assert mine == ["simulate_until False", "alive"]
    text = r.stdout + r.stderr
    assert f"parameter 'm_c' = -1.0 is outside {_bounds('rigid-wheel', 'm_c')}" in text
    assert "refused: the initialisation failed" in text


_LIBCOSIM_AND_FMPY = '''
    import json, sys
    from fmpy import read_model_description, extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    log_output_level(CosimLogLevel.WARNING)
    path, name, value = sys.argv[1], sys.argv[2], float(sys.argv[3])
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(1e6))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=path, instance_name="x"))  # libcosim instantiates here
    ex.add_observer(CosimObserver.create_last_value())
    ex.real_initial_value(i, vr[name], value)

    def fmpy_statuses():
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="fmpy")
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setReal([vr[name]], [value])
        out = []
        for call in (s.exitInitializationMode, lambda: s.doStep(0.0, 1e-3)):
            try:
                call()
                out.append(0)  # fmpy raises for every status above fmi2Warning
            except FMICallException as e:
                out.append(e.status)
        s.freeInstance()
        return out

    out = {"fmpy_before": fmpy_statuses()}
    out["simulate_until"] = ex.simulate_until(int(1e8))
    out["fmpy_after"] = fmpy_statuses()
    print(json.dumps(out), flush=True)
    del ex
    print("alive")
'''


def test_libcosim_detection_is_per_caller_not_per_process(fmus):
    """One process holds a libcosimpy execution and an fmpy FMU2Slave of the same FMU, both with
    m_c = -1 kg.  The shim decides "the host is libcosim" per instance, from the library that called
    fmi2Instantiate, so fmpy (whose call comes from ctypes/libffi) gets the FMI 2.0 status fmi2Error
    (3, §2.1.3) at fmi2ExitInitializationMode and at the step, before and after libcosim's run, while
    libcosim's own instance keeps the deferred error: simulate_until returns False and the process
    lives.  (With detection per process, fmpy got fmi2Warning at fmi2ExitInitializationMode.)"""
    r = _run(_LIBCOSIM_AND_FMPY, fmus["rigid"].fmu, "m_c", -1.0)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith(("{", "alive"))]  # libcosim logs too
    assert lines[-1] == "alive", (r.stdout + r.stderr)[-3000:]
    out = json.loads(lines[-2])
    assert out == {"fmpy_before": [3, 3], "simulate_until": False, "fmpy_after": [3, 3]}


@pytest.fixture(scope="module")
def fallback(tmp_path_factory):
    """A creep-tyre build without a C compiler (no shim) and the warnings its build raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path_factory.mktemp("fallback"), compiler=None)
    return r, [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]


def test_fallback_build_without_compiler_reports_fmi2Discard(fallback):
    """Without a C compiler there is no shim (documented): the bad start value is logged with status
    error at initialisation, exitInitializationMode answers fmi2OK and the step fmi2Discard (2) —
    pythonfmu's own mapping — and the process lives."""
    r, warned = fallback
    assert any("no C compiler" in w for w in warned)
    assert any("fmi2Discard" in n for n in r.notes)
    with zipfile.ZipFile(r.fmu) as z:
        assert not any(n.endswith("_pythonfmu.so") for n in z.namelist())
    out = _run(_BAD_PARAMETER, r.fmu, "sigma", -0.1)
    assert out.returncode == 0, out.stderr[-3000:]
    lines = out.stdout.strip().splitlines()
    res = json.loads(lines[-2])
    assert lines[-1] == "alive" and res["exit"] == 0 and res["step"] == 2
    expected = f"parameter 'sigma' = -0.1 is outside {_bounds('creep-tyre', 'sigma')}"
    assert any(st == 3 and expected in msg for st, msg in res["log"])


def test_fallback_build_reads_nonexistent_value_references_as_nan(fallback):
    """Without the shim pythonfmu answers every get with fmi2OK, so the slave itself must not read
    a variable for a value reference that does not exist: the FMU's value references are 0..n-1
    (n ScalarVariables in the modelDescription); n and 2^32 - 1 (which reaches Python as -1, and read
    the last variable, atol, before) give NaN for Real, 0 for Integer and false for Boolean, each
    logged as not existing, while a valid value reference beside them reads its start value (the
    modelDescription's, exactly)."""
    L = Loop(fallback[0].fmu, "f")
    n = len(L.md.modelVariables)
    assert sorted(L.vr.values()) == list(range(n))
    start = {v.name: float(v.start) for v in L.md.modelVariables if v.type == "Real" and v.start is not None}
    name = next(k for k in ("sigma", "atol") if k in start)
    got = L.s.getReal([0xFFFFFFFF, L.vr[name], n])
    assert math.isnan(got[0]) and got[1] == start[name] and math.isnan(got[2])
    assert L.s.getInteger([0xFFFFFFFF, n]) == [0, 0]
    assert L.s.getBoolean([0xFFFFFFFF, n]) == [False, False]
    msg = L.messages()
    assert f"value reference {n} does not exist" in msg and "value reference 4294967295 does not exist" in msg
    L.s.freeInstance()


# -- §7: a host that is not a Python program --------------------------------------------------------------
def _libpython() -> str | None:
    so = sysconfig.get_config_var("INSTSONAME")
    path = os.path.join(sysconfig.get_config_var("LIBDIR") or "", so or "")
    return path if so and os.path.exists(path) else None


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler for the C host")
    if _libpython() is None:
        pytest.skip("this Python has no shared libpython to preload")
    exe = tmp_path_factory.mktemp("c_host") / "fmi2_host"
    subprocess.run([cc, "-O2", "-o", str(exe), str(HOST_C), "-ldl"], check=True, capture_output=True)
    return exe


def _host_env(preload=True) -> dict:
    """The README's recipe: preload the libpython of the Python that should run the FMU and put that
    environment's bin directory first on PATH (pythonfmu's interpreter takes its prefix from the
    python3 found there); nothing else of this process is inherited."""
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin"}
    if preload:
        env["LD_PRELOAD"] = _libpython()
    return env


def _host(c_host, fmu, h, n, outs, start, preload=True, unzipped=None, env=None):
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = unzipped or extract(str(fmu))
    args = [str(c_host), str(d), md.coSimulation.modelIdentifier, md.guid, repr(h), str(n),
            ",".join(str(vr[o]) for o in outs)] + [f"{vr[k]}={v!r}" for k, v in start.items()]
    r = subprocess.run(args, capture_output=True, text=True, env=env if env is not None else _host_env(preload),
                       timeout=300)
    return r


@pytest.mark.parametrize("key,start", [("creep", {"psi_0": 0.05}), ("delay_tyre", {"vx": 1.0, "yaw": 0.02})])
def test_c_host_reproduces_fmpy_bit_for_bit(fmus, c_host, key, start):
    """A C program (no Python of its own) runs the FMU with the README's recipe; its outputs after
    each of 200 steps of 1 ms equal those of fmpy's low-level loop in this process bit for bit (the
    same FMU code and inputs; only the host differs, so exact equality is expected), and it exits
    with 0 (pythonfmu's double release of its interpreter state at exit, which aborted this host
    every run, is prevented by the shim)."""
    md = read_model_description(str(fmus[key].fmu))
    outs = [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    h, n = 1e-3, 200
    r = _host(c_host, fmus[key].fmu, h, n, outs, start)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    rows = np.array([[float(x) for x in ln.split()[1:]] for ln in r.stdout.splitlines() if ln.startswith("out ")])
    assert rows.shape == (n, 1 + len(outs)) and "freed" in r.stdout and r.stdout.rstrip().endswith("done")
    L = Loop(fmus[key].fmu, stop=None)
    L.init(**start)
    ref = []
    for _ in range(n):
        L.step(h)
        ref.append(L.get(*outs))
    L.close()
    assert np.array_equal(rows[:, 1:], np.array(ref))
    assert np.any(rows[:, 1:] != 0.0)


def test_c_host_sees_fmi2Error_and_exits_normally(fmus, c_host):
    """An out-of-range parameter set before exitInitializationMode: the C host gets status 3 and
    the logged message, the refused step is 3 too, fmi2FreeInstance returns and the host exits 0."""
    r = _host(c_host, fmus["creep"].fmu, 1e-3, 5, ["psi"], {"sigma": -0.1})
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    out = r.stdout
    assert "status exitInitializationMode 3" in out and "status doStep 3 (after the failure)" in out
    assert f"parameter 'sigma' = -0.1 is outside {_bounds('creep-tyre', 'sigma')}" in out
    assert out.rstrip().endswith("freed\ndone")


def test_c_host_in_a_plain_environment_runs_the_fmu(fmus, c_host):
    """Issue 13 sec. 3 (replaces issue 6's "without preload: a message, no crash"): a C host with
    nothing of this Python in its environment (``env -i PATH=/usr/bin:/bin``, no LD_PRELOAD) runs the
    FMU, because the shim loads the shared libpython recorded at build and puts that Python first on
    PATH of the process (pythonfmu takes its prefix from there).  Expected: the same outputs as with
    the README's preload recipe, bit for bit (same FMU code and inputs; only how libpython got into
    the process differs), and a normal exit."""
    args = (c_host, fmus["creep"].fmu, 1e-3, 50, ["psi", "q0"], {"psi_0": 0.05})
    plain = _host(*args, env={"PATH": "/usr/bin:/bin"})
    assert plain.returncode == 0, (plain.stdout + plain.stderr)[-3000:]
    assert plain.stdout.rstrip().endswith("freed\ndone")
    recipe = _host(*args)
    rows = [ln for ln in plain.stdout.splitlines() if ln.startswith("out ")]
    assert len(rows) == 50 and rows == [ln for ln in recipe.stdout.splitlines() if ln.startswith("out ")]


def test_c_host_gets_its_path_back(fmus, c_host, tmp_path):
    """The shim changes the host's PATH only while pythonfmu starts its interpreter: a plain C host
    (``env -i PATH=/usr/bin:/bin``) sees the same PATH before and after a successful fmi2Instantiate."""
    exe = tmp_path / "path_check"
    subprocess.run([find_compiler(), "-O2", "-o", str(exe), str(HOST_C.parent / "path_check.c"), "-ldl"], check=True,
                   capture_output=True)
    md = read_model_description(str(fmus["creep"].fmu))
    d = extract(str(fmus["creep"].fmu))
    r = subprocess.run([str(exe), d, md.coSimulation.modelIdentifier, md.guid], capture_output=True, text=True,
                       env={"PATH": "/usr/bin:/bin"}, timeout=300)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
    assert "PATH before /usr/bin:/bin" in r.stdout and "instance ok; PATH after /usr/bin:/bin" in r.stdout, r.stdout


def test_c_host_without_the_build_python_gets_the_remedy(fmus, c_host):
    """When the libpython the shim would load is missing (here: $SHIMMY_FMU_LIBPYTHON names a file
    that does not exist), fmi2Instantiate logs what to install or set and returns NULL; the host ends
    normally (its own exit code 2 for "cannot instantiate")."""
    r = _host(c_host, fmus["creep"].fmu, 1e-3, 5, ["psi"], {},
              env={"PATH": "/usr/bin:/bin", "SHIMMY_FMU_LIBPYTHON": "/nonexistent/libpython3.so"})
    assert r.returncode == 2, (r.stdout + r.stderr)[-3000:]
    out = r.stdout
    assert "/nonexistent/libpython3.so" in out and "SHIMMY_FMU_LIBPYTHON" in out and "install" in out
    assert "instantiate failed" in out


def test_c_host_exits_normally_with_a_stripped_wrapper(fmus, c_host, tmp_path):
    """The shim finds pythonfmu's finalizePythonInterpreter with dlsym (pythonfmu exports it), so a
    wrapper whose ELF symbol table is stripped (``strip --strip-all`` keeps only the dynamic
    symbols, as distributions strip libraries) still gets the one release at exit: the C host runs
    the FMU and exits 0, twice (without that release it aborts after main returned with "free():
    corrupted unsorted chunks": measured 6 of 6 runs from the second run on; the first run in a
    fresh extraction, which writes the bytecode caches, survived by luck of heap layout)."""
    fmu = fmus["creep"]
    d = Path(extract(str(fmu.fmu), unzipdir=str(tmp_path / "x")))
    inner = d / "binaries" / "linux64" / f"{fmu.model_identifier}_pythonfmu.so"
    subprocess.run(["strip", "--strip-all", str(inner)], check=True, capture_output=True)
    symtab = subprocess.run(["nm", str(inner)], capture_output=True, text=True)
    dynsym = subprocess.run(["nm", "-D", "--defined-only", str(inner)], capture_output=True, text=True).stdout
    assert "no symbols" in symtab.stdout + symtab.stderr and " T finalizePythonInterpreter" in dynsym
    for _ in range(2):
        r = _host(c_host, fmu.fmu, 1e-3, 20, ["psi"], {"psi_0": 0.05}, unzipped=str(d))
        assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
        assert r.stdout.rstrip().endswith("freed\ndone")
