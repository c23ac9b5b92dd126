"""``shimmy-fmu demo``: the main job with defaults.

Writes into the output folder, each file as soon as it is computed:

* ``rigid_wheel_chart.png`` / ``.json``: Figure 2's stability chart (caster length l against
  towing speed v) of the rigid wheel with torsional damping at the king pin;
* ``rigid_wheel_hopf.json``: the Hopf point at the critical caster length (Eq. 3) without damping,
  with its first Lyapunov coefficient (subcritical, as the paper says);
* further sections for every other model that is installed (see :data:`SECTIONS`);
* ``reports/<model>/index.html`` (+ ``report.md``, ``report.json``, figures): the stability reports of
  the rigid wheel, the creep tyre and the delay tyre (:mod:`.stability_report`);
* ``landing_gear/``: the nose gear's take-off run, co-simulated with FMUs, and its shimmy verdict;
* ``summary.txt``: a short text summary of everything above, with the time each step took.

The steps are independent, so they run in parallel processes (one per core; a progress line on
stderr as each finishes, ``summary.txt`` rewritten in step order as they come in).  Three levels:
``quick`` (coarse grids: tests), the default (a first look: every result of ``full`` except the
delay tyre's tread-damping charts, of which it draws one, κ = 0.02, instead of four) and ``full``
(``demo --full``).  The numbers the summary prints (critical lengths, frequencies, l1, the
double-Hopf point P, the co-simulated onset) are the same in the default and in ``full``.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

from shimmy_fmu.analysis import hopf_normal_form, stability_boundaries, stability_chart
from shimmy_fmu.analysis.results import jsonable
from shimmy_fmu.equations import get_model

from .eq17_report import eq17_section
from .plots import plot_chart
from .torus_plots import torus_section
from .stability_report import DEMO_MODELS, demo_report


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


def delay_tyre_section(out: Path, say: Callable[[str], None], quick: bool = False, full: bool = False) -> list[Path]:
    """Sec. 5 (memory tyre): Figure 5's chart in (V, L) with every lobe in the window, the frequency
    along the boundaries and the criticality of the Hopf bifurcations; the double-Hopf points
    (the paper's P among them); Figure 6's charts with tread damping (``full``: κ = 0.005, 0.01,
    0.02, 0.05; otherwise κ = 0.02)."""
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
    for kappa in (0.005, 0.01, 0.02, 0.05) if full and not quick else (0.02,):
        ch = stability_chart(model, ("V", 0.02, 1.0, n // 2), ("L", 0.0, 10.0, n // 2), {"kappa": kappa})
        name = f"delay_tyre_chart_kappa{kappa:g}"
        files.append(_write_json(out / f"{name}.json", ch.to_dict()))
        plot_chart(ch, out / f"{name}.png", units=_units(model),
                   title=f"delay-tyre with tread damping kappa = {kappa:g} (Fig. 6)")
        files.append(out / f"{name}.png")
        say(f"  kappa = {kappa:g}: {int((ch.unstable_count > 0).sum())} of {ch.unstable_count.size} grid points "
            f"unstable")
    return files


#: (step name, model it needs, section function): a step runs only if its model is registered;
#: the stability reports are one step per model (:data:`.stability_report.DEMO_MODELS`)
SECTIONS: list[tuple[str, str, Callable[..., list[Path]]]] = [
    ("rigid-wheel", "rigid-wheel", rigid_wheel_section),
    ("creep-tyre", "creep-tyre", creep_tyre_section),
    ("delay-tyre", "delay-tyre", delay_tyre_section),
    ("delay-tyre-eq17", "delay-tyre-eq17", eq17_section),
    ("delay-tyre torus", "delay-tyre", torus_section),
    *[(f"report {m}", m, (lambda m: lambda out, say, quick: demo_report(m, out, say, quick))(m)) for m in DEMO_MODELS],
    ("landing gear", "delay-tyre", None),       # landing_gear_section, imported when it runs
]

#: steps started first (they take longest), so that the processes finish together
_LONG_FIRST = ("delay-tyre", "report delay-tyre", "report rigid-wheel", "landing gear", "report creep-tyre",
               "delay-tyre torus")


def _section(name: str):
    for n, _, fn in SECTIONS:
        if n == name:
            if fn is None:
                from .landing_gear import landing_gear_section  # co-simulated nose gear through the shimmy band
                return landing_gear_section
            return fn
    raise KeyError(name)


def _run_step(name: str, out: str, quick: bool, full: bool) -> tuple[str, list[str], list[str], float, str]:
    """One step (in a worker process): (name, its summary lines, files, seconds, error or "")."""
    lines: list[str] = []
    t0 = time.perf_counter()
    try:
        fn = _section(name)
        kw = {"full": full} if fn is delay_tyre_section else {}
        files = fn(Path(out), lines.append, quick, **kw)
        err = ""
    except Exception as exc:  # noqa: BLE001 - one failed step is reported; the others go on
        files, err = [], f"{type(exc).__name__}: {exc}"
    return name, lines, [str(f) for f in files], time.perf_counter() - t0, err


def _pool(n: int):
    import concurrent.futures as cf
    import multiprocessing as mp

    # fork where there is one (Linux): the workers start with the parent's imports, no re-import
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=ctx)


def run_demo(out: Path, quick: bool = False, full: bool = False, workers: int | None = None,
             progress: Callable[[str], None] | None = None) -> list[Path]:
    """Run every step into ``out`` and write ``summary.txt``; return the files written.

    Args:
        out: the output folder (created).
        quick: coarse grids (tests): the results are then less resolved, not different.
        full: every chart of the paper at full resolution (the default is a first look; see the
            module docstring).
        workers: processes (default: the machine's cores; 1 runs every step in this process).
        progress: called with one line per finished step (default: print to stderr).

    Raises:
        AnalysisError: a step failed (after every other step has written its results; the
            summary names the failed step and its error).
    """
    from shimmy_fmu.equations import model_names
    from shimmy_fmu.errors import AnalysisError

    t_start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    summary = out / "summary.txt"
    if progress is None:
        def progress(text: str) -> None:
            print(f"shimmy-fmu demo: {text}", file=sys.stderr, flush=True)
    have = set(model_names())
    steps = [n for n, m, _ in SECTIONS if m in have]
    order = sorted(steps, key=lambda n: _LONG_FIRST.index(n) if n in _LONG_FIRST else len(_LONG_FIRST))
    n_proc = max(1, min(len(steps), workers or os.cpu_count() or 1))
    level = "quick" if quick else "full" if full else "first look (demo --full: every chart)"
    head = ["shimmy-fmu demo (Stépán 1998, Delay, nonlinear oscillations and shimmying wheels)",
            f"level: {level}; {len(steps)} steps on {n_proc} process{'es' if n_proc > 1 else ''}", ""]
    done: dict[str, tuple] = {}

    def write_summary(final: bool = False) -> None:
        lines = list(head)
        for n in steps:                                 # step order, whatever order they finished in
            if n in done:
                _, said, _, sec, err = done[n]
                lines += said + ([f"  FAILED: {err}"] if err else []) + [f"  [{n}: {sec:.1f} s]"]
        if final:
            lines += ["", f"total: {time.perf_counter() - t_start:.1f} s wall"]
        summary.write_text("\n".join(lines) + "\n")   # written as the steps come in

    def finish(res) -> None:
        done[res[0]] = res
        write_summary()
        progress(f"[{len(done)}/{len(steps)}] {res[0]}: {res[3]:.1f} s" + (f" FAILED ({res[4]})" if res[4] else ""))

    write_summary()
    progress(f"{len(steps)} steps on {n_proc} process{'es' if n_proc > 1 else ''} into {out}/ ({level})")
    if n_proc == 1:
        for n in order:
            finish(_run_step(n, str(out), quick, full))
    else:
        import concurrent.futures as cf
        with _pool(n_proc) as pool:
            futs = [pool.submit(_run_step, n, str(out), quick, full) for n in order]
            for f in cf.as_completed(futs):
                finish(f.result())
    write_summary(final=True)
    failed = [(n, done[n][4]) for n in steps if done[n][4]]
    if failed:
        raise AnalysisError("demo: " + "; ".join(f"step '{n}' failed: {e}" for n, e in failed)
                            + f" (the other steps' results are in {out}/, see {summary})")
    files = [Path(f) for n in steps for f in done[n][2]]
    return files + [summary]
