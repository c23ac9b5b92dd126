"""The straight-tangent (von Schlippe–Dietrich) model ``schlippe-dietrich`` (issue 20, item 4):
its linearisation against the hand-derived matrix, the exact boundary l = a + σ, agreement with the
string tyre at high speed and the lobes it misses at low speed, and its generic FMU.

Expected values are closed forms derived in :mod:`shimmy_fmu.equations.schlippe_dietrich` and
:mod:`shimmy_fmu.equations.string_tyre`, or a second method (the certified DDE spectrum of the
string tyre; scipy's integrator for the FMU)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis import linear_stability, stability_boundaries
from shimmy_fmu.equations import get_model

P = {"a": 0.1, "sigma": 0.1, "c": 1e5, "I_A": 1.0}


@pytest.fixture(scope="module")
def model():
    return get_model("schlippe-dietrich")


def _K0(a, s, l):
    return 2 * a * (l * l + a * a / 3) + s * (l - a - s) * (l - a) + s * (l + a + s) * (l + a)


def test_jacobian_is_the_hand_linearisation(model):
    """The CasADi Jacobian at straight running equals the linearisation written out from the
    docstring (rows ψ, Ω, q1, q2), to rounding."""
    vals = model.resolve({**P, "l": 0.27, "v": 4.0, "k": 2.0})
    a, s, l, c, I_A, v, k = (vals[n] for n in ("a", "sigma", "l", "c", "I_A", "v", "k"))
    A = np.array([[0, 1, 0, 0],
                  [0, -k / I_A, -c * (a * l - a * a / 3 + s * (l - a - s)) / I_A,
                   -c * (a * l + a * a / 3 + s * (l + a + s)) / I_A],
                  [v, l - a, -v / s, 0],
                  [v, l + a, v / (2 * a), -v / (2 * a)]])
    J = np.array(model.jacobian_function()(np.zeros(4), model.u_vector(), model.p_vector(vals)))
    assert np.allclose(J, A, rtol=1e-14, atol=1e-12)


@pytest.mark.parametrize("v", [3.0, 300.0])
def test_boundary_l_equals_a_plus_sigma_at_every_speed(model, v):
    """The straight line q = (l − x)ψ is invariant at l = a + σ (docstring), so l = a + σ is a
    boundary at every speed with ω = (c K0 / I_A)^{1/2} (the string tyre's K0), as for the string
    tyre; it is the creep tyre's l_cr (Eq. 10)."""
    br = stability_boundaries(model, "l", 0.05, 1.0, {**P, "v": v})
    at = [c for c in br.crossings if abs(c.value - 0.2) < 1e-9]
    assert len(at) == 1
    assert at[0].omega == pytest.approx(math.sqrt(P["c"] * _K0(0.1, 0.1, 0.2) / P["I_A"]), rel=1e-9)


def test_a_to_zero_gives_l_cr_sigma(model):
    """a → 0: the chord relaxes (q2 → q1) and the point-contact relaxation model with l_cr = σ
    remains: counts on both sides of l = σ at a = 1e-4 match the cubic σI_Aλ³ + vI_Aλ² + 2cσ²l²λ +
    2cσ²lv (string-tyre docstring)."""
    sig, c, I_A, v = 0.1, 1e5, 1.0, 5.0
    for fac, n in ((0.9, 2), (1.1, 0)):
        ll = fac * sig
        r = np.roots([sig * I_A, v * I_A, 2 * c * sig ** 2 * ll ** 2, 2 * c * sig ** 2 * ll * v])
        assert int(np.sum(r.real > 0)) == n
        st = linear_stability(model, {**P, "a": 1e-4, "l": ll, "v": v})
        assert st.unstable_count == n


def test_agrees_with_the_string_tyre_at_high_speed(model):
    """At high speed the wavelength v/ω of the oscillation is long against the contact 2a, the
    contact line is nearly straight and the approximation converges: the rightmost root of the
    straight-tangent model approaches the string tyre's certified one, the error falling from
    v = 30 to v = 100 m/s and below 1 % of |λ| at 100 m/s (l = 0.15 and 0.3)."""
    for l in (0.15, 0.3):
        err = []
        for v in (30.0, 100.0):
            s = linear_stability("string-tyre", {**P, "l": l, "v": v})
            assert s.status == "ok"
            zs = s.extra["eigenvalues_per_second"][0]
            zd = linear_stability(model, {**P, "l": l, "v": v}).eigenvalues[0]
            err.append(abs(abs(zd.imag) - abs(zs.imag)) + abs(zd.real - zs.real))
            err[-1] /= abs(zs)
        assert err[1] < err[0] and err[1] < 0.01


def test_misses_the_low_speed_lobes(model):
    """At l = 0.3 (> a + σ) the string tyre has ten unstable lobes for v ∈ [0.2, 30] (twenty
    crossings, test_string_tyre); the straight-tangent model is stable throughout: it misses every
    lobe.  Its quartic has one oscillatory pair, the delay's infinitely many are gone."""
    br = stability_boundaries(model, "v", 0.2, 30.0, {**P, "l": 0.3}, options={"n_grid": 601})
    assert br.crossings == []
    assert linear_stability(model, {**P, "l": 0.3, "v": 3.0}).unstable_count == 0
    assert linear_stability("string-tyre", {**P, "l": 0.3, "v": 3.0}).unstable_count == 2


@pytest.mark.parametrize("runtime", ["pythonfmu", "native"])
def test_generic_fmu_matches_scipy(model, tmp_path, runtime):
    """build_fmu kind 'generic' (the single-mode ODE path), pythonfmu and native (no Python in the
    FMU; compiled C stepper): the FMU's trajectory from ψ(0) = 0.01
    over 0.5 s equals scipy's solve_ivp (DOP853, rtol 1e-11) of the declaration's right-hand side,
    to 1e-6 relative to the amplitude (the FMU's integrator runs at rtol 1e-8)."""
    from fmpy import simulate_fmu
    from scipy.integrate import solve_ivp

    from shimmy_fmu.fmu_build import build_fmu

    vals = model.resolve({**P, "l": 0.15, "v": 3.0})
    r = build_fmu(model, {"l": 0.15, "v": 3.0}, kind="generic", out_dir=tmp_path, runtime=runtime)
    res = simulate_fmu(str(r.fmu), stop_time=0.5, output_interval=0.01, start_values={"psi_0": 0.01},
                       output=["psi", "Omega", "q1", "q2"])
    f = model.rhs_function()
    u, p = model.u_vector(), model.p_vector(vals)
    sol = solve_ivp(lambda t, x: np.array(f(x, u, p)).ravel(), (0, 0.5), [0.01, 0, 0, 0], method="DOP853",
                    rtol=1e-11, atol=1e-14, t_eval=res["time"])
    assert np.max(np.abs(res["psi"] - sol.y[0])) < 1e-6 * 0.01
    assert np.max(np.abs(res["q2"] - sol.y[3])) < 1e-6 * 0.01


def test_comparison_example_quick(tmp_path):
    """examples/string_vs_schlippe.py (charts side by side and the table) with quick=True: the
    straight tangent never reports an instability the string tyre does not have on this grid
    (l > a + σ lobes are delay effects it lacks; l < a + σ is unstable in both), agrees fully at
    the highest speeds, misses lobes at low and middle speeds, and crosses no lobe along v at
    l = 0.3 where the string tyre crosses several."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "string_vs_schlippe.py"
    spec = importlib.util.spec_from_file_location("string_vs_schlippe", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    r = mod.main(quick=True, out=tmp_path)
    assert r["bands"][-1]["agree"] == 1.0
    assert any(b["missed_unstable"] > 0.1 for b in r["bands"])
    assert r["lobes_l_0.3"]["schlippe-dietrich"] == 0 and r["lobes_l_0.3"]["string-tyre"] >= 5
    assert Path(r["png"]).exists()
