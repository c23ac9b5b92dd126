"""Benchmark: a continuation branch of 100 periodic orbits of ``rigid-wheel`` (issue 3, §5).

Prints, measured side by side in one run:

* the time of a 100-orbit branch of the damped wheel's unstable cycles (d_p = 5, d_psi = 0.02)
  from the subcritical Hopf point, with the adaptive mesh (40 intervals, degree 4) and with a
  uniform mesh of 160 intervals, and the worst |trivial multiplier − 1| of each (accuracy of the
  Floquet multipliers);
* the accuracy of the first orbits of the undamped branch against the Hopf normal form
  (amplitude_coefficient · √(l − l_cr), shimmy_fmu.analysis.ode.hopf_normal_form);
* the cost of one orbit by collocation against single shooting (DOP853 at rtol 1e-12);
* where the branches end (fold of cycles, ψ → π/2, friction limit |F| = μ_s N).

Writes the branches as JSON and the bifurcation diagram as PNG into ``out/bench_continuation/``
(git-ignored).  Run: ``python benchmarks/bench_continuation.py``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from shimmy_fmu.analysis.ode import hopf_normal_form
from shimmy_fmu.analysis.orbits import continue_orbits, periodic_orbit
from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
from shimmy_fmu.equations import get_model
from shimmy_fmu.report.orbit_plots import plot_orbit_branch

DAMPED = {"d_p": 5.0, "d_psi": 0.02}
COMMON = {"ds": 0.01, "ds_max": 2.0, "aux": ["friction_use"], "aux_limits": {"friction_use": 1.0}}


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def main() -> dict:
    m = get_model("rigid-wheel")
    out_dir = Path(__file__).resolve().parents[1] / "out" / "bench_continuation"
    out_dir.mkdir(parents=True, exist_ok=True)
    report = {}

    # -- 100 orbits, adaptive (40 intervals) vs uniform (160 intervals) --------------------------
    print("damped rigid wheel (d_p = 5, d_psi = 0.02): branch of 100 orbits from the Hopf point")
    print(f"{'mesh':>26} {'orbits':>6} {'time s':>8} {'ms/orbit':>9} {'max|mu_triv-1|':>15} {'fold l':>10} "
          f"{'fold amp':>9}  end")
    rows = {}
    for label, opts in (("adaptive, 40 intervals", {"intervals": 40, "adapt": 3}),
                        ("uniform, 160 intervals", {"intervals": 160, "adapt": 0})):
        br, dt = _timed(lambda: continue_orbits(m, "l", 0.0848, None, DAMPED,
                                                options={**COMMON, **opts, "max_points": 100,
                                                         "max_trivial_error": 1.0}))
        fold = br.folds[0] if br.folds else {"value": math.nan, "amplitude": math.nan}
        err = br.extra["max_trivial_multiplier_error"]
        rows[label] = (br, dt)
        print(f"{label:>26} {len(br.orbits):>6} {dt:>8.2f} {1e3 * dt / len(br.orbits):>9.1f} {err:>15.2e} "
              f"{fold['value']:>10.6f} {fold['amplitude']:>9.4f}  l={br.values[-1]:.4g}, "
              f"max|psi|={br.orbits[-1].amplitude:.4f}")
        (out_dir / f"damped_{opts['intervals']}.json").write_text(json.dumps(br.to_dict()))
    (b1, t1), (b2, t2) = rows.values()
    print(f"time ratio uniform-160 / adaptive-40: {t2 / t1:.2f}")
    report["damped"] = {k: {"time_s": dt, "orbits": len(b.orbits),
                            "max_trivial_error": b.extra["max_trivial_multiplier_error"]}
                        for k, (b, dt) in rows.items()}
    lim = b1.aux_limits[0] if b1.aux_limits else {}
    if lim.get("reached"):
        print(f"rolling condition |F| <= mu_s N (condition 4) violated from l = {lim['value']:.6f}, "
              f"amplitude {lim['amplitude']:.4f} rad on")

    # -- accuracy of the first orbits against the normal form (undamped) --------------------------
    h = hopf_normal_form(m, "l", 0.15)
    br, dt = _timed(lambda: continue_orbits(m, "l", 0.15, None, options={**COMMON, "max_points": 100,
                                                                         "ds_max": 0.2}))
    print(f"\nundamped: 100 orbits in {dt:.2f} s ({1e3 * dt / len(br.orbits):.1f} ms/orbit), l_cr = {h.value:.12f} "
          f"(Eq. 3: {0.1 * math.sqrt(4.5 / 2):.12f}), l1 = {h.l1:.4g} ({h.criticality})")
    print(f"{'l - l_cr':>12} {'amplitude':>12} {'normal form':>12} {'rel. dev.':>10}")
    first = []
    for l, o in list(zip(br.values, br.orbits))[:8]:
        pred = h.amplitude_coefficient * math.sqrt(l - h.value)
        first.append((l - h.value, o.amplitude, pred))
        print(f"{l - h.value:>12.4e} {o.amplitude:>12.6f} {pred:>12.6f} {o.amplitude / pred - 1:>10.2e}")
    report["normal_form"] = first
    lim = br.aux_limits[0] if br.aux_limits else {}
    if lim.get("reached"):
        print(f"rolling condition violated from l = {lim['value']:.6f}, amplitude {lim['amplitude']:.4f} rad on "
              f"(friction_use = |F|/(mu_s N) = 1)")
    print(f"branch end: l = {br.values[-1]:.4g}, max|psi| = {br.orbits[-1].amplitude:.4f} rad; {br.status}")
    (out_dir / "undamped.json").write_text(json.dumps(br.to_dict()))
    plot_orbit_branch([br, b1], out_dir / "rigid_wheel_orbits.png",
                      title="rigid-wheel: unstable cycles (blue: undamped, orange: d_p=5, d_psi=0.02)")

    # -- one orbit: collocation vs shooting --------------------------------------------------------
    guess = br.orbits[min(20, len(br.orbits) - 1)]
    lval = br.values[min(20, len(br.orbits) - 1)]
    orb, tc = _timed(lambda: periodic_orbit(m, {"l": lval}, guess, options={"intervals": 40}))
    t, x = orb.sample()
    sh, ts = _timed(lambda: periodic_orbit_by_shooting(m, {"l": lval}, x[:, 0], orb.period,
                                                       options={"rtol": 1e-12}))
    print(f"\none orbit at l = {lval:.5f} (amplitude {orb.amplitude:.4f}): collocation {1e3 * tc:.0f} ms, "
          f"shooting {1e3 * ts:.0f} ms (ratio shooting/collocation {ts / tc:.1f}); periods {orb.period:.12f} vs "
          f"{sh.T:.12f} (rel. diff {abs(orb.period / sh.T - 1):.1e})")
    report["one_orbit"] = {"collocation_s": tc, "shooting_s": ts, "period_rel_diff": abs(orb.period / sh.T - 1)}
    print(f"\nwritten: {out_dir}")
    return report


if __name__ == "__main__":
    main()
