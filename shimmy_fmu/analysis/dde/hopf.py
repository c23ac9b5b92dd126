r"""Hopf normal forms of delay-differential equations: the first Lyapunov coefficient.

Problem class
-------------
A retarded DDE in first-order form, x ∈ Rⁿ, with discrete delays τ_1..τ_m and one distributed
interval [−τ, 0]::

    x′(t) = f( x(t), [x(t−τ_1), …, x(t−τ_m)], ∫_{−τ}^{0} g(θ, x(t), x(t+θ)) dθ ),

where ``f(x0, xd, I)`` and ``g(theta, x0, xth)`` are CasADi functions (:class:`DDESystem`); ``xd``
stacks the delayed states delay by delay.  The equilibrium is a constant history x*.

Method (characteristic-matrix formula; the DDE analogue of Kuznetsov's ODE formula)
-------------------------------------------------------------------------------------
The right-hand side is a functional R(x_t) of the history.  Its derivatives at x* in the
directions of exponential histories φ(θ) = v e^{λθ} are evaluated exactly: the history enters
R only through x(0), the x(−τ_j) and the integrand at the quadrature nodes θ_i, so R becomes a
function of the finite vector Z = (x(0), x(−τ_j), x(θ_i)) and an exponential history becomes the
direction E(λ) v = (v, e^{−λτ_j} v, e^{λθ_i} v).  B and C are the exact second and third
directional derivatives of that function (CasADi ``jtimes``), for complex directions by
multilinear expansion into real ones.  The distributed integral uses **Gauss–Legendre
quadrature** with N nodes on [−τ, 0] (default N = ⌈1.5 ω τ⌉ + 24, enough to integrate
e^{±3iωθ} times the smooth kernels to rounding error; ``options["quad_nodes"]`` overrides).

    Δ(λ) = λ I − DR·E(λ)                     (characteristic matrix)
    Δ(iω) q = 0,  p Δ(iω) = 0,  p Δ′(iω) q = 1,  φ(θ) = q e^{iωθ}
    h20(θ) = Δ(2iω)⁻¹ B(φ, φ) e^{2iωθ},  h11 = Δ(0)⁻¹ B(φ, φ̄)
    c1 = ½ p [C(φ, φ, φ̄) + 2 B(φ, h11) + B(φ̄, h20)],   l1 = Re c1 / ω.

With no delays Δ(λ) = λI − A and this is Kuznetsov's formula with p = p̄_Kᵀ.  Normalisation of q
(``q_normalisation``): "first" (default) q[0] = 1, the scalar-DDE convention (q = 1,
p = 1/Δ′(iω)); "unit" ‖q‖ = 1 (Kuznetsov's ODE convention).  The state on the bifurcating cycle is
x(t) ≈ x* + 2 Re(z q e^{…}) with |z|² = −Re λ′(μ_c)(μ − μ_c)/Re c1 (λ and c1 in one time unit),
so the amplitude 2|q_k||z| of component k does not depend on the normalisation.

The delay tyre
--------------
:func:`hopf_normal_form` locates a Hopf point of model ``delay-tyre`` along any parameter (physical
or alias) by Newton on the exact characteristic function D(iω) = 0 (closed-form kernel
integrals), then applies the formula above to the model's ``extras["nonlinear_dde"]`` (DDE (17)
to third order) in dimensionless time and converts to the model's time (seconds):
c1_phys = c1/T, ω_phys = ω/T, l1 unchanged.  dλ/dμ = −∂_μD/∂_λD with ∂_λD exact and ∂_μD by
4-point central differences (it enters only the amplitude law, not l1).  On the border L = 1
(l = a) the memory torque vanishes and the tyre is a conservative oscillator: l1 = 0 there and
the criticality is reported as "degenerate".  :func:`hopf_along` / :func:`criticality_along`
evaluate the normal form / criticality at a list of boundary points (to draw sub/supercritical
along every lobe).  The Hopf point itself is located by :func:`shimmy_fmu.analysis.dde.locate_hopf`
(:mod:`.locate`, the one locator; ``dde_hopf.locate_hopf`` is a deprecated alias).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from shimmy_fmu.errors import AnalysisError, ParameterError

from .linear import moments
from .locate import LOCATE_OPTIONS
from .locate import locate_hopf as _locate_hopf
from ..results import HopfResult, jsonable

NORMALISATION_DDE = ("characteristic matrix: Delta(i omega) q = 0, p Delta(i omega) = 0, p Delta'(i omega) q = 1, "
                     "q[psi] = 1 (phi(theta) = q e^{i omega theta}); h20 = Delta(2 i omega)^-1 B(phi,phi), "
                     "h11 = Delta(0)^-1 B(phi,conj phi); c1 = 1/2 p [C(phi,phi,conj phi) + 2 B(phi,h11) + "
                     "B(conj phi,h20)] in the model's time (s), l1 = Re c1 / omega; psi on the cycle "
                     "~ 2 Re(z q_psi e^{i omega t}), |z|^2 = -Re lambda'(mu_c) (mu - mu_c) / Re c1")


# ----------------------------------------------------------------------------------------------
# generic DDE
# ----------------------------------------------------------------------------------------------
@dataclass
class DDESystem:
    """A retarded DDE x′ = f(x(t), [x(t−τ_j)]_j, ∫_{−tau}^0 g(θ, x(t), x(t+θ)) dθ).

    Attributes:
        n: state dimension.
        f: CasADi Function (x0[n], xd[n·m], I[k]) -> xdot[n].
        delays: the discrete delays τ_j > 0 (m of them; may be empty).
        g: CasADi Function (theta, x0[n], xth[n]) -> integrand[k], or None (k = 0).
        tau: length of the distributed interval [−tau, 0] (used only with ``g``).
        x_star: the equilibrium (constant history); zeros if None.
    """

    n: int
    f: ca.Function
    delays: Sequence[float] = ()
    g: ca.Function | None = None
    tau: float = 0.0
    x_star: np.ndarray | None = None

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "DDESystem":
        """From a dict with the attribute names as keys (e.g. a model's ``extras["nonlinear_dde"]``)."""
        return cls(int(d["n"]), d["f"], tuple(d.get("delays", ())), d.get("g"), float(d.get("tau", 0.0)),
                   d.get("x_star"))


class _Discretised:
    """R(Z) for Z = (x(0), x(−τ_j), x(θ_i)) with Gauss–Legendre nodes θ_i; exact derivatives."""

    def __init__(self, sys: DDESystem, nodes: int):
        if sys.n < 1:
            raise ParameterError(f"DDE state dimension n = {sys.n} must be >= 1")
        if any(not (t > 0 and math.isfinite(t)) for t in sys.delays):
            raise ParameterError(f"discrete delays {list(sys.delays)} must all be positive and finite")
        n, m = sys.n, len(sys.delays)
        self.n, self.delays = n, np.asarray(sys.delays, float)
        if sys.g is not None:
            if not sys.tau > 0:
                raise ParameterError(f"distributed interval length tau = {sys.tau} must be > 0 when g is given")
            xg, wg = np.polynomial.legendre.leggauss(nodes)
            self.theta = sys.tau * (xg - 1) / 2
            self.w = sys.tau * wg / 2
        else:
            self.theta, self.w = np.zeros(0), np.zeros(0)
        N = len(self.theta)
        Z = ca.SX.sym("Z", n * (1 + m + N))
        x0 = Z[:n]
        xd = Z[n:n * (1 + m)]
        if sys.g is not None:
            XQ = ca.reshape(Z[n * (1 + m):], n, N)
            G = sys.g.map(N)(ca.DM(self.theta).T, ca.repmat(x0, 1, N), XQ)
            integ = ca.mtimes(G, ca.DM(self.w))
        else:
            integ = ca.SX(0, 1)
        R = sys.f(x0, xd, integ)
        if R.shape != (n, 1):
            raise ParameterError(f"f returns shape {R.shape}, expected ({n}, 1)")
        a, b, c = (ca.SX.sym(k, Z.numel()) for k in "abc")
        d1 = ca.jtimes(R, Z, a)
        d2 = ca.jtimes(d1, Z, b)
        d3 = ca.jtimes(d2, Z, c)
        self.R = ca.Function("R", [Z], [R])
        self.J = ca.Function("J", [Z], [ca.jacobian(R, Z)])
        self.BC = ca.Function("BC", [Z, a, b, c], [d2, d3])
        xs = np.zeros(n) if sys.x_star is None else np.asarray(sys.x_star, float).ravel()
        self.Zstar = np.tile(xs, 1 + m + N)
        res = np.array(self.R(self.Zstar)).ravel()
        if np.max(np.abs(res)) > 1e-10 * (1 + np.max(np.abs(xs))):
            raise AnalysisError(f"x_star = {list(xs)} is not an equilibrium of the DDE (residual "
                                f"{np.max(np.abs(res)):.3g}); give the constant solution as x_star")
        self.A = np.array(self.J(self.Zstar))

    def E(self, lam: complex, deriv: int = 0) -> np.ndarray:
        """The direction of the history v e^{λθ} (or of its λ-derivative θ^deriv e^{λθ} v), as a matrix."""
        pts = np.concatenate([[0.0], -self.delays, self.theta])
        col = pts ** deriv * np.exp(lam * pts)
        if deriv > 0:
            col[0] = 0.0
        return np.kron(col[:, None], np.eye(self.n))

    def Delta(self, lam: complex) -> np.ndarray:
        return lam * np.eye(self.n) - self.A @ self.E(lam)

    def dDelta(self, lam: complex) -> np.ndarray:
        return np.eye(self.n) - self.A @ self.E(lam, 1)

    def B(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        def Br(u, v):
            return np.array(self.BC(self.Zstar, u, v, np.zeros_like(u))[0]).ravel()
        return Br(a.real, b.real) - Br(a.imag, b.imag) + 1j * (Br(a.real, b.imag) + Br(a.imag, b.real))

    def C(self, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n, dtype=complex)
        for ua, fa in ((a.real, 1), (a.imag, 1j)):
            for vb, fb in ((b.real, 1), (b.imag, 1j)):
                for wc, fc in ((c.real, 1), (c.imag, 1j)):
                    if np.any(ua) and np.any(vb) and np.any(wc):
                        out += fa * fb * fc * np.array(self.BC(self.Zstar, ua, vb, wc)[1]).ravel()
        return out


@dataclass
class DDEHopfCoefficients:
    """The normal-form data at a Hopf point of a :class:`DDESystem` (time unit of the DDE).

    Attributes:
        omega: the Hopf frequency.  c1, l1: cubic coefficient and first Lyapunov coefficient.
        q, p: right and left null vectors of Δ(iω), p Δ′(iω) q = 1.
        h20, h11: the second-order centre-manifold coefficients (vectors; h20 multiplies e^{2iωθ}).
        residual: ‖Δ(iω) q‖ / ‖q‖ (how exactly iω is a root).  quad_nodes: Gauss–Legendre nodes used.
    """

    omega: float
    c1: complex
    l1: float
    q: np.ndarray
    p: np.ndarray
    h20: np.ndarray
    h11: np.ndarray
    residual: float
    quad_nodes: int
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable({"omega": self.omega, "c1": self.c1, "l1": self.l1, "q": self.q, "p": self.p,
                         "h20": self.h20, "h11": self.h11, "residual": self.residual,
                         "quad_nodes": self.quad_nodes, **self.extra})


def default_quad_nodes(omega: float, tau: float) -> int:
    """Gauss–Legendre nodes for integrands up to e^{±3iωθ} on an interval of length tau."""
    return int(math.ceil(1.5 * abs(omega) * tau)) + 24


def first_lyapunov(system: DDESystem | Mapping[str, Any], omega: float, *,
                   options: Mapping[str, Any] | None = None) -> DDEHopfCoefficients:
    """First Lyapunov coefficient of a DDE at a Hopf point with frequency ``omega``.

    Args:
        system: a :class:`DDESystem` or a dict accepted by :meth:`DDESystem.from_dict`.
        omega: the Hopf frequency ω > 0 (iω must be a characteristic root: checked).
        options: ``quad_nodes`` (int, Gauss–Legendre nodes of the distributed integral; default
            :func:`default_quad_nodes`), ``q_normalisation`` ("first": q[0] = 1, default; "unit":
            ‖q‖ = 1), ``root_tol`` (largest admitted smallest-singular-value of Δ(iω) relative to
            ‖Δ(iω)‖ + ω, default 1e-7).

    Returns:
        :class:`DDEHopfCoefficients`.

    Raises:
        ParameterError: bad ``omega`` or options.  AnalysisError: iω is not (close to) a root.
    """
    options = dict(options or {})
    sys = system if isinstance(system, DDESystem) else DDESystem.from_dict(system)
    if not (math.isfinite(omega) and omega > 0):
        raise ParameterError(f"Hopf frequency omega = {omega!r} must be positive and finite")
    nodes = int(options.get("quad_nodes") or default_quad_nodes(omega, sys.tau if sys.g is not None else 0.0))
    if nodes < 1:
        raise ParameterError(f"quad_nodes = {nodes} must be >= 1")
    qn = options.get("q_normalisation", "first")
    if qn not in ("first", "unit"):
        raise ParameterError(f"q_normalisation = {qn!r} is not allowed; use 'first' or 'unit'")
    D = _Discretised(sys, nodes)
    lam = 1j * omega
    Dl = D.Delta(lam)
    U, S, Vh = np.linalg.svd(Dl)
    scale = np.linalg.norm(Dl, 2) + omega
    if S[-1] > float(options.get("root_tol", 1e-7)) * scale:
        raise AnalysisError(f"i*omega = {omega:.12g}i is not a characteristic root of the DDE (smallest singular "
                            f"value of Delta(i omega) is {S[-1]:.3g}); locate the Hopf point first")
    q = np.conj(Vh[-1])
    p = np.conj(U[:, -1])
    if qn == "first" and abs(q[0]) > 1e-8 * np.linalg.norm(q):
        q = q / q[0]
    else:
        k = int(np.argmax(np.abs(q)))
        q = q * (abs(q[k]) / q[k]) / np.linalg.norm(q)
    p = p / (p @ D.dDelta(lam) @ q)
    phi = D.E(lam) @ q
    phib = np.conj(phi)
    h20 = np.linalg.solve(D.Delta(2 * lam), D.B(phi, phi))
    h11 = np.linalg.solve(D.Delta(0.0), D.B(phi, phib))
    H20 = D.E(2 * lam) @ h20
    H11 = D.E(0.0) @ h11
    c1 = 0.5 * p @ (D.C(phi, phi, phib) + 2 * D.B(phi, H11) + D.B(phib, H20))
    return DDEHopfCoefficients(float(omega), complex(c1), float(c1.real / omega), q, p, h20, h11,
                               float(np.linalg.norm(Dl @ q) / np.linalg.norm(q)), len(D.theta))


# ----------------------------------------------------------------------------------------------
# the delay tyre (and any model whose extras carry "linear_dde" and "nonlinear_dde")
# ----------------------------------------------------------------------------------------------
def kernel_integrals(lam: complex, tau: float, jmax: int) -> np.ndarray:
    """J_j(λ) = ∫_{−tau}^{0} θ^j e^{λθ} dθ for j = 0..jmax (closed form; the DDE backend's
    :func:`shimmy_fmu.analysis.dde.linear.moments`)."""
    return np.asarray(moments(complex(lam), float(tau), int(jmax)), dtype=complex)


def characteristic(lin: Mapping[str, Any], lam: complex) -> tuple[complex, complex]:
    """D(λ) and D′(λ) of m2ψ″ + m1ψ′ + m0ψ = ∫_{−tau}^0 Σ_j kernel[j] θ^j ψ(t+θ) dθ − Σ b ψ(t−τ_b)
    (exact; the DDE backend's :class:`~shimmy_fmu.analysis.dde.linear.LinearDDE`, discrete delays
    included).

    Args:
        lin: the dict of a model's ``extras["linear_dde"](values)``.
        lam: λ (dimensionless time).

    Returns:
        (D(λ), dD/dλ).
    """
    from .linear import from_dict

    dde = from_dict(lin, "linear_dde")
    return complex(dde.D(lam)), complex(dde.dD(lam))


class _TyreLine:
    """The model along one parameter ``vary``: characteristic function in the model's time."""

    def __init__(self, model, vary: str, params: Mapping[str, float] | None):
        for key in ("linear_dde", "nonlinear_dde"):
            if key not in model.extras:
                raise ParameterError(f"model {model.name} has no extras['{key}']; the DDE Hopf normal form needs "
                                     f"'linear_dde' and 'nonlinear_dde'")
        self.line = model.line(vary, params)
        self.model, self.vary, self.params = model, vary, self.line.params
        self.values = self.line.values

    def lin(self, mu: float) -> dict:
        return self.model.extras["linear_dde"](self.values(mu))

    def D(self, Lam: complex, mu: float) -> tuple[complex, complex]:
        """D in the model's time: r(Λ, μ) = D_dimless(Λ T(μ)), and ∂r/∂Λ = T D′."""
        lin = self.lin(mu)
        T = float(lin["time_scale"])
        Dv, dD = characteristic(lin, Lam * T)
        return Dv, dD * T

    def dD_dmu(self, Lam: complex, mu: float, accurate: bool = True) -> complex:
        """∂r/∂μ at fixed Λ by central differences: 4-point (error O(h⁴) + rounding, ~1e-11
        relative) or, for Newton's Jacobian only, 2-point."""
        h = (1e-4 if accurate else 1e-6) * max(abs(mu), 1e-6)
        lo = self.lower_bound()
        if mu - 2 * h <= lo:
            h = (mu - lo) / 4
        if not accurate:
            return (self.D(Lam, mu + h)[0] - self.D(Lam, mu - h)[0]) / (2 * h)
        f = [self.D(Lam, mu + k * h)[0] for k in (-2, -1, 1, 2)]
        return (f[0] - 8 * f[1] + 8 * f[2] - f[3]) / (12 * h)

    def lower_bound(self) -> float:
        return self.line.lower_bound()


def _locate(model, vary: str, near: float, params, omega_guess_per_second: float | None, options) -> tuple[float, float]:
    """(μ, ω [rad/s]) of the Hopf point by :func:`shimmy_fmu.analysis.dde.locate.locate_hopf` (the one
    implementation); a guess in rad/s becomes a dimensionless one with the time scale T at ``near``."""
    guess = None
    if omega_guess_per_second is not None:
        T = float(model.extras["linear_dde"](model.resolve({**dict(params or {}), vary: float(near)}))["time_scale"])
        guess = float(omega_guess_per_second) * T
    opts = {k: options[k] for k in LOCATE_OPTIONS if k in options and options[k] is not None}
    c = _locate_hopf(model, vary, near, params, omega_guess=guess, options=opts)
    return float(c.value), float(c.extra["omega_per_second"])


def locate_hopf(model, vary: str, near: float, params: Mapping[str, float] | None = None, *,
                omega_guess: float | None = None, options: Mapping[str, Any] | None = None) -> tuple[float, float]:
    """Deprecated alias of :func:`shimmy_fmu.analysis.dde.locate_hopf` (the one Hopf-point locator), kept
    for old scripts: same point, returned as the tuple (value of ``vary``, ω [rad/s]) and with
    ``omega_guess`` in rad/s.  Use ``dde.locate_hopf`` (a Crossing: dimensionless ``omega``,
    ``extra["omega_per_second"]``, dλ/dμ, the residual).

    Raises:
        AnalysisError: no Hopf point found from the starts.
    """
    warnings.warn("shimmy_fmu.analysis.dde.hopf.locate_hopf is deprecated; use shimmy_fmu.analysis.dde.locate_hopf "
                  "(returns a Crossing; omega per unit T, extra['omega_per_second'])", DeprecationWarning, stacklevel=2)
    return _locate(model, vary, near, params, omega_guess, dict(options or {}))


def hopf_normal_form(model, vary: str, near: float, params: Mapping[str, float] | None = None, *,
                     options: Mapping[str, Any] | None = None) -> HopfResult:
    """Hopf point of ``vary`` nearest ``near`` on model ``delay-tyre`` with its normal form, in seconds.

    This is the backend of the one public verb, :func:`shimmy_fmu.analysis.hopf_normal_form`, which
    reports the same result per unit of the dimensionless time t/T like every other delay-tyre
    result (its ``extra["per_second"]`` holds this function's ω, c1, dλ/dμ).  Call it directly only
    when the physical time unit is wanted.

    Args:
        model: a DDE model with ``extras["linear_dde"]`` and ``extras["nonlinear_dde"]``.
        vary: the parameter (physical or alias: ``L``, ``V``, ``kappa``, ``l``, ``v``, ...).
        near: start value of ``vary``.
        params: the other parameters by name.
        options: ``omega_guess`` [rad/s] or ``omega_over_alpha_guess`` (select a lobe),
            ``quad_nodes``, ``amplitude_of`` (only "psi"), ``degenerate_tol`` (criticality is
            "degenerate" when |Re c1| <= degenerate_tol·|c1|, default 1e-9), plus the options of
            :func:`shimmy_fmu.analysis.dde.locate_hopf` (``tol``, ``search_width``, ``max_starts``,
            ``omega_over_alpha_grid``).

    Returns:
        :class:`HopfResult` in the model's time (seconds): ``omega`` [rad/s], ``c1`` [1/s],
        ``dlambda`` [1/(s·unit of vary)]; ``extra`` holds ``omega_over_alpha``, ``V``, ``L``,
        ``kappa``, the dimensionless c1, ω, dλ/dμ, ``residual`` |D(iω)| and ``quad_nodes``.

    Raises:
        ParameterError: bad names or values.  AnalysisError: no Hopf point found.
    """
    options = dict(options or {})
    amp_of = options.get("amplitude_of", "psi")
    if amp_of != "psi":
        raise ParameterError(f"amplitude_of = {amp_of!r} is not available for model {model.name}; use 'psi'")
    line = _TyreLine(model, vary, params)
    guess = options.get("omega_guess")
    if guess is None and options.get("omega_over_alpha_guess") is not None:
        guess = float(options["omega_over_alpha_guess"]) * float(line.lin(near)["alpha"])
    mu, omega = _locate(model, vary, near, params, guess, options)
    return _normal_form_at(line, mu, omega, options)


def _normal_form_at(line: _TyreLine, mu: float, omega: float, options: Mapping[str, Any]) -> HopfResult:
    model = line.model
    vals = line.values(mu)
    lin = model.extras["linear_dde"](vals)
    T, alpha = float(lin["time_scale"]), float(lin["alpha"])
    w_d = omega * T
    sysd = model.extras["nonlinear_dde"](vals)
    co = first_lyapunov(sysd, w_d, options={k: options[k] for k in ("quad_nodes", "root_tol") if k in options})
    r, drL = line.D(1j * omega, mu)
    dlam = -line.dD_dmu(1j * omega, mu) / drL               # dλ/dμ in 1/s per unit of vary
    c1 = co.c1 / T
    l1 = co.l1
    ratio = -dlam.real / c1.real if c1.real != 0 else math.inf
    coeff = 2 * abs(co.q[0]) * math.sqrt(abs(ratio)) if math.isfinite(ratio) else math.inf
    # on L = 1 the tyre is a conservative oscillator (l = a: no memory torque), l1 = 0 exactly
    tiny = abs(c1.real) <= float(options.get("degenerate_tol", 1e-9)) * abs(c1)
    crit = "degenerate" if tiny else "subcritical" if l1 > 0 else "supercritical"
    reported = line.line.report(mu)
    dl = {k: lin[k] for k in ("L", "V", "kappa") if k in lin}
    extra = {"omega_over_alpha": omega / alpha, **dl, "alpha": alpha, "time_scale": T,
             "dimensionless": {"omega": w_d, "c1": co.c1, "dlambda": dlam * T, "l1": co.l1},
             "residual": abs(r), "quad_nodes": co.quad_nodes, "q": co.q, "p": co.p,
             "method": "characteristic-matrix formula on DDE (17) to third order; exact CasADi derivatives; "
                       "Gauss-Legendre quadrature of the distributed integrals; Hopf point by Newton on the exact "
                       "characteristic function; d lambda/d mu by 4-point central differences of D"}
    side = "undetermined" if tiny else "above" if ratio > 0 else "below"
    return HopfResult(model.name, line.vary, float(mu), float(omega), complex(c1), float(l1), crit, complex(dlam),
                      math.nan if tiny else float(coeff), side, reported, NORMALISATION_DDE, "psi",
                      extra=extra)


_NOT_PARAMS = {"omega", "omega_over_alpha", "kind", "direction"}


def hopf_along(model, points: Sequence[Mapping[str, float]], params: Mapping[str, float] | None = None, *,
               options: Mapping[str, Any] | None = None) -> list[HopfResult]:
    """Normal forms at boundary points, e.g. along every lobe of a (V, L) chart.

    Each point is a dict of parameter values on (or near) a Hopf boundary, e.g.
    ``{"V": 0.1, "L": 3.2, "omega": 30.1}``; an ``omega`` [rad/s] or ``omega_over_alpha`` entry is
    used as the frequency guess (recommended: it selects the lobe).  With a guess, the point is
    refined along the one of its parameters in which D(iω) is best conditioned (the largest
    |det ∂(Re D, Im D)/∂(μ, ω)| scaled by |μ|), so nearly vertical and nearly horizontal boundary
    pieces both work; without one, along its first parameter.  The refined point must lie within
    ``options["search_width"]`` (default 0.1) · |μ| of the given one.

    Args:
        model: ``delay-tyre`` (or any model with ``linear_dde``/``nonlinear_dde`` extras).
        points: the boundary points.  params: the parameters common to all points.
        options: as :func:`hopf_normal_form`.

    Returns:
        One :class:`HopfResult` per point, in order.

    Raises:
        ParameterError: a point without parameter entries.  AnalysisError: a point not near a boundary.
    """
    out = []
    for pt in points:
        keys = [k for k in pt if k not in _NOT_PARAMS]
        if not keys:
            raise ParameterError(f"boundary point {dict(pt)} names no parameter; give e.g. {{'V': 0.1, 'L': 3}}")
        base = {**dict(params or {}), **{k: float(pt[k]) for k in keys}}
        alpha = float(model.extras["linear_dde"](model.resolve(base))["alpha"])
        guess = pt.get("omega")
        if guess is None and pt.get("omega_over_alpha") is not None:
            guess = float(pt["omega_over_alpha"]) * alpha
        vary, best = keys[0], -1.0
        if guess is not None:
            for k in keys:
                line = _TyreLine(model, k, {kk: vv for kk, vv in base.items() if kk != k})
                _, dr = line.D(1j * guess, base[k])
                rm = line.dD_dmu(1j * guess, base[k])
                det = abs((np.conj(rm) * 1j * dr).imag) * max(abs(base[k]), 1e-12)
                if det > best:
                    vary, best = k, det
        opts = {"search_width": 0.1, **dict(options or {})}
        if guess is not None:
            opts["omega_guess"] = guess
        res = hopf_normal_form(model, vary, base[vary], {kk: vv for kk, vv in base.items() if kk != vary},
                               options=opts)
        out.append(res)
    return out


def criticality_along(model, points: Sequence[Mapping[str, float]], params: Mapping[str, float] | None = None, *,
                      options: Mapping[str, Any] | None = None) -> list[str]:
    """"subcritical" / "supercritical" at each boundary point (see :func:`hopf_along`).

    Args:
        model, points, params, options: as :func:`hopf_along`.

    Returns:
        One string per point, in order.
    """
    return [h.criticality for h in hopf_along(model, points, params, options=options)]


__all__ = ["DDESystem", "DDEHopfCoefficients", "first_lyapunov", "default_quad_nodes", "kernel_integrals",
           "characteristic", "locate_hopf", "hopf_normal_form", "hopf_along", "criticality_along",
           "NORMALISATION_DDE"]
