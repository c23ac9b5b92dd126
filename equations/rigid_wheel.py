r"""Model ``rigid-wheel``: rigid tyre on an elastic king pin (Stépán 1998, Section 3).

Geometry (paper Fig. 1, ISO-like ground axes ξ forward, η left).  The vehicle moves at the
constant speed ``v`` along ξ.  The king pin A is at (v t, p): ``p`` is its lateral displacement,
held by a spring of stiffness ``s`` (and a viscous damper ``d_p``) to the attachment point
``y_v`` on the vehicle.  The caster is a uniform rod of mass ``m_c`` and length ``l`` from A back
to the wheel centre C; its angle is ψ.  With e_x = (cos ψ, sin ψ) (from C towards A) and
e_y = (−sin ψ, cos ψ)::

    G = A − (l/2) e_x   (caster centre of mass),   C = A − l e_x,
    v_P = v_C − R φ̇ e_x  (contact point P, φ the wheel spin angle, R the radius),

so in the caster frame (paper Eq. 1)::

    v_Px = v cos ψ + ṗ sin ψ − R φ̇,     v_Py = −v sin ψ + ṗ cos ψ − l ψ̇.

Kinetic and potential energy (homogeneous disk: spin inertia m_w R²/2, yaw inertia m_w R²/4)::

    T = ½ m_c |v_G|² + ½ (m_c l²/12) ψ̇² + ½ m_w |v_C|² + ½ (m_w R²/4) ψ̇² + ½ (m_w R²/2) φ̇²
    U = ½ s (p − y_v)²,   damping forces  −d_p (ṗ − ẏ_v)  on p  and  −d_psi ψ̇  on ψ.

**Derivation in code** (nothing below is typed in from the paper).  With q = (ψ, p, φ), Lagrange's
equations with the contact force F = F_x e_x + F_y e_y at P as multiplier read
M(q) q̈ + h(q, q̇) = Q + J_Pᵀ F, J_P = ∂v_P/∂q̇, because F does the power F·v_P.

* *Rolling* (Eq. 2): v_P = 0 leaves one quasi-velocity Ω = ψ̇; solving v_P = 0 for (ṗ, φ̇) gives
  q̇ = G(q) Ω + g₀(q) (ṗ = v tan ψ + l Ω / cos ψ, φ̇ = (v + l Ω sin ψ)/(R cos ψ), as in Eq. 2),
  and Maggi's equation Gᵀ(M q̈ + h − Q) = 0 with q̈ = G Ω̇ + (∂q̇/∂q) q̇ gives Ω̇.  The contact
  force needed for rolling follows as F = (J_P J_Pᵀ)⁻¹ J_P (M q̈ + h − Q); rolling is admissible
  while |F| ≤ μ_s N, N = (m_c/2 + m_w) g (condition 4).  States: ψ, Ω, p (φ is cyclic; φ̇ is an
  auxiliary output).  The equations are singular at cos ψ = 0 (the surfaces ψ = ±π/2 of Sec. 3).
* *Sliding* (Eq. 5): the constraint is released and F = −μ_d N v_P/|v_P| (Coulomb); the three
  Lagrange equations are solved for q̈.  States: ψ, Ω, p, ṗ (``p_dot``), φ̇ (``phi_dot``).

**Linearisation and the critical caster length** (Eq. 3), derived by hand from the same energies
and checked against the code's symbolic Jacobian in the tests.  For small ψ the rolling
constraint gives ṗ = v ψ + l ψ̇, the virtual displacement δp = l δψ moves C only along e_x, and

    J ψ̈ + (m_c l v/2 + d_p l² + d_psi) ψ̇ + l d_p v ψ + l s p = 0,   J = m_c l²/3 + m_w R²/4,

so the characteristic polynomial of the straight rolling (y_v = 0) is
``J λ³ + c₂ λ² + (s l² + d_p l v) λ + s l v`` with c₂ = m_c l v/2 + d_p l² + d_psi.  Routh–Hurwitz:
stable iff c₂ (s l² + d_p l v) > J s l v.  Without damping this is m_c l²/6 > m_w R²/4, i.e.

    l > l_cr = R √(3 m_w / (2 m_c))          (Eq. 3; independent of v and s),

and on the boundary the shimmy frequency is ω² = (s l² + d_p l v)/J.
"""

from __future__ import annotations


import casadi as ca

from .core import Model, ModelBuilder


def _inv2(A: ca.SX) -> ca.SX:
    """Explicit inverse of a symbolic 2x2 matrix (keeps expressions short)."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(ca.horzcat(A[1, 1], -A[0, 1]), ca.horzcat(-A[1, 0], A[0, 0])) / det


def lagrangian_parts(psi, p, phi, dpsi, dp, dphi, par: dict) -> dict:
    """Mass matrix, velocity terms, generalised forces and contact Jacobian of the wheel.

    Returns a dict with ``q``, ``qd`` (symbols), ``M``, ``h`` (so that M q̈ + h = Q + J_Pᵀ F),
    ``Q`` (spring and dampers), ``vP`` (contact-point velocity in the caster frame), ``JP``,
    ``T`` (kinetic energy) and ``U`` (potential energy).
    """
    m_c, m_w, R, l, s, d_p, d_psi, v = (par[k] for k in ("m_c", "m_w", "R", "l", "s", "d_p", "d_psi", "v"))
    y_v, y_v_dot = par["y_v"], par["y_v_dot"]
    q = ca.vertcat(psi, p, phi)
    qd = ca.vertcat(dpsi, dp, dphi)
    e_y = ca.vertcat(-ca.sin(psi), ca.cos(psi))
    e_x = ca.vertcat(ca.cos(psi), ca.sin(psi))
    v_A = ca.vertcat(v, dp)
    v_G = v_A - (l / 2) * dpsi * e_y
    v_C = v_A - l * dpsi * e_y
    T = (0.5 * m_c * ca.dot(v_G, v_G) + 0.5 * (m_c * l**2 / 12) * dpsi**2 + 0.5 * m_w * ca.dot(v_C, v_C)
         + 0.5 * (m_w * R**2 / 4) * dpsi**2 + 0.5 * (m_w * R**2 / 2) * dphi**2)
    U = 0.5 * s * (p - y_v) ** 2
    dT_dqd = ca.gradient(T, qd)
    M = ca.jacobian(dT_dqd, qd)
    # d/dt (dT/dqd) = M q̈ + (∂(dT/dqd)/∂q) q̇ ; v is constant, so no explicit time dependence.
    h = ca.mtimes(ca.jacobian(dT_dqd, q), qd) - ca.gradient(T, q) + ca.gradient(U, q)
    Q = ca.vertcat(-d_psi * dpsi, -d_p * (dp - y_v_dot), 0)
    v_P_world = v_C - R * dphi * e_x
    vP = ca.vertcat(ca.dot(v_P_world, e_x), ca.dot(v_P_world, e_y))
    JP = ca.jacobian(vP, qd)
    return {"q": q, "qd": qd, "M": M, "h": h, "Q": Q, "vP": vP, "JP": JP, "T": T, "U": U}


def build() -> Model:
    b = ModelBuilder("rigid-wheel", "Rigid tyre on an elastic king pin: non-holonomic rolling, Coulomb sliding "
                     "(Stépán 1998, Sec. 3)", doc=__doc__)
    par = {
        "m_c": b.parameter("m_c", unit="kg", default=2.0, min=0, max=1e4, min_inclusive=False, ref="Sec. 2",
                           description="caster mass (uniform rod from king pin to wheel centre)"),
        "m_w": b.parameter("m_w", unit="kg", default=3.0, min=0, max=1e4, min_inclusive=False, ref="Sec. 2",
                           description="wheel mass (homogeneous disk)"),
        "R": b.parameter("R", unit="m", default=0.1, min=0, max=10.0, min_inclusive=False, ref="Sec. 2",
                         description="wheel radius"),
        "l": b.parameter("l", unit="m", default=0.2, min=0, max=10.0, min_inclusive=False, ref="Sec. 2, Eq. (3)",
                         description="caster length (king pin to wheel centre)"),
        "s": b.parameter("s", unit="N/m", default=2000.0, min=0, max=1e9, min_inclusive=False, ref="Sec. 2",
                         description="lateral stiffness of the king-pin support"),
        "d_p": b.parameter("d_p", unit="N.s/m", default=0.0, min=0, max=1e7, ref="Sec. 3, Fig. 2",
                           description="lateral viscous damping of the king-pin support"),
        "d_psi": b.parameter("d_psi", unit="N.m.s/rad", default=0.0, min=0, max=1e6, ref="Sec. 3, Fig. 2",
                             description="torsional viscous damping at the king pin"),
        "v": b.parameter("v", unit="m/s", default=1.0, min=0, max=500.0, min_inclusive=False, ref="Sec. 2",
                         description="towing speed"),
        "mu_s": b.parameter("mu_s", unit="1", default=0.8, min=0, max=10.0, min_inclusive=False, ref="Eq. (4)",
                            description="static friction coefficient tyre-ground"),
        "mu_d": b.parameter("mu_d", unit="1", default=0.4, min=0, max=10.0, min_inclusive=False, ref="Eq. (5)",
                            description="dynamic (sliding) friction coefficient tyre-ground"),
        "g": b.parameter("g", unit="m/s2", default=9.81, min=0, max=100.0, min_inclusive=False, ref="Eq. (4)",
                         description="gravitational acceleration"),
    }
    par["y_v"] = b.input("y_v", unit="m", description="lateral position of the spring's attachment on the vehicle")
    par["y_v_dot"] = b.input("y_v_dot", unit="m/s", description="lateral velocity of the spring's attachment")
    psi = b.state("psi", unit="rad", description="caster angle", start=0.0)
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity (the quasi-velocity of rolling)")
    p = b.state("p", unit="m", description="lateral displacement of the king pin")
    p_dot = b.state("p_dot", unit="m/s", description="lateral velocity of the king pin (sliding mode only)")
    phi_dot = b.state("phi_dot", unit="rad/s", description="wheel spin rate (sliding mode only)")
    phi = ca.SX.sym("phi")  # cyclic: appears in no equation

    m_c, m_w = par["m_c"], par["m_w"]
    N = (m_c / 2 + m_w) * par["g"]

    # --- rolling: v_P = 0 solved for the dependent speeds, Maggi's equation for Omega -------------
    dp_s, dphi_s = ca.SX.sym("dp"), ca.SX.sym("dphi")
    lp = lagrangian_parts(psi, p, phi, Omega, dp_s, dphi_s, par)
    dep = ca.vertcat(dp_s, dphi_s)
    Jd = ca.jacobian(lp["vP"], dep)
    rest = ca.substitute(lp["vP"], dep, ca.DM.zeros(2))  # vP is affine in (dp, dphi)
    dep_sol = -ca.mtimes(_inv2(Jd), rest)                # (ṗ, φ̇) as functions of (ψ, Ω)
    sub = lambda e: ca.substitute(e, dep, dep_sol)       # noqa: E731
    qd = sub(lp["qd"])
    G = ca.jacobian(qd, Omega)
    a0 = ca.mtimes(ca.jacobian(qd, lp["q"]), qd)          # q̈ = G Ω̇ + a0
    M, h, Q = sub(lp["M"]), sub(lp["h"]), sub(lp["Q"])
    Omega_dot = -ca.mtimes(G.T, ca.mtimes(M, a0) + h - Q) / ca.mtimes(G.T, ca.mtimes(M, G))
    qdd = G * Omega_dot + a0
    JP = sub(lp["JP"])
    F = ca.mtimes(_inv2(ca.mtimes(JP, JP.T)), ca.mtimes(JP, ca.mtimes(M, qdd) + h - Q))
    F_abs = ca.sqrt(F[0] ** 2 + F[1] ** 2)
    rolling_aux = {
        "F_x": F[0], "F_y": F[1], "F_abs": F_abs, "N": N,
        "friction_use": F_abs / (par["mu_s"] * N),
        "p_dot": dep_sol[0], "phi_dot": dep_sol[1],
        "kinetic_energy": sub(lp["T"]), "potential_energy": lp["U"],
    }
    b.mode("rolling", {psi: Omega, Omega: Omega_dot, p: dep_sol[0]}, aux=rolling_aux, default=True,
           switching={
               # >= 0 while static friction can hold the wheel (condition 4); leave rolling at its zero
               "stick_margin": par["mu_s"] * N - F_abs,
               # the rolling equations are singular where cos(psi) = 0 (psi = ±pi/2)
               "cos_psi": ca.cos(psi),
           },
           description="rolling without slip, v_P = 0 (Eq. 2)")

    # --- sliding: constraint released, Coulomb friction -mu_d N v_P/|v_P| (Eq. 5) -----------------
    ls = lagrangian_parts(psi, p, phi, Omega, p_dot, phi_dot, par)
    vP = ls["vP"]
    slip = ca.sqrt(vP[0] ** 2 + vP[1] ** 2)
    F_s = -par["mu_d"] * N * vP / slip
    qdd_s = ca.solve(ls["M"], ls["Q"] + ca.mtimes(ls["JP"].T, F_s) - ls["h"])
    b.mode("sliding", {psi: Omega, Omega: qdd_s[0], p: p_dot, p_dot: qdd_s[1], phi_dot: qdd_s[2]},
           aux={"F_x": F_s[0], "F_y": F_s[1], "N": N, "v_Px": vP[0], "v_Py": vP[1],
                "kinetic_energy": ls["T"], "potential_energy": ls["U"],
                "friction_power": ca.dot(F_s, vP)},
           switching={"slip_speed": slip},
           description="sliding with Coulomb friction, v_P != 0 (Eq. 5)")

    b.output("F_contact", F_abs, unit="N", description="magnitude of the contact force needed for rolling")
    b.output("friction_use", F_abs / (par["mu_s"] * N), unit="1",
             description="needed contact force over mu_s N (rolling needs <= 1, condition 4)")
    b.output("F_kingpin", -par["s"] * (p - par["y_v"]) - par["d_p"] * (dep_sol[0] - par["y_v_dot"]), unit="N",
             description="lateral force of the king-pin support on the caster")
    # Continuation defaults (read by ``shimmy-fmu orbits``): mark where rolling needs more than the
    # static friction can give (condition 4): beyond it the branch is mathematical only.
    b.extras["orbit_options"] = {"aux_limits": {"friction_use": 1.0}}
    return b.build()
