"""The (V, L) stability chart of the delay tyre (Stépán 1998, Figure 5 and 6), codim-2 points.

Known answers and independent methods used here:
* L = 1 is a boundary: k(1) = 0, D = V²λ² + 1, roots ±i/V (ω/α = 1) for every V.
* Eqs. (19)–(20): as L → ∞ the linear part becomes x'' + c0 x = c1∫x with c0 = c1 = 1/V², whose
  critical values are c0 = 4j²π², i.e. the lobes' asymptotes V = 1/(2jπ).
* Counting (Stépán's formula) and the spectrum (pseudospectral + Newton) are two methods;
  they must agree at every point of a grid.
* The paper's point P: V = 0.1319 (4 digits), frequencies "somewhat more than α" and "about the
  half of it" (Sec. 5, text after Eq. 18).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis.dde import backend as dde
from shimmy_fmu.analysis.dde import linear as dl
from shimmy_fmu.equations import get_model

from known_answers import tyre_D, tyre_linear_dde


@pytest.fixture(scope="module")
def model():
    return get_model("delay-tyre")


@pytest.fixture(scope="module")
def fig5(model):
    return dde.stability_chart(model, ("V", 0.02, 1.0, 40), ("L", 0.0, 10.0, 40))


def n_unstable(V, L, kappa=0.0):
    return int(np.sum(dl.spectrum(tyre_linear_dde(V, L, kappa), n_roots=6).roots.real > 1e-10))


def test_chart_uses_verified_closed_form(fig5):
    """The fast path is taken only after the model's coefficients matched the closed form."""
    assert fig5.extra["coefficients"].startswith("closed form")
    assert fig5.unstable_count.shape == (40, 40)


def test_L1_border(fig5):
    """L = 1 is a boundary with ω/α = 1 along it (k(1) = 0 ⇒ D = V²λ² + 1); the spectrum just
    below and above L = 1 differs by one pair where the L = 1 line borders the stable region."""
    line = [c for c in fig5.curves if c["lobe"] == 0]
    assert len(line) == 1
    assert np.allclose(line[0]["y"], 1.0) and np.allclose(line[0]["omega_over_alpha"], 1.0)
    V = 0.5
    assert abs(n_unstable(V, 1 - 1e-3) - n_unstable(V, 1 + 1e-3)) == 2


@pytest.mark.parametrize("j", [1, 2, 3])
def test_asymptotes_eq19_20(model, j):
    """Eqs. (19)–(20): boundaries tend to V = 1/(2jπ) as L → ∞.  The crossings in V (Newton on
    D(iω; V) = 0 from a counting grid) within ±3 % of 1/(2jπ) approach it from both sides (the
    legs of lobes j and j+1), with ω → 2jπ; the deviation decays like L^(−1/2) here (measured:
    a factor √10 ≈ 3.2 per decade of L, we ask > 2.5) and is below 1 % at L = 1e4."""
    target = 1 / (2 * j * math.pi)
    devs = []
    for L in (1e3, 1e4):
        b = dde.stability_boundaries(model, "V", 0.97 * target, 1.03 * target, {"L": L}, options={"n_grid": 121})
        assert len(b.crossings) == 2
        below, above = sorted(c.value for c in b.crossings)
        assert below < target < above
        for c in b.crossings:
            assert abs(c.omega - 2 * j * math.pi) < 0.02 * 2 * j * math.pi
        devs.append(max(abs(below - target), abs(above - target)) / target)
    assert devs[1] < 1e-2
    assert devs[0] / devs[1] > 2.5


def test_lobes_present(fig5):
    """Every lobe j with 1/(2jπ) >= 0.02 (j = 1..7) has boundary points in the window, and every
    curve point satisfies D(iω) = 0 (independent closed-form D from the paper) to 1e-9."""
    lobes = {c["lobe"] for c in fig5.curves}
    assert set(range(0, 8)) <= lobes
    for c in fig5.curves[1:]:
        V, L, w = (np.asarray(c[k]) for k in ("x", "y", "omega"))
        assert np.max(np.abs(tyre_D(1j * w, V, L))) < 1e-9
        assert np.allclose(c["omega_over_alpha"], w * V)


def test_counting_equals_spectrum_on_grid(model):
    """Stépán's counting formula and the spectrum agree at every point of a 9 × 9 grid over
    the Figure-5 window (exact integers; the grid avoids the lines L = 1 exactly)."""
    x, y = ("V", 0.025, 0.95, 9), ("L", 0.05, 9.95, 9)
    a = dde.stability_chart(model, x, y, method="counting", options={"curves": False})
    b = dde.stability_chart(model, x, y, method="spectrum", options={"curves": False})
    assert np.array_equal(a.unstable_count, b.unstable_count)
    assert a.unstable_count.max() >= 2


def test_counting_equals_spectrum_random_damped():
    """The same agreement at random (V, L, κ) points, κ up to 0.2 (m1 > 0 enters only S)."""
    rng = np.random.default_rng(7)
    V = rng.uniform(0.02, 1, 40)
    L = rng.uniform(0, 10, 40)
    kap = rng.uniform(0, 0.2, 40)
    co = dde._tyre_closed_form(V, L, 0.0)
    m0 = 1 + kap * V * 2 * L / (L * L + 1 / 3)
    counts, _ = dl.count_unstable(co[0], kap * V, m0, co[3], co[4])
    spec = [n_unstable(v, l_, k_) for v, l_, k_ in zip(V, L, kap)]
    assert list(counts) == spec


def test_crossing_a_curve_changes_count_by_two(fig5):
    """Spectrum vs D-subdivision: stepping off a boundary point of lobe 2 along its normal
    changes the spectrum's unstable count by exactly 2 (one pair crosses)."""
    c = next(c for c in fig5.curves if c["lobe"] == 2 and len(c["x"]) > 20)
    i = len(c["x"]) // 2
    V, L = c["x"][i], c["y"][i]
    tV, tL = c["x"][i + 1] - c["x"][i - 1], c["y"][i + 1] - c["y"][i - 1]
    nV, nL = -tL / 10, tV / 0.98 * 1.0
    norm = math.hypot(nV / 0.98, nL / 10)
    eps = 2e-3
    a = n_unstable(V + eps * nV / norm, L + eps * nL / norm)
    b = n_unstable(V - eps * nV / norm, L - eps * nL / norm)
    assert abs(a - b) == 2


def test_double_hopf_point_P(model):
    """The paper's P (Sec. 5): V = 0.1319 (4 digits given: tolerance 5e-5), one frequency
    "somewhat more than α" (1 < ω/α < 1.2) and one "at about the half of it" (0.45..0.55).
    Each codim-2 point solves D(iω1) = D(iω2) = 0 (independent closed form) to 1e-12."""
    pts = dde.codim2_points(model, ("V", 0.02, 1.0), ("L", 0.0, 10.0))
    P = min(pts, key=lambda p: abs(p.values["V"] - 0.1319))
    assert abs(P.values["V"] - 0.1319) < 5e-5
    r1, r2 = P.extra["omega1_over_alpha"], P.extra["omega2_over_alpha"]
    assert 0.45 < r1 < 0.55 and 1.0 < r2 < 1.2
    assert 0 < P.values["L"] < 1           # the lost L of Eq. (18): below the L = 1 border
    for p in pts:
        for w in (p.omega1, p.omega2):
            V, L = p.values["V"], p.values["L"]
            assert abs(tyre_D(1j * w, V, L)) < 1e-12
        assert p.kind == "double-hopf" and p.omega1 < p.omega2
    assert len(pts) >= 10   # lobe 1 crosses lobes 2..7 twice each inside the window


def _n_curves(model, kappa, vlo):
    ch = dde.stability_chart(model, ("V", vlo, 1.0, 4), ("L", 0.0, 10.0, 4), {"kappa": kappa},
                             options={"n_L": 300, "d_omega": 0.05})
    return ch


def test_damping_leaves_finitely_many_lobes(model):
    """Figure 6: with tread damping only finitely many lobes survive, fewer as κ grows.
    Boundary curves crossing the window: non-increasing in κ ∈ {0, 0.02, 0.05, 0.1}; for κ > 0
    lowering the window's V from 0.02 to 0.01 adds none (finite), while for κ = 0 it adds the
    lobes 1/(2jπ) in [0.01, 0.02) (j = 8..15).  Curve points solve D(iω) = 0 with damping to 1e-9."""
    counts = {}
    for kap in (0.0, 0.02, 0.05, 0.1):
        ch = _n_curves(model, kap, 0.02)
        counts[kap] = len(ch.curves)
        for c in ch.curves:
            V, L, w = (np.asarray(c[k]) for k in ("x", "y", "omega"))
            for q in range(0, len(V), max(1, len(V) // 10)):
                assert abs(tyre_D(1j * w[q], V[q], L[q], kap)) < 1e-9
    seq = [counts[k] for k in (0.0, 0.02, 0.05, 0.1)]
    assert all(a >= b for a, b in zip(seq, seq[1:])) and seq[0] > seq[-1] >= 1
    assert len(_n_curves(model, 0.05, 0.01).curves) == counts[0.05]
    assert len(_n_curves(model, 0.0, 0.01).curves) > counts[0.0] + 8


def test_general_tracer_matches_explicit(model):
    """Two formulations of one boundary: the general pseudo-arclength tracer (through the model's
    coefficients, for any parameter pair) reproduces lobe 2 of the explicit D-subdivision:
    each traced (V, L, ω) has L = L(ω) and V = V(ω) of the explicit formulas to 1e-8."""
    ch = dde.stability_chart(model, ("V", 0.11, 0.135, 6), ("L", 0.5, 4.0, 6),
                             options={"curve_method": "trace", "seed_grid": 12})
    assert ch.extra["curve_method"].startswith("pseudo-arclength")
    assert ch.curves
    assert any(np.allclose(c["y"], 1.0) for c in ch.curves)         # the L = 1 border ...
    for c in ch.curves:
        V, L, w = (np.asarray(c[k]) for k in ("x", "y", "omega"))
        if np.allclose(L, 1.0, atol=1e-9):
            assert np.allclose(w * V, 1.0, atol=1e-9)                # ... with ω = 1/V
            continue
        Lw = 1 + 2 * (w * np.cos(w) - np.sin(w)) / (w * (1 - np.cos(w)))
        k = (Lw - 1) / (Lw * Lw + 1 / 3)
        ReF = (Lw + 1) * np.sin(w) / w - 2 * (1 - np.cos(w)) / w ** 2
        Vw = np.sqrt((1 - k * ReF) / w ** 2)
        assert np.max(np.abs(Lw - L)) < 1e-8 * np.max(L)
        assert np.max(np.abs(Vw - V)) < 1e-8


def test_criticality_along_curves_option(model):
    """Plumbing for the lead's plot: with options criticality=n every curve gets one label per
    vertex, from the DDE Hopf normal form (H5b's dde_hopf); the L = 1 border, where the memory
    torque vanishes (conservative oscillator, l1 = 0), is labelled "degenerate"."""
    ch = dde.stability_chart(model, ("V", 0.12, 0.3, 3), ("L", 0.0, 3.0, 3), options={"criticality": 3})
    allowed = {"subcritical", "supercritical", "degenerate"}
    for c in ch.curves:
        assert len(c["criticality"]) == len(c["x"]) and set(c["criticality"]) <= allowed
    border = [c for c in ch.curves if c["lobe"] == 0]
    assert border and set(border[0]["criticality"]) == {"degenerate"}


def _without_chart_extras(model):
    """The same declaration without its optional closed forms (extras['dde_chart'])."""
    import copy

    m = copy.copy(model)
    m.extras = {k: v for k, v in model.extras.items() if k != "dde_chart"}
    return m


@pytest.mark.parametrize("kappa", [0.0, 0.05])
def test_chart_same_with_and_without_closed_form_extras(model, kappa):
    """The generic backend uses the declaration's optional closed forms (extras['dde_chart']) when
    present; without them (the model's linear_dde at every grid point, boundaries traced by
    continuation) the chart is the same: identical unstable counts on the grid, and every traced
    boundary point lies on the closed-form boundary (|D(iω)| of the paper's D <= 1e-9 at the
    traced (V, L, ω), i.e. on a curve of the explicit D-subdivision)."""
    from known_answers import tyre_D

    bare = _without_chart_extras(model)
    x, y = ("V", 0.1, 0.3, 12), ("L", 0.5, 4.0, 12)
    opts = {"seed_grid": 40, "n_L": 200}      # 40: the thin lobe-2 sliver V in [0.129, 0.133] needs a seed column
    with_cf = dde.stability_chart(model, x, y, {"kappa": kappa}, options=opts)
    without = dde.stability_chart(bare, x, y, {"kappa": kappa}, options=opts)
    assert with_cf.extra["coefficients"].startswith("closed form")
    assert without.extra["coefficients"].startswith("model.extras['linear_dde']")
    assert without.extra["curve_method"].startswith("pseudo-arclength")
    assert np.array_equal(with_cf.unstable_count, without.unstable_count)
    assert with_cf.curves and without.curves
    for c in without.curves:
        V, L, w = (np.asarray(c[k]) for k in ("x", "y", "omega"))
        assert np.max(np.abs(tyre_D(1j * w, V, L, kappa))) < 1e-9
    # and the same boundaries: every closed-form curve vertex lies within 0.005 (window-scaled) of
    # a traced polyline (densified 16 times; the tracer's steps are <= 0.03 of the window, so a
    # chord is within ~0.03²·curvature of the curve), except within one step (0.03) of the
    # window's edges, where a traced piece may stop short
    lo, span = np.array([0.1, 0.5]), np.array([0.2, 3.5])
    f = np.linspace(0, 1, 16, endpoint=False)
    P = []
    for c in without.curves:
        q = (np.c_[c["x"], c["y"]] - lo) / span
        P.append(np.vstack([(q[:-1, None, :] + f[None, :, None] * np.diff(q, axis=0)[:, None, :]).reshape(-1, 2),
                            q[-1:]]))
    P = np.vstack(P)
    for c in with_cf.curves:
        Q = (np.c_[c["x"], c["y"]] - lo) / span
        Q = Q[np.all((Q > 0.03) & (Q < 0.97), axis=1)]
        if not len(Q):
            continue
        d = np.min(np.hypot(Q[:, None, 0] - P[None, :, 0], Q[:, None, 1] - P[None, :, 1]), axis=1)
        assert np.max(d) < 0.005
    # the count path itself, through the declaration without extras: equal counts too
    sp = dde.stability_chart(bare, ("V", 0.1, 0.3, 5), ("L", 0.5, 4.0, 5), {"kappa": kappa}, method="spectrum",
                             options={"curves": False})
    assert np.array_equal(sp.unstable_count, dde.stability_chart(model, ("V", 0.1, 0.3, 5), ("L", 0.5, 4.0, 5),
                                                                 {"kappa": kappa},
                                                                 options={"curves": False}).unstable_count)


def test_chart_criticality_fast_path_equals_the_full_normal_form():
    """The chart's criticality along its boundary curves (issue 22: evaluated at the already refined
    curve points by the Hopf branch's l1 formula, :class:`~shimmy_fmu.analysis.branch.LyapunovEvaluator`)
    equals, vertex for vertex, the classification by the full DDE normal form
    (:func:`shimmy_fmu.analysis.dde.hopf.criticality_along`: relocate the point, then l1) — an
    independent second method; the signs of l1 must agree exactly (both subcritical and
    supercritical pieces occur in this window, so the comparison can fail)."""
    import copy

    m = get_model("delay-tyre")
    ch = dde.stability_chart(m, ("V", 0.05, 1.0, 40), ("L", 0.5, 6.0, 40), options={"criticality": 3})
    fast = [list(c["criticality"]) for c in ch.curves]
    slow_model = copy.copy(m)
    slow_model.extras = {k: v for k, v in m.extras.items() if k != "nonlinear_dde_parametric"}
    curves = [{k: v for k, v in c.items() if k != "criticality"} for c in ch.curves]
    dde._add_criticality(slow_model, {}, "V", "L", curves, 3)
    assert fast == [c["criticality"] for c in curves]
    flat = {s for c in fast for s in c}
    assert {"subcritical", "supercritical"} <= flat
