"""``shimmy-fmu demo``: the main job with defaults.

Writes into the output folder, each file as soon as it is computed:

* ``rigid_wheel_chart.png`` / ``.json``: Figure 2's stability chart (caster length l against
  towing speed v) of the rigid wheel with torsional damping at the king pin;
* ``rigid_wheel_hopf.json``: the Hopf point at the critical caster length (Eq. 3) without damping,
  with its first Lyapunov coefficient (subcritical, as the paper says);
* further sections for every other model that is installed (see :data:`SECTIONS`);
* ``reports/<model>/index.html`` (+ ``report.md``, ``report.json``, figures): the stability reports of
  the rigid wheel, the creep tyre and the delay tyre (:mod:`.stability_report`);
* ``summary.txt``: a short text summary of everything above.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable

from shimmy_fmu.analysis import hopf_normal_form, stability_boundaries, stability_chart
from shimmy_fmu.analysis.results import jsonable
from shimmy_fmu.equations import get_model

from .eq17_report import eq17_section
from .plots import plot_chart
from .torus_plots import torus_section
from .stability_report import demo_section as stability_reports_section


def _units(model) -> dict[str, str]:
    u = {n: p.unit for n, p in model.parameters.items()}
    u.update({n: a.unit for n, a in model.aliases.items()})
    return u


def _write_json(path: Path, data) -> Path:
    path.write_text(json.dumps(jsonable(data), indent=2))
    return path


def rigid_wheel_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """Figure 2 (rigid wheel): chart over (v, l) with damping, and the undamped Hopf point."""
    model = get_model("rigid-wheel")
    files = []
    damped = {"d_psi": 0.1}
    n = 30 if quick else 120
    chart = stability_chart(model, ("v", 0.1, 10.0, n), ("l", 0.01, 0.3, n), damped)
    files.append(_write_json(out / "rigid_wheel_chart.json", chart.to_dict()))
    plot_chart(chart, out / "rigid_wheel_chart.png", units=_units(model),
               title="rigid-wheel: straight rolling, torsional damping d_psi = 0.1 N m s/rad (Fig. 2)")
    files.append(out / "rigid_wheel_chart.png")
    vals = model.resolve({})
    l_cr = vals["R"] * math.sqrt(1.5 * vals["m_w"] / vals["m_c"])
    bnd = stability_boundaries(model, "l", 0.2 * l_cr, 3 * l_cr)
    hopf = hopf_normal_form(model, "l", l_cr)
    files.append(_write_json(out / "rigid_wheel_hopf.json", {"boundary": bnd.to_dict(), "hopf": hopf.to_dict()}))
    say(f"rigid-wheel (Sec. 3): critical caster length l_cr = {hopf.value:.10g} m "
        f"(Eq. 3, R*sqrt(3 m_w/(2 m_c)) = {l_cr:.10g} m), shimmy frequency {hopf.omega:.6g} rad/s; "
        f"l1 = {hopf.l1:.4g} -> {hopf.criticality}; unstable cycle for l {hopf.cycle_side} l_cr with "
        f"psi amplitude ~ {hopf.amplitude_coefficient:.4g} sqrt(|l - l_cr|)")
    stable = int((chart.unstable_count == 0).sum())
    say(f"  chart over v in [0.1, 10] m/s, l in [0.01, 0.3] m with d_psi = 0.1: {stable} of "
        f"{chart.unstable_count.size} grid points stable")
    return files


def creep_tyre_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """Sec. 4 (creep tyre): l_cr = a + sigma (Eq. 10) without damping; speed-dependent boundary
    with contact damping (chart over v, l)."""
    model = get_model("creep-tyre")
    vals = model.resolve({})
    l_cr = vals["a"] + vals["sigma"]
    hopf = hopf_normal_form(model, "l", l_cr)
    damped = {"kappa": 200.0}
    n = 30 if quick else 120
    chart = stability_chart(model, ("v", 0.1, 15.0, n), ("l", 0.05, 0.3, n), damped)
    files = [_write_json(out / "creep_tyre_chart.json", chart.to_dict())]
    plot_chart(chart, out / "creep_tyre_chart.png", units=_units(model),
               title="creep-tyre: straight rolling with contact damping kappa = 200 N s/m2 (Sec. 4, Fig. 2)")
    files.append(out / "creep_tyre_chart.png")
    files.append(_write_json(out / "creep_tyre_hopf.json", hopf.to_dict()))
    say(f"creep-tyre (Sec. 4): l_cr = {hopf.value:.10g} m (Eq. 10, a + sigma = {l_cr:.10g} m), "
        f"omega = {hopf.omega:.6g} rad/s, l1 = {hopf.l1:.4g} -> {hopf.criticality} (undamped)")
    return files


def delay_tyre_section(out: Path, say: Callable[[str], None], quick: bool = False) -> list[Path]:
    """Sec. 5 (memory tyre): Figure 5's chart in (V, L) with every lobe in the window, the frequency
    along the boundaries and the criticality of the Hopf bifurcations; the double-Hopf points
    (the paper's P among them); Figure 6's charts with tread damping."""
    import numpy as np

    from shimmy_fmu.analysis import codim2_points

    model = get_model("delay-tyre")
    files = []
    # criticality from the DDE Hopf normal form at 25 points per boundary curve
    n = 80 if quick else 400
    chart = stability_chart(model, ("V", 0.02, 1.0, n), ("L", 0.0, 10.0, n), options={"criticality": 4 if quick else 25})
    crit = np.concatenate([np.asarray(c.get("criticality", []), dtype=object) for c in chart.curves])
    n_sub, sub = int(np.sum(crit == "subcritical")), int(np.sum(crit != "degenerate"))
    files.append(_write_json(out / "delay_tyre_chart.json", chart.to_dict()))
    plot_chart(chart, out / "delay_tyre_chart.png", units=_units(model),
               title="delay-tyre: stability chart and vibration frequencies (Fig. 5)")
    files.append(out / "delay_tyre_chart.png")
    pts = codim2_points(model, ("V", 0.02, 1.0), ("L", 0.0, 10.0))
    files.append(_write_json(out / "delay_tyre_codim2.json", {"points": [p.to_dict() for p in pts]}))
    P = min(pts, key=lambda p: abs(p.values["V"] - 0.1319)) if pts else None
    lobes = len({c.get("lobe") for c in chart.curves})
    say(f"delay-tyre (Sec. 5): {lobes} boundary families in V in [0.02, 1], L in [0, 10] (L = 1 and the lobes "
        f"V -> 1/(2 j pi)); {n_sub} of {sub} non-degenerate boundary points subcritical; {len(pts)} double-Hopf points")
    if P is not None:
        say(f"  point P: V = {P.values['V']:.6g}, L = {P.values['L']:.6g}, omega1/alpha = "
            f"{P.extra.get('omega1_over_alpha', float('nan')):.5g}, omega2/alpha = "
            f"{P.extra.get('omega2_over_alpha', float('nan')):.5g} (paper: V = 0.1319, one frequency somewhat "
            f"above alpha, one near alpha/2)")
    for kappa in (0.02,) if quick else (0.005, 0.01, 0.02, 0.05):
        ch = stability_chart(model, ("V", 0.02, 1.0, n // 2), ("L", 0.0, 10.0, n // 2), {"kappa": kappa})
        name = f"delay_tyre_chart_kappa{kappa:g}"
        files.append(_write_json(out / f"{name}.json", ch.to_dict()))
        plot_chart(ch, out / f"{name}.png", units=_units(model),
                   title=f"delay-tyre with tread damping kappa = {kappa:g} (Fig. 6)")
        files.append(out / f"{name}.png")
        say(f"  kappa = {kappa:g}: {int((ch.unstable_count > 0).sum())} of {ch.unstable_count.size} grid points "
            f"unstable")
    return files


#: (model name, section function); a section runs only if its model is registered
SECTIONS: list[tuple[str, Callable[..., list[Path]]]] = [
    ("rigid-wheel", rigid_wheel_section),
    ("creep-tyre", creep_tyre_section),
    ("delay-tyre", delay_tyre_section),
    ("delay-tyre-eq17", eq17_section),
    ("delay-tyre", torus_section),
    ("rigid-wheel", stability_reports_section),   # the three HTML/Markdown/JSON stability reports
]


def run_demo(out: Path, quick: bool = False) -> list[Path]:
    """Run every section into ``out`` and write ``summary.txt``; return the files written.
    ``quick`` uses coarse grids (for tests); the results are then less resolved, not different."""
    from shimmy_fmu.equations import model_names
    out.mkdir(parents=True, exist_ok=True)
    lines: list[str] = ["shimmy-fmu demo (Stépán 1998, Delay, nonlinear oscillations and shimmying wheels)", ""]
    summary = out / "summary.txt"

    def say(text: str) -> None:
        lines.append(text)
        summary.write_text("\n".join(lines) + "\n")  # written as we go

    files: list[Path] = []
    for name, section in SECTIONS:
        if name in model_names():
            files += section(out, say, quick)
    from .landing_gear import landing_gear_section  # co-simulated nose gear through the shimmy band
    files += landing_gear_section(out, say, quick)
    say("")
    return files + [summary]
