"""Hopf-branch continuation in two parameters (shimmy_fmu.analysis.branch).

Oracles: the delay tyre's D-subdivision in closed form (issue 12; the derivation is in
tests/known_answers.py and shimmy_fmu/analysis/dde.py): on Im D(iω) = 0 with κ = 0,

    L(ω) = 1 + 2(ω cos ω − sin ω)/(ω(1 − cos ω)),
    V(ω)² = (1 − k(L) Re F)/ω²,  Re F = (L + 1) sin ω/ω − 2(1 − cos ω)/ω²,  k = (L − 1)/(L² + 1/3),

and as L → ∞ the lobes tend to V = 1/(2jπ), ω = 2jπ (Eqs. 19–20); the point-wise Hopf normal form
(an independent code path: Newton per point plus dde_hopf.first_lyapunov on the discretised
functional) for l1; the chart's double-Hopf point P found from curve intersections
(codim2_points) for the double-Hopf detection; the rigid wheel's Eq. (3) l_cr = R√(3m_w/(2m_c))
(v-independent) and the creep tyre's damped Routh–Hurwitz margin A v² + B v + C (its module
docstring, Eq. 10 with κ > 0) for the ODE models.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shimmy_fmu.analysis import codim2_points, hopf_normal_form
from shimmy_fmu.analysis.branch import dde_lyapunov, hopf_branch
from shimmy_fmu.analysis.dde.hopf import first_lyapunov
from shimmy_fmu.equations import ModelBuilder, get_model

from known_answers import rigid_wheel_l_cr, tyre_k


def _L_of(w):
    return 1 + 2 * (w * np.cos(w) - np.sin(w)) / (w * (1 - np.cos(w)))


def _V_of(w, L):
    reF = (L + 1) * np.sin(w) / w - 2 * (1 - np.cos(w)) / w ** 2
    return np.sqrt((1 - tyre_k(L) * reF) / w ** 2)


@pytest.fixture(scope="module")
def lobe1():
    return hopf_branch("delay-tyre", {"V": 0.2185, "L": 2.0}, "L", 10.0)


def test_first_lobe_follows_the_d_subdivision(lobe1):
    """Every point of the first lobe, L = 2 … 10, lies on the closed-form curve: L(ω) to 1e-9 and V(ω)
    to 1e-11 (the corrector's 1e-12 tolerance, amplified by dL/dω ≈ 10); ends exactly at L = 10;
    ω in (0, 2π) all along."""
    b = lobe1
    assert b.status == "ok" and len(b.points) >= 10
    L, V, w = b.column("L"), b.column("V"), b.column("omega")
    assert L[0] == pytest.approx(2.0, abs=1e-12) and L[-1] == 10.0
    assert np.all((w > 0) & (w < 2 * math.pi))
    assert np.max(np.abs(_L_of(w) - L)) < 1e-9
    assert np.max(np.abs(_V_of(w, L) - V)) < 1e-11
    assert all(p["criticality"] == "subcritical" for p in b.points)


def test_first_lobe_asymptote(lobe1):
    """The branch's limit as L → ∞ is V = 1/(2π), ω = 2π (Eq. 20, j = 1); computed at L = 1e13, where
    the offset is O(L^{-1/2}): 1e-7 tolerance."""
    asy = [s for s in lobe1.special_points if s["kind"] == "asymptote"]
    assert len(asy) == 1
    assert asy[0]["V"] == pytest.approx(1 / (2 * math.pi), abs=1e-7)
    assert asy[0]["omega"] == pytest.approx(2 * math.pi, abs=1e-5)


def test_l1_along_the_branch_equals_the_pointwise_normal_form(lobe1):
    """l1 at five points of the branch against hopf_normal_form at that L (a separate Newton for the
    Hopf point and the slow discretised-functional formula): 1e-9 (both converge to 1e-12 in the
    Hopf point; l1 is smooth in it)."""
    pts = lobe1.points
    for p in [pts[0], pts[len(pts) // 4], pts[len(pts) // 2], pts[3 * len(pts) // 4], pts[-1]]:
        h = hopf_normal_form("delay-tyre", "V", p["V"], {"L": p["L"]}, options={"omega_guess": None})
        assert h.value == pytest.approx(p["V"], abs=1e-10)
        assert p["l1"] == pytest.approx(h.l1, abs=1e-9)


@pytest.mark.parametrize("model", ["delay-tyre", "delay-tyre-eq17"])
def test_fast_lyapunov_equals_first_lyapunov(model):
    """The structure-exploiting l1 (chain rule through f and g) equals the discretised-functional one
    of dde_hopf.first_lyapunov (same nodes) to rounding, 1e-12, at a damped point off the chart
    (κ = 0.05, so the sin ψ damping term counts)."""
    m = get_model(model)
    h = hopf_normal_form(m, "V", 0.2, {"L": 2.5, "kappa": 0.05})
    sysd = m.extras["nonlinear_dde"](m.resolve({"L": 2.5, "kappa": 0.05, "V": h.value}))
    ref = first_lyapunov(sysd, h.omega)
    got = dde_lyapunov(sysd, h.omega)
    assert got["l1"] == pytest.approx(ref.l1, abs=1e-12)
    assert abs(got["c1"] - ref.c1) < 1e-11


def test_double_hopf_point_P_is_detected():
    """Along the lobe through P (ω ≈ 3.81 per T) the branch finds the crossing with the other lobe at the
    chart's double-Hopf point P (codim2_points, curve intersections + its own Newton): V, L to 1e-9,
    the two frequencies ω/α ≈ 0.503 and 1.084 (the paper: about α/2 and somewhat above α)."""
    b = hopf_branch("delay-tyre", {"V": 0.1319, "L": 0.28, "omega": 3.81}, "L", 0.34)
    dh = [s for s in b.special_points if s["kind"] == "double_hopf"]
    assert len(dh) == 1
    pts = codim2_points("delay-tyre", ("V", 0.02, 0.4), ("L", 0.2, 10.0))
    P = min(pts, key=lambda p: abs(p.values["V"] - 0.1319))
    assert dh[0]["V"] == pytest.approx(P.values["V"], abs=1e-9)
    assert dh[0]["L"] == pytest.approx(P.values["L"], abs=1e-9)
    assert sorted([dh[0]["omega"], dh[0]["omega2"]]) == pytest.approx(sorted([P.omega1, P.omega2]), abs=1e-8)
    assert round(dh[0]["omega_over_alpha"], 3) == 0.503 and round(dh[0]["omega_over_alpha_2"], 3) == 1.084


def test_fold_of_the_first_lobe_below_L2():
    """Going down from L = 2 the first lobe turns in V (dV/ds = 0) before L = 1: at the fold the closed
    form has dV/dω = 0 along (L(ω), V(ω)), located here independently by a fine grid plus bisection
    on the closed-form derivative (1e-7)."""
    b = hopf_branch("delay-tyre", {"V": 0.2185, "L": 2.0}, "L", 1.02)
    folds = [s for s in b.special_points if s["kind"] == "fold" and s["parameter"] == "V"]
    assert len(folds) == 1

    def dV(w, h=1e-6):
        return (_V_of(w + h, _L_of(w + h)) - _V_of(w - h, _L_of(w - h))) / (2 * h)
    ws = np.linspace(4.45, 4.9, 3001)     # the lobe between L = 1.02 (ω ≈ 4.51) and L = 2 (ω ≈ 4.91)
    i = int(np.where(np.diff(np.sign(dV(ws))))[0][0])
    a, c = ws[i], ws[i + 1]
    for _ in range(60):
        mid = 0.5 * (a + c)
        a, c = (mid, c) if np.sign(dV(mid)) == np.sign(dV(a)) else (a, mid)
    assert folds[0]["omega"] == pytest.approx(0.5 * (a + c), abs=1e-6)
    assert folds[0]["V"] == pytest.approx(_V_of(a, _L_of(a)), abs=1e-9)


def test_eq17_branch_is_supercritical_where_the_exact_is_subcritical():
    """Same linear part, same branch (V, ω at equal L to 1e-12); l1 < 0 on Eq. (17) all along L = 2 … 3,
    with DDE-BIFTOOL's l1 = −0.766 (three digits) at L = 3."""
    b17 = hopf_branch("delay-tyre-eq17", {"V": 0.2185, "L": 2.0}, "L", 3.0)
    assert b17.model == "delay-tyre-eq17" and "Eq. (17)" in b17.description
    assert all(p["criticality"] == "supercritical" for p in b17.points)
    assert abs(b17.points[-1]["l1"] + 0.766) < 5e-4
    bx = hopf_branch("delay-tyre", {"V": 0.2185, "L": 2.0}, "L", 3.0)
    assert bx.points[-1]["V"] == pytest.approx(b17.points[-1]["V"], abs=1e-12)


def test_rigid_wheel_branch_is_eq3():
    """Rigid wheel, undamped: the Hopf curve in (v, l) is l = l_cr = R√(3m_w/(2m_c)) for every v
    (Eq. 3), 1e-10; l1 at the ends equals the point-wise ODE normal form (1e-8)."""
    b = hopf_branch("rigid-wheel", {"l": 0.16, "v": 1.0}, "v", 3.0)
    assert b.status == "ok"
    lcr = rigid_wheel_l_cr(0.1, 3.0, 2.0)
    assert np.max(np.abs(b.column("l") - lcr)) < 1e-10
    for p in (b.points[0], b.points[-1]):
        h = hopf_normal_form("rigid-wheel", "l", p["l"], {"v": p["v"]})
        assert p["l1"] == pytest.approx(h.l1, rel=1e-8)
        assert p["omega"] == pytest.approx(h.omega, rel=1e-10)


def _creep_margin(vals):
    """a2 a1 − a3 a0 of the creep tyre's characteristic polynomial (module docstring, Eq. 10 with κ)."""
    m = get_model("creep-tyre")
    J = m.jacobian_function()
    A = np.array(J(m.x_vector(), m.u_vector(), m.p_vector(vals)))
    c = np.poly(A)          # λ³ + c1 λ² + c2 λ + c3 (monic: a3 = 1)
    return (c[1] * c[2] - c[3]) / (abs(c[1] * c[2]) + abs(c[3]))    # relative to its terms


def _creep_closed_form(l, v, kappa=800.0, I_A=0.2, a=0.05, sigma=0.15, c=3.75e5):
    """The creep tyre's characteristic polynomial a3 λ³ + a2 λ² + a1 λ + a0 and the margin's v-quadratic
    A v² + B v + C, by hand from the module docstring of equations/creep_tyre.py (Eq. 10 with κ, the
    declaration's defaults): k_F = 2c(a+σ)²/σ, k_M = (2ca/σ)(σ(a+σ) + a²/3), K = l k_F + k_M,
    D_ψ = 2κa²(l + a/3), D_q = 2κa l."""
    kF = 2 * c * (a + sigma) ** 2 / sigma
    kM = (2 * c * a / sigma) * (sigma * (a + sigma) + a * a / 3)
    K, Dp, Dq = l * kF + kM, 2 * kappa * a * a * (l + a / 3), 2 * kappa * a * l
    poly = (I_A, I_A * v / sigma + Dp + Dq * (l - a), Dp * v / sigma + K * (l - a) + Dq * v, K * v)
    A = (I_A / sigma) * (Dp / sigma + Dq)
    B = I_A * K * ((l - a) / sigma - 1) + (Dp + Dq * (l - a)) * (Dp / sigma + Dq)
    C = (Dp + Dq * (l - a)) * K * (l - a)
    return poly, (A, B, C)


def test_creep_tyre_damped_branch_and_its_fold():
    """Creep tyre with κ = 800 N s/m²: the Hopf curve in (v, l) is the zero set of the Routh–Hurwitz
    margin, unstable between the two speed roots v1 < v2 at fixed l (module docstring).  Every branch
    point has margin 0 (relative to its two terms, 1e-10: the polynomial's coefficients from
    eigenvalues carry ~1e-14 relative rounding, the branch 1e-12) and the branch from v1 at l = 0.15 turns in l (a fold) at the
    nose, where v1 = v2: there the margin's v-derivative vanishes too (checked to 1e-5 relative).

    Against the hand-derived closed form (:func:`_creep_closed_form`): every point has a2 a1 = a3 a0
    (1e-10 relative to the terms) and ω² = a1/a3 (1e-10 relative); the fold is where the v-quadratic
    has a double root, B(l)² = 4A(l)C(l) (brentq in l), at v = −B/(2A).  Tolerances: l is stationary at
    the fold, so its error is second order in the locator's arclength error: 1e-12 relative; v is first
    order in it and the tangents carry the central-difference parameter derivatives (~1e-10): 1e-8
    relative."""
    m = get_model("creep-tyre")
    over = {"kappa": 800.0}
    # v1 at l = 0.15 from the closed form, via the margin's sign change
    vs = np.geomspace(0.05, 200.0, 400)
    marg = np.array([_creep_margin(m.resolve({**over, "l": 0.15, "v": v})) for v in vs])
    v1 = vs[int(np.where(np.diff(np.sign(marg)))[0][0])]
    b = hopf_branch("creep-tyre", {"v": v1, "l": 0.15}, "v", 150.0, over)
    for p in b.points:
        vals = m.resolve({**over, "l": p["l"], "v": p["v"]})
        assert abs(_creep_margin(vals)) < 1e-10
        (a3, a2, a1, a0), _ = _creep_closed_form(p["l"], p["v"])
        assert abs(a2 * a1 - a3 * a0) < 1e-10 * (abs(a2 * a1) + abs(a3 * a0))
        assert p["omega"] == pytest.approx(math.sqrt(a1 / a3), rel=1e-10)
    folds = [s for s in b.special_points if s["kind"] == "fold" and s["parameter"] == "l"]
    assert len(folds) == 1
    from scipy.optimize import brentq

    def disc(l):
        A, B, C = _creep_closed_form(l, 1.0)[1]
        return B * B - 4 * A * C
    ls = np.linspace(0.06, 0.2, 281)
    dv = np.array([disc(x) for x in ls])
    i = np.nonzero(np.sign(dv[:-1]) != np.sign(dv[1:]))[0]
    assert len(i) == 1
    l_fold = brentq(disc, ls[i[0]], ls[i[0] + 1], xtol=1e-16)
    A, B, _ = _creep_closed_form(l_fold, 1.0)[1]
    assert folds[0]["l"] == pytest.approx(l_fold, rel=1e-12)
    assert folds[0]["v"] == pytest.approx(-B / (2 * A), rel=1e-8)
    vals = m.resolve({**over, "l": folds[0]["l"], "v": folds[0]["v"]})
    h = 1e-4 * vals["v"]
    d = (_creep_margin({**vals, "v": vals["v"] + h}) - _creep_margin({**vals, "v": vals["v"] - h})) / (2 * h)
    d_ref = abs(_creep_margin({**vals, "v": 2 * vals["v"]}) - _creep_margin(vals)) / vals["v"]
    assert abs(d) < 1e-5 * d_ref


def test_cli_branch_json(capsys):
    """The contract: `shimmy-fmu branch MODEL --hopf --from V=..,L=.. --vary L --to Z --json` gives points
    with the parameter names as keys, omega, l1, criticality; special_points with kind; model."""
    from shimmy_fmu.cli import main

    assert main(["branch", "delay-tyre", "--hopf", "--from", "V=0.2185,L=2", "--vary", "L", "--to", "3",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "delay-tyre"
    assert {"V", "L", "omega", "l1", "criticality"} <= set(d["points"][0])
    assert d["points"][-1]["L"] == 3.0
    assert all("kind" in s for s in d["special_points"])


def test_cli_branch_json_ode_model(capsys):
    """The same verb for an ODE model: the damped rigid wheel's branch by the CLI (-p d_psi=0.05), every
    point on the Routh–Hurwitz curve m_c l² v/6 + d_psi l − m_w R² v/4 = 0 (equations/rigid_wheel.py,
    as the Python test above, 1e-10 relative to the terms), ending at v = 5."""
    from shimmy_fmu.cli import main

    assert main(["branch", "rigid-wheel", "--hopf", "--from", "l=0.09,v=1", "--vary", "v", "--to", "5",
                 "-p", "d_psi=0.05", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "rigid-wheel" and d["status"] == "ok"
    assert d["points"][-1]["v"] == 5.0
    for p in d["points"]:
        assert {"l", "v", "omega", "l1", "criticality"} <= set(p)
        terms = (2.0 * p["l"] ** 2 * p["v"] / 6, 0.05 * p["l"], 3.0 * 0.01 * p["v"] / 4)
        assert abs(terms[0] + terms[1] - terms[2]) < 1e-10 * sum(terms)


@pytest.mark.parametrize("argv, words", [
    (["branch", "delay-tyre", "--hopf", "--from", "V=0.2", "--vary", "L", "--to", "3"], "--from"),
    (["branch", "delay-tyre", "--hopf", "--from", "V=0.2,L=2", "--vary", "kappa", "--to", "3"], "kappa"),
    (["branch", "delay-tyre", "--from", "V=0.2,L=2", "--vary", "L", "--to", "3"], "--hopf"),
    (["branch", "delay-tyre", "--hopf", "--from", "V=0.2,L=2", "--vary", "L", "--to", "-3"], "L"),
])
def test_cli_branch_bad_input(capsys, argv, words):
    """Bad input: exit status 2, one line naming the thing."""
    from shimmy_fmu.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("shimmy-fmu: error:") and "\n" not in err and words in err


def test_rigid_wheel_damped_branch_is_the_routh_hurwitz_curve():
    """Rigid wheel with torsional damping d_psi = 0.05 N m s/rad (d_p = 0): the Hopf curve in (v, l) is
    m_c l² v/6 + d_psi l − m_w R² v/4 = 0 (the Routh–Hurwitz closed form in equations/rigid_wheel.py,
    also used by tests/test_examples.py); every point within 1e-10 relative to the terms."""
    b = hopf_branch("rigid-wheel", {"l": 0.09, "v": 1.0}, "v", 5.0, {"d_psi": 0.05})
    assert b.status == "ok" and b.points[-1]["v"] == 5.0
    for p in b.points:
        l, v = p["l"], p["v"]
        terms = (2.0 * l * l * v / 6, 0.05 * l, 3.0 * 0.01 * v / 4)
        assert abs(terms[0] + terms[1] - terms[2]) < 1e-10 * sum(terms)
        # and the frequency on the boundary, omega² = s l²/J (d_p = 0; same docstring), J = m_c l²/3 + m_w R²/4
        assert p["omega"] == pytest.approx(math.sqrt(2000.0 * l * l / (2.0 * l * l / 3 + 3.0 * 0.01 / 4)), rel=1e-10)


# ----------------------------------------------------------------------------------------------
# generalised Hopf (Bautin) point with a closed-form location
# ----------------------------------------------------------------------------------------------
def bautin_family():
    """x' = s x − ω y + x² + x y + β x³,  y' = ω x + s y + y²,  s = μ − β²,  ω = 2 + β (test model)."""
    B = ModelBuilder("bautin-test", "planar Hopf family whose l1 changes sign (test model)")
    mu = B.parameter("mu", unit="1", default=0.0, description="trace parameter")
    beta = B.parameter("beta", unit="1", default=0.0, min=-1.5, max=1.5, description="cubic coefficient")
    x = B.state("x", unit="1", description="x")
    y = B.state("y", unit="1", description="y")
    s, w = mu - beta**2, 2 + beta
    B.mode("default", {x: s * x - w * y + x**2 + x * y + beta * x**3, y: w * x + s * y + y**2})
    return B.build()


def _l1_closed(beta):
    w = 2 + beta
    return (3 * beta + 1 / w) / (4 * w)


BETA_STAR = -1 + math.sqrt(6) / 3        # −0.18350341907227…


@pytest.mark.parametrize("start, to", [(-0.8, 0.4), (0.4, -0.8)])
def test_bautin_point_of_a_closed_form_family(start, to):
    """Generalised Hopf detection against a closed form (derived by hand, independent of the code).

    Model (:func:`bautin_family`): the linear part [[s, −ω], [ω, s]] has eigenvalues s ± iω, so the Hopf
    curve is s = 0, i.e. μ = β² with ω = 2 + β (transversal: ∂Re λ/∂μ = 1).  On it the linear part is
    the canonical rotation, and Guckenheimer–Holmes (3.4.11) for x' = −ωy + f, y' = ωx + g gives

        a = (f_xxx + f_xyy + g_xxy + g_yyy)/16
            + [f_xy (f_xx + f_yy) − g_xy (g_xx + g_yy) − f_xx g_xx + f_yy g_yy]/(16 ω);

    with f = x² + xy + βx³, g = y² (f_xxx = 6β, f_xx = 2, f_xy = 1, g_yy = 2, the rest 0):
    a = 3β/8 + 2/(16ω).  Kuznetsov's l1 with ‖q‖ = 1 (the code's normalisation) is 2a/ω (the same
    convention as the Cartesian normal form's l1 = 2a/ω in tests/test_hopf_ode.py), so

        l1(β) = (3β + 1/ω)/(4ω) = (3β² + 6β + 1)/(4(2 + β)²),

    zero at β* = −1 + √6/3 ≈ −0.183503 (the other root, −1 − √6/3, is off the branch), with
    μ* = β*², ω* = 1 + √6/3; l1 < 0 (supercritical) for β < β*, > 0 (subcritical) above.  The branch
    also turns in μ at β = 0 (μ = β² is least there): a fold in μ at (0, 0), ω = 2.

    Tolerances: branch points are corrected to 1e-12 (scaled units, scales ≤ 1 here) and the Bautin
    locator stops at |l1| < 1e-13, i.e. |Δβ| ≲ 1e-13/|dl1/dβ| ≈ 3e-13 (dl1/dβ ≈ 0.37 at β*): 1e-11 on
    the location; l1 at the branch points is evaluated from exact CasADi derivatives at points 1e-12
    off the curve: 1e-11 absolute.  The fold is located on tangents whose parameter derivatives are
    central differences (h = 1e-6 relative): 1e-8.  Both directions of continuation are run.
    """
    b = hopf_branch(bautin_family(), {"mu": start**2, "beta": start}, "beta", to)
    assert b.status == "ok" and b.points[-1]["beta"] == to
    beta, mu, w = b.column("beta"), b.column("mu"), b.column("omega")
    assert np.max(np.abs(mu - beta**2)) < 1e-11 and np.max(np.abs(w - (2 + beta))) < 1e-11
    # l1 in the code's normalisation against the closed form, at every point (a few dozen)
    assert np.max(np.abs(b.column("l1") - _l1_closed(beta))) < 1e-11
    # criticality on either side of β*
    for p in b.points:
        if abs(p["beta"] - BETA_STAR) > 1e-6:
            assert p["criticality"] == ("supercritical" if p["beta"] < BETA_STAR else "subcritical"), p
    assert {p["criticality"] for p in b.points} >= {"supercritical", "subcritical"}
    # the Bautin point, located
    ba = [sp for sp in b.special_points if sp["kind"] == "bautin"]
    assert len(ba) == 1
    assert ba[0]["beta"] == pytest.approx(BETA_STAR, abs=1e-11)
    assert ba[0]["mu"] == pytest.approx(BETA_STAR**2, abs=1e-11)
    assert ba[0]["omega"] == pytest.approx(1 + math.sqrt(6) / 3, abs=1e-11)
    assert abs(ba[0]["l1"]) < 1e-12
    # the fold in μ at β = 0, and no other special point
    folds = [sp for sp in b.special_points if sp["kind"] == "fold"]
    assert len(folds) == 1 and folds[0]["parameter"] == "mu"
    assert folds[0]["beta"] == pytest.approx(0.0, abs=1e-8) and folds[0]["mu"] == pytest.approx(0.0, abs=1e-8)
    assert len(b.special_points) == 2


def test_no_bautin_point_without_an_l1_sign_change():
    """The same family on β in [0.1, 0.4], where l1(β) > 0 throughout (closed form above): no Bautin point
    (a detector that always reports one would fail here)."""
    b = hopf_branch(bautin_family(), {"mu": 0.01, "beta": 0.1}, "beta", 0.4)
    assert b.status == "ok"
    assert np.all(_l1_closed(b.column("beta")) > 0)
    assert not [sp for sp in b.special_points if sp["kind"] == "bautin"]


def _tan_w_eq_w():
    """The root of tan ω = ω in (2π, 5π/2) (bisection to rounding), ω* = 7.7252518369…"""
    a, b = 2 * math.pi + 1e-9, 2.5 * math.pi - 1e-9
    for _ in range(200):
        m = 0.5 * (a + b)
        a, b = (m, b) if math.tan(m) - m < 0 else (a, m)
    return 0.5 * (a + b)


@pytest.mark.parametrize("model", ["delay-tyre", "delay-tyre-eq17"])
def test_second_lobe_bautin_at_the_L1_border(model):
    """The second lobe crosses the border L = 1, where the memory torque vanishes (k(1) = 0) and l1 = 0
    (dde_hopf module docstring); l1 changes sign there along the lobe, for the exact window and for
    Eq. (17).  Closed form of the point: on a lobe Im D(iω) = 0 gives L(ω) = 1 + 2(ω cos ω − sin ω)/
    (ω(1 − cos ω)), so L = 1 ⟺ tan ω = ω, ω* ∈ (2π, 5π/2), and Re D = 0 with k = 0 gives V = 1/ω*.

    The border L = 1 is itself a curve of Hopf points (D = V²λ² + 1) crossing the lobe there, so the
    branch is singular at the point and the corrector cannot land on it; the locator stops on the
    branch ~1e-7 away and takes the secant zero (error O(1e-14) on the chord), noting that it did.
    Tolerance 1e-9 on L, V, ω (measured ≤ 1e-11).  For the exact window a second Bautin point lies at
    L ≈ 0.369 (no closed form): there the point-wise normal form (hopf_normal_form: its own Newton and
    the discretised-functional l1) gives |l1| < 1e-9 (the agreement of the two l1 paths, 1e-9 above)."""
    w_star = _tan_w_eq_w()
    b = hopf_branch(model, {"V": 0.137, "L": 7.2596, "omega": 6.96}, "L", 0.3)
    assert b.status == "ok"
    ba = [s for s in b.special_points if s["kind"] == "bautin"]
    at1 = [s for s in ba if abs(s["L"] - 1) < 1e-3]
    assert len(at1) == 1
    assert at1[0]["L"] == pytest.approx(1.0, abs=1e-9)
    assert at1[0]["omega"] == pytest.approx(w_star, abs=1e-9)
    assert at1[0]["V"] == pytest.approx(1 / w_star, abs=1e-9)
    others = [s for s in ba if s not in at1]
    assert len(others) == (1 if model == "delay-tyre" else 0)
    for s in others:
        h = hopf_normal_form(model, "V", s["V"], {"L": s["L"]}, options={"omega_guess": None})
        assert h.value == pytest.approx(s["V"], abs=1e-10)
        assert abs(h.l1) < 1e-9
