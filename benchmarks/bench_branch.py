"""Benchmark (issue 11 §2, §6): Hopf-branch points per second along the first lobe of ``delay-tyre``,
L = 2 … 10, l1 included, against today's per-L path, in one run.

* **branch**: :func:`shimmy_fmu.analysis.branch.hopf_branch` (pseudo-arclength in (V, L, ω), chord
  Newton to 1e-12, l1 at every point by the tensor-once Lyapunov evaluator, special points).
* **per-L path**: at the same L values, :func:`shimmy_fmu.analysis.dde.locate_hopf` (Newton on
  D(iω) = 0 from the previous point's V and ω, the most favourable use of it) followed by
  :func:`shimmy_fmu.analysis.dde.hopf.hopf_normal_form` (l1 on the discretised functional), i.e. what a
  user does without continuation.

Printed: points, wall time, points/s of both, the ratio, and the largest differences in V and l1
between the two (the agreement of two methods).  The DDE-BIFTOOL reference (0.8 points/s, m = 16,
Octave) is issue 11's measurement on the same kind of machine; it needs Octave and is not run here
(``bench_ddebiftool.py`` measures it side by side when Octave and DDE-BIFTOOL are installed).
Run: ``python benchmarks/bench_branch.py [--quick]``.  Writes nothing.
"""

from __future__ import annotations

import sys
import time


def main(quick: bool = False) -> None:
    from shimmy_fmu.analysis.branch import hopf_branch
    from shimmy_fmu.analysis.dde import locate_hopf
    from shimmy_fmu.analysis.dde.hopf import hopf_normal_form
    from shimmy_fmu.equations import get_model

    tyre = get_model("delay-tyre")
    to = 4.0 if quick else 10.0
    hopf_branch(tyre, {"V": 0.2185, "L": 2.0}, "L", 2.2)          # warm-up (imports, first CasADi builds)
    t0 = time.perf_counter()
    b = hopf_branch(tyre, {"V": 0.2185, "L": 2.0}, "L", to)
    t_b = time.perf_counter() - t0
    Ls = b.column("L")
    t0 = time.perf_counter()
    V, w = 0.2185, None
    rows = []
    for L in Ls:
        c = locate_hopf(tyre, "V", V, {"L": float(L)}, omega_guess=w)    # w: per unit T
        V, w = c.value, c.omega
        h = hopf_normal_form(tyre, "V", V, {"L": float(L)}, options={"omega_guess": c.extra["omega_per_second"]})
        rows.append((h.value, h.l1))
    t_p = time.perf_counter() - t0
    n = len(Ls)
    dV = max(abs(r[0] - p["V"]) for r, p in zip(rows, b.points))
    dl1 = max(abs(r[1] - p["l1"]) for r, p in zip(rows, b.points))
    tm = b.extra["timing_s"]
    print(f"delay-tyre first lobe, L = 2 ... {to:g}, l1 at every point (tol 1e-12)")
    print(f"  branch (hopf_branch):          {n:4d} points in {t_b:7.3f} s = {n / t_b:7.1f} points/s "
          f"(continuation {tm['continuation']:.3f} s, l1 {tm['l1']:.3f} s, special points "
          f"{tm['total'] - tm['continuation'] - tm['l1']:.3f} s)")
    print(f"  per-L locate_hopf + hopf:      {n:4d} points in {t_p:7.3f} s = {n / t_p:7.1f} points/s")
    print(f"  ratio branch / per-L:          {t_p / t_b:7.1f}x")
    print(f"  DDE-BIFTOOL m=16 (issue 11):      0.8 points/s -> branch/DDE-BIFTOOL = {n / t_b / 0.8:.0f}x "
          f"(not measured here; side by side: benchmarks/bench_ddebiftool.py)")
    print(f"  max |V_branch - V_perL| = {dV:.2e}, max |l1_branch - l1_perL| = {dl1:.2e}")
    print(f"  special points: {[s['kind'] for s in b.special_points]}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
