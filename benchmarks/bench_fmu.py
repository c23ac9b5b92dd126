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

Then the native C runtime (``build_fmu(..., runtime="native")``, issue 13 §1): the same loops for the
native FMU of each model/kind that has a native component, as ratios against an *empty native C FMU*
(built in the same run: copies values, returns fmi2OK) with as many inputs/outputs, measured
alternately with the FMU, best of 3 (a native doStep costs a few µs, of the order of the noise of
a shared machine), and the pythonfmu FMU's absolute µs beside.  Targets: creep tyre <= 3x, delay tyre <= 10x, rigid wheel <= 10x.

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


# the empty native FMU: a C FMU doing nothing but what every FMI call must (copy values in and out), the
# baseline of the native rows (the cost of fmpy's call into a C library)
_EMPTY_C = r"""
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"
typedef struct { double u[NIN + 1], y[NOUT + 1]; } inst_t;
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type t, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *f, fmi2Boolean vis, fmi2Boolean log) {
  return calloc(1, sizeof(inst_t)); }
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean a, fmi2Real b, fmi2Real d, fmi2Boolean e, fmi2Real g) {
  return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
  inst_t *x = (inst_t *)c; size_t i;
  for (i = 0; i < n; i++) { if (vr[i] >= NIN + NOUT) return fmi2Error; v[i] = vr[i] < NIN ? x->u[vr[i]] : x->y[vr[i] - NIN]; }
  return fmi2OK; }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
  inst_t *x = (inst_t *)c; size_t i;
  for (i = 0; i < n; i++) { if (vr[i] >= NIN) return fmi2Error; x->u[vr[i]] = v[i]; }
  return fmi2OK; }
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nsp) { return fmi2OK; }
#define NOPE(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2Error; }
NOPE(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
NOPE(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
NOPE(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
NOPE(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
NOPE(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
NOPE(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
NOPE(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
NOPE(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
NOPE(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
NOPE(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t *n)
NOPE(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
NOPE(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
NOPE(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference a[], size_t na,
     const fmi2ValueReference b[], size_t nb, const fmi2Real d[], fmi2Real e[])
NOPE(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
     const fmi2Real v[])
NOPE(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
     fmi2Real v[])
NOPE(fmi2CancelStep, fmi2Component c)
NOPE(fmi2GetStatus, fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
NOPE(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
NOPE(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
NOPE(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
NOPE(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind k, fmi2String *v)
"""


def build_empty_native(out: Path, n_in: int, n_out: int) -> Path:
    """An empty native C FMU with n_in inputs and n_out outputs (same compiler flags as the native runtime)."""
    import zipfile

    import fmpy

    from shimmy_fmu.fmu_build import find_compiler
    from shimmy_fmu.fmu_build.native_build import LINUX_FLAGS, NATIVE_FLAGS

    mid = f"empty_native_{n_in}_{n_out}"
    d = out / mid
    (d / "binaries" / "linux64").mkdir(parents=True, exist_ok=True)
    src = d / "empty.c"
    src.write_text(_EMPTY_C)
    inc = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([find_compiler(), *NATIVE_FLAGS, *LINUX_FLAGS, f"-DNIN={n_in}", f"-DNOUT={n_out}", "-I", str(inc),
                    "-o", str(d / "binaries" / "linux64" / f"{mid}.so"), str(src)], check=True, capture_output=True)
    svs = "".join(f'<ScalarVariable name="u{i}" valueReference="{i}" causality="input" variability="continuous">'
                  f'<Real start="0"/></ScalarVariable>' for i in range(n_in))
    svs += "".join(f'<ScalarVariable name="y{i}" valueReference="{n_in + i}" causality="output" '
                   f'variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>' for i in range(n_out))
    outs = "".join(f'<Unknown index="{n_in + i + 1}" dependencies=""/>' for i in range(n_out))
    (d / "modelDescription.xml").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><fmiModelDescription fmiVersion="2.0" modelName="{mid}" '
        f'guid="{{00000000-0000-0000-0000-000000000000}}" variableNamingConvention="flat" numberOfEventIndicators="0">'
        f'<CoSimulation modelIdentifier="{mid}" needsExecutionTool="false" canHandleVariableCommunicationStepSize='
        f'"true"/><ModelVariables>{svs}</ModelVariables><ModelStructure><Outputs>{outs}</Outputs>'
        f'</ModelStructure></fmiModelDescription>')
    fmu = out / f"{mid}.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.write(d / "modelDescription.xml", "modelDescription.xml")
        z.write(d / "binaries" / "linux64" / f"{mid}.so", f"binaries/linux64/{mid}.so")
    return fmu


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

    native_rows = native_section(out, h, n, specs, {name: (a, b) for name, a, _, b, _ in rows})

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
    return {"rows": rows, "native_rows": native_rows, "memory": mem, "simulate_s": wall}


def native_section(out: Path, h: float, n: int, specs, pythonfmu_us: dict) -> list:
    """The native C runtime (build_fmu(..., runtime="native")): the same loops, ratios against an empty
    native C FMU with as many inputs/outputs (same run), and the pythonfmu FMU's absolute µs beside."""
    from shimmy_fmu.fmu_build import build_fmu
    from shimmy_fmu.errors import ParameterError

    print()
    print("native C runtime (runtime='native'), ratios against an empty native C FMU; pythonfmu us beside")
    print(f"{'FMU':26s} {'us/doStep':>10s} {'ratio':>7s} {'pythonfmu':>10s} {'us/(set+step+get)':>18s} {'ratio':>7s} "
          f"{'pythonfmu':>10s}")
    rows = []
    empties, e_us = {}, {}
    for name, r, start, inputs in specs[:5]:
        model, kind = name.split()[0], ("tyre" if name.endswith(" tyre") else "towed-wheel")
        try:
            nat = build_fmu(model, out_dir=out / "native", kind=kind, runtime="native")
        except ParameterError as exc:
            print(f"{name:26s} (no native component: {exc})")
            continue
        sl = Slave(nat.fmu, start)
        key = (len(sl.ins), len(sl.outs))
        if key not in empties:
            empties[key] = Slave(build_empty_native(out, *key))
        e = empties[key]
        time_loop(e, 200, h, False)
        time_loop(sl, 200, h, False)
        # a few µs per call: best of 3, the FMU and its empty twin measured alternately (shared machines)
        us_step = us_full = e_step = e_full = math.inf
        for _ in range(3):
            e_step = min(e_step, time_loop(e, n, h, False))
            us_step = min(us_step, time_loop(sl, n, h, False))
            e_full = min(e_full, time_loop(e, n, h, True))
            us_full = min(us_full, time_loop(sl, n, h, True, inputs))
        e_us[key] = (e_step, e_full)
        py_step, py_full = pythonfmu_us[name]
        rows.append((name, us_step, us_step / e_step, py_step, us_full, us_full / e_full, py_full))
        print(f"{name:26s} {us_step:10.2f} {us_step / e_step:7.1f} {py_step:10.1f} {us_full:18.2f} "
              f"{us_full / e_full:7.1f} {py_full:10.1f}")
    for key, (a, b) in e_us.items():
        print(f"{'empty native %d in/%d out' % key:26s} {a:10.2f} {1.0:7.1f} {'':>10s} {b:18.2f} {1.0:7.1f}")
    print("targets (issue 13 section 1, per 1 ms doStep): creep tyre <= 3x, delay tyre <= 10x, rigid wheel <= 10x")
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps (2000 per timing, 1e5 for memory)")
    main(quick=ap.parse_args().quick)
