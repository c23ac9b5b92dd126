"""Tests of the ``delay-tyre`` declaration (equations/delay_tyre.py): parameters and aliases, the
linear DDE (17), the damping model, the exact contact-line geometry (Eqs. 11-16) and the cubic
expansion of the memory torque.

Every expected number is a closed-form value derived in the test's docstring or a second,
independent computation (finite differences of the exact geometry, Newton on the implicit
geometry), never the output of the code under test.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import ParameterError


@pytest.fixture(scope="module")
def model():
    return get_model("delay-tyre")


def test_declaration(model):
    """The declaration: a DDE model with states psi, Omega and the functional M_contact (issue 5 §1)."""
    assert model.kind == "dde"
    assert model.state_names() == ("psi", "Omega")
    assert list(model.functionals) == ["M_contact"]
    assert set(model.parameters) == {"a", "l", "c", "I_A", "v", "d"}
    assert set(model.aliases) == {"L", "V", "kappa"}
    d = model.describe()
    assert {p["name"]: p["unit"] for p in d["parameters"]}["c"] == "N/m2"
    for key in ("linear_dde", "nonlinear_dde", "cubic_functional", "geometry", "geometry_dx_dtau",
                "contact_torque_exact"):
        assert key in model.extras


def test_aliases_resolve_to_hand_values(model):
    """L, V, kappa determine l, v, d (module docstring): with the defaults a = 0.05, c = 2e5,
    I_A = 0.5 and L = 3: l = 0.15, α² = 2ac(l² + a²/3)/I_A = 2·0.05·2e5·(0.0225 + 0.0025/3)/0.5
    = 4e4·(0.0225 + 0.0025/3); v = 2aαV, d = κc/α.  Tolerance: rounding only."""
    vals = model.resolve({"L": 3, "V": 0.1, "kappa": 0.2})
    alpha = math.sqrt(4.0e4 * (0.0225 + 0.0025 / 3))
    assert vals["l"] == pytest.approx(0.15, rel=1e-14)
    assert vals["v"] == pytest.approx(2 * 0.05 * alpha * 0.1, rel=1e-14)
    assert vals["d"] == pytest.approx(0.2 * 2.0e5 / alpha, rel=1e-14)
    back = model.alias_values(vals)
    assert back == pytest.approx({"L": 3, "V": 0.1, "kappa": 0.2}, rel=1e-13)


def test_alias_and_physical_together_is_an_error(model):
    """Giving l and L (which determines l) is an error naming both (issue 5 §1)."""
    with pytest.raises(ParameterError, match="'l' and 'L' are both given"):
        model.resolve({"L": 3, "l": 0.1})
    with pytest.raises(ParameterError, match="'V' = -1 is outside"):
        model.resolve({"V": -1})


def test_linear_dde_coefficients(model):
    """Eq. (17) with damping: m2 = V², m1 = κV, m0 = 1 + κV·2L/(L² + 1/3), kernel
    k(L)·(L − 1 − 2θ), k = (L − 1)/(L² + 1/3).  At L = 3, V = 0.1, κ = 0.2: k = 2/(28/3) = 3/14,
    m0 = 1 + 0.02·6·3/28.  Tolerance: rounding."""
    lin = model.extras["linear_dde"](model.resolve({"L": 3, "V": 0.1, "kappa": 0.2}))
    assert lin["m2"] == pytest.approx(0.01, rel=1e-13)
    assert lin["m1"] == pytest.approx(0.02, rel=1e-13)
    assert lin["m0"] == pytest.approx(1 + 0.02 * 6 * 3 / 28, rel=1e-13)
    assert lin["tau"] == 1.0
    assert lin["kernel"] == pytest.approx([2 * 3 / 14, -2 * 3 / 14], rel=1e-13)
    assert lin["time_scale"] == pytest.approx(2 * 0.05 / model.resolve({"L": 3, "V": 0.1})["v"], rel=1e-13)


def test_damping_torque_in_rhs_matches_dimensionless_coefficients(model):
    """Two derivations of the damping agree: the declared rhs Omega' = (M_contact + M_damping)/I_A
    with M_damping = −d[2alv sin ψ + 2a(l²+a²/3)ψ̇] (physical), and the dimensionless m1 = κV,
    m0 − 1 = κV·2L/(L²+1/3).  Dividing by α² and using d/dt = (1/T) d/d(t/T):
    m1 = −(∂Ω'/∂Ω)/(T α²), m0 − 1 = −(∂Ω'/∂ψ)/α².  Tolerance: rounding."""
    vals = model.resolve({"L": 2.5, "V": 0.3, "kappa": 0.4})
    lin = model.extras["linear_dde"](vals)
    J = np.array(model.jacobian_function()(np.zeros(2), model.u_vector(), model.p_vector(vals)))
    T, alpha = lin["time_scale"], lin["alpha"]
    assert -J[1, 1] / (T * alpha ** 2) == pytest.approx(lin["m1"], rel=1e-12)
    assert -J[1, 0] / alpha ** 2 == pytest.approx(lin["m0"] - 1, rel=1e-12)
    # the functional enters as M_contact / I_A
    f = model.rhs_function()
    xd = np.array(f(np.zeros(2), model.u_vector(functionals={"M_contact": 2.0}), model.p_vector(vals))).ravel()
    assert xd[1] == pytest.approx(2.0 / vals["I_A"], rel=1e-14)


def test_exact_torque_for_a_constant_angle(model):
    """Known answer at large angle: a history held at ψ for longer than T gives ψ(t−τ) = ψ, so (14)
    reads l − x = s cos ψ + (l − a), s = (a − x)/cos ψ, and (15) q = (a − x) tan ψ; (11) then gives
    M = −c tan ψ ∫_{−a}^{a} (l − x)(a − x) dx = −c tan ψ (2a²l + 2a³/3).
    Tolerance: Newton to 1e-14 and Gauss–Legendre exact for this polynomial."""
    vals = model.resolve({"L": 2.0, "V": 0.2})
    a, l, c = vals["a"], vals["l"], vals["c"]
    for psi in (0.4, -1.0):
        M = model.extras["contact_torque_exact"](vals, lambda tau: psi + 0 * np.asarray(tau),
                                                 lambda tau: 0 * np.asarray(tau))
        assert M == pytest.approx(-c * math.tan(psi) * (2 * a * a * l + 2 * a ** 3 / 3), rel=1e-12)


def _wave_q(model, vals, hist, t, x):
    """q(x, t) from the travelling wave (14)-(15), solving (14) for s by bisection+Newton (scalar)."""
    geo = model.extras["geometry"]
    a, l, v = vals["a"], vals["l"], vals["v"]
    psi = hist(t)
    s = a - x
    for _ in range(50):
        lmx, _ = geo(s, psi, hist(t - s / v), a, l)
        h = 1e-7
        lmx2, _ = geo(s + h, psi, hist(t - (s + h) / v), a, l)
        step = (float(lmx) - (l - x)) / ((float(lmx2) - float(lmx)) / h)
        s -= step
        if abs(step) < 1e-15:
            break
    return float(geo(s, psi, hist(t - s / v), a, l)[1]), s


def test_travelling_wave_solves_the_kinematic_pde(model):
    """Eqs. (14)-(15) solve PDE (12) with q(a, t) = 0 (13), at large angles: q(x, t) computed
    from the geometry for a smooth history of amplitude 0.3 rad, its t- and x-derivatives by
    central differences (h = 1e-5 relative: truncation ~1e-10, rounding ~1e-11), and the residual
    of q_t − [v sin ψ + (l − x) ψ̇ + q_x (v cos ψ − q ψ̇)] must vanish to 1e-7 of the terms."""
    vals = model.resolve({"L": 2.5, "V": 0.3})
    a, l, v = vals["a"], vals["l"], vals["v"]
    T = 2 * a / v
    hist = lambda t: 0.3 * math.sin(2.0 * t / T) + 0.1 * math.cos(5.0 * t / T)  # noqa: E731
    dhist = lambda t: 0.3 * 2.0 / T * math.cos(2.0 * t / T) - 0.1 * 5.0 / T * math.sin(5.0 * t / T)  # noqa: E731
    t = 3.0 * T
    for x in (0.6 * a, 0.0, -0.9 * a):
        q, _ = _wave_q(model, vals, hist, t, x)
        ht, hx = 1e-5 * T, 1e-5 * a
        qt = (_wave_q(model, vals, hist, t + ht, x)[0] - _wave_q(model, vals, hist, t - ht, x)[0]) / (2 * ht)
        qx = (_wave_q(model, vals, hist, t, x + hx)[0] - _wave_q(model, vals, hist, t, x - hx)[0]) / (2 * hx)
        psi, dpsi = hist(t), dhist(t)
        rhs = v * math.sin(psi) + (l - x) * dpsi + qx * (v * math.cos(psi) - q * dpsi)
        assert abs(qt - rhs) <= 1e-7 * (abs(qt) + abs(v * math.sin(psi)) + abs((l - x) * dpsi))
    assert _wave_q(model, vals, hist, t, a)[0] == pytest.approx(0.0, abs=1e-15)   # (13)


def test_dx_dtau_matches_the_geometry(model):
    """Eq. (16) against a central difference in τ of (14) (constant v): x(τ) = l − [vτ cos ψ(t) +
    (l − a) cos(ψ(t) − ψ(t − τ))].  Tolerance 1e-8 relative (difference step 1e-6·T)."""
    vals = model.resolve({"L": 3.0, "V": 0.2})
    a, l, v = vals["a"], vals["l"], vals["v"]
    T = 2 * a / v
    hist = lambda t: 0.5 * math.sin(3.0 * t / T)  # noqa: E731
    dhist = lambda t: 0.5 * 3.0 / T * math.cos(3.0 * t / T)  # noqa: E731
    t = 1.3 * T
    xf = lambda tau: l - (v * tau * math.cos(hist(t)) + (l - a) * math.cos(hist(t) - hist(t - tau)))  # noqa: E731
    for tau in (0.2 * T, 0.7 * T):
        h = 1e-6 * T
        fd = (xf(tau + h) - xf(tau - h)) / (2 * h)
        ex = float(model.extras["geometry_dx_dtau"](hist(t), hist(t - tau), dhist(t - tau), a, l, v))
        assert ex == pytest.approx(fd, rel=1e-8)


def _torques(model, vals, eps, n=80):
    """(exact, linear, cubic) dimensionless contact torque M/(I_A α²) for the history
    ψ(t − τ) = ε (cos(3τ/T + 0.4) + 0.5 sin(7τ/T) + 0.3): exact by the implicit geometry, linear
    and cubic from the DDE (17) integrands (extras['nonlinear_dde']['g']) by Gauss–Legendre."""
    lin = model.extras["linear_dde"](vals)
    T, alpha, L = lin["time_scale"], lin["alpha"], lin["L"]
    f = lambda tau: eps * (np.cos(3.0 * tau / T + 0.4) + 0.5 * np.sin(7.0 * tau / T) + 0.3)  # noqa: E731
    fdot = lambda tau: -eps * (-3.0 / T * np.sin(3.0 * tau / T + 0.4) + 3.5 / T * np.cos(7.0 * tau / T))  # noqa: E731
    M = model.extras["contact_torque_exact"](vals, f, fdot, n=n) / (vals["I_A"] * alpha ** 2)
    g = model.extras["nonlinear_dde"](vals)["g"]
    xg, wg = np.polynomial.legendre.leggauss(n)
    th, w = (xg - 1) / 2, wg / 2
    G = np.array(g.map(n)(ca.DM(th).T, ca.repmat(ca.DM([f(0.0), T * fdot(0.0)]), 1, n),
                          ca.DM(np.vstack([f(-th * T), T * fdot(-th * T)]))))
    I = G @ w
    k = (L - 1) / (L * L + 1 / 3)
    return M, -f(0.0) + k * I[0], -I[1] / (L * L + 1 / 3)


def test_cubic_expansion_against_the_exact_geometry(model):
    """The derived cubic functional Q₃ (module docstring) is the third-order part of the exact
    memory torque: for a history of size ε the residual exact − (linear + cubic) is O(ε⁵) (the
    torque is odd in ψ), so halving ε divides it by 2⁵ = 32; the measured ratios must lie in
    [26, 38] (higher-order terms make it approach 32 as ε -> 0), and the cubic term must account
    for (exact − linear) to within 1 % at ε = 0.025 (the O(ε⁵) remainder is ~ε² of it)."""
    vals = model.resolve({"L": 2.3, "V": 0.3})
    res = []
    for eps in (0.1, 0.05, 0.025):
        ex, li, cu = _torques(model, vals, eps)
        res.append(ex - li - cu)
    assert 26 <= res[0] / res[1] <= 38
    assert 26 <= res[1] / res[2] <= 38
    ex, li, cu = _torques(model, vals, 0.025)
    assert (ex - li) / cu == pytest.approx(1.0, abs=0.01)


def test_exact_torque_is_odd(model):
    """Symmetry of the tyre: the exact torque of −ψ is minus that of ψ (to Newton accuracy)."""
    vals = model.resolve({"L": 4.0, "V": 0.15})
    T = 2 * vals["a"] / vals["v"]
    f = lambda tau: 0.7 * np.sin(2 * tau / T + 0.3)  # noqa: E731
    fd = lambda tau: -0.7 * 2 / T * np.cos(2 * tau / T + 0.3)  # noqa: E731
    Mp = model.extras["contact_torque_exact"](vals, f, fd)
    Mm = model.extras["contact_torque_exact"](vals, lambda t: -f(t), lambda t: -fd(t))
    assert Mm == pytest.approx(-Mp, rel=1e-12)
