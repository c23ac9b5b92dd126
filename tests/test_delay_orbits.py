"""Periodic orbits of the two delay tyres near the first lobe's Hopf point (L = 2), through their spectral
ODEs (delay-tyre-mol: the exact PDE; delay-tyre-eq17-ps: the DDE (17)), against the DDE normal form.

Oracle: the amplitude law of the DDE Hopf normal form (hopf_normal_form on the DDE: Newton on D(iω) = 0
and the characteristic-matrix l1), ψ_amp ≈ amplitude_coefficient·√|V − V_c| on the side cycle_side —
an independent formulation (ODE collocation of a different discretisation) and method."""

from __future__ import annotations

import pytest

from shimmy_fmu.analysis.dde.orbits import delay_orbit_branch


@pytest.mark.parametrize("model, stable, side", [("delay-tyre", False, "above"), ("delay-tyre-eq17", True, "below")])
def test_first_orbits_follow_the_normal_form(model, stable, side):
    """Exact window: the cycle is unstable and exists above V_c (subcritical); Eq. (17): stable, below
    (supercritical).  The first orbits' ψ amplitude (ΔV ≈ 2e-4, amplitude ≈ 0.05) matches the
    normal-form law to 1 % (its relative error is O(amplitude²) ≈ 0.3 %; grid 16 resolves ωT ≈ 4.9)."""
    r = delay_orbit_branch(model, "V", 0.2185, 0.25 if side == "above" else 0.19, {"L": 2.0}, sizes=(16,),
                           options={"max_points": 3, "intervals": 20})
    assert r.hopf["cycle_side"] == side
    fin = r.branches[-1]
    assert all(o.stable == stable for o in fin.orbits)
    for e in r.amplitude_law:
        assert (e["value"] > r.hopf["value"]) == (side == "above")
        assert e["amplitude"] == pytest.approx(e["predicted"], rel=0.01)
