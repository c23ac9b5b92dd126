"""``cosimulate``: a small fmpy-based co-simulation master for FMI 2.0 co-simulation FMUs.

fmpy runs one FMU at a time (``simulate_fmu``); coupling several needs a master.  This one is
written on fmpy's low-level :class:`fmpy.fmi2.FMU2Slave` API:

* fixed communication step ``step``; **Jacobi** (all FMUs read their inputs from the outputs of
  the previous communication point, then all step) or **Gauss–Seidel** (FMUs step in the given
  order, each reading the newest outputs of those already stepped);
* one batched ``setReal``/``getReal`` per FMU per step (value references resolved once);
* connections are component-to-component: ``("tyre.Fy", "vehicle.Fy")``;
* logging on, with the FMU messages collected in the result (every failure names the FMU, the
  time and the FMI call); a failing FMU stops the run with a status message, it never raises out
  of the loop.

The coupling error of both schemes is first order in the communication step for these
(non-stiff) couplings; the tests measure it against the monolithic in-process simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from shimmy_fmu.errors import ParameterError

# ctypes callbacks handed to FMUs stay alive for the life of the process: a wrapper binary may call
# its logger after fmi2FreeInstance (pythonfmu's does at process exit), and a freed callback crashes
_KEEP_ALIVE: list = []


@dataclass
class CosimResult:
    """The outcome of :func:`cosimulate`.

    Attributes:
        t: communication points, shape (n,).
        values: ``"fmu.variable"`` -> array (n,) of every recorded output.
        status: "ok" or a message saying which FMU failed where and why.
        log: messages the FMUs logged (instance, status, category, message).
        extra: step, algorithm, number of steps.
    """

    t: np.ndarray
    values: dict[str, np.ndarray]
    status: str = "ok"
    log: list[tuple] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.values[key]

    def to_dict(self) -> dict:
        return {"status": self.status, "n_samples": int(len(self.t)), "t_end": float(self.t[-1]) if len(self.t) else None,
                "variables": sorted(self.values), **self.extra}


class _Unit:
    def __init__(self, name: str, path: str, log: list, logging: bool):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave, fmi2CallbackLoggerTYPE

        self.name = name
        self.md = read_model_description(path)
        self.dir = extract(path)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

        def logger(env, inst, status, cat, msg):
            log.append((name, int(status), cat.decode(errors="replace") if cat else "",
                        msg.decode(errors="replace") if msg else ""))

        self._cb = fmi2CallbackLoggerTYPE(logger)
        from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE
        from fmpy import calloc, free

        cbs = fmi2CallbackFunctions()
        cbs.logger = self._cb
        cbs.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cbs.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cbs = cbs
        _KEEP_ALIVE.append((self._cb, cbs, log))
        self.slave.instantiate(loggingOn=logging, callbacks=cbs)

    def vr(self, var: str) -> int:
        if var not in self.vars:
            raise ParameterError(f"FMU '{self.name}' has no variable '{var}' (variables: {', '.join(self.vars)})")
        return self.vars[var].valueReference

    def set_start(self, values: Mapping[str, Any]) -> None:
        for k, val in values.items():
            v = self.vars.get(k)
            if v is None:
                raise ParameterError(f"FMU '{self.name}' has no variable '{k}' (variables: {', '.join(self.vars)})")
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [float(val)])
            elif v.type == "Integer":
                self.slave.setInteger([v.valueReference], [int(val)])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [bool(val)])

    def close(self) -> None:
        try:
            self.slave.terminate()
        except Exception:
            pass
        try:
            self.slave.freeInstance()
        except Exception:
            pass
        import shutil
        shutil.rmtree(self.dir, ignore_errors=True)


def _split(ref: str) -> tuple[str, str]:
    if "." not in ref:
        raise ParameterError(f"connection end '{ref}' must be 'fmu.variable'")
    a, b = ref.split(".", 1)
    return a, b


def cosimulate(fmus: Mapping[str, str | Path], connections: Sequence[tuple[str, str]], *, t_end: float,
               step: float, start_values: Mapping[str, Mapping[str, Any]] | None = None,
               record: Sequence[str] | None = None, algorithm: str = "jacobi", t0: float = 0.0,
               logging: bool = True) -> CosimResult:
    """Co-simulate several FMI 2.0 co-simulation FMUs with a fixed communication step.

    Args:
        fmus: instance name -> path of the ``.fmu``.
        connections: ``("src.output", "dst.input")`` pairs (Real variables).
        t_end: end time [s]; t0 the start time.
        step: communication step [s], > 0.
        start_values: instance name -> {variable: start value} (parameters, inputs).
        record: ``"fmu.variable"`` names to record (default: every Real output of every FMU).
        algorithm: ``"jacobi"`` or ``"gauss-seidel"`` (the order of ``fmus``).
        logging: turn FMU logging on (messages in :attr:`CosimResult.log`).

    Returns:
        :class:`CosimResult`; if an FMU fails the run stops and ``status`` names it, the time and
        the FMI call (the results up to there are kept).

    Raises:
        ParameterError: unknown FMU/variable names, a bad step or algorithm.
    """
    if algorithm not in ("jacobi", "gauss-seidel"):
        raise ParameterError(f"algorithm '{algorithm}' is not 'jacobi' or 'gauss-seidel'")
    if not (math.isfinite(step) and step > 0) or not (t_end > t0):
        raise ParameterError(f"need step > 0 and t_end > t0 (got step={step!r}, t0={t0!r}, t_end={t_end!r})")
    from fmpy.fmi1 import FMICallException

    log: list = []
    units: dict[str, _Unit] = {}
    status = "ok"
    try:
        for name, path in fmus.items():
            units[name] = _Unit(name, str(path), log, logging)
        conns = []
        for src, dst in connections:
            (a, x), (b, y) = _split(src), _split(dst)
            if a not in units or b not in units:
                raise ParameterError(f"connection {src} -> {dst}: unknown FMU (FMUs: {', '.join(units)})")
            conns.append((a, units[a].vr(x), b, units[b].vr(y)))
        if record is None:
            record = [f"{n}.{v.name}" for n, u in units.items() for v in u.md.modelVariables
                      if v.causality == "output" and v.type == "Real"]
        rec = [(r, *_split(r)) for r in record]
        rec_vr = {}
        for r, a, x in rec:
            if a not in units:
                raise ParameterError(f"record '{r}': unknown FMU (FMUs: {', '.join(units)})")
            rec_vr[r] = (a, units[a].vr(x))
        n = int(math.floor((t_end - t0) / step + 1e-9))
        t = t0 + step * np.arange(n + 1)
        out = {r: np.full(n + 1, np.nan) for r, _, _ in rec}
        for name, u in units.items():
            u.slave.setupExperiment(startTime=t0, stopTime=t_end)
            u.slave.enterInitializationMode()
            u.set_start((start_values or {}).get(name, {}))
        # inputs at t0 from the outputs of the start values (one Jacobi sweep)
        for name, u in units.items():
            u.slave.exitInitializationMode()
        # value references batched at set-up: one getReal per source FMU and one setReal per
        # destination per exchange, one getReal per FMU per sample (per-variable FMI calls cost ~6x)
        by_dst: dict[str, dict[str, tuple[list, list]]] = {}
        for a, ovr, b, ivr in conns:
            src = by_dst.setdefault(b, {}).setdefault(a, ([], []))
            src[0].append(ovr)
            src[1].append(ivr)
        rec_by_fmu: dict[str, tuple[list, list]] = {}
        for r, (a, vr) in rec_vr.items():
            rec_by_fmu.setdefault(a, ([], []))[0].append(vr)
            rec_by_fmu[a][1].append(r)

        def exchange(dst: str) -> None:
            for a, (ovrs, ivrs) in by_dst.get(dst, {}).items():
                units[dst].slave.setReal(ivrs, units[a].slave.getReal(ovrs))

        def sample(i: int) -> None:
            for a, (vrs, names) in rec_by_fmu.items():
                for r, val in zip(names, units[a].slave.getReal(vrs)):
                    out[r][i] = val

        if algorithm == "jacobi":
            for name in units:
                exchange(name)
        sample(0)
        i = 0
        try:
            for i in range(1, n + 1):
                tc = t[i - 1]
                if algorithm == "jacobi":
                    for name, u in units.items():
                        u.slave.doStep(currentCommunicationPoint=tc, communicationStepSize=t[i] - tc)
                    for name in units:
                        exchange(name)
                else:
                    for name, u in units.items():
                        exchange(name)
                        u.slave.doStep(currentCommunicationPoint=tc, communicationStepSize=t[i] - tc)
                sample(i)
        except FMICallException as exc:
            msgs = [m for m in log if m[1] >= 2]
            status = (f"stopped at t={t[i - 1]:g}: {exc}" + (f"; last FMU message ({msgs[-1][0]}): {msgs[-1][3]}"
                                                           if msgs else ""))
            t = t[:i]
            out = {k: v[:i] for k, v in out.items()}
    finally:
        for u in units.values():
            u.close()
    return CosimResult(t, out, status, log, {"step": step, "algorithm": algorithm, "n_steps": len(t) - 1})
