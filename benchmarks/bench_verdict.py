"""Verdict wall time and sweep throughput, serial vs a two-worker Dask LocalCluster (issue 10 sec. 7).

Measured side by side in one run:
* the wall time of ``shimmy_verdict`` on examples/scenarios/creep_tyre_on_caster.toml (car.l in
  0.15:0.3, two macro steps 1e-4 and 5e-5) and the number of co-simulation runs it made;
* a sweep of N runs (creep tyre on the caster at 2e-4 s) serial in this process, and on a
  LocalCluster of two worker processes (cluster start-up timed separately), with the ratio.

Run: python benchmarks/bench_verdict.py [--quick]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "examples" / "scenarios" / "creep_tyre_on_caster.toml"


def main(quick: bool = False) -> dict:
    from shimmy_fmu.harness.sweep import _Cluster, scenario_payload, sweep
    from shimmy_fmu.harness.verdict import shimmy_verdict

    out = {}
    t = time.perf_counter()
    v = shimmy_verdict(SCEN, "car.l", 0.15, 0.3, steps=[2e-4] if quick else None)
    out["verdict_s"] = time.perf_counter() - t
    nruns = sum(len(s.runs) for s in v.searches)
    print(f"verdict: onset {v.onset:.6g} ± {v.uncertainty:.2g} (l_cr = a + sigma = 0.2), {nruns} runs, "
          f"{out['verdict_s']:.1f} s wall ({out['verdict_s'] / nruns:.2f} s per run)")
    n = 4 if quick else 8
    vals = [0.16 + 0.01 * i for i in range(n)]
    sweep(SCEN, "car.l", vals[:1], 2e-4, serial=True)   # warm the FMU cache
    t = time.perf_counter()
    a = sweep(SCEN, "car.l", vals, 2e-4, serial=True)
    ts = time.perf_counter() - t
    t = time.perf_counter()
    c = _Cluster(workers=2)
    tc = time.perf_counter() - t
    try:
        payload = scenario_payload(SCEN)
        c.map(payload, "car.l", vals[:2], 2e-4, None)    # workers import and load the FMUs once
        t = time.perf_counter()
        b = c.map(payload, "car.l", vals, 2e-4, None)
        td = time.perf_counter() - t
    finally:
        c.close()
    same = all(x.rate == y.rate for x, y in zip(a, b))
    print(f"sweep of {n} runs: serial {ts:.2f} s ({n / ts:.2f} runs/s); two-worker LocalCluster {td:.2f} s "
          f"({n / td:.2f} runs/s; start-up {tc:.1f} s not included): speed-up {ts / td:.2f}x; results identical: {same}")
    out.update(serial_s=ts, dask_s=td, startup_s=tc, speedup=ts / td, identical=same)
    return out


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
