"""Benchmark: pseudospectral spectrum of delay-tyre's linear DDE.

Prints (one core, one run):
* the error of the raw collocation eigenvalue nearest the rightmost root against N, for several
  (V, L); the reference is the root Newton-polished on the exact D and, when mpmath is
  installed, an independent 30-digit mpmath.findroot of the closed-form D;
* time per adaptive spectrum (collocation + doubling + Newton polish) and the N it chose;
* a Hopf-point location (Newton on D(i omega; V) = 0): time and error against the explicit
  D-subdivision formula.

Usage: python benchmarks/bench_dde_spectrum.py
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("SHIMMY_FMU_JIT", "eager")   # measure the compiled pass: compile now if there is no cache

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402


def tyre(V, L):
    from shimmy_fmu.analysis.dde import linear as dl
    k = (L - 1) / (L * L + 1 / 3)
    return dl.LinearDDE(V * V, 0.0, 1.0, 1.0, [k * (L - 1), -2 * k])


def mp_root(V, L, guess):
    try:
        import mpmath as mp
    except ImportError:
        return None
    mp.mp.dps = 30
    k = mp.mpf(L - 1) / (mp.mpf(L) ** 2 + mp.mpf(1) / 3)
    Vm, Lm = mp.mpf(V), mp.mpf(L)

    def D(z):
        e = mp.exp(-z)
        return Vm ** 2 * z ** 2 + 1 - k * ((Lm - 1) * (1 - e) / z - 2 * e / z + 2 * (1 - e) / z ** 2)

    return complex(mp.findroot(D, mp.mpc(guess.real, guess.imag)))


def main() -> None:
    try:
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    except (AttributeError, OSError):
        pass
    from shimmy_fmu.analysis.dde import backend as dde
    from shimmy_fmu.analysis.dde import linear as dl
    from shimmy_fmu.equations import get_model

    cases = [(0.02, 3.0), (0.05, 0.5), (0.1319, 0.305), (0.3, 2.0), (1.0, 8.0)]
    Ns = [8, 12, 16, 24, 32, 48, 64, 96, 128]
    print("rightmost-root error |lambda_PS(N) - lambda*| (raw collocation eigenvalue, before polish)")
    print("   V      L    lambda* (polished)                    |polished - mpmath|  " + " ".join(f"N={N:<5d}" for N in Ns))
    for V, L in cases:
        d = tyre(V, L)
        ref = dl.spectrum(d, n_roots=4).roots[0]
        mpr = mp_root(V, L, ref)
        dmp = f"{abs(ref - mpr):.1e}" if mpr is not None else "n/a"
        errs = []
        for N in Ns:
            ev = np.linalg.eigvals(dl.ps_matrix(d, N))
            errs.append(np.min(np.abs(ev - ref)))
        print(f"  {V:<6g} {L:<5g} {ref.real:+.12f}{ref.imag:+.10f}i   {dmp:>9s}        "
              + " ".join(f"{e:7.1e}" for e in errs))
    print()
    print("time per adaptive spectrum (10 rightmost roots, polished)")
    for V, L in cases:
        d = tyre(V, L)
        reps = 5
        t0 = time.perf_counter()
        for _ in range(reps):
            sp = dl.spectrum(d, n_roots=10)
        t = (time.perf_counter() - t0) / reps
        print(f"  V = {V:<6g} L = {L:<5g}: {t * 1e3:7.1f} ms, N = {sp.N} (tried {[h['N'] for h in sp.history]}), "
              f"max residual {np.max(sp.residuals):.1e}")
    print()
    model = get_model("delay-tyre")
    # explicit lobe-2 boundary at L = 3 (D-subdivision): omega with L(omega) = 3, then V(omega)
    from scipy.optimize import brentq

    def Lw(w):
        return 1 + 2 * (w * math.cos(w) - math.sin(w)) / (w * (1 - math.cos(w)))
    ws = np.linspace(2 * math.pi + 1e-3, 4 * math.pi - 1e-3, 4001)
    f = np.array([Lw(q) for q in ws]) - 3.0
    i = int(np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0][-1])
    w = brentq(lambda q: Lw(q) - 3.0, ws[i], ws[i + 1], xtol=1e-15)
    k = (3.0 - 1) / (9 + 1 / 3)
    Vref = math.sqrt((1 - k * (4 * math.sin(w) / w - 2 * (1 - math.cos(w)) / w ** 2)) / w ** 2)
    t0 = time.perf_counter()
    c = dde.locate_hopf(model, "V", Vref * 1.01, {"L": 3.0})
    t = time.perf_counter() - t0
    print(f"Hopf point location (Newton on D(i omega; V) = 0, spectrum for the start): {t * 1e3:.1f} ms; "
          f"V = {c.value:.14f} vs explicit {Vref:.14f} (rel. error {abs(c.value - Vref) / Vref:.1e}), "
          f"omega/alpha = {c.extra['omega_over_alpha']:.10f}")


if __name__ == "__main__":
    main()
