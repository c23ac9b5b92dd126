"""Benchmark: cost of event location per switch, relative to a step without an event.

Run:  python benchmarks/bench_events.py
Prints, measured side by side in this run:
1. harmonic oscillator with a non-terminal event on x = 0: mean time of steps that contain an
   event (root located on the dense output to 1e-12 s) over steps that do not;
2. the same for the rolling rigid wheel (event on the section ψ = 0);
3. the rolling/sliding wheel: wall time of one mode switch (root + contact transition, including
   the slip-start solve and the tight slip sub-integration) over one ordinary step.
Writes nothing.
"""

from __future__ import annotations

import time

import numpy as np

from shimmy_fmu.analysis.simulate import HybridSimulator, _options, simulate
from shimmy_fmu.equations import get_model
from shimmy_fmu.runtime.integrator import DormandPrince, Event


def _step_timing(f, x0, events, t_end, rtol=1e-8, atol=1e-10):
    s = DormandPrince(f, 0.0, x0, rtol=rtol, atol=atol, events=events)
    with_ev, without = [], []
    while s.t < t_end:
        t0 = time.perf_counter()
        hits = s.step(t_end)
        dt = time.perf_counter() - t0
        (with_ev if hits else without).append(dt)
    return np.array(with_ev), np.array(without)


def main() -> None:
    print("event location cost per switch (ratio = mean step time with event / without)")
    osc = lambda t, x: np.array([x[1], -x[0]])  # noqa: E731
    ev = [Event("x0", lambda t, x: x[0], 0, False)]
    w, wo = _step_timing(osc, [1.0, 0.0], ev, 400.0)
    print(f"  oscillator (n=2)        : {len(w):5d} event steps {1e6 * w.mean():8.1f} us, "
          f"{len(wo):6d} plain steps {1e6 * wo.mean():7.1f} us, ratio {w.mean() / wo.mean():5.2f}")

    m = get_model("rigid-wheel")
    v = m.resolve({"l": 0.14})
    sim = HybridSimulator(m, v, None, _options({"switching": False}))
    fr = sim.fns["rolling"]
    ev = [Event("section", lambda t, x: x[0], +1, False)]
    w, wo = _step_timing(fr.rhs, [0.0, 1.0, 0.0], ev, 20.0)
    print(f"  rolling wheel (n=3)     : {len(w):5d} event steps {1e6 * w.mean():8.1f} us, "
          f"{len(wo):6d} plain steps {1e6 * wo.mean():7.1f} us, ratio {w.mean() / wo.mean():5.2f}")

    # hybrid: time each transition (root already located by the step) and each ordinary step
    sim = HybridSimulator(m, m.resolve({"l": 0.16}), None, _options({"event_samples": False}))
    trans_t = []
    orig = sim._transition

    def timed(mode, hit):
        t0 = time.perf_counter()
        out = orig(mode, hit)
        trans_t.append(time.perf_counter() - t0)
        return out
    sim._transition = timed
    t0 = time.perf_counter()
    run = sim.run(0.0, np.array([0.0, 8.0, 0.0]), "rolling", 20.0)
    wall = time.perf_counter() - t0
    n_sw = len(run["events"])
    step_t = (wall - sum(trans_t)) / max(run["n_steps"], 1)
    print(f"  hybrid wheel, 20 s      : {n_sw} switches, {run['n_steps']} steps, wall {wall:.2f} s; "
          f"per step {1e6 * step_t:.0f} us, per transition {1e3 * np.mean(trans_t):.2f} ms "
          f"(= {np.mean(trans_t) / step_t:.1f} steps)")
    t0 = time.perf_counter()
    r = simulate(m, {"l": 0.16}, init={"psi": 0.9}, t_end=3.5, options={"dt_out": 0.01})
    print(f"  simulate(rigid-wheel, 3.5 s, dt_out 0.01): {time.perf_counter() - t0:.2f} s, "
          f"{len(r.events)} events, {r.extra['n_steps']} steps")


if __name__ == "__main__":
    main()
