"""The method-of-lines model ``delay-tyre-mol`` (Chebyshev collocation of the PDE (12)–(13)).

References: the DDE's rightmost roots from H5a's pseudospectral ``dde_linear.spectrum`` (an
independent discretisation of the infinitesimal generator, Newton-polished), checked against the
closed-form characteristic function derived in tests/test_delay_simulation.py; closed-form steady
profiles; the delay-tyre declaration (parameters, damping torque).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis.dde.linear import spectrum
from shimmy_fmu.equations import get_model
from shimmy_fmu.equations.delay_tyre_mol import DEFAULT_N, build, chebyshev
from shimmy_fmu.errors import ParameterError

from known_answers import tyre_D, tyre_linear_dde


def _mol_eigs(n, V, L):
    m = build(n)
    vals = m.resolve({"V": V, "L": L})
    T = 2 * vals["a"] / vals["v"]
    J = np.array(m.jacobian_function()(np.zeros(n + 2), m.u_vector(), m.p_vector(vals)))
    return np.linalg.eigvals(J) * T   # in units of 1/T, like the DDE's λ


@pytest.mark.parametrize("V, L", [(0.05, 5.0), (0.1, 3.0), (0.3, 0.9)])
def test_spectrum_converges_spectrally_to_dde_roots(V, L):
    """The eigenvalue of the MOL Jacobian nearest the DDE's rightmost root converges faster than
    any power of 1/n (Chebyshev collocation of an analytic eigenfunction): the error falls
    monotonically over n = 12, 16, 24, 32 and is below 1e-10 at n = 32 (measured ~1e-14); at
    n >= 24 the MOL's rightmost eigenvalue *is* that root (no spurious eigenvalue to its right).
    The reference is H5a's pseudospectral spectrum; its root also zeroes the closed-form D."""
    ref = spectrum(tyre_linear_dde(V, L), n_roots=4).roots[0]
    assert abs(tyre_D(ref, V, L)) < 1e-10
    errs = []
    for n in (12, 16, 24, 32):
        ev = _mol_eigs(n, V, L)
        errs.append(np.min(np.abs(ev - ref)))
        if n >= 24:
            assert abs(ev[np.argmax(ev.real)].real - ref.real) < 1e-6
    assert all(e1 > e2 for e1, e2 in zip(errs, errs[1:]) if e1 > 1e-13), errs
    assert errs[-1] < 1e-10, errs


def test_both_double_hopf_pairs_resolved():
    """At the double-Hopf point P (V ≈ 0.13192, L ≈ 0.30495, computed from D(iω1) = D(iω2) = 0 in
    tests/test_delay_simulation.py: ω1 T ≈ 8.2207, ω2 T ≈ 3.8133) the n = 32 MOL has both pairs
    within 1e-5 of the imaginary axis at these frequencies (the rounding of P's digits here
    gives Re λ ~ 1e-6)."""
    ev = _mol_eigs(32, 0.13191652, 0.3049525)
    for w in (8.2207361, 3.8133187):
        e = ev[np.argmin(np.abs(ev - 1j * w))]
        assert abs(e.real) < 1e-5 and abs(e.imag - w) < 1e-5


def test_constant_angle_profile_is_a_steady_state():
    """Towed at constant ψ with Ω = 0 the PDE (12) has the steady solution q = (a − x) tan ψ
    (q_t = v sin ψ + q_x v cos ψ = 0, q(a) = 0), with M_contact = −c tan ψ ∫(l − x)(a − x) dx
    = −c tan ψ (2la² + 2a³/3).  Collocation differentiates and Clenshaw–Curtis integrates a
    linear profile exactly: tolerance 1e-12 (rounding)."""
    m = build(20)
    vals = m.resolve({})
    a, l, c = vals["a"], vals["l"], vals["c"]
    psi = 0.3
    x = np.zeros(22)
    x[0] = psi
    x[2:] = (a - a * m.extras["nodes"]) * math.tan(psi)
    xdot = np.array(m.rhs_function()(x, m.u_vector(), m.p_vector(vals))).ravel()
    assert np.max(np.abs(xdot[2:])) < 1e-12 * vals["v"]
    out = dict(zip(m.outputs, np.array(m.output_function()(x, m.u_vector(), m.p_vector(vals))).ravel()))
    assert out["M_contact"] == pytest.approx(-c * math.tan(psi) * (2 * l * a * a + 2 * a ** 3 / 3), rel=1e-12)
    assert out["q_trailing"] == pytest.approx(2 * a * math.tan(psi), rel=1e-12)


def test_damping_torque_equals_declaration():
    """The tread damping by quadrature on the grid equals delay-tyre's closed form
    M_damping = −d[2alv sin ψ + 2a(l² + a²/3)Ω] (the integrand is quadratic in x, which
    Clenshaw–Curtis integrates exactly): tolerance 1e-12."""
    base = get_model("delay-tyre")
    m = build(10)
    vals = m.resolve({"kappa": 0.3, "L": 2.0})
    x = np.zeros(12)
    x[0], x[1] = 0.2, -1.5
    got = dict(zip(m.outputs, np.array(m.output_function()(x, m.u_vector(), m.p_vector(vals))).ravel()))
    y = base.output_function()(x[:2], base.u_vector(), base.p_vector(vals))
    want = dict(zip(base.outputs, np.array(y).ravel()))
    assert got["M_damping"] == pytest.approx(want["M_damping"], rel=1e-12)


def test_parameters_and_aliases_are_delay_tyres():
    """Same parameter table and aliases as delay-tyre (copied from its declaration), so the same
    overrides resolve to the same physical values."""
    base = get_model("delay-tyre")
    m = get_model("delay-tyre-mol")
    assert [p.as_dict() for p in m.parameters.values()] == [p.as_dict() for p in base.parameters.values()]
    assert [a.as_dict() for a in m.aliases.values()] == [a.as_dict() for a in base.aliases.values()]
    over = {"L": 3.0, "V": 0.1, "kappa": 0.05}
    assert m.resolve(over) == base.resolve(over)
    with pytest.raises(ParameterError, match="give only one"):
        m.resolve({"l": 0.1, "L": 2.0})


def test_registry_default_and_build_sizes():
    """The registered model uses DEFAULT_N; build(n) gives 2 + n states named psi, Omega, q_1..q_n;
    a bad n is refused."""
    m = get_model("delay-tyre-mol")
    assert m.kind == "ode"
    assert m.state_names() == ("psi", "Omega", *[f"q_{j}" for j in range(1, DEFAULT_N + 1)])
    assert build(6).state_names()[-1] == "q_6"
    for bad in (3, 2.5, "8"):
        with pytest.raises(ParameterError, match="grid size"):
            build(bad)


def test_chebyshev_tools_are_exact_for_polynomials():
    """Differentiation matrix and Clenshaw–Curtis weights are exact for polynomials of degree <= n
    (their defining property): x^5 at n = 7, tolerance 1e-12."""
    x, D, w = chebyshev(7)
    assert np.allclose(D @ x ** 5, 5 * x ** 4, atol=1e-12)
    assert w @ x ** 4 == pytest.approx(2 / 5, abs=1e-14)
    assert w @ x ** 5 == pytest.approx(0.0, abs=1e-14)


def test_hopf_along_L_with_V_held_includes_the_speed_that_moves():
    """Along L with V held, v = 2aα(l)V moves with l (α depends on l), so dλ/dL has a ∂/∂v part.
    References: (i) central differences (h = 1e-6) of the MOL eigenvalue nearest iω from
    ``linear_stability`` — a second route; truncation O(h²) and rounding ~1e-9 relative: tolerance
    1e-7; (ii) the DDE backend's dλ/dL (per unit of t/T) divided by T, an independent spectrum
    (MOL at n = 24 is spectrally converged, ~1e-10): tolerance 1e-7.  Without the ∂/∂v part the ODE
    backend gave −5.48 + 8.98i instead of −2.26 + 10.62i."""
    from shimmy_fmu.analysis import hopf_normal_form, linear_stability

    mol = build(24)
    h = hopf_normal_form(mol, "L", 0.59, {"V": 0.2})

    def lam(L):
        ev = np.asarray(linear_stability(mol, {"V": 0.2, "L": L}).eigenvalues)
        return ev[np.argmin(np.abs(ev - 1j * h.omega))]

    d = 1e-6
    fd = (lam(h.value + d) - lam(h.value - d)) / (2 * d)
    assert abs(h.dlambda - fd) < 1e-7 * abs(fd)
    hd = hopf_normal_form(get_model("delay-tyre"), "L", 0.59, {"V": 0.2})
    assert abs(h.dlambda - hd.dlambda / hd.extra["time_scale"]) < 1e-7 * abs(fd)


def test_orbits_along_L_with_V_held_follow_the_normal_form():
    """Continuation of the MOL cycle from the same Hopf point (collocation with the derivative in
    both moving parameters, l and v): the first cycle at ε = 1e-4 has the normal form's amplitude
    (the next term is O(ε) relative: tolerance 0.5 %), and the DDE backend's amplitude coefficient
    (an independent normal form) equals the MOL's to 1e-4 (spectral MOL error at n = 16)."""
    from shimmy_fmu.analysis import hopf_normal_form
    from shimmy_fmu.analysis.orbits import continue_orbits

    mol = build(16)
    h = hopf_normal_form(mol, "L", 0.59, {"V": 0.2})
    hd = hopf_normal_form(get_model("delay-tyre"), "L", 0.59, {"V": 0.2})
    assert h.amplitude_coefficient == pytest.approx(hd.amplitude_coefficient, rel=1e-4)
    br = continue_orbits(mol, "L", 0.59, 0.4, {"V": 0.2},
                         options={"max_points": 2, "intervals": 20, "start_step": 1e-4})
    lv, o = br.values[0], br.orbits[0]
    assert o.amplitude == pytest.approx(h.amplitude_coefficient * math.sqrt(abs(lv - h.value)), rel=5e-3)
    assert "v" not in br.parameters and "l" not in br.parameters   # both move along the branch
