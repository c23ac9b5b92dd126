"""Model ``creep-tyre`` (Stépán 1998, Sec. 4): the creep law, the linearisation and the linear
stability analysis through the generic ODE backend.

Expected numbers come from (i) a second route to the stationary string solution (the shape q(x) is
built point by point, its differential equations and boundary conditions are checked by finite
differences, and F_y, M_z are integrated as the *foundation* forces c∫q, c∫xq over the whole string,
not as the contact forces of the closed form); (ii) closed-form formulas derived by hand in the
module docstring (stiffnesses k_F, k_M, the Routh–Hurwitz boundary l_cr = a + σ (Eq. 10) and its
damped, speed-dependent form); (iii) the Routh–Hurwitz count of unstable roots.
"""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from shimmy_fmu.analysis import hopf_normal_form, linear_stability, stability_boundaries, stability_chart
from shimmy_fmu.equations import get_model, model_names
from shimmy_fmu.equations.creep_tyre import creep_force_moment, full_sliding_deflection
from shimmy_fmu.errors import ParameterError

MODEL = get_model("creep-tyre")
P = MODEL.defaults()


def _law(values=P):
    q = ca.SX.sym("q")
    cm = creep_force_moment(q, values["a"], values["sigma"], values["c"], values["N"], values["mu_d"])
    return ca.Function("law", [q], [cm["F_y"], cm["M_z"], cm["slide_length"]])


def _string_reference(q0, a, sigma, c, N, mu_d, n=200_001):
    """F_y, M_z of the stationary string with uniform-pressure sliding, by a second route.

    The sliding-zone length d solves the edge condition (*) of the module doc (here by bisection);
    the shape q(x) on [-a, a] is adhesion line + sliding-zone hyperbolic solution; the free string
    decays with σ on both sides.  Returns the forces as c times the integrals of q and x q over the
    whole string (trapezoid on n points) and the shape for further checks."""
    qm = mu_d * N / (2 * a * c)
    d = brentq(lambda d: qm * (1 - math.exp(-d / sigma)) - q0 * (2 * sigma + 2 * a - d) / sigma, 0.0, 2 * a,
               xtol=1e-16, rtol=1e-15)
    xs = d - a
    us = q0 * (sigma + a - xs) / sigma - qm

    def shape(x):
        return np.where(x >= xs, q0 * (sigma + a - x) / sigma,
                        qm + us * np.cosh((x - xs) / sigma) - q0 * np.sinh((x - xs) / sigma))

    x = np.linspace(-a, a, n)
    q = shape(x)
    qE = q[0]
    slope_E = (us * math.sinh(-d / sigma) - q0 * math.cosh(-d / sigma)) / sigma  # q'(-a), differentiated by hand
    F = c * (np.trapezoid(q, x) + q0 * sigma + qE * sigma)
    Mz = c * (np.trapezoid(x * q, x) + q0 * (a * sigma + sigma**2) - qE * (a * sigma + sigma**2))
    return {"F_y": F, "M_z": -Mz, "d": d, "x": x, "q": q, "xs": xs, "qm": qm, "slope_E": float(slope_E)}


def test_registered_with_units_and_bounds():
    """The declaration lists every parameter of the issue with an SI unit and a bound; bad values are
    rejected by name (ParameterError), as the CLI needs."""
    assert "creep-tyre" in model_names()
    need = {"I_A": "kg.m2", "l": "m", "v": "m/s", "a": "m", "sigma": "m", "c": "N/m2", "N": "N", "mu_d": "1",
            "kappa": "N.s/m2"}
    assert {k: MODEL.parameters[k].unit for k in need} == need
    assert list(MODEL.states) == ["psi", "Omega", "q0"]
    with pytest.raises(ParameterError, match="'sigma' = -0.1 is outside"):
        MODEL.resolve({"sigma": -0.1})
    with pytest.raises(ParameterError, match="'kappa' = -1 is outside"):
        MODEL.resolve({"kappa": -1})
    assert MODEL.resolve({"l_rel": 1.5})["l"] == pytest.approx(1.5 * (P["a"] + P["sigma"]), rel=1e-15)


@pytest.mark.parametrize("frac", [1e-4, 0.05, 0.3, 0.6, 0.9, 0.999])
def test_creep_law_matches_string_solution(frac):
    """Closed-form F_y, M_z (module doc) = foundation-force integrals of the independently built
    string shape, at fractions of q0_sl.  The shape satisfies the string equations: q'' = 0 in the
    adhesion zone, σ² q'' = q − q_m in the sliding zone, q'(−a) = q(−a)/σ at E; the adhesion force
    c q stays below the friction limit c q_m, and the sliding velocity ∝ −(tan ψ + q') has the sign
    opposite to the force (tan ψ = q0/σ).  Tolerance: trapezoid error on 2e5 points, relative
    ~ (h/σ)² ≈ 1e-12; the slope at E differentiated analytically (1e-9); the other checks by finite
    differences."""
    a, sigma, c, N, mu_d = (P[k] for k in ("a", "sigma", "c", "N", "mu_d"))
    q0 = frac * full_sliding_deflection(a, sigma, c, N, mu_d)
    ref = _string_reference(q0, a, sigma, c, N, mu_d)
    F, M, d = (float(z) for z in _law()(q0))
    assert F == pytest.approx(ref["F_y"], rel=1e-9)
    assert M == pytest.approx(ref["M_z"], rel=1e-8, abs=1e-9 * mu_d * N * a)
    assert d == pytest.approx(ref["d"], rel=1e-12, abs=1e-15)
    x, q, xs, qm = ref["x"], ref["q"], ref["xs"], ref["qm"]
    h = x[1] - x[0]
    dq = np.gradient(q, h)
    assert ref["slope_E"] == pytest.approx(q[0] / sigma, rel=1e-9)         # meets the free string behind E
    slide = x < xs - 10 * h
    k = 200                                   # second differences over 200 h: rounding ~1e-9 of q''
    if slide.sum() > 4 * k:
        d2 = (q[2 * k:] - 2 * q[k:-k] + q[:-2 * k]) / (k * h) ** 2
        inner = slide[k:-k] & slide[2 * k:]
        assert np.allclose(sigma**2 * d2[inner], q[k:-k][inner] - qm, rtol=0, atol=1e-6 * qm)
        assert np.all(dq[slide] + q0 / sigma >= -1e-6 * q0 / sigma)        # slides opposite to the force
    assert np.all(q[x >= xs] <= qm * (1 + 1e-12))                          # adhesion within friction


def test_creep_law_limits():
    """Small-q0 slopes equal Pacejka's string stiffnesses k_F = 2c(a+σ)²/σ, k_M = (2ca/σ)(σ(a+σ)+a²/3),
    the next term is −q0|q0|·(k_F/q_m) for F and −q0|q0|·(a+σ)k_F/q_m for M (hand expansion in the
    module doc), the law is odd, continuous at q0_sl with F → μ_d N, M → 0, and saturated beyond.
    Tolerances: the exact Jacobian is exact to rounding (1e-12); the q0|q0| coefficient from a
    three-point fit at q0 ≤ 1e-4 q_m, where the next term is 1e-4 relative."""
    a, sigma, c, N, mu_d = (P[k] for k in ("a", "sigma", "c", "N", "mu_d"))
    kF = 2 * c * (a + sigma) ** 2 / sigma
    kM = 2 * c * a / sigma * (sigma * (a + sigma) + a**2 / 3)
    qm = mu_d * N / (2 * a * c)
    q = ca.SX.sym("q")
    law = _law()
    cm = creep_force_moment(q, a, sigma, c, N, mu_d)
    jac = ca.Function("j", [q], [ca.jacobian(ca.vertcat(cm["F_y"], cm["M_z"]), q)])
    assert np.array(jac(0.0)).ravel() == pytest.approx([kF, kM], rel=1e-12)
    for s in (1e-6, 1e-5):
        Q = s * qm
        F, M, _ = (float(z) for z in law(Q))
        assert (kF * Q - F) / Q**2 == pytest.approx(kF / qm, rel=2e-4)
        assert (kM * Q - M) / Q**2 == pytest.approx((a + sigma) * kF / qm, rel=2e-4)
    q0sl = full_sliding_deflection(a, sigma, c, N, mu_d)
    assert q0sl == pytest.approx(qm / 2 * (1 - math.exp(-2 * a / sigma)), rel=1e-15)
    below = [float(z) for z in law(q0sl * (1 - 1e-9))]
    above = [float(z) for z in law(q0sl * (1 + 1e-9))]
    assert below[0] == pytest.approx(mu_d * N, rel=1e-6) and above[0] == mu_d * N
    assert abs(below[1]) < 1e-6 * mu_d * N * a and above[1] == 0.0
    assert below[2] == pytest.approx(2 * a, rel=1e-6)
    for z in (0.3 * q0sl, 2 * q0sl):
        assert [float(w) for w in law(-z)][:2] == pytest.approx([-float(w) for w in law(z)][:2], rel=1e-15)
    # F rises monotonically to mu_d N; M rises, then falls to 0 (Fig. 4 of the paper)
    Fs = np.array([float(law(x)[0]) for x in np.linspace(0, q0sl, 200)])
    assert np.all(np.diff(Fs) > 0)


def _hand_jacobian(vals):
    """Linearisation about straight running, derived in the module doc (not from the code)."""
    I, l, v, a, s, c, kap = (vals[k] for k in ("I_A", "l", "v", "a", "sigma", "c", "kappa"))
    kF = 2 * c * (a + s) ** 2 / s
    kM = 2 * c * a / s * (s * (a + s) + a**2 / 3)
    K = l * kF + kM
    Dpsi, Dq = 2 * kap * a**2 * (l + a / 3), 2 * kap * a * l
    return np.array([[0, 1, 0],
                     [-Dq * v / I, -(Dq * (l - a) + Dpsi) / I, (-K + Dq * v / s) / I],
                     [v, l - a, -v / s]]), K, Dpsi, Dq


@pytest.mark.parametrize("over", [{}, {"kappa": 500.0, "v": 3.0, "l": 0.12}])
def test_symbolic_linearisation_matches_hand_derivation(over):
    """CasADi's Jacobian at the origin equals the hand-derived one (module doc); relative 1e-12."""
    vals = MODEL.resolve(over)
    J = np.array(MODEL.jacobian_function()(np.zeros(3), MODEL.u_vector(), MODEL.p_vector(vals)))
    assert J == pytest.approx(_hand_jacobian(vals)[0], rel=1e-12, abs=1e-9)


def _rh_margin(vals):
    """a2 a1 − a3 a0 of the characteristic polynomial (module doc): > 0 iff stable."""
    _, K, Dpsi, Dq = _hand_jacobian(vals)
    I, l, v, a, s = (vals[k] for k in ("I_A", "l", "v", "a", "sigma"))
    a3, a2 = I, I * v / s + Dpsi + Dq * (l - a)
    a1, a0 = Dpsi * v / s + K * (l - a) + Dq * v, K * v
    return a2 * a1 - a3 * a0


@pytest.mark.parametrize("v", [0.5, 10.0, 80.0])
def test_undamped_boundary_is_a_plus_sigma(v):
    """Eq. (10): without damping the generic boundary in l is l_cr = a + σ for every v, a Hopf point
    with ω² = Kσ/I_A (Routh–Hurwitz, module doc); stable above.  Tolerance 1e-9: Newton-refined."""
    for over in ({}, {"a": 0.1, "sigma": 0.3, "I_A": 1.0}):
        vals = MODEL.resolve({**over, "v": v})
        b = stability_boundaries(MODEL, "l", 0.06, 1.0, {**over, "v": v})
        assert len(b.crossings) == 1
        cr = b.crossings[0]
        lcr = vals["a"] + vals["sigma"]
        assert cr.value == pytest.approx(lcr, rel=1e-9)
        assert cr.kind == "hopf" and cr.direction == "stabilizing"
        _, K, _, _ = _hand_jacobian({**vals, "l": lcr})
        assert cr.omega == pytest.approx(math.sqrt(K * vals["sigma"] / vals["I_A"]), rel=1e-9)


def _damped_speed_roots(vals):
    """The speeds where a2 a1 = a3 a0 at fixed l: roots of A v² + B v + C (module doc)."""
    _, K, Dpsi, Dq = _hand_jacobian(vals)
    I, l, a, s = (vals[k] for k in ("I_A", "l", "a", "sigma"))
    A = I / s * (Dpsi / s + Dq)
    B = I * K * ((l - a) / s - 1) + (Dpsi + Dq * (l - a)) * (Dpsi / s + Dq)
    C = (Dpsi + Dq * (l - a)) * K * (l - a)
    disc = B * B - 4 * A * C
    if B >= 0 or disc <= 0:
        return []
    return sorted([(-B - math.sqrt(disc)) / (2 * A), (-B + math.sqrt(disc)) / (2 * A)])


def test_damped_boundary_in_speed_closed_form():
    """With κ > 0 the speed enters (paper, Sec. 4): at fixed l < a + σ the wheel is unstable only for
    v1 < v < v2, the roots of A v² + B v + C (module doc); the generic boundary finds both.
    At l ≥ a + σ (B > 0) it is stable at every speed.  Tolerance: Newton-refined crossings, 1e-8."""
    over = {"kappa": 800.0, "l": 0.15}
    vals = MODEL.resolve(over)
    v1, v2 = _damped_speed_roots(vals)
    b = stability_boundaries(MODEL, "v", 0.05, 200.0, {k: x for k, x in over.items()}, options={"n_grid": 401})
    got = sorted(c.value for c in b.crossings)
    assert got == pytest.approx([v1, v2], rel=1e-8)
    assert [c.direction for c in sorted(b.crossings, key=lambda c: c.value)] == ["destabilizing", "stabilizing"]
    assert _damped_speed_roots(MODEL.resolve({"kappa": 800.0, "l": 0.2})) == []
    assert stability_boundaries(MODEL, "v", 0.05, 200.0, {"kappa": 800.0, "l": 0.2}).crossings == []


def test_damped_chart_over_speed_and_caster_length():
    """The chart over (v, l) at κ = 800 N s/m² counts 2 unstable roots exactly where the Routh–Hurwitz
    margin a2 a1 − a3 a0 (module doc) is negative and 0 where it is positive; grid points within
    1e-6 (relative) of the boundary are skipped.  Also checks l_cr(v) < a + σ at every v."""
    over = {"kappa": 800.0}
    ch = stability_chart(MODEL, ("v", 0.5, 60.0, 25), ("l", 0.06, 0.25, 30), over)
    n_checked = 0
    for i, l in enumerate(ch.y_values):
        for j, v in enumerate(ch.x_values):
            vals = MODEL.resolve({**over, "v": float(v), "l": float(l)})
            m = _rh_margin(vals)
            scale = abs(_rh_margin({**vals, "kappa": 0.0})) + abs(m)
            if abs(m) < 1e-6 * scale:
                continue
            assert ch.unstable_count[i, j] == (2 if m < 0 else 0), (v, l)
            n_checked += 1
    assert n_checked > 700
    assert np.any(ch.unstable_count == 2) and np.any(ch.unstable_count == 0)
    assert np.all(ch.unstable_count[ch.y_values >= P["a"] + P["sigma"]] == 0)


def test_default_point_is_stable_and_linear_stability_agrees_with_routh_hurwitz():
    """Defaults (l = 0.25 m > a + σ = 0.2 m): stable; eigenvalues are the roots of the hand-derived
    characteristic polynomial (numpy.roots, relative 1e-9)."""
    r = linear_stability(MODEL)
    assert r.stable and r.unstable_count == 0
    J, *_ = _hand_jacobian(P)
    assert np.sort_complex(r.eigenvalues) == pytest.approx(np.sort_complex(np.linalg.eigvals(J)), rel=1e-9)
    r2 = linear_stability(MODEL, {"l": 0.15})
    assert r2.unstable_count == 2


@pytest.mark.parametrize("v", [2.0, 10.0, 40.0])
def test_undamped_hopf_is_subcritical(v):
    """Paper, Sec. 4: the Hopf bifurcation at l_cr = a + σ is subcritical without damping (l1 > 0, the
    unstable cycle exists on the stable side l > l_cr).  The sign is the claim under test; the
    amplitude cross-check against continuation is in test_creep_nonlinear.py."""
    h = hopf_normal_form(MODEL, "l", 0.2, {"v": v})
    assert h.value == pytest.approx(P["a"] + P["sigma"], rel=1e-9)
    assert h.l1 > 0 and h.criticality == "subcritical" and h.cycle_side == "above"
