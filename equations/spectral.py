"""Chebyshev collocation on [−1, 1]: nodes, differentiation matrix and Clenshaw–Curtis weights.

Shared by the method-of-lines delay-tyre model and the pseudospectral DDE spectra (one copy of
Trefethen's ``cheb.m`` and ``clencurt.m``, *Spectral Methods in MATLAB*, 2000).
"""

from __future__ import annotations

import numpy as np


def chebyshev(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Chebyshev extremal points, differentiation matrix and Clenshaw–Curtis weights.

    Args:
        n: polynomial degree (n + 1 points x_j = cos(jπ/n), j = 0 … n, x_0 = 1).

    Returns:
        (x, D, w): points (n+1,), differentiation matrix (n+1, n+1) with (D f)(x_j) = p'(x_j)
        for the interpolant p of f, and quadrature weights (n+1,) with Σ w_j f(x_j) = ∫ p.
    """
    j = np.arange(n + 1)
    x = np.cos(np.pi * j / n)
    cfac = np.ones(n + 1)
    cfac[0] = cfac[-1] = 2.0
    cfac = cfac * (-1.0) ** j
    dX = x[:, None] - x[None, :]
    D = np.outer(cfac, 1.0 / cfac) / (dX + np.eye(n + 1))
    D = D - np.diag(D.sum(axis=1))
    theta = np.pi * j / n
    w = np.zeros(n + 1)
    v = np.ones(n - 1)
    ii = np.arange(1, n)
    if n % 2 == 0:
        w[0] = w[n] = 1.0 / (n * n - 1)
        for k in range(1, n // 2):
            v -= 2 * np.cos(2 * k * theta[ii]) / (4 * k * k - 1)
        v -= np.cos(n * theta[ii]) / (n * n - 1)
    else:
        w[0] = w[n] = 1.0 / (n * n)
        for k in range(1, (n - 1) // 2 + 1):
            v -= 2 * np.cos(2 * k * theta[ii]) / (4 * k * k - 1)
    w[ii] = 2 * v / n
    return x, D, w
