"""Benchmark: certified rightmost roots of the delay tyre against the previous paths, one run.

Prints, side by side on one core (BLAS threads 1, CPU affinity pinned), for the same 200 random
points of the 400 × 400 Figure-5 grid (V in [0.02, 1], L in [0, 10]; the sample of
bench_delay_chart.py) and the rightmost 6 roots:

* the certified path (:func:`shimmy_fmu.analysis.dde.roots.certified_spectrum`: chain seeds,
  Newton, argument-principle count; its first pass compiled by Numba, :mod:`shimmy_fmu.analysis.dde._jit`) per
  point: min / median / max, wall and CPU time;
* the same method in numpy alone (the compiled pass switched off: what certified_spectrum was
  before the Numba pass, and what it is without Numba);
* the previous adaptive path (``dde_linear.spectrum``: pseudospectral, N doubled, Newton polish;
  what ``linear_stability`` used before), the same statistics, and how often it returned fewer
  than 6 roots or missed one of the certified list;
* the cheapest previous variant (one collocation of N = rho/2 + 10, no polish, no check);
* ratios (median and total) and the DDE-BIFTOOL figure of the issue (34.8 ms/point, m = 16,
  measured on the issue's machine, not here) scaled by the old path's ratio between the issue's
  machine and this one (46.8 ms median there);
* ``linear_stability("delay-tyre", ...)`` end to end (declaration + certification) at the
  issue's two quoted points;
* the 400 × 400 counting chart (unchanged by this work: it uses Stépán's vectorised count);
* the Hopf branch of the first lobe, L = 2 … 10, points per second against the per-L path
  (``bench_branch.py``), so that issue 11 §6's three figures come from one run.

Usage: python benchmarks/bench_dde_certified.py [--sample 200] [--chart-n 400] [--no-branch]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SHIMMY_FMU_JIT", "eager")   # measure the compiled pass: compile now if there is no cache

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def _stats(t):
    t = np.asarray(t) * 1e3
    return f"min {t.min():7.3f}  median {np.median(t):7.3f}  max {t.max():8.3f} ms  (total {t.sum() / 1e3:6.2f} s)"


def main(sample: int = 200, chart_n: int = 400) -> dict:
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    from shimmy_fmu.analysis.dde import backend as dde
    from shimmy_fmu.analysis.dde import linear as dl
    from shimmy_fmu.analysis.dde import roots as dr
    from shimmy_fmu.analysis import linear_stability
    from shimmy_fmu.equations import get_model

    n = 400
    xs = np.linspace(0.02, 1.0, n)
    ys = np.linspace(0.0, 10.0, n)
    rng = np.random.default_rng(1)                       # the sample of bench_delay_chart.py
    idx = rng.choice(n * n, size=sample, replace=False)
    Vg, Lg = np.meshgrid(xs, ys)
    Vs, Ls = Vg.ravel()[idx], Lg.ravel()[idx]
    co = dde._tyre_closed_form(Vs, Ls, 0.0)
    ddes = [dl.LinearDDE(co[0][i], co[1][i], co[2][i], co[3][i], co[4][i]) for i in range(sample)]
    from shimmy_fmu.analysis.dde import _jit as _dde_jit

    w0 = time.perf_counter()
    dr.certified_spectrum(ddes[0], 6)                   # warm-up (Numba: compile, or load its cache)
    t_first = time.perf_counter() - w0
    dl.spectrum(ddes[0], n_roots=6)
    jit = _dde_jit.AVAILABLE

    t_new, c_new, t_old, c_old, t_raw, c_raw, t_np, c_np = [], [], [], [], [], [], [], []
    new_res, old_res = [], []
    for d in ddes:                                      # interleaved: same load for all
        w0, p0 = time.perf_counter(), time.process_time()
        cs = dr.certified_spectrum(d, 6)
        t_new.append(time.perf_counter() - w0)
        c_new.append(time.process_time() - p0)
        _dde_jit.AVAILABLE = False
        w0, p0 = time.perf_counter(), time.process_time()
        dr.certified_spectrum(d, 6)
        t_np.append(time.perf_counter() - w0)
        c_np.append(time.process_time() - p0)
        _dde_jit.AVAILABLE = jit
        w0, p0 = time.perf_counter(), time.process_time()
        sp = dl.spectrum(d, n_roots=6)
        t_old.append(time.perf_counter() - w0)
        c_old.append(time.process_time() - p0)
        w0, p0 = time.perf_counter(), time.process_time()
        N = int(np.ceil(d.freq_bound() / 2)) + 10
        np.linalg.eigvals(dl.ps_matrix(d, N))
        t_raw.append(time.perf_counter() - w0)
        c_raw.append(time.process_time() - p0)
        new_res.append(cs)
        old_res.append(sp)
    reps = 3
    tb, cb = [], []
    for _ in range(reps):                               # vectorised over the 200 points
        w0, p0 = time.perf_counter(), time.process_time()
        batch = dr.certified_spectra(ddes, 6)
        tb.append((time.perf_counter() - w0) / sample)
        cb.append((time.process_time() - p0) / sample)
    t_batch, c_batch = min(tb), min(cb)
    ok_b = sum(b.status == "ok" for b in batch)
    same_b = sum(all(np.min(np.abs(b.roots - z)) < 1e-12 * (1 + abs(z)) for z in cs.roots)
                 for b, cs in zip(batch, new_res))
    ok = sum(cs.status == "ok" for cs in new_res)
    short = sum(len(sp.roots) < 6 for sp in old_res)
    missed = 0
    for cs, sp in zip(new_res, old_res):
        want = cs.roots[:6]
        if any(np.min(np.abs(sp.roots - z)) > 1e-8 * (1 + abs(z)) for z in want):
            missed += 1
    err = max(float(np.max(cs.errors / (1 + np.abs(cs.roots)))) for cs in new_res)
    print(f"delay-tyre rightmost 6 roots at {sample} random points of the {n} x {n} Figure-5 grid, one core, "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"  Numba first pass available: {jit}; first call (compile or cache load) {t_first:.2f} s; compiled "
          f"first pass used at {sum(r.seeds.endswith('(compiled)') for r in new_res)}/{sample} points")
    print(f"  certified (chains + Newton + argument principle), wall: {_stats(t_new)}")
    print(f"  certified, CPU time:                                  {_stats(c_new)}")
    print(f"  the same method in numpy alone (no Numba), wall:      {_stats(t_np)}")
    print(f"  numpy alone, CPU time:                                {_stats(c_np)}")
    print(f"  previous adaptive pseudospectral + polish, wall:      {_stats(t_old)}")
    print(f"  previous adaptive, CPU time:                          {_stats(c_old)}")
    print(f"  previous cheapest (fixed N = rho/2 + 10, no polish):  {_stats(t_raw)}")
    print(f"  previous cheapest, CPU time:                          {_stats(c_raw)}")
    print(f"  certified, vectorised over the {sample} points:        {t_batch * 1e3:7.3f} ms/point wall, "
          f"{c_batch * 1e3:7.3f} ms/point CPU (best of {reps}; "
          f"status ok {ok_b}/{sample}, equal to the one-point roots at {same_b}/{sample})")
    r_med = np.median(t_old) / np.median(t_new)
    r_tot = np.sum(t_old) / np.sum(t_new)
    r_raw = np.median(t_raw) / np.median(t_new)
    print(f"  speed-up vs previous adaptive: median {r_med:.1f} x, total {r_tot:.1f} x; "
          f"vs cheapest previous (uncertified) median {r_raw:.1f} x")
    print(f"  vectorised vs previous adaptive: median-based {np.median(t_old) / t_batch:.1f} x, total "
          f"{np.mean(t_old) / t_batch:.1f} x; vs cheapest previous {np.median(t_raw) / t_batch:.1f} x (median), "
          f"{np.mean(t_raw) / t_batch:.1f} x (mean)")
    # the machine is shared: scale by CPU time (wall time includes waiting for the CPU)
    scale = 46.8e-3 / np.median(c_old)
    print(f"  this machine vs the issue's (previous path's CPU median vs its 46.8 ms there): x{1 / scale:.2f}; "
          f"on the issue's machine the certified median would be ~ {np.median(c_new) * scale * 1e3:.2f} ms, i.e. "
          f"{34.8e-3 / (np.median(c_new) * scale):.1f} x DDE-BIFTOOL m = 16 (34.8 ms/point, issue's figure; measured "
          f"side by side: benchmarks/bench_ddebiftool.py); "
          f"vectorised ~ {c_batch * scale * 1e3:.3f} ms/point, {34.8e-3 / (c_batch * scale):.0f} x")
    print(f"  CPU-time ratios: one-point certified vs previous adaptive median {np.median(c_old) / np.median(c_new):.1f} x; "
          f"vectorised vs previous adaptive median {np.median(c_old) / c_batch:.1f} x; vectorised vs cheapest "
          f"previous (uncertified, unpolished) median {np.median(c_raw) / c_batch:.1f} x, mean "
          f"{np.mean(c_raw) / c_batch:.1f} x")
    print(f"  target (issue 11 sec. 1): <= 1 ms per point (median {np.median(t_new) * 1e3:.3f} ms, max "
          f"{np.max(t_new) * 1e3:.3f} ms) and >= 5x the best previous path: vs previous adaptive median "
          f"{np.median(t_old) / np.median(t_new):.1f} x, vs numpy alone median {np.median(t_np) / np.median(t_new):.1f} x, "
          f"vs the cheapest previous (uncertified) median {np.median(t_raw) / np.median(t_new):.1f} x")
    print(f"  certified status ok: {ok}/{sample}; max Newton error |D/D'|/(1+|lambda|) {err:.1e}")
    print(f"  previous path returned < 6 roots at {short}/{sample} points and missed one of the certified 6 "
          f"at {missed}/{sample}")
    for V, L in ((0.1, 3.0), (0.2, 3.0)):
        linear_stability("delay-tyre", {"V": V, "L": L}, options={"n_roots": 6})
        reps = 20
        w0 = time.perf_counter()
        for _ in range(reps):
            r = linear_stability("delay-tyre", {"V": V, "L": L}, options={"n_roots": 6})
        t1 = (time.perf_counter() - w0) / reps
        w0 = time.perf_counter()
        for _ in range(reps):
            r0 = dde._linear_stability_adaptive_ps(get_model("delay-tyre"), {"V": V, "L": L}, options={"n_roots": 6})
        t0 = (time.perf_counter() - w0) / reps
        print(f"  linear_stability(V={V}, L={L}, n_roots=6): {t1 * 1e3:.2f} ms, {len(r.eigenvalues)} roots, "
              f"status {r.status!r}; previous {t0 * 1e3:.2f} ms, {len(r0.eigenvalues)} roots, status {r0.status!r}")
    if chart_n:
        model = get_model("delay-tyre")
        dde.stability_chart(model, ("V", 0.02, 1.0, 20), ("L", 0.0, 10.0, 20), options={"curves": False})
        w0 = time.perf_counter()
        dde.stability_chart(model, ("V", 0.02, 1.0, chart_n), ("L", 0.0, 10.0, chart_n), options={"curves": False})
        tc = time.perf_counter() - w0
        print(f"  chart {chart_n} x {chart_n} (counting, Stepan's formula vectorised; unchanged): {tc:.2f} s")
        ns = 100
        w0 = time.perf_counter()
        chs = dde.stability_chart(model, ("V", 0.02, 1.0, ns), ("L", 0.0, 10.0, ns), method="spectrum",
                                  options={"curves": False})
        ts = time.perf_counter() - w0
        chc = dde.stability_chart(model, ("V", 0.02, 1.0, ns), ("L", 0.0, 10.0, ns), options={"curves": False})
        agree = int(np.sum(chs.unstable_count == chc.unstable_count))
        print(f"  chart {ns} x {ns} by certified spectra (method='spectrum'): {ts:.2f} s ({ts / ns ** 2 * 1e3:.3f} "
              f"ms/point; {chart_n} x {chart_n} extrapolated {ts / ns ** 2 * chart_n ** 2:.0f} s; previous spectrum "
              f"path extrapolated from the sample {np.mean(t_old) * chart_n ** 2:.0f} s); counts equal to Stepan's "
              f"at {agree}/{ns * ns}")
    return {"median_new": float(np.median(t_new)), "median_old": float(np.median(t_old)), "ok": ok}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=200)
    ap.add_argument("--chart-n", type=int, default=400)
    ap.add_argument("--no-branch", action="store_true", help="skip the Hopf-branch figure")
    a = ap.parse_args()
    main(a.sample, a.chart_n)
    if not a.no_branch:
        import pathlib
        import sys

        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
        import bench_branch

        bench_branch.main()
