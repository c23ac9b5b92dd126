r"""Model ``delay-tyre``: the memory tyre of Stépán (1998), Section 5 (rigid carcass, σ = 0).

The whole contact line sticks to the ground; the tread elements (lateral stiffness ``c`` per
unit length) keep the shape the leading edge laid on the ground, so the contact line is a memory
of the wheel's past path.  The king pin A is rigid and moves straight at speed ``v``; the only
mechanical degree of freedom is the caster angle ψ.

Geometry (paper Fig. 1)
-----------------------
Caster frame: x along the caster from the wheel centre (x = 0) forward; the leading edge L is at
x = a, the trailing edge E at x = −a; the king pin A is at x = l, moving at (v t, 0) on the ground
(ξ forward, η left).  e_x = (cos ψ, sin ψ), e_y = (−sin ψ, cos ψ).  The tread tip (contact point)
at caster coordinate x has lateral deformation q(x, t): it is on the ground at
P = A − (l − x) e_x + q e_y, the rim point it belongs to at A − (l − x) e_x.

Equations of motion
-------------------
*Torque* (Eq. 11).  The tread pulls the rim towards its stuck tip with the force c q e_y per unit
length; its moment about A is (−(l−x) e_x) × (c q e_y) = −c (l − x) q, so

    I_A ψ̈ = M_contact + M_damping,      M_contact = −c ∫_{−a}^{a} (l − x) q(x, t) dx.       (11)

*Kinematics* (Eqs. 12–13).  A stuck tip has constant (ξ, η); differentiating P in time gives

    q_t = v sin ψ + (l − x) ψ̇ + q_x (v cos ψ − q ψ̇),      q(a, t) = 0  (σ = 0).       (12, 13)

*Travelling wave* (Eqs. 14–16).  The tip found at x at time t was laid by the leading edge at
t − τ; equating its ground position then and now and projecting on e_x(t), e_y(t) gives, with
s = ∫_{t−τ}^{t} v dt' the distance the king pin travelled meanwhile (s = v τ at constant v):

    l − x = s cos ψ(t) + (l − a) cos(ψ(t) − ψ(t − τ)),                                  (14)
    q     = s sin ψ(t) + (l − a) sin(ψ(t) − ψ(t − τ)),                                  (15)
    dx/dτ = −v cos ψ(t) + (l − a) ψ̇(t − τ) sin(ψ(t) − ψ(t − τ))    (constant v).       (16)

These are ``extras["geometry"]`` and ``extras["geometry_dx_dtau"]`` (CasADi functions), and
``extras["contact_torque_exact"]`` evaluates M_contact exactly (Eq. 14 solved for τ(x) by Newton
at Gauss–Legendre nodes in x) for a given history at constant v.  The runtime memory
representation that supplies the functional ``M_contact`` is not part of this module.

Damping (our model; the paper's κ of Fig. 6 is not specified)
-------------------------------------------------------------
Each tread element is a Kelvin–Voigt element: spring c and viscous damper ``d`` [N s/m²] per
unit length in parallel.  Its deformation rate following the element is exactly
D q/Dt = q_t − (v cos ψ − q ψ̇) q_x = v sin ψ + (l − x) ψ̇ (the lateral velocity of the stuck
tip relative to the rim; the frame rotation adds nothing because q is along e_y), so the force
on the rim is (c q + d (v sin ψ + (l − x) ψ̇)) e_y per unit length and

    M_damping = −d [2 a l v sin ψ + 2 a (l² + a²/3) ψ̇].

Dimensionless form, DDE (17)
----------------------------
L = l/a, T = 2a/v, α² = 2ac(l² + a²/3)/I_A (natural angular frequency at v = 0), V = 1/(αT),
κ = d α / c; time t/T, θ = −τ/T ∈ [−1, 0], ′ = d/d(t/T).  Dividing (11) by I_A α² gives

    V² ψ″ + κ V ψ′ + κ V (2L/(L² + 1/3)) sin ψ + ψ
        = k(L) ∫_{−1}^{0} (L − 1 − 2θ) ψ(t+θ) dθ
          − (1/(L² + 1/3)) ∫_{−1}^{0} (L − 1 − 2θ) Q₃(θ) dθ + O(ψ⁵),
    k(L) = (L − 1)/(L² + 1/3).                                                           (17)

*Linear part.*  Linearising (14)–(15): τ = (a − x)/v, q = (l − x) ψ(t) − (l − a) ψ(t − (a−x)/v).
With x = a + 2aθ, l − x = a(L − 1 − 2θ), dx = 2a dθ:
∫(l − x)² dx = 2a(l² + a²/3) gives the ψ on the left and the memory term gives k(L)∫…; the
characteristic function is D(λ) = V²λ² + κVλ + 1 + κV·2L/(L²+1/3) − k ∫(L−1−2θ)e^{λθ}dθ.
``extras["linear_dde"](values)`` returns it as coefficients (see :func:`linear_dde`).

*Cubic part* (derived here; the paper's f, g are garbled in our copy).  Work in x-space, where the
torque weight (l − x) is exact.  For fixed x put s₀ = a − x, u₀ = ψ(t − s₀/v), w = ψ(t) − u₀.
Expanding (14) with cos ≈ 1 − (·)²/2 gives s = s₀ + δ, δ = s₀ψ²/2 + (l − a) w²/2 + O(ψ⁴).
In (15), ψ(t − s/v) = u₀ − ψ̇(t − s₀/v) δ/v + O(ψ⁵), so sin(ψ − ψ(t − s/v)) = w − w³/6 +
ψ̇(t − s₀/v) δ/v + O(ψ⁵) and

    q = (l − x)ψ − (l − a)u₀ + s₀ψ³/3 + (l − a)(w²ψ/2 − w³/6)
        + (l − a)(ψ̇(t − s₀/v)/v)(s₀ψ²/2 + (l − a)w²/2).

In the dimensionless variables (s₀ = −2aθ, ψ̇/v = ψ′/(2a)) the cubic part of q is a·Q₃ with

    Q₃(θ) = −(2/3) θ ψ³ + (L − 1)(w²ψ/2 − w³/6) + (L − 1) ψ′(t+θ) (−θψ²/2 + (L − 1) w²/4),
    ψ = ψ(t), w = ψ(t) − ψ(t+θ),

which gives the last term of (17).  The damping adds −κV(2L/(L²+1/3))(−ψ³/6) through sin ψ.
Both parts are odd in ψ (the tyre is symmetric), so the quadratic terms vanish.  The expansion is
checked in the tests against the exact implicit geometry: the residual of (linear + cubic) is
O(ε⁵) for a history of size ε.  ``extras["cubic_functional"]`` is the CasADi-compatible function
(θ, ψ, ψ(t+θ), ψ′(t+θ), L) -> Q₃; ``extras["nonlinear_dde"](values)`` is the whole right-hand
side of (17), truncated at third order, in first-order form for the DDE Hopf analysis.

Parameters and aliases
----------------------
Physical parameters (SI): ``a`` [m], ``l`` [m], ``c`` [N/m²], ``I_A`` [kg m²], ``v`` [m/s],
``d`` [N s/m²].  The paper's dimensionless ``L``, ``V`` and ``kappa`` are aliases accepted wherever
parameter names are (``-p L=3 -p V=0.1``); each determines one physical parameter, resolved in
this order: ``L`` -> l = L·a, then ``V`` -> v = 2aαV with α from the resolved l, then ``kappa`` ->
d = κ c/α.  Giving an alias together with the parameter it determines (``l`` and ``L``) is an
error; the other physical parameters keep their values (defaults or given).

States: ``psi`` [rad] caster angle, ``Omega`` [rad/s] its rate.  Functional: ``M_contact`` [N m].
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

import casadi as ca
import numpy as np

from .core import Model, ModelBuilder


def dimensionless(values: Mapping[str, float]) -> dict[str, float]:
    """The paper's dimensionless groups at physical parameter values.

    Args:
        values: resolved physical parameters ``a, l, c, I_A, v, d`` (SI).

    Returns:
        dict with ``L`` = l/a, ``T`` = 2a/v [s], ``alpha`` [rad/s], ``V`` = 1/(αT),
        ``kappa`` = dα/c and ``k`` = (L − 1)/(L² + 1/3).
    """
    a, l, c, I_A, v = (float(values[n]) for n in ("a", "l", "c", "I_A", "v"))
    d = float(values.get("d", 0.0))
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    T = 2 * a / v
    L = l / a
    return {"L": L, "T": T, "alpha": alpha, "V": 1 / (alpha * T), "kappa": d * alpha / c,
            "k": (L - 1) / (L * L + 1 / 3)}


def linear_dde(values: Mapping[str, float]) -> dict[str, object]:
    """The linear part of DDE (17) as m2 ψ″ + m1 ψ′ + m0 ψ = ∫_{−tau}^0 (Σ_j kernel[j] θ^j) ψ(t+θ) dθ.

    Time is dimensionless (t/T); ``time_scale`` T [s] converts: λ_phys = λ/T.

    Args:
        values: resolved physical parameters (SI), e.g. ``model.resolve({"L": 3, "V": 0.1})``.

    Returns:
        dict ``m2`` = V², ``m1`` = κV, ``m0`` = 1 + κV·2L/(L²+1/3), ``tau`` = 1,
        ``kernel`` = [k(L−1), −2k], ``time_scale`` = T [s], ``alpha`` = α [rad/s], and for
        convenience ``L``, ``V``, ``kappa``.
    """
    g = dimensionless(values)
    V, L, kap, k = g["V"], g["L"], g["kappa"], g["k"]
    return {"m2": V * V, "m1": kap * V, "m0": 1 + kap * V * 2 * L / (L * L + 1 / 3), "tau": 1.0,
            "kernel": [k * (L - 1), -2 * k], "time_scale": g["T"], "alpha": g["alpha"],
            "L": L, "V": V, "kappa": kap}


def cubic_functional(theta, psi0, psi_th, dpsi_th, L):
    """Q₃(θ): the cubic part of the dimensionless deformation q/a at x = a + 2aθ (module docstring).

    Works on floats, numpy arrays and CasADi expressions.

    Args:
        theta: θ ∈ [−1, 0].
        psi0: ψ(t) [rad].
        psi_th: ψ(t+θ) [rad].
        dpsi_th: ψ′(t+θ), derivative with respect to dimensionless time t/T [rad].
        L: l/a.

    Returns:
        Q₃(θ); the cubic torque term of (17) is −∫_{−1}^0 (L−1−2θ) Q₃ dθ / (L² + 1/3).
    """
    w = psi0 - psi_th
    return (-2.0 / 3.0 * theta * psi0 ** 3 + (L - 1) * (w * w * psi0 / 2 - w ** 3 / 6)
            + (L - 1) * dpsi_th * (-theta * psi0 ** 2 / 2 + (L - 1) * w * w / 4))


def nonlinear_dde(values: Mapping[str, float]) -> dict[str, object]:
    """DDE (17) truncated at third order, in first-order form x = (ψ, ψ′), dimensionless time.

    x′(t) = f(x(t), [], ∫_{−1}^{0} g(θ, x(t), x(t+θ)) dθ): no discrete delay, one distributed
    interval of length ``tau`` = 1 with two integrands g = ((L−1−2θ) ψ(t+θ), (L−1−2θ) Q₃(θ)).

    Args:
        values: resolved physical parameters (SI).

    Returns:
        dict ``n`` = 2, ``delays`` = [] (discrete delays), ``tau`` = 1 (distributed interval),
        ``f``: ``ca.Function(x0[2], xd[0], I[2]) -> x′[2]``, ``g``: ``ca.Function(theta, x0[2],
        xth[2]) -> [2]``, ``state_names`` ("psi", "psi_prime"), ``time_scale`` T [s], ``alpha``.
    """
    dl = dimensionless(values)
    V, L, kap, k = dl["V"], dl["L"], dl["kappa"], dl["k"]
    N2 = L * L + 1 / 3
    x0 = ca.SX.sym("x0", 2)
    xd = ca.SX.sym("xd", 0)
    integ = ca.SX.sym("I", 2)
    th = ca.SX.sym("theta")
    xth = ca.SX.sym("xth", 2)
    psi, om = x0[0], x0[1]
    acc = (-kap * V * om - kap * V * (2 * L / N2) * ca.sin(psi) - psi + k * integ[0] - integ[1] / N2) / (V * V)
    f = ca.Function("delay_tyre_f", [x0, xd, integ], [ca.vertcat(om, acc)], ["x0", "xd", "I"], ["xdot"])
    wgt = L - 1 - 2 * th
    g = ca.Function("delay_tyre_g", [th, x0, xth],
                    [ca.vertcat(wgt * xth[0], wgt * cubic_functional(th, psi, xth[0], xth[1], L))],
                    ["theta", "x0", "xth"], ["g"])
    return {"n": 2, "delays": [], "tau": 1.0, "f": f, "g": g, "state_names": ("psi", "psi_prime"),
            "time_scale": dl["T"], "alpha": dl["alpha"]}


def _geometry_functions() -> tuple[ca.Function, ca.Function]:
    s, psi, lag, a, l, v, dlag = (ca.SX.sym(n) for n in ("s", "psi", "psi_lag", "a", "l", "v", "psi_dot_lag"))
    lmx = s * ca.cos(psi) + (l - a) * ca.cos(psi - lag)
    q = s * ca.sin(psi) + (l - a) * ca.sin(psi - lag)
    geo = ca.Function("delay_tyre_geometry", [s, psi, lag, a, l], [lmx, q],
                      ["s", "psi", "psi_lag", "a", "l"], ["l_minus_x", "q"])
    dxdt = -v * ca.cos(psi) + (l - a) * dlag * ca.sin(psi - lag)
    dx = ca.Function("delay_tyre_dx_dtau", [psi, lag, dlag, a, l, v], [dxdt],
                     ["psi", "psi_lag", "psi_dot_lag", "a", "l", "v"], ["dx_dtau"])
    return geo, dx


def contact_torque_exact(values: Mapping[str, float], psi_lag: Callable, psi_dot_lag: Callable,
                         n: int = 64, tol: float = 1e-14) -> float:
    """M_contact [N m] exactly, at constant speed v, for a given history (Eqs. 11, 14, 15).

    For each Gauss–Legendre node x in [−a, a], Eq. (14) is solved for s = vτ by Newton
    (from s = a − x), then q follows from (15) and the torque from (11).

    Args:
        values: resolved physical parameters (SI).
        psi_lag: τ -> ψ(t − τ) [rad] for τ >= 0 (vectorised over numpy arrays); psi_lag(0) = ψ(t).
        psi_dot_lag: τ -> ψ̇(t − τ) [rad/s].
        n: number of Gauss–Legendre nodes on [−a, a].
        tol: Newton tolerance on s [m].

    Returns:
        The contact torque about the king pin [N m].
    """
    a, l, c, v = (float(values[k]) for k in ("a", "l", "c", "v"))
    xg, wg = np.polynomial.legendre.leggauss(n)
    x = a * xg
    psi = float(psi_lag(0.0))
    s = a - x
    for _ in range(60):
        lag = psi_lag(s / v)
        F = s * math.cos(psi) + (l - a) * np.cos(psi - lag) - (l - x)
        dF = math.cos(psi) - (l - a) * np.sin(psi - lag) * psi_dot_lag(s / v) / v
        step = F / dF
        s = s - step
        if np.max(np.abs(step)) < tol:
            break
    q = s * math.sin(psi) + (l - a) * np.sin(psi - psi_lag(s / v))
    return float(-c * a * np.sum(wg * (l - x) * q))


def build() -> Model:
    b = ModelBuilder("delay-tyre", "Memory (delay) tyre: rigid carcass, whole contact line sticking, sigma = 0 "
                     "(Stépán 1998, Sec. 5)", doc=__doc__, kind="dde")
    a = b.parameter("a", unit="m", default=0.05, min=0, max=1.0, min_inclusive=False, ref="Sec. 5, Fig. 1",
                    description="half length of the contact line")
    l = b.parameter("l", unit="m", default=0.15, min=0, max=10.0, ref="Sec. 5, Fig. 1",
                    description="caster length (king pin to wheel centre)")
    b.parameter("c", unit="N/m2", default=2.0e5, min=0, max=1e10, min_inclusive=False, ref="Eq. (11)",
                    description="lateral stiffness of the tread per unit length of contact line")
    I_A = b.parameter("I_A", unit="kg.m2", default=0.5, min=0, max=1e4, min_inclusive=False, ref="Eq. (11)",
                      description="yaw moment of inertia of caster and wheel about the king pin")
    v = b.parameter("v", unit="m/s", default=1.0, min=0, max=500.0, min_inclusive=False, ref="Eq. (12)",
                    description="towing speed")
    d = b.parameter("d", unit="N.s/m2", default=0.0, min=0, max=1e8, ref="Fig. 6 (our Kelvin-Voigt tread model)",
                    description="viscous damping of the tread per unit length of contact line")

    def _alpha(vals):
        return math.sqrt(2 * vals["a"] * vals["c"] * (vals["l"] ** 2 + vals["a"] ** 2 / 3) / vals["I_A"])

    b.alias("L", unit="1", description="dimensionless caster length l/a", determines="l",
            to_physical=lambda vals, L: L * vals["a"], from_physical=lambda vals: vals["l"] / vals["a"],
            min=0, ref="Eq. (17)")
    b.alias("V", unit="1", description="dimensionless towing speed 1/(alpha T), T = 2a/v", determines="v",
            to_physical=lambda vals, V: 2 * vals["a"] * _alpha(vals) * V,
            from_physical=lambda vals: vals["v"] / (2 * vals["a"] * _alpha(vals)),
            min=0, min_inclusive=False, ref="Eq. (17)")
    b.alias("kappa", unit="1", description="dimensionless tread damping d alpha / c", determines="d",
            to_physical=lambda vals, k: k * vals["c"] / _alpha(vals),
            from_physical=lambda vals: vals["d"] * _alpha(vals) / vals["c"], min=0, ref="Fig. 6")

    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    M_contact = b.functional("M_contact", unit="N.m",
                             description="torque of the tread forces about the king pin, -c int (l-x) q dx "
                                         "(Eq. 11), supplied by the contact-line memory")
    M_damp = -d * (2 * a * l * v * ca.sin(psi) + 2 * a * (l ** 2 + a ** 2 / 3) * Omega)
    b.mode("sticking", {psi: Omega, Omega: (M_contact + M_damp) / I_A},
           aux={"M_damping": M_damp}, description="whole contact line sticking (Eqs. 11-13)")
    b.output("M_damping", M_damp, unit="N.m", description="torque of the tread damping about the king pin")

    geo, dx = _geometry_functions()
    b.extras.update({
        "linear_dde": linear_dde,
        "dimensionless": dimensionless,
        "nonlinear_dde": nonlinear_dde,
        "cubic_functional": cubic_functional,
        "geometry": geo,
        "geometry_dx_dtau": dx,
        "contact_torque_exact": contact_torque_exact,
    })
    return b.build()
