"""Periodic orbits from the first lobe's Hopf point (L = 2) of the exact delay tyre and of the paper's
Eq. (17), through their spectral ODEs, refined until period and amplitude settle, with Floquet
stability and the amplitude law of the DDE normal form (issue 11 §4).

Run: ``python examples/delay_tyre_orbits.py`` (several minutes: three grid sizes per model).
"""

from __future__ import annotations


def main(quick: bool = False) -> dict:
    from shimmy_fmu.analysis.dde.orbits import delay_orbit_branch

    sizes = (12, 16) if quick else (16, 24, 32)
    opts = {"max_points": 4 if quick else 12, "intervals": 20 if quick else 30}
    out = {}
    for model, stop in (("delay-tyre", 0.26), ("delay-tyre-eq17", 0.18)):
        r = delay_orbit_branch(model, "V", 0.2185, stop, {"L": 2.0}, sizes=sizes, options=opts)
        fin = r.branches[-1]
        print(f"{model} (through {r.discretisation}): Hopf V_c = {r.hopf['value']:.12g}, l1 = {r.hopf['l1']:.6g} "
              f"({r.hopf['criticality']}); {len(fin.orbits)} orbits, V in [{min(fin.values):.6g}, "
              f"{max(fin.values):.6g}], all {'stable' if all(o.stable for o in fin.orbits) else 'unstable' if not any(o.stable for o in fin.orbits) else 'mixed'}; "
              f"folds: {fin.folds or 'none'}")
        for c in r.changes:
            if c["period"] is None:
                print(f"  grid {c['from']} -> {c['to']}: too few common orbits to compare")
                continue
            print(f"  grid {c['from']} -> {c['to']}: max relative change period {c['period']:.2e}, "
                  f"amplitude {c['amplitude']:.2e}")
        for e in r.amplitude_law:
            print(f"  V = {e['value']:.9g}: psi amplitude {e['amplitude']:.6g}, normal form {e['predicted']:.6g}")
        print(f"  {r.status}")
        out[model] = r
    return out


if __name__ == "__main__":
    main()
