"""Couple a tyre FMU to a vehicle FMU with the fmpy-based harness ``shimmy_fmu.harness.cosimulate``.

The tyre is the ``creep-tyre`` tyre FMU (a planar force element: wheel-carrier kinematics in,
lateral force ``Fy`` and aligning moment ``Mz`` out, ISO axes).  The vehicle is a caster on a rigid
king pin declared in ``shimmy_fmu.harness.vehicle`` and built as a generic FMU: it takes Fy, Mz and
gives the wheel centre's kinematics.  Together they are the towed wheel of Sec. 4, so the
co-simulation must approach the monolithic in-process ``simulate`` of ``creep-tyre`` as the
communication step shrinks (Gauss–Seidel coupling: first order in the step).

Run: python examples/fmu_tyre.py   (writes out/fmu_examples/*.fmu)
"""

from __future__ import annotations

from pathlib import Path


def main(quick: bool = False, out: str | Path | None = None) -> dict:
    import numpy as np

    from shimmy_fmu.analysis.simulate import simulate
    from shimmy_fmu.fmu_build import build_fmu
    from shimmy_fmu.harness import caster_vehicle_model, cosimulate

    out = Path(out) if out is not None else Path(__file__).resolve().parents[1] / "out" / "fmu_examples"
    params = {"l": 0.3}
    tyre = build_fmu("creep-tyre", params, kind="tyre", out_dir=out)
    car = build_fmu(caster_vehicle_model(l=params["l"]), kind="generic", out_dir=out)
    links = [(f"car.{k}", f"tyre.{k}") for k in ("vx", "y", "vy", "yaw", "yaw_rate")]
    links += [("tyre.Fy", "car.Fy"), ("tyre.Mz", "car.Mz")]
    T = 0.05 if quick else 0.3
    ref = simulate("creep-tyre", params, init={"psi": 0.05}, t_end=T,
                   options={"dt_out": 1e-4, "rtol": 1e-10, "atol": 1e-12})
    errors = {}
    for h in ((4e-4, 2e-4) if quick else (4e-4, 2e-4, 1e-4)):
        r = cosimulate({"car": car.fmu, "tyre": tyre.fmu}, links, t_end=T, step=h,
                       start_values={"car": {"psi_0": 0.05}}, algorithm="gauss-seidel")
        j = np.searchsorted(ref.t, r.t - 1e-12)
        errors[h] = float(np.max(np.abs(r["car.psi"] - ref.states["psi"][j])))
        print(f"step {h:.1e} s: {r.status}; max |psi_cosim - psi_monolithic| = {errors[h]:.3e} rad")
    hs = sorted(errors)
    order = float(np.log(errors[hs[-1]] / errors[hs[0]]) / np.log(hs[-1] / hs[0]))
    print(f"observed coupling order {order:.2f} (Gauss-Seidel: 1)")
    return {"errors": errors, "order": order, "tyre_fmu": str(tyre.fmu), "vehicle_fmu": str(car.fmu)}


if __name__ == "__main__":
    main()
