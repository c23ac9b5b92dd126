"""Benchmark: the Figure-5 stability chart of delay-tyre at 400 × 400 root-count resolution.

Runs on one core (BLAS threads 1, CPU affinity pinned) and prints, side by side in one run:
* the counting chart (Stépán's formula, vectorised) for V in [0.02, 1], L in [0, 10];
* the explicit D-subdivision curves (every lobe) and the double-Hopf points;
* counting with pseudospectral eigenvalues (adaptive N + Newton polish) on a random subsample of
  the same grid, extrapolated per point to the full grid (said so in the output), and the ratio;
* agreement of the two counts on the subsample.

Usage: python benchmarks/bench_delay_chart.py [--n 400] [--sample 200]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SHIMMY_FMU_JIT", "eager")   # measure the compiled pass: compile now if there is no cache

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def main(n: int = 400, sample: int = 200) -> dict:
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    from shimmy_fmu.analysis.dde import backend as dde
    from shimmy_fmu.analysis.dde import linear as dl
    from shimmy_fmu.equations import get_model

    model = get_model("delay-tyre")
    x, y = ("V", 0.02, 1.0, n), ("L", 0.0, 10.0, n)
    dde.stability_chart(model, ("V", 0.02, 1.0, 20), ("L", 0.0, 10.0, 20), options={"curves": False})  # warm-up

    t0 = time.perf_counter()
    ch = dde.stability_chart(model, x, y, options={"curves": False})
    t_count = time.perf_counter() - t0

    t0 = time.perf_counter()
    chc = dde.stability_chart(model, ("V", 0.02, 1.0, 2), ("L", 0.0, 10.0, 2))
    t_curves = time.perf_counter() - t0

    t0 = time.perf_counter()
    pts = dde.codim2_points(model, ("V", 0.02, 1.0), ("L", 0.0, 10.0))
    t_c2 = time.perf_counter() - t0

    rng = np.random.default_rng(1)
    idx = rng.choice(n * n, size=sample, replace=False)
    Vg, Lg = np.meshgrid(ch.x_values, ch.y_values)
    Vs, Ls = Vg.ravel()[idx], Lg.ravel()[idx]
    co = dde._tyre_closed_form(Vs, Ls, 0.0)
    t0 = time.perf_counter()
    spec = []
    for i in range(sample):
        d = dl.LinearDDE(co[0][i], co[1][i], co[2][i], co[3][i], co[4][i])
        spec.append(int(np.sum(dl.spectrum(d, n_roots=6).roots.real > 1e-10)))
    t_spec_pt = (time.perf_counter() - t0) / sample
    t_spec_full = t_spec_pt * n * n
    # the cheapest eigenvalue variant: one collocation of the rule-of-thumb size
    # N = ceil(rho tau / 2) + 10 (rho the bound of unstable |lambda|), no adaptation, no polish
    t0 = time.perf_counter()
    raw = []
    for i in range(sample):
        d = dl.LinearDDE(co[0][i], co[1][i], co[2][i], co[3][i], co[4][i])
        N = int(np.ceil(d.freq_bound() / 2)) + 10
        ev = np.linalg.eigvals(dl.ps_matrix(d, N))
        raw.append(int(np.sum(ev.real > 1e-10)))
    t_raw_pt = (time.perf_counter() - t0) / sample
    agree_raw = int(np.sum(np.array(raw) == ch.unstable_count.ravel()[idx]))
    agree = int(np.sum(np.array(spec) == ch.unstable_count.ravel()[idx]))

    print(f"delay-tyre Figure-5 window V in [0.02, 1] x L in [0, 10], {n} x {n} = {n * n} points, one core")
    print(f"  counting (Stepan's formula, vectorised):      {t_count:8.2f} s   ({t_count / (n * n) * 1e6:.1f} us/point)")
    print(f"  pseudospectral eigenvalues at every point:     {t_spec_full:8.1f} s   EXTRAPOLATED from {sample} random "
          f"grid points ({t_spec_pt * 1e3:.2f} ms/point)")
    print(f"  speed-up counting vs eigenvalues:              {t_spec_full / t_count:8.1f} x")
    print(f"  plain eigenvalues, fixed N = rho/2 + 10, no polish: {t_raw_pt * n * n:8.1f} s   EXTRAPOLATED "
          f"({t_raw_pt * 1e3:.2f} ms/point); speed-up {t_raw_pt * n * n / t_count:.1f} x; "
          f"agree {agree_raw}/{sample}")
    print(f"  counts agree on the subsample (adaptive):      {agree}/{sample}")
    print("  counts in the window: " + ", ".join(f"{k} unstable: {int(np.sum(ch.unstable_count == k))}"
                                                 for k in np.unique(ch.unstable_count)))
    print(f"  D-subdivision curves (every lobe + L = 1):     {t_curves:8.2f} s   ({len(chc.curves)} curve pieces, "
          f"lobes {sorted({c['lobe'] for c in chc.curves})})")
    print(f"  double-Hopf points (curves + Newton):          {t_c2:8.2f} s   ({len(pts)} points)")
    P = min(pts, key=lambda p: abs(p.values["V"] - 0.1319))
    print(f"  point P: V = {P.values['V']:.6f}, L = {P.values['L']:.6f}, omega1/alpha = "
          f"{P.extra['omega1_over_alpha']:.6f}, omega2/alpha = {P.extra['omega2_over_alpha']:.6f}, "
          f"residual {P.extra['residual']:.1e}")
    return {"t_count": t_count, "t_spec_full": t_spec_full, "agree": agree}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--sample", type=int, default=200)
    a = ap.parse_args()
    main(a.n, a.sample)
