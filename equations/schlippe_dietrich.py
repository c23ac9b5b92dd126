r"""Model ``schlippe-dietrich``: the straight-tangent (von Schlippe–Dietrich) approximation of the
stretched-string tyre ``string-tyre`` (Pacejka, *Tyre and Vehicle Dynamics*, ch. 5; Besselink 2000).

Same geometry, parameters and free parts as ``string-tyre`` (see its docstring): caster frame x
forward from the wheel centre, contact [−a, a], king pin at x = l, string deflection q, relaxation
length σ, foundation stiffness c, yaw inertia I_A, king-pin damper k.  The exact model keeps the
whole contact line as a memory of the leading point's path; this one replaces it by the **straight
line between the leading and trailing deflections** q1 = q(a), q2 = q(−a):

    q(x) = (q1 + q2)/2 + (q1 − q2) x / (2a),     −a <= x <= a.

Leading edge: exactly the string tyre's (9′) (points stick, no kink: q_x(a) = −q1/σ)

    q̇1 = v sin ψ + (l − a) Ω − (q1/σ)(v cos ψ − q1 Ω).

Trailing edge: the trailing point is a contact point and sticks, so the kinematic equation (12),
q_t = v sin ψ + (l − x) ψ̇ + q_x (v cos ψ − q ψ̇), holds there; the straight line gives its slope
q_x(−a) = (q1 − q2)/(2a) (von Schlippe's approximation: the trailing point moves along the chord
to the leading point):

    q̇2 = v sin ψ + (l + a) Ω + ((q1 − q2)/(2a)) (v cos ψ − q2 Ω).

Torque about the king pin, the moment of c q over the whole string (contact and both free parts,
the free parts as in ``string-tyre``):

    ∫_{−a}^{a} (l − x) q dx = a l (q1 + q2) − (a²/3)(q1 − q2),
    I_A Ω̇ = −c [ q1 (a l − a²/3 + σ(l − a − σ)) + q2 (a l + a²/3 + σ(l + a + σ)) ] − k Ω.

Linearisation, ψ = e^{λt} etc.: a 4 × 4 Jacobian, i.e. a quartic characteristic polynomial (the
exact model's D(λ) has infinitely many roots; this one has four).  Exact properties (tested):
* l = a + σ is a stability boundary at every speed, as for the string tyre: the straight line
  q = (l − x) ψ (q1 = σψ, q2 = (2a + σ)ψ) is invariant, and on it I_A ψ̈ = −c K0 ψ with the string
  tyre's K0, ω = (cK0/I_A)^{1/2};
* a → 0: q2 → q1 (the chord relaxes in time 2a/v) and the model becomes the point-contact
  relaxation model, with l_cr = σ.

States: ``psi`` [rad], ``Omega`` [rad/s], ``q1`` [m], ``q2`` [m].
"""

from __future__ import annotations

import casadi as ca

from .core import Model, ModelBuilder
from .string_tyre import declare_parameters


def build() -> Model:
    b = ModelBuilder("schlippe-dietrich", "Straight-tangent (von Schlippe-Dietrich) approximation of the "
                     "stretched-string tyre: leading and trailing deflections, straight contact line",
                     doc=__doc__, kind="ode")
    par = declare_parameters(b)
    a, sigma, l, c, I_A, v, k = (par[n] for n in ("a", "sigma", "l", "c", "I_A", "v", "k"))

    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    q1 = b.state("q1", unit="m", description="lateral deflection of the string at the leading edge x = a")
    q2 = b.state("q2", unit="m", description="lateral deflection of the string at the trailing edge x = -a")
    M = -c * (q1 * (a * l - a * a / 3 + sigma * (l - a - sigma)) + q2 * (a * l + a * a / 3 + sigma * (l + a + sigma)))
    dq1 = v * ca.sin(psi) + (l - a) * Omega - (q1 / sigma) * (v * ca.cos(psi) - q1 * Omega)
    dq2 = v * ca.sin(psi) + (l + a) * Omega + ((q1 - q2) / (2 * a)) * (v * ca.cos(psi) - q2 * Omega)
    b.mode("sticking", {psi: Omega, Omega: (M - k * Omega) / I_A, q1: dq1, q2: dq2}, aux={"M_tyre": M},
           description="contact points sticking, straight contact line between the edges")
    b.output("M_tyre", M, unit="N.m", description="torque of the string's foundation force about the king pin")
    return b.build()
