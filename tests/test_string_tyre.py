"""The stretched-string tyre with contact-line memory (``string-tyre``, issue 20): its closed-form
characteristic function, the three required limits, certified roots against an independent
method (pseudospectral collocation of the generator), boundaries and charts.

Every expected number is a closed form derived in :mod:`shimmy_fmu.equations.string_tyre` (shown
there), the paper's delay tyre (Eq. 17) or creep-tyre boundary (Eq. 10), or a second method."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shimmy_fmu.analysis import linear_stability, stability_boundaries, stability_chart
from shimmy_fmu.analysis.dde import linear as dl
from shimmy_fmu.analysis.dde import roots as dde_roots
from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import ParameterError

REF = {"a": 0.1, "sigma": 0.1, "l": 0.3, "c": 1e5, "I_A": 1.0}


@pytest.fixture(scope="module")
def model():
    return get_model("string-tyre")


def _dde(model, **p):
    vals = model.resolve({**REF, **p})
    lin = model.extras["linear_dde"](vals)
    return dl.from_dict(lin, model.name), lin, vals


def _ps_unstable(d: dl.LinearDDE, N: int = 120) -> int:
    """Unstable count from the pseudospectral eigenvalues alone (Breda et al.; no Newton, no
    argument principle): eigenvalues inside the trusted disc |λ|τ <= 1.4N − 8 (linear.py)."""
    ev = np.linalg.eigvals(dl.ps_matrix(d, N))
    ev = ev[np.isfinite(ev) & (np.abs(ev) * d.tau_max <= 1.4 * N - 8)]
    return int(np.sum(ev.real > 0))


# -- the closed form -----------------------------------------------------------------------------------

@pytest.mark.parametrize("p", [{"v": 5.0}, {"v": 0.3, "l": 0.15}, {"v": 40.0, "sigma": 0.02, "k": 3.0},
                               {"v": 2.0, "a": 0.03, "sigma": 0.4, "l": 0.9, "c": 3e5, "I_A": 0.2}])
def test_linear_dde_is_the_closed_form(model, p):
    """(σλ + v) D(λ) / (v I_A / T²) = D̃(λT): the DDE coefficients (extras['linear_dde']) against
    formula (D) evaluated directly (extras['characteristic']).  Both are closed forms of the same
    function; the tolerance 1e-11 relative is rounding in the moment recursion at |λτ| ~ 1-10."""
    d, lin, vals = _dde(model, **p)
    T = lin["time_scale"]
    for lam in (3 + 40j, -5 + 100j, 0.7 + 2j, -30 - 7j, 250j):
        Dp = model.extras["characteristic"](vals, lam)
        ref = (vals["sigma"] * lam + vals["v"]) * Dp / (vals["v"] * vals["I_A"] / T ** 2)
        assert abs(d.D(lam * T) - ref) <= 1e-11 * (abs(ref) + abs(d.m0) + abs(lam * T) ** 3 * d.m3)


def test_closed_form_against_quadrature_over_the_whole_string(model):
    """Formula (D) against the moment of c q about the king pin integrated numerically over the
    whole string, built from the derivation's pieces only: q = (l − x)ψ + y(t − (a−x)/v) on the
    contact, q1 e^{−(x−a)/σ} ahead, q2 e^{(x+a)/σ} behind, ẏ = −(v/σ)y + (v/σ)(σ − l + a)ψ,
    q1 = y + (l − a)ψ, q2 = (l + a)ψ + y(t − 2a/v), all for ψ = e^{λt}.  Gauss–Legendre with 200
    nodes on each piece (the free parts truncated at 40σ, e^{−40} ~ 4e-18): rounding-level agreement
    (1e-10 relative) checks G(λ), K0 and the free-part moments σ(l ∓ a ∓ σ) of the docstring."""
    vals = model.resolve({**REF, "v": 2.0})
    a, sig, l, c, I_A, v = (vals[n] for n in ("a", "sigma", "l", "c", "I_A", "v"))
    xg, wg = np.polynomial.legendre.leggauss(200)
    for lam in (2 + 30j, -1 + 5j, 0.5 + 80j):
        Y = (v / sig) * (sig - l + a) / (lam + v / sig)
        q1 = Y + (l - a)
        q2 = (l + a) + Y * np.exp(-2 * a * lam / v)

        def integral(f, lo, hi):
            x = 0.5 * (hi - lo) * xg + 0.5 * (hi + lo)
            return 0.5 * (hi - lo) * np.sum(wg * f(x))

        M = integral(lambda x: (l - x) * ((l - x) + Y * np.exp(-lam * (a - x) / v)), -a, a)
        M += integral(lambda x: (l - x) * q1 * np.exp(-(x - a) / sig), a, a + 40 * sig)
        M += integral(lambda x: (l - x) * q2 * np.exp((x + a) / sig), -a - 40 * sig, -a)
        D_quad = I_A * lam ** 2 + c * M
        D = model.extras["characteristic"](vals, lam)
        assert abs(D - D_quad) <= 1e-10 * abs(c * M)


# -- the limits -----------------------------------------------------------------------------------------

def test_sigma_to_zero_gives_the_delay_tyre_characteristic_function(model):
    """σ → 0: D̃(Λ) / (γ·2(L² + 1/3)) → the delay tyre's D of Eq. (17) at the same Λ (time unit
    T = 2a/v in both; V² = 1/(γ·2(L² + 1/3)) is the paper's scaling).  The difference is O(σ):
    it shrinks tenfold from σ = 1e-4 to σ = 1e-5 (ratio checked to 10 %); at σ = 1e-5 the first-order
    term is about sΛ relative (s = σ/(2a) = 5e-5, |Λ| <= 40: 2e-3), so it must be below 5e-3."""
    delay = get_model("delay-tyre")
    base = {k: REF[k] for k in ("a", "l", "c", "I_A")}
    for v in (0.7, 3.0):
        dd = dl.from_dict(delay.extras["linear_dde"](delay.resolve({**base, "v": v})), "delay-tyre")
        errs = []
        for sig in (1e-4, 1e-5):
            d, lin, _ = _dde(model, v=v, sigma=sig)
            scale = lin["gamma"] * 2 * (lin["L"] ** 2 + 1 / 3)
            lams = np.array([1j, 3 + 7j, -2 + 20j, 0.5 + 40j])
            errs.append(np.max(np.abs(d.D(lams) / scale - dd.D(lams)) / np.abs(dd.D(lams))))
        assert 9.0 <= errs[0] / errs[1] <= 11.0
        assert errs[1] < 5e-3


def test_sigma_to_zero_gives_the_delay_tyre_crossings(model):
    """The crossings in v of the string tyre converge to the delay tyre's, linearly in σ (the
    first-order term of D̃ in σ): |v_σ − v_0| at σ = 1e-5 is a tenth of that at 1e-4 (to 15 %)
    and below 2e-4 relative; the frequencies in rad/s agree likewise."""
    base = {k: REF[k] for k in ("a", "l", "c", "I_A")}
    r0 = stability_boundaries("delay-tyre", "v", 0.55, 3.0, base, options={"n_grid": 401})
    ref = [(c.value, c.extra["omega_per_second"]) for c in r0.crossings]
    assert len(ref) == 4
    diffs = []
    for sig in (1e-4, 1e-5):
        r = stability_boundaries("string-tyre", "v", 0.55, 3.0, {**base, "sigma": sig}, options={"n_grid": 401})
        got = [(c.value, c.extra["omega_per_second"]) for c in r.crossings]
        assert len(got) == len(ref)
        assert [c.direction for c in r.crossings] == [c.direction for c in r0.crossings]
        diffs.append(np.array([abs(g[0] - e[0]) / e[0] for g, e in zip(got, ref)]))
        assert all(abs(g[1] - e[1]) / e[1] < 200 * sig for g, e in zip(got, ref))
    assert np.all((diffs[0] / diffs[1] > 8.5) & (diffs[0] / diffs[1] < 11.5))
    assert np.max(diffs[1]) < 2e-4


def test_a_to_zero_gives_the_cubic_with_lcr_sigma(model):
    """a → 0: (σλ + v) D → σ I_A λ³ + v I_A λ² + 2cσ²l² λ + 2cσ²l v (k = 0; docstring), whose
    Routh–Hurwitz condition is l > σ.  Checked: (i) the characteristic function at a = 1e-6 equals
    the cubic to O(a) (relative 1e-4); (ii) the unstable count of the string tyre at a = 1e-4 is 2
    for l = 0.9σ and 0 for l = 1.1σ, as the cubic's roots; (iii) the crossing in l is l = a + σ
    (Y = 0 there: D = I_A λ² + c K0, roots ±i (cK0/I_A)^{1/2} exactly), so l_cr → σ."""
    sig, c, I_A, v = 0.1, 1e5, 1.0, 5.0
    vals = model.resolve({**REF, "a": 1e-6, "l": 0.3, "v": v})
    l = vals["l"]
    for lam in (10j, 3 + 50j, -2 + 5j):
        cubic = sig * I_A * lam ** 3 + v * I_A * lam ** 2 + 2 * c * sig ** 2 * l * l * lam + 2 * c * sig ** 2 * l * v
        got = (sig * lam + v) * model.extras["characteristic"](vals, lam)
        assert abs(got - cubic) <= 1e-4 * abs(cubic)
    for fac, n_expected in ((0.9, 2), (1.1, 0)):
        ll = fac * sig
        r = np.roots([sig * I_A, v * I_A, 2 * c * sig ** 2 * ll ** 2, 2 * c * sig ** 2 * ll * v])
        assert int(np.sum(r.real > 0)) == n_expected
        st = linear_stability(model, {**REF, "a": 1e-4, "l": ll, "v": v})
        assert st.status == "ok" and st.unstable_count == n_expected
    a = 1e-4
    fixed = {"a": a, "sigma": sig, "c": c, "I_A": I_A, "v": v}
    br = stability_boundaries(model, "l", 0.05, 0.2, fixed, options={"n_grid": 61})
    assert len(br.crossings) == 1
    cr = br.crossings[0]
    assert cr.value == pytest.approx(a + sig, rel=1e-10)
    K0 = 2 * a * ((a + sig) ** 2 + a * a / 3) + sig * (2 * a + 2 * sig) * (2 * a + sig)   # l = a + σ
    assert cr.extra["omega_per_second"] == pytest.approx(math.sqrt(c * K0 / I_A), rel=1e-9)


def test_kinematic_shimmy_wavelength_is_pacejkas(model):
    """A published answer beyond the limits: Pacejka, *Tyre and Vehicle Dynamics* (2nd ed., Sec. 5.4,
    non-steady-state string-based tyre models, pp. 241–242): for the stretched string with σ = 3a the
    aligning moment's response to yaw oscillations about the wheel centre "exhibits a clear dip" at a path
    wavelength of about 12a — the meandering (kinematic shimmy) of a wheel swivelling freely about the
    vertical axis through its centre and moved slowly forwards.

    Here that response is the memory part of formula (D): with l = 0 (pivot at the wheel centre), I_A = 0
    and k = 0 (moved slowly: no inertia, no damper) D(λ) = −M_z/ψ, and with λ = i v k_s its modulus as a
    function of the path wavenumber k_s is the amplitude of M_z per unit yaw.  Expected: the minimum of
    |D(i v k_s)| at 2π/k_s within the printed figure's rounding, [11.5a, 12.5a) (two significant digits; we
    find 11.65a), a clear dip (below a fifth of the quasi-static |D| at k_s → 0), and the free motion of the
    swivelling wheel (the root of D nearest the axis, Newton from the dip) at the same wavelength within
    the same interval, slowly growing (real part > 0: the meandering that a swivel needs a little damping
    against)."""
    from scipy.optimize import minimize_scalar

    a, v = 0.1, 1.0
    vals = {"a": a, "sigma": 3 * a, "l": 0.0, "c": 1e5, "I_A": 0.0, "v": v, "k": 0.0}
    D = model.extras["characteristic"]
    res = minimize_scalar(lambda ks: abs(D(vals, 1j * v * ks)), bounds=(1.0 / a / 20, 1.0 / a), method="bounded",
                          options={"xatol": 1e-10})
    wavelength = 2 * math.pi / res.x
    assert 11.5 * a <= wavelength < 12.5 * a, wavelength / a
    assert abs(D(vals, 1j * v * res.x)) < 0.2 * abs(D(vals, 1j * v * 1e-4 / a))
    lam = 1j * v * res.x                       # Newton on D from the dip (central-difference derivative)
    for _ in range(50):
        h = 1e-7 * abs(lam)
        step = D(vals, lam) / ((D(vals, lam + h) - D(vals, lam - h)) / (2 * h))
        lam -= step
        if abs(step) < 1e-13 * abs(lam):
            break
    assert abs(D(vals, lam)) < 1e-9 * abs(D(vals, 1j * v * 1e-4 / a))
    assert 11.5 * a <= 2 * math.pi * v / abs(lam.imag) < 12.5 * a and lam.real > 0


@pytest.mark.parametrize("v", [3.0, 300.0])
def test_high_speed_limit_is_the_creep_tyre_boundary(model, v):
    """v → ∞: the creep tyre's boundary l_cr = a + σ (Eq. 10).  Here l = a + σ is a boundary at
    every speed (Y(λ) ∝ σ − l + a = 0 removes the memory, D = I_A λ² + c K0), with
    ω = (cK0/I_A)^{1/2}; at v = 300 m/s it is the only crossing in l ∈ [0.05, 1] (the low-speed
    lobes have left), at v = 3 m/s lobes cross as well."""
    a, sig, c, I_A = REF["a"], REF["sigma"], REF["c"], REF["I_A"]
    br = stability_boundaries(model, "l", 0.05, 1.0, {k: REF[k] for k in ("a", "sigma", "c", "I_A")} | {"v": v},
                              options={"n_grid": 201})
    at = [cr for cr in br.crossings if abs(cr.value - (a + sig)) < 1e-9]
    assert len(at) == 1
    l = a + sig
    K0 = 2 * a * (l * l + a * a / 3) + sig * (l - a - sig) * (l - a) + sig * (l + a + sig) * (l + a)
    assert at[0].extra["omega_per_second"] == pytest.approx(math.sqrt(c * K0 / I_A), rel=1e-9)
    if v > 100:
        # unstable for l < a + σ: the crossing stabilises as l grows
        assert len(br.crossings) == 1 and br.crossings[0].direction == "stabilizing"
    else:
        assert len(br.crossings) > 1


# -- certified roots against the pseudospectral method ---------------------------------------------------

@pytest.mark.parametrize("v", [0.3, 1.0, 5.0, 20.0])
def test_certified_roots_agree_with_pseudospectral_eigenvalues(model, v):
    """The certified spectrum (Newton + argument principle, :mod:`.roots`) against the eigenvalues
    of the pseudospectral discretisation of the generator (Breda–Maset–Vermiglio; N = 160, third-
    order block form of ps_matrix): every certified root has a collocation eigenvalue within 1e-7
    (1 + |λ|) (spectral convergence: |λ|τ <= 60 needs N ≳ 40, so N = 160 is far converged), and
    the number of collocation eigenvalues right of the count line equals the argument-principle
    count."""
    d, _, _ = _dde(model, v=v)
    cs = dde_roots.certified_spectrum(d, 8)
    assert cs.status == "ok" and cs.certified
    N = 160
    ev = np.linalg.eigvals(dl.ps_matrix(d, N))
    ev = ev[np.isfinite(ev) & (np.abs(ev) * d.tau_max <= 1.4 * N - 8)]
    for z in cs.roots:
        assert np.min(np.abs(ev - z)) <= 1e-7 * (1 + abs(z))
    assert int(np.sum(ev.real > cs.cut)) == cs.count_right_of_cut
    assert _ps_unstable(d) == cs.count_unstable


def test_third_order_counting_formula_agrees_with_certified_spectra(model):
    """The piecewise (third-order) form of Stépán's count in linear.count_unstable (zeros of
    Re D(iω) on a sampled window, argument summed between them) against the certified spectra
    (Newton + argument principle on a line, roots.py) at 150 random points spanning v ∈ [0.05,
    100] m/s, l ∈ [0.01, 2] m, σ ∈ [0.003, 1] m, with and without a king-pin damper: identical
    unstable counts (0, 2 and 4 occur)."""
    rng = np.random.default_rng(7)
    ddes = []
    for _ in range(150):
        p = {"v": float(np.exp(rng.uniform(np.log(0.05), np.log(100)))), "l": float(rng.uniform(0.01, 2.0)),
             "sigma": float(np.exp(rng.uniform(np.log(0.003), 0.0))), "k": float(rng.choice([0.0, 2.0]))}
        ddes.append(dl.from_dict(model.extras["linear_dde"](model.resolve({**REF, **p})), model.name))
    K = np.array([d.kernel for d in ddes])
    db = np.array([[d.delays[0][0]] for d in ddes])
    dt = np.array([[d.delays[0][1]] for d in ddes])
    cnt, _ = dl.count_unstable([d.m2 for d in ddes], [d.m1 for d in ddes], [d.m0 for d in ddes],
                               [d.tau for d in ddes], K, db, dt, m3=[d.m3 for d in ddes])
    cs = dde_roots.certified_spectra(ddes, 6)
    # the reference is the argument-principle count on the imaginary axis (available at every point,
    # also where the list of 6 roots is not certified complete: at v ~ 0.1 m/s, |λ|τ ~ 400)
    assert all(c.count_unstable is not None for c in cs)
    ref = np.array([c.count_unstable for c in cs])
    assert np.array_equal(cnt, ref)
    assert set(ref) >= {0, 2}


# -- boundaries: the reference point of the issue ---------------------------------------------------------

def test_crossings_in_v_at_the_reference_point(model):
    """a = 0.1, σ = 0.1, l = 0.3, c = 1e5, I_A = 1 over v ∈ [0.2, 30] (issue 20): twenty crossings,
    destabilising and stabilising in turn (ten lobes, stable above v ≈ 4.68, since l > a + σ).
    Independent checks: each crossing solves formula (D) directly (|D(iω)| <= 1e-9 of the scale
    c·K0), and between crossings the pseudospectral count (no Newton, no argument principle) is 2
    inside a lobe and 0 outside."""
    br = stability_boundaries(model, "v", 0.2, 30.0, REF, options={"n_grid": 3001})
    cr = br.crossings
    assert br.status == "ok" and len(cr) == 20
    assert [c.direction for c in cr] == ["destabilizing", "stabilizing"] * 10
    assert cr[-1].value == pytest.approx(4.682108993, rel=1e-8)      # regression of this run (Newton, 1e-13)
    for c in cr:
        vals = model.resolve({**REF, "v": c.value})
        l, a, s = REF["l"], REF["a"], REF["sigma"]
        K0 = 2 * a * (l * l + a * a / 3) + s * (l - a - s) * (l - a) + s * (l + a + s) * (l + a)
        D = model.extras["characteristic"](vals, 1j * c.extra["omega_per_second"])
        assert abs(D) <= 1e-9 * REF["c"] * K0
    edges = [0.2] + [c.value for c in cr] + [30.0]
    for i in range(len(edges) - 1):
        mid = 0.5 * (edges[i] + edges[i + 1])
        d, _, _ = _dde(model, v=mid)
        assert _ps_unstable(d) == (2 if i % 2 == 1 else 0), mid


def _takacs_eq31(lam, V, L, S):
    """Takács, Orosz & Stépán (2009), Eq. (31), the dimensionless characteristic function of the stretched-string
    tyre with contact memory, without tyre damping (ζ = 0, their Fig. 4(a)); time unit 2a/v, V = v/(2a ω_n),
    L = l/a, Σ = σ/a.  Transcribed from the public re-implementation of the paper's chart by D. Bachrathy (BME,
    the authors' department): bachrathyd/MDBM.jl, examples/ShimmyStability_4par_2eq.jl — the paper itself is
    not in reach here."""
    E = np.exp(-lam)
    den = L * L + 1 / 3 + S * (L * L + 1 + S)
    curly = (2 / lam ** 2) * ((L - 1) * lam + 2 - ((L + 1) * lam + 2) * E) + (L - 1 - S) * S + (L + 1 + S) * S * E
    return S * V * V * lam ** 3 + 2 * V * V * lam ** 2 + S * lam + 2 - (L - 1 - S) / den * curly


#: Takács et al. (2009), Table 1 (as in the re-implementation above): a [m], σ [m], lateral stiffness c [N/m²],
#: the rig's measured natural angular frequency ω_n [rad/s] (its tyre damping b = 140 N s/m² is not in this model)
TAKACS_TABLE1 = {"a": 0.04, "sigma": 0.072, "c": 53506.0, "omega_n": 15.29}


def test_takacs_2009_characteristic_function(model):
    """The published characteristic function: Takács et al. (2009) Eq. (31) at ζ = 0 is formula (D), derived
    here independently.  With ω_n² = c K0/I_A (their undamped natural frequency: their polynomial part
    Σ V² λ³ + 2V² λ² + Σ λ + 2 is 2V²(1 + sΛ)(Λ² + Ω0²) exactly when Ω0 = 1/V) and Λ = λ T, T = 2a/v:
    D_Takács(Λ) = 2V² D̃(Λ) = 2V² (σλ + v) D(λ) T² / (v I_A).  Checked (i) at 40 random (Λ, L, Σ, V) to 1e-11
    relative (rounding of two different groupings), and (ii) at Table 1's tyre (a = 0.04 m, Σ = 1.8, c = 53506
    N/m², ω_n = 15.29 rad/s; L = 3): every crossing our boundary finds over v ∈ [0.05, 1] m/s (V ∈ [0.04, 0.8], the
    range of their Fig. 4(a)) is a zero of their function, |D_Takács(iωT)| <= 1e-8 of its quasi-static value 2."""
    rng = np.random.default_rng(2009)
    D = model.extras["characteristic"]
    for _ in range(40):
        a, S, L, V = rng.uniform(0.02, 0.2), rng.uniform(0.2, 3.0), rng.uniform(-1.0, 6.0), rng.uniform(0.05, 3.0)
        c, I_A = 1e5, 1.0
        sig, l = S * a, L * a
        K0 = 2 * a ** 3 * (L * L + 1 / 3 + S * (L * L + 1 + S))
        v = 2 * a * math.sqrt(c * K0 / I_A) * V
        T = 2 * a / v
        Lam = complex(rng.uniform(-2, 3), rng.uniform(-30, 30))
        vals = {"a": a, "sigma": sig, "l": l, "c": c, "I_A": I_A, "v": v, "k": 0.0}
        ours = 2 * V * V * (sig * Lam / T + v) * D(vals, Lam / T) * T * T / (v * I_A)
        ref = _takacs_eq31(Lam, V, L, S)
        assert abs(ours - ref) <= 1e-11 * max(abs(ref), 1.0), (a, S, L, V, Lam)
    t = TAKACS_TABLE1
    a, L = t["a"], 3.0
    S = t["sigma"] / a
    K0 = 2 * a ** 3 * (L * L + 1 / 3 + S * (L * L + 1 + S))
    fixed = {"a": a, "sigma": t["sigma"], "c": t["c"], "l": L * a, "I_A": t["c"] * K0 / t["omega_n"] ** 2, "k": 0.0}
    br = stability_boundaries(model, "v", 0.05, 1.0, fixed, options={"n_grid": 801})
    assert br.status == "ok" and len(br.crossings) >= 4
    for cr in br.crossings:
        v = cr.value
        T = 2 * a / v
        got = _takacs_eq31(1j * cr.extra["omega_per_second"] * T, v / (2 * a * t["omega_n"]), L, S)
        assert abs(got) <= 1e-8 * 2, (v, got)


def test_crossings_in_l(model):
    """boundary --vary l at v = 3 m/s: Newton-refined crossings (residual of (D) <= 1e-9 relative),
    the line l = a + σ among them, and the pseudospectral count changing by 2 across each."""
    br = stability_boundaries(model, "l", 0.05, 1.0, {k: REF[k] for k in ("a", "sigma", "c", "I_A")} | {"v": 3.0})
    cr = br.crossings
    assert len(cr) >= 3 and any(abs(c.value - 0.2) < 1e-9 for c in cr)
    edges = [0.05] + [c.value for c in cr] + [1.0]
    counts = []
    for i in range(len(edges) - 1):
        d, _, _ = _dde(model, v=3.0, l=0.5 * (edges[i] + edges[i + 1]))
        counts.append(_ps_unstable(d))
    assert all(abs(counts[i + 1] - counts[i]) == 2 for i in range(len(cr)))
    for c in cr:
        vals = model.resolve({**REF, "v": 3.0, "l": c.value})
        D = model.extras["characteristic"](vals, 1j * c.extra["omega_per_second"])
        assert abs(D) <= 1e-9 * REF["c"] * 0.1


# -- charts -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("y", [("l", 0.05, 0.6, 5), ("sigma", 0.02, 0.3, 5)])
def test_charts_v_l_and_v_sigma(model, y):
    """stability_chart in (v, l) and (v, σ): the counts at every grid point equal the
    pseudospectral counts (independent), and every vertex of the D-subdivision curves solves (D)
    (|D(iω)| <= 1e-5 of c·a³ ~ 1e-13 of the terms c K0 ~ 1e3 N m, the curves being Newton-corrected
    points of the continuation to 1e-12)."""
    fixed = {k: REF[k] for k in ("a", "sigma", "l", "c", "I_A") if k != y[0]}
    # seed_grid 20 (default 60): the curve seeds cost one certified spectrum per point of that grid
    ch = stability_chart(model, x=("v", 1.0, 6.0, 6), y=y, params=fixed, options={"seed_grid": 20})
    assert ch.status == "ok" and "Stépán" in ch.method
    for i, yv in enumerate(ch.y_values):
        for j, xv in enumerate(ch.x_values):
            d, _, _ = _dde(model, **{"v": xv, y[0]: yv})
            assert ch.unstable_count[i, j] == _ps_unstable(d), (xv, yv)
    assert ch.curves
    for cu in ch.curves:
        for k in range(0, len(cu["x"]), max(1, len(cu["x"]) // 5)):
            vals = model.resolve({**REF, "v": cu["x"][k], y[0]: cu["y"][k]})
            T = 2 * vals["a"] / vals["v"]
            D = model.extras["characteristic"](vals, 1j * cu["omega"][k] / T)
            assert abs(D) <= 1e-5 * REF["c"] * REF["a"] ** 3


# -- declaration and CLI -------------------------------------------------------------------------------------

def test_parameters_by_name_and_errors(model):
    assert list(model.parameters) == ["a", "sigma", "l", "c", "I_A", "v", "k"]
    assert model.kind == "dde"
    with pytest.raises(ParameterError, match=r"parameter 'sigma' = -1 is outside \(0, 10\] \(model string-tyre\)"):
        model.resolve({"sigma": -1})


def test_cli_models_stability_boundary_chart(tmp_path, capsys):
    from shimmy_fmu.cli import main

    assert main(["models"]) == 0
    assert "string-tyre" in capsys.readouterr().out
    assert main(["stability", "string-tyre", "-p", "v=3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["unstable_count"] == 2
    # the lobes narrow towards low speed: the default 201-point grid over [0.5, 30] (step 0.15 m/s)
    # misses the narrowest lobe (0.540-0.617); 1501 points (step 0.02) resolve all 8 crossings above
    # 0.5 m/s of test_crossings_in_v_at_the_reference_point
    assert main(["boundary", "string-tyre", "--vary", "v", "--range", "0.5:30", "--n-grid", "1501", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["crossings"]) == 8
    f = tmp_path / "c.json"
    assert main(["chart", "string-tyre", "--x", "v=0.5:6:4", "--y", "sigma=0.02:0.3:3", "--out", str(f)]) == 0
    assert json.loads(f.read_text())["unstable_count"]
