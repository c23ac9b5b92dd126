"""Verdict wall time, serial vs a two-worker Dask LocalCluster (issue 17 item 5), side by side in one run.

The verdict of the delay tyre on the caster (examples/scenarios/delay_tyre_on_caster.toml, car.v in
0.55:0.75) at the macro steps 8e-5 and 4e-5 s.  By default with the pythonfmu FMUs: a single run then
takes about 2 s at the coarser step and 4 s at the finer one on an idle core (printed below), i.e. a
verdict whose runs take >= 2 s, the case issue 17 sets the target for; ``--runtime auto`` (the
scenario's own: native C FMUs where a compiler is found) gives runs of about 0.3 and 0.6 s, where
Dask's cost per task weighs more.
Serial: regula falsi, one run at a time in this process, one step after the other.  Dask: k = 2
points per round, the two steps overlapped (shimmy_fmu.harness.verdict._search_steps_parallel),
each point and the amplitude run a task, on a LocalCluster of two worker processes (its start-up
and one warm-up run on each worker -- imports, FMU files, first instantiation -- are timed
separately and not included).

Prints both wall times, the speed-up, the runs and rounds of each, whether the onsets agree within
the stated uncertainty, the Dask rounds' runs per step, and the schedule's ideal on two idle cores
(a critical path from the serial runs' own mean times per step, not a measurement), with the load
average before and after: on a shared machine the measured speed-up is what the load left.

Run: python benchmarks/bench_verdict.py [--quick] [--repeat N] [--runtime pythonfmu|native|auto]
(--quick: steps 1e-3, 5e-4; --repeat: N pairs of verdicts, serial then Dask, on one warmed-up cluster;
--runtime: the runtime of both FMUs, default pythonfmu)
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "examples" / "scenarios" / "delay_tyre_on_caster.toml"


def _load() -> str:
    return "{:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def _schedule(a, b, steps) -> tuple[dict, float, float]:
    """The schedule's ideal on two idle cores (a critical path, not a measurement; on a shared
    machine the measured figure is what the load left): every run costs the serial verdict's mean
    run time at its step; each Dask round's runs are placed as the evaluator places them (longest
    first onto the least-loaded worker) and a round lasts as long as its busiest worker.
    Returns (mean run time per step, serial, Dask critical path)."""
    T = {h: [r.wall_s for srch in a.searches for r in srch.runs if r.step == h] for h in steps}
    T = {h: sum(v) / len(v) for h, v in T.items() if v}
    serial_cp = sum(T[p[1]] for r in a.schedule for p in r)
    dask_cp = 0.0
    for r in b.schedule:
        load = [0.0, 0.0]
        for p in sorted(r, key=lambda p: p[1]):
            load[load.index(min(load))] += T[p[1]]
        dask_cp += max(load)
    return T, serial_cp, dask_cp


def main(quick: bool = False, repeat: int = 1, runtime: str | None = None) -> dict:
    """Warm up, then ``repeat`` pairs of verdicts (serial, then Dask), each pair printed."""
    from shimmy_fmu.harness import load_scenario
    from shimmy_fmu.harness.sweep import dask_evaluator
    from shimmy_fmu.harness.verdict import analytic_onset, run_rate, shimmy_verdict

    steps = [1e-3, 5e-4] if quick else [8e-5, 4e-5]
    s = load_scenario(SCEN)
    if runtime is not None:
        for fs in s.fmus.values():
            fs.runtime = runtime
    print(f"FMU runtime: {', '.join(f'{n} {fs.runtime}' for n, fs in s.fmus.items())}")
    t = time.perf_counter()
    one = run_rate(s, "car.v", 0.65, steps[0])      # also builds/warms the FMU cache
    t_one = time.perf_counter() - t
    print(f"one run at step {steps[0]:g} s: {t_one:.2f} s (status {one.status})")
    # both verdicts compare with the in-process analysis: its first call (imports, compilation)
    # would otherwise count against whichever verdict runs first
    t = time.perf_counter()
    analytic_onset(s, "car.v", 0.55, 0.75)
    print(f"analysis warmed up in {time.perf_counter() - t:.1f} s (not included)")
    t = time.perf_counter()
    ev, close = dask_evaluator(s, "car.v", workers=2)
    tc = time.perf_counter() - t
    out = []
    try:
        tw = ev.warm_up((0.6, steps[0], 1.0))     # every worker imports and loads the FMUs once
        print(f"Dask LocalCluster of 2 workers started in {tc:.1f} s, warmed up in {tw:.1f} s (not included)")
        for i in range(repeat):
            load0 = _load()
            t = time.perf_counter()
            a = shimmy_verdict(s, "car.v", 0.55, 0.75, steps=steps)
            ts = time.perf_counter() - t
            load1 = _load()
            t = time.perf_counter()
            b = shimmy_verdict(s, "car.v", 0.55, 0.75, steps=steps, evaluator=ev)
            td = time.perf_counter() - t
            load2 = _load()
            out.append(_report(i + 1, a, b, ts, td, steps, (load0, load1, load2)))
    finally:
        close()
    if repeat > 1:
        sp = [r["speedup"] for r in out]
        print(f"measured speed-ups of the {repeat} pairs: {', '.join(f'{x:.2f}x' for x in sp)} "
              f"(median {statistics.median(sp):.2f}x)")
    return {"one_run_s": t_one, "pairs": out}


def _report(i, a, b, ts, td, steps, loads) -> dict:
    runs = [sum(len(r) for r in v.schedule) for v in (a, b)]
    agree = abs(a.onset - b.onset) <= max(a.uncertainty, b.uncertainty)
    print(f"pair {i}: load (1/5/15 min, {os.cpu_count()} cores) before serial {loads[0]}, before Dask {loads[1]}, "
          f"after {loads[2]}")
    print(f"  serial:  onset {a.onset:.6g} ± {a.uncertainty:.2g}, {runs[0]} runs in {a.rounds} rounds, {ts:.1f} s")
    print(f"  Dask x2: onset {b.onset:.6g} ± {b.uncertainty:.2g}, {runs[1]} runs in {b.rounds} rounds, {td:.1f} s")
    print(f"  measured speed-up {ts / td:.2f}x; onsets agree within the stated uncertainty: {agree} "
          f"(difference {abs(a.onset - b.onset):.2g})")

    def _round(r):
        n = {h: sum(1 for p in r if p[1] == h and p[2] == 1.0) for h in steps}
        amp = " + amplitude" if any(p[2] != 1.0 for p in r) else ""
        return ", ".join(f"{n[h]} at {h:g} s" for h in steps if n[h]) + amp

    print("  Dask rounds: " + "; ".join(_round(r) for r in b.schedule))
    T, serial_cp, dask_cp = _schedule(a, b, steps)
    print(f"  schedule on two idle cores (runs of {', '.join(f'{T[h]:.2f} s at {h:g} s' for h in steps)}): serial "
          f"{serial_cp:.1f} s in {a.rounds} rounds, Dask x2 {dask_cp:.1f} s in {b.rounds} rounds (critical path): "
          f"ideal ratio {serial_cp / dask_cp:.2f}x")
    return {"serial_s": ts, "dask_s": td, "speedup": ts / td, "agree": agree, "schedule_ideal": serial_cp / dask_cp,
            "runs": runs, "rounds": [a.rounds, b.rounds], "loads": loads}


def _args(argv) -> dict:
    """--quick, --repeat N and --runtime R; anything else: one line on stderr, exit 2."""
    out, it = {"quick": False, "repeat": 1, "runtime": "pythonfmu"}, iter(argv)
    for a in it:
        if a == "--quick":
            out["quick"] = True
        elif a == "--runtime":
            v = next(it, None)
            if v not in ("pythonfmu", "native", "auto"):
                print(f"bench_verdict: --runtime is one of pythonfmu, native, auto, got {v!r}", file=sys.stderr)
                sys.exit(2)
            out["runtime"] = v
        elif a == "--repeat":
            v = next(it, None)
            if v is None or not v.isdigit() or int(v) < 1:
                print(f"bench_verdict: --repeat needs a whole number >= 1, got {v!r}", file=sys.stderr)
                sys.exit(2)
            out["repeat"] = int(v)
        else:
            print(f"bench_verdict: unknown argument {a!r} (use --quick, --repeat N, --runtime R)", file=sys.stderr)
            sys.exit(2)
    return out


if __name__ == "__main__":
    main(**_args(sys.argv[1:]))
