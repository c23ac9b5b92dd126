"""Hopf criticality of the stretched-string tyre from its exact nonlinear model (issue 20, item 3):
:mod:`shimmy_fmu.analysis.dde.string_hopf` against the delay tyre's independent normal form
(its analytic cubic expansion Q₃ of Eq. 17 and the DDE Hopf module) at small σ, the exactly
degenerate border l = a + σ, and the time domain."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shimmy_fmu.analysis import hopf_normal_form
from shimmy_fmu.analysis.dde.string_simulate import simulate_string
from shimmy_fmu.equations import get_model

P = {"a": 0.1, "l": 0.3, "c": 1e5, "I_A": 1.0}


def test_characteristic_matrix_determinant():
    """det Δ(λ) = (λ + v/σ) D(λ) / I_A with D of formula (D) (two closed forms of one function,
    rounding-level agreement)."""
    m = get_model("string-tyre")
    vals = m.resolve({**P, "sigma": 0.07, "v": 3.0, "k": 1.5})
    for lam in (3 + 40j, 50j, -4 + 9j):
        lhs = np.linalg.det(m.extras["characteristic_matrix"](vals, lam))
        rhs = (lam + vals["v"] / vals["sigma"]) * m.extras["characteristic"](vals, lam) / vals["I_A"]
        assert abs(lhs - rhs) <= 1e-12 * abs(rhs)


@pytest.mark.parametrize("near", [0.78, 1.13, 1.8])
def test_small_sigma_normal_form_equals_the_delay_tyres(near):
    """σ = 1e-5: criticality, cycle side and the convention-free amplitude coefficient of ψ equal
    the delay tyre's (hopf_normal_form on delay-tyre: its analytic cubic part Q₃ and the DDE formula
    with h20, h11), to 5e-4 relative (the O(σ) difference is ~1e-4 here; the numerical third
    derivative is ~1e-7 accurate); the phase of c1 (normalisation-free) to 1e-3 rad."""
    d = hopf_normal_form("delay-tyre", "v", near, P)
    r = hopf_normal_form("string-tyre", "v", near, {**P, "sigma": 1e-5})
    assert r.value == pytest.approx(d.value, rel=5e-4)
    assert r.criticality == d.criticality and r.cycle_side == d.cycle_side
    assert r.amplitude_coefficient == pytest.approx(d.amplitude_coefficient, rel=5e-4)
    assert abs(np.angle(r.c1) - np.angle(d.c1)) < 1e-3


def test_border_l_equals_a_plus_sigma_is_degenerate():
    """On l = a + σ the model is exactly conservative on the invariant manifold q1 = σ tan ψ
    (string_hopf docstring), so Re c1 = 0: the numerical Re c1 is below 1e-6 |c1|, and the result
    says "degenerate"."""
    r = hopf_normal_form("string-tyre", "l", 0.2, {"a": 0.1, "sigma": 0.1, "c": 1e5, "I_A": 1.0, "v": 30.0})
    assert r.value == pytest.approx(0.2, rel=1e-12)
    assert abs(r.c1.real) < 1e-6 * abs(r.c1)
    assert r.criticality == "degenerate"


def test_border_manifold_is_invariant_and_conservative_in_the_time_domain():
    """The same fact in the exact nonlinear simulation: at l = a + σ, from straight rolling with
    Ω(0) = 3 rad/s (ψ up to ~0.07 rad, strongly nonlinear geometry), q1 = σ tan ψ holds along the
    run (to 1e-9 m: O(h⁴) RK4/Hermite errors), and the oscillation neither grows nor decays: the
    peaks of |ψ| over the first and last 0.15 s (a period is 0.14 s) agree to 1e-5 relative."""
    s, a = 0.1, 0.1
    r = simulate_string(params={**P, "l": a + s, "sigma": s, "v": 3.0}, t_end=0.6, init={"Omega": 3.0})
    assert np.max(np.abs(r.q1 - s * np.tan(r.psi))) < 1e-9
    first = np.max(np.abs(r.psi[r.t < 0.15]))
    last = np.max(np.abs(r.psi[r.t > 0.45]))
    assert abs(last - first) < 1e-5 * first


def test_cli_hopf(capsys):
    from shimmy_fmu.cli import main

    assert main(["hopf", "string-tyre", "--vary", "v", "--near", "2.4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["criticality"] == "supercritical"


def _peaks(t, y):
    """Local maxima of y, refined by the parabola through the three samples around each."""
    i = np.nonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    den = y0 - 2 * y1 + y2
    d = 0.5 * (y0 - y2) / den
    return t[i] + d * (t[i + 1] - t[i]), y1 - 0.25 * (y0 - y2) * d


@pytest.mark.parametrize("near, t_end", [(2.4121, 3.0), (4.6821, 2.0)])
def test_cycle_amplitude_law_from_the_simulation(near, t_end):
    """Convention-free check of Re c1 by the exact nonlinear simulation, at the Hopf point itself:
    there ż = c1 z|z|² and the ψ amplitude r = 2|z||q_ψ| obeys d(1/r²)/dt = −Re c1/(2|q_ψ|²).
    From straight rolling with a kick (r ≈ 0.08 rad, the other roots decayed after 0.6 s) the
    slope of 1/r² over the peaks agrees with that to 3 % (the O(r²) fifth-order terms are ~1 %;
    observed 0.7 %): 1/r² grows (cycle-free decay) at the supercritical crossing v ≈ 2.412 and
    falls (growth) at the subcritical one v ≈ 4.682."""
    Pr = {**P, "sigma": 0.1}
    r = hopf_normal_form("string-tyre", "v", near, Pr)
    q = r.extra["q"]
    pred = -r.c1.real / (2 * abs(q[0]) ** 2)
    # dt = T/50 (ωdt ~ 0.12: RK4 phase error per period ~2e-6, far below the 3 % asked; measured: the
    # slope's ratio to the prediction moves by 2.4e-4 and 4e-5 from dt = T/100, at half the cost)
    s = simulate_string(params={**Pr, "v": r.value}, t_end=t_end, init={"Omega": 5.0}, dt=0.2 / r.value / 50)
    tp, pk = _peaks(s.t, s.psi)
    sel = tp > 0.6
    slope = np.polyfit(tp[sel], 1 / pk[sel] ** 2, 1)[0]
    assert 0.05 < np.max(pk[sel]) < 0.1
    assert slope == pytest.approx(pred, rel=0.03)
    assert (slope > 0) == (r.criticality == "supercritical")


def test_border_frequency_shift_equals_the_straight_tangent_models():
    """On the invariant manifold of l = a + σ the contact line is straight (on the ξ axis), so the
    straight-tangent model is exact there and both models have the same conservative dynamics:
    their normalisation-free cubic coefficient c1/|q_ψ|² (Im part: the amplitude-dependent
    frequency shift) agrees — the string tyre's from the numerical third derivative of the exact
    memory, schlippe-dietrich's from CasADi's exact derivatives of its ODE (the ODE Hopf formula
    with h20, h11) — to 1e-6 relative (Richardson truncation ~1e-8)."""
    Q = {"a": 0.1, "sigma": 0.1, "c": 1e5, "I_A": 1.0, "v": 3.0}
    r = hopf_normal_form("string-tyre", "l", 0.2, Q)
    d = hopf_normal_form("schlippe-dietrich", "l", 0.2, Q)
    zr = r.c1 / abs(r.extra["q"][0]) ** 2
    zd = d.c1 / abs(d.extra["q"][0]) ** 2
    assert abs(zr - zd) <= 1e-6 * abs(zd)
    assert d.criticality == r.criticality == "degenerate"


def test_unknown_option_is_named():
    from shimmy_fmu.errors import ParameterError

    with pytest.raises(ParameterError, match="option 'nope' is not an option .*eps, degenerate_tol"):
        hopf_normal_form("string-tyre", "v", 2.4, {**P, "sigma": 0.1}, options={"nope": 1})


def test_hopf_branch_l1_equals_the_delay_tyres_at_small_sigma():
    """hopf_branch on string-tyre carries l1 (q_ψ = 1, dimensionless time, from the exact memory)
    along the branch; at σ = 1e-5 it equals the delay tyre's branch l1 (its own nonlinear DDE and
    Lyapunov evaluator, the same normalisation) at the same points of the first supercritical lobe
    crossing to 1e-3 relative (O(σ) ~ 1e-4), and the criticality labels agree."""
    from shimmy_fmu.analysis import hopf_branch

    base = {"a": 0.1, "c": 1e5, "I_A": 1.0}
    vd = hopf_normal_form("delay-tyre", "v", 1.13, {**base, "l": 0.3}).value
    vs = hopf_normal_form("string-tyre", "v", 1.13, {**base, "l": 0.3, "sigma": 1e-5}).value
    bd = hopf_branch("delay-tyre", {"v": vd, "l": 0.3}, "l", 0.33, base)
    bs = hopf_branch("string-tyre", {"v": vs, "l": 0.3}, "l", 0.33, {**base, "sigma": 1e-5})
    pd, ps = bd.to_dict()["points"], bs.to_dict()["points"]
    assert bd.status == bs.status == "ok"
    for a_, b_ in ((pd[0], ps[0]), (pd[-1], ps[-1])):        # the start (l = 0.3) and the end (l = 0.33)
        assert b_["l"] == pytest.approx(a_["l"], rel=1e-9)
        assert b_["v"] == pytest.approx(a_["v"], rel=1e-3)
        assert b_["l1"] == pytest.approx(a_["l1"], rel=1e-3)
        assert b_["criticality"] == a_["criticality"] == "supercritical"


def test_chart_curves_carry_the_exact_memory_criticality():
    """stability_chart(..., options={"criticality": n}) labels the string tyre's boundary curves from
    the exact-memory normal form: the border l = a + σ is "degenerate", and at a vertex of a lobe
    the label equals hopf_normal_form's (Newton-located from that vertex along v)."""
    fixed = {"a": 0.1, "sigma": 0.1, "c": 1e5, "I_A": 1.0}
    ch = stability_chart_(fixed)
    border = [c for c in ch.curves if np.allclose(c["y"], 0.2, atol=1e-9)]
    assert border and all(k == "degenerate" for k in border[0]["criticality"])
    lobe = next(c for c in ch.curves if np.ptp(c["y"]) > 0.05)
    i = len(lobe["x"]) // 2
    r = hopf_normal_form("string-tyre", "v", lobe["x"][i], {**fixed, "l": lobe["y"][i]})
    assert r.value == pytest.approx(lobe["x"][i], rel=1e-6)
    assert lobe["criticality"][i] == r.criticality


def stability_chart_(fixed):
    from shimmy_fmu.analysis import stability_chart

    return stability_chart("string-tyre", x=("v", 1.0, 6.0, 6), y=("l", 0.05, 0.6, 6), params=fixed,
                           options={"seed_grid": 20, "criticality": 3})
