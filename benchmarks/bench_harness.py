"""Co-simulation harness overhead per macro step, against the bare FMI calls of the same FMUs.

The towed wheel (creep tyre FMU + caster vehicle FMU, both built in this run; l = 0.21, h = 1e-4)
is stepped N times:

* **bare**: the minimal Gauss–Seidel loop a user would write on fmpy's raw FMI functions with
  prebuilt ctypes arrays: car doStep, car getReal (5 outputs), tyre setReal, tyre doStep, tyre
  getReal (2), car setReal; nothing recorded.  Also ``doStep`` alone (inputs never set) for the
  FMUs' own cost.
* **harness**: ``run_scenario`` of the same scenario, Gauss–Seidel and Jacobi, recording three
  variables every step in memory, and with the CSV streamed to disk; its stepping loop is timed
  (``CosimResult.extra["loop_cpu_s"]``: set-up and FMU instantiation excluded, as in the bare
  loop).  Times are CPU times of this process (``time.process_time``): the machine is shared, and
  wall times of a CPU-bound loop then measure the neighbours.
* **iterative**: rollback iteration (end values, tolerance 1e-8), cost per macro step and mean
  iterations per step; and the cost of one getFMUstate + setFMUstate pair of both FMUs.

The same for two C probe FMUs (tests/c_fmu/probe.c, near-zero doStep cost): the harness's own
per-step floor.  Target (issue 10 sec. 7): harness <= 1.3x bare.  Best of 3 runs each.

Run: python benchmarks/bench_harness.py [--quick]
"""

from __future__ import annotations

import argparse
import ctypes
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def bare_loop(paths: dict, n: int, h: float, start: dict, do_set: bool = True) -> float:
    """µs per macro step of the minimal Gauss-Seidel loop on raw FMI functions (car, then tyre)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

    units = {}
    for name, p in paths.items():
        md = read_model_description(str(p))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(p)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for k, v in start.get(name, {}).items():
            s.setReal([vr[k]], [v])
        s.exitInitializationMode()
        units[name] = (s, vr)
    car, cvr = units["car"]
    tyre, tvr = units["tyre"]
    c_out = ["vx", "y", "vy", "yaw", "yaw_rate"]
    t_out = ["Fy", "Mz"]

    def arr(t, xs):
        return (t * len(xs))(*xs)

    c_ovr, c_ov = arr(fmi2ValueReference, [cvr[x] for x in c_out]), (fmi2Real * 5)()
    t_ivr = arr(fmi2ValueReference, [tvr[x] for x in c_out])
    t_ovr, t_ov = arr(fmi2ValueReference, [tvr[x] for x in t_out]), (fmi2Real * 2)()
    c_ivr = arr(fmi2ValueReference, [cvr[x] for x in t_out])
    fc, ft = car._functions, tyre._functions
    c_step, c_get, c_set = fc["fmi2DoStep"], fc["fmi2GetReal"], fc["fmi2SetReal"]
    t_step, t_get, t_set = ft["fmi2DoStep"], ft["fmi2GetReal"], ft["fmi2SetReal"]
    cc, tc = car.component, tyre.component
    t0 = time.process_time()
    t = 0.0
    if do_set:
        for i in range(n):
            t = i * h
            c_step(cc, t, h, 1)
            c_get(cc, c_ovr, 5, c_ov)
            t_set(tc, t_ivr, 5, c_ov)
            t_step(tc, t, h, 1)
            t_get(tc, t_ovr, 2, t_ov)
            c_set(cc, c_ivr, 2, t_ov)
    else:
        for i in range(n):
            t = i * h
            c_step(cc, t, h, 1)
            t_step(tc, t, h, 1)
    dt = time.process_time() - t0
    for s, _ in units.values():
        s.terminate()
        s.freeInstance()
    return dt / n * 1e6


def state_pair_cost(paths: dict, n: int = 2000) -> float:
    """µs for getFMUstate + setFMUstate of both FMUs (what one rollback iteration adds)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2FMUstate

    slaves = []
    for name, p in paths.items():
        md = read_model_description(str(p))
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(p)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        s.doStep(0.0, 1e-4)
        slaves.append(s)
    states = [fmi2FMUstate() for _ in slaves]
    t0 = time.process_time()
    for _ in range(n):
        for s, st in zip(slaves, states):
            s._functions["fmi2GetFMUstate"](s.component, ctypes.byref(st))
            s._functions["fmi2SetFMUstate"](s.component, st)
    dt = time.process_time() - t0
    for s, st in zip(slaves, states):
        s._functions["fmi2FreeFMUstate"](s.component, ctypes.byref(st))
        s.terminate()
        s.freeInstance()
    return dt / n * 1e6


def harness(d: dict, cache: Path, out: Path | None = None, **kw):
    from shimmy_fmu.harness import load_scenario, run_scenario
    r = run_scenario(load_scenario(d, cache_dir=cache, **kw), out_dir=out)
    assert r.status in ("ok", "warning"), r.message
    return r.extra["loop_cpu_s"] / r.steps * 1e6, r


def best(f, k=3):
    vals = [f() for _ in range(k)]
    return min(v if isinstance(v, float) else v[0] for v in vals), (vals[-1][1] if isinstance(vals[-1], tuple) else None)


def main(quick: bool = False) -> dict:
    sys.path.insert(0, str(HERE.parent / "tests"))
    from cosim_common import build_probe, compiler, probe_scenario, towed
    from shimmy_fmu.harness import load_scenario, validate_scenario

    n = 5000 if quick else 20000
    h = 1e-4
    res = {}
    with tempfile.TemporaryDirectory(prefix="bench_harness_") as tmp:
        tmp = Path(tmp)
        cache = tmp / "cache"
        d = towed("gauss-seidel", h, n * h, l=0.21, psi0=0.01)
        d["fmus"]["car"]["start"] = {"l": 0.21, "psi_0": 0.01}
        s = load_scenario(d, cache_dir=cache)
        validate_scenario(s)
        paths = s.fmu_paths()
        start = {"car": {"l": 0.21, "psi_0": 0.01}}
        bare, _ = best(lambda: bare_loop(paths, n, h, start))
        step_only, _ = best(lambda: bare_loop(paths, n, h, start, do_set=False))
        gs, _ = best(lambda: harness(d, cache))
        jac, _ = best(lambda: harness(towed("jacobi", h, n * h, l=0.21, psi0=0.01), cache))
        csv, _ = best(lambda: harness(d, cache, out=tmp / "o"))
        it_d = towed("iterative", h, n * h / 4, l=0.21, psi0=0.01)
        it, r_it = best(lambda: harness(it_d, cache))
        pair = state_pair_cost(paths)
        print(f"towed wheel (creep tyre FMU + caster FMU), h = {h:g} s, {n} macro steps, best of 3:")
        print(f"  doStep only (both FMUs)                 {step_only:8.2f} us/step")
        print(f"  bare Gauss-Seidel loop (raw FMI calls)   {bare:8.2f} us/step")
        print(f"  harness gauss-seidel (3 vars recorded)   {gs:8.2f} us/step   ratio to bare {gs / bare:5.2f}")
        print(f"  harness jacobi                           {jac:8.2f} us/step   ratio to bare {jac / bare:5.2f}")
        print(f"  harness gauss-seidel + streamed CSV      {csv:8.2f} us/step   ratio to bare {csv / bare:5.2f}")
        print(f"  harness iterative (tol 1e-8)             {it:8.2f} us/step   ratio to bare {it / bare:5.2f}; "
              f"{r_it.extra['iterations_mean']:.2f} iterations/step (max {r_it.extra['iterations_max']})")
        print(f"  getFMUstate+setFMUstate, both FMUs       {pair:8.2f} us")
        res.update(bare=bare, step_only=step_only, gs=gs, jacobi=jac, csv=csv, iterative=it, state_pair=pair)
        if compiler() is not None:
            pdir = tmp / "probe"
            p = build_probe(pdir, "probe_bench")
            pd = probe_scenario(p, p, [["a.y", "b.u"], ["b.y", "a.u"]], start_a={"x0": 1.0}, t_end=n * 1e-3,
                                step=1e-3, algorithm="gauss-seidel", order=["a", "b"])
            pd["record"] = ["a.y", "b.y"]
            pgs, _ = best(lambda: harness(pd, cache, base_dir=pdir))
            pb, _ = best(lambda: _bare_probe(p, n))
            print(f"two C probe FMUs (no model cost): bare {pb:6.2f} us/step, harness gauss-seidel {pgs:6.2f} "
                  f"us/step (harness's own floor: {pgs - pb:5.2f} us/step)")
            res.update(probe_bare=pb, probe_gs=pgs)
    return res


def _bare_probe(p, n):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave, fmi2Real, fmi2ValueReference

    md = read_model_description(str(p))
    ss = []
    for name in ("a", "b"):
        s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(p)), modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.exitInitializationMode()
        ss.append(s)
    a, b = ss
    vy = (fmi2ValueReference * 1)(1)
    vu = (fmi2ValueReference * 1)(0)
    buf = (fmi2Real * 1)()
    fa, fb = a._functions, b._functions
    ca, cb = a.component, b.component
    h = 1e-3
    t0 = time.process_time()
    for i in range(n):
        t = i * h
        fa["fmi2DoStep"](ca, t, h, 1)
        fa["fmi2GetReal"](ca, vy, 1, buf)
        fb["fmi2SetReal"](cb, vu, 1, buf)
        fb["fmi2DoStep"](cb, t, h, 1)
        fb["fmi2GetReal"](cb, vy, 1, buf)
        fa["fmi2SetReal"](ca, vu, 1, buf)
    dt = time.process_time() - t0
    for s in ss:
        s.terminate()
        s.freeInstance()
    return dt / n * 1e6


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    main(quick=ap.parse_args().quick)
