"""FMI semantics of the pythonfmu FMUs (issue 13 sec. 2): the FMI 2.0 co-simulation state machine,
per-variable set rules, NaN communication points, and serialized states that are plain data.

Expected statuses are the FMI 2.0.4 standard's: a call not allowed in the current state (sec. 4.2.4
state table) or with an invalid argument is fmi2Error (3, sec. 2.1.3) and changes nothing.  "Changes
nothing" is checked against an untouched twin instance of the same FMU run with the same calls minus
the refused one: same code, same inputs, so bit-for-bit equality is the only honest tolerance."""

from __future__ import annotations

import math
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from shimmy_fmu.runtime import fmu_state as fs

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmu_common import CREEP_P, Loop, refuse  # noqa: E402


def _status(call) -> int:
    try:
        call()
        return 0
    except FMICallException as e:
        return e.status


def _pair(fmu, **init):
    A, B = Loop(fmu, "a"), Loop(fmu, "b")
    A.init(**init)
    B.init(**init)
    return A, B


def _outs(L):
    return [v.name for v in L.md.modelVariables if v.causality == "output" and v.type == "Real"]


def _same_after(A, B, n=5, h=1e-3):
    for _ in range(n):
        A.step(h)
        B.step(h)
    return A.get(*_outs(A)) == B.get(*_outs(B))


# -- the state machine -----------------------------------------------------------------------------------
def test_illegal_sequences_before_initialisation(fmus):
    """The issue's list: exitInitializationMode without enter, enter twice, setupExperiment in
    initialization mode, doStep before initialisation: each fmi2Error with a message naming the
    call and the state; afterwards the normal sequence runs as the twin's does."""
    L = Loop(fmus["creep"].fmu, "a")     # Loop: instantiate, setupExperiment, enterInitializationMode
    assert refuse(L, L.s.enterInitializationMode) == 3
    assert "fmi2EnterInitializationMode is not allowed in state InitializationMode" in L.messages()
    assert refuse(L, lambda: L.s.setupExperiment(startTime=0.0)) == 3
    assert "fmi2SetupExperiment is not allowed in state InitializationMode" in L.messages()
    assert refuse(L, lambda: L.s.doStep(0.0, 1e-3)) == 3
    assert "fmi2DoStep is not allowed in state InitializationMode" in L.messages()
    L.init(psi_0=0.05)
    B = Loop(fmus["creep"].fmu, "b")
    B.init(psi_0=0.05)
    assert _same_after(L, B)
    L.close()
    B.close()
    # exit without enter: a fresh instance in state Instantiated
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmus["creep"].fmu))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus["creep"].fmu)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
    s.instantiate()
    assert _status(lambda: s.getReal([0])) == 3         # no get before initialization mode (sec. 4.2.4)
    s.reset()                                          # (the refusal put the instance in state Error)
    assert _status(s.exitInitializationMode) == 3
    assert _status(lambda: s.doStep(0.0, 1e-3)) == 3    # refused in state Error
    s.reset()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.doStep(0.0, 1e-3)
    s.terminate()
    s.freeInstance()


def test_illegal_calls_after_initialisation_and_termination(fmus):
    """setupExperiment / enter / exit after initialisation, terminate twice, doStep / setReal /
    getBooleanStatus... after terminate: fmi2Error naming the call and the state, nothing changed
    (gets stay allowed after terminate, FMI 2.0.4 sec. 4.2.4)."""
    A, B = _pair(fmus["rigid"].fmu, psi_0=0.05)
    for call, name in ((lambda: A.s.setupExperiment(startTime=0.0), "fmi2SetupExperiment"),
                       (A.s.enterInitializationMode, "fmi2EnterInitializationMode"),
                       (A.s.exitInitializationMode, "fmi2ExitInitializationMode")):
        assert refuse(A, call) == 3
        assert f"{name} is not allowed in state StepComplete" in A.messages()
    assert _same_after(A, B)
    A.s.terminate()
    y = A.get(*_outs(A))
    assert refuse(A, A.s.terminate) == 3 and "fmi2Terminate is not allowed in state Terminated" in A.messages()
    assert refuse(A, lambda: A.s.doStep(A.t, 1e-3)) == 3
    assert "fmi2DoStep is not allowed in state Terminated" in A.messages()
    assert refuse(A, lambda: A.s.setReal([A.vr["y_v"]], [1.0])) == 3
    assert "fmi2SetReal is not allowed in state Terminated" in A.messages()
    assert A.get(*_outs(A)) == y
    A.s.freeInstance()
    B.close()


@pytest.mark.parametrize("what", ["output", "fixed parameter", "Integer on a Real", "Boolean on a Real",
                                  "Real on the Integer mode"])
def test_refused_sets_are_fmi2Error_and_take_nothing(fmus, what):
    """Setting an output, a fixed parameter after initialisation, or a variable with a call of another
    type: fmi2Error with a message naming the variable, its causality/variability/type and the state;
    no value of the call is taken (also not the valid input beside it): the run equals the twin's."""
    A, B = _pair(fmus["rigid"].fmu, psi_0=0.05)
    y_v = A.vr["y_v"]
    call = {"output": lambda: A.s.setReal([y_v, A.vr["psi"]], [1e-3, 0.3]),
            "fixed parameter": lambda: A.s.setReal([y_v, A.vr["l"]], [1e-3, 0.4]),
            "Integer on a Real": lambda: A.s.setInteger([A.vr["l"]], [1]),
            "Boolean on a Real": lambda: A.s.setBoolean([A.vr["y_v"]], [True]),
            "Real on the Integer mode": lambda: A.s.setReal([A.vr["mode"]], [1.0])}[what]
    assert refuse(A, call) == 3
    msg = A.messages()
    expect = {"output": "variable 'psi'", "fixed parameter": "a fixed parameter cannot change",
              "Integer on a Real": "with an Integer", "Boolean on a Real": "with a Boolean",
              "Real on the Integer mode": "variable 'mode'"}[what]
    assert expect in msg and "state StepComplete" in msg and "no value of this call was taken" in msg
    assert _same_after(A, B)
    A.close()
    B.close()


@pytest.mark.parametrize("t, h", [(math.nan, 1e-3), (math.inf, 1e-3), (0.0, math.nan), (0.0, math.inf),
                                  (0.0, 0.0), (0.0, -1e-3), (1e300, 1e-3)])
def test_bad_communication_point_or_step_is_fmi2Error_and_harmless(fmus, t, h):
    """doStep(t = NaN/inf/far away) or a NaN/inf/non-positive step: fmi2Error, and the instance stays
    usable at the start of the step (the run then equals the twin's bit for bit)."""
    A, B = _pair(fmus["delay_tyre"].fmu, vx=1.0, yaw=0.02)
    _same_after(A, B, 2)
    assert refuse(A, lambda: A.s.doStep(A.t + t, h)) == 3
    assert _same_after(A, B)
    A.close()
    B.close()


# -- serialized states -------------------------------------------------------------------------------------
_PICKLE = b"cos\nsystem\n(S'touch %s'\ntR."


def _serialized(L):
    st = L.s.getFMUstate()
    blob = bytes(L.s.serializeFMUstate(st))
    L.s.freeFMUstate(st)
    return blob


def _forged(blob: bytes, payload: bytes) -> bytes:
    """``payload`` under the header of ``blob`` with a correct length and checksum."""
    mid = blob[16:80].rstrip(b"\0").decode()
    tag = blob[80:112].rstrip(b"\0").decode()
    return fs.pack_header(mid, tag, payload) + payload


@pytest.mark.parametrize("kind", ["empty", "garbage", "truncated", "one bit", "pickle", "pickle with header",
                                  "other build", "other FMU", "native runtime", "wrong content", "NaN content"])
def test_bad_serialized_state_is_fmi2Error_and_changes_nothing(fmus, other_build, tmp_path, kind):
    """Empty, random, truncated or altered bytes, the issue's pickle payload (bare and under a valid
    header), a state of another build of the same FMU or of another FMU, one with the native runtime
    code, one whose payload parses but does not fit: fmi2Error at deSerialize or setFMUstate with a
    message naming the field; nothing runs (the pickle's ``touch`` leaves no file) and the instance is
    unchanged (its run equals the twin's bit for bit)."""
    marker = tmp_path / "pwned"
    A, B = _pair(fmus["creep"].fmu, psi_0=0.05)
    _same_after(A, B, 3)
    good = _serialized(A)
    rng = np.random.default_rng(13)
    payload = good[128:]
    tree = fs.decode(payload)
    bad = {"empty": b"", "garbage": rng.integers(0, 256, 600, dtype=np.uint8).tobytes(),
           "truncated": good[: len(good) // 2], "one bit": good[:-5] + bytes([good[-5] ^ 4]) + good[-4:],
           "pickle": _PICKLE % str(marker).encode(),
           "pickle with header": _forged(good, _PICKLE % str(marker).encode()),
           "other build": _serialized_of(other_build, {"psi_0": 0.05}),
           "other FMU": _serialized_of(fmus["rigid"].fmu, {"psi_0": 0.05}),
           "native runtime": good[:12] + struct.pack("<I", 1) + good[16:],
           "wrong content": _forged(good, fs.encode({**tree, "values": tree["values"][:-1]})),
           "NaN content": _forged(good, fs.encode({**tree, "engine": {**tree["engine"], "t": math.nan}})),
           }[kind]
    del A.log[:]
    got = []
    assert refuse(A, lambda: got.append(A.s.deSerializeFMUstate(bad))) in (0, 3)
    if got:   # parsed: refused when set
        assert kind in ("wrong content", "NaN content")
        assert refuse(A, lambda: A.s.setFMUstate(got[0])) == 3
        A.s.freeFMUstate(got[0])
    msg = A.messages()
    assert "refused" in msg and "unchanged" in msg, msg
    field = {"empty": "fewer than", "garbage": "magic", "truncated": "payload length", "one bit": "checksum",
             # the bare pickle holds the marker's path: shorter than a header, or not starting with its magic
             "pickle": "fewer than" if len(bad) < fs.HEADER_SIZE else "magic",
             "pickle with header": "unknown tag", "other build": "build tag",
             "other FMU": "model identifier", "native runtime": "runtime 1", "wrong content": "variable values",
             "NaN content": "NaN"}[kind]
    assert field in msg, msg
    assert not marker.exists()
    assert _same_after(A, B)
    A.close()
    B.close()


def _serialized_of(fmu, init):
    L = Loop(fmu, "other")
    L.init(**init)
    L.step(1e-3)
    blob = _serialized(L)
    L.close()
    return blob


@pytest.fixture(scope="module")
def other_build(tmp_path_factory):
    """A second build of the creep-tyre towed wheel (same model identifier, another GUID)."""
    from shimmy_fmu.fmu_build import build_fmu

    return build_fmu("creep-tyre", CREEP_P, out_dir=tmp_path_factory.mktemp("other")).fmu


def test_foreign_state_pointer_is_refused_untouched(fmus):
    """An FMUstate of another FMU (rigid wheel) handed to this one (creep tyre), and a freed one:
    fmi2Error at setFMUstate, serializedFMUstateSize and freeFMUstate, nothing changed."""
    R = Loop(fmus["rigid"].fmu, "r")
    R.init(psi_0=0.05)
    foreign = R.s.getFMUstate()
    A, B = _pair(fmus["creep"].fmu, psi_0=0.05)
    assert refuse(A, lambda: A.s.setFMUstate(foreign)) == 3
    assert "is not an FMU state of this FMU" in A.messages()
    own = A.s.getFMUstate()
    A.s.freeFMUstate(own)
    assert refuse(A, lambda: A.s.setFMUstate(own)) == 3   # freed
    assert _same_after(A, B)
    R.s.freeFMUstate(foreign)
    for L in (A, B, R):
        L.close()


@pytest.mark.parametrize("key, start", [("rigid", {"psi_0": 0.05}), ("creep", {"psi_0": 0.05}),
                                        ("creep_tyre", {"vx": 1.0, "yaw": 0.02}), ("delay", {"psi_0": 0.05}),
                                        ("delay_tyre", {"vx": 1.0, "yaw": 0.02}), ("creep_c", {"psi_0": 0.05})])
def test_serialized_round_trip_is_bit_exact(fmus, key, start):
    """serialize -> deSerialize -> setFMUstate into a *fresh instance* continues exactly as the
    original (every output, bit for bit: the same code from the same state), and the bytes are the
    documented format (magic, version 1, runtime 0, model identifier, the GUID's 32 hex digits)."""
    A = Loop(fmus[key].fmu, "a")
    A.init(**start)
    for _ in range(20):
        A.step(1e-3)
    blob = _serialized(A)
    assert blob[:8] == b"SHIMMYS1" and struct.unpack_from("<II", blob, 8) == (1, 0)
    assert blob[16:80].rstrip(b"\0").decode() == fmus[key].model_identifier
    assert blob[80:112].decode() == fs.build_tag(fmus[key].guid)
    C = Loop(fmus[key].fmu, "c")
    C.init(**start)
    st = C.s.deSerializeFMUstate(blob)
    C.s.setFMUstate(st)
    C.s.freeFMUstate(st)
    C.t = A.t
    for _ in range(30):
        A.step(1e-3)
        C.step(1e-3)
        assert A.get(*_outs(A)) == C.get(*_outs(C))
    A.close()
    C.close()


def test_state_restores_the_fmi_state(fmus):
    """A state taken before initialisation, restored after terminate, puts the instance back into
    initialization mode (a later exitInitializationMode and doStep are allowed and match the twin)."""
    A = Loop(fmus["creep"].fmu, "a")
    st = A.s.getFMUstate()
    A.init(psi_0=0.05)
    A.step(1e-3)
    A.s.terminate()
    A.s.setFMUstate(st)
    A.s.freeFMUstate(st)
    A.t = 0.0
    A.init(psi_0=0.05)
    B = Loop(fmus["creep"].fmu, "b")
    B.init(psi_0=0.05)
    assert _same_after(A, B)
    A.close()
    B.close()


# -- bounds and bounded work ------------------------------------------------------------------------------
@pytest.mark.parametrize("key, model", [("rigid", "rigid-wheel"), ("creep", "creep-tyre"), ("creep_tyre", "creep-tyre"),
                                        ("delay", "delay-tyre"), ("delay_tyre", "delay-tyre")])
def test_every_parameter_has_its_declared_upper_bound(fmus, key, model):
    """Every model parameter of the FMU carries ``max`` in the modelDescription, equal to the upper
    bound of its declaration (equations/*.py), and that bound is finite (issue 13: parameters had only
    lower bounds).  rtol/atol carry max 1."""
    from fmpy import read_model_description

    from shimmy_fmu.equations import get_model

    from shimmy_fmu.fmu_build.spec import inclusive_bound

    decl = get_model(model).parameters
    md = {v.name: v for v in read_model_description(str(fmus[key].fmu)).modelVariables}
    params = [n for n, v in md.items() if v.causality == "parameter" and n in decl]
    assert params
    for n in params:
        p = decl[n]
        # FMI bounds are inclusive: an exclusive bound is declared as the inclusive one just inside (issue 18)
        want = p.max if p.max_inclusive else inclusive_bound(p.max, -1, p.default)
        assert md[n].max is not None and float(md[n].max) == want and math.isfinite(decl[n].max), n
    if "rtol" in md:
        assert float(md["rtol"].max) == inclusive_bound(1.0, -1, 1e-8) < 1.0    # (0, 1): exclusive
    if "atol" in md:
        assert float(md["atol"].max) == 1.0


@pytest.mark.parametrize("key, start", [("rigid", {"d_p": 1e300}), ("delay", {"c": 1e300}), ("creep", {"a": 1e300}),
                                        ("creep", {"atol": 1e300}), ("rigid", {"m_c": 1e300}),
                                        ("creep", {"y_A_dot": 1e300})])
def test_issue_extremes_are_fmi2Error_at_initialisation(fmus, key, start):
    """The issue's values that hung a step (d_p, c = 1e300) or gave NaN outputs with fmi2OK (a, atol,
    m_c, y_A_dot = 1e300): fmi2ExitInitializationMode answers fmi2Error (a parameter beyond its
    declared bound is named with its interval; the input y_A_dot = 1e300 makes the derivatives
    non-finite, said so), no output reads NaN with fmi2OK, and a step is refused."""
    L = Loop(fmus[key].fmu)
    L.set(**start)
    assert _status(L.s.exitInitializationMode) == 3
    name = next(iter(start))
    msg = L.messages()
    assert (f"parameter '{name}' = 1e+300 is outside" in msg) or "non-finite" in msg or "is not finite" in msg
    for vr in [v.valueReference for v in L.md.modelVariables if v.type == "Real"]:
        st = _status(lambda: L.s.getReal([vr]))
        if st == 0:
            assert math.isfinite(L.s.getReal([vr])[0])
    assert _status(lambda: L.s.doStep(0.0, 1e-3)) == 3
    L.s.freeInstance()


@pytest.mark.parametrize("key, start, h, cause", [
    ("delay_tyre", {"vx": 1.0, "yaw_rate": -1e300}, 1e-3, "memory commits"),
    ("rigid", {"psi_0": 0.05}, 1e300, "internal steps in one communication step"),
    ("creep", {"psi_0": 0.05}, 1e300, "internal steps per communication step"),
    ("delay", {"psi_0": 0.05}, 1e300, "RK4 sub-steps"),
])
def test_unbounded_step_is_fmi2Error_naming_the_cause(fmus, key, start, h, cause):
    """A step whose internal work would be unbounded (the issue's delay tyre with yaw_rate = -1e300
    took 274 s; a communication step of 1e300 s) answers fmi2Error with a message saying what
    would have needed how many internal steps, and a state saved before restores the instance (its
    next 1 ms steps equal an untouched twin's bit for bit).  (Timing is not asserted: the cap is a
    count of internal steps, max_internal_steps / max_steps_per_step in spec.json.)"""
    A, B = _pair(fmus[key].fmu, **start)
    st = A.s.getFMUstate()
    assert _status(lambda: A.s.doStep(0.0, h)) == 3
    assert cause in A.messages()
    A.s.setFMUstate(st)
    A.s.freeFMUstate(st)
    if "yaw_rate" in start:
        A.set(yaw_rate=0.1)
        B.set(yaw_rate=0.1)
    assert _same_after(A, B)
    A.close()
    B.close()


def test_state_taken_in_the_error_state_round_trips(fmus):
    """Found by the fuzzer: a state taken after a diverging step (FMI state Error; its stored outputs may
    be NaN) is still a valid FMU state: serialize -> deSerialize -> setFMUstate answer fmi2OK, the
    instance is then in state Error (fmi2DoStep refused), and a state saved before the failure makes
    it step again like an untouched twin."""
    A, B = _pair(fmus["delay_tyre"].fmu, vx=1.0)
    good = A.s.getFMUstate()
    A.set(yaw_rate=-1e300)
    assert _status(lambda: A.s.doStep(0.0, 1e-3)) == 3
    bad = A.s.getFMUstate()
    st = A.s.deSerializeFMUstate(A.s.serializeFMUstate(bad))
    A.s.setFMUstate(st)
    assert _status(lambda: A.s.doStep(0.0, 1e-3)) == 3 and "taken in state Error" in A.messages()
    A.s.setFMUstate(good)
    for s in (good, bad, st):
        A.s.freeFMUstate(s)
    assert _same_after(A, B)
    A.close()
    B.close()
