"""Cost per grid point of a stability chart: exact (CasADi) vs finite-difference linearisation.

Both variants are measured side by side in this run, on the same grid of the rigid wheel's
(v, l) chart with damping (Figure 2):

* vectorised: Jacobians of all grid points in one mapped CasADi call (exact) vs central finite
  differences of the mapped right-hand side (2 n extra rhs evaluations per point), then batched
  eigenvalues (what ``stability_chart`` does);
* per point: one Jacobian call per grid point (exact) vs central differences per point.

It also prints the largest relative Jacobian difference and whether the unstable counts agree.
Run: python benchmarks/bench_chart_linearisation.py [N]   (N x N grid, default 200)
"""

from __future__ import annotations

import sys
import time

import numpy as np

from shimmy_fmu.analysis import stability_chart
from shimmy_fmu.analysis.ode import _grid_values, jacobians_on_grid
from shimmy_fmu.equations import get_model


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(n: int = 200) -> None:
    model = get_model("rigid-wheel")
    x, y, fixed = ("v", 0.1, 10.0, n), ("l", 0.01, 0.3, n), {"d_psi": 0.1}
    pts = n * n
    t_exact, c_exact = best_of(lambda: stability_chart(model, x, y, fixed, method="eigen"))
    t_fd, c_fd = best_of(lambda: stability_chart(model, x, y, fixed, method="eigen-fd"))
    _, _, P = _grid_values(model, fixed, x, y)
    tj_exact, J_exact = best_of(lambda: jacobians_on_grid(model, P, method="exact"))
    tj_fd, J_fd = best_of(lambda: jacobians_on_grid(model, P, method="fd"))
    rel = np.max(np.abs(J_exact - J_fd)) / np.max(np.abs(J_exact))
    agree = int(np.sum(c_exact.unstable_count == c_fd.unstable_count))

    # per point, no vectorisation
    m = min(pts, 2000)
    Jf = model.jacobian_function()
    f = model.rhs_function()
    u = model.u_vector()
    x0 = np.zeros(3)
    cols = P[:, :m].T

    def per_point_exact():
        return [np.array(Jf(x0, u, p)) for p in cols]

    def per_point_fd():
        out = []
        h = 1e-7
        for p in cols:
            out.append(np.column_stack([(np.array(f(x0 + h * e, u, p)) - np.array(f(x0 - h * e, u, p))).ravel() / (2 * h)
                                        for e in np.eye(3)]))
        return out
    tp_exact, _ = best_of(per_point_exact)
    tp_fd, _ = best_of(per_point_fd)

    print(f"rigid-wheel chart, {n} x {n} = {pts} grid points (best of 3)")
    print(f"{'variant':<44}{'us/point':>10}{'ratio fd/exact':>16}")
    print(f"{'full chart (linearise + eigenvalues), exact':<44}{1e6 * t_exact / pts:>10.2f}")
    print(f"{'full chart (linearise + eigenvalues), fd':<44}{1e6 * t_fd / pts:>10.2f}{t_fd / t_exact:>16.2f}")
    print(f"{'linearisation only, vectorised, exact':<44}{1e6 * tj_exact / pts:>10.2f}")
    print(f"{'linearisation only, vectorised, fd':<44}{1e6 * tj_fd / pts:>10.2f}{tj_fd / tj_exact:>16.2f}")
    print(f"{'linearisation only, per point, exact':<44}{1e6 * tp_exact / m:>10.2f}")
    print(f"{'linearisation only, per point, fd':<44}{1e6 * tp_fd / m:>10.2f}{tp_fd / tp_exact:>16.2f}")
    print(f"max relative Jacobian difference fd vs exact: {rel:.2e}; unstable counts agree at {agree}/{pts} points")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 200)
