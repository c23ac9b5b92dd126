"""Benchmark (issue 5 §8): a Hopf-point location plus its first Lyapunov coefficient on
``delay-tyre``: time and accuracy.

For several Hopf points of the (V, L) chart it measures, in one run:

* the DDE route (``shimmy_fmu.analysis.dde.hopf``): Newton on the exact characteristic function
  to locate the point, then the characteristic-matrix formula (exact CasADi derivatives,
  Gauss–Legendre quadrature), timed separately;
* accuracy of l1 against (a) the same formula with 4× the quadrature nodes and (b) an independent
  formulation, the Chebyshev method-of-lines ODE of the exact PDE (``delay-tyre-mol``, n = 48)
  analysed by the generic ODE backend (its l1 rescaled to q_psi = 1), also timed: the ratio
  MOL time / DDE time is printed side by side.

Run: ``python benchmarks/bench_dde_hopf.py``.  Writes nothing.
"""

from __future__ import annotations

import time


def main(quick: bool = False) -> None:
    from shimmy_fmu.analysis import hopf_normal_form as generic_hopf
    from shimmy_fmu.analysis.dde import locate_hopf
    from shimmy_fmu.analysis.dde.hopf import hopf_normal_form
    from shimmy_fmu.equations import get_model
    from shimmy_fmu.equations.delay_tyre_mol import build as build_mol

    tyre = get_model("delay-tyre")
    n_mol = 24 if quick else 48
    mol = build_mol(n_mol)
    cases = [("V", 0.2, {"L": 3.0}), ("V", 0.13, {"L": 3.0}), ("V", 0.05, {"L": 3.0}),
             ("L", 2.0, {"V": 0.1319}), ("L", 0.5, {"V": 0.1319}), ("V", 0.2, {"L": 5.0, "kappa": 0.05})]
    if quick:
        cases = cases[:2]
    print(f"delay-tyre Hopf points: locate (Newton on exact D) + l1 (characteristic-matrix formula); "
          f"reference: 4x quadrature nodes and MOL ODE n={n_mol}")
    hdr = (f"{'vary':>4} {'params':>22} {'value':>12} {'omega/alpha':>11} {'l1':>12} {'crit':>6} "
           f"{'t_locate':>9} {'t_l1':>7} {'|dl1| 4xGL':>11} {'|dl1| MOL':>10} {'t_MOL':>7} {'MOL/DDE':>8}")
    print(hdr)
    for vary, near, params in cases:
        t0 = time.perf_counter()
        c = locate_hopf(tyre, vary, near, params)
        mu, om = c.value, c.extra["omega_per_second"]
        t1 = time.perf_counter()
        h = hopf_normal_form(tyre, vary, mu, params, options={"omega_guess": om})
        t2 = time.perf_counter()
        t_loc, t_l1 = t1 - t0, (t2 - t1)
        h4 = hopf_normal_form(tyre, vary, mu, params,
                              options={"omega_guess": om, "quad_nodes": 4 * h.extra["quad_nodes"]})
        t3 = time.perf_counter()
        r = generic_hopf(mol, vary, h.value, params)
        t4 = time.perf_counter()
        l1_mol = r.l1 / abs(r.extra["q"][0]) ** 2
        ptxt = ",".join(f"{k}={v:g}" for k, v in params.items())
        print(f"{vary:>4} {ptxt:>22} {h.value:12.9f} {h.extra['omega_over_alpha']:11.7f} {h.l1:12.8f} "
              f"{h.criticality[:5]:>6} {t_loc:8.3f}s {t_l1:6.3f}s {abs(h4.l1 - h.l1):11.2e} "
              f"{abs(l1_mol - h.l1):10.2e} {t4 - t3:6.2f}s {(t4 - t3) / (t_loc + t_l1):8.1f}")
    print("t_locate includes the multi-start scan of |D(i omega)|; t_l1 includes the Newton refinement from the "
          "located point, building the CasADi derivatives and the formula.")


if __name__ == "__main__":
    main()
