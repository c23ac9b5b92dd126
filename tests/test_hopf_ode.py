"""First Lyapunov coefficients of ODE Hopf points against published known answers
(../shared/notes/methods.md, Kuznetsov's ‖q‖ = 1 convention), and the amplitude law of the
bifurcating cycle against an independent shooting computation of the cycle."""

import math

import numpy as np
import pytest

from shimmy_fmu.analysis import hopf_normal_form
from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
from shimmy_fmu.equations import ModelBuilder, get_model

from known_answers import rigid_wheel_l_cr


def cartesian_normal_form(a: float, b: float, omega: float):
    B = ModelBuilder("hopf-nf", "Cartesian Hopf normal form")
    mu = B.parameter("mu", unit="1/s", default=0.0, description="bifurcation parameter")
    x = B.state("x", unit="1", description="x")
    y = B.state("y", unit="1", description="y")
    r2 = x**2 + y**2
    B.mode("default", {x: mu * x - omega * y + (a * x - b * y) * r2, y: omega * x + mu * y + (b * x + a * y) * r2})
    return B.build()


def test_degenerate_when_the_cubic_coefficient_vanishes():
    """Known answer: with a = 0 the Cartesian normal form has Re c1 = 0 exactly (c1 = i b: the cubic
    term only detunes), so the criticality is "degenerate" and the status says why; a = 1e-3 (far above
    the 1e-9·|c1| threshold) is decided again (l1 = 2a/ω > 0)."""
    r = hopf_normal_form(cartesian_normal_form(0.0, 0.8, 1.5), "mu", 0.0)
    assert r.criticality == "degenerate" and r.status.startswith("warning: Re c1")
    r = hopf_normal_form(cartesian_normal_form(1e-3, 0.8, 1.5), "mu", 0.0)
    assert r.criticality == "subcritical" and r.status == "ok"
    assert r.l1 == pytest.approx(2e-3 / 1.5, rel=1e-9)


def brusselator(A: float):
    B = ModelBuilder("brusselator", "Brusselator")
    Bp = B.parameter("B", unit="1", default=1 + A**2, description="bifurcation parameter")
    x = B.state("x", unit="1", description="x", start=A)
    y = B.state("y", unit="1", description="y", start=(1 + A**2) / A)
    B.mode("default", {x: A - (Bp + 1) * x + x**2 * y, y: Bp * x - x**2 * y})
    return B.build()


@pytest.mark.parametrize("a,b,omega", [(-0.7, 0.3, 2.0), (0.4, -1.1, 0.5)])
def test_cartesian_normal_form(a, b, omega):
    """Known answer 1: z' = (mu + i omega) z + (a + i b) z|z|² in x = 2 Re(z q), ‖q‖ = 1, gives
    l1 = 2a/omega, d lambda/d mu = 1, and the exact circle r² = −mu/a, so the amplitude of x is
    sqrt(|mu|/|a|) (exact: the cycle is a circle; tolerance is rounding)."""
    m = cartesian_normal_form(a, b, omega)
    h = hopf_normal_form(m, "mu", 0.01, options={"amplitude_of": "x", "search_width": 200})
    assert h.value == pytest.approx(0.0, abs=1e-12)
    assert h.omega == pytest.approx(omega, rel=1e-12)
    assert h.l1 == pytest.approx(2 * a / omega, rel=1e-10)
    assert h.dlambda == pytest.approx(1.0, abs=1e-10)
    assert h.amplitude_coefficient == pytest.approx(1 / math.sqrt(abs(a)), rel=1e-10)
    assert h.cycle_side == ("above" if a < 0 else "below")
    assert h.criticality == ("supercritical" if a < 0 else "subcritical")


@pytest.mark.parametrize("A", [0.5, 1.0, 2.0])
def test_brusselator(A):
    """Known answer 2: Hopf at B = 1 + A², omega = A, Re lambda'(B) = 1/2,
    l1 = −(A² + 2)/(2A(2A² + 1)) (−1.5, −0.5, −1/6 for A = 0.5, 1, 2)."""
    m = brusselator(A)
    h = hopf_normal_form(m, "B", 1 + A**2 + 0.05)
    assert h.value == pytest.approx(1 + A**2, rel=1e-10)
    assert h.omega == pytest.approx(A, rel=1e-10)
    assert h.dlambda.real == pytest.approx(0.5, rel=1e-9)
    assert h.l1 == pytest.approx(-(A**2 + 2) / (2 * A * (2 * A**2 + 1)), rel=1e-9)
    assert h.criticality == "supercritical"


@pytest.mark.parametrize("A", [0.5, 2.0])
def test_hopf_point_on_the_scan_grid(A):
    """Regression: with near = 1 + A² exactly, the Hopf point is a node of the scan grid (Re λ at
    rounding level there); the located value must still be B = 1 + A² (to 1e-12), not a neighbour."""
    h = hopf_normal_form(brusselator(A), "B", 1 + A**2)
    assert h.value == pytest.approx(1 + A**2, rel=1e-12)


def test_near_zero():
    """A Hopf point at mu = 0 is found from near = 0 (search window not relative to |near| there)."""
    h = hopf_normal_form(cartesian_normal_form(-0.7, 0.3, 2.0), "mu", 0.0, options={"amplitude_of": "x"})
    assert h.value == pytest.approx(0.0, abs=1e-12) and h.l1 == pytest.approx(-0.7, rel=1e-10)


def test_rigid_wheel_hopf_is_subcritical():
    """Paper, Sec. 3: at l_cr = R sqrt(3 m_w/(2 m_c)) (Eq. 3) the Hopf bifurcation is subcritical:
    l1 > 0, and the unstable cycle surrounds the stable straight rolling, i.e. exists for l > l_cr."""
    m = get_model("rigid-wheel")
    vals = m.resolve({})
    l_cr = rigid_wheel_l_cr(vals["R"], vals["m_w"], vals["m_c"])
    h = hopf_normal_form(m, "l", 1.05 * l_cr)
    assert h.value == pytest.approx(l_cr, rel=1e-10)
    assert h.l1 > 0 and h.criticality == "subcritical"
    assert h.cycle_side == "above"


@pytest.mark.parametrize("over", [{}, {"d_psi": 0.02, "v": 5.0}])
def test_rigid_wheel_cycle_amplitude_vs_normal_form(over):
    """Second method for the Hopf coefficient: the unstable cycle found by Newton shooting near the
    Hopf point has max|ψ| = amplitude_coefficient·sqrt(|l − l_c|)·(1 + O(ε)), ε = |l − l_c|/l_c.
    At ε = 0.25 % and 0.5 % the relative error must be below 2 ε and scale linearly (the ratio of the
    two errors between 1.6 and 2.4), which a wrong c1 (off by any constant factor) cannot satisfy."""
    m = get_model("rigid-wheel")
    h0 = hopf_normal_form(m, "l", 0.15, over)
    q = np.asarray(h0.extra["q"])
    errs = []
    for eps in (0.0025, 0.005):
        l = h0.value * (1 + eps) if h0.cycle_side == "above" else h0.value * (1 - eps)
        z = math.sqrt(abs(h0.dlambda.real * (l - h0.value) / h0.c1.real))
        orbit = periodic_orbit_by_shooting(m, {**over, "l": l}, 2 * np.real(z * q), 2 * math.pi / h0.omega)
        assert max(abs(orbit.multipliers)) > 1.0001       # the cycle is unstable (subcritical)
        pred = h0.amplitude_coefficient * math.sqrt(abs(l - h0.value))
        err = orbit.amplitude("psi") / pred - 1
        assert abs(err) < 2 * eps
        errs.append(err)
    assert 1.6 < errs[1] / errs[0] < 2.4


def test_jacobian_and_higher_derivatives_against_finite_differences():
    """Exact CasADi Jacobian and second directional derivative vs central finite differences of the
    right-hand side, both modes of rigid-wheel, at a generic state.  Central differences with
    h = 1e-6 have truncation error ~h² f''' and rounding ~eps|f|/h: 1e-6 relative is safe."""
    m = get_model("rigid-wheel")
    vals = m.resolve({"d_p": 0.7, "d_psi": 0.01})
    p, u = m.p_vector(vals), m.u_vector()
    rng = np.random.default_rng(1)
    for mode, x in (("rolling", np.array([0.3, -1.2, 0.004])), ("sliding", np.array([0.3, -1.2, 0.004, 0.5, 8.0]))):
        f = lambda z: np.array(m.rhs_function(mode)(z, u, p)).ravel()  # noqa: E731
        J = np.array(m.jacobian_function(mode)(x, u, p))
        h = 1e-6
        Jfd = np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])
        assert np.allclose(J, Jfd, rtol=1e-6, atol=1e-6 * np.abs(J).max())
        a, b = rng.normal(size=len(x)), rng.normal(size=len(x))
        Bab = np.array(m.directional_derivatives_function(mode)(x, u, p, a, b, b)[0]).ravel()
        Jf = lambda z: np.array(m.jacobian_function(mode)(z, u, p))  # noqa: E731
        Bfd = (Jf(x + 1e-5 * b) - Jf(x - 1e-5 * b)) @ a / 2e-5
        assert np.allclose(Bab, Bfd, rtol=1e-5, atol=1e-5 * np.abs(Bab).max())
