"""A fuzzer of the FMI 2.0 co-simulation call sequence (issue 13 sec. 4); one case, or the random cases
of one FMU, per process.

``python fmu_fuzz.py CASE_JSON`` runs one case (or kind ``cases``: a list of seeds, one after another, each
a fresh instance) against one FMU with fmpy's low-level API and prints
one JSON line: the counts of problems (``wrong_status``, ``nan_after_ok``, ``lost_state``,
``fatal``) with the first few details, the number of calls, the slowest call.  A crash (the process
dies) and a hang (it does not finish within the parent's timeout) are counted by the parent
(tests/test_fmu_fuzz.py), which also starts every case in its own process.

The expected statuses come from an oracle written here from the FMI 2.0.4 standard, independently of
the FMUs' own guard (fmu_build/c/fmi2_guard.h): the state table of sec. 4.2.4, the set rules of its
footnotes and of sec. 2.2.7 (causality, variability, initial), the variable types and bounds of the
modelDescription (read by fmpy), and sec. 2.1.3 (an invalid argument is fmi2Error).  Because an FMU
may answer a legal call with fmi2Error (a diverging model, a parameter outside its bounds, an input
outside its limits), the oracle keeps the *set* of FMI states the FMU may be in and narrows it with
every answer; a call illegal in every possible state must be fmi2Error, a call legal in all of them
with valid arguments must succeed where the standard leaves the FMU no reason to fail (gets,
enterInitializationMode, terminate, reset, the FMU-state functions on the FMU's own states).

Case kinds: ``random`` (a seeded random sequence: calls out of order, NaN/inf/huge values, bad step
sizes and communication points, invalid value references, out-of-bounds and extreme in-bounds
parameters, garbage/truncated/altered/foreign serialized states and their round trips) and ``long``
(10^5 steps of 1 ms sampling the resident memory).
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

I, N, C, F, T, E = "Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated", "Error"
ALL = {I, N, C, F, T, E}
#: FMI 2.0.4 sec. 4.2.4: the states in which each call is allowed (no stepInProgress: synchronous doStep)
ALLOWED = {
    "setupExperiment": {I}, "enterInitializationMode": {I}, "exitInitializationMode": {N},
    "terminate": {C, F}, "reset": ALL, "get": {N, C, F, T, E}, "set": {I, N, C},
    "getFMUstate": ALL, "setFMUstate": ALL, "freeFMUstate": ALL, "serializeFMUstate": ALL,
    "deSerializeFMUstate": ALL, "doStep": {C},
}
PICKLE = b"cos\nsystem\n(S'touch /tmp/shimmy_fuzz_pwned'\ntR."


def set_allowed(v, state: str) -> bool:
    """FMI 2.0.4 sec. 4.2.4 footnotes / sec. 2.2.7: may variable ``v`` (fmpy ScalarVariable) be set in ``state``."""
    if v.variability == "constant" or v.causality in ("output", "calculatedParameter", "independent"):
        return False
    initial = v.initial or ("exact" if v.causality == "parameter" else None)
    if state == I:
        return v.causality == "input" or initial in ("exact", "approx")
    if state == N:
        return v.causality == "input" or initial == "exact"
    if state == C:
        return v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")
    return False


class Case:
    """One fuzz case: an FMU instance, the oracle's set of possible states, the problems found."""

    def __init__(self, path: str, seed: int):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.rng = random.Random(seed)
        self.md = read_model_description(path)
        self.vars = list(self.md.modelVariables)
        self.n = len(self.vars)
        self.dir = extract(path)
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="fuzz")
        self.problems: dict[str, list] = {"wrong_status": [], "nan_after_ok": [], "lost_state": [], "fatal": []}
        self.calls = 0
        self.slowest = (0.0, "")
        self.states: set[str] = {I}
        self.t = 0.0
        self.t0 = 0.0
        self.stop: float | None = None               # stopTime of fmi2SetupExperiment
        self.values: dict[int, float] = {}           # parameter values set (for the bounds rule at exit)
        self.handles: list = []                      # (fmpy state, snapshot)
        self.blobs: list = []                        # (bytes, snapshot)
        self.foreign: bytes | None = None
        self.outs = [v.valueReference for v in self.vars if v.causality == "output" and v.type == "Real"]
        self.errored = False                         # an fmi2Error in the current operation
        self.trace: list = []                        # (call, status, values read) for the cross-runtime check

    # -- bookkeeping ----------------------------------------------------------------------------
    def problem(self, kind: str, what: str) -> None:
        self.problems[kind].append(what)

    def call(self, what: str, fn):
        """(status, result) of one FMI call (fmpy raises for statuses above fmi2Warning)."""
        from fmpy.fmi1 import FMICallException

        self.calls += 1
        t = time.perf_counter()
        try:
            res, st = fn(), 0
        except FMICallException as e:
            res, st = None, e.status
        dt = time.perf_counter() - t
        if dt > self.slowest[0]:
            self.slowest = (dt, what)
        if st == 4:
            self.problem("fatal", what)
        if st == 3:
            self.errored = True       # FMI 2.0.4 sec. 2.1.3: the instance is now in state Error
        vals = None
        if st <= 1 and isinstance(res, (list, tuple)) and res and all(isinstance(x, (int, float)) for x in res):
            vals = [float(x) for x in res]
        self.trace.append((what, st, vals))
        return st, res

    def expect(self, what: str, st: int, allowed: set[str], must_succeed: bool) -> None:
        """Check status ``st`` of a call allowed in ``allowed`` against the possible states."""
        legal = self.states & allowed
        if not legal:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected 3 (not allowed), got {st}")
        elif legal == self.states and must_succeed and st > 1:
            self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected success, got {st}")

    def outputs(self):
        """The Real outputs now if the oracle is sure they can be read, else None; a non-finite value
        with fmi2OK is a problem."""
        if not self.states <= {N, C, T}:
            return None
        st, y = self.call("getReal(outputs)", lambda: self.slave.getReal(self.outs))
        # an output may fail (fmi2Error) where the model diverged; it must never be NaN with fmi2OK
        self.expect("getReal(outputs)", st, ALLOWED["get"], False)
        if st <= 1:
            if any(not math.isfinite(v) for v in y):
                self.problem("nan_after_ok", f"getReal(outputs) = {y} with status {st} at t={self.t}")
            return list(y)
        return None

    def snapshot(self):
        return (frozenset(self.states), self.t, self.outputs() if self.states == {C} else None, dict(self.values),
                self.t0, self.stop)

    def restore(self, snap, what: str) -> None:
        # an FMU state holds the variable values and the start time too
        self.states, self.t, self.values, self.t0, self.stop = set(snap[0]), snap[1], dict(snap[3]), snap[4], snap[5]
        if snap[2] is not None:
            y = self.outputs()
            if y is not None and y != snap[2]:
                self.problem("lost_state", f"{what}: outputs {y} after restoring, {snap[2]} when saved")

    # -- values ---------------------------------------------------------------------------------------
    def value_for(self, v):
        r = self.rng.random()
        lo = v.min if v.min is not None else None
        hi = v.max if v.max is not None else None
        start = float(v.start) if v.start not in (None, "") else 0.0
        choices = [start, start, math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -start, start * 1.5]
        if lo is not None:
            choices += [float(lo), float(lo) - 1.0, float(lo) + 1e-12 * max(1.0, abs(float(lo)))]
        if hi is not None:
            choices += [float(hi), float(hi) * 10 + 1.0]
        return self.rng.choice(choices) if r < 0.8 else self.rng.gauss(start, abs(start) + 1.0)

    def bad_vr(self) -> int:
        return self.rng.choice([self.n, self.n + 7, 0xFFFFFFFF, 0x7FFFFFF0, 0x7FFFFFF1])

    # -- operations -----------------------------------------------------------------------------------
    def op_setup(self):
        t0 = self.rng.choice([0.0, 0.0, 0.5, math.nan])
        stop = self.rng.choice([None, 10.0, -1.0])
        st, _ = self.call("setupExperiment", lambda: self.slave.setupExperiment(startTime=t0, stopTime=stop))
        bad = not math.isfinite(t0) or (stop is not None and stop < t0)
        legal = self.states & ALLOWED["setupExperiment"]
        if not legal or bad:
            if st != 3:
                self.problem("wrong_status", f"setupExperiment({t0}, {stop}) in {sorted(self.states)}: expected 3, "
                                             f"got {st}")
        else:
            self.expect("setupExperiment", st, ALLOWED["setupExperiment"], True)
            if st <= 1:
                self.t0, self.stop = t0, stop

    def op_enter(self):
        st, _ = self.call("enterInitializationMode", self.slave.enterInitializationMode)
        self.expect("enterInitializationMode", st, ALLOWED["enterInitializationMode"], True)
        if st <= 1:
            self.states = {N}

    def op_exit(self):
        st, _ = self.call("exitInitializationMode", self.slave.exitInitializationMode)
        self.expect("exitInitializationMode", st, ALLOWED["exitInitializationMode"], False)
        if self.states & {N}:
            out_of_bounds = [self.vars[vr].name for vr, val in self.values.items()
                             if not self._in_bounds(self.vars[vr], val)]
            if out_of_bounds and st <= 1 and self.states == {N}:
                self.problem("wrong_status", f"exitInitializationMode with {out_of_bounds} outside the bounds of the "
                                             f"modelDescription: expected 3, got {st}")
            if st <= 1:
                self.states, self.t = {C}, self.t0
            elif st == 3 and self.states == {N}:
                self.states = {E}
            elif st == 3:
                self.states = (self.states - {N}) | {E}

    @staticmethod
    def _in_bounds(v, val) -> bool:
        if v.min is not None and val < float(v.min):
            return False
        if v.max is not None and val > float(v.max):
            return False
        return True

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

    def op_set(self):
        kind = self.rng.choice(["Real", "Real", "Real", "Integer", "Boolean"])
        if self.rng.random() < 0.1:
            vr, v = self.bad_vr(), None
        else:
            v = self.rng.choice(self.vars)
            vr = v.valueReference
        val = self.value_for(v) if (v is not None and kind == "Real") else self.rng.choice([0, 1, -5, 10**6])
        fn = {"Real": lambda: self.slave.setReal([vr], [float(val)]),
              "Integer": lambda: self.slave.setInteger([vr], [int(val) if math.isfinite(val) else 0]),
              "Boolean": lambda: self.slave.setBoolean([vr], [bool(val)])}[kind]
        what = f"set{kind}({v.name if v else vr}={val!r})"
        st, _ = self.call(what, fn)
        valid = v is not None and v.type == kind and (kind != "Real" or math.isfinite(val))
        legal = {s for s in self.states if s in ALLOWED["set"] and v is not None and set_allowed(v, s)}
        if not valid or not legal:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected 3, got {st}")
            return
        if legal == self.states and st > 1 and self._in_bounds(v, val):
            self.problem("wrong_status", f"{what} in {sorted(self.states)}: expected success, got {st}")
        if st <= 1:
            self.states = legal
            if v.causality == "parameter":
                self.values[vr] = val

    def op_get(self):
        kind = self.rng.choice(["Real", "Real", "Integer", "Boolean"])
        if self.rng.random() < 0.15:
            vr, v = self.bad_vr(), None
        else:
            v = self.rng.choice(self.vars)
            vr = v.valueReference
        fn = {"Real": lambda: self.slave.getReal([vr]), "Integer": lambda: self.slave.getInteger([vr]),
              "Boolean": lambda: self.slave.getBoolean([vr])}[kind]
        what = f"get{kind}({v.name if v else vr})"
        st, res = self.call(what, fn)
        if v is None or v.type != kind:
            if st != 3:
                self.problem("wrong_status", f"{what}: invalid value reference or type, expected 3, got {st}")
            return
        self.expect(what, st, ALLOWED["get"], E not in self.states and v.causality != "output")
        if st <= 1 and kind == "Real" and not math.isfinite(res[0]):
            self.problem("nan_after_ok", f"{what} = {res[0]} with status {st}")

    def op_step(self):
        h = self.rng.choice([1e-3, 1e-3, 1e-3, 1e-4, 0.05, 1.0, 0.0, -1e-3, math.nan, math.inf, 1e300, 1e-300])
        t = self.rng.choice([self.t] * 8 + [math.nan, math.inf, self.t + 1.0])
        what = f"doStep(t={t!r}, h={h!r})"
        st, _ = self.call(what, lambda: self.slave.doStep(t, h))
        valid = math.isfinite(t) and math.isfinite(h) and h > 0 and t == self.t and math.isfinite(t + h)
        # FMI 2.0.4 sec. 4.2.1: computing past stopTime is fmi2Error; a step may end within the documented
        # tolerance past it (a relative 1e-9 of max(|stopTime|, h), at most h/2: README, FMUs)
        if valid and self.stop is not None:
            valid = t + h - self.stop <= min(1e-9 * max(abs(self.stop), h), 0.5 * h)
        legal = self.states & ALLOWED["doStep"]
        if not legal or not valid:
            if st != 3:
                self.problem("wrong_status", f"{what} in {sorted(self.states)} at t={self.t}: expected 3, got {st}")
            return                    # refused: nothing changed
        if st <= 1:
            # a step ending within the tolerance past stopTime ends at stopTime (fmi2_guard.h sg_step_end)
            self.t = t + h if self.stop is None or t + h <= self.stop else self.stop
            self.states = {C}
        elif st == 2:
            self.states = {F}

    def op_get_state(self):
        snap = self.snapshot()
        st, s = self.call("getFMUstate", self.slave.getFMUstate)
        self.expect("getFMUstate", st, ALLOWED["getFMUstate"], True)
        if st <= 1:
            self.handles.append((s, snap))

    def op_set_state(self):
        if not self.handles:
            return
        s, snap = self.rng.choice(self.handles)
        st, _ = self.call("setFMUstate", lambda: self.slave.setFMUstate(s))
        self.expect("setFMUstate(own state)", st, ALLOWED["setFMUstate"], True)
        if st <= 1:
            self.restore(snap, "setFMUstate")

    def op_free_state(self):
        if not self.handles:
            return
        i = self.rng.randrange(len(self.handles))
        s, _ = self.handles.pop(i)
        st, _ = self.call("freeFMUstate", lambda: self.slave.freeFMUstate(s))
        self.expect("freeFMUstate", st, ALLOWED["freeFMUstate"], True)

    def op_serialize(self):
        if not self.handles:
            return
        s, snap = self.rng.choice(self.handles)
        st, blob = self.call("serializeFMUstate", lambda: bytes(self.slave.serializeFMUstate(s)))
        self.expect("serializeFMUstate", st, ALLOWED["serializeFMUstate"], True)
        if st <= 1:
            self.blobs.append((blob, snap))

    def op_deserialize(self):
        good = [b for b in self.blobs]
        r = self.rng.random()
        if good and r < 0.4:
            blob, snap = self.rng.choice(good)
            st, s = self.call("deSerializeFMUstate(own)", lambda: self.slave.deSerializeFMUstate(blob))
            self.expect("deSerializeFMUstate(own)", st, ALLOWED["deSerializeFMUstate"], True)
            if st > 1:
                return
            # round trip bit exact: serialising the deserialised state gives the same bytes
            st2, again = self.call("serializeFMUstate(round trip)", lambda: bytes(self.slave.serializeFMUstate(s)))
            if st2 <= 1 and again != blob:
                self.problem("lost_state", "serialize(deSerialize(b)) != b")
            self.handles.append((s, snap))
            return
        base = self.rng.choice(good)[0] if good else b""
        kinds = ["empty", "garbage", "pickle", "truncated", "flip", "extended", "foreign"]
        kind = self.rng.choice(kinds)
        blob = {"empty": b"", "garbage": bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 400))),
                "pickle": PICKLE, "truncated": base[: len(base) // 2] if base else b"\0" * 5,
                "flip": (base[:-3] + bytes([base[-3] ^ 0x10]) + base[-2:]) if len(base) > 3 else b"x",
                "extended": base + b"\0" if base else b"SHIMMYS1", "foreign": self.foreign or PICKLE}[kind]
        before = self.outputs()
        st, s = self.call(f"deSerializeFMUstate({kind})", lambda: self.slave.deSerializeFMUstate(blob))
        if st != 3:
            self.problem("wrong_status", f"deSerializeFMUstate({kind}) in {sorted(self.states)}: expected 3, got {st}")
            if st <= 1 and s is not None:
                self.slave.freeFMUstate(s)
        after = self.outputs()
        if before is not None and after != before:
            self.problem("lost_state", f"deSerializeFMUstate({kind}) changed the outputs {before} -> {after}")
        if os.path.exists("/tmp/shimmy_fuzz_pwned"):
            self.problem("wrong_status", "deSerializeFMUstate(pickle) ran code")

    OPS = [("op_setup", 2), ("op_enter", 3), ("op_exit", 3), ("op_terminate", 1), ("op_reset", 1), ("op_set", 12),
           ("op_get", 8), ("op_step", 20), ("op_get_state", 4), ("op_set_state", 4), ("op_free_state", 1),
           ("op_serialize", 3), ("op_deserialize", 5)]

    def do(self, op: str) -> None:
        """One operation; after an fmi2Error in it the instance is in state Error (FMI 2.0.4 sec. 2.1.3
        and the state machine of sec. 4.2.4: every fmi2Error, also that of a refused call)."""
        self.errored = False
        getattr(self, op)()
        if self.errored:
            self.states = {E}

    def run_random(self, n_calls: int) -> None:
        self.slave.instantiate(loggingOn=os.environ.get("SHIMMY_FUZZ_LOG") == "1")   # 1: the FMU's messages
        names = [o for o, _ in self.OPS]
        weights = [w for _, w in self.OPS]
        # most cases get through initialisation to stepping: a normal start, then the random part
        if self.rng.random() < 0.7:
            self.do("op_setup") if self.rng.random() < 0.5 else None
            self.do("op_enter")
            if self.rng.random() < 0.7:
                self.do("op_exit")
        while self.calls < n_calls:
            op = self.rng.choices(names, weights)[0]
            if self.states == {E} and self.rng.random() < 0.6:
                # most calls are refused in state Error: go on from a saved state or a reset more often
                op = self.rng.choice(["op_set_state", "op_set_state", "op_deserialize", "op_reset"])
            self.do(op)
        for s, _ in self.handles:
            self.call("freeFMUstate", lambda s=s: self.slave.freeFMUstate(s))
        self.slave.freeInstance()

    def run_long(self, n_steps: int) -> dict:
        """``n_steps`` steps of 1 ms with default start values, resident memory sampled every tenth."""
        self.slave.instantiate(loggingOn=False)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()
        self.states = {C}
        rss = []
        t = 0.0
        for i in range(n_steps):
            if i % (n_steps // 10) == 0:
                rss.append(_rss_kib())
                self.outputs()
            st, _ = self.call("doStep", lambda: self.slave.doStep(t, 1e-3))
            if st > 1:
                self.problem("wrong_status", f"doStep {i} of the long run: status {st}")
                break
            t += 1e-3
            self.t = t
        rss.append(_rss_kib())
        self.outputs()
        self.slave.terminate()
        self.slave.freeInstance()
        return {"rss_kib": rss}


def _rss_kib() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return -1


def _foreign_bytes(path: str) -> bytes:
    """A serialized state of another FMU (for the "foreign" case)."""
    c = Case(path, 0)
    s = c.slave
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    st = s.getFMUstate()
    blob = bytes(s.serializeFMUstate(st))
    s.freeFMUstate(st)
    s.terminate()
    s.freeInstance()
    return blob


def run_batch(path: str, seeds: list[int], calls: int) -> dict:
    """Random cases of ``seeds`` one after another in this process (the cross-runtime check: every case
    makes the same calls, decided by its seed and the answers, on both runtimes' FMU of one model).
    Returns the summed problem counts and, per seed, the trace [[call, status, values read], ...]."""
    counts = {"wrong_status": 0, "nan_after_ok": 0, "lost_state": 0, "fatal": 0}
    details, traces, n_calls = [], {}, 0
    for seed in seeds:
        c = Case(path, seed)
        c.run_random(calls)
        for k, v in c.problems.items():
            counts[k] += len(v)
            if v:
                details.append({"seed": seed, k: v[:2]})
        traces[str(seed)] = c.trace
        n_calls += c.calls
    return {"counts": counts, "details": details[:10], "calls": n_calls, "traces": traces}


def compare_traces(a: list, b: list, rtol: float = 1e-9) -> str | None:
    """None if two traces of one case (two runtimes) made the same calls with the same statuses and read
    the same values (to ``rtol`` of the larger magnitude, at least 1: the runtimes agree bit for bit but
    for the rigid wheel while sliding, ~1e-13, README), else the first difference."""
    for i, (x, y) in enumerate(zip(a, b)):
        if x[0] != y[0] or x[1] != y[1]:
            return f"call {i}: {x[0]} -> status {x[1]} vs {y[0]} -> status {y[1]}"
        if (x[2] is None) != (y[2] is None) or (x[2] is not None and (len(x[2]) != len(y[2]) or any(
                not (abs(p - q) <= rtol * max(1.0, abs(p), abs(q)) or (p != p and q != q))
                for p, q in zip(x[2], y[2])))):
            return f"call {i}: {x[0]} read {x[2]} vs {y[2]}"
    if len(a) != len(b):
        return f"the traces have {len(a)} and {len(b)} calls"
    return None


PAIR_KEYS = ("rigid", "creep", "creep_tyre", "delay", "delay_tyre")


def run_pairs(pythonfmu: dict, native: dict, seeds, calls: int, tmp, workers: int = 2, timeout: float = 1800,
              keys=PAIR_KEYS) -> dict:
    """Every seed on both runtimes' FMU of every model (one process per model and runtime), the oracle's
    problems summed and the traces of the two runtimes compared call by call (fmu_fuzz.compare_traces).
    ``pythonfmu``/``native``: model key -> FMU path (for the ``keys``, default PAIR_KEYS).  Used by
    tests/test_fmu_fuzz.py, tests/test_string_tyre_kind.py and benchmarks/bench_fmu_fuzz.py."""
    jobs = [(k, rt, paths[k]) for k in keys for rt, paths in (("pythonfmu", pythonfmu), ("native", native))]

    def one(job):
        k, rt, path = job
        case = {"fmu": str(path), "kind": "batch", "seeds": list(seeds), "calls": calls}
        env = {e: v for e, v in os.environ.items() if e != "PYTHONPATH"}
        try:
            r = subprocess.run([sys.executable, os.path.abspath(__file__), json.dumps(case)], capture_output=True,
                               text=True, timeout=timeout, cwd=str(tmp), env=env)
        except subprocess.TimeoutExpired:
            return job, {"hang": True}
        lines = [ln for ln in r.stdout.splitlines() if ln.startswith("FUZZ ")]
        if r.returncode != 0 or not lines:
            return job, {"crash": True, "returncode": r.returncode, "stderr": r.stderr[-2000:]}
        return job, json.loads(lines[-1][5:])

    with ThreadPoolExecutor(max_workers=workers) as pool:
        results = list(pool.map(one, jobs))
    by = {(k, rt): res for (k, rt, _), res in results}
    totals = {"cases": 2 * len(keys) * len(seeds), "calls": 0, "crashes": 0, "hangs": 0, "wrong_status": 0,
              "nan_after_ok": 0, "lost_state": 0, "fatal": 0, "runtime_differences": 0}
    details = []
    for (k, rt), res in by.items():
        totals["crashes"] += bool(res.get("crash"))
        totals["hangs"] += bool(res.get("hang"))
        if res.get("crash") or res.get("hang"):
            details.append({"model": k, "runtime": rt, **res})
            continue
        totals["calls"] += res["calls"]
        for c, n in res["counts"].items():
            totals[c] += n
        if res["details"]:
            details.append({"model": k, "runtime": rt, "problems": res["details"]})
    for k in keys:
        a, b = by[(k, "pythonfmu")], by[(k, "native")]
        if "traces" not in a or "traces" not in b:
            continue
        for seed in map(str, seeds):
            d = compare_traces(a["traces"][seed], b["traces"][seed])
            if d:
                totals["runtime_differences"] += 1
                details.append({"model": k, "seed": seed, "difference": d})
    return {"totals": totals, "details": details}



def run_cases(path: str, cases: list[dict], calls: int) -> dict:
    """The random cases of one FMU one after another in this process (each a fresh instance of its own
    extracted copy, as in a process of its own): ``cases`` [{"seed", "foreign"}], the problem counts summed,
    the details named by seed, the slowest call over all."""
    counts = {"wrong_status": 0, "nan_after_ok": 0, "lost_state": 0, "fatal": 0}
    details, n_calls, slowest = {}, 0, (0.0, "")
    for k in cases:
        c = Case(path, k["seed"])
        if k.get("foreign"):
            c.foreign = _foreign_bytes(k["foreign"])
        c.run_random(calls)
        for kind, v in c.problems.items():
            counts[kind] += len(v)
            if v:
                details.setdefault(kind, []).extend(f"seed {k['seed']}: {x}" for x in v[:3])
        n_calls += c.calls
        slowest = max(slowest, c.slowest, key=lambda x: x[0])
    return {"counts": counts, "details": details, "calls": n_calls, "slowest_s": round(slowest[0], 4),
            "slowest_call": slowest[1]}


def main(argv: list[str]) -> int:
    case = json.loads(argv[1])
    if case["kind"] == "batch":
        print("FUZZ " + json.dumps(run_batch(case["fmu"], case["seeds"], case.get("calls", 80))), flush=True)
        return 0
    if case["kind"] == "cases":
        print("FUZZ " + json.dumps(run_cases(case["fmu"], case["cases"], case.get("calls", 80))), flush=True)
        return 0
    c = Case(case["fmu"], case["seed"])
    if case.get("foreign"):
        c.foreign = _foreign_bytes(case["foreign"])
    extra = {}
    if case["kind"] == "long":
        extra = c.run_long(case.get("steps", 100_000))
    else:
        c.run_random(case.get("calls", 80))
    out = {"counts": {k: len(v) for k, v in c.problems.items()},
           "details": {k: v[:3] for k, v in c.problems.items() if v}, "calls": c.calls,
           "slowest_s": round(c.slowest[0], 4), "slowest_call": c.slowest[1], **extra}
    print("FUZZ " + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
