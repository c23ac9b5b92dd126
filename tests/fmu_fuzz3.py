"""The FMI 3.0 co-simulation state table, entry by entry, and a fuzzer of the FMI 3.0 CS call sequence
(issue 19 item 5); the random cases of one FMU per process, like tests/fmu_fuzz.py (FMI 2.0).

``python fmu_fuzz3.py CASE_JSON`` with kind ``cases`` runs seeded random cases one after another (each a
fresh instance) against one FMI 3.0 CS FMU with fmpy's FMU3Slave and prints one JSON line ``FUZZ {...}``:
the counts of problems (``wrong_status``, ``nan_after_ok``, ``lost_state``, ``fatal``) with the first
details, the number of calls, the slowest call.  Crashes and hangs are counted by the parent
(tests/test_fmu_fuzz3.py).  The table check (:func:`check_table`) runs in the parent's process.

Where the expected statuses come from: the FMI 3.0 specification text (modelica/fmi-standard, files
``docs/2_3_common_states.adoc`` at commit ae70e9e84ffefd0d9e484ef444a7f9262eed6ba1 and
``docs/4_2_co-simulation_api.adoc`` at commit 00360f355241f30c252135d8243187bf128322c3), written down in
:data:`ALLOWED` below with the section of every entry, never from fmu_build/native/fmi3_native.c.  The
capability flags of the modelDescription (read, and checked by :func:`capabilities`) decide the
optional functions: a function the FMU declares it does not provide must not be called, and our FMUs
answer such a call with fmi3Error (the entries marked ``flag``).

The states of a co-simulation FMU instantiated with ``eventModeUsed = fmi3False`` (sec. 2.3.1 and 4.2.1):
Instantiated, InitializationMode, StepMode, Terminated; EventMode, ConfigurationMode,
ReconfigurationMode, IntermediateUpdateMode cannot be entered (no event mode, no structural parameters,
no intermediate update).  Sec. 2.3.1 (Super State: FMU State Setable): "If any function called in super
state FMUStateSetable returns fmi3Error, the FMU enters state Terminated" -- so the state after an
fmi3Error is Terminated (our FMUs call it "Error" in their messages; it must answer as Terminated).
Every FMI 3 answer is certain (no fmi3Discard from fmi3DoStep, no pending status), so the oracle knows
the state; it still keeps a set, as tests/fmu_fuzz.py, for the restored FMU states.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import random
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from fmu_fuzz import PICKLE, Case  # noqa: E402  (the generic bookkeeping: call, problem, expect, values)

I, N, S, T = "Instantiated", "InitializationMode", "StepMode", "Terminated"
ALL = {I, N, S, T}
NEVER: set = set()

#: The FMI 3.0 state table for co-simulation without event mode: function -> the states in which the
#: standard allows the call (for the FMUs' capabilities, see the notes).  Section numbers are those of the
#: rendered FMI 3.0 document: 2.3 = docs/2_3_common_states.adoc, 4.2 = docs/4_2_co-simulation_api.adoc.
ALLOWED = {
    # 2.3.1 FMU State Setable, "Allowed Function Calls": fmi3SetDebugLogging, fmi3Reset, fmi3FreeInstance
    # and the six FMU-state functions, in every state of the super state (that is, every state here)
    "setDebugLogging": ALL, "reset": ALL,
    "getFMUState": ALL, "setFMUState": ALL, "freeFMUState": ALL, "serializedFMUStateSize": ALL,
    "serializeFMUState": ALL, "deserializeFMUState": ALL,
    # 2.3.2 Instantiated: fmi3EnterInitializationMode ("Changes state to InitializationMode")
    "enterInitializationMode": {I},
    # 2.3.3 Initialization Mode: fmi3ExitInitializationMode (eventModeUsed = fmi3False: to StepMode)
    "exitInitializationMode": {N},
    # 2.3.4 Super State Initialized (entered by fmi3ExitInitializationMode: StepMode here):
    # fmi3Terminate ("Changes state to Terminated"); not in Instantiated, InitializationMode, Terminated
    "terminate": {S},
    # 4.2.1 Step Mode: fmi3DoStep (the only state that lists it)
    "doStep": {S},
    # fmi3Get{VariableType}: 2.3.3 Initialization Mode, 4.2.1 Step Mode ("returns values for all variables"),
    # 2.3.10 Terminated.  Instantiated: its table of equations lists "Get variable start values as defined
    # in modelDescription.xml | fmi3Get{VariableType}" but its "Allowed Function Calls" do not list
    # fmi3Get{VariableType}: ambiguous, in AMBIGUOUS (either answer accepted)
    "get": {N, S, T},
    # fmi3Set{VariableType}: 2.3.2 Instantiated (variability != constant, initial exact or approx),
    # 2.3.3 Initialization Mode (initial exact; inputs), 4.2.1 Step Mode (inputs, tunable parameters);
    # Terminated lists no set.  Per variable: set_allowed
    "set": {I, N, S},
    # 2.3.5 Event Mode is the only state listing fmi3UpdateDiscreteStates, fmi3EvaluateDiscreteStates and
    # fmi3EnterStepMode ("change from EventMode into StepMode in Co-Simulation"); Event Mode cannot be
    # entered (4.2.1 fmi3EnterEventMode: "must not be called, if fmi3InstantiateCoSimulation signaled
    # eventModeUsed = fmi3False, which can be forced by the FMU with hasEventMode = false")
    "enterEventMode": NEVER, "enterStepMode": NEVER, "updateDiscreteStates": NEVER,
    "evaluateDiscreteStates": NEVER,
    # 2.3.2 / 2.3.6 Configuration Mode: "fmi3EnterConfigurationMode must not be called if the FMU contains
    # no structural parameter"; fmi3ExitConfigurationMode only in (Re)ConfigurationMode (never entered)
    "enterConfigurationMode": NEVER, "exitConfigurationMode": NEVER,
    # flag: 4.2.1 Step Mode and 2.3.10 Terminated list fmi3GetOutputDerivatives, but the FMU declares
    # maxOutputDerivativeOrder = 0 (no derivative order it can provide)
    "getOutputDerivatives": NEVER,
    # flag: allowed by state in InitializationMode, StepMode, Terminated (2.3.3, 4.2.1, 2.3.10), but
    # providesDirectionalDerivatives = false / providesAdjointDerivatives = false
    "getDirectionalDerivative": NEVER, "getAdjointDerivative": NEVER,
    # flag: 4.2.1 Step Mode lists them; providesPerElementDependencies = false
    "getNumberOfVariableDependencies": NEVER, "getVariableDependencies": NEVER,
    # Model Exchange only: 2.3.2 "This function can only be called in Model Exchange"
    # (fmi3GetNumberOfContinuousStates/EventIndicators), 2.3.5 / 2.3.10 "Not allowed in Co-Simulation and
    # Scheduled Execution" (fmi3GetContinuousStates, ...Derivatives, ...EventIndicators, ...Nominals...);
    # fmi3EnterContinuousTimeMode "in Model Exchange"; fmi3SetTime, fmi3SetContinuousStates and
    # fmi3CompletedIntegratorStep belong to the Model Exchange states (sec. 3.2) only
    "getNumberOfContinuousStates": NEVER, "getNumberOfEventIndicators": NEVER, "getContinuousStates": NEVER,
    "getContinuousStateDerivatives": NEVER, "getEventIndicators": NEVER, "getNominalsOfContinuousStates": NEVER,
    "enterContinuousTimeMode": NEVER, "setTime": NEVER, "setContinuousStates": NEVER,
    "completedIntegratorStep": NEVER,
    # clocks (2.3.5 Event Mode, 2.3.3): the FMU has no Clock variable, so any value reference is invalid
    "getClock": NEVER, "setClock": NEVER, "getIntervalDecimal": NEVER, "getShiftDecimal": NEVER,
    "setIntervalDecimal": NEVER,
    # the variable types the FMU has no variable of (a value reference of another type is invalid)
    "getFloat32": NEVER, "setFloat32": NEVER, "getInt64": NEVER, "setUInt8": NEVER, "getString": NEVER,
}
#: cells the standard's text leaves open: (function, state) -> why; any answer is accepted there
AMBIGUOUS = {("get", I): "2.3.2 Instantiated: 'Get variable start values' in the table of equations, "
                         "not in its 'Allowed Function Calls'"}


def set_allowed(v, state: str) -> bool:
    """May variable ``v`` (fmpy ModelVariable) be set in ``state`` (the variable rules of sec. 2.3.2,
    2.3.3, 4.2.1 quoted at ALLOWED["set"])?  Inputs count as settable in Instantiated and
    InitializationMode: 2.3.3 lists "Set continuous-time and discrete-time inputs u(t_start)", and an
    input has a start value that initialisation takes (initial exact by default for an input in FMI 3.0)."""
    if v.variability == "constant" or v.causality in ("output", "calculatedParameter", "independent", "local"):
        return False
    initial = v.initial or ("exact" if v.causality in ("parameter", "input") else None)
    if state == I:
        return initial in ("exact", "approx")
    if state == N:
        return initial == "exact" or v.causality == "input"
    if state == S:
        return v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")
    return False


def capabilities(fmu_dir: str) -> dict:
    """The capability flags the table's ``flag`` entries rely on, read from the extracted FMU's
    modelDescription.xml (the attribute defaults of the FMI 3.0 schema where absent), and what the FMU
    has of structural parameters, clocks and Model Exchange."""
    from xml.etree.ElementTree import parse

    root = parse(os.path.join(fmu_dir, "modelDescription.xml")).getroot()
    cs = root.find("CoSimulation").attrib
    flag = lambda k: cs.get(k, "false") == "true"  # noqa: E731
    mv = root.find("ModelVariables")
    return {**{k: flag(k) for k in ("hasEventMode", "providesDirectionalDerivatives", "providesAdjointDerivatives",
                                    "providesPerElementDependencies", "canGetAndSetFMUState", "canSerializeFMUState",
                                    "providesIntermediateUpdate", "providesEvaluateDiscreteStates")},
            "maxOutputDerivativeOrder": int(cs.get("maxOutputDerivativeOrder", "0")),
            "structuralParameters": [v.get("name") for v in mv if v.get("causality") == "structuralParameter"],
            "clocks": [v.get("name") for v in mv if v.tag == "Clock"],
            "modelExchange": root.find("ModelExchange") is not None,
            "scheduledExecution": root.find("ScheduledExecution") is not None}


#: the capabilities the NEVER entries marked ``flag`` (and the "no such variable" ones) assume
CAPABILITIES = {"hasEventMode": False, "providesDirectionalDerivatives": False, "providesAdjointDerivatives": False,
                "providesPerElementDependencies": False, "canGetAndSetFMUState": True, "canSerializeFMUState": True,
                "providesIntermediateUpdate": False, "providesEvaluateDiscreteStates": False,
                "maxOutputDerivativeOrder": 0, "structuralParameters": [], "clocks": [], "modelExchange": False,
                "scheduledExecution": False}


class Slave:
    """One loaded FMI 3.0 CS FMU (fmpy FMU3Slave), instantiated again and again without reloading the
    library, with a logMessage callback collecting (status, message)."""

    def __init__(self, path: str):
        from fmpy import extract, read_model_description
        from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

        self.md = read_model_description(path)
        self.dir = extract(path)
        self.s = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="fuzz3")
        self.log: list = []
        self.cb = fmi3LogMessageCallback(lambda env, st, cat, msg: self.log.append((st, (msg or b"").decode())))

    def new(self):
        if getattr(self.s, "component", None):
            self.s.fmi3FreeInstance(self.s.component)
        self.log.clear()
        self.s.instantiate(loggingOn=True, logMessage=self.cb)
        return self.s

    def free(self):
        if getattr(self.s, "component", None):
            self.s.fmi3FreeInstance(self.s.component)
            self.s.component = None
        self.s.freeLibrary()


# -- the table, entry by entry ------------------------------------------------------------------------
def _fmi3(s, name, *args):
    """Call fmi3<name> through fmpy's ctypes binding (raises FMICallException above fmi3Warning)."""
    return getattr(s, "fmi3" + name)(s.component, *args)


def _calls(md):
    """function -> callable(slave) making one call with valid arguments (a value reference of the
    right type where one exists), for every function of ALLOWED, and the set calls per variable."""
    from fmpy.fmi3 import fmi3Boolean, fmi3Float64, fmi3Int32, fmi3ValueReference

    vars_ = list(md.modelVariables)
    f64 = [v for v in vars_ if v.type == "Float64"]
    some = f64[1].valueReference if len(f64) > 1 else f64[0].valueReference
    vr1 = (fmi3ValueReference * 1)(some)
    d1 = (fmi3Float64 * 1)()
    b = lambda: fmi3Boolean()  # noqa: E731
    sz = ctypes.c_size_t

    def state_roundtrip(what):
        def f(s):
            if what == "getFMUState":
                st = s.getFMUState()
                s._keep = st
                return
            st = s.getFMUState()   # allowed everywhere (2.3.1): the argument of the call under test
            if what == "setFMUState":
                s.setFMUState(st)
            elif what == "freeFMUState":
                s.freeFMUState(st)
            elif what == "serializedFMUStateSize":
                n = sz()
                s.fmi3SerializedFMUStateSize(s.component, st, ctypes.byref(n))
            elif what == "serializeFMUState":
                s.serializeFMUState(st)
            elif what == "deserializeFMUState":
                s.deserializeFMUState(s.serializeFMUState(st))
        return f

    c = {
        "setDebugLogging": lambda s: s.setDebugLogging(True, ["logAll"]),
        "reset": lambda s: s.reset(),
        "enterInitializationMode": lambda s: s.enterInitializationMode(startTime=0.0),
        "exitInitializationMode": lambda s: s.exitInitializationMode(),
        "terminate": lambda s: s.terminate(),
        "doStep": lambda s: s.doStep(s._t, 1e-3),   # at the FMU's time (_drive)
        "get": lambda s: s.getFloat64([v.valueReference for v in f64]),
        "enterEventMode": lambda s: s.enterEventMode(),
        "enterStepMode": lambda s: s.enterStepMode(),
        "updateDiscreteStates": lambda s: s.updateDiscreteStates(),
        "evaluateDiscreteStates": lambda s: _fmi3(s, "EvaluateDiscreteStates"),
        "enterConfigurationMode": lambda s: s.enterConfigurationMode(),
        "exitConfigurationMode": lambda s: s.exitConfigurationMode(),
        "getOutputDerivatives": lambda s: s.getOutputDerivatives([some], [1]),
        "getDirectionalDerivative": lambda s: _fmi3(s, "GetDirectionalDerivative", vr1, 1, vr1, 1,
                                                    (fmi3Float64 * 1)(1.0), 1, d1, 1),
        "getAdjointDerivative": lambda s: _fmi3(s, "GetAdjointDerivative", vr1, 1, vr1, 1,
                                                (fmi3Float64 * 1)(1.0), 1, d1, 1),
        "getNumberOfVariableDependencies": lambda s: _fmi3(s, "GetNumberOfVariableDependencies", some,
                                                                  ctypes.byref(sz())),
        "getVariableDependencies": lambda s: _fmi3(s, "GetVariableDependencies", some, None, None, None, None, 0),
        "getNumberOfContinuousStates": lambda s: _fmi3(s, "GetNumberOfContinuousStates", ctypes.byref(sz())),
        "getNumberOfEventIndicators": lambda s: _fmi3(s, "GetNumberOfEventIndicators", ctypes.byref(sz())),
        "getContinuousStates": lambda s: _fmi3(s, "GetContinuousStates", d1, 1),
        "getContinuousStateDerivatives": lambda s: _fmi3(s, "GetContinuousStateDerivatives", d1, 1),
        "getEventIndicators": lambda s: _fmi3(s, "GetEventIndicators", d1, 1),
        "getNominalsOfContinuousStates": lambda s: _fmi3(s, "GetNominalsOfContinuousStates", d1, 1),
        "enterContinuousTimeMode": lambda s: _fmi3(s, "EnterContinuousTimeMode"),
        "setTime": lambda s: _fmi3(s, "SetTime", fmi3Float64(0.0)),
        "setContinuousStates": lambda s: _fmi3(s, "SetContinuousStates", (fmi3Float64 * 1)(0.0), 1),
        "completedIntegratorStep": lambda s: _fmi3(s, "CompletedIntegratorStep", fmi3Boolean(True),
                                                   ctypes.byref(b()), ctypes.byref(b())),
        "getClock": lambda s: _fmi3(s, "GetClock", vr1, 1, (fmi3Boolean * 1)()),
        "setClock": lambda s: _fmi3(s, "SetClock", vr1, 1, (fmi3Boolean * 1)(True)),
        "getIntervalDecimal": lambda s: _fmi3(s, "GetIntervalDecimal", vr1, 1, d1, (fmi3Int32 * 1)()),
        "getShiftDecimal": lambda s: _fmi3(s, "GetShiftDecimal", vr1, 1, d1),
        "setIntervalDecimal": lambda s: _fmi3(s, "SetIntervalDecimal", vr1, 1, (fmi3Float64 * 1)(0.1)),
        "getFloat32": lambda s: s.getFloat32([some]),
        "setFloat32": lambda s: s.setFloat32([some], [0.0]),
        "getInt64": lambda s: s.getInt64([some]),
        "setUInt8": lambda s: s.setUInt8([some], [0]),
        "getString": lambda s: s.getString([some]),
    }
    for what in ("getFMUState", "setFMUState", "freeFMUState", "serializedFMUStateSize", "serializeFMUState",
                 "deserializeFMUState"):
        c[what] = state_roundtrip(what)
    return c


def _time_vr(md) -> int:
    return next(v.valueReference for v in md.modelVariables if v.causality == "independent")


def _set_call(v):
    """A set of ``v`` with its start value (or a valid value of its type)."""
    start = v.start
    if v.type == "Float64":
        val = float(start) if start not in (None, "") else 0.0
        return lambda s: s.setFloat64([v.valueReference], [val])
    if v.type == "Int32":
        val = int(start) if start not in (None, "") else 0
        return lambda s: s.setInt32([v.valueReference], [val])
    if v.type == "Boolean":
        val = str(start).lower() in ("true", "1") if start not in (None, "") else False
        return lambda s: s.setBoolean([v.valueReference], [val])
    return None


def _get_call(v):
    return {"Float64": lambda s: s.getFloat64([v.valueReference]), "Int32": lambda s: s.getInt32([v.valueReference]),
            "Boolean": lambda s: s.getBoolean([v.valueReference])}.get(v.type)


#: the states the table drives the FMU into: name -> (state per the standard, the calls that get there)
DRIVE = {
    "Instantiated": (I, []),
    "InitializationMode": (N, ["enter"]),
    "StepMode": (S, ["enter", "exit"]),
    "StepMode after doStep": (S, ["enter", "exit", "step"]),
    "Terminated": (T, ["enter", "exit", "step", "terminate"]),
    "Terminated by fmi3Error": (T, ["enter", "exit", "error"]),   # 2.3.1: fmi3Error -> Terminated
}


def _drive(s, steps):
    s._t = 0.0
    for op in steps:
        if op == "enter":
            s.enterInitializationMode(startTime=0.0)
        elif op == "exit":
            s.exitInitializationMode()
        elif op == "step":
            s.doStep(0.0, 1e-3)
            s._t = s.getFloat64([_time_vr(s._md)])[0]
        elif op == "terminate":
            s.terminate()
        elif op == "error":
            from fmpy.fmi1 import FMICallException
            try:
                s.enterInitializationMode(startTime=0.0)   # not allowed in StepMode (2.3.2): fmi3Error
            except FMICallException as e:
                assert e.status == 3
            else:
                raise AssertionError("fmi3EnterInitializationMode in StepMode was not refused")


def _readable(s, md):
    """Every Float64/Int32/Boolean value (where a get is allowed: it is in every state but Instantiated)."""
    out = []
    for v in md.modelVariables:
        g = _get_call(v)
        if g:
            out.append((v.name, list(g(s))))
    return out


def check_table(path: str) -> dict:
    """Every (function, state) cell of ALLOWED (and the set of every variable, by set_allowed) on a fresh
    instance driven into the state: the call with valid arguments must succeed (fmi3OK or fmi3Warning)
    where the standard allows it and be fmi3Error elsewhere, an fmi3Error logged with status fmi3Error
    (2.3.1 logMessage: "If a function does not return fmi3OK, it must provide the reason by calling
    logMessage at least once with this status") and changing no value, the FMU then in Terminated
    (2.3.1): gets allowed, fmi3DoStep refused, fmi3Reset back to Instantiated.  Returns
    {"cells", "problems", "table": {function: {state: "allowed"/"refused"/"either"}}}."""
    from fmpy.fmi1 import FMICallException

    sl = Slave(path)
    md = sl.md
    calls = _calls(md)
    for v in md.modelVariables:
        sc = _set_call(v)
        if sc:
            calls[f"set {v.name} ({v.causality}, {v.variability})"] = sc
    problems, table, cells = [], {}, 0
    starts = {v.valueReference: float(v.start) for v in md.modelVariables
              if v.type == "Float64" and v.causality in ("input", "parameter") and v.start not in (None, "")}
    tvr = _time_vr(md)

    def status(fn, s):
        try:
            fn(s)
        except FMICallException as e:
            return e.status
        return 0

    for fname, fn in calls.items():
        row = table.setdefault(fname, {})
        var = next((v for v in md.modelVariables if fname.startswith(f"set {v.name} (")), None)
        for label, (state, steps) in DRIVE.items():
            s = sl.new()
            s._state, s._md = state, md
            _drive(s, steps)
            if var is not None:
                allowed = set_allowed(var, state)
            else:
                allowed = state in ALLOWED[fname]
            either = (fname, state) in AMBIGUOUS
            row[label] = "either" if either else ("allowed" if allowed else "refused")
            # Instantiated: no get (AMBIGUOUS); the values to keep are the start values of the modelDescription
            before = _readable(s, md) if state != I else None
            n_log = len(sl.log)
            st = status(fn, s)
            cells += 1
            where = f"{fname} in {label}"
            if either:
                continue
            worse = [x for x in sl.log[n_log:] if x[0] > st]
            if worse:
                problems.append(f"{where}: returned {st} but logged {worse[:1]} (2.3.1 logMessage: the status "
                                f"must be <= the status returned)")
            if allowed and st > 1:
                problems.append(f"{where}: allowed by the standard, got status {st} ({sl.log[n_log:][-1:]})")
                continue
            if not allowed:
                if st != 3:
                    problems.append(f"{where}: not allowed, expected 3 (fmi3Error), got {st}")
                    continue
                if not any(x[0] == 3 for x in sl.log[n_log:]):
                    problems.append(f"{where}: fmi3Error without a logMessage of status fmi3Error")
                # now Terminated (2.3.1): get allowed and nothing changed; doStep refused; reset -> Instantiated
                if status(lambda s: s.getFloat64([tvr]), s) != 0:
                    problems.append(f"{where}: after the fmi3Error, fmi3GetFloat64 (allowed in Terminated) refused")
                elif before is not None and _readable(s, md) != before:
                    problems.append(f"{where}: the refused call changed values")
                elif before is None and [s.getFloat64([vr])[0] for vr in starts] != list(starts.values()):
                    problems.append(f"{where}: the refused call in Instantiated changed start values")
                if status(lambda s: s.doStep(0.0, 1e-3), s) != 3:
                    problems.append(f"{where}: after the fmi3Error, fmi3DoStep (not allowed in Terminated) accepted")
                if status(lambda s: s.reset(), s) != 0 or status(lambda s: s.enterInitializationMode(startTime=0.0),
                                                                   s) != 0:
                    problems.append(f"{where}: after the fmi3Error, fmi3Reset + fmi3EnterInitializationMode refused")
    sl.free()
    return {"cells": cells, "problems": problems, "table": table, "capabilities": capabilities(sl.dir)}


def check_instantiate(path: str) -> list:
    """2.3.1: fmi3InstantiateCoSimulation returns an instance (the modelDescription has <CoSimulation>),
    fmi3InstantiateModelExchange / fmi3InstantiateScheduledExecution may only be called with a
    <ModelExchange> / <ScheduledExecution> element: our FMUs, which have neither, return NULL and log
    why; ``eventModeUsed = fmi3True`` is refused with hasEventMode = false (2.3.1: "otherwise the FMU must
    raise an error"); a wrong instantiation token is refused (2.3.1: it "must be passed unchanged")."""
    from fmpy.fmi3 import (fmi3Boolean, fmi3ClockUpdateCallback, fmi3InstanceEnvironment, fmi3LockPreemptionCallback,
                           fmi3UnlockPreemptionCallback)

    sl = Slave(path)
    s = sl.s
    probs = []
    res = (os.path.join(sl.dir, "resources") + os.sep).encode()
    args = (b"x", sl.md.guid.encode(), res, fmi3Boolean(False), fmi3Boolean(True), fmi3InstanceEnvironment(), sl.cb)
    cap = capabilities(sl.dir)
    if not cap["modelExchange"] and s.fmi3InstantiateModelExchange(*args):
        probs.append("fmi3InstantiateModelExchange without <ModelExchange> gave an instance")
    if not cap["scheduledExecution"] and s.fmi3InstantiateScheduledExecution(
            *args, fmi3ClockUpdateCallback(), fmi3LockPreemptionCallback(), fmi3UnlockPreemptionCallback()):
        probs.append("fmi3InstantiateScheduledExecution without <ScheduledExecution> gave an instance")
    # 2.3.1 eventModeUsed: "The flag may only be fmi3True, if hasEventMode == true, otherwise the FMU must
    # raise an error" (no instance, the reason logged with fmi3Error)
    if not cap["hasEventMode"]:
        sl.log.clear()
        try:
            sl.s.instantiate(loggingOn=True, logMessage=sl.cb, eventModeUsed=True)
            probs.append("eventModeUsed = fmi3True with hasEventMode = false gave an instance")
            sl.s.fmi3FreeInstance(sl.s.component)
        except Exception:
            if not any(st == 3 and "eventModeUsed" in m for st, m in sl.log):
                probs.append(f"eventModeUsed = fmi3True refused without an fmi3Error message naming it: {sl.log}")
        sl.s.component = None
    sl.s.guid = "{00000000-0000-0000-0000-000000000000}"
    try:
        sl.s.instantiate(loggingOn=True, logMessage=sl.cb)
        probs.append("a wrong instantiationToken gave an instance")
    except Exception:
        pass
    sl.s.component = None
    sl.s.guid = sl.md.guid
    sl.new()
    if not sl.s.component:
        probs.append("fmi3InstantiateCoSimulation with <CoSimulation> gave no instance")
    sl.free()
    return probs


# -- the fuzzer ------------------------------------------------------------------------------------------
class Case3(Case):
    """One random FMI 3.0 CS case: the FMI 2 fuzzer's bookkeeping (tests/fmu_fuzz.py Case: call, problem,
    expect, value_for, bad_vr, do) with the FMI 3.0 table and calls."""

    def __init__(self, sl: Slave, seed: int):
        self.sl = sl
        self.rng = random.Random(seed)
        self.md = sl.md
        self.vars = [v for v in self.md.modelVariables if v.causality != "independent"]
        self.n = len(self.md.modelVariables)
        self.tvr = _time_vr(self.md)
        self.problems = {"wrong_status": [], "nan_after_ok": [], "lost_state": [], "fatal": []}
        self.calls = 0
        self.slowest = (0.0, "")
        self.states = {I}
        self.t = self.t0 = 0.0
        self.stop = None
        self.first_step = True         # the first fmi3DoStep must start at startTime (4.2.1)
        self.set_since_step = False    # 4.2.1: a get after a set in StepMode without fmi3DoStep: not allowed
        self.values = {}
        self.handles, self.blobs = [], []
        self.foreign = None
        self.outs = [v.valueReference for v in self.vars if v.causality == "output" and v.type == "Float64"]
        self.errored = False
        self.trace = []
        self.slave = None

    def call(self, what: str, fn):
        """Case.call, and 2.3.1 logMessage: "If a function does not return fmi3OK, it must provide the
        reason by calling logMessage at least once with this status" (checked for fmi3Error), and no
        message more severe than the status returned."""
        n_log = len(self.sl.log)
        st, res = super().call(what, fn)
        if st == 3 and not any(x[0] == 3 for x in self.sl.log[n_log:]):
            self.problem("wrong_status", f"{what}: fmi3Error without a logMessage of status fmi3Error")
        # 2.3.1 logMessage: "status must be less or equal to the status returned by the function that
        # called logMessage"
        worse = [x for x in self.sl.log[n_log:] if x[0] > st]
        if worse:
            self.problem("wrong_status", f"{what} returned {st} but logged {worse[:1]}")
        return st, res

    def do(self, op: str) -> None:
        """One operation; after an fmi3Error in it the instance is in Terminated (2.3.1)."""
        self.errored = False
        getattr(self, op)()
        if self.errored:
            self.states = {T}

    def outputs(self):
        if not self.states <= {N, S, T} or (self.set_since_step and S in self.states):
            return None
        st, y = self.call("getFloat64(outputs)", lambda: self.slave.getFloat64(self.outs))
        self.expect("getFloat64(outputs)", st, ALLOWED["get"], False)
        if st <= 1:
            if any(not math.isfinite(v) for v in y):
                self.problem("nan_after_ok", f"getFloat64(outputs) = {y} with status {st} at t={self.t}")
            return list(y)
        return None

    def snapshot(self):
        return (frozenset(self.states), self.t, self.outputs() if self.states == {S} else None, dict(self.values),
                self.t0, self.stop, self.first_step)

    def restore(self, snap, what):
        self.states, self.t, self.values, self.t0, self.stop, self.first_step = (
            set(snap[0]), snap[1], dict(snap[3]), snap[4], snap[5], snap[6])
        self.set_since_step = False
        if snap[2] is not None:
            y = self.outputs()
            if y is not None and y != snap[2]:
                self.problem("lost_state", f"{what}: outputs {y} after restoring, {snap[2]} when saved")

    # -- operations ---------------------------------------------------------------------------------
    def op_enter(self, sane: bool = False):
        t0 = 0.0 if sane else self.rng.choice([0.0, 0.0, 0.0, 0.5, math.nan, math.inf])
        stop = None if sane else self.rng.choice([None, None, None, 10.0, 0.5, -1.0, math.nan])
        what = f"enterInitializationMode(startTime={t0}, stopTime={stop})"
        st, _ = self.call(what, lambda: self.slave.enterInitializationMode(startTime=t0, stopTime=stop))
        # 2.3.2: startTime is the initial value of the independent variable, stopTime its final value: a
        # non-finite start or a stop before the start is no simulation interval (fmi3Error; the FMI 2
        # oracle's rule for fmi2SetupExperiment, whose arguments fmi3EnterInitializationMode took over)
        bad = not math.isfinite(t0) or (stop is not None and not stop >= t0)
        if not (self.states & ALLOWED["enterInitializationMode"]) or bad:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected 3, got {st}")
            return
        self.expect(what, st, ALLOWED["enterInitializationMode"], True)
        if st <= 1:
            self.states, self.t0, self.stop = {N}, t0, stop

    def op_exit(self):
        st, _ = self.call("exitInitializationMode", self.slave.exitInitializationMode)
        self.expect("exitInitializationMode", st, ALLOWED["exitInitializationMode"], False)
        if st <= 1 and self.states & {N}:
            self.states, self.t, self.first_step, self.set_since_step = {S}, self.t0, True, False

    def op_terminate(self):
        st, _ = self.call("terminate", self.slave.terminate)
        self.expect("terminate", st, ALLOWED["terminate"], True)
        if st <= 1:
            self.states = {T}

    def op_reset(self):
        st, _ = self.call("reset", self.slave.reset)
        self.expect("reset", st, ALLOWED["reset"], True)
        if st <= 1:
            self.states, self.t, self.t0, self.values, self.stop = {I}, 0.0, 0.0, {}, None

    def op_restart(self):
        """fmi3Reset and a normal start (most of the random cases' calls then come in StepMode)."""
        self.op_reset()
        if self.states == {I}:
            self.op_enter(sane=True)
            if self.states == {N}:
                self.op_exit()

    def op_never(self):
        """A call the table never allows here (event mode, configuration mode, ME, clocks, derivatives,
        types without variables): fmi3Error, logged, the outputs unchanged."""
        name = self.rng.choice([k for k, v in ALLOWED.items() if not v])
        before = self.outputs()
        st, _ = self.call(name, lambda: self._calls[name](self.slave))
        if st != 3:
            self.problem("wrong_status", f"{name} in {sorted(self.states)}: expected 3 (never allowed), got {st}")
        self.states = {T}
        after = self.outputs()
        if before is not None and after != before:
            self.problem("lost_state", f"{name} (refused) changed the outputs {before} -> {after}")

    def op_set_debug(self):
        cats = self.rng.choice([[], ["logAll"], ["logStatusError"]])
        st, _ = self.call("setDebugLogging", lambda: self.slave.setDebugLogging(True, cats))
        self.expect("setDebugLogging", st, ALLOWED["setDebugLogging"], True)

    def op_set(self):
        kind = self.rng.choice(["Float64", "Float64", "Float64", "Int32", "Boolean"])
        if self.rng.random() < 0.1:
            vr, v = self.rng.choice([self.n, self.n + 7, 0xFFFFFFFF, 0x7FFFFFF0]), None
        elif self.rng.random() < 0.05:
            vr, v = self.tvr, None            # the independent variable: never set (set_allowed)
        else:
            v = self.rng.choice(self.vars)
            vr = v.valueReference
        val = self.value_for(v) if (v is not None and kind == "Float64") else self.rng.choice([0, 1, -5, 10**6])
        fn = {"Float64": lambda: self.slave.setFloat64([vr], [float(val)]),
              "Int32": lambda: self.slave.setInt32([vr], [int(val) if math.isfinite(val) else 0]),
              "Boolean": lambda: self.slave.setBoolean([vr], [bool(val)])}[kind]
        what = f"set{kind}({v.name if v else vr}={val!r})"
        st, _ = self.call(what, fn)
        valid = v is not None and v.type == kind
        legal = {s for s in self.states if s in ALLOWED["set"] and v is not None and set_allowed(v, s)}
        if not valid or not legal:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected 3, got {st}")
            return
        finite = kind != "Float64" or math.isfinite(val)
        # the standard requires no answer to a non-finite or out-of-bounds value (either is accepted; NaN
        # must then not come back with fmi3OK); a valid value in the bounds where allowed: success
        if legal == self.states and st > 1 and finite and self._in_bounds(v, val):
            self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected success, got {st}")
        if st <= 1:
            self.states = legal
            if S in legal:
                self.set_since_step = True
            if v.causality == "parameter":
                self.values[vr] = val

    def op_get(self):
        kind = self.rng.choice(["Float64", "Float64", "Int32", "Boolean"])
        r = self.rng.random()
        if r < 0.12:
            vr, v = self.rng.choice([self.n, self.n + 7, 0xFFFFFFFF]), None
        elif r < 0.2:
            vr, v = self.tvr, "time"
        else:
            v = self.rng.choice(self.vars)
            vr = v.valueReference
        fn = {"Float64": lambda: self.slave.getFloat64([vr]), "Int32": lambda: self.slave.getInt32([vr]),
              "Boolean": lambda: self.slave.getBoolean([vr])}[kind]
        name = v if v == "time" else (v.name if v else vr)
        what = f"get{kind}({name})"
        st, res = self.call(what, fn)
        vtype = "Float64" if v == "time" else (v.type if v is not None else None)
        if vtype != kind:
            if st != 3:
                self.problem("wrong_status", f"{what}: invalid value reference or type, expected 3, got {st}")
            return
        if self.states & {I}:
            return   # AMBIGUOUS: ("get", Instantiated)
        causality = "independent" if v == "time" else v.causality
        self.expect(what, st, ALLOWED["get"], causality != "output" and not self.set_since_step)
        if st <= 1 and kind == "Float64" and not math.isfinite(res[0]):
            self.problem("nan_after_ok", f"{what} = {res[0]} with status {st}")
        if st <= 1 and v == "time" and self.states == {S} and res[0] != self.t:
            self.problem("lost_state", f"getFloat64(time) = {res[0]}, the oracle's time is {self.t}")

    def op_step(self):
        h = self.rng.choice([1e-3, 1e-3, 1e-3, 1e-4, 0.05, 1.0, 0.0, -1e-3, math.nan, math.inf, 1e300, 1e-300])
        t = self.rng.choice([self.t] * 8 + [math.nan, math.inf, self.t + 1.0])
        what = f"doStep(t={t!r}, h={h!r})"
        st, res = self.call(what, lambda: self.slave.doStep(t, h))
        # 4.2.1: communicationStepSize "must be > 0.0"; "At the first call of fmi3DoStep,
        # currentCommunicationPoint must be equal to the argument startTime"; 2.3.2: "If the environment
        # tries to compute past stopTime, the FMU has to return fmi3Error" (a step may end within the
        # documented tolerance past it: a relative 1e-9 of max(|stopTime|, h), at most h/2, README)
        valid = math.isfinite(t) and math.isfinite(h) and h > 0 and math.isfinite(t + h)
        if valid and self.first_step:
            valid = t == self.t0
        if valid and self.stop is not None:
            valid = t + h - self.stop <= min(1e-9 * max(abs(self.stop), h), 0.5 * h)
        if not (self.states & ALLOWED["doStep"]) or not valid:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)} at t={self.t}: expected 3, got {st}")
            return
        # a later step whose currentCommunicationPoint differs from the FMU's time: 4.2.1 says the
        # argument is there "to handle a potential mismatch", no status required (either accepted)
        if st <= 1:
            ev, term, early, last = res
            # 4.2.1: eventHandlingNeeded "must not be signalled" with eventModeUsed = fmi3False;
            # earlyReturn "only allowed if earlyReturnAllowed = fmi3True" (we pass false)
            if ev or early:
                self.problem("wrong_status", f"{what}: eventHandlingNeeded={ev}, earlyReturn={early} with "
                                             f"eventModeUsed = earlyReturnAllowed = fmi3False")
            if not math.isfinite(last):
                self.problem("nan_after_ok", f"{what}: lastSuccessfulTime = {last} with status {st}")
            self.t = last
            self.states, self.first_step, self.set_since_step = {S}, False, False

    def op_get_state(self):
        snap = self.snapshot()
        st, s = self.call("getFMUState", self.slave.getFMUState)
        self.expect("getFMUState", st, ALLOWED["getFMUState"], True)
        if st <= 1:
            self.handles.append((s, snap))

    def op_deserialize(self):
        r = self.rng.random()
        if self.blobs and r < 0.4:
            blob, snap = self.rng.choice(self.blobs)
            st, s = self.call("deserializeFMUState(own)", lambda: self.slave.deserializeFMUState(blob))
            self.expect("deserializeFMUState(own)", st, ALLOWED["deserializeFMUState"], True)
            if st > 1:
                return
            st2, again = self.call("serializeFMUState(round trip)", lambda: bytes(self.slave.serializeFMUState(s)))
            if st2 <= 1 and again != blob:
                self.problem("lost_state", "serialize(deserialize(b)) != b")
            self.handles.append((s, snap))
            return
        base = self.rng.choice(self.blobs)[0] if self.blobs else b""
        kind = self.rng.choice(["empty", "garbage", "pickle", "truncated", "flip", "extended", "foreign"])
        blob = {"empty": b"", "garbage": bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 400))),
                "pickle": PICKLE, "truncated": base[: len(base) // 2] if base else b"\0" * 5,
                "flip": (base[:-3] + bytes([base[-3] ^ 0x10]) + base[-2:]) if len(base) > 3 else b"x",
                "extended": base + b"\0" if base else b"SHIMMYS1", "foreign": self.foreign or PICKLE}[kind]
        if kind == "empty":
            blob = b"\0"    # fmpy's create_string_buffer needs one byte; a 1-byte state is as invalid
        before = self.outputs()
        st, s = self.call(f"deserializeFMUState({kind})", lambda: self.slave.deserializeFMUState(blob))
        # bytes that are no serialized FMU state of this FMU (2.1, fmi3DeserializeFMUState: "deserializes
        # the byte vector serializedState ... and constructs a copy of the FMU state"): no state can be
        # constructed, the call fails (fmi3Error), and changes nothing but the FMI state (Terminated)
        if st != 3:
            self.problem("wrong_status", f"deserializeFMUState({kind}) in {sorted(self.states)}: expected 3, got {st}")
            if st <= 1 and s is not None:
                self.slave.freeFMUState(s)
        self.states = {T} if st == 3 else self.states
        after = self.outputs()
        if before is not None and after != before:
            self.problem("lost_state", f"deserializeFMUState({kind}) changed the outputs {before} -> {after}")
        if os.path.exists("/tmp/shimmy_fuzz_pwned"):
            self.problem("wrong_status", "deserializeFMUState(pickle) ran code")

    def op_serialize(self):
        if not self.handles:
            return
        s, snap = self.rng.choice(self.handles)
        st, blob = self.call("serializeFMUState", lambda: bytes(self.slave.serializeFMUState(s)))
        self.expect("serializeFMUState", st, ALLOWED["serializeFMUState"], True)
        if st <= 1:
            self.blobs.append((blob, snap))

    def op_set_state(self):
        if not self.handles:
            return
        s, snap = self.rng.choice(self.handles)
        st, _ = self.call("setFMUState", lambda: self.slave.setFMUState(s))
        self.expect("setFMUState(own state)", st, ALLOWED["setFMUState"], True)
        if st <= 1:
            self.restore(snap, "setFMUState")

    def op_free_state(self):
        if not self.handles:
            return
        s, _ = self.handles.pop(self.rng.randrange(len(self.handles)))
        st, _ = self.call("freeFMUState", lambda: self.slave.freeFMUState(s))
        self.expect("freeFMUState", st, ALLOWED["freeFMUState"], True)

    OPS = [("op_enter", 3), ("op_exit", 3), ("op_terminate", 1), ("op_reset", 1), ("op_set", 12), ("op_get", 8),
           ("op_step", 20), ("op_get_state", 4), ("op_set_state", 4), ("op_free_state", 1), ("op_serialize", 3),
           ("op_deserialize", 5), ("op_never", 3), ("op_set_debug", 1)]

    def run_random(self, n_calls: int) -> None:
        self.slave = self.sl.new()
        self._calls = _calls(self.md)
        names = [o for o, _ in self.OPS]
        weights = [w for _, w in self.OPS]
        if self.rng.random() < 0.7:
            self.do("op_enter")
            if self.rng.random() < 0.7:
                self.do("op_exit")
        while self.calls < n_calls:
            op = self.rng.choices(names, weights)[0]
            if self.states == {T} and self.rng.random() < 0.6:
                op = self.rng.choice(["op_set_state", "op_set_state", "op_deserialize", "op_reset", "op_restart",
                                      "op_restart"])
            self.do(op)
        for s, _ in self.handles:
            self.call("freeFMUState", lambda s=s: self.slave.freeFMUState(s))


def _foreign_bytes(path: str) -> bytes:
    """A serialized state of another FMI 3.0 FMU (for the "foreign" case)."""
    sl = Slave(path)
    s = sl.new()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    st = s.getFMUState()
    blob = bytes(s.serializeFMUState(st))
    s.freeFMUState(st)
    sl.free()
    return blob


def run_cases(path: str, cases: list, calls: int) -> dict:
    """The random cases of one FMU one after another in this process, each a fresh instance."""
    counts = {"wrong_status": 0, "nan_after_ok": 0, "lost_state": 0, "fatal": 0}
    details, n_calls, slowest = {}, 0, (0.0, "")
    sl = Slave(path)
    for k in cases:
        c = Case3(sl, k["seed"])
        if k.get("foreign"):
            c.foreign = _foreign_bytes(k["foreign"])
        c.run_random(calls)
        for kind, v in c.problems.items():
            counts[kind] += len(v)
            if v:
                details.setdefault(kind, []).extend(f"seed {k['seed']}: {x}" for x in v[:3])
        n_calls += c.calls
        slowest = max(slowest, c.slowest, key=lambda x: x[0])
    sl.free()
    return {"counts": counts, "details": details, "calls": n_calls, "slowest_s": round(slowest[0], 4),
            "slowest_call": slowest[1]}


def main(argv: list) -> int:
    case = json.loads(argv[1])
    if case["kind"] == "cases":
        print("FUZZ " + json.dumps(run_cases(case["fmu"], case["cases"], case.get("calls", 80))), flush=True)
    elif case["kind"] == "table":
        print("FUZZ " + json.dumps({"table": check_table(case["fmu"]), "instantiate": check_instantiate(case["fmu"])}),
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
