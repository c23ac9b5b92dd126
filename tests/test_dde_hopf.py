"""Tests of the DDE Hopf normal form (shimmy_fmu/analysis/dde_hopf.py).

Known answers: the scalar DDEs of methods.md (x' = −x(t−τ) + x³ − x⁵ and Wright's equation), the
Brusselator (an ODE is a DDE without delays), and a distributed-delay equation whose coefficient
is derived in closed form below.  Cross-checks on the delay tyre with independent formulations:
the exact characteristic function by adaptive quadrature, the method-of-lines (Chebyshev) ODE of
the exact PDE (12) through the generic ODE backend (its l1 and amplitude converge to the DDE's as
the grid is refined), and the cycle amplitude measured by simulating that ODE near onset.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from shimmy_fmu.analysis.dde.hopf import (DDESystem, criticality_along, first_lyapunov, hopf_along,
                                          hopf_normal_form, kernel_integrals)
from shimmy_fmu.equations import ModelBuilder, get_model
from shimmy_fmu.errors import AnalysisError, ParameterError

PI = math.pi


def _scalar_discrete(expr_fn, tau):
    x0, xd, integ = ca.SX.sym("x0", 1), ca.SX.sym("xd", 1), ca.SX.sym("I", 0)
    return DDESystem(1, ca.Function("f", [x0, xd, integ], [expr_fn(x0, xd)]), (tau,))


# ---------------------------------------------------------------------------------------- known answers
def test_cubic_quintic_delay_equation():
    """methods.md #3: x' = −x(t−τ) + x³ − x⁵, Δ = λ + e^{−λτ}, Hopf at τ = π/2, ω = 1,
    c1 = 3/(1 + iπ/2), L1 = 12/(4 + π²) ≈ 0.8652013174 (q = 1, p = 1/Δ'(iω)).
    Tolerance 1e-12: only rounding (no quadrature, discrete delay)."""
    r = first_lyapunov(_scalar_discrete(lambda x, xd: -xd + x ** 3 - x ** 5, PI / 2), 1.0)
    assert r.c1 == pytest.approx(3 / (1 + 1j * PI / 2), abs=1e-12)
    assert r.l1 == pytest.approx(12 / (4 + PI ** 2), abs=1e-12)
    assert r.l1 == pytest.approx(0.8652013174, abs=1e-10)


def test_wright_equation():
    """methods.md #4: Wright's x' = −a x(t−1)(1 + x(t)) at a = ω = π/2:
    c1 = −π(3π−2)/(5(4+π²)) − iπ(π+6)/(5(4+π²)), l1 = −2(3π−2)/(5(4+π²)) ≈ −0.2141309224.
    Exercises h20 and h11 (quadratic nonlinearity).  Tolerance 1e-12: rounding only."""
    a = PI / 2
    r = first_lyapunov(_scalar_discrete(lambda x, xd: -a * xd * (1 + x), 1.0), PI / 2)
    den = 5 * (4 + PI ** 2)
    assert r.c1 == pytest.approx(-PI * (3 * PI - 2) / den - 1j * PI * (PI + 6) / den, abs=1e-12)
    assert r.l1 == pytest.approx(-2 * (3 * PI - 2) / den, abs=1e-12)
    assert r.l1 == pytest.approx(-0.2141309224, abs=1e-10)


@pytest.mark.parametrize("A", [0.5, 1.0, 2.0])
def test_brusselator_as_a_delay_free_dde(A):
    """methods.md #2 (an ODE is a DDE without delays, Δ(λ) = λI − J): Brusselator
    x' = A − (B+1)x + x²y, y' = Bx − x²y at B = 1 + A², equilibrium (A, B/A), ω = A,
    l1 = −(A² + 2)/(2A(2A² + 1)) in Kuznetsov's normalisation ‖q‖ = 1 ("unit").
    Tolerance 1e-12: rounding only."""
    B = 1 + A * A
    x0, xd, integ = ca.SX.sym("x0", 2), ca.SX.sym("xd", 0), ca.SX.sym("I", 0)
    x, y = x0[0], x0[1]
    f = ca.Function("f", [x0, xd, integ], [ca.vertcat(A - (B + 1) * x + x * x * y, B * x - x * x * y)])
    r = first_lyapunov(DDESystem(2, f, x_star=np.array([A, B / A])), A, options={"q_normalisation": "unit"})
    assert r.l1 == pytest.approx(-(A * A + 2) / (2 * A * (2 * A * A + 1)), abs=1e-12)


def test_distributed_delay_closed_form():
    """A distributed-delay equation solved by hand (exercises the quadrature of nonlinear
    integrands, h20 and h11):  x' = −a I₀ + β I₁ + γ x(t) I₀, I₀ = ∫_{−1}^0 x(t+θ)dθ,
    I₁ = ∫_{−1}^0 x(t+θ)³ dθ.  With J(λ) = ∫_{−1}^0 e^{λθ}dθ = (1 − e^{−λ})/λ:
    Δ(λ) = λ + aJ(λ); on λ = iω, −ω² + a(1 − e^{−iω}) = 0 gives ω = π, a = π²/2, and
    Δ'(iπ) = 1 + a(iπ e^{−iπ} − 1 + e^{−iπ})/(iπ)² = 2 + iπ/2, p = 1/(2 + iπ/2).
    J(iπ) = −2i/π, J(−iπ) = 2i/π, J(2iπ) = 0, Δ(2iπ) = 2iπ.
    C(φ,φ,φ̄) = 6β ∫e^{iπθ}dθ = 6β J(iπ);  B(φ,φ̄) = γ(J(−iπ) + J(iπ)) = 0 so h11 = 0;
    B(φ,φ) = 2γJ(iπ), h20 = 2γJ(iπ)/(2iπ) = −2γ/π²;  B(φ̄, h20e^{2iπθ}) = γ h20 (J(2iπ) + J(−iπ))
    = −4iγ²/π³.  So c1 = ½ p (6βJ(iπ) − 4iγ²/π³).  Tolerance 1e-12: the default Gauss–Legendre
    rule integrates these exponentials to rounding."""
    a, beta, gam = PI ** 2 / 2, 1.0, 0.7
    x0, xd, integ = ca.SX.sym("x0", 1), ca.SX.sym("xd", 0), ca.SX.sym("I", 2)
    th, xt = ca.SX.sym("th"), ca.SX.sym("xt", 1)
    f = ca.Function("f", [x0, xd, integ], [-a * integ[0] + beta * integ[1] + gam * x0 * integ[0]])
    g = ca.Function("g", [th, x0, xt], [ca.vertcat(xt, xt ** 3)])
    r = first_lyapunov(DDESystem(1, f, (), g, 1.0), PI)
    p = 1 / (2 + 1j * PI / 2)
    c1 = 0.5 * p * (6 * beta * (-2j / PI) - 4j * gam ** 2 / PI ** 3)
    assert r.c1 == pytest.approx(c1, abs=1e-12)
    assert r.h11 == pytest.approx(np.zeros(1), abs=1e-14)
    assert r.h20 == pytest.approx(np.array([-2 * gam / PI ** 2]), abs=1e-12)


def test_kernel_integrals_against_quadrature():
    """Closed-form ∫_{−τ}^0 θ^j e^{λθ}dθ (series and recursion branches) against scipy's adaptive
    quadrature of the definition; tolerance 1e-12 (quad's accuracy for these smooth integrands)."""
    for lam, tau in ((0.3 + 0.4j, 1.0), (1.5j, 1.2), (4.0 + 9.0j, 1.0), (-2.0 + 30j, 0.7)):
        J = kernel_integrals(lam, tau, 3)
        for j in range(4):
            re = quad(lambda t: (t ** j * np.exp(lam * t)).real, -tau, 0, epsabs=1e-14, limit=200)[0]
            im = quad(lambda t: (t ** j * np.exp(lam * t)).imag, -tau, 0, epsabs=1e-14, limit=200)[0]
            assert J[j] == pytest.approx(re + 1j * im, abs=1e-12)


def test_bad_input_is_rejected():
    """Errors name the value and the remedy: a frequency that is not a root, ω <= 0, bad options."""
    sys = _scalar_discrete(lambda x, xd: -xd + x ** 3, PI / 2)
    with pytest.raises(AnalysisError, match="not a characteristic root"):
        first_lyapunov(sys, 1.3)
    with pytest.raises(ParameterError, match="must be positive"):
        first_lyapunov(sys, -1.0)
    with pytest.raises(ParameterError, match="q_normalisation"):
        first_lyapunov(sys, 1.0, options={"q_normalisation": "max"})


# ---------------------------------------------------------------------------------------- delay tyre
@pytest.fixture(scope="module")
def tyre():
    return get_model("delay-tyre")


def _D_by_quadrature(V, L, kappa, lam):
    """D(λ) of Eq. (17) with the damping terms, typed from the closed form (not from the model):
    V²λ² + κVλ + 1 + κV·2L/(L²+1/3) − k(L)∫_{−1}^0 (L − 1 − 2θ) e^{λθ} dθ, k = (L−1)/(L²+1/3),
    the integral by scipy quad."""
    k = (L - 1) / (L * L + 1 / 3)
    integrand = lambda t: k * (L - 1 - 2 * t) * np.exp(lam * t)  # noqa: E731
    re = quad(lambda t: integrand(t).real, -1, 0, epsabs=1e-14, limit=400)[0]
    im = quad(lambda t: integrand(t).imag, -1, 0, epsabs=1e-14, limit=400)[0]
    return V * V * lam ** 2 + kappa * V * lam + 1 + kappa * V * 2 * L / (L * L + 1 / 3) - (re + 1j * im)


def test_tyre_hopf_point_is_a_root_of_the_characteristic_function(tyre):
    """The located Hopf point (V along L = 3; L along V = 0.1319 with damping) makes iω a root of
    D(λ) of Eq. (17) evaluated independently by adaptive quadrature; tolerance 1e-10 relative to
    the size of the terms (quad's accuracy)."""
    for vary, near, params in (("V", 0.2, {"L": 3}), ("L", 2.0, {"V": 0.1319, "kappa": 0.05})):
        h = hopf_normal_form(tyre, vary, near, params)
        vals = tyre.resolve({**params, vary: h.value})
        lin = tyre.extras["linear_dde"](vals)
        lam = 1j * h.omega * lin["time_scale"]
        dimless = tyre.alias_values(vals)
        V, L, kappa = dimless["V"], dimless["L"], dimless["kappa"]
        assert abs(_D_by_quadrature(V, L, kappa, lam)) <= 1e-10 * (1 + V * V * abs(lam) ** 2)
        assert h.extra["omega_over_alpha"] == pytest.approx(h.omega / lin["alpha"], rel=1e-14)
        assert h.criticality in ("subcritical", "supercritical")


def test_tyre_border_L_equals_one_is_degenerate(tyre):
    """Closed form: at L = 1 (king pin over the leading edge) k(L) = 0, so D(λ) = V²λ² + 1 and the
    Hopf frequency is ω = 1/V in t/T, i.e. ω = α.  The exact torque is then
    −c tan ψ ∫(a − x)² dx (q = (a − x) tan ψ): a conservative oscillator, so l1 = 0.  Tolerances:
    rounding (ω), and |l1| <= 1e-12 against |c1| ~ 1."""
    h = hopf_normal_form(tyre, "L", 1.02, {"V": 0.3})
    assert h.value == pytest.approx(1.0, abs=1e-12)
    assert h.extra["omega_over_alpha"] == pytest.approx(1.0, abs=1e-12)
    assert abs(h.l1) <= 1e-12
    assert h.criticality == "degenerate"


def test_tyre_physical_and_dimensionless_parameters_agree(tyre):
    """The same Hopf point along V and along the physical speed v = 2aαV: v_c = 2aαV_c, equal
    l1, and amplitude coefficients related by √(dV/dv) = (2aα)^{-1/2} (the amplitude is
    coefficient·√|μ − μ_c|).  Tolerance 1e-9 (Newton and finite-difference dλ/dμ)."""
    hV = hopf_normal_form(tyre, "V", 0.13, {"L": 3})
    vals = tyre.resolve({"L": 3, "V": hV.value})
    lin = tyre.extras["linear_dde"](vals)
    s = 2 * vals["a"] * lin["alpha"]
    hv = hopf_normal_form(tyre, "v", vals["v"], {"L": 3})
    assert hv.value == pytest.approx(s * hV.value, rel=1e-10)
    assert hv.l1 == pytest.approx(hV.l1, rel=1e-9)
    assert hv.amplitude_coefficient == pytest.approx(hV.amplitude_coefficient / math.sqrt(s), rel=1e-7)


def test_tyre_quadrature_converged_and_symmetric(tyre):
    """Property checks: (i) the Gauss–Legendre rule is converged — doubling the default number of
    nodes at a high-frequency point (V ≈ 0.05, ω ≈ 20 in t/T) changes c1 by < 1e-12 relative;
    (ii) the tyre is symmetric (the functional is odd in ψ), so h20 = h11 = 0 exactly."""
    h = hopf_normal_form(tyre, "V", 0.05, {"L": 3})
    n = h.extra["quad_nodes"]
    h2 = hopf_normal_form(tyre, "V", 0.05, {"L": 3}, options={"quad_nodes": 2 * n})
    assert abs(h2.c1 - h.c1) <= 1e-12 * abs(h.c1)
    vals = tyre.resolve({"L": 3, "V": h.value})
    co = first_lyapunov(tyre.extras["nonlinear_dde"](vals), h.extra["dimensionless"]["omega"])
    assert np.all(co.h20 == 0) and np.all(co.h11 == 0)


# --- method-of-lines cross-check ------------------------------------------------------------------
def _cheb(N):
    """Chebyshev points cos(jπ/N) and differentiation matrix (Trefethen, Spectral Methods in MATLAB)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.hstack([2, np.ones(N - 1), 2]) * (-1) ** np.arange(N + 1)
    X = np.tile(x, (N + 1, 1)).T
    D = np.outer(c, 1 / c) / (X - X.T + np.eye(N + 1))
    return D - np.diag(D.sum(1)), x


def _clenshaw_curtis(N):
    """Clenshaw–Curtis weights on the Chebyshev points (Trefethen's clencurt)."""
    theta = np.pi * np.arange(N + 1) / N
    w, v, ii = np.zeros(N + 1), np.ones(N - 1), np.arange(1, N)
    if N % 2 == 0:
        w[0] = w[N] = 1 / (N ** 2 - 1)
        for k in range(1, N // 2):
            v -= 2 * np.cos(2 * k * theta[ii]) / (4 * k * k - 1)
        v -= np.cos(N * theta[ii]) / (N ** 2 - 1)
    else:
        w[0] = w[N] = 1 / N ** 2
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2 * np.cos(2 * k * theta[ii]) / (4 * k * k - 1)
    w[ii] = 2 * v / N
    return w


def _mol_model(N):
    """The exact PDE (12)-(13) with torque (11) and the tread damping, dimensionless
    (ξ = x/a ∈ [−1, 1], q̃ = q/a, time t/T, so vT/a = 2):
        q̃' = 2 sin ψ + (L − ξ) ψ' + q̃_ξ (2 cos ψ − q̃ ψ'),  q̃(1) = 0,
        V² ψ'' = −∫(L − ξ) q̃ dξ / (2(L² + 1/3)) − κVψ' − κV (2L/(L² + 1/3)) sin ψ,
    by Chebyshev collocation (the inflow point ξ = 1 carries the boundary condition) and
    Clenshaw–Curtis quadrature.  Independent of the DDE: no delay, no expansion, full nonlinearity."""
    b = ModelBuilder(f"tyre-mol-cheb{N}", "Chebyshev method of lines of PDE (12) (test)", kind="ode")
    L = b.parameter("L", unit="1", default=3.0, min=0, description="l/a")
    V = b.parameter("V", unit="1", default=0.1, min=0, min_inclusive=False, description="1/(alpha T)")
    kap = b.parameter("kappa", unit="1", default=0.0, min=0, description="d alpha/c")
    psi = b.state("psi", unit="rad", description="caster angle")
    om = b.state("Omega", unit="rad", description="d psi / d(t/T)")
    qs = [b.state(f"q{j}", unit="1", description="q/a at a Chebyshev point") for j in range(1, N + 1)]
    D, xi = _cheb(N)
    w = _clenshaw_curtis(N)
    q = ca.vertcat(*qs)
    qx = ca.mtimes(ca.DM(D[1:, 1:]), q)
    xin = ca.DM(xi[1:])
    qdot = 2 * ca.sin(psi) + (L - xin) * om + qx * (2 * ca.cos(psi) - q * om)
    N2 = L * L + 1 / 3
    torque = -ca.dot(ca.DM(w[1:]) * (L - xin), q) / (2 * N2)
    acc = (torque - kap * V * om - kap * V * (2 * L / N2) * ca.sin(psi)) / V ** 2
    rhs = {psi: om, om: acc}
    rhs.update({qs[j]: qdot[j] for j in range(N)})
    b.mode("sticking", rhs)
    return b.build()


def test_mol_l1_converges_to_the_dde_l1(tyre):
    """Cross-check of two formulations (issue 5 §5): the method-of-lines ODE of the exact PDE,
    analysed by the generic ODE backend (Kuznetsov's formula, ‖q‖ = 1), converges to the DDE's
    normal form as the grid is refined.  l1 depends on the normalisation of q, so the ODE's l1 is
    rescaled to q_psi = 1 (c1 scales with |q|²): l1_ODE/|q_psi|².  The amplitude coefficient is
    normalisation-free and compared directly.  Expected: spectral convergence — the error falls by
    orders of magnitude from N = 8 to N = 16 and is below 1e-9 at N = 24 (measured ~1e-14), also
    with tread damping (κ = 0.05, L = 5)."""
    from shimmy_fmu.analysis import hopf_normal_form as generic_hopf
    h = hopf_normal_form(tyre, "V", 0.2, {"L": 3})
    errs = []
    for N in (8, 16, 24):
        r = generic_hopf(_mol_model(N), "V", h.value, {"L": 3.0})
        l1 = r.l1 / abs(r.extra["q"][0]) ** 2
        errs.append(abs(l1 - h.l1))
        if N == 24:
            assert r.value == pytest.approx(h.value, rel=1e-10)
            assert r.amplitude_coefficient == pytest.approx(h.amplitude_coefficient, rel=1e-8)
    assert errs[1] < 1e-3 * errs[0]
    assert errs[2] < 1e-9
    # with tread damping (the damping torque enters both formulations, derived separately)
    hk = hopf_normal_form(tyre, "V", 0.2, {"L": 5, "kappa": 0.05})
    r = generic_hopf(_mol_model(24), "V", hk.value, {"L": 5.0, "kappa": 0.05})
    assert abs(r.l1 / abs(r.extra["q"][0]) ** 2 - hk.l1) < 1e-9


def test_registered_mol_model_l1_converges_to_the_dde_l1(tyre):
    """The same cross-check with the project's ``delay-tyre-mol`` model (H5c's Chebyshev MOL in
    physical units, ``build(n)``), through ``shimmy_fmu.analysis.hopf_normal_form``: the rescaled
    l1 (q_psi = 1) converges to the DDE's as n grows — the error falls by > 1e3 from n = 8 to 16 and
    is below 1e-9 at n = 24; the amplitude coefficient (normalisation-free) agrees to 1e-8."""
    from shimmy_fmu.analysis import hopf_normal_form as generic_hopf
    from shimmy_fmu.equations.delay_tyre_mol import build as build_mol
    h = hopf_normal_form(tyre, "V", 0.2, {"L": 3})
    errs = []
    for n in (8, 16, 24):
        r = generic_hopf(build_mol(n), "V", h.value, {"L": 3.0})
        errs.append(abs(r.l1 / abs(r.extra["q"][0]) ** 2 - h.l1))
    assert errs[1] < 1e-3 * errs[0]
    assert errs[2] < 1e-9
    assert r.amplitude_coefficient == pytest.approx(h.amplitude_coefficient, rel=1e-8)


def test_cycle_amplitude_from_simulation(tyre):
    """The predicted amplitude against simulation of the full nonlinear MOL ODE (N = 16, CVODES):
    at the supercritical Hopf point near V = 0.131 (L = 3) and V = V_c + δ, the envelope of ψ started
    at 0.6…1.4 times the prediction A* grows or decays at the rate r(A) ≈ Re λ + b A²; the zero of
    the fitted line is the simulated cycle amplitude.  The normal form is exact as δ -> 0 with a
    relative error O(δ): measured −0.6 % at δ = 1e-4 and −1.1 % at δ = 2e-4.  Asserted: within 2 %
    at δ = 1e-4, and the error shrinks when δ is halved (ratio in [1.5, 2.5])."""
    h = hopf_normal_form(tyre, "V", 0.13, {"L": 3})
    assert h.criticality == "supercritical" and h.cycle_side == "above"
    N = 16
    mm = _mol_model(N)
    x, P = mm.x_sym(), mm.p_sym
    Jf = mm.jacobian_function()
    rel = []
    for dV in (1e-4, 2e-4):
        pv = np.array([3.0, h.value + dV, 0.0])
        ev, vecs = np.linalg.eig(np.array(Jf(np.zeros(N + 2), np.zeros(0), pv)))
        k = int(np.argmax(ev.real))
        qv = vecs[:, k] / vecs[0, k]
        pred = h.amplitude_coefficient * math.sqrt(dV)
        Tp = 2 * np.pi / ev[k].imag
        tgrid = np.linspace(0, 40 * Tp, 40 * 200 + 1)
        F = ca.integrator("F", "cvodes", {"x": x, "p": P, "ode": mm.rhs_expr()}, 0, tgrid,
                          {"abstol": 1e-13, "reltol": 1e-11})
        amps, rates = [], []
        for fac in (0.6, 0.8, 1.2, 1.4):
            ps = np.array(F(x0=np.real(fac * pred * qv), p=pv)["xf"])[0]
            i = np.where((ps[1:-1] > ps[:-2]) & (ps[1:-1] > ps[2:]))[0] + 1
            y0, y1, y2 = ps[i - 1], ps[i], ps[i + 1]
            d = (y0 - y2) / (2 * (y0 - 2 * y1 + y2))
            pk, tk = y1 - 0.25 * (y0 - y2) * d, tgrid[i] + d * (tgrid[1] - tgrid[0])
            sel = tk > 10 * Tp          # let the stable modes die out first
            c = np.polyfit(tk[sel], np.log(pk[sel]), 1)
            rates.append(c[0])
            amps.append(math.exp(np.polyval(c, tk[sel].mean())))
        slope, icpt = np.polyfit(np.array(amps) ** 2, np.array(rates), 1)
        rel.append(math.sqrt(-icpt / slope) / pred - 1)
    assert abs(rel[0]) < 0.02
    assert 1.5 <= rel[1] / rel[0] <= 2.5


def _envelope_rate(t, ps, t_skip):
    """Growth rate and mid amplitude of the envelope of ψ (parabola-refined peaks, log-linear fit)."""
    i = np.where((ps[1:-1] > ps[:-2]) & (ps[1:-1] > ps[2:]))[0] + 1
    y0, y1, y2 = ps[i - 1], ps[i], ps[i + 1]
    d = (y0 - y2) / (2 * (y0 - 2 * y1 + y2))
    pk, tk = y1 - 0.25 * (y0 - y2) * d, t[i] + d * (t[1] - t[0])
    sel = tk > t_skip
    c = np.polyfit(tk[sel], np.log(pk[sel]), 1)
    return c[0], math.exp(np.polyval(c, tk[sel].mean()))


def test_cycle_amplitude_from_exact_memory_simulation(tyre):
    """The predicted amplitude against the project's simulation with the exact contact-line memory
    (``shimmy_fmu.analysis.dde.simulate.simulate``, H5c; nothing truncated), at the supercritical
    point near V = 0.131 (L = 3), V = V_c + 1e-4.  Two runs from constant histories ψ = 2.5 A* and
    4.5 A* give envelopes on both sides of the cycle; the zero of the fitted rate r(A) = r0 + b A²
    is the simulated amplitude.  Besides the O(δ) normal-form error (−0.6 %, measured with the
    spectral MOL above), the simulation's chord error O(Δs²) shifts its onset: measured −2.4 % with
    n = 128 and −1.65 % with n = 256 memory points.  Asserted with n = 256: within 3 %."""
    from shimmy_fmu.analysis.dde.simulate import simulate
    h = hopf_normal_form(tyre, "V", 0.13, {"L": 3})
    dV = 1e-4
    pred = h.amplitude_coefficient * math.sqrt(dV)
    Tp = 2 * math.pi / h.omega
    rates, amps = [], []
    for fac in (2.5, 4.5):
        r = simulate(tyre, {"L": 3, "V": h.value + dV}, init={"psi": fac * pred, "Omega": 0.0}, t_end=40 * Tp,
                     options={"n": 256})
        rate, amp = _envelope_rate(np.asarray(r.t), np.asarray(r.states["psi"]), 10 * Tp)
        rates.append(rate)
        amps.append(amp)
    assert amps[0] < pred < amps[1]
    slope, icpt = np.polyfit(np.array(amps) ** 2, np.array(rates), 1)
    assert math.sqrt(-icpt / slope) == pytest.approx(pred, rel=0.03)


def test_criticality_along_points(tyre):
    """criticality_along on boundary points of two lobes (given with their frequency guesses) agrees
    with the sign of the MOL ODE's l1 (N = 24, independent formulation) at the same points."""
    from shimmy_fmu.analysis import hopf_normal_form as generic_hopf
    pts = []
    for near in (0.13, 0.2):
        h = hopf_normal_form(tyre, "V", near, {"L": 3})
        pts.append({"V": h.value * (1 + 1e-7), "L": 3.0, "omega_over_alpha": h.extra["omega_over_alpha"]})
    crit = criticality_along(tyre, pts)
    hs = hopf_along(tyre, pts)
    mol = _mol_model(24)
    for pt, c, hh in zip(pts, crit, hs):
        r = generic_hopf(mol, "V", hh.extra["V"], {"L": 3.0})
        assert c == ("subcritical" if r.l1 > 0 else "supercritical")
    assert set(crit) == {"subcritical", "supercritical"}


def test_tyre_bad_input(tyre):
    """Errors name the parameter and the allowed choices."""
    with pytest.raises(ParameterError, match="'W' is not a parameter"):
        hopf_normal_form(tyre, "W", 0.1, {"L": 3})
    with pytest.raises(ParameterError, match="varied and also given"):
        hopf_normal_form(tyre, "V", 0.1, {"V": 0.2, "L": 3})
    with pytest.raises(ParameterError, match="names no parameter"):
        criticality_along(tyre, [{"omega": 3.0}])
