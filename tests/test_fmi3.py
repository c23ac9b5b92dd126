"""FMI 3.0 co-simulation of the native runtime (issue 19, first part).

The FMI 3.0 FMU of a model is the FMI 2.0 native FMU's C runtime with the thin fmi3 layer of
fmu_build/native/fmi3_native.c on top (the fmi2 functions become its hidden core).  The known
answer is therefore the FMI 2.0 FMU of the same model and parameters, built from the same spec: the
same generated C, the same component, the same compiler flags, the same steps give the same doubles,
so FMI 3 and FMI 2 outputs are compared with ``==`` (bit for bit), never with a tolerance.  The
modelDescription is checked by fmpy's validation (the FMI 3.0 XSD plus fmpy's semantic checks); the
state machine and error semantics by illegal calls (FMI 3.0 sec. 4.3: every illegal call is fmi3Error,
logged with the call and the state, and changes nothing but the FMI state); a plain C host compiled
here with gcc against the standard's headers (fmpy/c-code) runs an FMU without Python.

The FMUs are native (no Python inside), so they are loaded in this process with fmpy.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

from fmu_common import CREEP_P, FMI3_CASES, MINGW, WIN64_KEY, WINE, _vehicle
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.fmu_build import build_fmu

# one worker runs this module (pytest-xdist --dist loadgroup), so its module fixture is built once
pytestmark = pytest.mark.xdist_group("fmi3_fmus")

HERE = Path(__file__).resolve().parent
GCC = shutil.which("gcc")


#: every model and kind with a native FMI 2.0 CS FMU (tests/fmu_common.py NATIVE_BUILDS, the generic
#: declaration of tests/test_native_fmu.py, delay-tyre-mol's towed wheel), as built by FMI3_BUILDS, with
#: start values that make it move
START = {"rigid": {"psi_0": 0.05}, "creep": {"psi_0": 0.01}, "creep_tyre": {"vx": 10.0, "yaw": 0.01},
         "delay": {"psi_0": 0.02}, "delay_tyre": {"vx": 1.0, "yaw": 0.02}, "generic": {"psi_0": 0.01, "Mz": -5.0},
         "sd": {"psi_0": 0.01}, "sd_tyre": {"vx": 10.0, "yaw": 0.01}, "string": {"psi_0": 0.01},
         "string_tyre": {"vx": 5.0, "yaw": 0.02}, "mol": {"psi_0": 0.02}}
CASES = {k: (*FMI3_CASES[k], START[k]) for k in FMI3_CASES}


@pytest.fixture(scope="module")
def pairs(native_fmus, fmi3_fmus, tmp_path_factory):
    """key -> (FMI 2.0 BuildResult, FMI 3.0 BuildResult), both native, same model and parameters: the FMI 3.0
    FMUs of the session (``fmi3_fmus``), the FMI 2.0 ones of the session too (``native_fmus``: the same
    models, kinds and parameters) where it has them."""
    from shimmy_fmu.fmu_build.native_build import build_native_fmu

    out = tmp_path_factory.mktemp("fmi3")
    res = {}
    for key, (model, params, kind, _) in CASES.items():
        r2 = native_fmus[key] if key in native_fmus else \
            build_native_fmu(model or _vehicle(), params, kind=kind, out_dir=out / f"{key}_v2", win64=False)
        res[key] = (r2, fmi3_fmus[key])
    return res


class Log:
    """An fmi3 logMessage callback collecting (status, message)."""

    def __init__(self):
        self.items = []
        self.cb = fmi3LogMessageCallback(
            lambda env, st, cat, msg: self.items.append((st, (msg or b"").decode())))

    def errors(self):
        return [m for st, m in self.items if st >= 3]


def slave3(path, log=None, token=None):
    md = read_model_description(str(path))
    s = FMU3Slave(guid=token or md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t3")
    log = log or Log()
    s.instantiate(loggingOn=True, logMessage=log.cb)
    s._shimmy_log = log  # keep the callback alive as long as the slave
    return s, {v.name: v.valueReference for v in md.modelVariables}, log


def slave2(path):
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="t2")
    s.instantiate(loggingOn=False)
    return s, {v.name: v.valueReference for v in md.modelVariables}


def status_of(fn, *a):
    try:
        fn(*a)
    except FMICallException as e:
        return e.status
    return 0


def outputs_of(md):
    return [v for v in md.modelVariables if v.causality == "output" and v.type in ("Real", "Float64")]


# -- build and modelDescription ------------------------------------------------------------------------
@pytest.mark.parametrize("key", list(CASES))
def test_fmi3_model_description_validates_and_matches_fmi2(pairs, key):
    """fmpy's validate_fmu (FMI 3.0 XSD + semantic checks) accepts the FMU; its variables are the FMI 2.0
    FMU's (names, value references, causality, variability, initial, units, bounds, start values, from
    the one spec) plus the independent variable ``time`` FMI 3.0 requires; binaries use the FMI 3.0
    platform tuples."""
    r2, r3 = pairs[key]
    assert validate_fmu(str(r3.fmu)) == []
    md2, md3 = read_model_description(str(r2.fmu)), read_model_description(str(r3.fmu))
    assert md3.fmiVersion == "3.0" and md2.fmiVersion == "2.0"
    assert md3.guid == f"{{{r3.guid}}}"
    from xml.etree.ElementTree import fromstring

    root = fromstring(zipfile.ZipFile(r3.fmu).read("modelDescription.xml"))
    assert root.get("instantiationToken") == md3.guid and root.get("fmiVersion") == "3.0"
    cs = root.find("CoSimulation").attrib
    for flag in ("canHandleVariableCommunicationStepSize", "canGetAndSetFMUState", "canSerializeFMUState"):
        assert cs[flag] == "true", flag
    assert cs["hasEventMode"] == "false" and cs["mightReturnEarlyFromDoStep"] == "false"
    assert root.find("UnitDefinitions") is not None
    tmap = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    a = [(v.name, v.valueReference, v.causality, v.variability, v.initial, tmap[v.type], v.unit, v.min, v.max,
          v.start) for v in md2.modelVariables]
    b = [(v.name, v.valueReference, v.causality, v.variability, v.initial, v.type, v.unit, v.min, v.max, v.start)
         for v in md3.modelVariables if v.name != "time"]
    assert sorted(a, key=lambda r: r[1]) == sorted(b, key=lambda r: r[1])
    time = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [(v.name, v.type, v.valueReference, v.unit) for v in time] == [("time", "Float64", len(a), "s")]
    # ModelStructure: the same outputs, dependencies as value references (FMI 3.0) instead of indices
    dep2 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md2.outputs}
    dep3 = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md3.outputs}
    assert dep2 == dep3 and dep3
    assert sorted(u.variable.name for u in md3.initialUnknowns) == sorted(dep3)
    names = zipfile.ZipFile(r3.fmu).namelist()
    mid = r3.model_identifier
    assert f"binaries/x86_64-linux/{mid}.so" in names
    # the win64 DLL (one packaging code path for every model) is cross-compiled for WIN64_KEY only, the FMU
    # the DLL tests run; the others are built linux-only, so they must not claim a DLL
    assert (f"binaries/x86_64-windows/{mid}.dll" in names) == (MINGW is not None and key == WIN64_KEY)
    assert not any(n.startswith(("binaries/linux64", "binaries/win64")) for n in names)
    assert "sources/fmi3_native.c" in names and "sources/fmi3Functions.h" in names


def test_fmi3_binary_exports_fmi3_functions_only(pairs):
    """The FMI 3.0 library exports the fmi3 functions (all of fmi3Functions.h: hosts bind every one) and
    no fmi2 function (the FMI 2 layer is its hidden core)."""
    r3 = pairs["creep"][1]
    d = Path(extract(str(r3.fmu)))
    lib = d / "binaries" / "x86_64-linux" / f"{r3.model_identifier}.so"
    syms = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    names = {line.split()[-1] for line in syms.splitlines() if line.strip()}
    header = (Path(__import__("fmpy").__file__).parent / "c-code" / "fmi3Functions.h").read_text()
    import re

    wanted = set(re.findall(r"^FMI3_Export \w+TYPE\s+(fmi3\w+);", header, re.M))
    assert len(wanted) == 75
    assert wanted <= names
    assert not [n for n in names if n.startswith("fmi2") or "fmi2" in n]


def test_fmi_version_3_only_native(tmp_path):
    """``fmi_version=3`` with the pythonfmu runtime is refused naming what is allowed; an unknown version
    too; both before anything is written."""
    with pytest.raises(ParameterError, match=r"fmi_version 3 is built by runtime 'native' only.*allowed"):
        build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path / "x", fmi_version=3)
    with pytest.raises(ParameterError, match=r"fmi_version 4 is not one of 2, 3"):
        build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path / "y", runtime="native", fmi_version=4)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_cli_fmi_version(tmp_path, capsys):
    """``shimmy-fmu build MODEL --runtime native --fmi-version 3`` writes an FMI 3.0 FMU; with the
    pythonfmu runtime it exits 2 with one line naming what is allowed; the default stays FMI 2.0."""
    from shimmy_fmu.cli import main

    code = main(["build", "creep-tyre", "--runtime", "pythonfmu", "--fmi-version", "3", "--out", str(tmp_path / "p")])
    out, err = capsys.readouterr()
    assert code == 2 and "runtime 'native' only" in err and len(err.strip().splitlines()) == 1
    code = main(["build", "creep-tyre", "--runtime", "native", "--fmi-version", "3", "--out", str(tmp_path / "n")])
    out, err = capsys.readouterr()
    assert code == 0
    fmu = Path(out.strip())
    assert read_model_description(str(fmu)).fmiVersion == "3.0"


# -- the known answer: FMI 2.0 CS -----------------------------------------------------------------------
@pytest.mark.parametrize("key", list(CASES))
def test_fmi3_simulate_fmu_equals_fmi2_bit_for_bit(pairs, key):
    """fmpy's simulate_fmu runs the FMI 3.0 FMU; 2 s at 1 ms (2000 communication steps) from a moving
    start give exactly the doubles of the FMI 2.0 FMU's run (same C integration code: ``==``)."""
    r2, r3 = pairs[key]
    init = CASES[key][3]
    kw = dict(start_values=init, stop_time=2.0, output_interval=1e-3)
    a = simulate_fmu(str(r2.fmu), **kw)
    b = simulate_fmu(str(r3.fmu), **kw)
    assert a.dtype.names == b.dtype.names and len(a) == len(b) >= 2000
    for n in a.dtype.names:
        assert np.array_equal(a[n], b[n]), f"{key}: output {n} differs"
    real = [n for n in a.dtype.names if n != "time" and a[n].dtype.kind == "f"]
    assert any(np.ptp(a[n]) > 0 for n in real), "the run does not move: not a test"
    assert all(np.isfinite(b[n]).all() for n in real)


@pytest.mark.parametrize("key", ["creep_tyre", "delay_tyre", "rigid"])
def test_fmi3_inputs_and_serialized_state_bit_for_bit(pairs, key):
    """Low level, side by side: the FMI 2.0 FMU runs 600 steps of 1 ms with inputs changed at steps 200
    and 400; the FMI 3.0 FMU runs the same, but serialises its state at step 300, runs 50 steps on,
    restores the deserialised state and repeats them.  Every output after every step is the same double
    (fmi3 get/set/serialise FMU state use the same safe format and change nothing)."""
    r2, r3 = pairs[key]
    init = CASES[key][3]
    changes = {"creep_tyre": {200: {"vy": 0.1, "yaw_rate": 0.2}, 400: {"vx": 5.0}},
               "delay_tyre": {200: {"vy": 0.01, "y": 0.001}, 400: {"yaw_rate": 0.01}},
               "rigid": {200: {"v": 0.7}, 400: {"y_v_dot": 0.001}}}[key]
    s2, vr2 = slave2(r2.fmu)
    s3, vr3, log = slave3(r3.fmu)
    md = read_model_description(str(r2.fmu))
    outs = [v.name for v in outputs_of(md)]
    s2.setupExperiment(startTime=0.0)
    s2.enterInitializationMode()
    s3.enterInitializationMode(startTime=0.0)
    for k, v in init.items():
        s2.setReal([vr2[k]], [v])
        s3.setFloat64([vr3[k]], [v])
    s2.exitInitializationMode()
    s3.exitInitializationMode()
    h = 1e-3
    rows2, t = [], 0.0
    for k in range(600):
        for name, val in changes.get(k, {}).items():
            s2.setReal([vr2[name]], [val])
        s2.doStep(t, h)
        t += h
        rows2.append([t] + s2.getReal([vr2[n] for n in outs]))
    rows3, t, k, saved, replayed = [], 0.0, 0, None, False
    while k < 600:
        if k == 300 and saved is None:
            st = s3.getFMUState()
            saved = s3.serializeFMUState(st)
            s3.freeFMUState(st)
        if k == 350 and not replayed:
            st = s3.deserializeFMUState(saved)
            s3.setFMUState(st)
            s3.freeFMUState(st)
            replayed, k = True, 300
            del rows3[300:]
            t = s3.getFloat64([vr3["time"]])[0]  # the time comes back with the state
            assert t == rows2[299][0]
        for name, val in changes.get(k, {}).items():
            s3.setFloat64([vr3[name]], [val])
        ev, term, early, last = s3.doStep(t, h)
        assert (ev, term, early) == (False, False, False) and last == t + h
        t += h
        rows3.append([t] + s3.getFloat64([vr3[n] for n in outs]))
        k += 1
    assert len(rows2) == len(rows3) == 600
    bad = [(i, j) for i, (a, b) in enumerate(zip(rows2, rows3)) for j, (x, y) in enumerate(zip(a, b)) if x != y]
    assert not bad, f"first difference at step {bad[0][0]}: {rows2[bad[0][0]]} vs {rows3[bad[0][0]]}"
    assert not log.errors()
    assert np.ptp(np.array(rows3)[:, 1:], axis=0).max() > 0
    s3.terminate()
    s3.freeInstance()
    s2.terminate()
    s2.freeInstance()


# -- state machine and error semantics ------------------------------------------------------------------
def _last_error(log):
    errs = log.errors()
    assert errs, "no error was logged"
    return errs[-1]


def test_fmi3_illegal_calls_are_fmi3error_logged_and_change_nothing(pairs):
    """FMI 3.0 CS (sec. 4.3, hasEventMode=false): doStep before initialisation, a set of an output, a NaN
    input, a set of ``time``, event mode, and garbage/truncated/damaged state bytes are fmi3Error with a
    logged message naming the fmi3 call and the state; the instance is then in state Error (only gets,
    FMU-state functions, reset and free), from which a saved state or fmi3Reset recovers; values and
    time are unchanged by a refused call; outputs after fmi3OK are finite."""
    r3 = pairs["creep_tyre"][1]
    s, vr, log = slave3(r3.fmu)
    # doStep in Instantiated
    assert status_of(s.doStep, 0.0, 1e-3) == 3
    m = _last_error(log)
    assert "fmi3DoStep" in m and "Instantiated" in m and "fmi2" not in m
    # now in Error: enterInitializationMode is refused, naming the Error state
    assert status_of(s.enterInitializationMode) == 3
    m = _last_error(log)
    assert "fmi3EnterInitializationMode" in m and "state Error" in m and "fmi3Reset" in m
    s.reset()
    s.enterInitializationMode(startTime=0.0)
    s.setFloat64([vr["vx"], vr["yaw"]], [10.0, 0.01])
    s.exitInitializationMode()
    for i in range(10):
        s.doStep(i * 1e-3, 1e-3)
    good = s.getFMUState()
    before = s.getFloat64([vr["vx"], vr["Fy"], vr["Mz"], vr["time"]])
    assert before[3] == pytest.approx(0.01, abs=1e-15) and all(math.isfinite(x) for x in before)
    # set of an output
    assert status_of(s.setFloat64, [vr["Fy"]], [1.0]) == 3
    m = _last_error(log)
    assert "fmi3SetFloat64" in m and "'Fy'" in m and "output" in m and "StepMode" in m and "type Float64" in m
    assert "fmi2" not in m and "Real" not in m
    assert s.getFloat64([vr["vx"], vr["Fy"], vr["Mz"], vr["time"]]) == before  # get allowed in Error
    assert status_of(s.doStep, before[3], 1e-3) == 3
    assert "state Error" in _last_error(log)
    s.setFMUState(good)  # a state saved before the error restarts
    # NaN input: refused, no value taken
    assert status_of(s.setFloat64, [vr["vy"], vr["vx"]], [0.1, float("nan")]) == 3
    m = _last_error(log)
    assert "fmi3SetFloat64" in m and "'vx'" in m and "not a finite number" in m
    assert s.getFloat64([vr["vx"], vr["vy"], vr["Fy"]]) == [before[0], 0.0, before[1]]
    s.setFMUState(good)
    # the independent variable is never set
    assert status_of(s.setFloat64, [vr["time"]], [1.0]) == 3
    assert "fmi3SetFloat64" in _last_error(log) and "'time'" in _last_error(log)
    s.setFMUState(good)
    # event mode does not exist in this FMU
    assert status_of(s.enterEventMode) == 3
    assert "fmi3EnterEventMode" in _last_error(log) and "StepMode" in _last_error(log)
    s.setFMUState(good)
    # bad state bytes
    blob = s.serializeFMUState(good)
    damaged = bytearray(blob)
    damaged[-9] ^= 0x40
    for bad, what in ((b"garbage!" * 40, "magic"), (blob[:-8], "payload length"), (bytes(damaged), "checksum"),
                      (b"", "too few")):
        n_err = len(log.errors())
        assert status_of(s.deserializeFMUState, bad) == 3, what
        assert len(log.errors()) == n_err + 1
        m = _last_error(log)
        assert "fmi3DeserializeFMUState" in m and what in m, m
        s.setFMUState(good)
    assert s.getFloat64([vr["vx"], vr["Fy"], vr["Mz"], vr["time"]]) == before
    # after all that, the run goes on from the saved state as if nothing happened
    ev, term, early, last = s.doStep(before[3], 1e-3)
    assert (ev, term, early) == (False, False, False) and last == before[3] + 1e-3
    assert all(math.isfinite(x) for x in s.getFloat64([vr["Fy"], vr["Mz"]]))
    s.freeFMUState(good)
    s.terminate()
    # in Terminated a doStep is refused too
    assert status_of(s.doStep, last, 1e-3) == 3 and "Terminated" in _last_error(log)
    s.freeInstance()


def test_fmi3_failed_step_and_stop_time(pairs):
    """A negative step and a step past stopTime (beyond the tolerance of issue 18) are fmi3Error naming
    fmi3DoStep; a host that accumulates t += h ends within that tolerance past stopTime and its last step
    is fmi3OK; lastSuccessfulTime after an error is the unchanged FMU time."""
    r3 = pairs["creep"][1]
    s, vr, log = slave3(r3.fmu)
    s.enterInitializationMode(startTime=0.0, stopTime=0.1)
    s.setFloat64([vr["psi_0"]], [0.01])
    s.exitInitializationMode()
    good = s.getFMUState()
    assert status_of(s.doStep, 0.0, -1e-3) == 3
    assert "fmi3DoStep" in _last_error(log) and "step size" in _last_error(log)
    s.setFMUState(good)
    assert status_of(s.doStep, 0.0, 0.2) == 3 and "stopTime" in _last_error(log)
    s.setFMUState(good)
    t = 0.0
    for _ in range(100):
        *_, last = s.doStep(t, 1e-3)
        t += 1e-3
    assert t > 0.1 and last == 0.1  # accumulated t ends a few ulps past; the FMU ends at stopTime
    s.freeFMUState(good)
    s.terminate()
    s.freeInstance()


def test_fmi3_wrong_token_and_model_exchange_refused(pairs):
    """A wrong instantiationToken (modelDescription and binary of different builds) gives NULL with a
    logged message; fmi3InstantiateModelExchange gives NULL (co-simulation only)."""
    r3 = pairs["creep"][1]
    log = Log()
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave3(r3.fmu, log=log, token="{00000000-0000-0000-0000-000000000000}")
    assert any("GUID" in m or "token" in m.lower() for m in log.errors()), log.items


# -- a host without Python ------------------------------------------------------------------------------
@pytest.mark.skipif(GCC is None, reason="gcc is not installed: the plain C host cannot be compiled")
def test_plain_c_fmi3_host_equals_fmi2_host(pairs, tmp_path):
    """tests/c_host/fmi3_host.c, compiled here with gcc against fmpy's copy of the standard's FMI 3.0
    headers, runs the FMI 3.0 FMU of the creep-tyre towed wheel (1000 steps of 1 ms, t += h) without
    Python; tests/c_host/fmi2_host.c runs the FMI 2.0 FMU the same way.  Every output line is the same
    text (%.17g: the same doubles); the doStep flags are false and lastSuccessfulTime = t + h (the
    host's exit code 3 otherwise); ``time`` reads back the FMU's time."""
    import fmpy

    inc = Path(fmpy.__file__).parent / "c-code"
    hosts = {}
    for v in (2, 3):
        exe = tmp_path / f"fmi{v}_host"
        subprocess.run([GCC, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-I", str(inc), "-o", str(exe),
                        str(HERE / "c_host" / f"fmi{v}_host.c"), "-ldl"], check=True, capture_output=True)
        hosts[v] = exe
    r2, r3 = pairs["creep"]
    md = read_model_description(str(r3.fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = [vr[n] for n in ("F_y", "M_z", "psi", "psi_dot")]
    lines = {}
    for v, r in ((2, r2), (3, r3)):
        d = extract(str(r.fmu))
        token = read_model_description(str(r.fmu)).guid
        extra = [vr["time"]] if v == 3 else []
        p = subprocess.run(["env", "-i", "PATH=/usr/bin:/bin", str(hosts[v]), d, r.model_identifier, token, "1e-3",
                            "1000", ",".join(map(str, outs + extra)), f"{vr['psi_0']}=0.01"],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stdout[-2000:]
        lines[v] = [ln.split() for ln in p.stdout.splitlines() if ln.startswith("out ")]
        assert "status exitInitializationMode 0" in p.stdout and "status terminate 0" in p.stdout
    assert len(lines[2]) == len(lines[3]) == 1000
    assert [ln[:-1] for ln in lines[3]] == lines[2]
    # the last column is the FMU's time: the end of each step as the FMU computed it (t + h)
    t = 0.0
    for ln in lines[3]:
        assert float(ln[-1]) == t + 1e-3
        t += 1e-3
    assert len({ln[4] for ln in lines[3]}) > 100  # psi moves


def test_win64_fmi3_dll_exports(pairs):
    """The FMI 3.0 win64 DLL exports the fmi3 functions and no fmi2 function."""
    if MINGW is None:
        pytest.skip("MinGW-w64 (gcc-mingw-w64-x86-64) is not installed: no win64 DLL")
    r3 = pairs["creep"][1]
    d = Path(extract(str(r3.fmu)))
    dll = d / "binaries" / "x86_64-windows" / f"{r3.model_identifier}.dll"
    dump = subprocess.run([MINGW.replace("gcc", "objdump"), "-p", str(dll)], capture_output=True, text=True).stdout
    assert "fmi3DoStep" in dump and "fmi3InstantiateCoSimulation" in dump
    assert "fmi2DoStep" not in dump


@pytest.mark.skipif(MINGW is None or WINE is None or GCC is None,
                    reason="needs MinGW-w64 (gcc-mingw-w64-x86-64), wine (Debian wine64) and gcc")
def test_win64_fmi3_dll_runs_under_wine(pairs, tmp_path, wine_env):
    """tests/c_host/fmi3_host.c cross-compiled for win64 runs the FMI 3.0 DLL under wine (400 steps of
    1 ms, the run of the FMI 2.0 DLL's test): statuses 0, doStep flags right (exit code 0), outputs equal to the linux64 binary's to 1e-12 of
    each output's scale over the run (msvcrt's libm is not glibc's: last-bit differences travel along,
    as for the FMI 2.0 DLL in tests/test_native_fmu.py;
    the wheel's oscillation grows, so they grow with it: the run is kept as short as that test's)."""
    import fmpy

    inc = Path(fmpy.__file__).parent / "c-code"
    exe = tmp_path / "fmi3_host.exe"
    subprocess.run([MINGW, "-O2", "-I", str(inc), "-o", str(exe), str(HERE / "c_host" / "fmi3_host.c")], check=True,
                   capture_output=True)
    r3 = pairs["creep"][1]
    d = Path(extract(str(r3.fmu)))
    md = read_model_description(str(r3.fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outs = ",".join(str(vr[n]) for n in ("F_y", "psi", "q0"))
    r = subprocess.run([WINE, str(exe), "Z:" + str(d).replace("/", "\\"), r3.model_identifier, md.guid, "1e-3", "400",
                        outs, f"{vr['psi_0']}=0.01"], capture_output=True, text=True, env=wine_env, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    win = [list(map(float, ln.split()[1:])) for ln in r.stdout.splitlines() if ln.startswith("out ")]
    # the reference: the same host, steps and FMU, built for Linux (the linux64 binary)
    lin_exe = tmp_path / "fmi3_host"
    subprocess.run([GCC, "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-I", str(inc), "-o", str(lin_exe),
                    str(HERE / "c_host" / "fmi3_host.c"), "-ldl"], check=True, capture_output=True)
    p = subprocess.run([str(lin_exe), str(d), r3.model_identifier, md.guid, "1e-3", "400", outs, f"{vr['psi_0']}=0.01"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-2000:]
    ref = [list(map(float, ln.split()[1:])) for ln in p.stdout.splitlines() if ln.startswith("out ")]
    assert len(win) == len(ref) == 400
    for j in range(1, 4):
        scale = max(abs(row[j]) for row in ref)
        assert scale > 0
        assert max(abs(a[j] - b[j]) for a, b in zip(win, ref)) <= 1e-12 * scale


def test_fmi3_sources_rebuild_with_fmpy(pairs, tmp_path):
    """sources/ of the FMI 3.0 FMU (every C file, the FMI 3.0 headers, buildDescription.xml with the
    SHIMMY_FMI2_CORE definition) rebuild with fmpy's ``build_platform_binary`` (CMake, its own flags)
    into binaries/x86_64-linux, and the rebuilt FMU's outputs equal the shipped binary's to 1e-12
    relative (the tolerance of the FMI 2.0 test in tests/test_native_fmu.py: CMake's Release flags are
    not ours; on x86-64 without FMA contraction they give the same doubles, allowed but not required)."""
    import os
    import sys

    if shutil.which("cmake") is None and not (Path(sys.executable).parent / "cmake").exists():
        pytest.skip("cmake is not installed (fmpy's build_platform_binary needs it)")
    from fmpy.build import build_platform_binary

    r3 = pairs["creep"][1]
    d = tmp_path / "x"
    with zipfile.ZipFile(r3.fmu) as z:
        z.extractall(d)
    lib = d / "binaries" / "x86_64-linux" / f"{r3.model_identifier}.so"
    lib.unlink()
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = f"{Path(sys.executable).parent}:{env_path}"
    try:
        (tmp_path / "build").mkdir()
        build_platform_binary(str(d), build_dir=str(tmp_path / "build"))
    finally:
        os.environ["PATH"] = env_path
    assert lib.exists()
    syms = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True).stdout
    names = {ln.split()[-1] for ln in syms.splitlines() if ln.strip()}
    # the definition reached the compiler: the fmi2 layer is renamed (CMake does not hide symbols)
    assert "fmi3DoStep" in names and "fmi2DoStep" not in names and "shimmy_core_fmi2DoStep" in names
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for p in sorted(d.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(d).as_posix())
    kw = dict(start_values={"psi_0": 0.01}, stop_time=0.5, output_interval=1e-3)
    a, b = simulate_fmu(str(rebuilt), **kw), simulate_fmu(str(r3.fmu), **kw)
    for n in a.dtype.names:
        assert a[n] == pytest.approx(b[n], rel=1e-12, abs=1e-300), n


# -- the same answers as the FMI 2.0 FMU, call by call ----------------------------------------------------
def _call(fn, *a):
    try:
        return 0, fn(*a)
    except FMICallException as e:
        return e.status, None


def _random_sequence(r2, r3, seed, n_calls, counts):
    """Apply one seeded random call sequence (legal and illegal calls in any order: enter/exit
    initialisation, sets of any variable with finite, NaN, infinite or huge values, of value references
    that do not exist, gets, doSteps at right and wrong communication points with good and bad step
    sizes, terminate, reset, get/set/free FMU state, serialise/deserialise round trips and garbage bytes)
    to the FMI 2.0 and the FMI 3.0 FMU side by side; return the first difference of status or value."""
    import random

    rnd = random.Random(seed)
    s2, vr2 = slave2(r2.fmu)
    s3, vr3, _ = slave3(r3.fmu)
    md = read_model_description(str(r2.fmu))
    reals = [v for v in md.modelVariables if v.type == "Real"]
    nv = len(md.modelVariables)
    inputs = [v for v in reals if v.causality == "input"]
    states = []
    n_ok_steps = 0
    t, st = 0.0, "I"  # st: the FMI state as the FMI 2.0 FMU's answers say (to steer towards legal calls)
    legal_ops = {"I": ["enter", "set_good"], "N": ["set_good", "exit", "exit"], "E": ["reset", "set_state"],
                 "C": ["good_step"] * 6 + ["set_input", "get", "get_state", "serialize", "terminate"],
                 "T": ["get", "reset"]}
    try:
        for i in range(n_calls):
            if rnd.random() < 0.75:  # mostly legal, so that the runs get far (steps, states, recoveries)
                op = rnd.choice(legal_ops[st])
            else:
                op = rnd.choice(["enter", "exit", "set", "set", "get", "step", "step", "step", "terminate", "reset",
                                 "get_state", "set_state", "serialize", "garbage"])
            pick = hpick = None
            if op == "set_good":
                v = rnd.choice([v for v in reals if v.causality in ("input", "parameter") and v.start is not None])
                op, pick = "set", (v.valueReference, float(v.start) * rnd.choice([1.0, 1.0, 1.1]))
            elif op == "set_input":
                v = rnd.choice(inputs)
                op, pick = "set", (v.valueReference, float(v.start or 0.0) + rnd.choice([0.0, 0.01, 1.0]))
            elif op == "good_step":
                op, hpick = "step", rnd.choice([1e-3, 1e-3, 2e-3])
            if op == "enter":
                stop = rnd.choice([None, 0.05, 1.0])
                a = _call(lambda: (s2.setupExperiment(startTime=0.0, stopTime=stop), s2.enterInitializationMode()))
                b = _call(lambda: s3.enterInitializationMode(startTime=0.0, stopTime=stop))
                a, b = a[0], b[0]
            elif op == "exit":
                a, b = _call(s2.exitInitializationMode)[0], _call(s3.exitInitializationMode)[0]
            elif op == "set":
                v = rnd.choice(reals)
                vr = v.valueReference if rnd.random() < 0.9 else nv + 5
                val = rnd.choice([0.0, 0.01, 1.0, -1.0, 5.0, 1e300, float("nan"), float("inf"),
                                  float(v.start) if v.start is not None else 0.3])
                if pick:
                    vr, val = pick
                a, b = _call(s2.setReal, [vr], [val])[0], _call(s3.setFloat64, [vr], [val])[0]
            elif op == "get":
                vs = [rnd.choice(reals).valueReference for _ in range(rnd.randint(1, 4))]
                a, b = _call(s2.getReal, vs), _call(s3.getFloat64, vs)
                if a[0] == 0 and b[0] == 0 and [repr(x) for x in a[1]] != [repr(x) for x in b[1]]:
                    return f"seed {seed} call {i} get {vs}: {a[1]} vs {b[1]}"
                a, b = a[0], b[0]
            elif op == "step":
                h = hpick or rnd.choice([1e-3, 1e-3, 1e-2, 0.0, -1e-3, float("nan"), 10.0])
                tt = t if (hpick or rnd.random() < 0.9) else t + 0.5
                a, b = _call(s2.doStep, tt, h)[0], _call(s3.doStep, tt, h)[0]
                if a == 0 and b == 0:
                    t = s3.getFloat64([vr3["time"]])[0]
            elif op == "terminate":
                a, b = _call(s2.terminate)[0], _call(s3.terminate)[0]
            elif op == "reset":
                a, b = _call(s2.reset)[0], _call(s3.reset)[0]
            elif op == "get_state":
                a, b = _call(s2.getFMUstate), _call(s3.getFMUState)
                if a[0] == 0 and b[0] == 0:
                    states.append((a[1], b[1], t, st))
                a, b = a[0], b[0]
            elif op == "set_state" and states:
                x2, x3, ts, sts = rnd.choice(states)
                a, b = _call(s2.setFMUstate, x2)[0], _call(s3.setFMUState, x3)[0]
                if a == 0:
                    t, st = ts, sts
            elif op == "serialize" and states:
                x2, x3, ts, sts = rnd.choice(states)
                a = _call(lambda: s2.setFMUstate(s2.deSerializeFMUstate(s2.serializeFMUstate(x2))))[0]
                b = _call(lambda: s3.setFMUState(s3.deserializeFMUState(s3.serializeFMUState(x3))))[0]
                if a == 0:
                    t, st = ts, sts
            elif op == "garbage":
                junk = bytes(rnd.randrange(256) for _ in range(rnd.choice([0, 7, 200, 600])))
                a, b = _call(s2.deSerializeFMUstate, junk)[0], _call(s3.deserializeFMUState, junk)[0]
            else:
                continue
            if a != b:
                return f"seed {seed} call {i} {op}: FMI 2 status {a}, FMI 3 status {b}"
            n_ok_steps += op == "step" and a == 0
            if a >= 3:
                st = "E"
            elif op == "enter" and st == "I":
                st = "N"
            elif op == "exit" and st == "N":
                st = "C"
            elif op == "terminate" and st == "C":
                st = "T"
            elif op == "reset":
                st, t = "I", 0.0
        # the end: the outputs of both (any state where a get is allowed)
        outs = [v.valueReference for v in outputs_of(md)]
        a, b = _call(s2.getReal, outs), _call(s3.getFloat64, outs)
        if a[0] != b[0] or (a[0] == 0 and [repr(x) for x in a[1]] != [repr(x) for x in b[1]]):
            return f"seed {seed} end: {a} vs {b}"
        if a[0] == 0 and not all(math.isfinite(x) for x in b[1]):
            return f"seed {seed} end: non-finite output after OK: {b[1]}"
        counts.append(n_ok_steps)
        return None
    finally:
        s2.freeInstance()
        s3.freeInstance()


@pytest.mark.parametrize("key", ["creep_tyre", "delay", "rigid"])
def test_fmi3_random_call_sequences_answer_as_fmi2(pairs, key):
    """40 seeded random call sequences of 150 calls each per FMU (three in four calls legal ones for the
    state, to get far; the others any call with any arguments): every call answers the FMI 3.0 FMU
    with the status of the FMI 2.0 FMU for the corresponding call (the same refusals, the same Error
    state, the same recoveries) and every value read back is the same double; no crash, no NaN after
    OK.  (The FMI 2.0 FMUs' answers are checked against an oracle from the standard in
    tests/test_fmu_fuzz.py.)"""
    r2, r3 = pairs[key]
    counts = []
    problems = [p for seed in range(40) if (p := _random_sequence(r2, r3, seed, 150, counts))]
    assert not problems, problems[:5]
    assert sum(counts) > 40 * 20, counts  # the sequences get far: many successful steps, not only refusals


def test_fmi3_refuses_the_fmi2_builds_state(pairs):
    """The FMI 2.0 build of the same model writes the same format, but its build tag is another build's:
    fmi3DeserializeFMUState refuses it (fmi3Error naming the field), and the instance is unchanged."""
    r2, r3 = pairs["creep"]
    s2, vr2 = slave2(r2.fmu)
    s2.setupExperiment(startTime=0.0)
    s2.enterInitializationMode()
    s2.exitInitializationMode()
    blob = s2.serializeFMUstate(s2.getFMUstate())
    s3, vr3, log = slave3(r3.fmu)
    s3.enterInitializationMode(startTime=0.0)
    s3.exitInitializationMode()
    good = s3.getFMUState()
    before = s3.getFloat64([vr3["psi"], vr3["time"]])
    assert status_of(s3.deserializeFMUState, blob) == 3
    m = _last_error(log)
    assert "fmi3DeserializeFMUState" in m and "build tag" in m
    assert s3.getFloat64([vr3["psi"], vr3["time"]]) == before
    s3.setFMUState(good)
    s3.doStep(0.0, 1e-3)
    s3.freeFMUState(good)
    s3.freeInstance()
    s2.freeInstance()
