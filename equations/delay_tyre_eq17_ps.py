r"""Model ``delay-tyre-eq17-ps``: the paper's DDE (17) (``delay-tyre-eq17``) as an ODE by the
pseudospectral method (Breda, Diekmann, Gyllenberg, Scarabel, Vermiglio 2016).

What ``delay-tyre-mol`` is for the exact model, this is for Eq. (17): an ordinary CasADi ODE model
(kind "ode") on which every ODE tool of the package (spectra, Hopf l1, periodic orbits with Floquet
multipliers) runs.  The history θ ↦ x(t + θ), x = (ψ, ψ′) in the DDE's time t/T, is held at the
N + 1 Chebyshev points θ_k = (cos(kπ/N) − 1)/2 ∈ [−1, 0] (θ_0 = 0):

    states  psi = ψ(t) [rad], Omega = ψ̇(t) [rad/s], and u_k = ψ(t + θ_k T), w_k = ψ′(t + θ_k T)·(1/T)
            [rad, rad/s] for k = 1 … N (the history at the nodes, in the model's units);
    d/dt (psi, Omega) = Eq. (17) with the integrals by Clenshaw–Curtis weights on the nodes,
    d/dt (u_k, w_k)   = Σ_j D_kj (u_j, w_j) / T    (∂_t x(t+θ) = ∂_θ x(t+θ); D the Chebyshev
                        differentiation matrix on [−1, 0]),

time in seconds (T = 2a/v).  Converges spectrally in N to the DDE (N ≳ ωT/2 + 10); the registered
default N = 24.  Stiff (spurious eigenvalues ~ −N²/T): use an implicit integrator.  Parameters and
aliases are ``delay-tyre``'s; the right-hand side is built from ``delay-tyre-eq17``'s
``nonlinear_dde_parametric`` (not restated), with the groups (V, L, κ) as CasADi expressions of the
physical parameters.

``build(N)`` builds it for any N >= 4; ``extras``: ``N``, ``theta`` (the nodes), ``base_model``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from shimmy_fmu.errors import ParameterError

from .core import Model, ModelBuilder
from .spectral import chebyshev

DEFAULT_N = 24


def build(N: int = DEFAULT_N) -> Model:
    """The PS-method ODE of Eq. (17) with N + 1 history nodes.

    Raises:
        ParameterError: for a bad N.
    """
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 4:
        raise ParameterError(f"delay-tyre-eq17-ps: degree N = {N!r} is not an integer >= 4; give e.g. N={DEFAULT_N}")
    N = int(N)
    from .delay_tyre_eq17 import build as build_eq17, nonlinear_dde_parametric

    base = build_eq17()
    b = ModelBuilder("delay-tyre-eq17-ps", f"Paper's Eq. (17) (fixed contact window, cubic) as an ODE by the "
                     f"pseudospectral method, N = {N} (Stepan 1998, Sec. 5)", doc=__doc__, kind="ode")
    par = b.parameters_of(base)
    a, l, c, I_A, v, d = (par[k] for k in ("a", "l", "c", "I_A", "v", "d"))
    alpha = ca.sqrt(2 * a * c * (l ** 2 + a ** 2 / 3) / I_A)
    T = 2 * a / v
    groups = ca.vertcat(1 / (alpha * T), l / a, d * alpha / c)          # V, L, kappa (delay-tyre's aliases)
    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    x, D, w = chebyshev(N)
    theta = (x - 1) / 2
    Dt, wt = 2 * D, w / 2
    u = [b.state(f"u_{k}", unit="rad", description=f"psi(t + {theta[k]:.6g} T) (history node {k} of {N})")
         for k in range(1, N + 1)]
    wv = [b.state(f"w_{k}", unit="rad/s", description=f"psi_dot(t + {theta[k]:.6g} T) (history node {k} of {N})")
          for k in range(1, N + 1)]
    sysp = nonlinear_dde_parametric()
    # dimensionless history x = (ψ, ψ') with ψ' = T ψ̇
    X = [ca.vertcat(psi, Omega * T)] + [ca.vertcat(u[k], wv[k] * T) for k in range(N)]
    G = [sysp["g"](float(theta[k]), X[0], X[k], groups) for k in range(N + 1)]
    integ = sum((float(wt[k]) * G[k] for k in range(N + 1)), ca.SX.zeros(2))
    xdot = sysp["f"](X[0], ca.SX(0, 1), integ, groups)                    # d/d(t/T) of (ψ, ψ')
    rhs = {psi: xdot[0] / T, Omega: xdot[1] / (T * T)}
    for k in range(1, N + 1):
        du = sum(float(Dt[k, j]) * (psi if j == 0 else u[j - 1]) for j in range(N + 1))
        dw = sum(float(Dt[k, j]) * (Omega if j == 0 else wv[j - 1]) for j in range(N + 1))
        rhs[u[k - 1]] = du / T
        rhs[wv[k - 1]] = dw / T
    b.mode("sticking", rhs, description="Eq. (17) by pseudospectral collocation of the history")
    b.output("psi_trailing", u[-1], unit="rad", description="psi(t - T): the history at the trailing edge")
    b.extras.update({"N": N, "theta": theta.copy(), "base_model": "delay-tyre-eq17"})
    return b.build()
