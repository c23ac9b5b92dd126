"""Benchmark: the stretched-string tyre (``string-tyre``) beside the delay tyre, one run.

Prints, side by side on one core (BLAS threads 1, CPU affinity pinned), at the same physical
points (a = 0.1 m, c = 1e5 N/m², I_A = 1 kg m², σ = 0.1 m for the string tyre; v, l random in
[0.5, 30] m/s × [0.05, 0.6] m):

* ``linear_stability`` per point (certified spectrum, 10 rightmost roots): min / median / max
  for both models, and their ratio.  The delay tyre's first pass is compiled (Numba, second
  order); the string tyre's characteristic function is of third order (m3 > 0), which that pass
  does not take, so it runs the Python path of :mod:`shimmy_fmu.analysis.dde.roots`;
* a chart n × n (default 200 × 200) in (v, l) for both, same grid, curves off so that the counts
  alone are timed: the delay tyre by Stépán's vectorised count (its default), the string tyre by
  the third-order (piecewise) form of that count (its default) and by certified spectra at every
  point (``method="spectrum"``), and how many points the two string-tyre counts disagree on.

Usage: python benchmarks/bench_string_tyre.py [--sample 100] [--chart-n 200]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _stats(t):
    t = np.asarray(t) * 1e3
    return f"min {t.min():8.3f}  median {np.median(t):8.3f}  max {t.max():9.3f} ms  (total {t.sum() / 1e3:7.2f} s)"


def main(sample: int = 100, chart_n: int = 200) -> dict:
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    from shimmy_fmu.analysis import linear_stability, stability_chart
    from shimmy_fmu.equations import get_model

    base = {"a": 0.1, "c": 1e5, "I_A": 1.0}
    st, dt = get_model("string-tyre"), get_model("delay-tyre")
    rng = np.random.default_rng(20)
    pts = np.c_[rng.uniform(0.5, 30, sample), rng.uniform(0.05, 0.6, sample)]
    linear_stability(dt, {**base, "v": 3.0, "l": 0.3})          # compile / warm up both paths
    linear_stability(st, {**base, "sigma": 0.1, "v": 3.0, "l": 0.3})
    times = {"string-tyre": [], "delay-tyre": []}
    bad = {"string-tyre": 0, "delay-tyre": 0}
    for v, l in pts:
        for m, extra in ((st, {"sigma": 0.1}), (dt, {})):
            t0 = time.perf_counter()
            r = linear_stability(m, {**base, **extra, "v": float(v), "l": float(l)})
            times[m.name].append(time.perf_counter() - t0)
            bad[m.name] += r.status != "ok"
    print(f"spectrum per point ({sample} points, 10 rightmost roots, certified):")
    for k in times:
        print(f"  {k:12s} {_stats(times[k])}  not certified: {bad[k]}")
    ratio = np.median(times["string-tyre"]) / np.median(times["delay-tyre"])
    print(f"  ratio string/delay (median): {ratio:.1f}")

    n = int(chart_n)
    out = {"spectrum_ms_median": {k: 1e3 * float(np.median(v)) for k, v in times.items()}, "ratio": float(ratio)}
    counts = {}
    for m, extra, method in ((dt, {}, "counting"), (st, {"sigma": 0.1}, "counting"), (st, {"sigma": 0.1}, "spectrum")):
        t0 = time.perf_counter()
        ch = stability_chart(m, ("v", 0.5, 30.0, n), ("l", 0.05, 0.6, n), {**base, **extra}, method=method,
                             options={"curves": False})
        el = time.perf_counter() - t0
        frac = float(np.mean(np.asarray(ch.unstable_count) > 0))
        print(f"chart {n}x{n} {m.name:12s} {method:9s} {el:8.2f} s  ({1e3 * el / n / n:.3f} ms/point; unstable "
              f"fraction {frac:.3f}; {ch.method})")
        out[f"chart_s_{m.name}_{method}"] = el
        counts[(m.name, method)] = np.asarray(ch.unstable_count)
    diff = int(np.sum(counts[("string-tyre", "counting")] != counts[("string-tyre", "spectrum")]))
    print(f"  string-tyre counting vs certified spectra: {diff} of {n * n} points differ")
    print(f"  chart ratio string/delay (counting): "
          f"{out['chart_s_string-tyre_counting'] / out['chart_s_delay-tyre_counting']:.1f}")
    out["count_disagreements"] = diff
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--sample", type=int, default=100)
    ap.add_argument("--chart-n", type=int, default=200)
    a = ap.parse_args()
    main(a.sample, a.chart_n)
