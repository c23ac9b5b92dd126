"""Cost of a doStep of every shimmy-fmu FMU, as a ratio against an empty pythonfmu slave (same run).

For each FMU (rigid-wheel, creep-tyre and delay-tyre towed-wheel; creep-tyre and delay-tyre tyre)
and for an empty pythonfmu slave built in the same run, fmpy's low-level FMU2Slave loop is timed
at a communication step of 1 ms:

* ``doStep`` only (inputs constant), and
* the realistic loop: one batched ``setReal`` of the inputs, ``doStep``, one batched ``getReal`` of
  the outputs (the empty slave with as many inputs/outputs).  For the tyre FMUs the inputs change
  every step (a slowly yawing wheel carrier), so the integrator restarts at every step.

Targets (issue 6 §8): <= 5x for creep-tyre, <= 20x for delay-tyre at its default contact-line
resolution.  The default builds: the creep-tyre FMUs get the compiled Dormand–Prince
(``stepper="auto"`` -> ``"c"``, the integrator the in-process ``simulate`` runs for them), the
rigid wheel the Python one (modes, events).  Variants: ``[python]`` = ``build_fmu(...,
stepper="python")`` (the runtime's Python Dormand–Prince, for comparison); ``dt=1ms`` = the delay
tyre with ``dt_max`` = 1 ms (one RK4 step per doStep instead of the in-process step rule, 4 steps
at the defaults).  The towed wheels start near straight running (ψ0 = 0.01; the delay tyre at
ψ0 = 0: its fixed-step cost does not depend on the amplitude).  Then the in-process ``simulate``
of creep-tyre (2 s, samples every 1 ms) with ``stepper="c"`` and ``"python"`` (warm compile cache:
best of 3).  Then the memory test: the delay-tyre tyre FMU (the one with an unbounded-looking
history) runs 10^6 steps (``--quick``: 10^5); the serialised FMU state (all hidden state, including
the contact memory) and the process's resident memory are printed after 10^3 and after the last step.

Run: python benchmarks/bench_fmu.py [--quick]        (FMUs go to a temporary directory)
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_EMPTY = '''
from pythonfmu import Fmi2Slave, Real, Fmi2Causality, Fmi2Variability


class {name}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
{regs}

    def do_step(self, current_time, step_size):
        return True
'''


def build_empty(out: Path, n_in: int, n_out: int) -> Path:
    name = f"empty_{n_in}_{n_out}"
    regs = []
    for i in range(n_in):
        regs.append(f"        self.u{i} = 0.0\n        self.register_variable(Real('u{i}', causality=Fmi2Causality.input, "
                    f"variability=Fmi2Variability.continuous))")
    for i in range(n_out):
        regs.append(f"        self.y{i} = 0.0\n        self.register_variable(Real('y{i}', causality=Fmi2Causality.output, "
                    f"variability=Fmi2Variability.continuous))")
    src = out / f"{name}.py"
    src.write_text(_EMPTY.format(name=name, regs="\n".join(regs)))
    subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(src), "-d", str(out)], check=True,
                   capture_output=True)
    return out / f"{name}.fmu"


class Slave:
    def __init__(self, path: Path, start: dict | None = None):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.ins = [v.valueReference for v in self.md.modelVariables if v.causality == "input"]
        self.in_start = [float(v.start) for v in self.md.modelVariables if v.causality == "input"]
        self.outs = [v.valueReference for v in self.md.modelVariables if v.causality == "output" and v.type == "Real"]
        self.s = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path)),
                           modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="bench")
        self.s.instantiate()
        self.s.setupExperiment(startTime=0.0)
        self.s.enterInitializationMode()
        for k, v in (start or {}).items():
            self.s.setReal([self.vr[k]], [float(v)])
            if k in self.vr and self.md.modelVariables[[x.name for x in self.md.modelVariables].index(k)].causality == "input":
                self.in_start[self.ins.index(self.vr[k])] = float(v)
        self.s.exitInitializationMode()
        self.t = 0.0


def time_loop(sl: Slave, n: int, h: float, exchange: bool, inputs=None) -> float:
    s, t = sl.s, sl.t
    ins, outs = sl.ins, sl.outs
    vals = list(sl.in_start)
    t0 = time.perf_counter()
    if exchange:
        for k in range(n):
            if inputs is not None:
                vals = inputs(t)
            s.setReal(ins, vals)
            s.doStep(t, h)
            s.getReal(outs)
            t += h
    else:
        for k in range(n):
            s.doStep(t, h)
            t += h
    sl.t = t
    return (time.perf_counter() - t0) / n * 1e6


def _stepper_of(fmu: Path) -> str:
    import json
    import zipfile

    with zipfile.ZipFile(fmu) as z:
        name = next(n for n in z.namelist() if n.endswith("/spec.json"))
        return json.loads(z.read(name)).get("stepper", "?")


def rss_kib() -> int:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    import resource
    return pages * resource.getpagesize() // 1024


def main(quick: bool = False) -> dict:
    from shimmy_fmu.fmu_build import build_fmu

    h = 1e-3
    n = 2000 if quick else 20000
    out = Path(tempfile.mkdtemp(prefix="bench_fmu_"))
    specs = [
        ("rigid-wheel towed-wheel", build_fmu("rigid-wheel", out_dir=out), {"psi_0": 0.01}, None),
        ("creep-tyre towed-wheel", build_fmu("creep-tyre", out_dir=out), {"psi_0": 0.01}, None),
        ("delay-tyre towed-wheel", build_fmu("delay-tyre", out_dir=out), {"psi_0": 0.0}, None),
        ("creep-tyre tyre", build_fmu("creep-tyre", kind="tyre", out_dir=out), {"vx": 10.0},
         lambda t: [10.0, 0.0, 0.0, 0.01 * math.sin(20 * t), 0.2 * math.cos(20 * t)]),
        ("delay-tyre tyre", build_fmu("delay-tyre", kind="tyre", out_dir=out), {"vx": 1.0},
         lambda t: [1.0, 0.0, 0.0, 0.01 * math.sin(20 * t), 0.2 * math.cos(20 * t)]),
        # variants: the Python stepper (stepper="python") and the delay tyre with one RK4 step per 1 ms
        ("creep-tyre towed [python]", build_fmu("creep-tyre", out_dir=out / "py", stepper="python"),
         {"psi_0": 0.01}, None),
        ("creep-tyre tyre [python]", build_fmu("creep-tyre", kind="tyre", out_dir=out / "py", stepper="python"),
         {"vx": 10.0}, lambda t: [10.0, 0.0, 0.0, 0.01 * math.sin(20 * t), 0.2 * math.cos(20 * t)]),
        ("delay-tyre towed dt=1ms", build_fmu("delay-tyre", out_dir=out / "dt"), {"psi_0": 0.0, "dt_max": 1e-3},
         None),
    ]
    rows = []
    empties = {}
    print(f"doStep at h = {h * 1e3:g} ms, {n} steps per measurement (fmpy FMU2Slave loop)")
    print(f"{'FMU':26s} {'us/doStep':>10s} {'ratio':>7s} {'us/(set+step+get)':>18s} {'ratio':>7s}")
    for name, r, start, inputs in specs:
        sl = Slave(r.fmu, start)
        key = (len(sl.ins), len(sl.outs))
        if key not in empties:
            e = Slave(build_empty(out, *key))
            time_loop(e, 200, h, False)
            empties[key] = (time_loop(e, n, h, False), time_loop(e, n, h, True))
        e_step, e_full = empties[key]
        time_loop(sl, 200, h, False)
        us_step = time_loop(sl, n, h, False)
        us_full = time_loop(sl, n, h, True, inputs)
        rows.append((name, us_step, us_step / e_step, us_full, us_full / e_full))
        print(f"{name:26s} {us_step:10.1f} {us_step / e_step:7.1f} {us_full:18.1f} {us_full / e_full:7.1f}")
    for key, (a, b) in empties.items():
        print(f"{'empty slave %d in/%d out' % key:26s} {a:10.2f} {1.0:7.1f} {b:18.2f} {1.0:7.1f}")
    print("targets: creep-tyre <= 5x, delay-tyre <= 20x (issue 6 section 8)")
    print("FMU integrators: " + ", ".join(f"{name}: {_stepper_of(r.fmu)}" for name, r, _, _ in specs
                                          if name.startswith(("creep", "rigid"))))

    # in-process simulate, compiled vs Python Dormand-Prince (same method; warm cache: first call compiles)
    from shimmy_fmu.analysis.simulate import simulate

    wall = {}
    for st in ("c", "python"):
        best = math.inf
        for _ in range(3):
            t0 = time.perf_counter()
            r = simulate("creep-tyre", init={"psi": 0.01}, t_end=2.0, options={"dt_out": 1e-3, "stepper": st})
            best = min(best, time.perf_counter() - t0) if r.extra["stepper"] == st else math.nan
        wall[st] = best
    print(f"simulate creep-tyre 2 s, dt_out 1 ms: stepper c {wall['c'] * 1e3:.1f} ms, python "
          f"{wall['python'] * 1e3:.1f} ms, ratio python/c {wall['python'] / wall['c']:.1f}")

    # memory: long run of the delay-tyre tyre FMU
    n_long = 10**5 if quick else 10**6
    sl = Slave(specs[4][1].fmu, {"vx": 1.0})  # the delay-tyre tyre FMU
    feed = specs[4][3]
    mem = {}
    t0 = time.perf_counter()
    done = 0
    for target in (10**3, n_long):
        while done < target:
            sl.s.setReal(sl.ins, feed(sl.t))
            sl.s.doStep(sl.t, h)
            sl.t += h
            done += 1
        st = sl.s.getFMUstate()
        size = len(sl.s.serializeFMUstate(st))
        sl.s.freeFMUstate(st)
        mem[target] = (size, rss_kib())
    print(f"delay-tyre tyre FMU, {n_long} steps in {time.perf_counter() - t0:.1f} s:")
    for k, (size, rss) in mem.items():
        print(f"  after {k:>8d} steps: serialised FMU state {size:7d} bytes, process RSS {rss:8d} KiB")
    return {"rows": rows, "memory": mem, "simulate_s": wall}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (2000 per timing, 1e5 for memory)")
    main(quick=ap.parse_args().quick)
