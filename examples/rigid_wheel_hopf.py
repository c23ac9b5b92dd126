"""Rigid wheel (Stépán 1998, Sec. 3): straight rolling, the critical caster length and the
subcritical Hopf bifurcation, checked against the unstable limit cycle found by shooting.

Run: python examples/rigid_wheel_hopf.py
"""

from __future__ import annotations

import math


def main(quick: bool = False) -> dict:
    import numpy as np

    from shimmy_fmu.analysis import hopf_normal_form, linear_stability, stability_boundaries
    from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
    from shimmy_fmu.equations import get_model

    model = get_model("rigid-wheel")
    vals = model.resolve({})
    print(f"l = {vals['l']} m: {'stable' if linear_stability(model).stable else 'unstable'} straight rolling")
    bnd = stability_boundaries(model, "l", 0.02, 0.5)
    for c in bnd.crossings:
        print(f"stability lost below l = {c.value:.12g} m (Eq. 3: {vals['R'] * math.sqrt(1.5 * vals['m_w'] / vals['m_c']):.12g})")
    h = hopf_normal_form(model, "l", bnd.crossings[0].value)
    print(f"l1 = {h.l1:.5g}: {h.criticality}; unstable cycle for l {h.cycle_side} l_cr, "
          f"psi amplitude ~ {h.amplitude_coefficient:.4g} sqrt(l - l_cr)")
    eps = 0.005 if quick else 0.002
    l = h.value * (1 + eps)
    z = math.sqrt(abs(h.dlambda.real * (l - h.value) / h.c1.real))
    orbit = periodic_orbit_by_shooting(model, {"l": l}, 2 * np.real(z * np.asarray(h.extra["q"])), 2 * math.pi / h.omega)
    pred = h.amplitude_coefficient * math.sqrt(l - h.value)
    print(f"at l = {l:.6g}: shooting amplitude {orbit.amplitude('psi'):.6g} rad, normal form {pred:.6g} rad, "
          f"Floquet multipliers {np.round(np.abs(orbit.multipliers), 5)}")
    return {"l_cr": h.value, "l1": h.l1, "amplitude": orbit.amplitude("psi"), "predicted": pred}


if __name__ == "__main__":
    main()
