"""The co-simulation master: fmpy's low-level ``FMU2Slave`` API, several FMI 2.0 CS FMUs, one loop.

Entry points: :func:`run_scenario` (a :class:`~.scenario.Scenario`, validated first) and
:func:`cosimulate` (the older keyword interface, now a thin wrapper building a scenario).

Algorithms (``experiment.algorithm``), with ``h`` the communication step:

* **jacobi**: every FMU reads the outputs of the *previous* communication point, then all step.
  All outputs are read before any input is set, so the result does not depend on the FMU order,
  even with direct feedthrough (setting an input of a feedthrough FMU changes its outputs at
  once; an exchange that reads and writes FMU by FMU would see that).  The exchange is a one-step
  delay in every coupling loop.
* **gauss-seidel**: FMUs step one after the other in ``experiment.order`` or, by default, an order
  derived from the feedthrough graph (an FMU whose connected outputs depend directly on an input
  steps after the FMU driving that input); each reads the newest outputs.
* **iterative**: per macro step every FMU state is saved (``fmi2GetFMUstate``), all FMUs step,
  the coupled inputs are compared with the values used, and the step is repeated from the saved
  states with the new values until they agree to ``tolerance`` (``max_iterations``); the residual
  history is recorded.  ``inputs = "end"`` holds the end-of-step values (implicit coupling),
  ``"midpoint"`` the mean of start and end values.  Optional ``adaptive`` macro steps halve or
  double ``h`` from the change of the coupled inputs over the step.

Value references are resolved once; per FMU and step one ``fmi2GetReal`` and one ``fmi2SetReal``
of prebuilt ctypes arrays, called through fmpy's raw function pointers (its convenience methods
build new arrays on every call).  FMU log messages are formatted with their printf arguments by
fmpy's native logger proxy.  Every FMI call's status is checked: fmi2Warning (and logged
warnings) count and set the run's status to "warning"; fmi2Discard/Error/Fatal stop the run with a
message naming the FMU, the call and the time, keeping the results up to there.

Coarse coupling: a coupling loop closed by a communication step adds a phase error to the loop
at frequency ω.  Jacobi's one-step delay multiplies the loop gain by e^{-iωh}, a phase lag of ωh;
Gauss–Seidel (lag h/2 of the first FMU's held input, lead h/2 of the second's) cancels it to
first order, leaving O((ωh)²) — first order (ωh/2) again when an FMU that steps first has
direct feedthrough from an input it reads from a later FMU; iterative coupling holding end
values leads by ωh, the midpoint variant O((ωh)²).  At a stability boundary λ = iω of the
characteristic equation D(λ) = 0, a phase error φ in the loop moves the boundary by
δμ = φ / |∂ arg(loop gain)/∂μ|: for the creep tyre on the caster (ω ≈ 190 rad/s) Jacobi at
h = 0.1 ms (φ = 0.019) moves the onset l_cr = a + σ by +5.3 %, i.e. ≈ 2.8 relative per radian
(issue 10; the team's FMI notes).  The warning fires when φ > ``coarse_phase`` (default
5e-3 rad, ≈ 1.4 % onset shift at that sensitivity) and names the step that gives φ = coarse_phase/2.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from shimmy_fmu.errors import ParameterError

from .scenario import Problem, Scenario, ScenarioError, load_scenario, safe_output_name, validate_scenario

# ctypes callbacks handed to FMUs stay alive for the life of the process: a wrapper binary may call
# its logger after fmi2FreeInstance (pythonfmu's does at process exit), and a freed callback crashes
_KEEP_ALIVE: list = []
_STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


@dataclass
class CosimResult:
    """The outcome of a co-simulation run.

    Attributes:
        time: communication points recorded, shape (n,).
        values: ``"fmu.variable"`` -> array (n,) of every recorded variable (``result["car.psi"]``).
        status: "ok", "warning" (ran to the end; see ``warnings``) or "error" (stopped; ``message``
            names the FMU, the FMI call and the time; the results up to there are kept).
        message: one sentence on the outcome, with the remedy where there is one.
        warnings: every warning (validation, FMU log warnings counted, coarse coupling).
        steps: macro steps done; wall_s: wall time of the run [s].
        log: FMU messages (instance, status, category, message), formatted with their arguments.
        csv: path of the streamed CSV (None without an output folder).
        extra: algorithm, step, order, residual history (iterative), omega and phase of the
            coarse-coupling check, counts.
    """

    time: np.ndarray
    values: dict[str, np.ndarray]
    status: str = "ok"
    message: str = ""
    warnings: list[str] = field(default_factory=list)
    steps: int = 0
    wall_s: float = 0.0
    log: list[tuple] = field(default_factory=list)
    csv: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def t(self) -> np.ndarray:
        """Alias of :attr:`time`."""
        return self.time

    def __getitem__(self, key: str) -> np.ndarray:
        if key not in self.values:
            raise KeyError(f"'{key}' was not recorded (recorded: {', '.join(self.values)})")
        return self.values[key]

    def to_dict(self) -> dict:
        """JSON-ready summary: {"status", "message", "warnings", "csv", "steps", "wall_s", ...}."""
        ex = {k: v for k, v in self.extra.items() if k not in ("residuals",)}
        return {"status": self.status, "message": self.message, "warnings": list(self.warnings), "csv": self.csv,
                "steps": int(self.steps), "wall_s": float(self.wall_s), "n_samples": int(len(self.time)),
                "t_end": float(self.time[-1]) if len(self.time) else None, "variables": list(self.values), **ex}


class _Stop(Exception):
    def __init__(self, message: str, t: float):
        super().__init__(message)
        self.message = message
        self.t = t


# fmpy's native logger proxy formats the varargs and calls one Python logger; messages are routed
# to their unit by the instance name (unique per live instance, so concurrent runs do not mix)
_SINKS: dict[str, "_Unit"] = {}
_LOGGER: list = []


def _register_sink(name: str, unit) -> str:
    iname, k = name, 1
    while iname in _SINKS:
        k += 1
        iname = f"{name}#{k}"
    _SINKS[iname] = unit
    return iname


def _dispatch(env, inst, status, cat, msg):
    try:
        iname = inst.decode(errors="replace") if inst else ""
        unit = _SINKS.get(iname)
        text = msg.decode(errors="replace") if msg else ""
        category = cat.decode(errors="replace") if cat else ""
        if unit is not None:
            unit.receive(int(status), category, text)
    except Exception:  # noqa: BLE001 - never raise into the FMU
        pass


def _logger_callback():
    from fmpy.fmi2 import fmi2CallbackLoggerTYPE
    if not _LOGGER:
        _LOGGER.append(fmi2CallbackLoggerTYPE(_dispatch))
    return _LOGGER[0]


class _Unit:
    """One FMU instance: fmpy FMU2Slave plus raw function pointers and prebuilt buffers."""

    def __init__(self, name: str, info, log: list):
        from fmpy import calloc, extract, free
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions

        self.name = name
        self.info = info
        self.md = info.md
        self.vars = info.vars
        self.dir = extract(str(info.path))
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.log = log
        self.n_warn = 0        # calls that returned fmi2Warning
        self.n_warn_log = 0    # messages logged with status fmi2Warning
        self.iname = _register_sink(name, self)
        self.slave.instanceName = self.iname
        cbs = fmi2CallbackFunctions()
        cbs.logger = _logger_callback()
        cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:  # fmpy's native proxy formats the printf arguments a ctypes callback cannot see
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cbs))
        except Exception:  # noqa: BLE001 - without the proxy messages keep their format strings
            pass
        self._cbs = cbs
        _KEEP_ALIVE.append(cbs)
        self.slave.instantiate(loggingOn=True, callbacks=cbs)
        f = self.slave._functions
        self.c = self.slave.component
        self.f_get = f["fmi2GetReal"]
        self.f_set = f["fmi2SetReal"]
        self.f_step = f["fmi2DoStep"]
        self.f_getI = f["fmi2GetInteger"]
        self.f_getB = f["fmi2GetBoolean"]
        self.live = True

    def last_message(self) -> str:
        for inst, st, _, msg in reversed(self.log):
            if inst == self.name and st >= 1:
                return msg
        return ""

    def check(self, st: int, call: str, t: float) -> None:
        if st == 0:
            return
        if st == 1:
            self.n_warn += 1
            return
        last = self.last_message()
        raise _Stop(f"FMU '{self.name}': {call} returned fmi2{_STATUS.get(st, st)} at t={t:.9g}"
                    + (f": {last}" if last else ""), t)

    def set_start(self, values: Mapping[str, Any], t: float) -> None:
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference
        for k, val in values.items():
            v = self.vars[k]
            vr = (fmi2ValueReference * 1)(v.valueReference)
            if v.type == "Real":
                st = self.f_set(self.c, vr, 1, (fmi2Real * 1)(float(val)))
                call = "fmi2SetReal"
            elif v.type in ("Integer", "Enumeration"):
                st = self.slave._functions["fmi2SetInteger"](self.c, vr, 1, (fmi2Integer * 1)(int(val)))
                call = "fmi2SetInteger"
            elif v.type == "Boolean":
                st = self.slave._functions["fmi2SetBoolean"](self.c, vr, 1, (fmi2Boolean * 1)(1 if val else 0))
                call = "fmi2SetBoolean"
            else:
                self.slave.setString([v.valueReference], [str(val)])
                continue
            self.check(st, f"{call}({k}={val!r})", t)

    def receive(self, status: int, category: str, message: str) -> None:
        self.log.append((self.name, status, category, message))
        if status == 1:
            self.n_warn_log += 1

    def close(self) -> None:
        _SINKS.pop(self.iname, None)
        if self.live:
            self.live = False
            try:
                self.slave.terminate()
            except Exception:  # noqa: BLE001 - an FMU in error state may refuse terminate
                pass
            try:
                self.slave.freeInstance()
            except Exception:  # noqa: BLE001
                pass
        shutil.rmtree(self.dir, ignore_errors=True)


class _Progress:
    """A one-line progress bar on stderr, shown only after a run has taken `after` seconds."""

    def __init__(self, enabled: bool, t0: float, t1: float, after: float = 2.0):
        self.enabled = enabled
        self.t0, self.t1 = t0, t1
        self.start = time.monotonic()
        self.after = after
        self.last = 0.0
        self.shown = False

    def update(self, t: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        el = now - self.start
        if el < self.after or now - self.last < 0.25:
            return
        self.last = now
        frac = min(1.0, max(0.0, (t - self.t0) / (self.t1 - self.t0)))
        eta = el * (1 - frac) / frac if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\rcosim [{bar:<30}] {100 * frac:5.1f}%  t = {t:.4g} / {self.t1:.4g} s  "
                         f"elapsed {el:.0f} s  eta {eta:.0f} s ")
        sys.stderr.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


class _Recorder:
    """Rows kept in numpy chunks and streamed to CSV as the run goes (flushed twice a second)."""

    def __init__(self, names: list[str], csv_path: Path | None):
        self.names = names
        self.rows: list = []
        self.chunks: list[np.ndarray] = []
        self.fmt = ",".join(["%r"] * (len(names) + 1)) + "\n"
        self.f = None
        self.last_flush = time.monotonic()
        if csv_path is not None:
            csv_path.parent.mkdir(parents=True, exist_ok=True)
            self.f = open(csv_path, "w", encoding="utf-8", newline="")
            self.f.write(",".join(["time"] + names) + "\n")
            self.f.flush()

    def add(self, row: list) -> None:
        self.rows.append(row)
        if len(self.rows) >= 4096:
            self.flush()

    def maybe_flush(self) -> None:
        if self.rows and time.monotonic() - self.last_flush > 0.5:
            self.flush()

    def flush(self) -> None:
        if not self.rows:
            return
        rows = self.rows
        self.rows = []
        self.chunks.append(np.asarray(rows, dtype=float).reshape(len(rows), len(self.names) + 1))
        if self.f is not None:
            self.f.write("".join(self.fmt % tuple(r) for r in rows))
            self.f.flush()
        self.last_flush = time.monotonic()

    def close(self) -> np.ndarray:
        self.flush()
        if self.f is not None:
            self.f.close()
            self.f = None
        if not self.chunks:
            return np.zeros((0, len(self.names) + 1))
        return np.concatenate(self.chunks, axis=0)


# ---------------------------------------------------------------------------------------------
def dominant_omega(t: np.ndarray, Y: np.ndarray) -> float | None:
    """Largest dominant angular frequency [rad/s] among the columns of ``Y`` sampled at ``t``.

    Each column (mean removed, Hann window, resampled to a uniform grid if needed) contributes the
    frequency of its largest spectral peak (parabolic interpolation between bins) when that peak
    holds at least 5 % of its power; None if no column oscillates measurably.
    """
    n = len(t)
    if n < 16:
        return None
    dt = (t[-1] - t[0]) / (n - 1)
    if dt <= 0:
        return None
    tu = t[0] + dt * np.arange(n)
    best = None
    win = np.hanning(n)
    for j in range(Y.shape[1]):
        y = Y[:, j]
        if not np.all(np.isfinite(y)):
            y = y[np.isfinite(y)]
            if len(y) < 16:
                continue
            continue
        if np.max(np.abs(np.diff(t) - dt)) > 1e-9 * max(dt, 1e-300):
            y = np.interp(tu, t, y)
        y = y - np.mean(y)
        scale = np.max(np.abs(y))
        if not scale > 1e-300:
            continue
        P = np.abs(np.fft.rfft(y / scale * win)) ** 2
        if len(P) < 3:
            continue
        P[0] = 0.0
        if len(P) < 4:
            continue
        # a genuine oscillation: a local spectral maximum at two or more periods in the record
        # (a monotone decay or drift has its largest power in the lowest bins)
        k = 2 + int(np.argmax(P[2:]))
        tot = float(np.sum(P))
        if tot <= 0 or P[k] / tot < 0.05 or not P[k] > P[k - 1] or not P[k] >= P[1]:
            continue
        kk = float(k)
        if 0 < k < len(P) - 1:
            a, b, c = np.log(P[k - 1] + 1e-300), np.log(P[k] + 1e-300), np.log(P[k + 1] + 1e-300)
            den = a - 2 * b + c
            if den < 0:
                kk = k + 0.5 * (a - c) / den
        w = 2 * math.pi * kk / (n * dt)
        best = w if best is None else max(best, w)
    return best


def coupling_phase(algorithm: str, omega: float, h: float, *, inputs: str = "end",
                   backward_feedthrough: bool = False) -> float:
    """Phase error [rad] a communication step ``h`` adds to a coupling loop at frequency ``omega``
    (see the module docstring for the derivation)."""
    wh = omega * h
    if algorithm == "jacobi":
        return wh
    if algorithm == "gauss-seidel":
        return wh / 2 if backward_feedthrough else wh * wh / 2
    return wh if inputs == "end" else wh * wh / 2


def suggested_step(algorithm: str, omega: float, phase: float, *, inputs: str = "end",
                   backward_feedthrough: bool = False) -> float:
    """The communication step whose :func:`coupling_phase` is ``phase``."""
    first = (algorithm == "jacobi" or (algorithm == "gauss-seidel" and backward_feedthrough)
             or (algorithm == "iterative" and inputs == "end"))
    if first:
        return phase / omega * (2.0 if algorithm == "gauss-seidel" else 1.0)
    return math.sqrt(2 * phase) / omega


def coarse_step_problem(scenario: Scenario, omega: float, source: str, h: float | None = None) -> Problem | None:
    """The coarse-coupling warning for ``omega`` [rad/s] (None if the step is fine)."""
    exp = scenario.experiment
    plan = (scenario._info or {}).get("plan", {})
    h = exp.step if h is None else h
    bf = bool(plan.get("backward_feedthrough"))
    phi = coupling_phase(exp.algorithm, omega, h, inputs=exp.inputs, backward_feedthrough=bf)
    if phi <= exp.coarse_phase:
        return None
    hs = suggested_step(exp.algorithm, omega, exp.coarse_phase / 2, inputs=exp.inputs, backward_feedthrough=bf)
    alt = ""
    if exp.algorithm == "jacobi":
        hg = suggested_step("gauss-seidel", omega, exp.coarse_phase / 2)
        alt = f", or algorithm = 'gauss-seidel' with step <= {hg:.2g} s"
    what = {"jacobi": "the one-step loop delay of Jacobi", "gauss-seidel": "Gauss-Seidel's coupling error",
            "iterative": "the held inputs of iterative coupling"}[exp.algorithm]
    return Problem("warning", "", "", "coarse-step",
                   f"coupling too coarse for the dynamics: {source} omega = {omega:.4g} rad/s, omega*h = {omega * h:.3g} "
                   f"at step {h:.3g} s; with {what} the loop phase error is {phi:.3g} rad > {exp.coarse_phase:g} "
                   f"(it shifts stability boundaries, e.g. +5 % on the creep tyre's onset at 0.019 rad); use step <= "
                   f"{hs:.2g} s{alt}")


# ---------------------------------------------------------------------------------------------
class _Master:
    def __init__(self, s: Scenario, out_dir: Path | None, progress: bool):
        self.s = s
        self.exp = s.experiment
        self.out_dir = out_dir
        self.progress = progress
        self.plan = s._info["plan"]
        self.log: list = []
        self.units: dict[str, _Unit] = {}
        self.warnings: list[str] = []
        self.coarse_said = False
        self.omega_analytic = None

    # -- set-up -------------------------------------------------------------------------------
    def _setup(self):
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        s, infos = self.s, self.s._info["fmus"]
        for name in s.fmus:
            self.units[name] = _Unit(name, infos[name], self.log)
        conv = self.plan["conversions"]
        # outputs needed per FMU: connected sources and recorded outputs (one getReal each)
        rec = s.record
        if rec is None:
            rec = [f"{n}.{v.name}" for n, u in self.units.items() for v in u.md.modelVariables
                   if v.causality == "output" and v.type == "Real"]
        self.rec_names = list(rec)
        outs: dict[str, list[str]] = {n: [] for n in self.units}
        outs_i: dict[str, list[str]] = {n: [] for n in self.units}   # Integer/Boolean (cast)
        ins: dict[str, list[str]] = {n: [] for n in self.units}
        for c in s.connections:
            v = self.units[c.src_fmu].vars[c.src_var]
            lst = outs if v.type == "Real" else outs_i
            if c.src_var not in lst[c.src_fmu]:
                lst[c.src_fmu].append(c.src_var)
            ins[c.dst_fmu].append(c.dst_var)
        extra: dict[str, list[str]] = {n: [] for n in self.units}   # recorded non-outputs (read per sample)
        for r in self.rec_names:
            f, var = r.split(".", 1)
            v = self.units[f].vars[var]
            if v.type == "Real" and v.causality == "output":
                if var not in outs[f]:
                    outs[f].append(var)
            elif v.type == "Real":
                extra[f].append(var)
            elif var not in outs_i[f]:
                outs_i[f].append(var)
        # model-validity probes (read with the other outputs, checked at every sample)
        probes: list[tuple[str, str, str]] = []
        for name, u in self.units.items():
            for v in u.md.modelVariables:
                if v.causality != "output" or v.type != "Real":
                    continue
                unit = u.info.unit_of(v)
                if v.name == "friction_use":
                    probes.append((name, v.name, "sliding"))
                elif v.name in ("psi", "yaw", "psi_t", "psi_c") and unit == "rad":
                    probes.append((name, v.name, "angle"))
                else:
                    continue
                if v.name not in outs[name]:
                    outs[name].append(v.name)
        self.pert = None
        if s.perturbation is not None:
            f, var = s.perturbation.input.split(".", 1)
            if var not in ins[f]:
                ins[f].append(var)
        for name, u in self.units.items():
            u.out_names = outs[name]
            u.n_out = len(outs[name])
            u.out_vr = (fmi2ValueReference * max(1, u.n_out))(*[u.vars[x].valueReference for x in outs[name]])
            u.out = (fmi2Real * max(1, u.n_out))()
            u.int_names = outs_i[name]
            u.int_vr_I = [u.vars[x].valueReference for x in outs_i[name] if u.vars[x].type != "Boolean"]
            u.int_vr_B = [u.vars[x].valueReference for x in outs_i[name] if u.vars[x].type == "Boolean"]
            u.int_n_I = [x for x in outs_i[name] if u.vars[x].type != "Boolean"]
            u.int_n_B = [x for x in outs_i[name] if u.vars[x].type == "Boolean"]
            u.ivr_I = (fmi2ValueReference * max(1, len(u.int_vr_I)))(*u.int_vr_I)
            u.ibuf_I = (fmi2Integer * max(1, len(u.int_vr_I)))()
            u.ivr_B = (fmi2ValueReference * max(1, len(u.int_vr_B)))(*u.int_vr_B)
            u.ibuf_B = (fmi2Boolean * max(1, len(u.int_vr_B)))()
            u.ival = (ctypes.c_double * max(1, len(outs_i[name])))()   # cast values as doubles
            u.in_names = ins[name]
            u.n_in = len(ins[name])
            u.in_vr = (fmi2ValueReference * max(1, u.n_in))(*[u.vars[x].valueReference for x in ins[name]])
            u.inp = (fmi2Real * max(1, u.n_in))()
            u.ext_names = extra[name]
            u.ext_vr = (fmi2ValueReference * max(1, len(extra[name])))(*[u.vars[x].valueReference for x in extra[name]])
            u.ext = (fmi2Real * max(1, len(extra[name])))()
        # copies: per destination FMU, (j, src_buffer, k, a, b)
        for name, u in self.units.items():
            u.copies = []
        for ci, c in enumerate(s.connections):
            su, du = self.units[c.src_fmu], self.units[c.dst_fmu]
            j = du.in_names.index(c.dst_var)
            if su.vars[c.src_var].type == "Real":
                buf, k = su.out, su.out_names.index(c.src_var)
            else:
                buf, k = su.ival, su.int_names.index(c.src_var)
            a, b = conv.get(ci, (1.0, 0.0))
            du.copies.append((j, buf, k, a, b))
        for name, u in self.units.items():
            u.plain = all(a == 1.0 and b == 0.0 for _, _, _, a, b in u.copies)
            u.copies_plain = [(j, buf, k) for j, buf, k, _, _ in u.copies]
        # recorded values: (buffer, index)
        self.rec_refs = []
        for r in self.rec_names:
            f, var = r.split(".", 1)
            u = self.units[f]
            v = u.vars[var]
            if v.type == "Real" and v.causality == "output":
                self.rec_refs.append((u.out, u.out_names.index(var)))
            elif v.type == "Real":
                self.rec_refs.append((u.ext, u.ext_names.index(var)))
            else:
                self.rec_refs.append((u.ival, u.int_names.index(var)))
        self.probe_refs = [(f, var, kind, self.units[f].out, self.units[f].out_names.index(var))
                           for f, var, kind in probes]
        self.validity = {f"{f}.{var}": {"kind": kind, "first": None, "count": 0, "max": 0.0}
                         for f, var, kind, _, _ in self.probe_refs}
        self.n_samples = 0
        self.ext_units = [u for u in self.units.values() if u.ext_names]
        self.int_units = [u for u in self.units.values() if u.int_names]
        # perturbation: base value of an unconnected target is its start value
        if s.perturbation is not None:
            p = s.perturbation
            f, var = p.input.split(".", 1)
            u = self.units[f]
            j = u.in_names.index(var)
            connected = any(c.dst == p.input for c in s.connections)
            base = None if connected else float(u.info.start.get(var, u.vars[var].start or 0.0))
            t1 = math.inf if p.shape == "step" else p.t_start + p.duration
            self.pert = (u, j, base, p.amplitude, p.t_start, t1)
        # constant inputs (an unconnected perturbation target)
        for u in self.units.values():
            u.consts = []
        if self.pert is not None and self.pert[2] is not None:
            self.pert[0].consts.append((self.pert[1], self.pert[2]))

    # -- exchange primitives ------------------------------------------------------------------
    def _read(self, u: _Unit, t: float) -> None:
        if u.n_out:
            st = u.f_get(u.c, u.out_vr, u.n_out, u.out)
            if st:
                u.check(st, "fmi2GetReal", t)
        if u.int_names:
            if u.int_vr_I:
                u.check(u.f_getI(u.c, u.ivr_I, len(u.int_vr_I), u.ibuf_I), "fmi2GetInteger", t)
            if u.int_vr_B:
                u.check(u.f_getB(u.c, u.ivr_B, len(u.int_vr_B), u.ibuf_B), "fmi2GetBoolean", t)
            for i, n in enumerate(u.int_names):
                if n in u.int_n_I:
                    u.ival[i] = float(u.ibuf_I[u.int_n_I.index(n)])
                else:
                    u.ival[i] = 1.0 if u.ibuf_B[u.int_n_B.index(n)] else 0.0

    def _gather(self, u: _Unit) -> None:
        inp = u.inp
        if u.plain:
            for j, buf, k in u.copies_plain:
                inp[j] = buf[k]
        else:
            for j, buf, k, a, b in u.copies:
                inp[j] = a * buf[k] + b
        for j, val in u.consts:
            inp[j] = val

    def _perturb(self, t: float) -> None:
        if self.pert is not None:
            u, j, _, amp, t0, t1 = self.pert
            if t0 <= t < t1:
                u.inp[j] += amp

    def _write(self, u: _Unit, t: float) -> None:
        if u.n_in:
            st = u.f_set(u.c, u.in_vr, u.n_in, u.inp)
            if st:
                u.check(st, "fmi2SetReal", t)

    def _sample(self, t: float) -> list:
        for u in self.ext_units:
            u.check(u.f_get(u.c, u.ext_vr, len(u.ext_names), u.ext), "fmi2GetReal", t)
        self.n_samples += 1
        for f, var, kind, buf, k in self.probe_refs:
            x = abs(buf[k])
            d = self.validity[f"{f}.{var}"]
            if x > d["max"]:
                d["max"] = x
            if (kind == "sliding" and x >= 1.0 - 1e-9) or (kind == "angle" and x > 0.5 * math.pi):
                d["count"] += 1
                if d["first"] is None:
                    d["first"] = t
        return [t] + [buf[k] for buf, k in self.rec_refs]

    def validity_warnings(self) -> list[str]:
        """The run's excursions out of the models' domain of validity (one warning each): full
        sliding of a creep tyre over the whole contact (its ``friction_use`` output at 1: the
        stationary creep law no longer describes a linear tyre), a heading or caster angle beyond
        90° with a creep tyre in the scenario (overturned: the wheel rolls backwards), and in any
        scenario an angle beyond a full turn (the caster spins)."""
        out = []
        n = max(self.n_samples, 1)
        said_angle: set[str] = set()
        # beyond 90° a creep tyre (an FMU with the creep law's friction_use diagnostic) rolls
        # backwards, outside its stationary creep law; the delay tyre's exact memory turns round
        # with the wheel (tests/test_contact_memory_grid.py), so without a creep tyre only a full
        # turn (> 2 pi: the caster spins) is outside every model here
        creep = any(d["kind"] == "sliding" for d in self.validity.values())
        for ref, d in self.validity.items():
            if not d["count"]:
                continue
            if d["kind"] == "angle":           # one angle per FMU (psi and yaw are often the same)
                if ref.split(".")[0] in said_angle or (not creep and d["max"] <= 2 * math.pi):
                    continue
                said_angle.add(ref.split(".")[0])
            if d["kind"] == "sliding":
                out.append(f"[validity] {ref}: full sliding over the whole contact (friction_use = 1) from t = "
                           f"{d['first']:.6g} s, in {d['count'] / n:.0%} of the samples: the tyre is saturated, "
                           "the response is no longer small-slip; a smaller perturbation keeps the run linear")
            else:
                spin = (f", i.e. it spins ({d['max'] / (2 * math.pi):.1f} turns)" if d["max"] > 2 * math.pi else "")
                out.append(f"[validity] {ref}: |angle| reached {d['max']:.4g} rad (> pi/2) from t = {d['first']:.6g} s"
                           f"{spin}: overturned (turned across the direction of travel); the vehicle and tyre models "
                           "assume small angles to it, the results beyond are not physical")
        return out

    def _coupled(self) -> list[float]:
        """The values every coupled input would get from the current outputs (connection order)."""
        vals = []
        for u in self.units.values():
            for j, buf, k, a, b in u.copies:
                vals.append(a * buf[k] + b)
        return vals

    def _set_coupled(self, vals: Sequence[float], t: float) -> None:
        i = 0
        for u in self.units.values():
            for j, _, _, _, _ in u.copies:
                u.inp[j] = vals[i]
                i += 1
            for j, val in u.consts:
                u.inp[j] = val
        self._perturb(t)
        for u in self.units.values():
            self._write(u, t)

    def _settle(self, units, t0: float) -> None:
        prev = None
        for _ in range(len(units) + 2):
            for u in units:
                self._read(u, t0)
            vals = self._coupled()
            if prev is not None and all(abs(a - b) <= 1e-13 * (1 + abs(a)) for a, b in zip(vals, prev)):
                break
            prev = vals
            self._set_coupled(vals, t0)

    # -- the run ------------------------------------------------------------------------------
    def run(self) -> CosimResult:
        from fmpy.fmi2 import fmi2FMUstate

        s, exp = self.s, self.exp
        wall0 = time.monotonic()
        csv_path = None
        if self.out_dir is not None:
            csv_path = self.out_dir / safe_output_name(s.output["csv"], "output.csv")
        status, message = "ok", ""
        steps = 0
        t0, t_end, h = exp.t_start, exp.t_end, exp.step
        n = int(math.floor((t_end - t0) / h + 1e-9))
        if t0 + n * h < t_end - 1e-9 * h:
            pass  # the last partial step is not taken: the run ends at t0 + n h (said in the message)
        every = int(round(exp.output_interval / h)) if exp.output_interval else 1
        rec = None
        prog = _Progress(self.progress, t0, t0 + n * h)
        residuals: list[tuple[float, int, float]] = []
        t = t0
        stopped = None
        try:
            self._setup()
            rec = _Recorder(self.rec_names, csv_path)
            units = list(self.units.values())
            for u in units:
                # no stop time: an FMU may plan its internal steps towards it (ours do), which makes
                # its numbers depend on t_end at the integrator's tolerance; libcosim and plain
                # fmpy loops pass none, and the master never steps past t_end anyway
                u.slave.setupExperiment(startTime=t0)
                u.slave.enterInitializationMode()
                u.set_start(u.info.start, t0)
            # consistent values at t0, in initialization mode (inputs are settable there and the
            # FMUs start their integrators from them): Jacobi sweeps (read all, then set all) until
            # the inputs settle (one sweep per FMU of a feedthrough chain)
            self._settle(units, t0)
            for u in units:
                st = u.slave._functions["fmi2ExitInitializationMode"](u.c)
                u.check(st, "fmi2ExitInitializationMode", t0)
            # again after exitInitializationMode: an FMU may compute its outputs only there
            self._settle(units, t0)
            for u in units:
                self._read(u, t0)
            rec.add(self._sample(t0))
            alg = exp.algorithm
            order = [self.units[x] for x in self.plan["order"]]
            loop0, cpu0 = time.perf_counter(), time.process_time()
            if alg == "jacobi":
                steps, t = self._run_jacobi(units, t0, h, n, every, rec, prog)
            elif alg == "gauss-seidel":
                steps, t = self._run_gs(order, t0, h, n, every, rec, prog)
            else:
                steps, t = self._run_iterative(units, t0, t_end, h, n, every, rec, prog, residuals, fmi2FMUstate)
            self._loop_s = time.perf_counter() - loop0
            self._loop_cpu_s = time.process_time() - cpu0
        except _Stop as exc:
            stopped = exc.message
            t = exc.t
        except ScenarioError:
            raise
        except Exception as exc:  # noqa: BLE001 - an FMU that cannot load/instantiate: named, not raised
            from fmpy.fmi1 import FMICallException
            if isinstance(exc, FMICallException):
                stopped = f"{exc} at t={t:.9g}"
            else:
                stopped = f"{type(exc).__name__}: {exc}"
        finally:
            prog.close()
            data = rec.close() if rec is not None else np.zeros((0, len(getattr(self, 'rec_names', [])) + 1))
            for u in self.units.values():
                u.close()
        warns = list(self.warnings)
        n_fmu_warn = 0
        for u in self.units.values():
            if u.n_warn or u.n_warn_log:
                n_fmu_warn += max(u.n_warn, u.n_warn_log)
                msgs = [m for m in self.log if m[0] == u.name and m[1] == 1]
                warns.append(f"FMU '{u.name}': {u.n_warn} call(s) returned fmi2Warning, {u.n_warn_log} warning "
                             f"message(s) logged" + (f"; last: {msgs[-1][3]}" if msgs else ""))
        extra: dict[str, Any] = {"algorithm": exp.algorithm, "step": h, "order": self.plan["order"],
                                 "units": list(self.plan.get("units", [])),
                                 "fmu_warnings": n_fmu_warn, "loop_s": getattr(self, "_loop_s", None),
                                 "loop_cpu_s": getattr(self, "_loop_cpu_s", None)}
        if exp.algorithm == "iterative":
            its = [r[1] for r in residuals]
            extra["residuals"] = residuals
            extra["iterations_mean"] = float(np.mean(its)) if its else 0.0
            extra["iterations_max"] = int(max(its)) if its else 0
            nc = getattr(self, "_not_converged", 0)
            extra["not_converged"] = nc
            if nc:
                warns.append(f"iterative coupling did not converge in {exp.max_iterations} iterations at {nc} macro "
                             f"step(s) (first at t={self._first_nc:.6g}); raise max_iterations or reduce the step")
            if exp.adaptive is not None:
                hs = [r[3] for r in residuals if len(r) > 3]
                extra["step_min"] = float(min(hs)) if hs else h
                extra["step_max"] = float(max(hs)) if hs else h
        tt = data[:, 0] if len(data) else np.zeros(0)
        values = {nm: data[:, i + 1] for i, nm in enumerate(self.rec_names)} if len(data) else \
            {nm: np.zeros(0) for nm in getattr(self, "rec_names", [])}
        # the coarse-coupling check from the recorded response (loops between FMUs only)
        if self.plan.get("fmu_loop") and len(tt) >= 16 and stopped is None:
            cols = [values[nm] for nm in self.rec_names]
            analytic = exp.omega or self.omega_analytic
            est = dominant_omega(tt, np.column_stack(cols)) if cols else None
            if est:
                extra["omega_estimated"] = float(est)
            omega = analytic or est
            if omega:
                extra["omega"] = float(omega)
                hh = extra.get("step_max", h)
                extra["coupling_phase"] = coupling_phase(exp.algorithm, omega, hh, inputs=exp.inputs,
                                                         backward_feedthrough=bool(self.plan.get("backward_feedthrough")))
                p = coarse_step_problem(s, omega, "analytic" if analytic else "estimated from the response", hh)
                if p is not None:
                    if not self.coarse_said:
                        warns.append(str(p))
                    extra["coarse_step"] = True
        if getattr(self, "validity", None):
            extra["validity"] = {k: dict(v) for k, v in self.validity.items()}
            for w in self.validity_warnings():
                warns.append(w)
        if stopped is not None:
            status = "error"
            message = f"stopped at t={t:.9g}: {stopped}"
        elif warns:
            status = "warning"
            message = f"ran to t={t:.9g} with {len(warns)} warning(s)"
        else:
            message = f"ran to t={t:.9g}"
        wall = time.monotonic() - wall0
        r = CosimResult(tt, values, status, message, warns, steps, wall, self.log,
                        str(csv_path) if csv_path else None, extra)
        if self.out_dir is not None:
            self._write_outputs(r)
        return r

    def _run_jacobi(self, units, t0, h, n, every, rec, prog):
        read, gather, write, pert = self._read, self._gather, self._write, self._perturb
        i = 0
        t = t0
        for i in range(1, n + 1):
            tc = t0 + (i - 1) * h
            t = tc
            for u in units:        # all inputs from the outputs of tc (read after the last step)
                gather(u)
            pert(tc)
            for u in units:
                write(u, tc)
            for u in units:
                st = u.f_step(u.c, tc, h, 1)
                if st:
                    u.check(st, "fmi2DoStep", tc)
            t = t0 + i * h
            for u in units:
                read(u, t)
            if i % every == 0:
                rec.add(self._sample(t))
            if not i & 255:
                rec.maybe_flush()
                prog.update(t)
        return i, t

    def _run_gs(self, order, t0, h, n, every, rec, prog):
        read, gather, write = self._read, self._gather, self._write
        pert = self.pert
        i = 0
        t = t0
        for i in range(1, n + 1):
            tc = t0 + (i - 1) * h
            t = tc
            for u in order:
                gather(u)
                if pert is not None and pert[0] is u:
                    self._perturb(tc)
                write(u, tc)
                st = u.f_step(u.c, tc, h, 1)
                if st:
                    u.check(st, "fmi2DoStep", tc)
                read(u, tc + h)
            t = t0 + i * h
            if i % every == 0:
                rec.add(self._sample(t))
            if not i & 255:
                rec.maybe_flush()
                prog.update(t)
        return i, t

    def _run_iterative(self, units, t0, t_end, h, n, every, rec, prog, residuals, fmi2FMUstate):
        exp = self.exp
        rtol, atol, maxit = exp.tolerance, exp.abs_tolerance, exp.max_iterations
        mid = exp.inputs == "midpoint"
        ad = exp.adaptive
        self._not_converged = 0
        self._first_nc = None
        scale = None
        states = {}
        for u in units:
            states[u.name] = fmi2FMUstate()

        def save(t):
            for u in units:
                # a fresh state each macro step (the previous one freed): not every FMU reuses the
                # memory of a state handed back to fmi2GetFMUstate as the standard allows
                if states[u.name]:
                    u.slave._functions["fmi2FreeFMUstate"](u.c, ctypes.byref(states[u.name]))
                    states[u.name] = fmi2FMUstate()
                st = u.slave._functions["fmi2GetFMUstate"](u.c, ctypes.byref(states[u.name]))
                u.check(st, "fmi2GetFMUstate", t)

        def restore(t):
            for u in units:
                st = u.slave._functions["fmi2SetFMUstate"](u.c, states[u.name])
                u.check(st, "fmi2SetFMUstate", t)

        t = t0
        i = 0
        hc = h
        k_out = 0
        try:
            while t < t_end - 1e-9 * h if ad else i < n:
                if ad:
                    hc = min(hc, t_end - t)
                else:
                    t = t0 + i * h
                u_n = self._coupled()
                save(t)
                while True:
                    uk = list(u_n)
                    hist = []
                    conv = False
                    for it in range(maxit):
                        if it:
                            restore(t)
                        self._set_coupled([(a + b) / 2 for a, b in zip(u_n, uk)] if mid else uk, t)
                        for u in units:
                            st = u.f_step(u.c, t, hc, 1)
                            if st:
                                u.check(st, "fmi2DoStep", t)
                        for u in units:
                            self._read(u, t + hc)
                        unew = self._coupled()
                        res = max((abs(a - b) / (atol + rtol * abs(a)) for a, b in zip(unew, uk)), default=0.0)
                        hist.append(res)
                        if it == 0:
                            first = unew
                        if res <= 1.0:
                            conv = True
                            break
                        uk = unew
                    if ad:
                        if scale is None:
                            scale = [abs(x) for x in u_n]
                        scale = [max(sc, abs(x)) for sc, x in zip(scale, first)]
                        err = max((abs(a - b) / (1e-300 + sc) for a, b, sc in zip(first, u_n, scale)), default=0.0)
                        if err > ad["tolerance"] and hc > ad["min_step"] * (1 + 1e-12):
                            restore(t)
                            hc = max(hc / 2, ad["min_step"])
                            continue
                    break
                if not conv:
                    self._not_converged += 1
                    if self._first_nc is None:
                        self._first_nc = t
                i += 1
                t_new = t + hc
                residuals.append((t_new, len(hist), hist[-1]) + ((hc,) if ad else ()))
                t = t_new if ad else t0 + i * h
                k_out += 1
                if ad or k_out % every == 0:
                    rec.add(self._sample(t))
                if ad and err < ad["tolerance"] / 4:
                    hc = min(2 * hc, ad["max_step"])
                if not i & 63:
                    rec.maybe_flush()
                    prog.update(t)
        finally:
            for u in units:
                if u.live and states[u.name]:
                    try:
                        u.slave._functions["fmi2FreeFMUstate"](u.c, ctypes.byref(states[u.name]))
                    except Exception:  # noqa: BLE001
                        pass
        return i, t

    def _write_outputs(self, r: CosimResult) -> None:
        s = self.s
        summary = self.out_dir / safe_output_name(s.output["summary"], "output.summary")
        d = r.to_dict()
        d["scenario"] = str(s.source) if s.source else s.name
        d["fmu_log"] = [{"fmu": a, "status": _STATUS.get(b, b), "category": c, "message": m}
                        for a, b, c, m in r.log if b >= 1][:200]
        summary.parent.mkdir(parents=True, exist_ok=True)
        summary.write_text(json.dumps(d, indent=2, default=float))
        if len(r.time) >= 2:
            try:
                _plot(r, s.plot or self.rec_names[:4], self.out_dir / safe_output_name(s.output["plot"], "output.plot"),
                      s.name)
                r.extra["plot"] = str(self.out_dir / s.output["plot"])
            except Exception as exc:  # noqa: BLE001 - a plot failure must not lose the run
                r.warnings.append(f"plot not written: {type(exc).__name__}: {exc}")


def _plot(r: CosimResult, names: list[str], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in names if n in r.values]
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.8 + 1.6 * len(names)), sharex=True, squeeze=False)
    for ax, nm in zip(axes[:, 0], names):
        ax.plot(r.time, r.values[nm], lw=0.9)
        ax.set_ylabel(nm)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(f"{title}: {r.extra.get('algorithm')} step {r.extra.get('step'):g} s ({r.status})")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


_TOWED = {("car", v, "tyre", v) for v in ("vx", "y", "vy", "yaw", "yaw_rate")} | \
    {("tyre", "Fy", "car", "Fy"), ("tyre", "Mz", "car", "Mz")}


def analytic_omega(scenario: Scenario) -> float | None:
    """The shimmy frequency [rad/s] from the linearised in-process model, where the scenario is
    ours: the creep tyre's tyre FMU on the caster vehicle with the seven towed-wheel connections
    (then the pair is the creep-tyre model of Stepan 1998 Sec. 4 and its rightmost eigenvalues
    give omega).  None otherwise."""
    fm = {f.model: (n, f) for n, f in scenario.fmus.items() if f.model}
    if len(scenario.fmus) != 2 or set(fm) != {"caster-vehicle", "creep-tyre"} or fm["creep-tyre"][1].kind != "tyre":
        return None
    car, tyre = fm["caster-vehicle"][0], fm["creep-tyre"][0]
    have = {(c.src_fmu, c.src_var, c.dst_fmu, c.dst_var) for c in scenario.connections}
    want = {(car if a == "car" else tyre, x, car if b == "car" else tyre, y) for a, x, b, y in _TOWED}
    if have != want:
        return None
    try:
        from shimmy_fmu.analysis import linear_stability
        from shimmy_fmu.equations import get_model

        names = set(get_model("creep-tyre").parameters)
        vals: dict[str, float] = {}
        for n in (car, tyre):
            f = scenario.fmus[n]
            for d in (f.params, f.start):
                vals.update({k: float(v) for k, v in d.items() if k in names and isinstance(v, (int, float))})
        lam = linear_stability("creep-tyre", vals).eigenvalues
        lam = sorted(lam, key=lambda z: -z.real)
        w = abs(lam[0].imag)
        return float(w) if w > 0 else None
    except Exception:  # noqa: BLE001 - no analytic value: the response is used instead
        return None


def run_scenario(scenario: Scenario, out_dir: str | os.PathLike | None = None, progress: bool = False) -> CosimResult:
    """Validate and run a scenario.

    Args:
        scenario: from :func:`~.scenario.load_scenario`.
        out_dir: folder for the CSV (streamed as the run goes), ``summary.json`` and the PNG of
            the main time histories (None: results in memory only).
        progress: show a progress bar on stderr for runs longer than 2 s.

    Returns:
        :class:`CosimResult`.  An FMU that fails stops the run with ``status = "error"`` (never an
        exception out of the loop).

    Raises:
        ScenarioError: the validation found errors (all of them are listed).
    """
    probs = validate_scenario(scenario)
    if any(p.severity == "error" for p in probs):
        raise ScenarioError(probs, str(scenario.source) if scenario.source else scenario.name)
    m = _Master(scenario, Path(out_dir) if out_dir is not None else None, progress)
    m.warnings = [str(p) for p in probs]
    omega = scenario.experiment.omega or analytic_omega(scenario)
    if omega and scenario._info["plan"].get("fmu_loop"):
        m.omega_analytic = omega
        p = coarse_step_problem(scenario, omega, "analytic")
        if p is not None:  # said before the run; the check after it would only repeat it
            m.warnings.append(str(p))
            m.coarse_said = True
    return m.run()


def cosimulate(fmus: Mapping[str, str | Path], connections: Sequence[tuple[str, str]], *, t_end: float,
               step: float, start_values: Mapping[str, Mapping[str, Any]] | None = None,
               record: Sequence[str] | None = None, algorithm: str = "jacobi", t0: float = 0.0,
               logging: bool = True, out_dir: str | os.PathLike | None = None) -> CosimResult:
    """Co-simulate FMI 2.0 co-simulation FMUs with a fixed communication step (keyword interface).

    Builds the scenario ``{fmus: {name: {path, start}}, connections, record, experiment}`` and runs
    it with :func:`run_scenario` (same validation, algorithms and result).

    Args:
        fmus: instance name -> path of the ``.fmu``.
        connections: ``("src.output", "dst.input")`` pairs.
        t_end, t0: end and start time [s]; step: communication step [s], > 0.
        start_values: instance name -> {variable: start value} (parameters, inputs).
        record: ``"fmu.variable"`` names to record (default: every Real output of every FMU).
        algorithm: "jacobi", "gauss-seidel" (the order of ``fmus`` unless the feedthrough graph
            says otherwise) or "iterative".
        logging: kept for compatibility (FMU logging is always on; messages are in ``log``).

    Raises:
        ScenarioError (a ParameterError): unknown FMU/variable names, bad couplings, a bad step or
        algorithm.
    """
    paths = {n: Path(p).resolve() for n, p in fmus.items()}
    data: dict[str, Any] = {
        "fmus": {n: {"path": str(p), **({"start": dict(start_values[n])} if start_values and n in start_values else {})}
                 for n, p in paths.items()},
        "connections": [[a, b] for a, b in connections],
        "experiment": {"t_start": float(t0), "t_end": float(t_end), "step": float(step), "algorithm": algorithm},
    }
    if start_values:
        for n in start_values:
            if n not in paths:
                raise ParameterError(f"start_values for unknown FMU '{n}' (FMUs: {', '.join(paths)})")
    if record is not None:
        data["record"] = list(record)
    s = load_scenario(data, allowed_dirs=sorted({p.parent for p in paths.values()}))
    return run_scenario(s, out_dir=out_dir)
