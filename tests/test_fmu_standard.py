"""The FMUs behave as the FMI 2.0.4 standard says, identically in both runtimes (issue 18).

Every test runs against both runtimes: ``pythonfmu`` (the session fixture ``fmus``) and ``native``
(``native_fmus``), over all their FMUs.  Expected values come from the standard (statuses, the table
of calls allowed in state Error), or from a second run of the same FMU without the call under test
(bit for bit: ``==`` on floats).  Foreign hosts (fmuCheck, fmusim) are not packaged; the C host of
tests/c_host/ covers a non-Python host where it applies.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from fmu_common import Loop
from fmu_standard import status, walk_bounds

HERE = Path(__file__).resolve().parent
RUNTIMES = ("pythonfmu", "native")
KEYS = ("rigid", "creep", "creep_tyre", "delay", "delay_tyre")

#: inputs with motion (every input nonzero, so that a step depends on all of them)
MOVING = {"rigid": {"v": 4.0, "y_v": 0.01, "y_v_dot": 0.02}, "creep": {"v": 4.0, "y_A_dot": 0.02},
          "creep_tyre": {"vx": 4.0, "y": 0.01, "vy": 0.05, "yaw": 0.02, "yaw_rate": 0.3},
          "delay": {"v": 4.0, "y_A_dot": 0.02},
          "delay_tyre": {"vx": 4.0, "y": 0.01, "vy": 0.05, "yaw": 0.02, "yaw_rate": 0.3}}
START = {"rigid": {"psi_0": 0.02}, "creep": {"psi_0": 0.02}, "delay": {"psi_0": 0.02}}


def _fmu(request, runtime: str, key: str) -> Path:
    return Path(request.getfixturevalue("fmus" if runtime == "pythonfmu" else "native_fmus")[key].fmu)


def _outputs(L: Loop) -> list[float]:
    names = [v.name for v in L.md.modelVariables if v.causality == "output" and v.type == "Real"]
    return list(L.get(*names))


# ---------------------------------------------------------------------------------------------------
# 1. stop time: a host summing t += h ends a few ulps past stopTime
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
@pytest.mark.parametrize("h,stop", [(1e-3, 0.1), (1e-2, 1.0)])
def test_stop_time_accumulated_steps(runtime, key, h, stop, request):
    """A host that accumulates t += h ends ~7e-16 past stopTime (0.1 = 100 x 1e-3 in floating point is
    0.10000000000000007): every step is fmi2OK, started at rest (the defaults, where the integrator
    reaches stopTime in one step and the last step used to underflow).  Its last step ends at stopTime
    (fmi2_guard.h sg_step_end: within 1e-9 relative), so its outputs equal, bit for bit, those of a
    second run whose last step is exactly stopTime - t (the same call to the model).  A step ending past
    stopTime by more than the tolerance is fmi2Error (FMI 2.0.4 sec. 4.2.1: computing past stopTime)."""
    path = _fmu(request, runtime, key)
    A = Loop(path, stop=stop)
    A.init()
    n = round(stop / h)
    for _ in range(n):
        st, _ = status(A.step, h)
        assert st == 0, A.messages()[-600:]
    assert A.t > stop            # the premise: the host's sum overshoots
    ya = _outputs(A)
    B = Loop(path, stop=stop)
    B.init()
    for _ in range(n - 1):
        B.step(h)
    B.s.doStep(currentCommunicationPoint=B.t, communicationStepSize=stop - B.t)
    assert _outputs(B) == ya
    # past the tolerance: refused, named, and the instance is in state Error
    at_stop = B.s.getFMUstate()
    st, _ = status(B.s.doStep, stop, 1e-6)
    assert st == 3 and "past stopTime" in B.messages()
    B.s.setFMUstate(at_stop)
    n = len(B.log)
    st, _ = status(B.s.doStep, stop, 1e-12)       # even a tiny step that starts at stopTime (tolerance <= h/2)
    assert st == 3 and "past stopTime" in "\n".join(m for _, m in B.log[n:])
    B.s.freeFMUstate(at_stop)
    A.close()
    B.s.freeInstance()


# ---------------------------------------------------------------------------------------------------
# 2. setting a state, or an input to the value it has, changes nothing
# ---------------------------------------------------------------------------------------------------
def _run(path, key, mode: str, n=100):
    L = Loop(path, stop=None)
    L.init(**START.get(key, {}), **MOVING[key])
    out = []
    for k in range(n):
        if mode == "reset_inputs" and k >= 50:
            L.set(**MOVING[key])
        elif mode == "roundtrip_every":
            s = L.s.getFMUstate()
            L.s.setFMUstate(s)
            L.s.freeFMUstate(s)
        elif mode == "serialize_50" and k == 50:
            s = L.s.getFMUstate()
            blob = L.s.serializeFMUstate(s)
            L.s.freeFMUstate(s)
            s2 = L.s.deSerializeFMUstate(blob)
            L.s.setFMUstate(s2)
            L.s.freeFMUstate(s2)
        L.step(1e-3)
        out.append(_outputs(L))
    L.close()
    return out


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
def test_set_state_and_same_inputs_change_nothing(runtime, key, request):
    """Inputs with motion set once in initialization mode; then (a) the same values set again before every
    step from step 50 on, (b) a get+set FMU state round trip at every communication point, (c) a state
    saved at step 50, two steps taken, the state restored and the run continued, (d) a serialise +
    deserialise + set at step 50: the outputs after every step equal those of the plain run bit for bit
    (FMI 2.0.4 sec. 2.1.8: an FMU state is the complete state; an input keeps its value until set)."""
    path = _fmu(request, runtime, key)
    ref = _run(path, key, "plain")
    for mode in ("reset_inputs", "roundtrip_every", "serialize_50"):
        got = _run(path, key, mode)
        bad = [k for k in range(len(ref)) if got[k] != ref[k]]
        assert not bad, f"{mode}: first difference at step {bad[0]}: {got[bad[0]]} != {ref[bad[0]]}"


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
def test_restore_and_restep_is_bit_identical(runtime, key, request):
    """A state saved at step 50, two steps, the state restored: re-stepping from it gives the outputs of
    the run without the detour, bit for bit."""
    path = _fmu(request, runtime, key)
    ref = _run(path, key, "plain", n=60)
    L = Loop(path, stop=None)
    L.init(**START.get(key, {}), **MOVING[key])
    out = []
    for k in range(60):
        if k == 50:
            t50 = L.t
            s = L.s.getFMUstate()
            L.step(1e-3)
            L.set(**{n: 2 * v + 0.1 for n, v in MOVING[key].items()})
            L.step(1e-3)
            L.s.setFMUstate(s)
            L.s.freeFMUstate(s)
            L.t = t50
        L.step(1e-3)
        out.append(_outputs(L))
    L.close()
    assert out == ref


# ---------------------------------------------------------------------------------------------------
# 4. the FMI Error state
# ---------------------------------------------------------------------------------------------------
def _error_sequence(path, key) -> list[tuple[str, int]]:
    """Statuses of a fixed sequence through state Error (the FMI 2.0.4 table of sec. 4.2.4, column
    error: fmi2GetXXX for diagnosis, fmi2Get/SetFMUstate, fmi2Reset, fmi2FreeInstance allowed; every
    other call fmi2Error)."""
    L = Loop(path, stop=None)
    L.init(**START.get(key, {}))
    seq = []
    L.step(1e-3)
    saved = L.s.getFMUstate()
    vin = next(v for v in L.md.modelVariables if v.causality == "input")
    out_vr = next(v.valueReference for v in L.md.modelVariables if v.causality == "output" and v.type == "Real")
    y0 = L.s.getReal([out_vr])
    seq.append(("doStep(h=-1e-3)", status(L.s.doStep, L.t, -1e-3)[0]))
    seq.append(("doStep(valid)", status(L.s.doStep, L.t, 1e-3)[0]))
    st, y = status(L.s.getReal, [out_vr])
    seq.append(("getReal", st))
    assert y == y0                                         # the refused step changed nothing
    seq.append(("setReal(input)", status(L.s.setReal, [vin.valueReference], [float(vin.start or 0.0)])[0]))
    seq.append(("terminate", status(L.s.terminate)[0]))
    seq.append(("enterInitializationMode", status(L.s.enterInitializationMode)[0]))
    st, s2 = status(L.s.getFMUstate)
    seq.append(("getFMUstate", st))
    seq.append(("setFMUstate(before the error)", status(L.s.setFMUstate, saved)[0]))
    seq.append(("doStep(after restore)", status(L.s.doStep, L.t, 1e-3)[0]))
    seq.append(("setFMUstate(taken in Error)", status(L.s.setFMUstate, s2)[0]))
    seq.append(("doStep(in Error again)", status(L.s.doStep, L.t + 1e-3, 1e-3)[0]))
    seq.append(("reset", status(L.s.reset)[0]))
    seq.append(("setupExperiment", status(L.s.setupExperiment, startTime=0.0)[0]))
    seq.append(("enterInitializationMode", status(L.s.enterInitializationMode)[0]))
    seq.append(("exitInitializationMode", status(L.s.exitInitializationMode)[0]))
    seq.append(("doStep(after reset)", status(L.s.doStep, 0.0, 1e-3)[0]))
    L.s.freeFMUstate(saved)
    L.s.freeFMUstate(s2)
    msgs = L.messages()
    L.close()
    return seq, msgs


EXPECTED_ERROR_SEQUENCE = [("doStep(h=-1e-3)", 3), ("doStep(valid)", 3), ("getReal", 0), ("setReal(input)", 3),
                           ("terminate", 3), ("enterInitializationMode", 3), ("getFMUstate", 0),
                           ("setFMUstate(before the error)", 0), ("doStep(after restore)", 0),
                           ("setFMUstate(taken in Error)", 0), ("doStep(in Error again)", 3), ("reset", 0),
                           ("setupExperiment", 0), ("enterInitializationMode", 0), ("exitInitializationMode", 0),
                           ("doStep(after reset)", 0)]


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
def test_error_state_table(runtime, key, request):
    """After an fmi2Error (a negative step size) the instance is in state Error (FMI 2.0.4 sec. 2.1.3):
    fmi2DoStep, fmi2SetReal, fmi2Terminate, fmi2EnterInitializationMode are fmi2Error with a message
    naming the call and the state; fmi2GetReal answers (diagnosis) with the values before the error;
    fmi2SetFMUstate with a state saved before the error continues; one taken in Error restores Error;
    fmi2Reset starts afresh.  The same statuses in both runtimes (the expected list is the table)."""
    seq, msgs = _error_sequence(_fmu(request, runtime, key), key)
    assert seq == EXPECTED_ERROR_SEQUENCE
    assert "fmi2DoStep is not allowed in state Error" in msgs
    assert "fmi2Terminate is not allowed in state Error" in msgs


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_error_state_after_model_failure(runtime, request):
    """An in-model failure of the delay tyre (a step that rolls the contact line more sub-steps than
    allowed) is fmi2Error and the instance is then in state Error: a valid step is refused until the
    state saved before is restored (FMI 2.0.4 sec. 2.1.3)."""
    L = Loop(_fmu(request, runtime, "delay_tyre"), stop=None)
    L.init(vx=1.0)
    saved = L.s.getFMUstate()
    L.set(vx=1e9)
    assert status(L.s.doStep, 0.0, 1.0)[0] == 3
    L.set_ok = status(L.s.setReal, [L.vr["vx"]], [1.0])[0]
    assert L.set_ok == 3                                  # a set is refused in Error too
    assert status(L.s.doStep, 0.0, 1e-3)[0] == 3
    assert "not allowed in state Error" in L.messages()
    assert status(L.s.setFMUstate, saved)[0] == 0
    assert status(L.s.doStep, 0.0, 1e-3)[0] == 0
    L.s.freeFMUstate(saved)
    L.close()


# ---------------------------------------------------------------------------------------------------
# 5. declared bounds == accepted values
# ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("runtime", RUNTIMES)
def test_declared_bounds_are_the_accepted_ones(runtime, request):
    """Every declared min/max of every parameter of every FMU (FMI 2.0.4 sec. 2.2.7: bounds are
    inclusive) is accepted (set and fmi2ExitInitializationMode fmi2OK, the other parameters at their
    start values, but mu_d <= mu_s of the rigid wheel moved along), and the first value beyond it (the
    next double, the next integer) is fmi2Error."""
    fmus = request.getfixturevalue("fmus" if runtime == "pythonfmu" else "native_fmus")
    total, problems = 0, []
    for r in fmus.values():
        n, p = walk_bounds(r.fmu)
        total += n
        problems += p
    print(f"\n{runtime}: {total} declared bounds walked, {len(problems)} problems")
    assert total >= 80
    assert not problems, "\n".join(problems[:20])


# ---------------------------------------------------------------------------------------------------
# 3. non-ASCII unpack paths, resource URI forms; 8. GUID, no absolute build paths
# ---------------------------------------------------------------------------------------------------
URI_CHILD = r'''
import json, sys, urllib.parse, zipfile, os, ctypes
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE, \
    fmi2CallbackFreeMemoryTYPE, fmi2CoSimulation
from fmpy import calloc, free
fmu, d, forms, guid_override = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), sys.argv[4]
zipfile.ZipFile(fmu).extractall(d)
md = read_model_description(fmu)
res = os.path.join(d, "resources")
quoted = urllib.parse.quote(res)
uri = {"as_uri": __import__("pathlib").Path(res).as_uri(), "localhost": "file://localhost" + quoted,
       "file_one_slash": "file:" + quoted, "plain": res, "missing": "file://" + urllib.parse.quote(res + "_gone"),
       "bad_escape": "file://" + quoted + "%zz", "http": "http://example.com/r"}
out = {}
logs = []
cb = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: logs.append((msg or b"").decode("utf-8", "replace")))
cbs = fmi2CallbackFunctions()
cbs.logger = cb
cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
guid = md.guid if guid_override == "-" else guid_override
for form in forms:
    del logs[:]
    # a new FMU2Slave per instance: fmpy's freeInstance unloads the library
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="u")
    c = s.fmi2Instantiate(b"u", fmi2CoSimulation, guid.encode(), uri[form].encode("utf-8"), ctypes.byref(cbs), 0, 1)
    ok = bool(c)
    val = None
    if ok:
        s.component = c
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 1e-3)
        val = s.getReal([0])[0]
        s.terminate()
        s.freeInstance()
    out[form] = {"ok": ok, "value": val, "log": " | ".join(logs)[-400:]}
print("URI " + json.dumps(out), flush=True)
'''


def _uri_child(fmu: Path, d: Path, forms, guid="-"):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", URI_CHILD, str(fmu), str(d), json.dumps(forms), guid],
                       capture_output=True, text=True, timeout=300, env=env)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("URI ")]
    assert r.returncode == 0 and lines, f"the host process died (returncode {r.returncode}):\n{r.stderr[-3000:]}"
    return json.loads(lines[-1][4:])


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_non_ascii_unpack_path(runtime, request, tmp_path):
    """Unpacked under a path with non-ASCII characters and a space, passed as fmpy passes it (an RFC 3986
    percent-encoded file URI, ``Path.as_uri()``), as ``file://localhost/...``, as ``file:/...`` and as a
    plain absolute path, the FMU instantiates and steps (fmi2OK; RFC 8089 file URIs); a missing
    directory, an invalid percent escape and a non-file URI are NULL with a logged message in the
    pythonfmu runtime (the native one reads no resources and instantiates).  Never a crash: the host is
    a separate process and must exit 0."""
    fmu = _fmu(request, runtime, "creep_tyre")
    d = tmp_path / "ünïcødé dir ✓" / "fmu"
    good = ["as_uri", "localhost", "file_one_slash", "plain"]
    bad = ["missing", "bad_escape", "http"]
    out = _uri_child(fmu, d, good + bad)
    for f in good:
        assert out[f]["ok"] and math.isfinite(out[f]["value"]), (f, out[f])
    if runtime == "pythonfmu":
        for f in bad:
            assert not out[f]["ok"] and "fmuResourceLocation" in out[f]["log"], (f, out[f])


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_wrong_guid_is_refused(runtime, request, tmp_path):
    """fmi2Instantiate with a GUID other than the modelDescription's gives NULL with a logged message
    naming the GUID (FMI 2.0.4 sec. 2.1.5: the FMU checks that the GUID matches)."""
    fmu = _fmu(request, runtime, "creep_tyre")
    out = _uri_child(fmu, tmp_path / "g", ["as_uri"], guid="{00000000-0000-0000-0000-000000000000}")
    assert not out["as_uri"]["ok"] and "GUID" in out["as_uri"]["log"], out


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_no_absolute_build_paths(runtime, request, tmp_path_factory):
    """No file of any FMU holds a path of the build (its output directory, its temporary build
    directories) or of this repository: an FMU is relocatable.  The one absolute path allowed is the
    pythonfmu runtime's recorded Python environment (the shim's LIBPYTHON/PYTHON_EXE, documented in
    the README and the FMU's documentation), which is not a build path."""
    import sysconfig
    import tempfile

    fmus = request.getfixturevalue("fmus" if runtime == "pythonfmu" else "native_fmus")
    repo = str(HERE.parent)
    forbidden = {repo.encode(), tempfile.gettempdir().encode() + b"/", str(Path.home()).encode() + b"/"}
    allowed = {sys.executable.encode(), str(Path(sys.executable).parent).encode(),
               str(Path(sys.prefix) / "bin" / "python3").encode(),
               os.path.join(sysconfig.get_config_var("LIBDIR") or "", sysconfig.get_config_var("INSTSONAME") or "")
               .encode()}
    hits = []
    for r in fmus.values():
        with zipfile.ZipFile(r.fmu) as z:
            for name in z.namelist():
                data = z.read(name)
                for a in allowed:
                    data = data.replace(a, b"")
                for f in forbidden:
                    if f and f in data:
                        i = data.index(f)
                        hits.append(f"{Path(r.fmu).name}:{name}: {data[i:i + 80]!r}")
    assert not hits, "\n".join(hits[:20])


# ---------------------------------------------------------------------------------------------------
# 6. results and stopTime
# ---------------------------------------------------------------------------------------------------
def _run_stop(path, key, stop, n=500):
    L = Loop(path, stop=stop)
    L.init(**START.get(key, {}), **MOVING[key])
    out = []
    for _ in range(n):
        L.step(1e-3)
        out.append(_outputs(L))
    L.close()
    return out


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
def test_results_and_stop_time(runtime, key, request):
    """stopTime changes results only over the integrator's last internal step before it (the Dormand–Prince
    step is landed on stopTime instead of interpolated there: what makes an FMU stepped on simulate's grid
    with its stop time at simulate's t_end reproduce simulate bit for bit; README, FMUs).  So: runs with
    stopTime undefined, 0.7 s and 5 s are equal bit for bit over 0.5 s; a run with stopTime = 0.5 s
    differs from the undefined one by at most 20 rtol of each output's scale (rtol = 1e-8: a landed and an
    interpolated step differ by a few local errors, each <= rtol of the state by the error control;
    measured 2.6e-8 for the creep tyre), and only over the last 10 % of the run.  (The memories of the
    delay FMUs are sized from the parameters, not from stopTime.)"""
    path = _fmu(request, runtime, key)
    ref = _run_stop(path, key, None)
    for stop in (0.7, 5.0):
        assert _run_stop(path, key, stop) == ref, stop
    got = _run_stop(path, key, 0.5)
    first = next((k for k in range(len(ref)) if got[k] != ref[k]), len(ref))
    assert first >= 450, first
    scale = [max(abs(r[j]) for r in ref) for j in range(len(ref[0]))]
    rel = max((abs(a - b) / s for ra, rb in zip(ref, got) for a, b, s in zip(ra, rb, scale) if s > 0), default=0.0)
    print(f"\n{runtime} {key}: stopTime = 0.5 s changes the outputs from step {first} on, by {rel:.2g} of their scale")
    assert rel <= 20 * 1e-8


# ---------------------------------------------------------------------------------------------------
# 7. memory per instance
# ---------------------------------------------------------------------------------------------------
LEAK_CHILD = r'''
import ctypes, gc, json, pathlib, sys, tempfile, zipfile
from fmpy import read_model_description, calloc, free
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CoSimulation)
fmu, n = sys.argv[1], int(sys.argv[2])
d = tempfile.mkdtemp()
zipfile.ZipFile(fmu).extractall(d)
md = read_model_description(fmu)
s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="u")
cb = fmi2CallbackLoggerTYPE(lambda *a: None)
cbs = fmi2CallbackFunctions()
cbs.logger = cb
cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
uri = pathlib.Path(d, "resources").as_uri().encode()
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS"):
            return int(line.split()[1])
def cycle():
    # the library stays loaded (fmpy's freeInstance would unload it): instantiate ... free on one binary
    c = s.fmi2Instantiate(b"u", fmi2CoSimulation, md.guid.encode(), uri, ctypes.byref(cbs), 0, 0)
    assert c
    assert s.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert s.fmi2EnterInitializationMode(c) == 0 and s.fmi2ExitInitializationMode(c) == 0
    assert s.fmi2DoStep(c, 0.0, 1e-3, 1) == 0
    s.fmi2FreeInstance(c)
for _ in range(100):
    cycle()
gc.collect()
r0 = rss()
for _ in range(n):
    cycle()
gc.collect()
print("LEAK " + json.dumps({"cycles": n, "bytes_per_cycle": (rss() - r0) * 1024 / n}), flush=True)
'''

#: bytes per instantiate/free cycle allowed: native 1 kB (the issue's bound: flat); pythonfmu 16 kB (not
#: the issue's 1 kB: pythonfmu 0.7.0's wrapper keeps every instantiation's Python slave class and
#: instance alive, ~10 kB measured with tracemalloc (ABCMeta.__new__ of the class statement, the
#: instance's attribute dicts); our part, a fresh copy of the bundled runtime at every instantiation,
#: ~350 kB per cycle before issue 18, is gone)
LEAK_BOUND = {"pythonfmu": 16384, "native": 1024}


@pytest.mark.parametrize("runtime", RUNTIMES)
def test_memory_per_instance_is_bounded(runtime, request):
    """1000 cycles of instantiate, set up, initialise, one step, free (after 100 to warm up) in a fresh
    process: the resident memory grows by at most LEAK_BOUND bytes per cycle (the issue's measurement,
    RSS over 1000 cycles)."""
    fmu = _fmu(request, runtime, "creep_tyre")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, "-c", LEAK_CHILD, str(fmu), "1000"], capture_output=True, text=True,
                       timeout=600, env=env)
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith("LEAK ")]
    assert r.returncode == 0 and lines, r.stderr[-3000:]
    per = json.loads(lines[-1][5:])["bytes_per_cycle"]
    print(f"\n{runtime}: {per:.0f} bytes per instantiate/free cycle (1000 cycles)")
    assert per <= LEAK_BOUND[runtime]


# ---------------------------------------------------------------------------------------------------
# 8. the glibc floor of the native linux64 binaries
# ---------------------------------------------------------------------------------------------------
def test_native_binaries_need_no_glibc_newer_than_2_17(native_fmus, tmp_path):
    """``objdump -T`` of every native linux64 binary lists no symbol version newer than GLIBC_2.17
    (manylinux2014's floor, fmu_build/native_build.py GLIBC_FLOOR): the default versions of exp, log,
    pow (2.29) and hypot (2.35) are bound to GLIBC_2.2.5 by fmu_build/c/glibc_floor.h."""
    import re
    import shutil

    from shimmy_fmu.fmu_build.native_build import GLIBC_FLOOR

    objdump = shutil.which("objdump")
    if not objdump:
        pytest.skip("objdump (binutils) is not installed: cannot read the symbol versions")
    found = {}
    for key, r in native_fmus.items():
        with zipfile.ZipFile(r.fmu) as z:
            name = f"binaries/linux64/{r.model_identifier}.so"
            z.extract(name, tmp_path / key)
        out = subprocess.run([objdump, "-T", str(tmp_path / key / name)], capture_output=True, text=True).stdout
        vers = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_(\d+(?:\.\d+)*)", out)}
        found[key] = max(vers)
        newer = sorted(ln.split()[-1] for ln in out.splitlines()
                       if (m := re.search(r"GLIBC_(\d+(?:\.\d+)*)", ln))
                       and tuple(int(x) for x in m.group(1).split(".")) > GLIBC_FLOOR)
        assert not newer, f"{key}: symbols newer than GLIBC_{'.'.join(map(str, GLIBC_FLOOR))}: {newer}"
    print(f"\nnewest GLIBC symbol version per native binary: {found}")


# ---------------------------------------------------------------------------------------------------
# foreign hosts (not packaged: run where installed)
# ---------------------------------------------------------------------------------------------------
def _foreign_host():
    import shutil

    for name, kind in (("fmusim", "fmusim"), ("fmuCheck.linux64", "fmuCheck"), ("fmuCheck", "fmuCheck")):
        exe = shutil.which(name)
        if exe:
            return exe, kind
    return None, None


@pytest.mark.parametrize("runtime", RUNTIMES)
@pytest.mark.parametrize("key", KEYS)
def test_foreign_host_runs_to_stop_time(runtime, key, request, tmp_path):
    """A foreign host (fmusim of the Modelica Reference-FMUs, or the FMU Compliance Checker fmuCheck) runs
    the FMU from its defaults at rest to stopTime = 0.1 s with h = 1e-3 (point 1: such hosts sum t += h)
    and exits 0.  Neither is packaged for Debian or PyPI: skipped unless one is on PATH (a pythonfmu FMU
    needs the build's libpython, which the status shim loads itself)."""
    exe, kind = _foreign_host()
    if not exe:
        pytest.skip("no foreign FMI host on PATH (fmusim from the Modelica Reference-FMUs, or fmuCheck from "
                    "the FMU Compliance Checker): not packaged for Debian or PyPI")
    fmu = _fmu(request, runtime, key)
    out = tmp_path / "out.csv"
    cmd = ([exe, "--interface-type", "cs", "--stop-time", "0.1", "--output-interval", "1e-3", "--output-file",
            str(out), str(fmu)] if kind == "fmusim" else [exe, "-h", "1e-3", "-s", "0.1", "-o", str(out), str(fmu)])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, (r.stdout + r.stderr)[-3000:]
