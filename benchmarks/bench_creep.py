"""Benchmark of the ``creep-tyre`` creep law and right-hand side (run: python benchmarks/bench_creep.py).

Prints, measured side by side in one run:

* the creep law F_y, M_z on 2000 deflections: the declaration's unrolled-Newton CasADi expression
  (one vectorised ``Function.map`` call) against a scipy ``brentq`` solution of the edge condition
  (*) of the module doc per point (the tests' reference), with the largest difference;
* one right-hand-side evaluation: the generic simulator's ``fast_function`` against a CasADi call;
* simulated seconds per wall-clock second for the stable cycle (generic simulator).

Writes nothing.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from shimmy_fmu.analysis.simulate import fast_function, simulate
from shimmy_fmu.equations import get_model
from shimmy_fmu.equations.creep_tyre import creep_force_moment, full_sliding_deflection


def _timeit(fn, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    """Run the benchmarks and print the ratios."""
    m = get_model("creep-tyre")
    P = m.defaults()
    a, s, c, N, mu = (P[k] for k in ("a", "sigma", "c", "N", "mu_d"))
    qsl = full_sliding_deflection(a, s, c, N, mu)
    qm = mu * N / (2 * a * c)
    qs = np.linspace(1e-7, 0.999 * qsl, 2000)
    q = ca.SX.sym("q")
    cm = creep_force_moment(q, a, s, c, N, mu)
    law = ca.Function("law", [q], [ca.vertcat(cm["F_y"], cm["M_z"])]).map(len(qs))

    def ref():
        out = []
        for Q in qs:
            d = brentq(lambda d: qm * (1 - math.exp(-d / s)) - Q * (2 * s + 2 * a - d) / s, 0, 2 * a, xtol=1e-16)
            La = 2 * a - d
            out.append(c * Q * (La + La**2 / (2 * s)) + c * qm * d)
        return np.array(out)

    t_ca = _timeit(lambda: law(qs))
    t_ref = _timeit(ref, 1)
    diff = np.max(np.abs(np.array(law(qs))[0] - ref()) / (mu * N))
    print(f"creep law, 2000 points: casadi map {t_ca * 1e3:.2f} ms, brentq {t_ref * 1e3:.1f} ms, "
          f"ratio {t_ref / t_ca:.0f}x; max |dF|/(mu_d N) = {diff:.1e}")

    f = m.rhs_function()
    fast = fast_function(f)
    x, u, p = [0.1, 2.0, 0.004], [], m.p_vector(P).tolist()
    n = 2000
    t_fast = _timeit(lambda: [fast(x, u, p) for _ in range(n)]) / n
    t_call = _timeit(lambda: [f(x, u, p) for _ in range(n)]) / n
    print(f"rhs evaluation: fast_function {t_fast * 1e6:.1f} us, casadi call {t_call * 1e6:.1f} us, "
          f"ratio {t_call / t_fast:.1f}x")

    over = {"kappa": 500.0, "l": 0.16}
    t_sim = _timeit(lambda: simulate(m, over, init={"psi": 0.3}, t_end=1.0, options={"dt_out": 1e-3}), 1)
    print(f"simulate 1 s of the stable cycle (about 8 periods): {t_sim:.2f} s wall, "
          f"{1.0 / t_sim:.2f} simulated s per s")


if __name__ == "__main__":
    main()
