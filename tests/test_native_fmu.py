"""The native C runtime (issue 13 §1): ``build_fmu(..., runtime="native")`` FMUs with no Python.

Where the expected numbers come from:

* **the pythonfmu FMU of the same model and parameters** (the reference implementation; a second,
  independently written runtime: Python engine + slave vs. C component + fmi2 layer) run side by side
  in one fresh process.  For creep-tyre and generic both integrate with the one C Dormand–Prince of
  ``runtime/dopri_c.py`` on the same CasADi C, compiled with the same flags, in the same order of
  operations, so equality is expected bit for bit (asserted exactly).  The delay-tyre components
  (n13b) are C ports of the Python engines with the same arithmetic: bit for bit too; so is the
  rigid wheel (n13b) while it rolls; sliding, see test_native_rigid_wheel_stick_slip_equals_pythonfmu.
* **the FMI 2.0 standard** for every status (fmi2OK = 0, fmi2Error = 3; the allowed calls per state:
  FMI 2.0.4 §4.2.4, the set rules: §2.2.7, the FMU state functions: §2.1.8) and
  ``fmu_build/c/STATE_FORMAT.md`` for the serialised layout;
* **the declaration** for bounds in messages.

Every FMU runs in a child process (tests/native_child.py, tests/c_host/*.c) that has not imported
shimmy_fmu.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from shimmy_fmu.fmu_build import build_fmu, find_compiler

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from fmu_common import CREEP_P, MINGW, WINE  # noqa: E402  (fixtures ``fmus``, ``native_fmus``: conftest.py)

CHILD = HERE / "native_child.py"
CHECK_HOST = HERE / "c_host" / "fmi2_check_host.c"

# one worker for the module (its fixture ``native`` builds three FMUs: under xdist each worker would build them)
pytestmark = [pytest.mark.skipif(find_compiler() is None, reason="the native runtime needs a C compiler"),
              pytest.mark.xdist_group("native_fmu")]

FMI2_CS_FUNCTIONS = [
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus"]  # the 34 functions of FMI 2.0 for co-simulation (§2.1, §4.2)


def _child(cmd: str, args: dict, timeout=300) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r = subprocess.run([sys.executable, str(CHILD), cmd, json.dumps(args)], capture_output=True, text=True,
                       timeout=timeout, env=env, cwd=str(HERE))
    assert r.returncode == 0, r.stderr[-3000:]
    lines = r.stdout.strip().splitlines()
    assert lines[-1] == "alive"
    return json.loads(lines[-2])


def _vehicle():
    from shimmy_fmu.harness.vehicle import caster_vehicle_model

    return caster_vehicle_model(l=0.19)


@pytest.fixture(scope="module")
def native(native_fmus, tmp_path_factory):
    """The native FMUs of the suite's models and kinds (session fixture ``native_fmus``), a native and a
    pythonfmu build of a generic declaration, and a second native build of the creep-tyre towed wheel."""
    out = tmp_path_factory.mktemp("native")
    veh = _vehicle()
    return {
        **native_fmus,
        "generic": build_fmu(veh, kind="generic", out_dir=out / "generic", runtime="native"),
        "generic_py": build_fmu(veh, kind="generic", out_dir=out / "generic_py"),
        "creep_second": build_fmu("creep-tyre", CREEP_P, out_dir=out / "creep_second", runtime="native"),
    }


# -- what a native FMU is ---------------------------------------------------------------------------------
def _md_without_build_identity(path):
    """The modelDescription minus what differs between any two builds (GUID, generation time and tool)
    and between the runtimes by design (needsExecutionTool, SourceFiles)."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    for k in ("guid", "generationDateAndTime", "generationTool"):
        root.attrib.pop(k)
    cs = root.find("CoSimulation")
    cs.attrib.pop("needsExecutionTool")
    for sf in cs.findall("SourceFiles"):
        cs.remove(sf)
    for e in root.iter():  # layout whitespace
        e.text = (e.text or "").strip() or None
        e.tail = None
    return ET.tostring(root)


@pytest.mark.parametrize("key,ref", [("creep", "creep"), ("creep_tyre", "creep_tyre"), ("delay", "delay"),
                                     ("delay_tyre", "delay_tyre"), ("generic", None), ("rigid", "rigid"),
                                     ("sd", "sd"), ("string", "string")])
def test_native_fmu_is_the_pythonfmu_fmu_without_python(native, fmus, key, ref):
    """The modelDescription is the pythonfmu FMU's (one code: same variables, value references, units,
    bounds, descriptions, start values, DefaultExperiment, ModelStructure, LogCategories) except
    needsExecutionTool="false" and the SourceFiles; fmpy validates it, and so does the FMU Manipulation
    Toolbox (``fmutool -check``: schema and semantic checks); the binary needs only the C library and
    libm and exports exactly the 34 FMI 2.0 co-simulation functions."""
    from fmpy.validation import validate_fmu

    r = native[key]
    other = fmus[ref].fmu if ref else native["generic_py"].fmu
    assert _md_without_build_identity(r.fmu) == _md_without_build_identity(other)
    assert validate_fmu(str(r.fmu)) == []
    with zipfile.ZipFile(r.fmu) as z:
        md = z.read("modelDescription.xml").decode()
        names = z.namelist()
        lib = z.read(f"binaries/linux64/{r.model_identifier}.so")
    assert 'needsExecutionTool="false"' in md
    assert not any(n.startswith("resources/shimmy_rt_") or n.endswith(".py") for n in names)
    assert b"libpython" not in lib and b"_Py_NoneStruct" not in lib
    so = Path(str(r.fmu) + ".so")
    so.write_bytes(lib)
    needed = subprocess.run(["objdump", "-p", str(so)], capture_output=True, text=True).stdout
    libs = sorted(ln.split()[-1] for ln in needed.splitlines() if ln.strip().startswith("NEEDED"))
    assert libs == ["libc.so.6", "libm.so.6"]
    dyn = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True).stdout
    exported = sorted(ln.split()[-1] for ln in dyn.splitlines() if " T " in ln)
    assert exported == sorted(FMI2_CS_FUNCTIONS)
    chk = subprocess.run([str(Path(sys.executable).with_name("fmutool")), "-input", str(r.fmu), "-check"],
                         capture_output=True, text=True, timeout=120)
    assert "compliant with FMI-2.0" in chk.stdout + chk.stderr and "No semantic error" in chk.stdout + chk.stderr


# -- the numbers: native == pythonfmu ---------------------------------------------------------------------------
@pytest.mark.parametrize("key,ref,init,changes", [
    ("creep", "creep", {"psi_0": 0.01}, {"2000": {"v": 12.0}, "6000": {"y_A_dot": 0.05}, "9000": {"v": 8.0}}),
    ("creep_tyre", "creep_tyre", {"vx": 10.0, "yaw": 0.01}, {"3000": {"vy": 0.1, "yaw_rate": 0.2}, "7000": {"vx": 5.0}}),
    ("generic", None, {"psi_0": 0.01}, {"3000": {"Fy": 100.0}, "7000": {"Mz": -5.0}}),
    ("delay", "delay", {"psi_0": 0.02}, {"2000": {"v": 0.25}, "6000": {"y_A_dot": 0.01}}),
    ("delay_tyre", "delay_tyre", {"vx": 1.0, "yaw": 0.02}, {"3000": {"vy": 0.01, "y": 0.001}}),
    ("rigid", "rigid", {"psi_0": 0.05}, {"3000": {"v": 0.7}, "6000": {"y_v_dot": 0.001}}),   # rolling throughout
])
def test_native_equals_pythonfmu_bit_for_bit_on_long_runs(native, fmus, key, ref, init, changes):
    """10 s at 1 ms (10⁴ communication steps) with input changes, native and pythonfmu side by side in
    one fresh process: every output after every step is the same double (see the module docstring:
    same algorithm, same generated C, same flags)."""
    other = fmus[ref].fmu if ref else native["generic_py"].fmu
    r = _child("run", {"fmus": {"native": str(native[key].fmu), "pythonfmu": str(other)}, "init": init,
                       "h": 1e-3, "n": 10_000, "changes": changes})
    a, b = r["out"]["native"], r["out"]["pythonfmu"]
    assert len(a) == len(b) == 10_000
    assert all(math.isfinite(v) for row in a for v in row)
    bad = [(k, i) for k, (ra, rb) in enumerate(zip(a, b)) for i, (x, y) in enumerate(zip(ra, rb)) if x != y]
    assert not bad, f"first difference at step {bad[0][0]}, output {r['names'][bad[0][1]]}: " \
                    f"{a[bad[0][0]][bad[0][1]]!r} vs {b[bad[0][0]][bad[0][1]]!r}"


def test_native_rigid_wheel_stick_slip_equals_pythonfmu(native, fmus):
    """The rigid wheel at v = 5 m/s, ψ0 = 0.1 slides at t ≈ 0.032 s and sticks again at t ≈ 0.144 s: native
    and pythonfmu log the same events (same times to the 12 digits of the message) and the same mode
    after every step, and the outputs agree to 1e-12 of each output's magnitude over the 10 s run.  Not
    bit for bit: the Python sliding rules (hybrid_rules.py) evaluate small matrix products and a matrix
    norm with numpy's BLAS/LAPACK, whose order of operations C does not reproduce (n13b's
    tests/test_native_components.py measures the Python engine's own sensitivity to 1 ulp)."""
    r = _child("run", {"fmus": {"native": str(native["rigid"].fmu), "pythonfmu": str(fmus["rigid"].fmu)},
                       "init": {"psi_0": 0.1, "v": 5.0}, "h": 1e-3, "n": 10_000, "modes": "mode"})
    a, b = r["out"]["native"], r["out"]["pythonfmu"]
    assert r["modes"]["native"] == r["modes"]["pythonfmu"]
    assert 0 in r["modes"]["native"] and 1 in r["modes"]["native"]
    assert r["events"]["native"] == r["events"]["pythonfmu"] and len(r["events"]["native"]) >= 2
    for j in range(len(r["names"])):
        scale = max(abs(row[j]) for row in b)
        assert max(abs(x[j] - y[j]) for x, y in zip(a, b)) <= 1e-12 * scale, r["names"][j]


# -- the FMI state machine and set rules -------------------------------------------------------------------
# the standard's answers (0 fmi2OK, 3 fmi2Error): FMI 2.0.4 §4.2.4 (states), §2.2.7 (which variables may
# be set when), §4.2.3 (doStep at the FMU's time with h > 0); a NaN value is not a value of a Real.
EXPECTED_STATUSES = [
    ("doStep in Instantiated", 3), ("exitInitializationMode without enter", 3), ("getReal in Instantiated", 3),
    ("setupExperiment", 0), ("enterInitializationMode", 0), ("enterInitializationMode twice", 3),
    ("setReal of an output", 3), ("setInteger on a Real", 3), ("setReal NaN into a parameter", 3),
    ("setReal inf into an input", 3), ("setReal of a value reference that does not exist", 3),
    ("getReal of a value reference that does not exist", 3), ("setReal of the start values", 0),
    ("exitInitializationMode", 0), ("setupExperiment after initialisation", 3),
    ("enterInitializationMode after initialisation", 3), ("exitInitializationMode after initialisation", 3),
    ("setReal of a fixed parameter after initialisation", 3), ("doStep at t = NaN", 3), ("doStep with h = NaN", 3),
    ("doStep with h = 0", 3), ("doStep with h < 0", 3), ("doStep at the wrong time", 3),
    ("setReal NaN into an input", 3)] + [(f"doStep {k}", 0) for k in range(10)] + [
    ("terminate", 0), ("terminate twice", 3), ("doStep after terminate", 3),
    ("setReal of an input after terminate", 3), ("reset", 0), ("doStep after reset", 3)]

_ILLEGAL = {"creep": ("l", "y_A_dot", {"psi_0": 0.01}), "creep_tyre": ("a", "vy", {"vx": 10.0, "yaw": 0.01}),
            "delay": ("c", "y_A_dot", {"psi_0": 0.02}), "delay_tyre": ("a", "vy", {"vx": 1.0, "yaw": 0.02}),
            "generic": ("l", "Fy", {"psi_0": 0.01}), "rigid": ("m_c", "y_v_dot", {"psi_0": 0.05}),
            "string": ("c", "y_A_dot", {"psi_0": 0.02})}


@pytest.mark.parametrize("key", list(_ILLEGAL))
def test_native_state_machine_and_set_rules(native, key):
    """Every illegal call of the sequence answers fmi2Error with a logged message (a state-machine
    refusal names the call and the state), and changes nothing: the 10 steps after them equal an
    untouched twin's bit for bit."""
    par, inp, init = _ILLEGAL[key]
    r = _child("illegal", {"fmu": str(native[key].fmu), "param": par, "input": inp, "init": init})
    assert [tuple(s) for s in r["statuses"]] == EXPECTED_STATUSES
    # after every fmi2Error the instance was in state Error (a step refused there, FMI 2.0.4 sec. 2.1.3)
    assert len(r["in_error"]) == sum(1 for _, s in EXPECTED_STATUSES if s == 3)
    assert all(s == 3 for _, s in r["in_error"]), r["in_error"]
    assert r["after"] == r["twin"]
    errors = [m for st, m in r["log"] if st == 3]
    n_err = sum(1 for _, s in EXPECTED_STATUSES if s == 3)
    assert len(errors) >= n_err
    assert any("fmi2DoStep is not allowed in state Instantiated" in m for m in errors)
    assert any("fmi2EnterInitializationMode is not allowed in state InitializationMode" in m for m in errors)
    assert any("fmi2Terminate is not allowed in state Terminated" in m for m in errors)
    assert any(f"'{par}'" in m and "fixed parameter cannot change" in m for m in errors)
    assert any("value reference 99999 does not exist" in m for m in errors)


@pytest.mark.parametrize("key", ["creep", "delay_tyre", "rigid", "string"])
def test_native_and_pythonfmu_give_the_same_error_answers(native, fmus, key):
    """The same sequence on the pythonfmu FMU (reference runtime, p13's status shim and guard): the
    same status for every call, and the same outputs after it (bit for bit; the string tyre's to 1e-12
    of each output's size: its C component does numpy's reductions in its own order, see
    fmu_build/native/sc_string_towed.c)."""
    par, inp, init = _ILLEGAL[key]
    a = _child("illegal", {"fmu": str(native[key].fmu), "param": par, "input": inp, "init": init})
    b = _child("illegal", {"fmu": str(fmus[key].fmu), "param": par, "input": inp, "init": init})
    diff = [(x, y) for x, y in zip(a["statuses"], b["statuses"]) if x != y]
    assert not diff, diff
    if key != "string":
        assert a["after"] == b["after"]
        return
    assert len(a["after"]) == len(b["after"]) > 0
    for ra, rb in zip(a["after"], b["after"]):
        assert all(abs(x - y) <= 1e-12 * max(1.0, abs(y)) for x, y in zip(ra, rb)), (ra, rb)


def test_parameter_bounds_at_exit_initialization(native, tmp_path):
    """a = −0.05 m is outside the declared interval of the half contact length: fmi2Error at
    fmi2ExitInitializationMode naming parameter, value and bounds; the instance is then in the Error
    state (FMI 2.0.4 §2.1.3, §4.2.4): fmi2DoStep and fmi2SetReal are refused, fmi2Reset is allowed and,
    with a = 0.05 set afresh, the exit succeeds and the run equals an untouched instance (bit for bit)."""
    code = f"""
import sys, json
sys.path.insert(0, {str(HERE)!r})
from native_child import Inst
I = Inst({str(native['creep'].fmu)!r}, 'a'); T = Inst({str(native['creep'].fmu)!r}, 'b')
I.s.setupExperiment(startTime=0.0); I.s.enterInitializationMode()
I.set({{'a': -0.05, 'psi_0': 0.01}})
st = [I.call(I.s.exitInitializationMode)[0], I.call(I.s.doStep, 0.0, 1e-3)[0],
      I.call(I.s.setReal, [I.vr['a']], [0.05])[0], I.call(I.s.reset)[0]]
I.s.setupExperiment(startTime=0.0); I.s.enterInitializationMode()
I.set({{'a': 0.05, 'psi_0': 0.01}})
st.append(I.call(I.s.exitInitializationMode)[0])
T.start({{'psi_0': 0.01}})
ya, yb = [], []
for _ in range(20):
    I.step(1e-3); T.step(1e-3); ya.append(I.get(['psi', 'F_y'])); yb.append(T.get(['psi', 'F_y']))
print(json.dumps({{'st': st, 'equal': ya == yb, 'log': [m for s, m in I.log if s == 3]}}))
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["st"] == [3, 3, 3, 0, 0] and out["equal"]
    from shimmy_fmu.equations import get_model

    from shimmy_fmu.fmu_build.spec import inclusive_bound

    a = get_model("creep-tyre").parameters["a"]   # the declared interval, written as the messages write it
    # (FMI bounds are inclusive: an exclusive bound is declared and checked as the inclusive one inside it)
    lo_v = a.min if a.min_inclusive or not math.isfinite(a.min) else inclusive_bound(a.min, +1, a.default)
    hi_v = a.max if a.max_inclusive or not math.isfinite(a.max) else inclusive_bound(a.max, -1, a.default)
    lo = f"{lo_v:g}" if math.isfinite(lo_v) else "-inf"
    hi = f"{hi_v:g}" if math.isfinite(hi_v) else "inf"
    interval = ("[" if math.isfinite(lo_v) else "(") + f"{lo}, {hi}" + ("]" if math.isfinite(hi_v) else ")")
    assert any(f"parameter 'a' = -0.05 is outside {interval} (model creep-tyre)" in m for m in out["log"]), out["log"]


# -- bounded work, finite outputs -----------------------------------------------------------------------------
@pytest.mark.parametrize("key,init,extreme", [
    ("creep", {"psi_0": 0.01, "rtol": 1e-13}, [["y_A_dot", 1e300], ["v", 1e300]]),
    ("creep_tyre", {"vx": 10.0, "yaw": 0.01, "sigma": 1e-6}, [["vy", 1e300], ["yaw_rate", -1e300], ["vx", 1e300]]),
    ("delay", {"psi_0": 0.02}, [["y_A_dot", 1e300], ["v", 1e300]]),
    ("delay_tyre", {"vx": 1.0, "yaw": 0.02}, [["yaw_rate", -1e300], ["vy", 1e300]]),
    ("rigid", {"psi_0": 0.05, "d_p": 1e6}, [["y_v_dot", 1e300], ["v", 1e300]]),
    ("string", {"psi_0": 0.02}, [["y_A_dot", 1e300], ["v", 1e300]]),
])
def test_bounded_work_and_no_nan_after_ok(native, key, init, extreme):
    """A 1000 s communication step needs far more internal steps than the cap allows (the creep towed
    wheel oscillates at ≈ 190 rad/s, at rtol = 1e-13; the creep tyre with σ = 1 µm relaxes in
    σ/V = 0.1 µs and the rigid wheel with d_p = 1e6 N s/m in m/d_p ≈ µs: stiff equations for an
    explicit integrator; the delay FMUs' fixed sub-steps): fmi2Error (the message says which limit)
    and the FMU stays usable at the start of the step (the next 1 ms step equals a twin's).  Extreme
    finite inputs (1e300) give fmi2Error or finite outputs, never NaN with fmi2OK, at fmi2GetReal
    right after fmi2SetReal (direct feedthrough) and after the step.  (No timing assertion.)"""
    r = _child("work", {"fmu": str(native[key].fmu), "init": init, "h_big": 1000.0, "extreme": extreme}, timeout=120)
    st, dt, msgs = r["big_step"]
    assert st == 3, (dt, msgs)
    assert any("steps" in m or "sub-steps" in m for m in msgs), msgs
    assert r["error_state"] == 3          # the instance is in state Error after the fmi2Error
    assert r["usable_after"] == [0, 0, True]
    for name, value, st, dt, finite in r["extreme"]:
        assert st in (0, 3) and finite, (name, value, st, dt)
    for name, value, st, finite in r["get_after_set"]:  # direct feedthrough before the step
        assert st in (0, 3) and finite, (name, value, st)


# -- FMU states -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key,init,foreign", [
    ("creep", {"psi_0": 0.01}, ["creep_second", "creep_tyre"]),
    ("delay_tyre", {"vx": 1.0, "yaw": 0.02}, ["delay"]),
    ("generic", {"psi_0": 0.01}, ["generic_py"]),
    ("rigid", {"psi_0": 0.1, "v": 5.0}, ["creep"]),
])
def test_native_fmu_states(native, key, init, foreign):
    """get/set/serialise (STATE_FORMAT.md): the header says SHIMMYS1, version 1, runtime 1, the model
    identifier, the build tag (the GUID's hex digits), the payload length and its FNV-1a checksum; a
    restored state re-runs bit for bit, deserialise ∘ serialise is the identity on the bytes; every
    damaged, truncated or foreign state (another build of the same model, another FMU, the pythonfmu
    FMU's) is fmi2Error with a message naming the field, and the instance is unchanged."""
    r = _child("states", {"fmu": str(native[key].fmu), "init": init,
                          "foreign": [str(native[f].fmu) for f in foreign], "foreign_init": {}})
    magic, version, runtime, mid, tag, length, checksum_ok = r["header"]
    assert (magic, version, runtime, mid) == ("SHIMMYS1", 1, 1, native[key].model_identifier)
    assert tag == native[key].guid.replace("-", "") and length == r["size"] - 128 and checksum_ok
    assert r["rerun_equal"] and r["reserialized_equal"] and r["deserialized_rerun_equal"]
    for label, (st, msgs) in r["refused"].items():
        assert st == 3, label
        assert msgs, label
    fields = {"magic": "'magic'", "format version": "'format version'", "runtime": "'runtime'",
              "model identifier": "'model identifier'", "build tag": "'build tag'",
              "payload length": "'payload length'", "one payload byte flipped": "'checksum'"}
    for label, word in fields.items():
        assert any(word in m for m in r["refused"][label][1]), (label, r["refused"][label])
    assert r["set_foreign_object"] == [3] * len(foreign)
    assert r["unchanged_after_refusals"] and r["outputs_kept"]


# -- a host with no Python: plain environment ----------------------------------------------------------------------
def _extract(fmu, dest):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return Path(dest)


def _check_args(r, d, lib):
    from fmpy import read_model_description

    md = read_model_description(str(d))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return [str(lib), md.guid, "0.001", "400", ",".join(str(vr[n]) for n in ("F_y", "psi", "q0")),
            f"{vr['psi_0']}=0.01", f"{vr['l']}=0.19"], vr


def _parse_host(stdout):
    st = {}
    outs = []
    for ln in stdout.splitlines():
        p = ln.strip().split()
        if not p:
            continue
        if p[0] == "status":
            st[p[1]] = int(p[2])
        elif p[0] == "out":
            outs.append([float(x) for x in p[2:]])
        elif p[0] == "rerun_equal":
            st["rerun_equal"] = int(p[1])
    return st, outs


HOST_EXPECTED = {"doStep_instantiated": 3, "exit_without_enter": 3, "getReal_instantiated": 3, "setReal_output": 3,
                 "setInteger_on_real": 3, "setReal_nan": 3, "setupExperiment": 0, "enterInitializationMode": 0,
                 "enter_twice": 3, "setReal_start": 0, "exitInitializationMode": 0, "setup_after_init": 3,
                 "setReal_parameter_after_init": 3, "getFMUstate": 0, "doStep_nan_step": 3,
                 "doStep_wrong_time": 3, "doStep_nan_time": 3, "serializedFMUstateSize": 0, "serializeFMUstate": 0,
                 "deSerializeFMUstate": 0, "setFMUstate": 0, "rerun_equal": 1, "deserialize_garbage": 3,
                 "deserialize_truncated": 3, "deserialize_flipped": 3, "terminate": 0, "terminate_twice": 3,
                 "doStep_after_terminate": 3}  # the standard's answers, as EXPECTED_STATUSES


def _fmpy_reference(fmu, n=400):
    r = _child("run", {"fmus": {"x": str(fmu)}, "init": {"psi_0": 0.01, "l": 0.19}, "h": 1e-3, "n": n})
    idx = [r["names"].index(k) for k in ("F_y", "psi", "q0")]
    return [[row[i] for i in idx] for row in r["out"]["x"]]


def test_plain_environment_c_host_runs_the_native_fmu(native, tmp_path):
    """tests/c_host/fmi2_check_host.c, compiled here and run with ``env -i PATH=/usr/bin:/bin`` (no
    LD_PRELOAD, no Python on PATH): the compliance-check sequence answers as the standard says, a
    restored deserialised state re-runs bit for bit, and the 400 outputs equal fmpy's (in a Python
    process) bit for bit."""
    exe = tmp_path / "fmi2_check_host"
    subprocess.run([find_compiler(), "-O2", "-o", str(exe), str(CHECK_HOST), "-ldl", "-lm"], check=True,
                   capture_output=True)
    d = _extract(native["creep"].fmu, tmp_path / "x")
    args, _ = _check_args(native["creep"], d, d / "binaries" / "linux64" / f"{native['creep'].model_identifier}.so")
    r = subprocess.run([str(exe), *args], capture_output=True, text=True, env={"PATH": "/usr/bin:/bin"},
                       timeout=120)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    st, outs = _parse_host(r.stdout)
    assert st == HOST_EXPECTED
    assert outs == _fmpy_reference(native["creep"].fmu)


# -- sources/: rebuild with fmpy ------------------------------------------------------------------------------
def test_sources_rebuild_with_fmpy_gives_the_same_outputs(native, tmp_path):
    """sources/ holds every C file, buildDescription.xml and the SourceFiles list; fmpy's
    ``build_platform_binary`` (CMake, its own flags) rebuilds binaries/linux64 from them, and the
    rebuilt FMU's outputs equal the shipped binary's to 1e-12 relative (CMake's Release flags are not
    ours; on x86-64 without FMA contraction they give the same doubles, which the assertion allows
    but does not require)."""
    if shutil.which("cmake") is None and not (Path(sys.executable).parent / "cmake").exists():
        pytest.skip("cmake is not installed (fmpy's build_platform_binary needs it)")
    from fmpy.build import build_platform_binary
    from fmpy.model_description import read_build_description

    d = _extract(native["creep"].fmu, tmp_path / "x")
    assert read_build_description(str(d))[0].sourceFileSets[0].sourceFiles
    lib = d / "binaries" / "linux64" / f"{native['creep'].model_identifier}.so"
    lib.unlink()
    env_path = os.environ.get("PATH", "")
    os.environ["PATH"] = f"{Path(sys.executable).parent}:{env_path}"
    try:
        (tmp_path / "build").mkdir()
        build_platform_binary(str(d), build_dir=str(tmp_path / "build"))
    finally:
        os.environ["PATH"] = env_path
    assert lib.exists()
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for p in sorted(d.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(d).as_posix())
    a, b = _fmpy_reference(rebuilt), _fmpy_reference(native["creep"].fmu)
    for ra, rb in zip(a, b):
        assert ra == pytest.approx(rb, rel=1e-12, abs=1e-300)


# -- win64 --------------------------------------------------------------------------------------------------
@pytest.mark.skipif(MINGW is None, reason="MinGW-w64 (Debian gcc-mingw-w64-x86-64) is not installed: no win64 DLL")
def test_win64_dll_exports_every_fmi2_function(native, tmp_path):
    """binaries/win64/<id>.dll is a PE32+ DLL exporting exactly the 34 FMI 2.0 co-simulation functions
    and importing only Windows system DLLs (KERNEL32, msvcrt)."""
    r = native["creep"]
    d = _extract(r.fmu, tmp_path / "x")
    dll = d / "binaries" / "win64" / f"{r.model_identifier}.dll"
    assert dll.exists()
    dump = subprocess.run([MINGW.replace("gcc", "objdump"), "-p", str(dll)], capture_output=True, text=True).stdout
    assert "pei-x86-64" in dump
    table = dump.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0]
    names = sorted(ln.split("]")[-1].strip() for ln in table.strip().splitlines())
    assert names == sorted(FMI2_CS_FUNCTIONS)
    imports = sorted(ln.split(":")[-1].strip().lower() for ln in dump.splitlines() if "DLL Name:" in ln)
    assert imports == ["kernel32.dll", "msvcrt.dll"]


@pytest.mark.skipif(MINGW is None or WINE is None,
                    reason="needs MinGW-w64 (gcc-mingw-w64-x86-64) and wine (Debian wine64) to run the win64 DLL")
def test_win64_dll_runs_under_wine(native, tmp_path, wine_env):
    """The C check host cross-compiled for win64 loads the DLL under wine: the same statuses as the
    standard says and the same outputs as the linux64 binary in fmpy to 1e-12 of each output's
    magnitude over the run (another C library's libm: not bit for bit)."""
    exe = tmp_path / "fmi2_check_host.exe"
    subprocess.run([MINGW, "-O2", "-o", str(exe), str(CHECK_HOST)], check=True, capture_output=True)
    d = _extract(native["creep"].fmu, tmp_path / "x")
    dll = d / "binaries" / "win64" / f"{native['creep'].model_identifier}.dll"
    args, _ = _check_args(native["creep"], d, "Z:" + str(dll).replace("/", "\\"))
    r = subprocess.run([WINE, str(exe), *args], capture_output=True, text=True, env=wine_env, timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    st, outs = _parse_host(r.stdout)
    assert st == HOST_EXPECTED
    ref = _fmpy_reference(native["creep"].fmu)
    assert len(outs) == len(ref)
    # relative to each output's scale over the run (pointwise relative errors mean nothing at a zero
    # crossing): msvcrt's libm (pow, sin, ...) is not glibc's, last-bit differences travel along
    for j in range(3):
        scale = max(abs(row[j]) for row in ref)
        assert max(abs(a[j] - b[j]) for a, b in zip(outs, ref)) <= 1e-12 * scale


# -- libcosimpy ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key,ref,start,names", [
    ("creep", "creep", {"psi_0": 0.05}, ["psi", "q0", "F_y"]),
    ("delay_tyre", "delay_tyre", {"vx": 1.0, "yaw": 0.02}, ["Fy", "Mz"]),
    ("rigid", "rigid", {"psi_0": 0.05}, ["psi", "psi_dot", "F_y"]),
])
def test_libcosimpy_runs_the_native_fmu(native, fmus, key, ref, start, names):
    """libcosimpy (OSP's C++ master on FMI Library) runs the native FMU to 0.2 s at 1 ms; its last
    values equal the pythonfmu FMU's in libcosimpy bit for bit."""
    a = _child("libcosim", {"fmu": str(native[key].fmu), "start": start, "t_end": 0.2, "h": 1e-3, "names": names})
    b = _child("libcosim", {"fmu": str(fmus[ref].fmu), "start": start, "t_end": 0.2, "h": 1e-3, "names": names})
    assert a["ok"] and b["ok"]
    assert a["values"] == b["values"]


def test_build_refuses_what_has_no_native_component(tmp_path):
    """runtime='native' with the Python stepper, without a compiler, or with an unknown runtime name:
    ParameterError naming the value and what is allowed."""
    from shimmy_fmu.errors import ParameterError

    with pytest.raises(ParameterError, match="stepper 'python' is not allowed"):
        build_fmu("creep-tyre", kind="tyre", out_dir=tmp_path, runtime="native", stepper="python")
    with pytest.raises(ParameterError, match="needs a C compiler"):
        build_fmu("creep-tyre", kind="tyre", out_dir=tmp_path, runtime="native", compiler=None)
    with pytest.raises(ParameterError, match="runtime 'bogus' is not one of 'pythonfmu', 'native'"):
        build_fmu("creep-tyre", kind="tyre", out_dir=tmp_path, runtime="bogus")


def test_cli_builds_a_native_fmu(tmp_path, capsys):
    """``shimmy-fmu build creep-tyre --kind tyre --runtime native --json``: exit 0, the JSON names the FMU,
    whose modelDescription says needsExecutionTool="false"; an unknown runtime is a usage error (2)."""
    from shimmy_fmu.cli import main

    assert main(["build", "creep-tyre", "--kind", "tyre", "--runtime", "native", "--out", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    with zipfile.ZipFile(d["fmu"]) as z:
        assert 'needsExecutionTool="false"' in z.read("modelDescription.xml").decode()
    with pytest.raises(SystemExit) as e:
        main(["build", "creep-tyre", "--runtime", "bogus", "--out", str(tmp_path)])
    assert e.value.code == 2
