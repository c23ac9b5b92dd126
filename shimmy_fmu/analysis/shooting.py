"""Periodic orbits of ODE models by single shooting (Newton on the flow map).

Unknowns (x0, T); equations φ_T(x0) − x0 = 0 and the phase condition (x0 − x_ref)·f(x_ref) = 0
(the orbit starts on the plane through the reference point orthogonal to the flow there).  The
Newton matrix uses the monodromy matrix from the variational equation X' = J(x) X (exact CasADi
Jacobian), integrated with scipy's DOP853.  Shooting converges to unstable (saddle) cycles as
well, which is what the subcritical Hopf of the towed wheel produces.  For long branches and
strongly unstable orbits use collocation (:mod:`shimmy_fmu.analysis.orbits`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
from scipy.integrate import solve_ivp

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import AnalysisError


@dataclass
class ShootingOrbit:
    """A periodic orbit: start state ``x0``, period ``T``, samples ``t``/``x``, Floquet multipliers."""

    x0: np.ndarray
    T: float
    t: np.ndarray
    x: np.ndarray
    multipliers: np.ndarray
    residual: float
    states: list[str] = field(default_factory=list)

    def amplitude(self, state: str, center: float = 0.0) -> float:
        """max |x_state − center| over the orbit."""
        return float(np.max(np.abs(self.x[self.states.index(state)] - center)))


def periodic_orbit_by_shooting(model: Model, params: Mapping[str, float] | None, x_guess, T_guess: float, *,
                               inputs: Mapping[str, float] | None = None,
                               options: Mapping[str, Any] | None = None) -> ShootingOrbit:
    """Newton shooting from a guess ``x_guess`` (state vector of the default mode) and ``T_guess``.

    Options: ``mode``, ``rtol`` (1e-11), ``max_iter`` (30), ``tol`` (1e-10, on the residual),
    ``n_samples`` (400).  Raises :class:`AnalysisError` if Newton does not converge.
    """
    options = dict(options or {})
    mode = options.get("mode")
    vals = model.resolve(params)
    p = model.p_vector(vals)
    u = model.u_vector(inputs)
    f_ca, J_ca = model.rhs_function(mode), model.jacobian_function(mode)
    n = len(model.state_names(mode))
    rtol = float(options.get("rtol", 1e-11))

    def f(x):
        return np.array(f_ca(x, u, p)).ravel()

    def var_rhs(_t, z):
        x = z[:n]
        X = z[n:].reshape(n, n)
        return np.concatenate([f(x), (np.array(J_ca(x, u, p)) @ X).ravel()])

    def flow(x0, T):
        z0 = np.concatenate([x0, np.eye(n).ravel()])
        sol = solve_ivp(var_rhs, (0.0, T), z0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
        if not sol.success:
            raise AnalysisError(f"shooting integration failed ({sol.message}); try a closer guess")
        z = sol.y[:, -1]
        return z[:n], z[n:].reshape(n, n)

    x_ref = np.asarray(x_guess, dtype=float).copy()
    f_ref = f(x_ref)
    x0, T = x_ref.copy(), float(T_guess)
    res = np.inf
    for _ in range(int(options.get("max_iter", 30))):
        xT, M = flow(x0, T)
        r = np.concatenate([xT - x0, [(x0 - x_ref) @ f_ref]])
        res = float(np.linalg.norm(r))
        if res < float(options.get("tol", 1e-10)) * (1 + np.linalg.norm(x0)):
            break
        Jn = np.zeros((n + 1, n + 1))
        Jn[:n, :n] = M - np.eye(n)
        Jn[:n, n] = f(xT)
        Jn[n, :n] = f_ref
        dz = np.linalg.solve(Jn, -r)
        x0, T = x0 + dz[:n], T + dz[n]
        if T <= 0:
            raise AnalysisError("shooting produced a non-positive period; give a guess closer to the orbit")
    else:
        raise AnalysisError(f"shooting did not converge (residual {res:.3g}); try a closer guess or a "
                            f"parameter value nearer the Hopf point")
    xT, M = flow(x0, T)
    ts = np.linspace(0.0, T, int(options.get("n_samples", 400)))
    sol = solve_ivp(lambda _t, x: f(x), (0.0, T), x0, method="DOP853", rtol=rtol, atol=rtol * 1e-2, t_eval=ts)
    return ShootingOrbit(x0, T, sol.t, sol.y, np.linalg.eigvals(M), res, list(model.state_names(mode)))
