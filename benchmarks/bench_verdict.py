"""Verdict wall time, serial vs a two-worker Dask LocalCluster (issue 17 item 5), side by side in one run.

The verdict of the delay tyre on the caster (examples/scenarios/delay_tyre_on_caster.toml, car.v in
0.55:0.75) at the macro steps 8e-5 and 4e-5 s: a single run takes about 2 s at the coarser step
and 4 s at the finer one on an idle core (printed below), i.e. a verdict whose runs take >= 2 s.  Serial: regula falsi, one run at a time in this process.  Dask: k-section with k = 2
points per round (regula falsi and inverse quadratic interpolation), each point and the amplitude
run a task, on a LocalCluster of two worker processes (its start-up and one warm-up run on each
worker — imports, FMU files, first instantiation — are timed separately and not included).  Prints both wall times, the speed-up, the runs and
rounds of each, and whether the onsets agree within the stated uncertainty; note the machine load
(``uptime``) beside the figure: the speed-up needs two idle cores.

Run: python benchmarks/bench_verdict.py [--quick]   (--quick: steps 1e-3, 5e-4; runs of ~0.6 s)
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "examples" / "scenarios" / "delay_tyre_on_caster.toml"


def main(quick: bool = False) -> dict:
    from shimmy_fmu.harness import load_scenario
    from shimmy_fmu.harness.sweep import dask_evaluator
    from shimmy_fmu.harness.verdict import run_rate, shimmy_verdict

    steps = [1e-3, 5e-4] if quick else [8e-5, 4e-5]
    s = load_scenario(SCEN)
    t = time.perf_counter()
    one = run_rate(s, "car.v", 0.65, steps[0])      # also builds/warms the FMU cache
    t_one = time.perf_counter() - t
    print(f"one run at step {steps[0]:g} s: {t_one:.2f} s (status {one.status})")
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} (1/5/15 min), "
          f"{os.cpu_count()} cores")
    t = time.perf_counter()
    a = shimmy_verdict(s, "car.v", 0.55, 0.75, steps=steps)
    ts = time.perf_counter() - t
    t = time.perf_counter()
    ev, close = dask_evaluator(s, "car.v", workers=2)
    tc = time.perf_counter() - t
    try:
        tw = ev.warm_up((0.6, steps[0], 1.0))     # every worker imports and loads the FMUs once
        print(f"workers warmed up in {tw:.1f} s (not included)")
        t = time.perf_counter()
        b = shimmy_verdict(s, "car.v", 0.55, 0.75, steps=steps, evaluator=ev)
        td = time.perf_counter() - t
    finally:
        close()
    runs = [sum(len(x.runs) for x in v.searches) + 1 for v in (a, b)]
    agree = abs(a.onset - b.onset) <= max(a.uncertainty, b.uncertainty)
    print(f"serial:  onset {a.onset:.6g} ± {a.uncertainty:.2g}, {runs[0]} runs in {a.rounds} rounds, {ts:.1f} s")
    print(f"Dask x2: onset {b.onset:.6g} ± {b.uncertainty:.2g}, {runs[1]} runs in {b.rounds} rounds, {td:.1f} s "
          f"(cluster start-up {tc:.1f} s not included)")
    print(f"speed-up {ts / td:.2f}x; onsets agree within the stated uncertainty: {agree} "
          f"(difference {abs(a.onset - b.onset):.2g})")
    # what two idle cores give for the Dask verdict's rounds, from the serial runs' own times
    # (a schedule estimate, not a measurement: on a shared machine the measured figure above is
    # what the load left): k = 2 tasks per round of one step; the amplitude run (coarse step)
    # beside the finer step's first round
    th = [r.wall_s for r in a.searches[0].runs]
    th2 = [r.wall_s for r in a.searches[1].runs]
    T1, T2 = sum(th) / len(th), sum(th2) / len(th2)
    r1, r2 = b.searches[0].rounds, b.searches[1].rounds
    est = r1 * T1 + (T2 + T1) + (r2 - 1) * T2
    serial_work = sum(th) + sum(th2) + T1
    print(f"schedule estimate on two idle cores: {serial_work:.1f} s of serial runs vs {est:.1f} s for "
          f"{r1} + {r2} rounds: {serial_work / est:.2f}x (runs of {T1:.2f} s and {T2:.2f} s)")
    print(f"load after: {os.getloadavg()[0]:.2f}")
    return {"one_run_s": t_one, "serial_s": ts, "dask_s": td, "speedup": ts / td, "agree": agree,
            "schedule_estimate": serial_work / est}


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
