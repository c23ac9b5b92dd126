r"""Model ``creep-tyre``: elastic tyre with the stationary creep force, rigid king pin (Stépán 1998, Sec. 4).

**Geometry and sign conventions** (as ``rigid-wheel``; paper Fig. 1 and 4).  The vehicle tows the
king pin A at the constant speed ``v`` along the ground axis ξ; the king pin is rigid (s → ∞).
The caster of length ``l`` trails from A to the wheel centre C; ψ is the caster angle
(counter-clockwise seen from above), Ω = ψ̇.  The caster frame has its origin at the centre of the
contact line below C, x forwards along the wheel plane (A is at x = l) and y to the left.  The
contact line runs from the rear edge E (x = −a) to the leading edge L (x = a); q(x) is the
lateral deformation of the tyre (a stretched string, Pacejka 1988) and q0 = q(a) the deformation
of the leading edge.  Forces F_y act on the tyre in +y; the aligning moment M_z is counted
positive when it turns the wheel plane back towards the direction of travel (the paper's
convention in Eq. 8), i.e. M_z = −(moment about the contact centre about +z).

Variables (SI): ψ [rad], Ω [rad/s], q0 [m]; parameters ``I_A`` [kg m²] (yaw inertia of wheel and
caster about the king pin), ``l`` [m], ``v`` [m/s], ``a`` [m] (half contact length), ``sigma`` [m]
(relaxation length), ``c`` [N/m²] (lateral stiffness of the string foundation per unit length),
``N`` [N] (normal load), ``mu_d`` [1] (sliding friction), ``kappa`` [N s/m²] (contact damping,
below).  Alias ``l_rel`` = l/(a + sigma) (1 on the undamped stability boundary, Eq. 10).

Equations of motion (Eqs. 8–9), derived as follows.

**Yaw (Eq. 8).**  The ground acts on the tyre with the lateral force F_y at the contact centre
(x = 0) and the aligning moment M_z; the centre lies a distance l behind A along the caster, so its
moment about A is −l F_y, and with the damping terms of the contact (below)

    I_A ψ̈ = −l (F_y(q0) + F_d) − (M_z(q0) + M_d).

For q0 > 0 both F_y > 0 and M_z > 0 and both give ψ̈ < 0, while in steady rolling q0 > 0 goes
with ψ > 0 (q0 = σ tan ψ, below): the moment is restoring, as a trailing caster must feel.

**Leading edge (Eq. 9).**  A contact point that sticks has zero ground velocity.  Its position is
A − l e_x + x e_x + q e_y (e_x = (cos ψ, sin ψ), e_y = (−sin ψ, cos ψ)); the tread runs backwards
through the caster frame at the wheel's rolling speed ẋ = −v cos ψ (circumferential elasticity and
the longitudinal slip of the laterally deformed tread are neglected, as in the stretched-string
model), so the e_y component of the ground velocity vanishes if

    ∂q/∂t = v sin ψ + (l − x) ψ̇ + v cos ψ ∂q/∂x.

Ahead of the contact the free string obeys σ² q'' = q (σ² = tension / c), so q = q0 e^{−(x−a)/σ}
for x > a, and "no kink at L" (Pacejka) gives q'(a) = −q0/σ.  At x = a this is Eq. (9):

    q̇0 = v sin ψ + (l − a) ψ̇ − (v/σ) q0 cos ψ.

(The paper's PDE (12) carries the factor v cos ψ − q ψ̇ instead of v cos ψ, i.e. longitudinal
sticking of the deformed tread; at L that adds + q0² ψ̇/σ, which Eq. (9) omits.  We keep Eq. (9)
as printed; its cubic truncation is what the paper's Hopf claim refers to.)

**Stationary creep force and moment (Eqs. 6–7), derived from the stretched string.**  For a
constant drift angle ψ (ψ̇ = 0, ∂q/∂t = 0) the adhesion part of the contact line is straight in
the ground: q' = −tan ψ there, and with q'(a) = −q0/σ, q0 = σ tan ψ and

    q(x) = q0 (σ + a − x)/σ      (adhesion).

The ground force per unit length on the string is f = c q − S q'' (S = c σ²): f = c q where the
string is straight.  It is limited by μ_d times the contact pressure; we take the pressure
**uniform**, N/(2a), so |f| ≤ f_max = μ_d N/(2a) = c q_m with q_m = μ_d N/(2 a c).  Behind E the free
string decays, q = q(−a) e^{(x+a)/σ}, so q'(−a) = q(−a)/σ, which the straight adhesion line
(slope −q0/σ) cannot meet: pure adhesion would need a concentrated force at E, which the finite
friction cannot carry.  Hence (paper, Sec. 4) there is always a sliding zone at the rear,
−a ≤ x ≤ x_s, of length d = x_s + a, where f = f_max, σ² q'' = q − q_m.  With continuity of q and
q' at x_s (u = q − q_m):

    u(x) = u_s cosh((x − x_s)/σ) − q0 sinh((x − x_s)/σ),   u_s = q0 (σ + a − x_s)/σ − q_m,

and the condition q'(−a) = q(−a)/σ at E reduces to (u_s + q0) e^{d/σ} = −q_m, i.e.

    q_m (1 − e^{−d/σ}) = q0 (2σ + 2a − d)/σ.                                   (*)

The left side rises and is concave in d, the right side falls, so (*) has one root d ∈ [0, 2a]
for 0 ≤ q0 ≤ q0_sl, where d = 2a (the sliding zone reaches L) defines the full-sliding deflection

    q0_sl = (q_m / 2) (1 − e^{−2a/σ}) = μ_d N (1 − e^{−2a/σ}) / (4 a c).

(Then f = c q ≤ c q_m on the adhesion zone and the sliding velocity is opposite to f, as checked
numerically in the tests.)  Integrating f over the contact, with L_a = 2a − d the adhesion length:

    F_y = c q0 (L_a + L_a²/(2σ)) + c q_m d,
    M_z = −(c q0/σ) [ (σ + a) d L_a/2 − L_a (a² + a x_s + x_s²)/3 ] + c q_m d L_a / 2,

extended to q0 < 0 by odd symmetry (d depends on |q0|).  Limits (tested):

* small q0 (d → 0 like q0 (2σ + 2a)/q_m; the vanishing sliding zone carries the finite force
  c q0 (2σ + 2a) that pure adhesion would concentrate at E):

      F_y ≈ k_F q0,   k_F = 2 c (a + σ)² / σ        (cornering stiffness C_Fα = σ k_F = 2c(a+σ)²),
      M_z ≈ k_M q0,   k_M = (2 c a / σ) (σ (a + σ) + a²/3),

  Pacejka's string-model cornering and aligning stiffnesses; next terms F_y ≈ k_F q0 (1 − |q0|/q_m),
  M_z ≈ k_M q0 − (a + σ)(k_F/q_m) q0|q0| (expansion of (*) to second order): the law is not
  analytic at q0 = 0 (a q0|q0| term), as every brush/string law with partial sliding;
* q0 → q0_sl: d → 2a, L_a → 0, so F_y → μ_d N and M_z → 0 continuously (the slopes jump to 0:
  the law is C⁰, not C¹, at q0_sl);
* |q0| ≥ q0_sl (full sliding): F_y = μ_d N sign q0, M_z = 0 (uniform f, symmetric string).

The paper's printed Eq. (6) (linear up to q0_sl) and Eq. (7) (a sine fit) are garbled in our copy;
the derivation above replaces them.  Our q0_sl differs from the linear extrapolation
σ μ_d N / (2c(a+σ)²) of Eq. (6), because the partial sliding softens F_y before full sliding.

*Evaluation.*  d = |q0| δ; δ solves R(δ) = q_m δ φ(z) − (2σ + 2a − |q0| δ) = 0, z = |q0|δ/σ,
φ(z) = (1 − e^{−z})/z (series for small z), R'(δ) = q_m e^{−z} + |q0|.  R is increasing and
concave, so Newton from δ = 0 increases monotonically to the root; ``NEWTON_STEPS`` unrolled steps
(symbolic, so CasADi differentiates them) reach machine precision on |q0| ≤ q0_sl (tested).  The
saturation is exact: ``ca.if_else(|q0| < q0_sl, partial sliding, full sliding)``, no smoothing.  The
default mode has no switching functions because the generic simulator stops at their zeros; its
adaptive Dormand–Prince step passes the kinks at |q0| = q0_sl (tests compare with event-restarted
integration).  At q0 = 0 CasADi differentiates |q0| with sign(0) = 0, so the exact Jacobian there is
right (the |q0| terms are multiplied by q0), and the second and third derivatives of F_y, M_z come
out as those of the linear law, zero (see "Hopf bifurcation and cycles" below).

**Contact damping** ``kappa`` (the paper's "viscous damping at the tire-ground contact", κ of
Fig. 2): a Kelvin–Voigt tread, force per unit length κ ∂q/∂t in parallel with c q, over the whole
contact length (a carcass damper, not limited by friction).  With the quasi-stationary straight
contact line (slope q' = −q0/σ everywhere on it), the PDE above at x minus the PDE at a gives
∂q/∂t(x) = q̇0 + (a − x) ψ̇, so

    F_d = 2 a κ (q̇0 + a ψ̇),   M_d = (2 κ a³/3) ψ̇     (q̇0 from Eq. 9).

**Linearisation and the critical caster length (Eq. 10).**  About ψ = Ω = q0 = 0, with
K = l k_F + k_M, D_ψ = 2κa²(l + a/3), D_q = 2κa l:

    I_A ψ̈ = −K q0 − D_q q̇0 − D_ψ ψ̇,   q̇0 = v ψ + (l − a) ψ̇ − (v/σ) q0,

so the characteristic polynomial is (I_A λ² + D_ψ λ)(λ + v/σ) + (K + D_q λ)((l − a) λ + v):

    a3 λ³ + a2 λ² + a1 λ + a0,  a3 = I_A,  a2 = I_A v/σ + D_ψ + D_q (l − a),
                                a1 = D_ψ v/σ + K (l − a) + D_q v,  a0 = K v.

Routh–Hurwitz (all a_i > 0 and a2 a1 > a3 a0).  *Without damping* a2 a1 − a3 a0 =
I_A K v [(l − a)/σ − 1], so the straight running is stable iff

    l > l_cr = a + σ          (Eq. 10, for every v > 0, independent of I_A, c, N),

with the shimmy frequency ω² = a1/a3 = K σ / I_A at l = l_cr.  *With damping*, a2 a1 − a3 a0 is
quadratic in v:  A v² + B v + C with A = (I_A/σ)(D_ψ/σ + D_q), C = (D_ψ + D_q(l − a)) K (l − a),
B = I_A K ((l − a)/σ − 1) + (D_ψ + D_q (l − a))(D_ψ/σ + D_q).  For l > a, A and C are positive:
the wheel is stable at low and high speed and unstable for v between the two positive roots of
A v² + B v + C = 0 when they exist (B < 0 and B² > 4AC); for l ≥ a + σ, B > 0 and it is stable at
every speed.  (Tested against the generic boundary and chart.)

**Hopf bifurcation and cycles** (tests/test_creep_nonlinear.py).  On the undamped boundary the
memoryless restoring moment G(q0) = l F_y + M_z can only shift the frequency: the boundary
(l − a)/σ = 1 does not depend on K, so Re ∂λ/∂K = 0 there and the cubic part of G adds nothing to
Re c1; the criticality of the smooth normal form comes from the kinematic terms v sin ψ and
q0 cos ψ of Eq. (9).  It is subcritical (l1 > 0), as the paper says, and the unstable cycle found by
collocation follows the normal-form amplitude law (to 0.1 % at ψ amplitude 0.005 rad).

The q0|q0| term of the creep law, G ≈ K q0 − β q0|q0| with β = (l + a + σ) k_F/q_m, is not twice
differentiable at 0.  CasADi differentiates |q0| with sign(0) = 0, so the generic
``hopf_normal_form`` sees only the smooth terms.  Averaging gives the amplitude equation
Ȧ = A [Re λ(l) − b A + (e + e₂) A² + ...] with b = Re(∂λ/∂K)(8/3π) β |q_q0/q_ψ|, e = Re c1/(4|q_ψ|²)
and the second-order stiffness term e₂ = ½ Re(∂²λ/∂K²)((8/3π) β |q_q0/q_ψ|)² (derived in the test).
Without damping b = 0 and the smooth l1 decides.  **With damping** Re ∂λ/∂K > 0 (a stiffer tyre
is less stable), so b > 0 dominates near onset.  The generic tool still reports "subcritical",
but the bifurcation is a non-smooth *supercritical* one: a stable cycle with amplitude
∝ (l_cr − l) exists on the unstable side.  It folds at A_f ≈ b/(2(e + e₂)) into the unstable cycle, which
continues to l > l_cr as in the undamped case.

Scan at v = 10 m/s (continuation and simulation):

* the fold moves from A_f ≈ 0.01 rad (κ = 20 N s/m²) to ≈ 0.24 rad (κ = 100);
* for κ ≳ 300 the stable cycle below l_cr grows into large-amplitude shimmy that is mostly full
  sliding (0.25 rad at l_cr − 0.01 and 0.72 rad at l_cr − 0.03 for κ = 500);
* no stable cycle was found above l_cr for any κ in 0–2000 N s/m².

So the paper's κ > 0 picture (an unstable cycle folding, above l_cr, into a stable large cycle
coexisting with stable straight running) does not appear with the derived creep law.  A stable
cycle does exist for every κ > 0, but on the unstable side, born at the Hopf point.  Simulations
from grids of initial states show no chaos and no transient chaos: Poincaré sequences are monotone
from the first crossing to the origin or the stable cycle, or the caster turns across (|ψ| → π/2,
where Eq. (9) stops being valid).  The paper's own law (F_y linear up to μ_d N, M_z a sine) was
simulated as a check (not part of the model).  It gives the same large cycles, e.g. 0.26 rad at
κ = 500, l = l_cr − 0.01.  The two laws differ only at onset: there the paper's law is smooth and
subcritical, and its unstable cycle must fold within ~1e-4 m of l_cr, where the saturation
begins.

**Defaults** (a small aircraft nose wheel, 5.00-5 class tyre).  Magnitudes scaled from the nose
gear of Somieski (1997, Aerosp. Sci. Technol. 1, 545) and Thota, Krauskopf & Lowenberg (2009,
Nonlinear Dyn. 57, 455): a = 0.1 m, σ = 0.3 m, trail 0.1 m, I_z = 1 kg m², F_z = 9 kN, normalised
cornering stiffness 20 /rad.  For a wheel about half that size and a quarter of the load: a = 0.05 m,
σ = 0.15 m (σ ≈ 3a, Pacejka 2006, Sec. 5.3: σ of the order of the tyre radius), N = 2000 N,
cornering stiffness 15 /rad · N = 30 kN/rad, so c = 30000/(2 (a+σ)²) = 3.75e5 N/m²; μ_d = 0.6
(dry concrete, sliding); I_A = 0.2 kg m²; v = 10 m/s (taxiing); l = 0.25 m (> l_cr = 0.2 m, stable);
κ = 0 (the paper's analytic case); κ = 20–2000 N s/m² is the range scanned above (a damping force
2aκ q̇0 of 1–100 N at q̇0 = 0.5 m/s, against μ_d N = 1200 N).  Shimmy frequency on the boundary:
ω = √(Kσ/I_A) ≈ 189 rad/s (30 Hz), in the range of nose-gear shimmy (10–30 Hz).
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

from .core import Model, ModelBuilder

#: unrolled Newton steps for the sliding-zone length (machine precision from delta = 0, see doc)
NEWTON_STEPS = 6


def _phi(z: Any) -> Any:
    """(1 − e^{−z})/z, regular at z = 0 (series below 1e-3: error < 1e-13)."""
    small = z < 1e-3
    z_safe = ca.if_else(small, 1.0, z)
    return ca.if_else(small, 1 - z / 2 + z**2 / 6 - z**3 / 24, (1 - ca.exp(-z_safe)) / z_safe)


def full_sliding_deflection(a: Any, sigma: Any, c: Any, N: Any, mu_d: Any) -> Any:
    """q0_sl = μ_d N (1 − e^{−2a/σ}) / (4 a c): leading-edge deflection at which the whole contact
    slides (uniform pressure, see the module doc).  Works on floats and CasADi symbols.

    Args:
        a, sigma, c, N, mu_d: half contact length [m], relaxation length [m], foundation stiffness
            [N/m²], normal load [N], sliding friction [1].

    Returns:
        q0_sl [m].
    """
    exp = ca.exp if isinstance(a, (ca.SX, ca.MX, ca.DM)) else math.exp
    return mu_d * N * (1 - exp(-2 * a / sigma)) / (4 * a * c)


def creep_force_moment(q0: Any, a: Any, sigma: Any, c: Any, N: Any, mu_d: Any,
                       newton_steps: int = NEWTON_STEPS) -> dict[str, Any]:
    """The stationary creep force F_y(q0) and aligning moment M_z(q0) of the stretched string with
    uniform pressure and partial sliding (Eqs. 6–7 as derived in the module doc), exact saturation.

    Args:
        q0: leading-edge deformation [m] (CasADi SX expression or number).
        a, sigma, c, N, mu_d: as in :func:`full_sliding_deflection`.
        newton_steps: unrolled Newton steps for the sliding-zone length.

    Returns:
        dict of CasADi expressions: ``F_y`` [N], ``M_z`` [N m] (aligning, positive restoring),
        ``slide_length`` d [m] (2a in full sliding), ``q0_sl`` [m].
    """
    q0 = ca.SX(q0) if not isinstance(q0, (ca.SX, ca.MX)) else q0
    Q = ca.fabs(q0)
    q_m = mu_d * N / (2 * a * c)
    q0_sl = full_sliding_deflection(a, sigma, c, N, mu_d)
    delta = 0 * Q
    for _ in range(newton_steps):
        z = Q * delta / sigma
        R = q_m * delta * _phi(z) - (2 * sigma + 2 * a - Q * delta)
        delta = delta - R / (q_m * ca.exp(-z) + Q)
    d = Q * delta
    La = 2 * a - d
    xs = d - a
    F_part = q0 * c * (La + La**2 / (2 * sigma) + q_m * delta)
    M_part = q0 * c * (-((sigma + a) * d * La / 2 - La * (a**2 + a * xs + xs**2) / 3) / sigma
                       + q_m * delta * La / 2)
    creeping = Q < q0_sl
    return {
        "F_y": ca.if_else(creeping, F_part, mu_d * N * ca.sign(q0)),
        "M_z": ca.if_else(creeping, M_part, 0.0),
        "slide_length": ca.if_else(creeping, d, 2 * a),
        "q0_sl": q0_sl,
    }


def build() -> Model:
    """Declare ``creep-tyre`` (see the module doc for equations, units and defaults).

    Returns:
        The validated :class:`~shimmy_fmu.equations.core.Model`.
    """
    b = ModelBuilder("creep-tyre", "Elastic tyre with the stationary creep force on a rigid king pin "
                     "(Stépán 1998, Sec. 4)", doc=__doc__)
    I_A = b.parameter("I_A", unit="kg.m2", default=0.2, min=0, max=1e4, min_inclusive=False, ref="Eq. (8)",
                      description="yaw moment of inertia of wheel and caster about the king pin")
    l = b.parameter("l", unit="m", default=0.25, min=0, max=10.0, min_inclusive=False, ref="Eqs. (8)-(10)",
                    description="caster length (king pin to wheel centre)")
    v = b.parameter("v", unit="m/s", default=10.0, min=0, max=500.0, min_inclusive=False, ref="Eq. (9)",
                    description="towing speed")
    a = b.parameter("a", unit="m", default=0.05, min=0, max=1.0, min_inclusive=False, ref="Sec. 2, Eqs. (6)-(10)",
                    description="half contact length of the tyre")
    sigma = b.parameter("sigma", unit="m", default=0.15, min=0, max=10.0, min_inclusive=False, ref="Sec. 2, Eqs. (6)-(10)",
                        description="relaxation length of the stretched-string tyre")
    c = b.parameter("c", unit="N/m2", default=3.75e5, min=0, max=1e10, min_inclusive=False, ref="Sec. 2, Eqs. (6)-(7)",
                    description="lateral stiffness of the tyre (string foundation) per unit length")
    N = b.parameter("N", unit="N", default=2000.0, min=0, max=1e7, min_inclusive=False, ref="Eqs. (6)-(7)",
                    description="normal load on the wheel (uniform contact pressure N/(2a))")
    mu_d = b.parameter("mu_d", unit="1", default=0.6, min=0, max=10.0, min_inclusive=False, ref="Eqs. (6)-(7)",
                       description="dynamic (sliding) friction coefficient tyre-ground")
    kappa = b.parameter("kappa", unit="N.s/m2", default=0.0, min=0, max=1e8, ref="Sec. 4, Fig. 2 (kappa > 0)",
                        description="viscous damping of the tread deformation rate per unit contact length")
    b.alias("l_rel", unit="1", description="caster length over a + sigma (1 on the undamped boundary, Eq. 10)",
            determines="l", to_physical=lambda vals, x: x * (vals["a"] + vals["sigma"]),
            from_physical=lambda vals: vals["l"] / (vals["a"] + vals["sigma"]), min=0, min_inclusive=False,
            ref="Eq. (10)")
    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    q0 = b.state("q0", unit="m", description="lateral deformation of the tyre's leading edge")

    cm = creep_force_moment(q0, a, sigma, c, N, mu_d)
    q0_dot = v * ca.sin(psi) + (l - a) * Omega - (v / sigma) * q0 * ca.cos(psi)
    F_d = 2 * a * kappa * (q0_dot + a * Omega)
    M_d = 2 * kappa * a**3 / 3 * Omega
    M_A = -l * (cm["F_y"] + F_d) - (cm["M_z"] + M_d)
    b.mode("creep", {psi: Omega, Omega: M_A / I_A, q0: q0_dot}, default=True,
           aux={"F_y": cm["F_y"], "M_z": cm["M_z"], "F_d": F_d, "M_d": M_d, "M_kingpin": M_A,
                "slide_length": cm["slide_length"], "q0_sl": cm["q0_sl"],
                "friction_use": ca.fabs(cm["F_y"]) / (mu_d * N)},
           description="stationary creep force with partial and full sliding (Eqs. 6-9), exact saturation")
    b.output("F_y", cm["F_y"], unit="N", description="lateral creep force on the tyre (Eq. 6)")
    b.output("M_z", cm["M_z"], unit="N.m", description="aligning moment, positive restoring (Eq. 7)")
    b.output("M_kingpin", M_A, unit="N.m", description="moment of the ground forces about the king pin (Eq. 8)")
    b.output("slide_length", cm["slide_length"], unit="m",
             description="length of the sliding zone at the rear of the contact (2a: full sliding)")
    # Read by the Hopf analysis: the smooth normal form misses the q0|q0| term (see "Hopf
    # bifurcation and cycles" above), which decides the onset once there is contact damping.
    b.extras["hopf_caveat"] = lambda vals: (
        "the creep law has a q0|q0| term (not twice differentiable at q0 = 0) that l1 cannot see; with "
        "kappa > 0 it dominates near onset and the bifurcation is a non-smooth supercritical one (a stable "
        "cycle on the unstable side, amplitude ~ |l - l_cr|; see the creep-tyre model docs)"
        if vals["kappa"] > 0 else None)
    # Continuation defaults (read by ``shimmy-fmu orbits``): the unstable branch grows into partial
    # and full sliding within ~1e-4 m of l_cr, where the law's kinks need a small first step and a
    # finer collocation mesh.
    b.extras["orbit_options"] = {"start_step": 1e-5, "intervals": 80}
    return b.build()
