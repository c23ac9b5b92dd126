"""Build the towed-wheel FMU of ``rigid-wheel`` and run it with fmpy, against the in-process simulation.

The FMU is the paper's complete system (Sec. 3): caster on an elastic king pin, rigid wheel rolling
or sliding.  With the vehicle side at rest it reproduces ``shimmy_fmu.analysis.simulate.simulate``
(same integrator code, bundled into the FMU).  Here the caster is a little shorter than
l_cr = R·sqrt(3 m_w / (2 m_c)) = 0.15 m (Eq. 3, defaults), so straight rolling is unstable and a small
initial angle grows into shimmy; the example prints the FMU's ψ next to the in-process one.

Run: python examples/fmu_towed_wheel.py   (writes out/fmu_examples/*.fmu)
"""

from __future__ import annotations

from pathlib import Path


def main(quick: bool = False, out: str | Path | None = None) -> dict:
    import numpy as np
    from fmpy import simulate_fmu

    from shimmy_fmu.analysis.simulate import simulate
    from shimmy_fmu.fmu_build import build_fmu

    out = Path(out) if out is not None else Path(__file__).resolve().parents[1] / "out" / "fmu_examples"
    params = {"l": 0.14}
    r = build_fmu("rigid-wheel", params, kind="towed-wheel", out_dir=out)
    print(f"built {r.fmu} (compiled: {r.compiled}, compiler: {r.compiler})")
    T = 0.5 if quick else 5.0
    res = simulate_fmu(str(r.fmu), stop_time=T, output_interval=0.01, start_values={"psi_0": 0.01})
    sim = simulate("rigid-wheel", params, init={"psi": 0.01}, t_end=T, options={"dt_out": 0.01})
    i = np.searchsorted(sim.t, res["time"] - 1e-12)
    diff = float(np.max(np.abs(sim.states["psi"][i] - res["psi"])))
    for k in range(0, len(res), max(1, len(res) // 10)):
        print(f"t = {res['time'][k]:5.2f} s   psi (FMU) = {res['psi'][k]: .6e}   psi (simulate) = "
              f"{sim.states['psi'][i[k]]: .6e}   F_y = {res['F_y'][k]: .4e} N")
    print(f"largest |psi_FMU - psi_simulate| = {diff:.2e} rad")
    return {"fmu": str(r.fmu), "max_diff": diff, "psi_end": float(res["psi"][-1]), "t_end": T}


if __name__ == "__main__":
    main()
