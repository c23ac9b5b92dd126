"""What the object cache of FMU builds saves (fmu_build/objcache.py): the same builds with an empty cache and
with the objects of the first round, side by side in one run.

    python benchmarks/bench_build_cache.py [--rounds 3]

Builds, per round, the native FMU of the rigid wheel, the creep-tyre towed wheel and the delay-tyre tyre
kind, and the pythonfmu FMU of the creep-tyre towed wheel (linux64 only).  "cold": a fresh, empty cache
folder for every build (every file compiled); "rebuild": the same build again into the cache of the cold
one (what a second build of the same model, kind and parameters compiles: its identity only);
"other parameters": the pythonfmu build with another caster length, and the native rigid wheel with
another one (parameters are start values: the generated functions, and for pythonfmu also the shim, are
reused); "cold, serial": the cold build with one compiler at a time (its misses are otherwise compiled side by
side, one compiler per core).  It prints the median wall time of each, the ratios cold serial : cold and
cold : cached, and the compile counts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    from shimmy_fmu.fmu_build import build_fmu, objcache
    from shimmy_fmu.fmu_build.native_build import build_native_fmu

    cases = {
        "native rigid-wheel": (lambda out, p: build_native_fmu("rigid-wheel", p, out_dir=out, win64=False),
                               {"l": 0.3}, {"l": 0.25}),
        "native creep-tyre": (lambda out, p: build_native_fmu("creep-tyre", p, out_dir=out, win64=False),
                              {"l": 0.19}, {"l": 0.25}),
        "native delay-tyre tyre": (lambda out, p: build_native_fmu("delay-tyre", p, kind="tyre", out_dir=out,
                                                                   win64=False), {}, {"a": 0.12}),
        "pythonfmu creep-tyre": (lambda out, p: build_fmu("creep-tyre", p, out_dir=out), {"l": 0.19}, {"l": 0.25}),
    }
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        build_fmu("creep-tyre", out_dir=d / "warmup")          # imports, CasADi, pythonfmu: not timed
        times = {k: {"cold, serial": [], "cold": [], "rebuild": [], "other parameters": []} for k in cases}
        counts = {k: {} for k in cases}
        cores = objcache._cores
        for r in range(args.rounds):
            for name, (build, p, p2) in cases.items():
                # "cold, serial": an empty cache, one compiler at a time (as before the misses were compiled
                # side by side); then "cold" with its own empty cache, one compiler per core
                for what, params in (("cold, serial", p), ("cold", p), ("rebuild", p), ("other parameters", p2)):
                    if what.startswith("cold"):
                        os.environ["SHIMMY_FMU_CACHE"] = str(d / f"cache_{r}_{name}_{what}".replace(" ", "_"))
                    objcache._cores = (lambda: 1) if what == "cold, serial" else cores
                    n0 = objcache.compile_count()
                    t = time.perf_counter()
                    build(d / f"{r}_{name}_{what}".replace(" ", "_").replace(",", ""), params)
                    times[name][what].append(time.perf_counter() - t)
                    counts[name][what] = objcache.compile_count() - n0
        objcache._cores = cores
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; median of {args.rounds} rounds")
    print(f"{'build':24s} {'cold serial s':>13s} {'cold s':>8s} {'ratio':>6s} {'rebuild s':>10s} {'ratio':>6s} "
          f"{'other params s':>15s} {'ratio':>6s}   compiled files (cold / rebuild / other)")
    for name in cases:
        cs, c, rb, op = (statistics.median(times[name][w])
                         for w in ("cold, serial", "cold", "rebuild", "other parameters"))
        n = counts[name]
        print(f"{name:24s} {cs:13.3f} {c:8.3f} {cs / c:6.2f} {rb:10.3f} {c / rb:6.1f} {op:15.3f} {c / op:6.1f}   "
              f"{n['cold']} / {n['rebuild']} / {n['other parameters']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
