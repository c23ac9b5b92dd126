"""The pythonfmu slave behind every shimmy-fmu FMU (numpy only; bundled under a unique name).

The slave script that :func:`shimmy_fmu.fmu_build.build_fmu` writes into an FMU is a few lines:
a class ``class <Name>(Fmi2Slave):`` (pythonfmu's loader finds the class by that exact pattern)
whose methods are the functions of this module.  Everything the FMU is — its variables, value
references, units, bounds, descriptions, start values, model structure — comes from
``spec.json`` next to this module, written at build time from the model declaration.

What this module adds to a plain pythonfmu slave (see the project's notes on pythonfmu and fmpy):

* :func:`slave_to_xml` writes the complete modelDescription: UnitDefinitions, a unit and bounds
  on every Real, descriptions and start values, DefaultExperiment, LogCategories, Outputs with
  honest ``dependencies`` and complete InitialUnknowns;
* all hidden state (engine: integrator, mode, time, inputs; memory where there is one) is
  saved and restored by :func:`slave_get_fmu_state` / :func:`slave_set_fmu_state`, copying on
  both sides; serialisation writes plain data in the versioned format of
  ``fmu_build/c/STATE_FORMAT.md`` (:mod:`.fmu_state`; never pickle), and a state that does not fit
  (garbage, truncated, another FMU or build) is refused with fmi2Error, the instance unchanged;
* every exception is caught and logged with its traceback, and none leaves a callback: pythonfmu
  0.7.0 turns an escaping exception into ``fmi2Fatal`` and then crashes the host in
  ``fmi2FreeInstance`` (measured);
* **statuses**: pythonfmu 0.7.0 cannot return ``fmi2Error`` (a refused ``do_step`` is
  ``fmi2Discard``).  Every refusal here records the status it means (:func:`_refuse`: 3 = error)
  and the FMI status shim that builds with a C compiler put in front of pythonfmu's wrapper
  (:mod:`shimmy_fmu.fmu_build.shim`) reads it after ``fmi2ExitInitializationMode`` and after a
  ``fmi2Discard``, through ``fmi2GetInteger`` of the reserved value reference
  ``spec["status_vr"]`` (answered by :func:`slave_get_integer`, then cleared), and returns
  ``fmi2Error``.  So: bad parameters give, at ``fmi2ExitInitializationMode``, a logged message
  naming parameter, value and bounds and ``fmi2Error``, and every later ``fmi2DoStep`` is refused
  with ``fmi2Error`` (repeating the reason); a step with a NaN/inf input (the shim already refuses
  such a ``fmi2SetReal``; this guard serves builds without the shim) or at the wrong time or with a
  non-positive size is refused with ``fmi2Error``, the internal state left at the start of the
  step; a step that fails inside the model (singular surface, chattering, step-size underflow) is
  refused with ``fmi2Error``, its traceback logged, and the instance refuses further steps until a
  saved state is restored with ``fmi2SetFMUstate`` (FMI 2.0 allows exactly that after an error).
  Without the shim (no C compiler at build time) the same refusals reach the host as
  ``fmi2Discard`` (pythonfmu also reports Terminated).
"""

from __future__ import annotations

import json
import math
import os
import threading
import traceback
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu.enums import Fmi2Status
from pythonfmu.fmi2slave import Fmi2Slave

from . import cfunctions
from . import fmu_state
from .fmu_engine import EngineError, OdeEngine, check_parameter

# the FMI 2.0 co-simulation states (``sg_state`` of fmu_build/c/fmi2_guard.h); the slave keeps its
# own, saved with every FMU state, so that the status shim learns the state a restored FMU state
# was taken in (it asks through fmi2GetInteger of spec["status_vr"] + 1)
PHASE_INSTANTIATED, PHASE_INIT_MODE, PHASE_STEP_COMPLETE, PHASE_STEP_FAILED, PHASE_TERMINATED, PHASE_ERROR = range(6)
#: status codes of the status channel: 3 = fmi2Error, state unchanged; 5 = fmi2Error, the instance is
#: now in the Error state (a failed initialisation or step)
STATUS_ERROR, STATUS_ERROR_STATE = 3, 5
# a refusal found while deserialising (a static method, no instance): reported at the shim's next
# question on this thread
_PENDING = threading.local()

_HERE = os.path.dirname(os.path.abspath(__file__))
_SPEC: dict | None = None
_FUNCS: dict | None = None

LOG_CATEGORIES = {
    "logStatusWarning": "Log messages with fmi2Warning status.",
    "logStatusDiscard": "Log messages with fmi2Discard status.",
    "logStatusError": "Log messages with fmi2Error status (bad parameters, bad inputs, failed steps, tracebacks).",
    "logStatusFatal": "Log messages with fmi2Fatal status.",
    "logEvents": "Mode switches (rolling/sliding, adhesion/saturation) with their times.",
    "logAll": "Log all messages.",
}


def spec() -> dict:
    """The build-time specification of this FMU (read once per process)."""
    global _SPEC
    if _SPEC is None:
        with open(os.path.join(_HERE, "spec.json"), encoding="utf-8") as fh:
            _SPEC = json.load(fh)
    return _SPEC


def library():
    """The FMU's compiled library (one handle per build and process, kept across re-instantiations:
    the host may unload pythonfmu's binary and delete the extraction directory between instances)."""
    import sys

    sp = spec()
    reg = sys.__dict__.setdefault("_shimmy_fmu_libraries", {})
    lib = reg.get(sp["build_tag"])
    if lib is None:
        lib = reg[sp["build_tag"]] = cfunctions.load_library(os.path.join(_HERE, sp["library"]))
    return lib


def functions() -> dict:
    """The compiled (or, in the no-compiler fallback, deserialised) functions: new wrapper objects per
    call (each FMU instance owns its evaluation buffers), the library loaded once per process."""
    global _FUNCS
    sp = spec()
    funcs = {}
    if sp.get("library"):
        lib = library()
        for name, f in sp["functions"].items():
            funcs[name] = cfunctions.CFunction(lib, f["symbol"], f["in"], f["out"])
    else:
        if _FUNCS is None:
            with open(os.path.join(_HERE, "functions.json"), encoding="utf-8") as fh:
                _FUNCS = json.load(fh)
        for name, f in sp["functions"].items():
            funcs[name] = cfunctions.SerializedFunction(_FUNCS[name], f["out"])
    return funcs


def make_engine(sp: dict, funcs: dict):
    """The engine for this FMU's kind (ODE models; the delay tyre adds its memory)."""
    if sp["engine"] == "ode" and sp.get("stepper") == "c":
        from .fmu_cstep import CStepEngine  # bundled only with stepper="c" builds
        return CStepEngine(sp, funcs, library())
    if sp["engine"] == "ode":
        return OdeEngine(sp, funcs)
    if sp["engine"] == "rolling-sliding":
        from .fmu_contact import RollingSlidingEngine
        return RollingSlidingEngine(sp, funcs)
    if sp["engine"] == "delay-towed":
        from .fmu_delay import DelayTowedEngine  # bundled only with delay-tyre FMUs
        return DelayTowedEngine(sp, funcs)
    if sp["engine"] == "delay-tyre":
        from .fmu_delay import DelayTyreEngine
        return DelayTyreEngine(sp, funcs)
    if sp["engine"] == "string-tyre":
        from .fmu_string_tyre import StringTyreEngine  # bundled only with string-tyre tyre FMUs
        return StringTyreEngine(sp, funcs)
    if sp["engine"] == "string-towed":
        from .fmu_string import StringTowedEngine  # bundled only with string-tyre FMUs
        return StringTowedEngine(sp, funcs)
    raise EngineError(f"unknown engine '{sp['engine']}' in spec.json")


# ---------------------------------------------------------------------------------------------
# slave methods (assigned in the generated script's class body)
# ---------------------------------------------------------------------------------------------
def slave_init(self, **kwargs) -> None:
    """Cheap and free of side effects (pythonfmu instantiates the class at build time too)."""
    Fmi2Slave.__init__(self, **kwargs)
    sp = spec()
    self.modelName = sp["model_identifier"]
    self.description = sp["description"]
    self.author = "shimmy-fmu"
    self.version = sp.get("version", "")
    self.log_categories = dict(LOG_CATEGORIES)
    self._vars = sp["variables"]
    self._val = [v.get("start") for v in self._vars]
    self._by_role: dict = {}
    for v in self._vars:
        self._by_role.setdefault(v["role"], []).append(v)
    self._t0, self._t_stop, self._tol = 0.0, None, None
    self._engine = None
    self._broken = False
    self._in_cache = None   # (u, p_in, bad) of the current input values
    self._in_new = True     # inputs set since the engine last took them
    self._init_error = None
    self._initialized = False
    self._out_dirty = True
    self._inputs = [(v["vr"], v["target"][0] == "u", int(v["target"][1]) if v["target"][0] == "u" else v["target"][1],
                     v["name"]) for v in self._by_role.get("input", [])]
    self._u_default = [float(x) for x in sp["u_default"]]
    self._mode_vrs = [v["vr"] for v in self._by_role.get("mode_code", [])]
    self._mode_codes = dict(sp["mode_codes"])
    self._ports_vr = [v["vr"] for v in self._by_role.get("output", [])]
    self._ports_bool = [v["type"] == "Boolean" for v in self._by_role.get("output", [])]
    self._status = 0                        # status meant by the last refusal (0 ok, 2 discard, 3/5 error)
    self._status_vr = sp.get("status_vr")   # where the status shim asks for it (not in the modelDescription)
    self._phase_vr = None if self._status_vr is None else self._status_vr + 1   # and for the FMI state
    self._phase = PHASE_INSTANTIATED


def slave_del(self) -> None:
    """On fmi2FreeInstance: forget the slave script's module (``sys.modules``), so that a later
    instantiation — possibly from a new extraction directory after the host unloaded the binary —
    runs it afresh.  The bundled package is kept: the script imports it afresh only when its directory
    is gone (re-importing it at every instantiation kept every copy alive, ~350 kB per cycle; with it
    kept an instantiate/free cycle costs a few hundred bytes, tests/test_fmu_standard.py)."""
    try:
        import sys

        mod = spec().get("slave_module")
        if mod in sys.modules:
            del sys.modules[mod]
    except Exception:
        pass


def slave_setup_experiment(self, start_time, stop_time=None, tolerance=None) -> None:
    try:
        self._t0 = float(start_time or 0.0)
        self._t_stop = None if stop_time is None else float(stop_time)
        self._tol = tolerance
    except Exception:
        _log(self, f"fmi2SetupExperiment: bad arguments:\n{traceback.format_exc()}")


def slave_enter_initialization_mode(self) -> None:
    self._phase = PHASE_INIT_MODE


def _log(self, msg: str, status=Fmi2Status.error, category: str = "logStatusError") -> None:
    try:
        self.log(msg, status, category)
    except Exception:  # logging must never be the reason an FMU fails
        pass


def _refuse(self, msg: str, status: int = STATUS_ERROR) -> bool:
    """Log ``msg`` with status error, record fmi2Error as the meant status (for the status shim;
    ``STATUS_ERROR_STATE``: the instance is now in the FMI Error state) and return False
    (pythonfmu: fmi2Discard)."""
    _log(self, msg)
    self._status = status
    if status == STATUS_ERROR_STATE:
        self._phase = PHASE_ERROR
    return False


def _inputs_from_values(self):
    """(u vector, {parameter: value}, first non-finite input or None) of the current input values,
    recomputed only after an input was set."""
    if self._in_cache is None:
        self._in_cache = _read_inputs(self)
    return self._in_cache


def _read_inputs(self):
    u = list(self._u_default)
    p_in = {}
    bad = None
    vals = self._val
    for vr, is_u, where, name in self._inputs:
        val = float(vals[vr])
        if val - val != 0.0 and bad is None:   # NaN or inf
            bad = (name, val)
        if is_u:
            u[where] = val
        else:
            p_in[where] = val
    return np.array(u, dtype=float), p_in, bad


def _configured_engine(self, log_problems: bool):
    """A configured engine from the current parameter, initial-state and input values."""
    sp = spec()
    problems = []
    params, init = {}, {}
    for v in self._vars:
        if v["causality"] != "parameter":
            continue
        val = float(self._val[v["vr"]])
        msg = check_parameter(v["name"], val, v.get("check_min"), v.get("check_max"),
                              v.get("min_inclusive", True), v.get("max_inclusive", True))
        if msg:
            problems.append(msg + f" (model {sp['model']}): set a value inside the bounds")
        if v["role"] == "param":
            params[v["name"]] = val
        elif v["role"] == "init":
            init[v["state"]] = val
    u, p_in, bad = _inputs_from_values(self)
    if bad is not None:
        problems.append(f"input '{bad[0]}' = {bad[1]!r} is not finite; inputs must be finite numbers")
    for k, val in p_in.items():
        lim = sp["input_limits"].get(k)
        if lim:
            msg = check_parameter(k, val, lim[0], lim[1], lim[2], lim[3])
            if msg:
                problems.append(msg.replace("parameter", "input", 1))
    if problems:
        if log_problems:
            for m in problems:
                _log(self, m)
        raise ValueError(f"{sp['model_identifier']}: invalid start values: " + "; ".join(problems))
    rtol = params.pop("rtol", sp["rtol"])
    atol = params.pop("atol", sp["atol"])
    eng = make_engine(sp, functions())
    eng.configure(params, init, u, p_in, self._t0, self._t_stop, rtol, atol)
    return eng


def slave_exit_initialization_mode(self) -> None:
    # Never raise: pythonfmu 0.7.0 turns an exception into fmi2Fatal and then crashes the host in
    # fmi2FreeInstance (its error path releases the Python instance twice).  A failed
    # initialisation is logged with status error and every later fmi2DoStep is refused.
    self._initialized = True
    self._in_cache, self._in_new = None, True
    self._status = 0
    try:
        self._engine = _configured_engine(self, True)
        self._init_error = None
        self._out_dirty = True
        self._phase = PHASE_STEP_COMPLETE
        _check_outputs(self, "fmi2ExitInitializationMode")
    except Exception as exc:
        self._engine = None
        self._init_error = str(exc)
        _refuse(self, f"fmi2ExitInitializationMode: the FMU cannot be initialised: {exc}\n"
                      f"{traceback.format_exc()}Every fmi2DoStep will be refused; fix the start values "
                      f"and instantiate again (or restore an FMU state saved before initialisation).",
                STATUS_ERROR_STATE)


def slave_do_step(self, current_time: float, step_size: float) -> bool:
    eng = self._engine
    if eng is None:
        if self._init_error:
            return _refuse(self, f"fmi2DoStep refused: initialisation failed: {self._init_error}")
        return _refuse(self, "fmi2DoStep called before fmi2ExitInitializationMode")
    if self._broken:
        return _refuse(self, f"fmi2DoStep at t={current_time!r} refused: an earlier step failed and left the FMU "
                             f"in an undefined state; restore a saved state (fmi2SetFMUstate) or free the instance")
    try:
        if not math.isfinite(current_time):
            return _refuse(self, f"fmi2DoStep: communication point {current_time!r} must be a finite number; the "
                                 f"FMU stays at t={eng.t!r}")
        if not (math.isfinite(step_size) and step_size > 0):
            return _refuse(self, f"fmi2DoStep: communication step size {step_size!r} must be a finite number > 0")
        if abs(current_time - eng.t) > 1e-12 * max(1.0, abs(eng.t)):
            return _refuse(self, f"fmi2DoStep at t={current_time!r}, but the FMU is at t={eng.t!r}; restore the FMU "
                                 f"state of that time first (fmi2SetFMUstate)")
        t_end = step_end(current_time, step_size, self._t_stop)
        if t_end is None:
            return _refuse(self, f"fmi2DoStep from t={current_time!r} with h={step_size!r} ends at "
                                 f"{current_time + step_size!r}, past stopTime = {self._t_stop!r} of "
                                 f"fmi2SetupExperiment (a step may end at most "
                                 f"{stop_tolerance(self._t_stop, step_size)!r} past it); the FMU stays at t={eng.t!r}")
        if self._in_new:
            u, p_in, bad = _inputs_from_values(self)
            if bad is not None:
                return _refuse(self, f"fmi2DoStep at t={current_time:g}: input '{bad[0]}' = {bad[1]!r} is not "
                                     f"finite; the step is refused and the FMU stays at t={eng.t:g} (set a finite "
                                     f"value to continue)")
            lims = spec()["input_limits"]
            for k, val in p_in.items():
                lim = lims.get(k)
                if lim:
                    msg = check_parameter(k, val, lim[0], lim[1], lim[2], lim[3])
                    if msg:
                        return _refuse(self, f"fmi2DoStep at t={current_time:g}: "
                                       + msg.replace("parameter", "input", 1) + "; the step is refused")
            eng.set_inputs(u, p_in)
            self._in_new = False
        n_ev = eng.n_events
        eng.advance(t_end)
        if eng.n_events != n_ev:
            for (te, name, a, b) in eng.event_log[-min(eng.n_events - n_ev, len(eng.event_log)):]:
                _log(self, f"t={te:.12g}: event '{name}': mode {a} -> {b}", Fmi2Status.ok, "logEvents")
        _check_outputs(self, f"fmi2DoStep from t={current_time!r} with h={step_size!r}")
        return True
    except Exception as exc:
        # Saving the state before every step would double the cost of a step; instead a failed step
        # leaves the instance marked (the FMI Error state): further steps are refused until a saved
        # state is restored.
        self._broken = True
        return _refuse(self, f"fmi2DoStep from t={current_time!r} with h={step_size!r} failed: {exc}\n"
                             f"{traceback.format_exc()}Restore a saved FMU state (fmi2SetFMUstate) to continue.",
                       STATUS_ERROR_STATE)


def stop_tolerance(t_stop: float, h: float) -> float:
    """How far past stopTime a step may end and still be the step to stopTime (fmu_build/c/fmi2_guard.h
    sg_stop_tolerance, the same formula in both runtimes): a relative 1e-9 of the larger of |stopTime|
    and h, at most h/2."""
    return min(1e-9 * max(abs(t_stop), h), 0.5 * h)


def step_end(t: float, h: float, t_stop: float | None) -> float | None:
    """The end of the step from ``t`` of size ``h``: ``t + h``, or stopTime when ``t + h`` is within
    :func:`stop_tolerance` past it (a host that sums ``t += h`` ends a few ulps past stopTime), or None
    when the step ends further past stopTime (refused: FMI 2.0.4 sec. 4.2.1)."""
    e = t + h
    if t_stop is None or e <= t_stop:
        return e
    if e - t_stop <= stop_tolerance(t_stop, h):
        return float(t_stop)
    return None


def _check_outputs(self, where: str) -> None:
    """Compute the outputs now and raise EngineError naming the first non-finite one (no output is
    NaN or infinite after fmi2OK: the model diverged, e.g. a parameter or input of extreme size)."""
    self._out_dirty = True
    _refresh_outputs(self)
    for v in self._by_role.get("output", []):
        val = self._val[v["vr"]]
        if isinstance(val, float) and not math.isfinite(val):
            self._out_dirty = True
            raise EngineError(f"{where}: output '{v['name']}' = {val!r} is not finite: the model diverged (check "
                              f"parameters and inputs of extreme size)")


def slave_terminate(self) -> None:
    self._phase = PHASE_TERMINATED


def slave_get_string(self, vrs):
    """No String variables (the status shim answers fmi2GetString itself; this serves builds without it)."""
    if len(vrs):
        _log(self, f"value references {list(vrs)!r} are not String variables (this FMU has none)")
    return ["" for _ in vrs]


def slave_set_string(self, vrs, values):
    """No String variables: values are ignored with a message (see :func:`slave_get_string`)."""
    if len(vrs):
        _log(self, f"value references {list(vrs)!r} are not String variables (this FMU has none); ignored")


def _refresh_outputs(self) -> None:
    if not self._out_dirty:
        return
    eng = self._engine
    if eng is None:
        # before fmi2ExitInitializationMode (initialization mode, InitialUnknowns): the outputs of
        # the start values, from a provisional engine; zeros if the start values are not admissible
        try:
            eng = _configured_engine(self, False)
        except Exception:
            for vr, is_bool in zip(self._ports_vr, self._ports_bool):
                self._val[vr] = False if is_bool else 0.0
            for v in self._by_role.get("mode_code", []):
                self._val[v["vr"]] = 0
            return
    u, p_in, bad = _inputs_from_values(self)
    if bad is None:
        vals = eng.outputs(u, p_in)
        vals = vals.tolist() if hasattr(vals, "tolist") else [float(z) for z in vals]
        store = self._val
        for vr, val, is_bool in zip(self._ports_vr, vals, self._ports_bool):
            store[vr] = (val > 0.5) if is_bool else val
    for vr in self._mode_vrs:
        self._val[vr] = int(self._mode_codes[eng.mode])
    self._out_dirty = self._engine is None


def _get(self, vrs, conv):
    """Never raises (an exception here would be fmi2Fatal in the host): failures are logged and
    give NaN (Real) or 0/false.  A value reference that is not a variable (< 0: pythonfmu passes
    one >= 2**31 as a negative int, which would index from the end; or >= the number of variables)
    is logged as nonexistent and gives NaN/0/false too.  (With the status shim such a call never
    gets here: the shim answers it with fmi2Error.)"""
    try:
        _refresh_outputs(self)
    except Exception:
        _log(self, f"computing outputs failed:\n{traceback.format_exc()}")
    out = []
    n = len(self._val)
    for vr in vrs:
        try:
            if not 0 <= vr < n:
                _log(self, f"value reference {vr % 2**32 if vr < 0 else vr} does not exist (this FMU's value "
                           f"references are 0..{n - 1}); read as {'NaN' if conv is float else conv(0)!r}")
                out.append(math.nan if conv is float else conv(0))
                continue
            val = self._val[vr]
            out.append(conv(val) if val is not None else (math.nan if conv is float else conv(0)))
        except Exception:
            _log(self, f"value reference {vr!r} cannot be read as {conv.__name__}")
            out.append(math.nan if conv is float else conv(0))
    return out


def slave_get_real(self, vrs):
    return _get(self, vrs, float)


def slave_get_integer(self, vrs):
    svr = self._status_vr
    if svr is None or (svr not in vrs and self._phase_vr not in vrs):
        return _get(self, vrs, int)
    if len(vrs) == 1 and vrs[0] == self._phase_vr:
        return [int(self._phase)]   # the status shim's question after fmi2SetFMUstate
    # the status shim's question: the status meant by the last refusal, then cleared
    try:
        st, self._status = self._status, 0
        pending = getattr(_PENDING, "error", None)
        if pending:
            _PENDING.error = None
            _log(self, f"fmi2DeSerializeFMUstate refused: {pending}; no FMU state was made and the instance is "
                       f"unchanged")
            st = STATUS_ERROR
        if len(vrs) == 1:
            return [st]
        rest = iter(_get(self, [vr for vr in vrs if vr != svr], int))
        return [st if vr == svr else next(rest) for vr in vrs]
    except Exception:
        _log(self, f"fmi2GetInteger failed:\n{traceback.format_exc()}")
        return [0 for _ in vrs]


def slave_get_boolean(self, vrs):
    return _get(self, vrs, bool)


def _set(self, vrs, values, conv):
    """Never raises (see :func:`_get`): bad value references and values are logged and ignored."""
    try:
        _set_values(self, vrs, values, conv)
    except Exception:
        _log(self, f"setting values failed:\n{traceback.format_exc()}")


def _set_values(self, vrs, values, conv):
    for vr, val in zip(vrs, values):
        try:
            if vr < 0:
                raise IndexError(vr)
            v = self._vars[vr]
        except Exception:
            _log(self, f"value reference {vr!r} does not exist; ignored")
            continue
        # (with the status shim such a set never gets here: fmi2_guard.h refuses it with fmi2Error)
        if v["causality"] == "parameter" and self._initialized:
            _refuse(self, f"parameter '{v['name']}' cannot be changed after initialisation (variability fixed); "
                          f"the value {val!r} is ignored")
            continue
        if v["causality"] not in ("parameter", "input"):
            _refuse(self, f"variable '{v['name']}' (causality {v['causality']}) cannot be set; ignored")
            continue
        self._val[vr] = conv(val)
        self._out_dirty = True
        if v["causality"] == "input":
            self._in_cache = None
            self._in_new = True


def slave_set_real(self, vrs, values):
    _set(self, vrs, values, float)


def slave_set_integer(self, vrs, values):
    if self._phase_vr is not None and len(vrs) == 1 and vrs[0] == self._phase_vr:
        # the status shim: the instance entered the FMI Error state (an fmi2Error it answered itself);
        # saved with every FMU state, so that a state taken now restores to Error in both runtimes
        try:
            if int(values[0]) == PHASE_ERROR:
                self._phase = PHASE_ERROR
        except Exception:
            pass
        return
    _set(self, vrs, values, int)


def slave_set_boolean(self, vrs, values):
    _set(self, vrs, values, bool)


def slave_get_fmu_state(self):
    try:
        return _get_state(self)
    except Exception:
        _log(self, f"fmi2GetFMUstate failed:\n{traceback.format_exc()}")
        self._status = STATUS_ERROR
        return None


_STATE_KEYS = ("build_tag", "values", "phase", "initialized", "broken", "init_error", "engine", "t0", "t_stop",
               "tol")


def _get_state(self):
    return {"build_tag": spec()["build_tag"], "values": list(self._val), "phase": int(self._phase),
            "initialized": self._initialized, "broken": self._broken, "init_error": self._init_error,
            "engine": None if self._engine is None else self._engine.get_state(),
            "t0": self._t0, "t_stop": self._t_stop, "tol": self._tol}


class _Deserialized(dict):
    """A state read from bytes (checked in full before it is restored)."""


def _check_state(self, state) -> None:
    """Raise ValueError naming what is wrong with ``state``; nothing of the instance is touched.  A
    state taken by this build's fmi2GetFMUstate is checked for its identity only; one read from bytes
    in full (types, sizes, finite values)."""
    if state is None:
        raise ValueError("no FMU state (the saved state could not be taken)")
    if isinstance(state, dict) and "_invalid" in state:
        raise ValueError(f"the FMU state was refused at fmi2DeSerializeFMUstate: {state['_invalid']}")
    if not isinstance(state, dict) or set(state) != set(_STATE_KEYS):
        raise ValueError(f"the FMU state is not a state of this FMU (keys {sorted(state) if isinstance(state, dict) else type(state).__name__})")
    if state["build_tag"] != spec()["build_tag"]:
        raise ValueError(f"the FMU state belongs to build {state['build_tag']!r}, not to this FMU's build "
                         f"{spec()['build_tag']!r} (a state of another FMU or build)")
    if not isinstance(state, _Deserialized):
        return
    vals = state["values"]
    if not isinstance(vals, list) or len(vals) != len(self._vars):
        raise ValueError(f"the FMU state holds {len(vals) if isinstance(vals, list) else '?'} variable values, this "
                         f"FMU has {len(self._vars)}")
    if not isinstance(state["phase"], int) or state["phase"] not in range(6):
        raise ValueError(f"the FMU state's phase {state['phase']!r} is not an FMI state code 0..5")
    # a state taken in the Error state (after a diverging step) may hold what diverged; it cannot be
    # stepped from, so only its structure is checked.  Outputs are recomputed after a restore.
    need_finite = state["phase"] != PHASE_ERROR
    for v, val in zip(self._vars, vals):
        ok = {"Real": (float, int, type(None)), "Integer": (int, type(None)), "Boolean": (bool, type(None))}[v["type"]]
        if not isinstance(val, ok) or (v["type"] != "Boolean" and isinstance(val, bool)) or (
                need_finite and v["causality"] != "output" and isinstance(val, float) and not math.isfinite(val)):
            raise ValueError(f"the FMU state's value of '{v['name']}' is {val!r}, not a finite {v['type']}")
    for k in ("t0",):
        if not isinstance(state[k], float) or not math.isfinite(state[k]):
            raise ValueError(f"the FMU state's {k} = {state[k]!r} is not a finite number")
    for k in ("t_stop", "tol"):
        if state[k] is not None and (not isinstance(state[k], float) or math.isnan(state[k])):
            raise ValueError(f"the FMU state's {k} = {state[k]!r} is not a number")
    eng_state = state["engine"]
    if eng_state is not None:
        if not isinstance(eng_state, dict):
            raise ValueError("the FMU state's engine part is not a record")
        if need_finite and fmu_state.has_nan(eng_state):
            raise ValueError("the FMU state's engine part holds NaN")


def _restored_engine(self, eng_state):
    """The instance's engine (a new one if it has none) set to ``eng_state``; on failure the engine is
    set back to what it was and ValueError is raised."""
    if eng_state is None:
        return None
    eng = self._engine
    saved = None
    if eng is None:
        eng = make_engine(spec(), functions())
    else:
        saved = eng.get_state()
    try:
        eng.set_state(eng_state)
        if math.isnan(float(eng.t)):
            raise ValueError(f"time {eng.t!r} is not a number")
    except Exception as exc:
        if saved is not None:
            eng.set_state(saved)
        raise ValueError(f"the FMU state's engine part does not fit this FMU ({type(exc).__name__}: {exc})") from None
    return eng


def slave_set_fmu_state(self, state) -> None:
    """Restore ``state`` (checked in full first: a state that does not fit is refused with fmi2Error
    and the instance is left exactly as it was)."""
    try:
        _check_state(self, state)
        eng = _restored_engine(self, state["engine"])
    except Exception as exc:
        _refuse(self, f"fmi2SetFMUstate refused: {exc}; the instance is unchanged")
        return
    try:
        self._val = list(state["values"])
        self._t0, self._t_stop, self._tol = state["t0"], state["t_stop"], state["tol"]
        self._engine = eng
        self._initialized = bool(state["initialized"])
        self._phase = int(state["phase"])
        self._broken = bool(state["broken"])
        self._init_error = state["init_error"]
        self._in_cache, self._in_new = None, True
        self._out_dirty = True
    except Exception:
        self._broken = True
        _refuse(self, f"fmi2SetFMUstate failed (the FMU refuses steps until a valid state is set):\n"
                      f"{traceback.format_exc()}", STATUS_ERROR_STATE)


def state_to_bytes(state) -> bytes:
    """The serialised form of a state of :func:`slave_get_fmu_state`: the versioned header of
    fmu_build/c/STATE_FORMAT.md and a plain-data payload (:mod:`.fmu_state`); never pickle."""
    sp = spec()
    try:
        payload = fmu_state.encode(state)
    except Exception as exc:   # never raise into pythonfmu (fmi2Fatal)
        payload = fmu_state.encode({"_invalid": f"the state could not be serialised: {exc}"})
    return fmu_state.pack_header(sp["model_identifier"], fmu_state.build_tag(sp["guid"]), payload) + payload


def state_from_bytes(data: bytes):
    """A state from :func:`state_to_bytes` bytes.  Bytes that are not a state of this FMU and build
    (checked: header fields, length, checksum, payload syntax) give a marker that
    :func:`slave_set_fmu_state` refuses, and the refusal is reported to the status shim, which
    answers fmi2DeSerializeFMUstate with fmi2Error.  Nothing in the bytes is ever executed."""
    sp = spec()
    _PENDING.error = None
    try:
        payload = fmu_state.unpack(data, sp["model_identifier"], fmu_state.build_tag(sp["guid"]))
        state = fmu_state.decode(payload)
        if not isinstance(state, dict):
            raise fmu_state.StateFormatError("serialized FMU state: the payload is not a record")
        return _Deserialized(state)
    except Exception as exc:
        _PENDING.error = str(exc)
        return {"_invalid": str(exc)}


# ---------------------------------------------------------------------------------------------
# modelDescription.xml
# ---------------------------------------------------------------------------------------------
def _num(x: float) -> str:
    return repr(float(x))


def slave_to_xml(self, model_options=None) -> Element:
    """The complete modelDescription (the builder calls this at build time)."""
    return model_description(spec())


def model_description(sp: dict) -> Element:
    """The complete modelDescription of the FMU of spec ``sp`` (the pythonfmu FMU's, and the native
    runtime's: shimmy_fmu.fmu_build.native_build sets needsExecutionTool and adds SourceFiles)."""
    import datetime

    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": sp["model_identifier"], "guid": "{" + sp["guid"] + "}",
        "description": sp["description"], "author": "shimmy-fmu", "version": sp.get("version", ""),
        "generationTool": sp["generation_tool"],
        "generationDateAndTime": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    opts = {"modelIdentifier": sp["model_identifier"], "needsExecutionTool": "true",
            "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false", "canNotUseMemoryManagementFunctions": "true",
            "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true"}
    SubElement(root, "CoSimulation", opts)
    units = SubElement(root, "UnitDefinitions")
    for u in sp["units"]:
        ue = SubElement(units, "Unit", {"name": u["name"]})
        if u.get("base"):
            SubElement(ue, "BaseUnit", {k: str(v) for k, v in u["base"].items()})
    cats = SubElement(root, "LogCategories")
    for name, desc in LOG_CATEGORIES.items():
        SubElement(cats, "Category", {"name": name, "description": desc})
    de = sp["default_experiment"]
    SubElement(root, "DefaultExperiment", {k: _num(v) for k, v in de.items()})
    mv = SubElement(root, "ModelVariables")
    for v in sp["variables"]:
        attrs = {"name": v["name"], "valueReference": str(v["vr"]), "description": v["description"],
                 "causality": v["causality"], "variability": v["variability"]}
        if v.get("initial"):
            attrs["initial"] = v["initial"]
        sv = SubElement(mv, "ScalarVariable", attrs)
        t = {}
        if v["type"] == "Real":
            t["unit"] = v["unit"]
            if v.get("min") is not None:
                t["min"] = _num(v["min"])
            if v.get("max") is not None:
                t["max"] = _num(v["max"])
            if v.get("nominal") is not None:
                t["nominal"] = _num(v["nominal"])
            if v.get("start") is not None:
                t["start"] = _num(v["start"])
        elif v["type"] == "Integer":
            if v.get("min") is not None:
                t["min"] = str(int(v["min"]))
            if v.get("max") is not None:
                t["max"] = str(int(v["max"]))
            if v.get("start") is not None:
                t["start"] = str(int(v["start"]))
        elif v["type"] == "Boolean":
            if v.get("start") is not None:
                t["start"] = "true" if v["start"] else "false"
        SubElement(sv, v["type"], t)
    ms = SubElement(root, "ModelStructure")
    outs = [v for v in sp["variables"] if v["causality"] == "output"]
    index = {v["name"]: v["vr"] + 1 for v in sp["variables"]}
    if outs:
        oe = SubElement(ms, "Outputs")
        for v in outs:
            deps = " ".join(str(index[d]) for d in v.get("dependencies", []))
            SubElement(oe, "Unknown", {"index": str(v["vr"] + 1), "dependencies": deps})
        ie = SubElement(ms, "InitialUnknowns")
        for v in outs:  # every output is initial="calculated": it depends on the parameters and inputs
            SubElement(ie, "Unknown", {"index": str(v["vr"] + 1)})
    return root
