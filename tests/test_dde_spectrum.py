"""Spectrum of linear DDEs with distributed delay: pseudospectral roots, Newton polish, crossings.

Known answers used here:
* x' = −x(t − τ) (methods.md, answer 3): Δ(λ) = λ + e^{−λτ}; at τ = π/2 the roots ±i are on the
  imaginary axis (Hopf point, ω = 1).
* x'' + c0 x = c1 ∫_{−1}^0 x(t+θ)dθ (Stépán 1998, Eqs. 19–20): asymptotically stable iff
  0 < c1 < c0 and c0 ≠ 4j²π²; at c0 = 4j²π², λ = 2jπi is a root for every c1 (e^{−2jπi} = 1).
* The delay tyre at L = 1: k(L) = 0, so D(λ) = V²λ² + 1 and the roots are ±i/V exactly.
* Independent roots: the test's own mpmath implementation of the closed-form D (Stépán 1998,
  characteristic function below Eq. 17) solved by mpmath.findroot at 30 digits; and the
  argument principle (winding number of D along a rectangle) for root counts.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis.dde import backend as dde
from shimmy_fmu.analysis.dde import linear as dl
from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import AnalysisError, ParameterError

from known_answers import tyre_D, tyre_linear_dde


@pytest.fixture(scope="module")
def model():
    return get_model("delay-tyre")


def winding_count(f, re_lo, re_hi, im_lo, im_hi, n=4000):
    """Number of zeros of f inside a rectangle by the argument principle (boundary winding)."""
    t = np.linspace(0, 1, n, endpoint=False)
    edges = [re_lo + (re_hi - re_lo) * t + 1j * im_lo, re_hi + 1j * (im_lo + (im_hi - im_lo) * t),
             re_hi - (re_hi - re_lo) * t + 1j * im_hi, re_lo + 1j * (im_hi - (im_hi - im_lo) * t)]
    z = np.concatenate(edges + [edges[0][:1]])
    ph = np.unwrap(np.angle(f(z)))
    return int(round((ph[-1] - ph[0]) / (2 * math.pi)))


def test_discrete_delay_hopf_known_answer():
    """x' = −x(t − π/2): roots ±i (methods.md answer 3).  The roots are simple and well
    conditioned, so after the Newton polish they must be exact to rounding (1e-13)."""
    d = dl.LinearDDE(0.0, 1.0, 0.0, 0.0, [0.0], delays=((-1.0, math.pi / 2),))
    sp = dl.spectrum(d, n_roots=4)
    assert sp.converged
    assert abs(sp.roots[0] - 1j) < 1e-13 or abs(sp.roots[0] + 1j) < 1e-13
    assert np.all(sp.residuals[:2] < 1e-14)
    # the crossing direction: below π/2 stable, above unstable (one pair)
    for tau, n_un in ((math.pi / 2 - 0.05, 0), (math.pi / 2 + 0.05, 2)):
        s = dl.spectrum(dl.LinearDDE(0.0, 1.0, 0.0, 0.0, [0.0], delays=((-1.0, tau),)), n_roots=4)
        assert int(np.sum(s.roots.real > 0)) == n_un


@pytest.mark.parametrize("c0,c1,stable", [(10.0, 5.0, True), (10.0, 12.0, False), (50.0, 30.0, True),
                                          (50.0, -1.0, False), (4 * math.pi ** 2 * 1.01, 20.0, True),
                                          (4 * math.pi ** 2 * 0.99, 20.0, True), (200.0, 150.0, True)])
def test_eq19_20_stability_conditions(c0, c1, stable):
    """Eq. (20): x'' + c0 x = c1 ∫x(t+θ)dθ is asymptotically stable iff 0 < c1 < c0, c0 ≠ 4j²π².
    Both the spectrum and Stépán's counting formula must give the closed-form verdict."""
    d = dl.LinearDDE(1.0, 0.0, c0, 1.0, [c1])
    sp = dl.spectrum(d, n_roots=6)
    n_spec = int(np.sum(sp.roots.real > 1e-12))
    n_count = int(dl.count_unstable([1.0], [0.0], [c0], [1.0], [[c1]])[0][0])
    assert (n_spec == 0) == stable
    assert n_count == n_spec


def test_eq19_root_on_axis_at_4pi2():
    """At c0 = 4π² the root 2πi is on the axis for any c1 (Eq. 20, the excluded values):
    the pseudospectral + Newton root must hit it to 1e-10 (the issue's accuracy target)."""
    d = dl.LinearDDE(1.0, 0.0, 4 * math.pi ** 2, 1.0, [20.0])
    sp = dl.spectrum(d, n_roots=6)
    assert np.min(np.abs(sp.roots - 2j * math.pi)) < 1e-10


@pytest.mark.parametrize("V,L", [(0.02, 3.0), (0.05, 0.5), (0.1319, 0.3), (0.3, 2.0), (1.0, 8.0)])
def test_rightmost_pair_against_mpmath(V, L):
    """Rightmost root against an independent solver: mpmath.findroot on the test's own closed-form
    D at 30 digits, started from a rounded (1e-3) copy of our root.  Issue target 1e-10 for
    V >= 0.02; also the PS eigenvalue itself (before polish) must be within 1e-7."""
    import mpmath as mp   # installed with sympy (a dependency)
    mp.mp.dps = 30
    sp = dl.spectrum(tyre_linear_dde(V, L), n_roots=6)
    lam = sp.roots[0]
    k = mp.mpf(L - 1) / (mp.mpf(L) ** 2 + mp.mpf(1) / 3)
    Vm, Lm = mp.mpf(V), mp.mpf(L)

    def Dm(z):
        e = mp.exp(-z)
        return Vm ** 2 * z ** 2 + 1 - k * ((Lm - 1) * (1 - e) / z - 2 * e / z + 2 * (1 - e) / z ** 2)

    start = mp.mpc(round(lam.real, 3), round(lam.imag, 3))
    ref = complex(mp.findroot(Dm, start))
    assert abs(lam - ref) < 1e-10 * max(1, abs(ref))
    raw = sp.raw[np.argmin(np.abs(sp.raw - lam))]
    assert abs(raw - lam) < 1e-7 * (1 + abs(lam))
    assert sp.residuals[0] < 1e-12 * (1 + V * V * abs(lam) ** 2)


@pytest.mark.parametrize("V,L", [(0.05, 3.0), (0.12, 0.3), (0.5, 5.0)])
def test_root_count_in_rectangle_argument_principle(V, L):
    """All roots in a rectangle of the right half of the spectrum are found: the number of
    polished roots inside equals the winding number of the closed-form D along the boundary
    (independent of the discretisation).  The rectangle's edges avoid the roots by > 1e-2."""
    sp = dl.spectrum(tyre_linear_dde(V, L), n_roots=16)
    # a left edge halfway between the 6th and 7th distinct real parts, well inside the resolved set
    re_parts = np.unique(np.round(sp.roots.real, 9))[::-1]
    re_lo = 0.5 * (re_parts[5] + re_parts[6])
    wmax = 1.2 * float(np.max(np.abs(sp.roots[sp.roots.real > re_lo].imag))) + 1.1
    assert np.min(np.abs(sp.roots.real - re_lo)) > 1e-3
    assert np.all(np.abs(np.abs(sp.roots.imag) - wmax) > 1e-2)
    inside = np.sum((sp.roots.real > re_lo) & (np.abs(sp.roots.imag) < wmax))
    n = winding_count(lambda z: tyre_D(z, V, L), re_lo, 3.0, -wmax, wmax)
    assert n == inside


def test_spectral_convergence_in_N():
    """Spectral convergence (methods.md: N = 20 ~1e-10, N = 30 ~1e-13 at ωτ ~ 10): the raw
    collocation eigenvalue nearest the exact rightmost root converges fast in N."""
    d = tyre_linear_dde(0.1, 3.0)
    exact = dl.spectrum(d, n_roots=4).roots[0]
    errs = []
    for N in (12, 20, 30):
        ev = np.linalg.eigvals(dl.ps_matrix(d, N))
        errs.append(np.min(np.abs(ev - exact)))
    assert errs[0] > errs[1] > errs[2] or errs[2] < 1e-12
    assert errs[2] < 1e-9


def test_moments_series_and_recursion_agree():
    """M_j(λ) = ∫_{−τ}^0 θ^j e^{λθ} dθ: series (|λτ| < 1) and recursion (>= 1) against
    Gauss–Legendre quadrature with 60 nodes (exact to rounding for these smooth integrands)."""
    xg, wg = np.polynomial.legendre.leggauss(60)
    tau = 1.3
    th = tau * (xg - 1) / 2
    for lam in (0.3 + 0.2j, 0.99j, 1.01j, 2.5 - 1j, 12j):
        M = dl.moments(np.array([lam]), tau, 3)[:, 0]
        ref = [np.sum(wg * tau / 2 * th ** j * np.exp(lam * th)) for j in range(4)]
        assert np.allclose(M, ref, rtol=1e-12, atol=1e-14)


def test_linear_stability_model(model):
    """linear_stability on delay-tyre: dimensionless eigenvalues equal the lead's formula's roots
    (same pseudospectral code, but coefficients through the declaration); the formula count
    agrees; ω/α = ω·V (V = 1/(αT))."""
    r = dde.linear_stability(model, {"V": 0.02, "L": 3.0})
    ref = dl.spectrum(tyre_linear_dde(0.02, 3.0)).roots
    assert abs(r.eigenvalues[0] - ref[0]) < 1e-10 * abs(ref[0])
    assert r.unstable_count == r.extra["unstable_count_formula"] == 2   # 0.148 ± 50.07i
    assert abs(r.extra["omega_over_alpha"][0] - abs(ref[0].imag) * 0.02) < 1e-10
    assert r.extra["residuals"][0] < 1e-12
    assert r.to_dict()["unstable_count"] == 2


def test_locate_hopf_L1_border(model):
    """At L = 1, D = V²λ² + 1 (k(1) = 0): locating the crossing in L at fixed V must give
    L = 1 and ω = 1/V, ω/α = 1, to the Newton tolerance (1e-10 relative asked)."""
    c = dde.locate_hopf(model, "L", 1.2, {"V": 0.3}, omega_guess=3.0)
    assert abs(c.value - 1.0) < 1e-10
    assert abs(c.omega - 1 / 0.3) < 1e-10 / 0.3
    assert abs(c.extra["omega_over_alpha"] - 1.0) < 1e-10
    assert c.kind == "hopf"


def test_dde_hopf_locate_hopf_is_a_deprecated_alias(model):
    """One locator (issue 11 §5): the old dde_hopf.locate_hopf is a thin alias of dde.locate_hopf that
    warns and returns (value, ω in rad/s), its guess in rad/s.  Known answer as above: at L = 1 the
    frequency is ω = 1/V per unit T, i.e. ω/α = 1, so ω [rad/s] = α(L = 1) exactly (1e-10 relative)."""
    from shimmy_fmu.analysis.dde import hopf as dde_hopf

    alpha = float(model.extras["linear_dde"](model.resolve({"V": 0.3, "L": 1.0}))["alpha"])
    T = float(model.extras["linear_dde"](model.resolve({"V": 0.3, "L": 1.2}))["time_scale"])
    with pytest.warns(DeprecationWarning, match="dde.locate_hopf"):
        mu, om = dde_hopf.locate_hopf(model, "L", 1.2, {"V": 0.3}, omega_guess=3.0 / T)
    assert abs(mu - 1.0) < 1e-10
    assert om == pytest.approx(alpha, rel=1e-10)


def test_locate_hopf_bad_option(model):
    """Bad input: an unknown option is named with the allowed ones."""
    with pytest.raises(ParameterError, match="'n_starts' is not an option of locate_hopf.*search_width"):
        dde.locate_hopf(model, "V", 0.2, {"L": 3.0}, options={"n_starts": 3})


def _lobe_V_at_L(j, L):
    """Explicit D-subdivision (module docstring of analysis.dde, derived from Im D = 0 and
    Re D = 0): for lobe j the ω with L(ω) = L on each leg, by brentq, then V(ω)."""
    from scipy.optimize import brentq

    def Lw(w):
        return 1 + 2 * (w * math.cos(w) - math.sin(w)) / (w * (1 - math.cos(w)))

    ws = np.linspace(2 * math.pi * (j - 1) + 1e-4, 2 * math.pi * j - 1e-4, 20001)
    f = np.array([Lw(w) for w in ws]) - L
    out = []
    for i in np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]:
        w = brentq(lambda q: Lw(q) - L, ws[i], ws[i + 1], xtol=1e-15)
        k = (L - 1) / (L * L + 1 / 3)
        ReF = (L + 1) * math.sin(w) / w - 2 * (1 - math.cos(w)) / w ** 2
        V2 = (1 - k * ReF) / w ** 2
        if V2 > 0:
            out.append((math.sqrt(V2), w))
    return out


def test_boundaries_along_V_match_d_subdivision(model):
    """Crossings in V at L = 3 (Newton on D(iω; V) = 0) against the explicit D-subdivision
    formulas evaluated independently here (brentq on L(ω) = 3): same V and ω to 1e-9."""
    b = dde.stability_boundaries(model, "V", 0.05, 0.5, {"L": 3.0})
    ref = sorted(v for j in range(1, 5) for v in _lobe_V_at_L(j, 3.0) if 0.05 <= v[0] <= 0.5)
    got = sorted((c.value, c.omega) for c in b.crossings)
    assert len(got) == len(ref) >= 4
    for (v, w), (vr, wr) in zip(got, ref):
        assert abs(v - vr) < 1e-9 * vr
        assert abs(w - wr) < 1e-9 * wr
    for c in b.crossings:
        assert abs(c.extra["omega_over_alpha"] - c.omega * c.value) < 1e-12
        assert c.direction in ("stabilizing", "destabilizing")
    # directions alternate, starting from the stable side at small L = 3 counts
    dirs = [c.direction for c in sorted(b.crossings, key=lambda c: c.value)]
    assert all(a != b_ for a, b_ in zip(dirs, dirs[1:]))


def _V_line(L, a=0.05, c=2e5, I_A=0.5, v=1.0):
    """The dimensionless speed along the L line at fixed physical speed (the declaration's defaults
    a, c, I_A, v): V = 1/(αT), T = 2a/v, α = √(2ac(l² + a²/3)/I_A), l = L a (delay_tyre.dimensionless)."""
    return v / (2 * a * np.sqrt(2 * a * c * ((L * a) ** 2 + a * a / 3) / I_A))


def _crossings_along_L_closed_form(L_lo, L_hi):
    """Independent crossing list of D(iω) = 0 along L at the default speed (κ = 0): the L = 1 border
    (k(1) = 0, D = V²λ² + 1: ω = 1/V(1)) and the lobes (L(ω), V(ω)) of the D-subdivision where they
    meet the line, V(ω) = V_line(L(ω)) (a scan over ω between the poles 2jπ, then brentq)."""
    from scipy.optimize import brentq

    def Lw(w):
        return 1 + 2 * (w * np.cos(w) - np.sin(w)) / (w * (1 - np.cos(w)))

    def g(w):
        L = Lw(w)
        k = (L - 1) / (L * L + 1 / 3)
        ReF = (L + 1) * np.sin(w) / w - 2 * (1 - np.cos(w)) / w ** 2
        return (1 - k * ReF) / w ** 2 - _V_line(L) ** 2

    out = [(1.0, 1 / _V_line(1.0))]
    for j in range(1, 8):       # V_line ≥ 0.0998 on L ≤ 10, lobes j ≥ 3 lie below V = 0.09
        ws = np.linspace(2 * math.pi * (j - 1) + 1e-4, 2 * math.pi * j - 1e-4, 40001)
        gv, Lv = g(ws), Lw(ws)
        for i in np.nonzero(np.sign(gv[:-1]) != np.sign(gv[1:]))[0]:
            if not (L_lo <= Lv[i] <= L_hi and L_lo <= Lv[i + 1] <= L_hi):
                continue
            w = brentq(lambda q: float(g(q)), ws[i], ws[i + 1], xtol=1e-15)
            if abs(Lw(w) - 1.0) > 1e-6:       # the lobes touch L = 1 only at tan ω = ω (not on this line)
                out.append((float(Lw(w)), w))
    return sorted(out)


def test_boundaries_along_L_each_crossing_once(model):
    """Regression (issue 11): along L in [0, 10] at the default speed the L = 1 crossing came 4 times
    (L = 1 is a grid node where the spectrum has only the two roots of V²λ² + 1, and every root of the
    other end was matched to them).  Expected list from the closed forms (:func:`_crossings_along_L_closed_form`):
    L = 1 with ω = 1/V(1) = 1.1547…, and the first lobe's two crossings, L ≈ 4.998 and 7.260 — each
    once, values and ω to 1e-9 (Newton to 1e-13; brentq to 1e-15 in ω, amplified by dL/dω ≲ 10)."""
    ref = _crossings_along_L_closed_form(0.0, 10.0)
    b = dde.stability_boundaries(model, "L", 0.0, 10.0)
    got = [(c.value, c.omega) for c in b.crossings]
    assert len(ref) == 3
    assert len(got) == len(ref), got
    for (L, w), (Lr, wr) in zip(got, ref):
        assert abs(L - Lr) < 1e-9 * max(1, Lr)
        assert abs(w - wr) < 1e-9 * wr
    assert [c.direction for c in b.crossings] == ["stabilizing", "destabilizing", "stabilizing"]


def test_distinct_crossings_keeps_a_double_hopf_pair():
    """Deduplication: copies (value and ω equal to 1e-9 relative) are merged, but two crossings at the
    same value with different ω (a double-Hopf point on the line, e.g. P: ω/α ≈ 0.503 and 1.084) stay."""
    from shimmy_fmu.analysis.results import Crossing

    P = [Crossing(0.3, 3.81, "hopf", "destabilizing"), Crossing(0.3, 8.21, "hopf", "stabilizing"),
         Crossing(0.3 + 1e-14, 3.81 * (1 + 1e-13), "hopf", "destabilizing"), Crossing(0.1, 2.0, "hopf", "stabilizing")]
    got = dde._distinct_crossings(P)
    assert [(c.value, c.omega) for c in got] == [(0.1, 2.0), (0.3, 3.81), (0.3, 8.21)]


def test_errors(model):
    """Bad input raises ParameterError naming the problem."""
    with pytest.raises(ParameterError, match="varied and also given"):
        dde.stability_boundaries(model, "V", 0.1, 0.2, {"V": 0.1})
    with pytest.raises(ParameterError, match="chart method"):
        dde.stability_chart(model, ("V", 0.1, 0.2, 3), ("L", 1, 2, 3), method="nonsense")
    with pytest.raises(ParameterError, match="retarded"):
        dl.LinearDDE(0.0, 0.0, 1.0, 1.0, [1.0])
    with pytest.raises(AnalysisError):
        dl.count_unstable([0.0], [1.0], [1.0], [1.0], [[1.0]])
