"""The paper's Eq. (17) (fixed contact window) beside the exact moving-window model.

Oracles:
* the fixed-window geometry, Eqs. (14)–(16) of Stépán (1998), written out here independently of the
  model module (its untruncated torque integrand), for the third-order expansion;
* the D-subdivision closed form of the first lobe (tests/known_answers.py, issue 12) for the Hopf
  point shared by both models (same linear part);
* DDE-BIFTOOL's normal-form extension run by a peer on Eq. (17): l1 = −0.731 (L = 2), −0.766 (L = 3),
  three significant digits; on the exact window l1 = +0.2405846118 (L = 2, DDE-BIFTOOL to 10 digits);
* simulations of each model (exact contact memory; PS-method of the truncated DDE (17)): the
  criticality decides whether a finite perturbation on the stable side grows or decays.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis import hopf_normal_form, linear_stability
from shimmy_fmu.analysis.dde.ps import simulate_dde
from shimmy_fmu.analysis.simulate import simulate
from shimmy_fmu.equations import get_model

from known_answers import tyre_D, tyre_k


def _abc(theta, psi, y, dy, L):
    """−(dx/dτ)(l − x) q / (v a²) over the fixed window, straight from Eqs. (14)–(16) with vτ = −2aθ,
    (l − a)ψ̇(t − τ)/v = (L − 1)ψ′(t + θ)/2 (time t/T, vT = 2a)."""
    lmx = -2 * theta * np.cos(psi) + (L - 1) * np.cos(psi - y)            # (14)
    q = -2 * theta * np.sin(psi) + (L - 1) * np.sin(psi - y)              # (15)
    mdx = np.cos(psi) - (L - 1) / 2 * dy * np.sin(psi - y)               # −(16)
    return lmx * q * mdx


@pytest.mark.parametrize("L", [2.0, 3.0, 0.6])
def test_eq17_cubic_is_the_third_order_of_the_fixed_window_torque(L):
    """V²ψ″ = −∫ABC dθ/(L² + 1/3) (fixed window, untruncated) minus the model's right-hand side
    −ψ + (7/6)ψ³ + k(∫(L−1−2θ)y + f + g) must be O(ε⁵) for a history of size ε: halving ε divides
    the residual by 2⁵ = 32 (asserted within [24, 40]; the ε⁷ term perturbs it by ~ε² relative)."""
    m = get_model("delay-tyre-eq17")
    cub = m.extras["cubic_integrand"]
    th, wq = np.polynomial.legendre.leggauss(40)
    th, wq = (th - 1) / 2, wq / 2

    def h(t):
        return 0.7 + np.cos(3 * t) + 0.4 * t * t

    def dh(t):
        return -3 * np.sin(3 * t) + 0.8 * t

    def residual(eps):
        psi, y, dy = eps * h(0.0), eps * h(th), eps * dh(th)
        exact = -np.sum(wq * _abc(th, psi, y, dy, L)) / (L * L + 1 / 3)
        model = -psi + 7 / 6 * psi ** 3 + tyre_k(L) * np.sum(wq * ((L - 1 - 2 * th) * y + cub(th, psi, y, dy, L)))
        return exact - model

    r1, r2 = residual(0.02), residual(0.01)
    assert abs(r1) < 1e-6
    assert 24 < r1 / r2 < 40


@pytest.mark.parametrize("L, l1_eq17", [(2.0, -0.731), (3.0, -0.766)])
def test_first_lobe_opposite_criticality(L, l1_eq17):
    """First lobe at L = 2, 3: the same Hopf point (closed-form D-subdivision point, |D(iω)| at the
    reported point < 1e-9), supercritical on Eq. (17) with l1 = DDE-BIFTOOL's to its three digits
    (|Δ| < 5e-4), subcritical on the exact window (l1 = +0.2405846118 at L = 2, 1e-9; > 0 at L = 3)."""
    h17 = hopf_normal_form("delay-tyre-eq17", "V", 0.215, {"L": L})
    hex_ = hopf_normal_form("delay-tyre", "V", 0.215, {"L": L})
    for h in (h17, hex_):
        assert abs(tyre_D(1j * h.omega, h.value, L)) < 1e-9
        assert 2 * math.pi * 0.7 < h.omega < 2 * math.pi      # first lobe: ω in (0, 2π)
    assert h17.value == pytest.approx(hex_.value, abs=1e-12)
    assert h17.criticality == "supercritical" and abs(h17.l1 - l1_eq17) < 5e-4
    assert hex_.criticality == "subcritical" and hex_.l1 > 0
    if L == 2.0:
        assert hex_.l1 == pytest.approx(0.2405846118, abs=1e-9)
    assert h17.model == "delay-tyre-eq17" and "Eq. (17)" in h17.extra["model_description"]
    assert "exact" in hex_.extra["model_description"]


@pytest.mark.parametrize("L", [2.0, 3.0])
def test_criticality_confirmed_by_simulation(L):
    """Just inside the stable side (V = V_c + 7e-4, where the equilibrium is linearly stable: checked)
    both models start from the same kick Ω(0) = 0.2 ω (ψ amplitude ≈ 0.2 rad, twice the exact model's
    unstable cycle 3.8·√7e-4 ≈ 0.1).  Linear theory alone predicts a slow decay by
    exp(Re λ t) (Re λ from dλ/dV).  Subcritical (exact memory): the perturbation outgrows it to at
    least 1.5 × the early amplitude.  Supercritical (Eq. 17, PS-method N = 24, converged: N = 40 gives
    the same envelope to 4 digits): it decays at least 1.4 × faster than linear theory says."""
    hx = hopf_normal_form("delay-tyre", "V", 0.215, {"L": L})
    V = hx.value + 7e-4
    assert linear_stability("delay-tyre", {"L": L, "V": V}).stable
    w = hx.extra["per_second"]["omega"]
    T = hx.omega / w
    t_end = 200 * T
    relam = hx.extra["per_second"]["dlambda"].real * 7e-4       # 1/s, < 0 on the stable side
    assert relam < 0
    kick = {"Omega": 0.2 * w}

    def envelope(r):
        psi, t = r.states["psi"], r.t
        early = np.max(np.abs(psi[(t > 20 * T) & (t < 40 * T)]))
        late = np.max(np.abs(psi[t > t[-1] - 20 * T]))
        return early, late, t[-1] - 30 * T

    ex = simulate("delay-tyre", {"L": L, "V": V}, init=kick, t_end=t_end)
    e0, e1, span = envelope(ex)
    assert e1 > 1.5 * e0, (e0, e1, ex.status)
    s17 = simulate_dde("delay-tyre-eq17", {"L": L, "V": V}, init=kick, t_end=t_end, options={"N": 24})
    assert s17.status == "ok"
    f0, f1, span = envelope(s17)
    linear_only = math.exp(relam * span)
    assert f1 < f0 * linear_only / 1.4, (f0, f1, linear_only)


def test_cli_hopf_eq17_json(capsys):
    """The contract `shimmy-fmu hopf delay-tyre-eq17 --vary V --near X -p L=2 --json`: the model and its
    one-line description, l1 in the q_psi = 1 normalisation (DDE-BIFTOOL's −0.731, three digits)."""
    import json

    from shimmy_fmu.cli import main

    assert main(["hopf", "delay-tyre-eq17", "--vary", "V", "--near", "0.215", "-p", "L=2", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["model"] == "delay-tyre-eq17" and "fixed" in d["model_description"]
    assert abs(d["l1"] + 0.731) < 5e-4 and d["criticality"] == "supercritical"
    assert "q[psi] = 1" in d["normalisation"]


def test_eq17_pseudospectral_ode_reproduces_the_dde_hopf_point():
    """Second method for Eq. (17): the PS-method ODE (delay-tyre-eq17-ps, N = 24, the generic ODE backend:
    eigenvalues and Kuznetsov's l1 with ‖q‖ = 1, rescaled to q_ψ = 1 by 1/|q_ψ|²) against the DDE route
    (D(iω) = 0 and the characteristic-matrix formula): V_c to 1e-10, l1 to 1e-8 (spectral convergence:
    N = 16 already agrees to 1e-10)."""
    from shimmy_fmu.equations.delay_tyre_eq17_ps import build

    dde = hopf_normal_form("delay-tyre-eq17", "V", 0.215, {"L": 2.0})
    ode = hopf_normal_form(build(24), "V", 0.2185, {"L": 2.0})
    assert ode.value == pytest.approx(dde.value, abs=1e-10)
    assert ode.l1 / abs(ode.extra["q"][0]) ** 2 == pytest.approx(dde.l1, abs=1e-8)
    assert ode.criticality == "supercritical"
