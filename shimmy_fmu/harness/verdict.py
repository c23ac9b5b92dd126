r"""The shimmy verdict of a co-simulation scenario: from which parameter value the wheel shimmies.

:func:`shimmy_verdict` runs a scenario (:mod:`.scenario`) at values of one FMU parameter, measures
the **growth rate** of the oscillation of a recorded signal (default: the first recorded
variable, e.g. the caster angle), brackets the sign change of the growth rate in the given range
and refines it, and reports the onset with its uncertainty, at two macro steps.

Growth rate
-----------
Near a Hopf point the response to a small perturbation is y(t) ≈ A e^{σt} cos(ωt + φ) + d(t) once
the faster modes have decayed (d: an offset or a slow drift of a real mode).  With the extrema
y_k at t_k (each refined by a parabola through its three samples), the amplitudes
a_k = |y_k − (y_{k−1} + y_{k+1})/2| cancel an offset and a linear drift and equal
A e^{σ t_k}(1 + cosh(σT/2)) (T the period: the same factor for every k), so σ is the slope of the
least-squares line through (t_k, ln a_k), and its standard error is the fit error
(:func:`growth_rate`).  The first quarter of the run is skipped (transient of the other modes).

Onset
-----
The growth rates at LO and HI must differ in sign (else ``onset`` is None with the reason).  The
bracket is refined by the secant (regula falsi with the Illinois safeguard: a point is kept at
most twice, then its rate is halved) until the rate at the new point is within twice its fit error
of zero, the bracket is narrower than ``xtol`` or ``max_runs`` runs were made.  The onset is the
zero of the line through the last bracket; its uncertainty combines (root sum of squares) the fit
errors propagated through that line and the interpolation error (the distance between the linear
and the quadratic zero through the last three points).

Step convergence: the search is repeated at the second macro step (by default h/2, starting from a
narrow bracket around the first onset); the verdict reports both onsets and their difference; a
one-step coupling delay (Jacobi, or Gauss–Seidel with direct feedthrough) is first order in h, so
the difference estimates the error of the finer one, and ``step_convergence["extrapolated"]`` is
the Richardson value (h1 o(h2) − h2 o(h1))/(h1 − h2) for that first-order error (its uncertainty
propagates the fit errors only; the O(h²) remainder is not known from two steps).  Measured on the
delay tyre (Gauss–Seidel, L = 3): +2.26 % at 1 ms, +1.16 % at 0.5 ms, extrapolated +0.06 %.

A run whose coupling is flagged too coarse by the master (:mod:`.cosim`, the ``[coarse-step]``
warning) gives **no verdict**: the result's status is "error" and it names the step to use.

Comparison with the analysis: where the scenario couples one of our tyres (``creep-tyre`` or
``delay-tyre``, built from ``model``) to the ``caster-vehicle`` and varies a parameter the analysis
knows, :func:`analytic_onset` computes the in-process boundary
(:func:`shimmy_fmu.analysis.stability_boundaries`) of the same wheel and the verdict reports both.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence

import numpy as np

from shimmy_fmu.errors import ParameterError

# -- growth rate of an oscillation ------------------------------------------------------------------


@dataclass
class GrowthRate:
    """The growth rate σ [1/s] of the oscillation envelope of a signal and its fit error.

    Attributes:
        rate, rate_error: σ and its standard error (least squares on the log amplitudes) [1/s].
        omega: angular frequency from the mean half-period [rad/s].
        n_cycles: half-cycles used.
        status: "ok" or a message (too few oscillations, non-finite data).
    """

    rate: float
    rate_error: float
    omega: float | None
    n_cycles: int
    status: str = "ok"


def _extrema(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Times and values of the local extrema of y, each refined by the parabola through its samples."""
    d = np.diff(y)
    idx = np.flatnonzero((d[:-1] * d[1:] < 0)) + 1
    if len(idx) == 0:
        return np.array([]), np.array([])
    y0, y1, y2 = y[idx - 1], y[idx], y[idx + 1]
    den = y0 - 2 * y1 + y2
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den != 0, 0.5 * (y0 - y2) / den, 0.0)
    off = np.clip(off, -0.5, 0.5)
    dt = t[idx + 1] - t[idx]
    te = t[idx] + off * dt
    ye = y1 - 0.25 * (y0 - y2) * off
    return te, ye


def growth_rate(t: Sequence[float], y: Sequence[float], *, skip: float = 0.25, min_cycles: int = 6) -> GrowthRate:
    """Fit the growth rate of the oscillation envelope of ``y(t)`` (see the module docstring).

    Args:
        t, y: samples (uniform or not), at least a few samples per half-period.
        skip: fraction of the time span skipped at the start (the transient).
        min_cycles: fewest half-cycles that make a fit.

    Returns:
        :class:`GrowthRate`; ``status`` says why there is no fit (rate NaN) when there is none.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) != len(y) or len(t) < 8:
        return GrowthRate(math.nan, math.nan, None, 0, f"{len(t)} samples are too few for a growth-rate fit")
    if not np.all(np.isfinite(y)):
        return GrowthRate(math.nan, math.nan, None, 0, "the signal is not finite (the run diverged)")
    keep = t >= t[0] + skip * (t[-1] - t[0])
    te, ye = _extrema(t[keep], y[keep])
    if len(te) < min_cycles + 1:
        return GrowthRate(math.nan, math.nan, None, max(len(te) - 1, 0),
                          f"only {len(te)} extrema after the first {skip:.0%} of the run: too few oscillations "
                          f"for a growth rate; run longer (t_end) or perturb the wheel")
    # three consecutive extrema: y_k − (y_{k−1} + y_{k+1})/2 cancels an offset and a linear drift
    # (a slow real mode excited with the oscillation); for A e^{σt} cos(ωt) it is A_k (1 + cosh(σT/2)),
    # a constant factor times the envelope at t_k, so the slope of its logarithm is σ
    amp = np.abs(ye[1:-1] - 0.5 * (ye[:-2] + ye[2:]))
    tm = te[1:-1]
    ok = amp > 0
    amp, tm = amp[ok], tm[ok]
    if len(amp) < min_cycles:
        return GrowthRate(math.nan, math.nan, None, len(amp), "the oscillation has zero amplitude")
    la = np.log(amp)
    A = np.column_stack([tm - tm.mean(), np.ones_like(tm)])
    coef, res, *_ = np.linalg.lstsq(A, la, rcond=None)
    n = len(la)
    resid = la - A @ coef
    s2 = float(resid @ resid) / max(n - 2, 1)
    err = math.sqrt(s2 / float(((tm - tm.mean()) ** 2).sum()))
    omega = math.pi / float(np.mean(np.diff(te))) if len(te) > 1 else None
    return GrowthRate(float(coef[0]), err, omega, n)


# -- one run ------------------------------------------------------------------------------------------


@dataclass
class RunRate:
    """The growth rate of one co-simulation run at one parameter value and macro step."""

    value: float
    step: float
    rate: float
    rate_error: float
    omega: float | None
    status: str               # "ok", "coarse-step" (the master's warning), "error" (the run failed or no fit)
    message: str = ""
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0


def run_rate(scenario: str | os.PathLike | Mapping, vary: str, value: float, step: float, *,
             signal: str | None = None, base_dir=None, allowed_dirs=None, cache_dir=None) -> RunRate:
    """Run ``scenario`` with ``vary`` = ``value`` at macro step ``step`` and fit the growth rate of
    ``signal`` (default: the first recorded variable).  Never raises for a failed run: the
    result's status says what happened (bad scenarios raise :class:`~.scenario.ScenarioError`)."""
    from .cosim import run_scenario
    from .scenario import Scenario, load_scenario

    if isinstance(scenario, Scenario):     # loaded once by the caller: a copy with the value set
        s = scenario.with_values({vary: float(value)})
    else:
        s = load_scenario(scenario, {vary: float(value)}, base_dir=base_dir, allowed_dirs=allowed_dirs,
                          cache_dir=cache_dir)
    s.experiment.step = float(step)
    if s.experiment.output_interval is not None and s.experiment.output_interval < step:
        s.experiment.output_interval = None
    sig = signal or (s.record[0] if s.record else None)
    if sig is None:
        raise ParameterError("the scenario records no variable; give `record` in the scenario or --signal FMU.VAR")
    r = run_scenario(s)
    if r.status == "error":
        return RunRate(value, step, math.nan, math.nan, None, "error", r.message, list(r.warnings), r.wall_s)
    if r.extra.get("coarse_step"):
        msg = next((w for w in r.warnings if "[coarse-step]" in w), "coupling too coarse")
        return RunRate(value, step, math.nan, math.nan, r.extra.get("omega"), "coarse-step", msg,
                       list(r.warnings), r.wall_s)
    g = growth_rate(r.time, r[sig])
    if g.status != "ok":
        return RunRate(value, step, math.nan, math.nan, g.omega, "error", f"{sig}: {g.status}", list(r.warnings),
                       r.wall_s)
    return RunRate(value, step, g.rate, g.rate_error, g.omega, "ok", "", list(r.warnings), r.wall_s)


# -- the verdict --------------------------------------------------------------------------------------


@dataclass
class OnsetSearch:
    """The onset found at one macro step (or why there is none)."""

    step: float
    onset: float | None
    uncertainty: float | None
    runs: list[RunRate]
    reason: str = ""


@dataclass
class Verdict:
    """The shimmy verdict (JSON contract of issue 10 sec. 9 in :meth:`to_dict`).

    Attributes:
        status: "ok", "warning" (a verdict, with warnings) or "error" (no verdict: ``message``).
        message: one sentence; with the remedy where there is one.
        parameter: the varied "fmu.name"; range: (lo, hi).
        onset: the onset at the finest step (None: no sign change, ``reason`` says why).
        uncertainty: its uncertainty (fit and interpolation; see the module docstring).
        searches: one :class:`OnsetSearch` per macro step.
        step_convergence: steps, onsets, their difference and relative difference.
        analytic: the in-process boundary of the same wheel (None if the analysis does not know it).
        warnings: every warning of the runs (deduplicated) and of the verdict.
    """

    status: str
    message: str
    parameter: str
    range: tuple[float, float]
    onset: float | None
    uncertainty: float | None
    searches: list[OnsetSearch]
    step_convergence: dict | None
    analytic: dict | None
    warnings: list[str]
    reason: str = ""

    @property
    def growth(self) -> list[list[float]]:
        """[[value, rate, rate_error], ...] of the finest step's runs, sorted by value."""
        if not self.searches:
            return []
        rs = sorted((r for r in self.searches[-1].runs if r.status == "ok"), key=lambda r: r.value)
        return [[r.value, r.rate, r.rate_error] for r in rs]

    def to_dict(self) -> dict:
        """{"onset", "uncertainty", "parameter", "growth", "step_convergence", "warnings", ...}."""
        d = {"onset": self.onset, "uncertainty": self.uncertainty, "parameter": self.parameter,
             "growth": self.growth, "step_convergence": self.step_convergence, "warnings": list(self.warnings),
             "status": self.status, "message": self.message, "range": list(self.range)}
        if self.onset is None:
            d["reason"] = self.reason or self.message
        d["analytic"] = self.analytic
        d["runs"] = [{"step": s.step, "onset": s.onset, "uncertainty": s.uncertainty,
                      "growth": [[r.value, r.rate, r.rate_error, r.status] for r in s.runs]} for s in self.searches]
        return d


Evaluator = Callable[[list[float], float], list[RunRate]]


def _zero_of_line(a: RunRate, b: RunRate) -> float:
    return a.value - a.rate * (b.value - a.value) / (b.rate - a.rate)


def find_onset(evaluate: Evaluator, lo: float, hi: float, step: float, *, xtol: float, max_runs: int = 10,
               initial: Sequence[RunRate] = ()) -> OnsetSearch:
    """Bracket and refine the sign change of the growth rate in [lo, hi] at one macro step.

    Args:
        evaluate: ``evaluate(values, step) -> [RunRate, ...]`` (serial or on Dask, see :mod:`.sweep`).
        lo, hi: the range; xtol: stop when the bracket is narrower.
        max_runs: runs at most (the two ends included).
        initial: runs already made at this step (reused).

    Returns:
        :class:`OnsetSearch` (``onset`` None and ``reason`` when there is no sign change or a run failed).
    """
    runs = list(initial)
    have = {r.value: r for r in runs}
    need = [v for v in (lo, hi) if v not in have]
    for r in evaluate(need, step) if need else []:
        runs.append(r)
        have[r.value] = r
    a, b = have[lo], have[hi]
    for r in (a, b):
        if r.status != "ok":
            return OnsetSearch(step, None, None, runs, f"the run at {r.value:g} gave no growth rate: {r.message}")
    if a.rate == 0 or b.rate == 0 or (a.rate > 0) == (b.rate > 0):
        return OnsetSearch(step, None, None, runs,
                           f"no sign change of the growth rate in [{lo:g}, {hi:g}]: {a.rate:+.4g} ± {a.rate_error:.2g} "
                           f"1/s at {lo:g}, {b.rate:+.4g} ± {b.rate_error:.2g} 1/s at {hi:g}; widen the range")
    kept = [0, 0]        # Illinois: how often each end was kept
    fa, fb = a.rate, b.rate
    last = None
    while len(runs) < max_runs and abs(b.value - a.value) > xtol:
        x = a.value - fa * (b.value - a.value) / (fb - fa)
        w = b.value - a.value
        x = min(max(x, a.value + 0.02 * w), b.value - 0.02 * w)
        r = evaluate([x], step)[0]
        runs.append(r)
        if r.status != "ok":
            return OnsetSearch(step, None, None, runs, f"the run at {x:g} gave no growth rate: {r.message}")
        last = r
        if abs(r.rate) <= 2 * r.rate_error:
            # as close as the fit can tell: keep the bracket around it
            if (r.rate > 0) == (a.rate > 0):
                a, fa = r, r.rate
            else:
                b, fb = r, r.rate
            break
        if (r.rate > 0) == (a.rate > 0):
            a, fa = r, r.rate
            kept[1] += 1
            kept[0] = 0
            if kept[1] >= 2:
                fb *= 0.5
        else:
            b, fb = r, r.rate
            kept[0] += 1
            kept[1] = 0
            if kept[0] >= 2:
                fa *= 0.5
    x0 = _zero_of_line(a, b)
    slope = (b.rate - a.rate) / (b.value - a.value)
    wa = (b.value - x0) / (b.value - a.value)
    fit = math.hypot(wa * a.rate_error, (1 - wa) * b.rate_error) / abs(slope)
    interp = 0.0
    ok = sorted((r for r in runs if r.status == "ok"), key=lambda r: abs(r.value - x0))[:3]
    if len(ok) == 3:
        xs = np.array([r.value for r in ok])
        ys = np.array([r.rate for r in ok])
        if len(set(xs)) == 3:
            c2 = np.polyfit(xs - x0, ys, 2)
            roots = np.roots(c2)
            roots = roots[np.isreal(roots)].real
            if len(roots):
                interp = float(np.min(np.abs(roots)))
                interp = min(interp, abs(b.value - a.value))
    if last is None and abs(b.value - a.value) > xtol:
        interp = max(interp, 0.5 * abs(b.value - a.value))
    return OnsetSearch(step, float(x0), float(math.hypot(fit, interp)), runs)


def analytic_onset(scenario: str | os.PathLike | Mapping, vary: str, lo: float, hi: float, *, base_dir=None) -> dict | None:
    """The in-process stability boundary of the scenario's wheel in [lo, hi], where the analysis
    knows it: one of our tyre models (``model`` = creep-tyre / delay-tyre, kind tyre) on the
    ``caster-vehicle``, varying a parameter of either.  The analysis parameters are the union of the
    tyre's build parameters and the vehicle's build parameters and start values (the two
    declarations share the names I_A, l, v).  Returns None when the scenario is not such a pair.
    ``scenario`` may be a loaded :class:`~.scenario.Scenario` (not loaded again)."""
    from .scenario import Scenario, load_scenario

    s = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, base_dir=base_dir)
    tyres = [f for f in s.fmus.values() if f.model in ("creep-tyre", "delay-tyre") and f.kind == "tyre"]
    cars = [f for f in s.fmus.values() if f.model == "caster-vehicle"]
    if len(tyres) != 1 or len(cars) != 1 or len(s.fmus) != 2:
        return None
    tyre, car = tyres[0], cars[0]
    fmu, _, name = vary.partition(".")
    if fmu not in (tyre.name, car.name):
        return None
    params: dict[str, float] = {}
    for src in (tyre.params, car.params, car.start):
        for k, v in src.items():
            if k in ("psi_0", "Omega_0", "n_points"):
                continue
            params[k] = float(v)
    params.pop(name, None)
    from shimmy_fmu.analysis import stability_boundaries

    try:
        b = stability_boundaries(tyre.model, name, float(lo), float(hi), params)
    except Exception as exc:   # the analysis does not know this parameter: no comparison
        return {"model": tyre.model, "onset": None, "message": f"{type(exc).__name__}: {exc}"}
    xs = [c.value for c in b.crossings]
    return {"model": tyre.model, "parameters": params, "onsets": xs, "onset": xs[0] if xs else None,
            "omega": [c.extra.get("omega_per_second", c.omega) for c in b.crossings],
            "direction": [c.direction for c in b.crossings], "status": b.status}


def serial_evaluator(scenario, vary: str, *, signal=None, base_dir=None, allowed_dirs=None) -> Evaluator:
    """``evaluate(values, step)`` running each value in this process, in order."""
    def evaluate(values, step):
        return [run_rate(scenario, vary, v, step, signal=signal, base_dir=base_dir, allowed_dirs=allowed_dirs)
                for v in values]
    return evaluate


def shimmy_verdict(scenario: str | os.PathLike | Mapping, vary: str, lo: float, hi: float,
                   steps: Sequence[float] | None = None, *, signal: str | None = None, xtol: float | None = None,
                   max_runs: int = 10, evaluator: Evaluator | None = None, analytic: bool = True,
                   base_dir=None, allowed_dirs=None) -> Verdict:
    """The shimmy verdict of ``scenario`` along ``vary`` ("fmu.name") in [lo, hi] (module docstring).

    Args:
        scenario: a scenario file or dict (:func:`~.scenario.load_scenario`), or a loaded
            :class:`~.scenario.Scenario`; it is loaded and validated once, each run is a copy.
        vary: the parameter, ``"fmu.name"`` (a start value/parameter of the FMU, or a build parameter
            of a built FMU).
        lo, hi: the range, lo < hi.
        steps: macro steps (default: the scenario's step and half of it); the onset reported is the
            last one's.
        signal: the recorded variable whose oscillation is fitted (default: the first recorded).
        xtol: bracket width to stop at (default 1e-4 of the range).
        max_runs: runs per step at most.
        evaluator: how runs are made (default serial; :func:`shimmy_fmu.harness.sweep.dask_evaluator`).
        analytic: compare with the in-process boundary where the analysis knows the wheel.

    Returns:
        :class:`Verdict`.

    Raises:
        ParameterError: a bad range, step or parameter name; ScenarioError: a bad scenario.
    """
    from .scenario import Scenario, ScenarioError, load_scenario, validate_scenario

    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--range {lo:g}:{hi:g} is empty or not finite; give LO:HI with LO < HI")
    if "." not in vary:
        raise ParameterError(f"--vary '{vary}' is not FMU.PARAM")
    # the scenario is loaded and validated once; every run is a copy of it with the value set
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, base_dir=base_dir,
                                                                         allowed_dirs=allowed_dirs)
    problems = validate_scenario(base)
    if any(p.severity == "error" for p in problems):
        raise ScenarioError(problems, str(base.source or base.name))
    fmu = vary.split(".", 1)[0]
    if fmu not in base.fmus:
        raise ParameterError(f"--vary '{vary}': the scenario has no FMU '{fmu}' (FMUs: {', '.join(base.fmus)})")
    h0 = base.experiment.step
    steps = [h0, h0 / 2] if steps is None else [float(h) for h in steps]
    for h in steps:
        if not (math.isfinite(h) and h > 0):
            raise ParameterError(f"--steps: macro step {h!r} is not a positive number")
    xtol = 1e-4 * (hi - lo) if xtol is None else float(xtol)
    evaluate = evaluator or serial_evaluator(base, vary, signal=signal)
    searches: list[OnsetSearch] = []
    warnings: list[str] = []
    for i, h in enumerate(steps):
        if i == 0 or searches[-1].onset is None:
            srch = find_onset(evaluate, lo, hi, h, xtol=xtol, max_runs=max_runs)
        else:
            # start the finer step from a narrow bracket around the coarser onset
            prev = searches[-1]
            w = max(4 * (prev.uncertainty or 0.0), 0.02 * (hi - lo))
            a, b = max(lo, prev.onset - w), min(hi, prev.onset + w)
            srch = find_onset(evaluate, a, b, h, xtol=xtol, max_runs=max_runs)
            if srch.onset is None and (a, b) != (lo, hi):
                srch = find_onset(evaluate, lo, hi, h, xtol=xtol, max_runs=max_runs, initial=srch.runs)
        searches.append(srch)
        for r in srch.runs:
            for w_ in r.warnings:
                if w_ not in warnings:
                    warnings.append(w_)
        coarse = [r for r in srch.runs if r.status == "coarse-step"]
        if coarse:
            msg = (f"no verdict: the coupling at step {h:g} s is too coarse for the dynamics ({coarse[0].message}); "
                   f"the growth rate it gives is the co-simulation's, not the wheel's")
            return Verdict("error", msg, vary, (lo, hi), None, None, searches, None, None, warnings, msg)
    fin = searches[-1]
    conv = None
    if len(searches) >= 2 and all(s_.onset is not None for s_ in searches):
        o = [s_.onset for s_ in searches]
        h1, h2 = steps[-2], steps[-1]
        # Richardson for a first-order coupling error (a one-step loop delay: Jacobi, or
        # Gauss-Seidel with direct feedthrough): o(h) = o* + C h  =>  o* = (h1 o2 - h2 o1)/(h1 - h2)
        ext = (h1 * o[-1] - h2 * o[-2]) / (h1 - h2) if h1 != h2 else None
        u1, u2 = searches[-2].uncertainty or 0.0, searches[-1].uncertainty or 0.0
        ext_u = math.hypot(h1 * u2, h2 * u1) / abs(h1 - h2) if ext is not None else None
        conv = {"steps": steps, "onsets": o, "change": o[-1] - o[-2],
                "relative_change": (o[-1] - o[-2]) / abs(o[-1]) if o[-1] else None,
                "extrapolated": ext, "extrapolated_uncertainty": ext_u, "assumed_order": 1}
    ana = analytic_onset(base, vary, lo, hi) if analytic else None
    if ana is not None and ana.get("onset") is not None and fin.onset is not None:
        ana["relative_difference"] = (fin.onset - ana["onset"]) / abs(ana["onset"])
        if conv and conv.get("extrapolated") is not None:
            ana["relative_difference_extrapolated"] = (conv["extrapolated"] - ana["onset"]) / abs(ana["onset"])
    if fin.onset is None:
        return Verdict("ok" if "no sign change" in fin.reason else "error", fin.reason, vary, (lo, hi), None, None,
                       searches, conv, ana, warnings, fin.reason)
    status = "warning" if warnings else "ok"
    msg = f"onset of shimmy at {vary} = {fin.onset:.6g} ± {fin.uncertainty:.2g} (macro step {fin.step:g} s)"
    if conv:
        msg += (f"; at step {steps[-2]:g} s: {conv['onsets'][-2]:.6g} (change {conv['relative_change']:+.2%}; "
                f"extrapolated to step 0 for a first-order coupling error: {conv['extrapolated']:.6g})")
        if abs(conv["change"]) > 3 * max(fin.uncertainty, 1e-300):
            warnings.append(f"the onset moves by {conv['change']:+.3g} between the macro steps {steps[-2]:g} and "
                            f"{steps[-1]:g} s, more than its uncertainty: halve the step again for a converged onset")
            status = "warning"
    if ana and ana.get("onset") is not None:
        msg += f"; analysis ({ana['model']}): {ana['onset']:.6g}"
    return Verdict(status, msg, vary, (lo, hi), fin.onset, fin.uncertainty, searches, conv, ana, warnings)
