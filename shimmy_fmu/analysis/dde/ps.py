r"""Nonlinear DDEs as ODEs by pseudospectral collocation (the PS-method), and their simulation.

Problem class: the retarded DDE of :class:`shimmy_fmu.analysis.dde.hopf.DDESystem` (a model's
``extras["nonlinear_dde"]``)::

    x′(t) = f( x(t), [x(t−τ_j)]_j, ∫_{−tau}^{0} g(θ, x(t), x(t+θ)) dθ ),   x ∈ Rⁿ.

Method (Breda, Diekmann, Gyllenberg, Scarabel, Vermiglio 2016, SIADS 15): the history
θ ↦ x(t+θ) on [−h, 0], h = max(tau, τ_j), is represented by its values U_k(t) = x(t+θ_k) at the
N + 1 Chebyshev extremal points θ_k = h(cos(kπ/N) − 1)/2 (θ_0 = 0).  Since ∂_t x(t+θ) = ∂_θ x(t+θ),
the nodes k ≥ 1 move by the Chebyshev differentiation matrix, and node 0 by the DDE:

    U_0′ = f(U_0, [Σ_k ℓ_k(−τ_j) U_k]_j, Σ_k w_k g(θ_k, U_0, U_k)),   U_k′ = Σ_j D_kj U_j (k ≥ 1),

with Clenshaw–Curtis weights w_k (exact for the interpolant) and barycentric interpolation ℓ_k
for the discrete delays.  The result is an ODE of size n(N + 1) whose equilibria, spectra and
orbits converge spectrally to the DDE's as N grows (N ≳ ω_max h/2 + 10).  It is stiff (the
spurious eigenvalues of D grow like N²): :func:`simulate_dde` integrates it with CVODES (BDF,
CasADi) and the exact Jacobian.

Used for models whose nonlinear DDE has no other simulator, e.g. ``delay-tyre-eq17`` (the exact
``delay-tyre`` is simulated with its contact-line memory, :mod:`.simulate`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.equations.spectral import chebyshev
from shimmy_fmu.errors import AnalysisError, ParameterError

from ..results import SimulationResult
from .linear import _bary_row   # the PS-method's delayed values: the same interpolation as ps_matrix

_SIM_OPTIONS = ("N", "dt_out", "rtol", "atol")


@dataclass
class PSSystem:
    """The PS-method ODE of a DDE: Y′ = rhs(Y), Y = (U_0, …, U_N) stacked node by node.

    Attributes:
        n: DDE state dimension.  N: polynomial degree.  h: length of the history interval.
        theta: the nodes θ_0 = 0 > θ_1 > … > θ_N = −h.
        rhs: CasADi Function Y -> Y′.  jac: CasADi Function Y -> ∂Y′/∂Y.
        Y: the symbolic state (SX), ``expr`` the symbolic right-hand side.
    """

    n: int
    N: int
    h: float
    theta: np.ndarray
    rhs: ca.Function
    jac: ca.Function
    Y: Any
    expr: Any

    def history_state(self, history: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """Y from a history function θ ↦ x(θ) (vectorised: returns shape (len(θ), n))."""
        X = np.asarray(history(self.theta), float).reshape(len(self.theta), self.n)
        return X.ravel()


def pseudospectral_system(system: Mapping[str, Any], N: int) -> PSSystem:
    """The PS-method ODE of ``system`` (a model's ``extras["nonlinear_dde"](values)`` dict).

    Args:
        system: dict with ``n``, ``f``, ``delays``, ``g``, ``tau`` (see :mod:`.hopf`).
        N: polynomial degree of the history (N + 1 nodes), integer >= 4.

    Raises:
        ParameterError: bad N or a discrete delay longer than the distributed interval.
    """
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 4:
        raise ParameterError(f"pseudospectral degree N = {N!r} is not an integer >= 4; give e.g. N = 24")
    n = int(system["n"])
    delays = [float(t) for t in system.get("delays", ())]
    g = system.get("g")
    tau = float(system.get("tau", 0.0)) if g is not None else 0.0
    h = max([tau] + delays)
    if not h > 0:
        raise ParameterError("the DDE has neither a discrete delay nor a distributed interval; it is an ODE")
    if g is not None and tau < h:
        raise ParameterError(f"distributed interval tau = {tau:g} is shorter than the longest discrete delay "
                             f"{h:g}; the PS-method here needs the integral over the whole history")
    x, D, w = chebyshev(int(N))
    theta = h * (x - 1) / 2
    Dt = D * (2.0 / h)
    wt = w * h / 2
    Y = ca.SX.sym("Y", n * (N + 1))
    U = ca.reshape(Y, n, N + 1)           # column k = x(t + θ_k)
    U0 = U[:, 0]
    xd = ca.vertcat(*[ca.mtimes(U, ca.DM(_bary_row(x, 1 - 2 * tj / h))) for tj in delays]) if delays \
        else ca.SX(0, 1)
    if g is not None:
        G = g.map(N + 1)(ca.DM(theta).T, ca.repmat(U0, 1, N + 1), U)
        integ = ca.mtimes(G, ca.DM(wt))
    else:
        integ = ca.SX(0, 1)
    top = system["f"](U0, xd, integ)
    rest = ca.mtimes(U, ca.DM(Dt[1:, :].T))   # n × N: Σ_j D_kj U_j for k = 1..N
    expr = ca.vertcat(top, ca.vec(rest))
    rhs = ca.Function("ps_rhs", [Y], [expr])
    jac = ca.Function("ps_jac", [Y], [ca.jacobian(expr, Y)])
    return PSSystem(n, int(N), h, theta, rhs, jac, Y, expr)


def simulate_dde(model: Model | str, params: Mapping[str, float] | None = None, *, t_end: float,
                 init: Mapping[str, float] | None = None,
                 history: Callable[[np.ndarray], np.ndarray] | None = None,
                 options: Mapping[str, Any] | None = None) -> SimulationResult:
    """Simulate a DDE model's ``extras["nonlinear_dde"]`` by the PS-method (CVODES, exact Jacobian).

    Time is the model's (seconds): the DDE runs in its dimensionless time t/T (T =
    ``time_scale``) and ψ′ = Ω T.

    Args:
        model: a DDE model with ``extras["nonlinear_dde"]`` whose states are (psi, Omega), e.g.
            ``delay-tyre-eq17``.
        params: parameter overrides by name (aliases allowed).
        t_end: end time [s] > 0.
        init: ``psi`` [rad], ``Omega`` [rad/s] at t = 0 (default 0).  With no ``history``, the
            history before t = 0 is the constant ψ(θ) = ψ(0), Ω(θ) = 0 (as the exact simulation's
            "constant" history: Ω may jump at t = 0).
        history: instead of ``init``, a function s ↦ (ψ, Ω) of the time s ∈ [−h T, 0] [s]
            (vectorised, shape (len(s), 2)).
        options: ``N`` (polynomial degree, default 32), ``dt_out`` [s] (default T/20), ``rtol``
            (1e-10), ``atol`` (1e-12).

    Returns:
        :class:`SimulationResult` with states ``psi``, ``Omega``; ``extra`` holds the method, N, T.

    Raises:
        ParameterError: bad model, parameters, options or times.
    """
    m = get_model(model) if isinstance(model, str) else model
    options = dict(options or {})
    bad = [k for k in options if k not in _SIM_OPTIONS]
    if bad:
        raise ParameterError(f"option '{bad[0]}' is not an option of simulate_dde (options: {', '.join(_SIM_OPTIONS)})")
    if "nonlinear_dde" not in m.extras:
        raise ParameterError(f"model {m.name} has no extras['nonlinear_dde']; simulate_dde needs the nonlinear DDE")
    if tuple(m.state_names()) != ("psi", "Omega"):
        raise ParameterError(f"model {m.name} has states {m.state_names()}; simulate_dde handles (psi, Omega) models")
    try:
        t_end = float(t_end)
    except (TypeError, ValueError):
        raise ParameterError(f"t_end = {t_end!r} is not a number; give the end time in s") from None
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end = {t_end!r} is outside (0, inf); give a positive end time in s")
    if init is not None and history is not None:
        raise ParameterError("give either init or history, not both")
    values = m.resolve(params)
    sysd = m.extras["nonlinear_dde"](values)
    T = float(sysd["time_scale"])
    ps = pseudospectral_system(sysd, int(options.get("N", 32)))
    if history is None:
        x0 = m.x_vector(init)
        Y0 = np.tile([x0[0], 0.0], ps.N + 1)
        Y0[1] = x0[1] * T
    else:
        s = ps.theta * T
        H = np.asarray(history(s), float).reshape(len(s), 2)
        Y0 = np.column_stack([H[:, 0], H[:, 1] * T]).ravel()
    dt_out = float(options.get("dt_out", T / 20))
    if not (math.isfinite(dt_out) and 0 < dt_out <= t_end):
        raise ParameterError(f"option 'dt_out' = {dt_out!r} is outside (0, t_end = {t_end:g}]")
    k = int(math.ceil(t_end / dt_out - 1e-9))
    tout = np.linspace(0.0, t_end, k + 1) / T
    F = ca.integrator("ps_sim", "cvodes", {"x": ps.Y, "ode": ps.expr}, 0.0, tout[1:],
                      {"abstol": float(options.get("atol", 1e-12)), "reltol": float(options.get("rtol", 1e-10)),
                       "max_num_steps": 10 ** 7})
    try:
        X = np.array(F(x0=Y0)["xf"])
    except RuntimeError as exc:
        raise AnalysisError(f"the PS-method integration of model {m.name} failed ({exc}); try a smaller t_end or "
                            f"larger N") from None
    X = np.column_stack([Y0, X])
    psi, om = X[0], X[1] / T
    status = "ok"
    if not np.all(np.isfinite(psi)):
        status = "the state became non-finite; the truncated DDE left its range of validity: use a smaller perturbation"
    return SimulationResult(model=m.name, parameters=dict(values), t=tout * T, states={"psi": psi, "Omega": om},
                            mode=[], status=status,
                            extra={"method": f"PS-method (Chebyshev, N = {ps.N}) of extras['nonlinear_dde'], CVODES",
                                   "N": ps.N, "T": T})


__all__ = ["PSSystem", "pseudospectral_system", "simulate_dde"]
