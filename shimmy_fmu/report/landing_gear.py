r"""Demo section: the nose landing gear's take-off run through the shimmy band, co-simulated (issue 10 sec. 8).

Builds the FMUs (the ``nose-gear`` vehicle of :mod:`shimmy_fmu.harness.vehicles` and the delay-tyre
tyre FMU), runs ``shimmy_fmu/harness/scenarios/nose_gear.toml`` (CSV, PNG, summary.json in
``landing_gear/take_off/``), finds the shimmy verdict of the same gear at constant speed along the
speed (``landing_gear/verdict.json``) and draws it beside the analytic stability chart of the
same wheel (the delay-tyre towed wheel of Stépán 1998 Sec. 5 in (V, L), L = e/a):
``landing_gear/landing_gear.png``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable

# package data (pyproject), so that `pip install .` then `shimmy-fmu demo` finds it (it lived in examples/)
_SCENARIO = Path(__file__).resolve().parents[1] / "harness" / "scenarios" / "nose_gear.toml"


def landing_gear_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """The section (see the module docstring); ``quick``: a shorter run, one macro step, coarse chart."""
    import numpy as np

    from shimmy_fmu.analysis import stability_chart
    from shimmy_fmu.harness import load_scenario, run_scenario
    from shimmy_fmu.harness.verdict import shimmy_verdict

    from .plots import _mpl

    if not _SCENARIO.is_file():
        say(f"landing gear: scenario {_SCENARIO} not found (the package is incomplete: reinstall it); skipped")
        return []
    d = out / "landing_gear"
    d.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    s = load_scenario(_SCENARIO)
    if quick:
        s.experiment.t_end = 1.2
    r = run_scenario(s, out_dir=d / "take_off")
    files += [p for p in (d / "take_off").iterdir()]
    gear, tyre = s.fmus["gear"], s.fmus["tyre"]
    a, c = float(tyre.params["a"]), float(tyre.params["c"])
    e, I_z = float(gear.params["e"]), float(gear.params["I_z"])
    alpha = math.sqrt(2 * a * c * (e * e + a * a / 3) / I_z)
    say(f"landing gear (delay tyre, take-off run): {r.status}; {r.steps} steps in {r.wall_s:.1f} s; "
        f"speed {r['gear.v'][0]:.3g} -> {r['gear.v'][-1]:.3g} m/s, max |psi| = {np.max(np.abs(r['gear.psi'])):.3g} rad")
    # the verdict of the same gear at constant speed (no acceleration), along its speed
    data = _constant_speed(s)
    steps = [2e-3] if quick else [1e-3, 5e-4]
    v = shimmy_verdict(data, "gear.v_0", 0.5, 0.8, steps=steps, analytic=False, base_dir=_SCENARIO.parent,
                       max_runs=5 if quick else 10, xtol=0.01 if quick else None)
    vd = v.to_dict()
    files.append(_json(d / "verdict.json", vd))
    V_of = 1.0 / (2 * a * alpha)
    onset = v.onset
    ext = (vd.get("step_convergence") or {}).get("extrapolated")
    n = 40 if quick else 160
    chart = stability_chart("delay-tyre", ("V", 0.05, 0.5, n), ("L", 0.5, 6.0, n), {"a": a, "c": c, "I_A": I_z})
    files.append(_json(d / "delay_tyre_chart.json", chart.to_dict()))
    plt = _mpl()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 5.2))
    cnt = np.asarray(chart.unstable_count)      # shape (len(L), len(V)), as plots.plot_chart draws it
    ax1.pcolormesh(chart.x_values, chart.y_values, (cnt > 0).astype(float), cmap="Reds", vmin=0, vmax=2.5,
                   shading="nearest")
    for cv in chart.curves:
        ax1.plot(cv["x"], cv["y"], "k-", lw=0.8)
    ax1.axhline(e / a, color="0.4", ls=":", lw=1)
    vr = r["gear.v"]
    ax1.plot([vr[0] * V_of, vr[-1] * V_of], [e / a] * 2, color="tab:blue", lw=4, alpha=0.5, label="take-off run")
    if onset is not None:
        ax1.plot([onset * V_of], [e / a], "o", color="tab:green", ms=9,
                 label=f"co-simulation verdict V = {onset * V_of:.4f}" + (f" (extrap. {ext * V_of:.4f})" if ext else ""))
    ax1.set_xlabel("V = v / (2 a alpha)")
    ax1.set_ylabel("L = e / a")
    ax1.set_title("delay tyre: analytic chart (shaded: unstable) and the co-simulated onset")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(r.time, r["gear.psi"], lw=0.7, label="psi [rad]")
    ax2.set_xlabel("t [s]")
    ax2.set_ylabel("fork angle psi [rad]")
    ax3 = ax2.twinx()
    ax3.plot(r.time, r["gear.v"] * V_of, color="tab:red", lw=1, label="V(t)")
    if onset is not None:
        ax3.axhline(onset * V_of, color="tab:green", ls="--", lw=1)
    ax3.set_ylabel("V (red); onset (green dashed)")
    ax2.set_title("take-off run through the shimmy band (Gauss-Seidel, FMUs)")
    fig.tight_layout()
    png = d / "landing_gear.png"
    fig.savefig(png, dpi=120)
    plt.close(fig)
    files.append(png)
    if onset is not None:
        say(f"  verdict (constant speed): onset v = {onset:.4g} m/s (V = {onset * V_of:.4f})"
            + (f", extrapolated to step 0: V = {ext * V_of:.4f}" if ext else "")
            + "; analytic first boundary of the rigid-strut castering wheel at L = "
            f"{e / a:.3g}: see {png.name}")
    else:
        say(f"  verdict: {v.message}")
    return files


def _constant_speed(s) -> dict:
    """The scenario as a dict with the take-off acceleration removed (a_x = 0) for the verdict."""
    import tomllib

    data = tomllib.loads(_SCENARIO.read_text(encoding="utf-8"))
    data["fmus"]["gear"]["params"] = dict(data["fmus"]["gear"]["params"], a_x=0.0)
    data["experiment"]["t_end"] = 2.0
    data["record"] = ["gear.psi"]
    return data


def _json(path: Path, data) -> Path:
    path.write_text(json.dumps(data, indent=2, default=float))
    return path
