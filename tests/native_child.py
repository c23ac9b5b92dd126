"""Child process of tests/test_native_fmu.py: runs FMUs through fmpy's low-level API in a process that
has not imported shimmy_fmu (and survives nothing it should not: a crash shows as a dead child, not a
dead test session).

    python native_child.py COMMAND JSON_ARGS    -> prints one JSON line, then "alive"

Commands (see the functions): ``run``, ``illegal``, ``states``, ``work``, ``libcosim``.
"""

from __future__ import annotations

import json
import math
import struct
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE)
from fmpy import calloc, free

KEEP = []


class Inst:
    """One FMU instance with a message-collecting logger; ``call`` records statuses instead of raising."""

    def __init__(self, path, name="inst"):
        self.md = read_model_description(path)
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.var = {v.name: v for v in self.md.modelVariables}
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(path),
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.log = []
        log = self.log
        cb = fmi2CallbackLoggerTYPE(lambda env, inst, st, cat, msg: log.append([st, (msg or b"").decode()]))
        cbs = fmi2CallbackFunctions()
        cbs.logger = cb
        cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        KEEP.append((cb, cbs))
        self.s.instantiate(loggingOn=True, callbacks=cbs)
        self.t = 0.0

    def call(self, fn, *a, **kw):
        """(status, result): 0 and the result, or the status of the FMICallException."""
        try:
            return 0, fn(*a, **kw)
        except FMICallException as e:
            return int(e.status), None

    def start(self, init, stop=None):
        self.s.setupExperiment(startTime=0.0, stopTime=stop)
        self.s.enterInitializationMode()
        self.set(init)
        self.s.exitInitializationMode()

    def set(self, values):
        for k, v in values.items():
            if self.var[k].type == "Integer":
                self.s.setInteger([self.vr[k]], [int(v)])
            else:
                self.s.setReal([self.vr[k]], [float(v)])

    def get(self, names):
        return list(self.s.getReal([self.vr[n] for n in names]))

    def step(self, h):
        self.s.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h


def _real_outputs(inst):
    return [v.name for v in inst.md.modelVariables if v.causality == "output" and v.type == "Real"]


def run(args):
    """Every FMU of ``args["fmus"]`` side by side, the same initial values, input changes and steps.

    args: {"fmus": {key: path}, "init": {...}, "h": float, "n": int, "changes": {"k": {name: value}},
           "stop": float|None}.  Returns {key: [[outputs after step k] for every k], "names": [...]}."""
    insts = {k: Inst(p, k) for k, p in args["fmus"].items()}
    for I in insts.values():
        I.start(args.get("init", {}), args.get("stop"))
    names = _real_outputs(next(iter(insts.values())))
    out = {k: [] for k in insts}
    modes = {k: [] for k in insts}
    changes = {int(k): v for k, v in args.get("changes", {}).items()}
    for k in range(int(args["n"])):
        for key, I in insts.items():
            if k in changes:
                I.set(changes[k])
            I.step(args["h"])
            out[key].append(I.get(names))
            if args.get("modes"):
                modes[key].append(I.s.getInteger([I.vr[args["modes"]]])[0])
    for I in insts.values():
        I.s.terminate()
        I.s.freeInstance()
    events = {k: [m for _, m in I.log if "event" in m] for k, I in insts.items()}
    return {"names": names, "out": out, "modes": modes, "events": events}


def illegal(args):
    """The same sequence of illegal (and some legal) calls on one FMU; then 10 steps, compared with an
    untouched twin.  Returns {"statuses": [[label, status]], "after": [...], "twin": [...], "log": [...]}."""
    I = Inst(args["fmu"], "a")
    T = Inst(args["fmu"], "twin")
    par, inp = args["param"], args["input"]
    good = args["init"]
    outs = _real_outputs(I)
    o = I.vr[outs[0]]
    st = []

    s = I.s
    in_error = []

    def rec(label, fn, *a, **kw):
        # an fmi2Error puts the instance in state Error (FMI 2.0.4 sec. 2.1.3): a step is then refused,
        # and the FMU state saved just before the call is restored to go on with the sequence
        saved = I.call(s.getFMUstate)[1]
        status = I.call(fn, *a, **kw)[0]
        st.append([label, status])
        if status == 3 and saved is not None:
            in_error.append([label, I.call(s.doStep, I.t, 1e-3)[0]])
            I.call(s.setFMUstate, saved)
        if saved is not None:
            I.call(s.freeFMUstate, saved)

    rec("doStep in Instantiated", s.doStep, 0.0, 1e-3)
    rec("exitInitializationMode without enter", s.exitInitializationMode)
    rec("getReal in Instantiated", s.getReal, [o])
    rec("setupExperiment", s.setupExperiment, startTime=0.0)
    rec("enterInitializationMode", s.enterInitializationMode)
    rec("enterInitializationMode twice", s.enterInitializationMode)
    rec("setReal of an output", s.setReal, [o], [1.0])
    rec("setInteger on a Real", s.setInteger, [I.vr[par]], [1])
    rec("setReal NaN into a parameter", s.setReal, [I.vr[par]], [math.nan])
    rec("setReal inf into an input", s.setReal, [I.vr[inp]], [math.inf])
    rec("setReal of a value reference that does not exist", s.setReal, [99999], [1.0])
    rec("getReal of a value reference that does not exist", s.getReal, [99999])
    rec("setReal of the start values", lambda: I.set(good))
    rec("exitInitializationMode", s.exitInitializationMode)
    rec("setupExperiment after initialisation", s.setupExperiment, startTime=0.0)
    rec("enterInitializationMode after initialisation", s.enterInitializationMode)
    rec("exitInitializationMode after initialisation", s.exitInitializationMode)
    rec("setReal of a fixed parameter after initialisation", s.setReal, [I.vr[par]], [1.0])
    rec("doStep at t = NaN", s.doStep, math.nan, 1e-3)
    rec("doStep with h = NaN", s.doStep, 0.0, math.nan)
    rec("doStep with h = 0", s.doStep, 0.0, 0.0)
    rec("doStep with h < 0", s.doStep, 0.0, -1e-3)
    rec("doStep at the wrong time", s.doStep, 1.0, 1e-3)
    rec("setReal NaN into an input", s.setReal, [I.vr[inp]], [math.nan])
    T.start(good)
    after, twin = [], []
    for k in range(10):
        rec(f"doStep {k}", I.step, 1e-3)
        T.step(1e-3)
        after.append(I.get(outs))
        twin.append(T.get(outs))
    rec("terminate", s.terminate)
    rec("terminate twice", s.terminate)
    rec("doStep after terminate", s.doStep, I.t, 1e-3)
    rec("setReal of an input after terminate", s.setReal, [I.vr[inp]], [0.0])
    rec("reset", s.reset)
    rec("doStep after reset", s.doStep, 0.0, 1e-3)
    s.freeInstance()
    T.s.terminate()
    T.s.freeInstance()
    return {"statuses": st, "after": after, "twin": twin, "log": I.log, "in_error": in_error}


def _with_header(b: bytes, off: int, new: bytes) -> bytes:
    return b[:off] + new + b[off + len(new):]


def _fnv(b: bytes) -> int:
    h = 0xcbf29ce484222325
    for c in b:
        h ^= c
        h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def states(args):
    """FMU-state round trips and refusals (args: fmu, init, foreign (paths of other FMUs), inp).

    Returns flags and statuses; for every refused state the instance must be unchanged: it is stepped
    on and compared with an untouched twin."""
    I = Inst(args["fmu"], "a")
    T = Inst(args["fmu"], "twin")
    I.start(args["init"])
    T.start(args["init"])
    outs = _real_outputs(I)
    res = {}
    for _ in range(50):
        I.step(1e-3)
        T.step(1e-3)
    S = I.s.getFMUstate()
    B = bytes(I.s.serializeFMUstate(S))
    res["size"] = len(B)
    res["header"] = [B[:8].decode(), struct.unpack("<I", B[8:12])[0], struct.unpack("<I", B[12:16])[0],
                     B[16:80].rstrip(b"\0").decode(), B[80:112].rstrip(b"\0").decode(),
                     struct.unpack("<Q", B[112:120])[0], struct.unpack("<Q", B[120:128])[0] == _fnv(B[128:])]
    t_mid = I.t
    y1 = []
    for _ in range(50):
        I.step(1e-3)
        y1.append(I.get(outs))
    I.s.setFMUstate(S)
    I.t = t_mid
    y2 = []
    for _ in range(50):
        I.step(1e-3)
        y2.append(I.get(outs))
    res["rerun_equal"] = y1 == y2
    S2 = I.s.deSerializeFMUstate(B)
    res["reserialized_equal"] = bytes(I.s.serializeFMUstate(S2)) == B
    I.s.setFMUstate(S2)
    I.t = t_mid
    y3 = []
    for _ in range(50):
        I.step(1e-3)
        y3.append(I.get(outs))
    res["deserialized_rerun_equal"] = y1 == y3
    # bring the twin to where I is now (t_mid + 50 steps)
    for _ in range(50):
        T.step(1e-3)
    bad = {
        "empty": b"",
        "garbage": bytes((i * 37 + 11) % 256 for i in range(300)),
        "truncated by one byte": B[:-1],
        "header only": B[:128],
        "one payload byte flipped": B[:-1] + bytes([B[-1] ^ 1]),
        "magic": _with_header(B, 0, b"SHIMMYS2"),
        "format version": _with_header(B, 8, struct.pack("<I", 2)),
        "runtime": _with_header(B, 12, struct.pack("<I", 0)),
        "model identifier": _with_header(B, 16, b"x"),
        "build tag": _with_header(B, 80, b"0" * 32),
        "payload length": _with_header(B, 112, struct.pack("<Q", len(B) - 127)),
    }
    # a crafted payload with a valid checksum: the first double of the component block made NaN
    payload = bytearray(B[128:])
    nv = struct.unpack("<I", payload[12:16])[0]
    blk = 40 + 8 * nv + 8
    if len(payload) >= blk + 8:
        payload[blk:blk + 8] = struct.pack("<d", math.nan)
        crafted = B[:120] + struct.pack("<Q", _fnv(bytes(payload))) + bytes(payload)
        bad["NaN in the model block (valid checksum)"] = crafted
    for path in args.get("foreign", []):
        F = Inst(path, "foreign")
        F.start(args.get("foreign_init", {}))
        F.step(1e-3)
        FS = F.s.getFMUstate()
        bad[f"state of {path.split('/')[-2]}/{path.split('/')[-1]}"] = bytes(F.s.serializeFMUstate(FS))
        # a state object of another FMU handed to setFMUstate
        P = I.s.getFMUstate()
        st, _ = I.call(I.s.setFMUstate, FS)
        res.setdefault("set_foreign_object", []).append(st)
        I.s.setFMUstate(P)     # out of state Error (FMI 2.0.4 sec. 2.1.3)
        I.s.freeFMUstate(P)
        F.s.freeFMUstate(FS)
        F.s.terminate()
        F.s.freeInstance()
    res["refused"] = {}
    res["outputs_kept"] = True
    P = I.s.getFMUstate()
    for label, b in bad.items():
        n0 = len(I.log)
        y0 = I.get(outs)
        st, _ = I.call(I.s.deSerializeFMUstate, b)
        res["refused"][label] = [st, [m for _, m in I.log[n0:]]]
        # in state Error now (FMI 2.0.4 sec. 2.1.3): the outputs read for diagnosis are those before,
        # a step is refused, and the state saved before goes on
        res["outputs_kept"] &= I.get(outs) == y0 and I.call(I.s.doStep, I.t, 1e-3)[0] == 3
        I.s.setFMUstate(P)
    I.s.freeFMUstate(P)
    ya, yb = [], []
    for _ in range(20):
        I.step(1e-3)
        T.step(1e-3)
        ya.append(I.get(outs))
        yb.append(T.get(outs))
    res["unchanged_after_refusals"] = ya == yb
    I.s.freeFMUstate(S)
    I.s.freeFMUstate(S2)
    for X in (I, T):
        X.s.terminate()
        X.s.freeInstance()
    return res


def work(args):
    """Bounded work and finite outputs: one doStep with ``h_big`` (args: fmu, init, h_big, extreme
    (input values that are extreme but finite)).  Returns the status and wall time of the big step,
    whether the next normal step then equals a twin's, and the statuses/finiteness for the extreme inputs."""
    I = Inst(args["fmu"], "a")
    T = Inst(args["fmu"], "twin")
    I.start(args["init"])
    T.start(args["init"])
    outs = _real_outputs(I)
    res = {}
    t0 = time.perf_counter()
    P = I.s.getFMUstate()
    st, _ = I.call(I.s.doStep, 0.0, args["h_big"])
    res["big_step"] = [st, time.perf_counter() - t0, [m for _, m in I.log[-2:]]]
    res["error_state"] = I.call(I.s.doStep, 0.0, 1e-3)[0]    # 3: in state Error after the fmi2Error
    I.s.setFMUstate(P)
    I.s.freeFMUstate(P)
    a, b = I.call(I.step, 1e-3)[0], T.call(T.step, 1e-3)[0]
    res["usable_after"] = [a, b, I.get(outs) == T.get(outs)]
    res["extreme"] = []
    for name, value in args.get("extreme", []):
        X = Inst(args["fmu"], "x")
        X.start(args["init"])
        X.step(1e-3)
        X.set({name: value})
        st_get, y_get = X.call(X.get, outs)
        res.setdefault("get_after_set", []).append(
            [name, value, st_get, st_get != 0 or all(math.isfinite(v) for v in y_get)])
        t0 = time.perf_counter()
        st, _ = X.call(X.step, 1e-3)
        dt = time.perf_counter() - t0
        st_y, y = X.call(X.get, outs)
        res["extreme"].append([name, value, st, dt, st_y != 0 or all(math.isfinite(v) for v in y)])
        X.s.freeInstance()
    for X in (I, T):
        X.s.freeInstance()
    return res


def libcosim(args):
    """libcosimpy (OSP's master on FMI Library): run one FMU to t_end with step h; the last values of
    ``names``.  Args: fmu, start, t_end, h, names."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.ERROR)
    md = read_model_description(args["fmu"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ex = CosimExecution.from_step_size(step_size=int(round(args["h"] * 1e9)))
    i = ex.add_local_slave(CosimLocalSlave(fmu_path=args["fmu"], instance_name="x"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    for k, v in args["start"].items():
        ex.real_initial_value(i, vr[k], float(v))
    ok = ex.simulate_until(int(round(args["t_end"] * 1e9)))
    return {"ok": bool(ok), "values": list(obs.last_real_values(i, [vr[n] for n in args["names"]]))}


if __name__ == "__main__":
    cmd, payload = sys.argv[1], json.loads(sys.argv[2])
    print(json.dumps({"run": run, "illegal": illegal, "states": states, "work": work, "libcosim": libcosim}[cmd](payload)))
    print("alive")
