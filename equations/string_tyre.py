r"""Model ``string-tyre``: the stretched-string tyre with contact-line memory (σ > 0).

The memory tyre of Stépán (1998, Sec. 5, model ``delay-tyre``) has no relaxation length (σ = 0);
the creep tyre (Sec. 4, ``creep-tyre``) has relaxation but no memory.  This model has both: it is
the model of Takács, Orosz & Stépán, *Delay effects in shimmy dynamics of wheels with stretched
string-like tyres*, Eur. J. Mech. A/Solids 28 (2009) 516–525.  Everything below is derived here;
the paper's equation numbers refer to Stépán (1998).

Geometry and conventions (as ``delay-tyre``, paper Fig. 1)
----------------------------------------------------------
Caster frame: x forward from the wheel centre, contact [−a, a] (leading edge L at x = a, trailing
edge E at x = −a), king pin A at x = l, moving at (v t, 0) on the ground; ψ the caster angle,
Ω = ψ̇.  q(x, t) is the lateral deflection of the tyre (a string under tension on an elastic
foundation of stiffness ``c`` per unit length) relative to the rim, over the **whole** string
x ∈ (−∞, ∞): the contact part and the two free parts.

Free parts.  A massless string with tension S on the foundation c obeys S q″ = c q off the
ground, so with σ² = S/c (the relaxation length) the deflection decays away from the contact:

    q(x) = q1 e^{−(x−a)/σ}   (x > a),          q(x) = q2 e^{(x+a)/σ}   (x < −a),

q1 = q(a) (leading edge, a state), q2 = q(−a) (trailing edge).  The string enters the contact
without a kink: q_x(a−) = −q1/σ.  At the trailing edge the slope may jump (the ground carries the
concentrated force; saturation is a later step).

Contact part: points stick.  A contact point keeps its ground position; differentiating it
(Eq. 12 of the paper, with the exact factor) gives

    q_t = v sin ψ + (l − x) ψ̇ + q_x (v cos ψ − q ψ̇),                                 (12)

and at x = a, with q_x(a) = −q1/σ, the leading-edge equation (the creep tyre's Eq. 9, exactly)

    q̇1 = v sin ψ + (l − a) ψ̇ − (q1/σ)(v cos ψ − q1 ψ̇).                              (9′)

Exact contact memory (generalising Eqs. 14–15).  The point found at x at time t was laid down at
the leading edge at t − τ, with deflection q1(t − τ), at ground position
A(t − τ) − (l − a) e_x(t − τ) + q1(t − τ) e_y(t − τ).  Projecting its position relative to A(t)
on e_x(t), e_y(t) (s = v τ the distance A travelled meanwhile, ψ_τ = ψ(t − τ), q1_τ = q1(t − τ)):

    l − x = s cos ψ + (l − a) cos(ψ − ψ_τ) − q1_τ sin(ψ − ψ_τ),                        (14′)
    q     = s sin ψ + (l − a) sin(ψ − ψ_τ) + q1_τ cos(ψ − ψ_τ).                         (15′)

These are ``extras["geometry"]`` (a CasADi function; q1 ≡ 0 gives the delay tyre's (14)–(15)).

Torque (Eq. 11 over the whole string).  The foundation pulls the rim towards the string with
c q e_y per unit length; its moment about A is −c (l − x) q, so

    I_A ψ̈ = −c ∫_{−∞}^{∞} (l − x) q dx − k ψ̇.

The two free parts integrate in closed form (∫_0^∞ (l − a − u) e^{−u/σ} du = σ(l − a − σ),
∫_0^∞ (l + a + u) e^{−u/σ} du = σ(l + a + σ)):

    M = −c [ ∫_{−a}^{a} (l − x) q dx + σ(l − a − σ) q1 + σ(l + a + σ) q2 ] − k ψ̇.

Linear model
------------
Linearising (14′)–(15′): τ = (a − x)/v and q(x, t) = (l − x) ψ(t) + y(t − τ), where
y = q1 − (l − a) ψ is the lateral ground position of the leading contact point; (9′) becomes

    ẏ = −(v/σ) y + (v/σ)(σ − l + a) ψ,

and q2 = (l + a) ψ(t) + y(t − 2a/v).  With ψ = e^{λt}, y = Y e^{λt}:

    Y(λ) = v (σ − l + a) / (σ λ + v),
    G(λ) = ∫_0^{2a} (l − a + s) e^{−λ s/v} ds = (l − a)(1 − E)/μ + (1 − E)/μ² − 2a E/μ,
           μ = λ/v, E = e^{−2aλ/v},
    K0   = 2a(l² + a²/3) + σ(l − a − σ)(l − a) + σ(l + a + σ)(l + a),

and the characteristic function (ψ(t) terms in K0, the memory through Y)

    D(λ) = I_A λ² + k λ + c [ K0 + Y(λ) ( G(λ) + σ(l − a − σ) + σ(l + a + σ) E ) ].        (D)

It is meromorphic with one pole at λ = −v/σ; D̃ = (σλ + v) D / v is entire, has exactly the roots
of D (D̃(−v/σ) = c (σ − l + a)[G + σ(l−a−σ) + σ(l+a+σ)E](−v/σ) ≠ 0 in general; in any case no root is
added or lost where D is finite), and is a retarded quasi-polynomial of third order.
:func:`characteristic` evaluates (D) directly (a second, independent implementation used by the
tests).

DDE form (``extras["linear_dde"]``).  Time in units of T = 2a/v (the delay tyre's), Λ = λT,
S = σ/a, L = l/a, s = S/2 = σ/(2a), γ = c a³ T²/I_A, κ′ = k T/I_A, Ω0² = γ K0/a³.  Dividing
(σλ + v) D by v I_A/T²:

    D̃(Λ) = (1 + sΛ)(Λ² + κ′Λ + Ω0²)
           + γ (S − L + 1) [ 2∫_{−1}^{0} (L − 1 − 2θ) e^{Λθ} dθ + S(L − 1 − S) + S(L + 1 + S) e^{−Λ} ],

i.e. the scalar third-order DDE

    s ψ‴ + (1 + sκ′) ψ″ + (κ′ + sΩ0²) ψ′ + (Ω0² + γ(S − L + 1) S (L − 1 − S)) ψ
        = ∫_{−1}^{0} (k0 + k1 θ) ψ(t + θ) dθ + b ψ(t − 1),
    k0 = −2γ(S − L + 1)(L − 1),  k1 = 4γ(S − L + 1),  b = −γ(S − L + 1) S (L + 1 + S),

the :class:`~shimmy_fmu.analysis.dde.linear.LinearDDE` with ``m3`` = s.  (It is the ODE
ẏ = … eliminated: y is the exponentially filtered ψ, which is why the order rises by one.)

Limits (each a test).
* σ → 0: s → 0, b → 0, and D̃ → Λ² + κ′Λ + γ·2(L² + 1/3) − 2γ(L − 1)∫(L − 1 − 2θ)e^{Λθ}dθ,
  which is γ·2(L² + 1/3) times the delay tyre's D of Eq. (17) with V² = 1/(α T)²: the same roots.
* a → 0 (no contact): G → 0, E → 1, K0 → 2σ²l, Y + l = σ(v + lλ)/(σλ + v), so
  (σλ + v) D = (σλ + v)(I_A λ² + kλ) + 2cσ²l (v + lλ); for k = 0 the cubic
  σ I_A λ³ + v I_A λ² + 2cσ²l² λ + 2cσ²l v is Hurwitz iff v I_A·2cσ²l² > σ I_A·2cσ²l v, i.e.
  **l > σ**: l_cr = σ.
* v → ∞ (T → 0): the memory shrinks to the leading edge and the model becomes the creep tyre's
  linearisation, whose boundary is l_cr = a + σ (Eq. 10).  In fact l = a + σ is a boundary at
  **every** speed: there σ − l + a = 0, Y ≡ 0, the memory drops out and D = I_A λ² + kλ + c K0
  (roots ±i (cK0/I_A)^{1/2} for k = 0); at high speed it is the only one (tested at 300 m/s).
  Nonlinearly, q1 = σ tan ψ is then invariant under (9′) and keeps the whole contact line on the
  ξ axis: the motion is conservative and the Hopf point degenerate (as the delay tyre's L = 1).

Other extras: ``characteristic_matrix`` (Δ(λ) of x = (ψ, Ω, q1), det Δ = (λ + v/σ) D/I_A) and
``memory_torque_exact`` (M_memory for a given history, exact (14′)–(15′)), used by the Hopf normal
form (:mod:`shimmy_fmu.analysis.dde.string_hopf`) and the time domain
(:mod:`shimmy_fmu.analysis.dde.string_simulate`); ``groups`` (the dimensionless groups).

States: ``psi`` [rad], ``Omega`` [rad/s], ``q1`` [m] (leading-edge deflection).  Functional:
``M_memory`` [N m], the torque of the contact part and the rear free part, −c[∫_{−a}^{a}(l − x)q dx
+ σ(l + a + σ) q2], supplied by the contact-line memory (14′)–(15′).
"""

from __future__ import annotations

import math
from typing import Mapping

import casadi as ca
import numpy as np

from .core import Model, ModelBuilder


def groups(values: Mapping[str, float]) -> dict[str, float]:
    """The dimensionless groups of the DDE form (module docstring).

    Args:
        values: resolved physical parameters ``a, sigma, l, c, I_A, v, k`` (SI).

    Returns:
        dict ``T`` = 2a/v [s], ``L`` = l/a, ``S`` = σ/a, ``s`` = σ/(2a), ``gamma`` = c a³ T²/I_A,
        ``kappa`` = k T/I_A, ``Omega0sq`` = γ K0/a³, ``alpha`` = sqrt(2ac(l² + a²/3)/I_A) [rad/s]
        (the delay tyre's natural frequency, for ``omega_over_alpha``).
    """
    a, sig, l, c, I_A, v = (float(values[n]) for n in ("a", "sigma", "l", "c", "I_A", "v"))
    k = float(values.get("k", 0.0))
    T = 2 * a / v
    L, S = l / a, sig / a
    gam = c * a ** 3 * T * T / I_A
    K0 = 2 * (L * L + 1 / 3) + S * (L - 1 - S) * (L - 1) + S * (L + 1 + S) * (L + 1)
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    return {"T": T, "L": L, "S": S, "s": S / 2, "gamma": gam, "kappa": k * T / I_A, "Omega0sq": gam * K0,
            "alpha": alpha}


def linear_dde(values: Mapping[str, float]) -> dict[str, object]:
    """The linear DDE of (σλ + v) D / v in time units T = 2a/v (module docstring), as
    m3 ψ‴ + m2 ψ″ + m1 ψ′ + m0 ψ = ∫_{−1}^0 (k0 + k1 θ) ψ(t+θ) dθ + b ψ(t − 1).

    Args:
        values: resolved physical parameters (SI).

    Returns:
        dict ``m3``, ``m2``, ``m1``, ``m0``, ``tau`` = 1, ``kernel`` = [k0, k1], ``delays`` =
        [(b, 1)], ``time_scale`` = T [s], ``alpha`` [rad/s], and the groups ``L``, ``S``, ``s``,
        ``gamma``, ``kappa``.
    """
    g = groups(values)
    s, L, S, gam, kap, W2 = g["s"], g["L"], g["S"], g["gamma"], g["kappa"], g["Omega0sq"]
    r = gam * (S - L + 1)
    return {"m3": s, "m2": 1 + s * kap, "m1": kap + s * W2, "m0": W2 + r * S * (L - 1 - S), "tau": 1.0,
            "kernel": [-2 * r * (L - 1), 4 * r], "delays": [(-r * S * (L + 1 + S), 1.0)],
            "time_scale": g["T"], "alpha": g["alpha"], "L": L, "S": S, "s": s, "gamma": gam, "kappa": kap}


def characteristic(values: Mapping[str, float], lam) -> np.ndarray:
    """D(λ) of formula (D) in physical time [N m], directly (λ in 1/s, vectorised; λ ≠ 0, −v/σ).

    Independent of :func:`linear_dde` (no rescaling, no DDE coefficients): the tests compare the
    two, (σλ + v) D(λ) / (v I_A / T²) = D̃(λT).
    """
    a, sig, l, c, I_A, v = (float(values[n]) for n in ("a", "sigma", "l", "c", "I_A", "v"))
    k = float(values.get("k", 0.0))
    lam = np.asarray(lam, dtype=complex)
    mu = lam / v
    E = np.exp(-2 * a * mu)
    G = (l - a) * (1 - E) / mu + (1 - E) / mu ** 2 - 2 * a * E / mu
    Y = v * (sig - l + a) / (sig * lam + v)
    K0 = 2 * a * (l * l + a * a / 3) + sig * (l - a - sig) * (l - a) + sig * (l + a + sig) * (l + a)
    return I_A * lam ** 2 + k * lam + c * (K0 + Y * (G + sig * (l - a - sig) + sig * (l + a + sig) * E))


def characteristic_matrix(values: Mapping[str, float], lam: complex) -> np.ndarray:
    """Δ(λ) = λI − L(e^{λθ}) of the linearised first-order system x = (ψ, Ω, q1) in physical time
    (1/s): with G, E of formula (D) and the linear memory torque
    M_lin = −c[(K_c + σ(l+a+σ)(l+a) − (l−a)(G + σ(l+a+σ)E)) ψ + (G + σ(l+a+σ)E + σ(l−a−σ)) q1]
    (front free part included; K_c = 2a(l² + a²/3)):

        Δ = [[λ, −1, 0], [−M_ψ/I_A, λ + k/I_A, −M_q/I_A], [−v, −(l − a), λ + v/σ]].

    det Δ = (λ + v/σ) D(λ)/I_A (tested), so its roots are those of (D)."""
    a, sig, l, c, I_A, v = (float(values[n]) for n in ("a", "sigma", "l", "c", "I_A", "v"))
    k = float(values.get("k", 0.0))
    lam = complex(lam)
    mu = lam / v
    E = np.exp(-2 * a * mu)
    G = (l - a) * (1 - E) / mu + (1 - E) / mu ** 2 - 2 * a * E / mu
    Kc = 2 * a * (l * l + a * a / 3)
    rear = sig * (l + a + sig)
    Mpsi = -c * (Kc + rear * (l + a) - (l - a) * (G + rear * E))
    Mq = -c * (G + rear * E + sig * (l - a - sig))
    return np.array([[lam, -1, 0], [-Mpsi / I_A, lam + k / I_A, -Mq / I_A], [-v, -(l - a), lam + v / sig]],
                    dtype=complex)


def _geometry_function() -> ca.Function:
    s, psi, lag, q1lag, a, l = (ca.SX.sym(n) for n in ("s", "psi", "psi_lag", "q1_lag", "a", "l"))
    d = psi - lag
    lmx = s * ca.cos(psi) + (l - a) * ca.cos(d) - q1lag * ca.sin(d)
    q = s * ca.sin(psi) + (l - a) * ca.sin(d) + q1lag * ca.cos(d)
    return ca.Function("string_tyre_geometry", [s, psi, lag, q1lag, a, l], [lmx, q],
                       ["s", "psi", "psi_lag", "q1_lag", "a", "l"], ["l_minus_x", "q"])


def memory_torque_exact(values: Mapping[str, float], psi_lag, psi_dot_lag, q1_lag, q1_dot_lag, n: int = 64,
                        tol: float = 1e-15) -> float:
    """M_memory [N m] exactly, at constant speed, for a given history (Eqs. 11, 14′, 15′).

    The leading point's ground path relative to A(t) is P(τ) = −vτ e_ξ − (l − a) e_x(ψ(t−τ)) +
    q1(t−τ) e_y(ψ(t−τ)); for each Gauss–Legendre node x in [−a, a] (and x = −a for q2) Newton
    solves P(τ)·e_x(ψ(t)) = −(l − x) for τ from the linear value (a − x)/v, with the exact
    derivative; then q = P(τ)·e_y(ψ(t)) and M_memory = −c [∫(l − x) q dx + σ(l + a + σ) q2].

    Args:
        values: resolved physical parameters (SI).
        psi_lag, q1_lag: τ -> ψ(t − τ) [rad], q1(t − τ) [m] for τ >= 0 (vectorised).
        psi_dot_lag, q1_dot_lag: their time derivatives (ψ̇ [rad/s], q̇1 [m/s]) at t − τ.
        n: Gauss–Legendre nodes.
        tol: Newton tolerance on vτ [m] (one more step is taken after it is met).

    Returns:
        M_memory [N m].
    """
    a, sig, l, c, v = (float(values[k]) for k in ("a", "sigma", "l", "c", "v"))
    xg, wg = np.polynomial.legendre.leggauss(n)
    x = np.r_[a * xg, -a]
    psi = float(psi_lag(0.0))
    ex = np.array([math.cos(psi), math.sin(psi)])
    ey = np.array([-math.sin(psi), math.cos(psi)])

    def path(tau):
        p, q1 = psi_lag(tau), q1_lag(tau)
        P = np.stack([-v * tau + (l - a) * -np.cos(p) - q1 * np.sin(p), -(l - a) * np.sin(p) + q1 * np.cos(p)])
        dp, dq = psi_dot_lag(tau), q1_dot_lag(tau)
        # d/dτ of P (τ runs backwards in time: d/dτ = −d/dt)
        dP = -np.stack([v + (l - a) * np.sin(p) * dp - dq * np.sin(p) - q1 * np.cos(p) * dp,
                        -(l - a) * np.cos(p) * dp + dq * np.cos(p) - q1 * np.sin(p) * dp])
        return P, dP

    tau = (a - x) / v
    done = False
    for _ in range(60):
        P, dP = path(tau)
        f = ex @ P + (l - x)
        step = f / (ex @ dP)
        tau = tau - step
        if done:
            break
        done = bool(np.max(np.abs(step)) * v < tol)
    P, _ = path(tau)
    q = ey @ P
    return float(-c * (a * np.sum(wg * (l - x[:-1]) * q[:-1]) + sig * (l + a + sig) * q[-1]))


def declare_parameters(b: ModelBuilder) -> dict:
    """The string tyre's parameters (names are the contract: a, sigma, l, c, I_A, v, k), declared on
    ``b``; shared with the straight-tangent approximation (:mod:`.schlippe_dietrich`), which has the
    same physical parameters.  Returns name -> symbol."""
    a = b.parameter("a", unit="m", default=0.1, min=0, max=1.0, min_inclusive=False, ref="Sec. 5, Fig. 1",
                    description="half length of the contact line")
    sigma = b.parameter("sigma", unit="m", default=0.1, min=0, max=10.0, min_inclusive=False,
                        ref="Sec. 4, Eq. (9); free string q ~ exp(-|x - x_edge|/sigma)",
                        description="relaxation length of the string (sqrt(tension / c))")
    l = b.parameter("l", unit="m", default=0.3, min=0, max=10.0, min_inclusive=False, ref="Sec. 5, Fig. 1",
                    description="caster length (king pin to wheel centre)")
    c = b.parameter("c", unit="N/m2", default=1.0e5, min=0, max=1e10, min_inclusive=False, ref="Eq. (11)",
                    description="lateral stiffness of the string's foundation per unit length")
    I_A = b.parameter("I_A", unit="kg.m2", default=1.0, min=0, max=1e4, min_inclusive=False, ref="Eq. (11)",
                      description="yaw moment of inertia of caster and wheel about the king pin")
    v = b.parameter("v", unit="m/s", default=5.0, min=0, max=500.0, min_inclusive=False, ref="Eq. (12)",
                    description="towing speed")
    k = b.parameter("k", unit="N.m.s/rad", default=0.0, min=0, max=1e6, ref="our king-pin damper",
                    description="viscous damping of the king pin")

    return {"a": a, "sigma": sigma, "l": l, "c": c, "I_A": I_A, "v": v, "k": k}


def build() -> Model:
    b = ModelBuilder("string-tyre", "Stretched-string tyre with contact-line memory: relaxation length sigma > 0, "
                     "contact points sticking (Takacs, Orosz, Stepan 2009; sigma -> 0 is delay-tyre)",
                     doc=__doc__, kind="dde")
    par = declare_parameters(b)
    a, sigma, l, c, I_A, v, k = (par[n] for n in ("a", "sigma", "l", "c", "I_A", "v", "k"))

    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    q1 = b.state("q1", unit="m", description="lateral deflection of the string at the leading edge x = a")
    M_mem = b.functional("M_memory", unit="N.m",
                         description="torque of the contact part and the rear free part about the king pin, "
                                     "-c [int_{-a}^{a} (l-x) q dx + sigma (l+a+sigma) q(-a)], supplied by the "
                                     "contact-line memory (14')-(15')")
    M_front = -c * sigma * (l - a - sigma) * q1
    dq1 = v * ca.sin(psi) + (l - a) * Omega - (q1 / sigma) * (v * ca.cos(psi) - q1 * Omega)
    b.mode("sticking", {psi: Omega, Omega: (M_mem + M_front - k * Omega) / I_A, q1: dq1},
           aux={"M_front": M_front}, description="contact points sticking, leading edge without kink (9', 11)")
    b.output("M_front", M_front, unit="N.m", description="torque of the front free part of the string")
    b.extras.update({
        "linear_dde": linear_dde,
        "groups": groups,
        "characteristic": characteristic,
        "geometry": _geometry_function(),
        "memory_torque_exact": memory_torque_exact,
        "characteristic_matrix": characteristic_matrix,
    })
    return b.build()
