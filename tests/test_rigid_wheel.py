"""Model rigid-wheel (Stépán 1998, Sec. 3): the derived equations, their linearisation and the
critical caster length of Eq. (3).

Independent references used here:
* the hand linearisation in the model docstring (virtual work with δp = l δψ):
  J ψ'' + c2 ψ' + l d_p v ψ + l s p = 0, p' = v ψ + l ψ', J = m_c l²/3 + m_w R²/4,
  c2 = m_c l v/2 + d_p l² + d_psi; Routh–Hurwitz then gives l_cr = R sqrt(3 m_w/(2 m_c)) without damping
  and c2 (s l² + d_p l v) = J s l v with damping;
* the constraint relations of the paper's Eq. (2): p' = v tan ψ + l Ω / cos ψ;
* the momentum balance and the work–energy theorem, which the Maggi derivation must satisfy.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from shimmy_fmu.analysis import linear_stability, stability_boundaries
from shimmy_fmu.equations import get_model

from known_answers import rigid_wheel_l_cr

MODEL = get_model("rigid-wheel")

PARAM_SETS = [
    {},
    {"m_c": 5.0, "m_w": 1.0, "R": 0.3, "v": 7.0, "s": 5e4},
    {"m_c": 0.5, "m_w": 8.0, "R": 0.05, "v": 0.3, "s": 300.0},
]


def l_cr_closed_form(vals):
    """Eq. (3) (tests/known_answers.py) at the resolved parameters ``vals``."""
    return rigid_wheel_l_cr(vals["R"], vals["m_w"], vals["m_c"])


def hand_jacobian(vals):
    """The linearisation derived by hand in the model docstring, states (psi, Omega, p)."""
    m_c, m_w, R, l, s, d_p, d_psi, v = (vals[k] for k in ("m_c", "m_w", "R", "l", "s", "d_p", "d_psi", "v"))
    J = m_c * l**2 / 3 + m_w * R**2 / 4
    c2 = m_c * l * v / 2 + d_p * l**2 + d_psi
    return np.array([[0, 1, 0], [-l * d_p * v / J, -c2 / J, -l * s / J], [v, l, 0]])


@pytest.mark.parametrize("over", [{}, {"d_p": 3.0, "d_psi": 0.2, "l": 0.31, "v": 4.0},
                                  {"m_c": 5.0, "R": 0.3, "d_p": 0.5, "s": 1e4}])
def test_symbolic_jacobian_matches_hand_linearisation(over):
    """The CasADi Jacobian of the derived rolling equations at straight running equals the hand
    linearisation (to rounding: 1e-12 relative to the largest entry)."""
    vals = MODEL.resolve(over)
    A = np.array(MODEL.jacobian_function()(np.zeros(3), MODEL.u_vector(), MODEL.p_vector(vals)))
    H = hand_jacobian(vals)
    assert np.allclose(A, H, rtol=0, atol=1e-12 * np.abs(H).max())


@pytest.mark.parametrize("over", PARAM_SETS)
def test_critical_caster_length_eq3(over):
    """Without damping the only crossing of l is a Hopf point at l_cr = R sqrt(3 m_w/(2 m_c)) (Eq. 3),
    located by Newton to 1e-10 relative; frequency omega² = s l²/J (hand linearisation)."""
    vals = MODEL.resolve(over)
    l_cr = l_cr_closed_form(vals)
    over = {k: v for k, v in over.items() if k != "l"}
    r = stability_boundaries(MODEL, "l", 0.3 * l_cr, 3 * l_cr, over)
    assert len(r.crossings) == 1
    c = r.crossings[0]
    assert c.kind == "hopf" and c.direction == "stabilizing"
    assert c.value == pytest.approx(l_cr, rel=1e-10)
    J = vals["m_c"] * l_cr**2 / 3 + vals["m_w"] * vals["R"] ** 2 / 4
    assert c.omega == pytest.approx(math.sqrt(vals["s"] * l_cr**2 / J), rel=1e-9)


def test_undamped_boundary_independent_of_v_and_s():
    """Eq. (3) contains neither v nor s: the located boundary is the same to 1e-10 for a wide range."""
    ref = l_cr_closed_form(MODEL.resolve({}))
    for v in (0.05, 1.0, 30.0):
        for s in (10.0, 2e3, 1e6):
            c = stability_boundaries(MODEL, "l", 0.5 * ref, 2 * ref, {"v": v, "s": s}).crossings
            assert len(c) == 1 and c[0].value == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize("v", [0.5, 2.0, 8.0])
def test_damped_boundary_routh_hurwitz(v):
    """With damping the boundary solves c2 (s l² + d_p l v) = J s l v (Routh–Hurwitz on the hand
    characteristic polynomial), found independently by brentq; agreement to 1e-9 relative."""
    over = {"v": v, "d_p": 2.0, "d_psi": 0.05}
    vals = MODEL.resolve(over)

    def hurwitz(l):
        m_c, m_w, R, s, d_p, d_psi = (vals[k] for k in ("m_c", "m_w", "R", "s", "d_p", "d_psi"))
        J = m_c * l**2 / 3 + m_w * R**2 / 4
        c2 = m_c * l * v / 2 + d_p * l**2 + d_psi
        return c2 * (s * l**2 + d_p * l * v) - J * s * l * v

    grid = np.linspace(0.005, 0.5, 400)
    signs = np.sign([hurwitz(l) for l in grid])
    roots = [brentq(hurwitz, grid[i], grid[i + 1], xtol=1e-15) for i in range(len(grid) - 1) if signs[i] != signs[i + 1]]
    found = stability_boundaries(MODEL, "l", 0.005, 0.5, over).crossings
    assert len(found) == len(roots) >= 1
    for c, l in zip(found, roots):
        assert c.value == pytest.approx(l, rel=1e-9)


def test_stability_count_matches_hurwitz_sides():
    """Below l_cr the straight rolling has 2 unstable roots, above it none (Eq. 3)."""
    l_cr = l_cr_closed_form(MODEL.resolve({}))
    assert linear_stability(MODEL, {"l": 0.9 * l_cr}).unstable_count == 2
    assert linear_stability(MODEL, {"l": 1.1 * l_cr}).stable


def _rolling_ode(vals):
    f = MODEL.rhs_function("rolling")
    p, u = MODEL.p_vector(vals), MODEL.u_vector()
    return lambda t, x: np.array(f(x, u, p)).ravel()


def test_momentum_and_energy_balance_along_rolling_motion():
    """Second route for the derived equations: along a simulated large-amplitude rolling motion
    (scipy DOP853, rtol 1e-12), with the constraint p' = v tan ψ + l Ω/cos ψ of Eq. (2),
      * lateral momentum: d/dt(m_c v_Gη + m_w v_Cη) = −s p − d_p p' + F_η (contact force, world η),
      * work–energy: d(T+U)/dt = F_Aξ v − d_p p'² − d_psi Ω², where the towing force follows from the
        ξ-momentum balance F_Aξ = (m_c/2 + m_w) l (ψ'' sin ψ + ψ'² cos ψ) − F_ξ.
    Derivatives along the motion by exact chain rule (states' rhs); residuals relative to the terms'
    size must be at rounding level (1e-9)."""
    over = {"d_p": 1.5, "d_psi": 0.03, "l": 0.12, "v": 2.0}
    vals = MODEL.resolve(over)
    rhs = _rolling_ode(vals)
    sol = solve_ivp(rhs, (0, 0.4), [0.3, 2.0, 0.01], method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
    aux = MODEL.aux_function("rolling")
    names = MODEL.aux_names("rolling")
    p_, u_ = MODEL.p_vector(vals), MODEL.u_vector()
    m_c, m_w, l, s, d_p, d_psi, v = (vals[k] for k in ("m_c", "m_w", "l", "s", "d_p", "d_psi", "v"))
    h = 1e-5
    worst_mom = worst_en = 0.0
    for t in np.linspace(0.02, 0.38, 25):
        def state(tt):
            x = sol.sol(tt)
            a = dict(zip(names, np.array(aux(x, u_, p_)).ravel()))
            psi, Om, p = x
            pd = v * math.tan(psi) + l * Om / math.cos(psi)            # Eq. (2), independent of the code
            Pi = m_c * (pd - 0.5 * l * Om * math.cos(psi)) + m_w * (pd - l * Om * math.cos(psi))
            E = a["kinetic_energy"] + a["potential_energy"]
            return x, a, pd, Pi, E
        x, a, pd, Pi, E = state(t)
        # time derivatives by a 4th-order central difference of the dense output (error ~h^4 f^(5))
        d = lambda k: (state(t - 2 * h)[k] - 8 * state(t - h)[k] + 8 * state(t + h)[k] - state(t + 2 * h)[k]) / (12 * h)  # noqa: E731
        dPi, dE = d(3), d(4)
        psi, Om, p = x
        Omd = rhs(t, x)[1]
        F_xi = a["F_x"] * math.cos(psi) - a["F_y"] * math.sin(psi)
        F_eta = a["F_x"] * math.sin(psi) + a["F_y"] * math.cos(psi)
        mom_res = dPi - (-s * p - d_p * pd + F_eta)
        F_A = (m_c / 2 + m_w) * l * (Omd * math.sin(psi) + Om**2 * math.cos(psi)) - F_xi
        en_res = dE - (F_A * v - d_p * pd**2 - d_psi * Om**2)
        worst_mom = max(worst_mom, abs(mom_res) / (abs(s * p) + abs(F_eta) + 1e-3))
        worst_en = max(worst_en, abs(en_res) / (abs(F_A * v) + d_p * pd**2 + 1e-3))
    assert worst_mom < 1e-9          # measured 1.1e-10
    assert worst_en < 1e-9           # measured 2.3e-10


def test_constraint_relations_of_eq2():
    """The derived dependent speeds equal Eq. (2): p' = v tan ψ + Ωl/cos ψ, φ' = (v + Ωl sin ψ)/(R cos ψ)."""
    vals = MODEL.resolve({"v": 3.0})
    a = dict(zip(MODEL.aux_names("rolling"),
                 np.array(MODEL.aux_function("rolling")([0.4, -1.3, 0.0], MODEL.u_vector(), MODEL.p_vector(vals))).ravel()))
    psi, Om, v, l, R = 0.4, -1.3, 3.0, vals["l"], vals["R"]
    assert a["p_dot"] == pytest.approx(v * math.tan(psi) + Om * l / math.cos(psi), rel=1e-14)
    assert a["phi_dot"] == pytest.approx((v + Om * l * math.sin(psi)) / (R * math.cos(psi)), rel=1e-14)


def test_sliding_mode_consistent_with_rolling_at_zero_slip():
    """The sliding mode's contact-point velocity (Eq. 1, derived separately from the full Lagrangian)
    vanishes exactly at a rolling state whose (p', φ') come from the rolling constraint solution: the
    two modes share one kinematics, so a switch rolling -> sliding starts with zero slip."""
    vals = MODEL.resolve({})
    p_, u_ = MODEL.p_vector(vals), MODEL.u_vector()
    x_roll = [0.2, 1.0, 0.003]
    a = dict(zip(MODEL.aux_names("rolling"), np.array(MODEL.aux_function("rolling")(x_roll, u_, p_)).ravel()))
    x_slide = x_roll + [a["p_dot"], a["phi_dot"]]
    s = dict(zip(MODEL.aux_names("sliding"), np.array(MODEL.aux_function("sliding")(
        [x_slide[0], x_slide[1], x_slide[2], x_slide[3], x_slide[4]], u_, p_)).ravel()))
    assert abs(s["v_Px"]) < 1e-12 and abs(s["v_Py"]) < 1e-12


def test_growth_rate_near_l_cr_matches_eigenvalue():
    """Just below l_cr the straight rolling is unstable with growth rate Re λ; a small-amplitude
    simulation (amplitude 1e-6, so cubic terms are ~1e-12 relative) shows the same rate in the
    envelope of ψ: the slope of log|peaks| agrees with Re λ to 1e-4 relative; likewise the decay
    just above l_cr."""
    l_cr = l_cr_closed_form(MODEL.resolve({}))
    for l in (0.97 * l_cr, 1.03 * l_cr):
        vals = MODEL.resolve({"l": l})
        ev = max(np.linalg.eigvals(hand_jacobian(vals)), key=lambda z: (z.real, z.imag))  # hand linearisation
        T = 2 * math.pi / abs(ev.imag)
        # start on the critical eigenvector so the real mode is not excited
        A = np.array(MODEL.jacobian_function()(np.zeros(3), MODEL.u_vector(), MODEL.p_vector(vals)))
        w, V = np.linalg.eig(A)
        q = V[:, np.argmax(w.real)]
        x0 = 1e-6 * np.real(q / q[0])
        sol = solve_ivp(_rolling_ode(vals), (0, 30 * T), x0, method="DOP853", rtol=1e-12, atol=1e-20,
                        dense_output=True)
        t = np.linspace(0, 30 * T, 30 * 400)
        psi = sol.sol(t)[0]
        pk = [i for i in range(1, len(t) - 1) if psi[i] > psi[i - 1] and psi[i] >= psi[i + 1]]
        slope = np.polyfit(t[pk], np.log(psi[pk]), 1)[0]
        assert slope == pytest.approx(ev.real, rel=1e-4)  # measured error ~2e-6 (peak sampling)
