r"""The shimmy verdict of a co-simulation scenario: from which parameter value the wheel shimmies,
with an error budget that says how far off it can be.

:func:`shimmy_verdict` runs a scenario (:mod:`.scenario`) at values of one FMU parameter, measures
the **growth rate** of the oscillation of a recorded signal (default: the first recorded
variable, e.g. the caster angle), brackets the sign change of the growth rate in the given range,
refines it, and reports the onset as ``value ± total`` with the parts of ``total`` named.

Growth rate
-----------
Near a Hopf point the response to a small perturbation is y(t) ≈ A e^{σt} cos(ωt + φ) + d(t) once
the faster modes have decayed (d: an offset or a slow drift of a real mode).  With the extrema
y_k at t_k (each refined by a parabola through its three samples), the amplitudes
a_k = |y_k − (y_{k−1} + y_{k+1})/2| cancel an offset and a linear drift and equal
A e^{σ t_k}(1 + cosh(σT/2)) (T the period: the same factor for every k), so σ is the slope of the
least-squares line through (t_k, ln a_k), and its standard error is the fit error
(:func:`growth_rate`).  The first quarter of the run is skipped (transient of the other modes).

Onset at one macro step
-----------------------
The growth rates at LO and HI must differ in sign (else there is no verdict: ``reason``).  The
bracket is refined in rounds of k points (k = the evaluator's workers; k = 1 is regula falsi with
the Illinois safeguard, k ≥ 2 puts the regula-falsi point and k − 1 points around it, spaced by a
fraction of the bracket, so one round shrinks the bracket to that spacing) until a point's rate is
within twice its fit error of zero, the bracket is narrower than ``xtol`` or ``max_runs`` runs were
made, or (after one refinement) the refinement error below is no larger than the fit error.
The onset is the zero of the line through the last bracket.

The two macro steps (below): serially, the finer step's search starts from a narrow bracket
around the coarser onset.  On a parallel evaluator (k ≥ 2) the wall time is the number of
rounds, and a run at h/2 takes twice as long as one at h, so the steps overlap
(:func:`_search_steps_parallel`): once the bracket at h has been refined once, one round runs
the search's next point x1 at h **and** at h/2 (plus the amplitude run at h), the h runs filling
the other workers while the h/2 run takes its longer time; the h/2 growth-rate curve is the h
curve shifted by what the step changed at x1 (the step error of the onset is small against the
bracket), which predicts the h/2 zero, and one round of k points at h/2 around it gives a narrow
bracket that is already refined (three h/2 runs near the zero).  A prediction that misses (no
sign change among the h/2 runs) falls back to the serial way.  Every onset still comes from a
bracket of real runs at its own step; only where the points go changes.

Error budget (every part in ``budget``; ``total`` is their root sum of squares)
-------------------------------------------------------------------------------
* **fit**: the growth-rate fit errors (standard errors) of the two bracket ends propagated through
  that line as fully correlated errors (the weighted sum, not the root sum of squares: the fits of
  neighbouring runs see nearly the same transient, so their errors do not average out), times the
  coverage factor 2 (about 95 %).
* **refinement**: the distance between the linear zero and the zero of the parabola through the
  three runs nearest to it (the bracket's interpolation error; half the bracket if the search
  stopped before refining).
* **step** (the coupling step's error; it dominates at coarse steps): the search always runs at two
  macro steps h and h/2.  A communication step adds an error C h^p to the onset, with p the
  order of the coupling (:func:`coupling_order`: 1 for Jacobi, for Gauss–Seidel when an FMU has
  direct feedthrough from a connected input to a connected output — the delay tyre — and for
  iterative coupling holding end values; 2 otherwise), so the Richardson value
  o* = (2^p o(h/2) − o(h))/(2^p − 1) is reported beside the raw onset o(h/2), and the estimated
  error of the raw onset is o(h/2) − o* = (o(h/2) − o(h))/(2^p − 1).  The budget states
  F_s |o(h/2) − o*| with the factor of safety F_s = 3 that Roache recommends for an estimate from
  two resolutions with an assumed order (P. J. Roache, "Perspective: a method for uniform
  reporting of grid refinement studies", J. Fluids Eng. 116 (1994) 405–413, the grid convergence
  index).
* **amplitude**: the verdict is about the linear (small-amplitude) stability; the run nearest the
  coarse onset is repeated with the initial perturbation halved (the scenario's ``[perturbation]``
  amplitude and every start value ``X_0`` of an angle or angular rate X, unit rad or rad/s, except
  the varied parameter; on a parallel evaluator the point x1 of the overlap round, the nearest
  to the coarse onset known then).  The change of the growth rate over the local slope is the onset's
  change; it enters the budget when it exceeds twice its own fit noise (``significant``), and is
  listed either way; it fails the check (a warning) when it also exceeds ``step_tolerance`` of the
  onset.

The reported ``onset`` is the raw one at the finer step, ``onset ± uncertainty`` the stated
interval; ``step_convergence["extrapolated"]`` is o*.

Status
------
``ok`` only when every check ran and passed: both macro steps gave an onset, the amplitude check
ran, the estimated step error |o(h/2) − o*| is within ``step_tolerance`` (default 0.1 %) of the
onset, and no run warned.  A skipped or failed check makes it ``warning`` with the reason in
``warnings``; **coarse coupling** (the step error above ``step_tolerance``) is measured, not
guessed from ω·h: the warning names the step h/2 · (tolerance·|o| / error)^{1/p} that would reach
the tolerance.  The master's own ω·h coarse-step warnings of the runs are replaced by this
measurement (they are kept in ``budget["run_warnings_replaced"]``).  Model-validity warnings of
the runs (``[validity]``: full sliding, an overturned caster; :mod:`.cosim`) are warnings when they
come from the three runs nearest the onset (those that fix it), and notes
(``budget["notes"]``) from runs that only steered the search (e.g. a range end that grows fast
into full sliding).  ``error``: no verdict (no sign change,
a run failed): ``onset`` is None and ``reason`` says why.

Comparison with the analysis: where the scenario couples one of our tyres (``creep-tyre`` or
``delay-tyre``, built from ``model``) to the ``caster-vehicle`` and varies a parameter the analysis
knows, :func:`analytic_onset` computes the in-process boundary
(:func:`shimmy_fmu.analysis.stability_boundaries`) of the same wheel and the verdict reports both.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Mapping, Sequence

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
    status: str               # "ok" or "error" (the run failed or no fit)
    message: str = ""
    warnings: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    amplitude: float = 1.0    # scale of the initial perturbation (1: the scenario's)


def _is_angle_unit(u: str | None) -> bool:
    return u in ("rad", "rad/s")


def scale_perturbation(s, factor: float, vary: str | None = None):
    """Scale the scenario's initial perturbation by ``factor`` in place: the ``[perturbation]``
    amplitude and every start value ``X_0`` of an FMU whose variable X has unit rad or rad/s (an
    initial angle or angular rate), except ``vary``.  Returns the names scaled."""
    from .scenario import _materialise

    done = []
    if s.perturbation is not None:
        s.perturbation.amplitude *= factor
        done.append(s.perturbation.input)
    info = _materialise(s)["fmus"]
    for name, f in s.fmus.items():
        fi = info.get(name)
        for k, val in list(f.start.items()):
            if not k.endswith("_0") or f"{name}.{k}" == vary or isinstance(val, bool) or \
                    not isinstance(val, (int, float)) or val == 0:
                continue
            var = fi.vars.get(k[:-2]) if fi is not None else None
            if var is not None and _is_angle_unit(fi.unit_of(var)):
                f.start[k] = val * factor
                done.append(f"{name}.{k}")
    return done


def run_rate(scenario, vary: str, value: float, step: float, *, signal: str | None = None, base_dir=None,
             allowed_dirs=None, cache_dir=None, amplitude: float = 1.0) -> RunRate:
    """Run ``scenario`` with ``vary`` = ``value`` at macro step ``step`` (initial perturbation scaled
    by ``amplitude``, :func:`scale_perturbation`) and fit the growth rate of ``signal`` (default:
    the first recorded variable).  Never raises for a failed run: the result's status says what
    happened (bad scenarios raise :class:`~.scenario.ScenarioError`)."""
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
    if amplitude != 1.0:
        import copy
        if s.perturbation is not None:
            s.perturbation = copy.copy(s.perturbation)
        scale_perturbation(s, amplitude, vary)
        s._info = None
    sig = signal or (s.record[0] if s.record else None)
    if sig is None:
        raise ParameterError("the scenario records no variable; give `record` in the scenario or --signal FMU.VAR")
    r = run_scenario(s)
    if r.status == "error":
        return RunRate(value, step, math.nan, math.nan, None, "error", r.message, list(r.warnings), r.wall_s, amplitude)
    g = growth_rate(r.time, r[sig])
    if g.status != "ok":
        return RunRate(value, step, math.nan, math.nan, g.omega, "error", f"{sig}: {g.status}", list(r.warnings),
                       r.wall_s, amplitude)
    return RunRate(value, step, g.rate, g.rate_error, g.omega, "ok", "", list(r.warnings), r.wall_s, amplitude)


# -- the search at one macro step ---------------------------------------------------------------------


@dataclass
class OnsetSearch:
    """The onset found at one macro step (or why there is none).

    Attributes:
        fit, refinement: the parts of its uncertainty (module docstring); uncertainty: their RSS.
        slope: d(rate)/d(parameter) of the last bracket [1/(s unit)].
    """

    step: float
    onset: float | None
    uncertainty: float | None
    runs: list[RunRate]
    reason: str = ""
    fit: float | None = None
    refinement: float | None = None
    slope: float | None = None
    rounds: int = 0
    extra_runs: list = field(default_factory=list)


def _zero_of_line(a: RunRate, b: RunRate) -> float:
    return a.value - a.rate * (b.value - a.value) / (b.rate - a.rate)


class _Search:
    """Bracket and refine the sign change of the growth rate in [lo, hi] at one macro step, in
    rounds of ``k`` points (:meth:`propose` the points, :meth:`accept` their runs)."""

    def __init__(self, lo: float, hi: float, step: float, *, k: int = 1, xtol: float, max_runs: int,
                 initial: Sequence[RunRate] = ()):
        self.lo, self.hi, self.step, self.k = lo, hi, step, max(1, int(k))
        self.xtol, self.max_runs = xtol, max_runs
        self.runs: list[RunRate] = list(initial)
        self.a = self.b = None
        self.fa = self.fb = 0.0
        self.kept = [0, 0]
        self.done = False
        self.reason = ""
        self.refined = False
        self.rounds = 0

    def _have(self, x):
        return next((r for r in self.runs if r.value == x), None)

    def propose(self, n: int | None = None) -> list[float]:
        """The next round's points (at most ``n``; with n = 1 and k >= 2: the midpoint of the
        regula-falsi and the inverse-quadratic points when there are both, else the regula-falsi
        point)."""
        if self.done:
            return []
        if self.a is None:
            need = [v for v in (self.lo, self.hi) if self._have(v) is None]
            if self.k > 2:   # the first round can already look inside
                need += list(np.linspace(self.lo, self.hi, self.k)[1:-1])
            if not need:
                self.accept([])
                return self.propose(n)
            return need
        a, b, fa, fb = self.a, self.b, self.fa, self.fb
        w = b.value - a.value
        x = a.value - fa * w / (fb - fa)
        x = min(max(x, a.value + 0.02 * w), b.value - 0.02 * w)
        pts = [x]
        if self.k > 1:
            # a second estimate: the zero of the parabola through the three runs nearest to the
            # regula-falsi point (inverse quadratic interpolation) once there are three (the zero
            # usually lies between it and the regula-falsi point, so one round brackets it
            # tightly); further points (k > 2) go evenly around them.
            ok = sorted((r for r in self.runs if r.status == "ok"), key=lambda r: abs(r.value - x))[:3]
            y = None
            if len(ok) == 3 and len({r.rate for r in ok}) == 3:
                (x0, f0), (x1, f1), (x2, f2) = [(r.value, r.rate) for r in ok]
                y = (x0 * f1 * f2 / ((f0 - f1) * (f0 - f2)) + x1 * f0 * f2 / ((f1 - f0) * (f1 - f2))
                     + x2 * f0 * f1 / ((f2 - f0) * (f2 - f1)))
                if not (a.value < y < b.value):
                    y = None
            if y is None:
                # two runs only (the range ends): straddle the regula-falsi point by ±15 % of the
                # bracket, about the size of its error on the growth-rate curves measured (creep
                # tyre 13 %, delay tyre 12 %, in opposite directions), so one of the pair usually
                # lies on each side of the zero
                d = 0.15 * w
                if n == 1:
                    return [x]
                lo_p, hi_p = max(x - d, a.value + 0.01 * w), min(x + d, b.value - 0.01 * w)
                pts = [lo_p, hi_p] + ([x] if self.k > 2 else [])
            else:
                if abs(y - x) < 1e-3 * w:
                    y = x + (1e-3 * w if x < a.value + 0.5 * w else -1e-3 * w)
                pts.append(y)
                if n == 1:
                    # one point only: the zero usually lies between the two estimates, and
                    # their midpoint halves the worst case of either
                    return [0.5 * (x + y)]
            lo_, hi_ = min(pts), max(pts)
            d = hi_ - lo_
            j = 1
            while len(pts) < self.k:       # k > 2: beyond the two, alternately outwards
                for z in (lo_ - j * d, hi_ + j * d):
                    if a.value < z < b.value and len(pts) < self.k:
                        pts.append(z)
                j += 1
                if j > 4 * self.k:
                    break
        room = self.max_runs - len(self.runs)
        return pts[:max(min(room, n or len(pts)), 1)]

    def accept(self, runs: Sequence[RunRate]) -> None:
        self.runs.extend(runs)
        self.rounds += 1
        if self.a is None:
            a, b = self._have(self.lo), self._have(self.hi)
            for r in (a, b):
                if r.status != "ok":
                    return self._fail(f"the run at {r.value:g} (step {self.step:g} s) gave no growth rate: {r.message}")
            if a.rate == 0 or b.rate == 0 or (a.rate > 0) == (b.rate > 0):
                return self._fail(f"no sign change of the growth rate in [{self.lo:g}, {self.hi:g}] at step "
                                  f"{self.step:g} s: {a.rate:+.4g} ± {a.rate_error:.2g} 1/s at {self.lo:g}, "
                                  f"{b.rate:+.4g} ± {b.rate_error:.2g} 1/s at {self.hi:g}; widen the range")
            self.a, self.b, self.fa, self.fb = a, b, a.rate, b.rate
            inner = [r for r in runs if r.value not in (self.lo, self.hi)]
        else:
            inner = list(runs)
        close = False
        for r in sorted(inner, key=lambda r: r.value):
            if r.status != "ok":
                return self._fail(f"the run at {r.value:g} (step {self.step:g} s) gave no growth rate: {r.message}")
            if not (self.a.value < r.value < self.b.value):
                continue
            self.refined = True
            close |= abs(r.rate) <= 2 * r.rate_error
            if (r.rate > 0) == (self.a.rate > 0):
                self.a, self.fa = r, r.rate
                self.kept[1] += 1
                self.kept[0] = 0
                if self.kept[1] >= 2:
                    self.fb *= 0.5
            else:
                self.b, self.fb = r, r.rate
                self.kept[0] += 1
                self.kept[1] = 0
                if self.kept[0] >= 2:
                    self.fa *= 0.5
        self._check_done(close)

    @classmethod
    def from_runs(cls, runs: Sequence[RunRate], step: float, *, k: int, xtol: float, max_runs: int):
        """A search whose bracket is the narrowest sign change among ``runs`` (all at ``step``,
        placed near the zero by interpolation, not the range's ends: so the bracket counts as
        refined), or None when they show no sign change."""
        ok = sorted((r for r in runs if r.status == "ok"), key=lambda r: r.value)
        pairs = [(a, b) for a, b in zip(ok, ok[1:]) if a.rate * b.rate < 0]
        if not pairs:
            return None
        a, b = min(pairs, key=lambda p: p[1].value - p[0].value)
        srch = cls(a.value, b.value, step, k=k, xtol=xtol, max_runs=max_runs, initial=runs)
        srch.a, srch.b, srch.fa, srch.fb = a, b, a.rate, b.rate
        srch.refined = True
        srch._check_done(any(abs(r.rate) <= 2 * r.rate_error for r in (a, b)))
        return srch

    def _check_done(self, close: bool) -> None:
        if close or len(self.runs) >= self.max_runs or abs(self.b.value - self.a.value) <= self.xtol:
            self.done = True
        elif self.refined:
            # converged when the bracket's interpolation error is within the fit error (more
            # runs would not move the onset by more than the fit can tell), taken here as the
            # independent-error figure, the smaller one: the search refines at least as far as
            # it did before the stated fit part became the correlated one (result())
            r = self.result()
            a, b = self.a, self.b
            wa = (b.value - r.onset) / (b.value - a.value)
            fit_ind = math.hypot(wa * a.rate_error, (1 - wa) * b.rate_error) / abs(r.slope)
            if r.refinement is not None and r.refinement <= fit_ind:
                self.done = True

    def _fail(self, reason: str) -> None:
        self.done, self.reason, self.a = True, reason, None

    def result(self) -> OnsetSearch:
        if self.a is None:
            return OnsetSearch(self.step, None, None, self.runs, self.reason or "the search did not start",
                               rounds=self.rounds)
        a, b = self.a, self.b
        x0 = _zero_of_line(a, b)
        slope = (b.rate - a.rate) / (b.value - a.value)
        wa = (b.value - x0) / (b.value - a.value)
        # the two ends' fit errors as fully correlated: neighbouring runs' envelope fits see nearly
        # the same transient, so their errors shift both rates alike and do not average out (as
        # independent errors, a symmetric bracket would state 1/sqrt(2) of it: on the king-pin
        # vehicle at 10 m/s, 1.5e-5 against an actual error of 3.3e-5)
        fit = (wa * a.rate_error + (1 - wa) * b.rate_error) / abs(slope)
        interp = 0.0
        ok = sorted((r for r in self.runs if r.status == "ok"), key=lambda r: abs(r.value - x0))[:3]
        if len(ok) == 3:
            xs = np.array([r.value for r in ok])
            ys = np.array([r.rate for r in ok])
            if len(set(xs)) == 3:
                roots = np.roots(np.polyfit(xs - x0, ys, 2))
                roots = roots[np.isreal(roots)].real
                if len(roots):
                    interp = min(float(np.min(np.abs(roots))), abs(b.value - a.value))
        if not self.refined and abs(b.value - a.value) > self.xtol:
            interp = max(interp, 0.5 * abs(b.value - a.value))
        return OnsetSearch(self.step, float(x0), float(math.hypot(fit, interp)), self.runs, fit=float(fit),
                           refinement=float(interp), slope=float(slope), rounds=self.rounds)


def find_onset(evaluate, lo: float, hi: float, step: float, *, xtol: float, max_runs: int = 10,
               initial: Sequence[RunRate] = (), k: int | None = None, piggyback: Sequence = ()) -> OnsetSearch:
    """Bracket and refine the sign change of the growth rate in [lo, hi] at one macro step.

    Args:
        evaluate: an :class:`Evaluator` (``evaluate([(value, step, amplitude), ...]) -> [RunRate]``).
        lo, hi: the range; xtol: stop when the bracket is narrower; max_runs: runs at most.
        initial: runs already made at this step (reused); k: points per round (default: the
            evaluator's ``workers``).
        piggyback: other points (value, step, amplitude) submitted with the first round (they run
            side by side with it); their runs are in the result's ``extra_runs``.

    Returns:
        :class:`OnsetSearch` (``onset`` None and ``reason`` when there is no sign change or a run failed).
    """
    srch = _Search(lo, hi, step, k=k or getattr(evaluate, "workers", 1), xtol=xtol, max_runs=max_runs,
                   initial=initial)
    extra = list(piggyback)
    got: list[RunRate] = []
    while True:
        pts = srch.propose()
        if not pts:
            break
        res = evaluate([(float(x), step, 1.0) for x in pts] + extra)
        if extra:
            got, res, extra = res[len(pts):], res[:len(pts)], []
        srch.accept(res)
    if extra:
        got = evaluate(extra)
    out = srch.result()
    out.extra_runs = got
    return out


# -- evaluators ---------------------------------------------------------------------------------------


class Evaluator:
    """Runs ``[(value, step, amplitude), ...]`` and returns their :class:`RunRate` in order.
    ``workers``: how many run at once (the k of the k-section); serial: 1."""

    workers = 1

    def __call__(self, points):  # pragma: no cover - interface
        raise NotImplementedError


class _Recorder(Evaluator):
    """An evaluator passing each call on and keeping its points (the verdict's ``schedule``)."""

    def __init__(self, inner):
        self.inner = inner
        self.workers = max(1, int(getattr(inner, "workers", 1)))
        self.schedule: list[list[tuple[float, float, float]]] = []

    def __call__(self, points):
        points = [(float(v), float(h), float(a)) for v, h, a in points]
        self.schedule.append(points)
        return self.inner(points)


class serial_evaluator(Evaluator):
    """Each point run in this process, in order."""

    def __init__(self, scenario, vary: str, *, signal=None, base_dir=None, allowed_dirs=None):
        self.scenario, self.vary, self.signal = scenario, vary, signal
        self.base_dir, self.allowed_dirs = base_dir, allowed_dirs

    def __call__(self, points):
        return [run_rate(self.scenario, self.vary, v, h, signal=self.signal, base_dir=self.base_dir,
                         allowed_dirs=self.allowed_dirs, amplitude=amp) for v, h, amp in points]


# -- the verdict --------------------------------------------------------------------------------------


@dataclass
class Verdict:
    """The shimmy verdict (JSON contract of issue 10 sec. 9 in :meth:`to_dict`).

    Attributes:
        status: "ok" (every check ran and passed), "warning" (a verdict; ``warnings`` say which
            check failed or was skipped) or "error" (no verdict: ``message``/``reason``).
        message: one sentence; with the remedy where there is one.
        parameter: the varied "fmu.name"; range: (lo, hi).
        onset: the raw onset at the finer step (None: no verdict, ``reason`` says why).
        uncertainty: the total of ``budget`` (module docstring): onset ± uncertainty is the interval.
        budget: {"fit", "refinement", "step", "amplitude", "total", ...} in the parameter's unit.
        searches: one :class:`OnsetSearch` per macro step.
        step_convergence: steps, onsets, change, order, extrapolated onset, step error.
        amplitude_check: the run at half the initial perturbation (None if it did not run).
        analytic: the in-process boundary of the same wheel (None if the analysis does not know it).
        warnings: every warning of the runs (deduplicated) and of the verdict.
        checks: check name -> "passed" | "failed: ..." | "skipped: ...".
        rounds: the evaluator's calls (a parallel evaluator runs each call's points at once);
            schedule: each call's points [value, step, amplitude] (the runs in the order made).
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
    budget: dict | None = None
    amplitude_check: dict | None = None
    checks: dict = field(default_factory=dict)
    wall_s: float = 0.0
    rounds: int = 0
    workers: int = 1
    schedule: list = field(default_factory=list)

    @property
    def growth(self) -> list[list[float]]:
        """[[value, rate, rate_error], ...] of the finest step's runs, sorted by value."""
        if not self.searches:
            return []
        rs = sorted((r for r in self.searches[-1].runs if r.status == "ok"), key=lambda r: r.value)
        return [[r.value, r.rate, r.rate_error] for r in rs]

    @property
    def interval(self) -> tuple[float, float] | None:
        if self.onset is None or self.uncertainty is None:
            return None
        return (self.onset - self.uncertainty, self.onset + self.uncertainty)

    def to_dict(self) -> dict:
        """{"onset", "uncertainty", "budget", "parameter", "growth", "step_convergence", "warnings", ...}."""
        d = {"onset": self.onset, "uncertainty": self.uncertainty, "interval": self.interval,
             "budget": self.budget, "parameter": self.parameter, "growth": self.growth,
             "step_convergence": self.step_convergence, "amplitude_check": self.amplitude_check,
             "checks": dict(self.checks), "warnings": list(self.warnings), "status": self.status,
             "message": self.message, "range": list(self.range), "wall_s": self.wall_s, "rounds": self.rounds,
             "workers": self.workers, "schedule": [[list(p) for p in r] for r in self.schedule]}
        if self.onset is None:
            d["reason"] = self.reason or self.message
        d["analytic"] = self.analytic
        d["runs"] = [{"step": s.step, "onset": s.onset, "uncertainty": s.uncertainty, "fit": s.fit,
                      "refinement": s.refinement,
                      "growth": [[r.value, r.rate, r.rate_error, r.status] for r in s.runs]} for s in self.searches]
        return d


def coupling_order(scenario) -> int:
    """The order p of the coupling error of the onset, o(h) = o* + C h^p (module docstring): 1 for
    Jacobi, Gauss–Seidel with backward direct feedthrough and iterative coupling with end values;
    2 for Gauss–Seidel without it and the iterative midpoint variant.  Needs a validated scenario."""
    exp = scenario.experiment
    plan = (scenario._info or {}).get("plan", {})
    if exp.algorithm == "jacobi":
        return 1
    if exp.algorithm == "gauss-seidel":
        return 1 if plan.get("backward_feedthrough") or _loop_feedthrough(scenario) else 2
    return 1 if exp.inputs == "end" else 2


def _loop_feedthrough(scenario) -> bool:
    """Whether an FMU has a connected output depending directly on a connected input (the delay
    tyre: its force depends on the current pose).  Gauss–Seidel then hands the FMU stepping first
    an input held from the previous communication point that the second FMU's output already
    reflects, a one-step lag that does not cancel: first order in h (measured on the delay tyre:
    +2.26 % at 1 ms, +1.16 % at 0.5 ms)."""
    fi = (scenario._info or {}).get("fmus", {})
    for c in scenario.connections:           # c.src is a connected output of c.src_fmu
        f = fi.get(c.src_fmu)
        if f is None:
            continue
        deps = f.feedthrough.get(c.src_var)
        ins = {d.dst_var for d in scenario.connections if d.dst_fmu == c.src_fmu}
        if ins and (deps is None or deps & ins):
            return True
    return False


#: the fit part is a standard error: stated with the coverage factor 2 (about 95 %, GUM's expanded
#: uncertainty), as the other parts are bounds rather than standard deviations
COVERAGE = 2.0

#: Roache's factor of safety for an error estimate from two resolutions with an assumed order
SAFETY = 3.0


def _dedup(out: list[str], items) -> None:
    for w in items:
        if w not in out:
            out.append(w)


def shimmy_verdict(scenario, vary: str, lo: float, hi: float, steps: Sequence[float] | None = None, *,
                   signal: str | None = None, xtol: float | None = None, max_runs: int = 10,
                   evaluator: Evaluator | None = None, analytic: bool = True, base_dir=None, allowed_dirs=None,
                   step_tolerance: float = 1e-3, amplitude_check: bool = True) -> Verdict:
    """The shimmy verdict of ``scenario`` along ``vary`` ("fmu.name") in [lo, hi] (module docstring).

    Args:
        scenario: a scenario file or dict (:func:`~.scenario.load_scenario`), or a loaded
            :class:`~.scenario.Scenario`; it is loaded and validated once, each run is a copy.
        vary: the parameter, ``"fmu.name"``: a parameter or start value of the FMU (or a build
            parameter of a built FMU); never an input driven by a connection.
        lo, hi: the range, lo < hi.
        steps: macro steps, at least two (default: the scenario's step h and h/2; one step h means
            h and h/2); the onset reported is the last one's, the step error from the last two.
        signal: the recorded variable whose oscillation is fitted (default: the first recorded).
        xtol: bracket width to stop at (default 1e-4 of the range).
        max_runs: runs per step at most.
        evaluator: how runs are made (default serial; :func:`shimmy_fmu.harness.sweep.dask_evaluator`
            runs its ``workers`` points at once, and then the two first macro steps overlap: module
            docstring).
        analytic: compare with the in-process boundary where the analysis knows the wheel.
        step_tolerance: the estimated step error (fraction of the onset) above which the verdict
            warns that the coupling is too coarse, naming the step that would reach it.
        amplitude_check: repeat the run nearest the onset at half the perturbation.

    Returns:
        :class:`Verdict`.

    Raises:
        ParameterError: a bad range, step, tolerance or parameter name (the varied name must be a
            parameter or start value of the FMU, not a connected input); ScenarioError: a bad scenario.
    """
    import time

    from .scenario import Scenario, ScenarioError, load_scenario, validate_scenario

    t_wall = time.monotonic()
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"--range {lo:g}:{hi:g} is empty or not finite; give LO:HI with LO < HI")
    if "." not in vary:
        raise ParameterError(f"--vary '{vary}' is not FMU.PARAM")
    if not (math.isfinite(step_tolerance) and 0 < step_tolerance < 1):
        raise ParameterError(f"step tolerance {step_tolerance!r} is not a fraction in (0, 1)")
    base = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, base_dir=base_dir,
                                                                         allowed_dirs=allowed_dirs)
    fmu, _, pname = vary.partition(".")
    if fmu not in base.fmus:
        raise ParameterError(f"--vary '{vary}': the scenario has no FMU '{fmu}' (FMUs: {', '.join(base.fmus)})")
    problems = validate_scenario(base)
    if any(p.severity == "error" for p in problems):
        raise ScenarioError(problems, str(base.source or base.name))
    _check_vary(base, vary)
    h0 = base.experiment.step
    steps = [h0, h0 / 2] if steps is None else [float(h) for h in steps]
    for h in steps:
        if not (math.isfinite(h) and h > 0):
            raise ParameterError(f"--steps: macro step {h!r} is not a positive number")
    if len(steps) == 1:
        steps = [steps[0], steps[0] / 2]
    if len(set(steps)) != len(steps):
        raise ParameterError(f"--steps {','.join(f'{h:g}' for h in steps)}: the macro steps must differ")
    xtol = 1e-4 * (hi - lo) if xtol is None else float(xtol)
    evaluate = _Recorder(evaluator or serial_evaluator(base, vary, signal=signal))
    k = evaluate.workers
    p = coupling_order(base)
    probe = base.with_values({})
    if probe.perturbation is not None:
        import copy
        probe.perturbation = copy.copy(probe.perturbation)
    scaled = scale_perturbation(probe, 0.5, vary) if amplitude_check else []
    searches, amp_run = _search_steps(evaluate, k, lo, hi, steps, xtol, max_runs, bool(scaled))
    amp = None
    warnings: list[str] = []
    replaced: list[str] = []
    notes: list[str] = []
    for srch in searches:
        # the runs that fix the onset: the three nearest to it (the bracket and the refinement)
        near = set()
        if srch.onset is not None:
            near = {id(r) for r in sorted((r for r in srch.runs if r.status == "ok"),
                                          key=lambda r: abs(r.value - srch.onset))[:3]}
        for r in srch.runs:
            _dedup(replaced, [w for w in r.warnings if "[coarse-step]" in w])
            keep = [w for w in r.warnings if "[coarse-step]" not in w]
            if srch.onset is not None and id(r) not in near:
                # a model-validity excursion far from the onset (e.g. full sliding at a range end,
                # where the growth is fast) only steers the search; it does not enter the onset
                _dedup(notes, [f"at {vary} = {r.value:.6g} (step {r.step:g} s, not used for the onset): {w}"
                               for w in keep if "[validity]" in w])
                keep = [w for w in keep if "[validity]" not in w]
            _dedup(warnings, keep)
    checks: dict[str, str] = {}
    fin = searches[-1]
    ana = analytic_onset(base, vary, lo, hi) if analytic else None

    def finish(status, msg, onset=None, unc=None, conv=None, budget=None, reason=""):
        v = Verdict(status, msg, vary, (lo, hi), onset, unc, searches, conv, ana, warnings, reason, budget, amp,
                    checks, time.monotonic() - t_wall, len(evaluate.schedule), k, evaluate.schedule)
        return v

    bad = [s_ for s_ in searches if s_.onset is None]
    if fin.onset is None:
        reason = fin.reason
        ends = [{r.value: r for r in s_.runs if r.status == "ok"} for s_ in searches]
        moved = [(x, ends[0][x], ends[-1][x]) for x in (lo, hi) if x in ends[0] and x in ends[-1]]
        big = [(x, a, b) for x, a, b in moved
               if abs(a.rate - b.rate) > 3 * math.hypot(a.rate_error, b.rate_error) + 0.05 * abs(b.rate)]
        if big:
            x, a, b = big[0]
            reason += (f"; the growth rate at {x:g} moves from {a.rate:+.4g} to {b.rate:+.4g} 1/s between the macro "
                       f"steps {a.step:g} and {b.step:g} s: the coupling step decides the answer here, try smaller "
                       "steps (--steps)")
        checks["onset"] = f"failed: {reason}"
        return finish("error", f"no verdict: {reason}", reason=reason)
    # amplitude: repeat the run nearest the coarse onset with half the perturbation
    src = searches[0]
    if amplitude_check and amp_run is not None and amp_run[1] is not None:
        near, r2 = amp_run
        _dedup(warnings, [w for w in r2.warnings if "[coarse-step]" not in w])
        if r2.status == "ok" and src.slope:
            shift = -(r2.rate - near.rate) / src.slope
            noise = math.hypot(r2.rate_error, near.rate_error) / abs(src.slope)
            sig = abs(shift) > 2 * noise
            amp = {"value": near.value, "step": near.step, "rates": [near.rate, r2.rate], "scaled": scaled,
                   "rate_errors": [near.rate_error, r2.rate_error], "amplitudes": [1.0, 0.5],
                   "onset_shift": shift, "noise": noise, "significant": bool(sig)}
            checks["amplitude"] = "passed"
            if sig and abs(shift) > step_tolerance * abs(src.onset):
                checks["amplitude"] = f"failed: the onset moves by {shift:+.3g} at half the perturbation"
                warnings.append(f"the onset moves by {shift:+.3g} when the initial perturbation is halved (at "
                                f"{vary} = {near.value:.6g}): the response is not yet linear; the shift is in the "
                                f"budget; a smaller perturbation gives the linear onset")
        else:
            checks["amplitude"] = f"failed: the run at half the perturbation gave no growth rate: {r2.message}"
            warnings.append(f"amplitude check failed: {r2.message}")
    elif amplitude_check and not scaled:
        checks["amplitude"] = ("skipped: the scenario has no perturbation to scale (no [perturbation] and no "
                               "start value X_0 of an angle or angular rate)")
        warnings.append("the amplitude check did not run: nothing in the scenario sets the initial perturbation "
                        "(give a [perturbation] or a start value such as psi_0); the budget has no amplitude part")
    elif amplitude_check:
        checks["amplitude"] = "failed: no onset at the first step to check the amplitude at"
        warnings.append("the amplitude check did not run (no onset at the first step)")
    else:
        checks["amplitude"] = "skipped: amplitude_check=False"
        warnings.append("the amplitude check was skipped (amplitude_check=False): the budget has no amplitude part")
    conv = None
    step_err = None
    if len(bad) == 0:
        o = [s_.onset for s_ in searches]
        h1, h2 = steps[-2], steps[-1]
        rr = (h1 / h2) ** p
        ext = (rr * o[-1] - o[-2]) / (rr - 1)
        u1, u2 = searches[-2].uncertainty or 0.0, searches[-1].uncertainty or 0.0
        ext_u = math.hypot(rr * u2, u1) / abs(rr - 1)
        est = o[-1] - ext
        step_err = SAFETY * abs(est)
        conv = {"steps": steps, "onsets": o, "change": o[-1] - o[-2],
                "relative_change": (o[-1] - o[-2]) / abs(o[-1]) if o[-1] else None,
                "assumed_order": p, "extrapolated": ext, "extrapolated_uncertainty": ext_u,
                "estimated_error": est, "relative_estimated_error": est / abs(o[-1]) if o[-1] else None,
                "safety_factor": SAFETY, "step_tolerance": step_tolerance}
        checks["step"] = "passed"
        if o[-1] and abs(est) > step_tolerance * abs(o[-1]):
            need = h2 * (step_tolerance * abs(o[-1]) / abs(est)) ** (1.0 / p)
            conv["suggested_step"] = need
            checks["step"] = f"failed: step error {est / abs(o[-1]):+.2%} > {step_tolerance:.2%}"
            warnings.append(f"coupling too coarse for this onset: at macro step {h2:g} s the onset is off by about "
                            f"{est:+.3g} ({est / abs(o[-1]):+.2%}, from the steps {h1:g} and {h2:g} s, order {p}), "
                            f"more than {step_tolerance:.2%}; use step <= {need:.2g} s (or take the extrapolated "
                            f"onset {ext:.6g})")
    else:
        checks["step"] = f"failed: no onset at step {bad[0].step:g} s ({bad[0].reason})"
        warnings.append(f"the step check did not run: {bad[0].reason}; the budget has no step part, so the interval "
                        "is too small")
    ampv = abs(amp["onset_shift"]) if amp and amp["significant"] else 0.0
    fit2 = COVERAGE * fin.fit
    budget = {"fit": fit2, "refinement": fin.refinement, "step": step_err, "amplitude": ampv,
              "coverage_factor": COVERAGE,
              "amplitude_measured": amp["onset_shift"] if amp else None}
    total = math.sqrt(sum(x * x for x in (fit2, fin.refinement, step_err or 0.0, ampv)))
    budget["total"] = total
    if replaced:
        budget["run_warnings_replaced"] = replaced
    if notes:
        budget["notes"] = notes
    if ana is not None and ana.get("onset") is not None:
        ana["relative_difference"] = (fin.onset - ana["onset"]) / abs(ana["onset"])
        ana["inside_interval"] = abs(fin.onset - ana["onset"]) <= total
        if conv:
            ana["relative_difference_extrapolated"] = (conv["extrapolated"] - ana["onset"]) / abs(ana["onset"])
    status = "warning" if warnings or any(not c.startswith("passed") for c in checks.values()) else "ok"
    parts = ", ".join(f"{n} {budget[n]:.2g}" if budget[n] is not None else f"{n} not estimated"
                      for n in ("fit", "refinement", "step", "amplitude"))
    msg = (f"onset of shimmy at {vary} = {fin.onset:.6g} ± {total:.2g} ({parts}; macro step {fin.step:g} s)")
    if conv:
        msg += (f"; at step {steps[-2]:g} s: {conv['onsets'][-2]:.6g}; extrapolated to step 0 (order {p}): "
                f"{conv['extrapolated']:.6g}")
    if ana and ana.get("onset") is not None:
        msg += f"; analysis ({ana['model']}): {ana['onset']:.6g}"
    return finish(status, msg, fin.onset, total, conv, budget)


def _check_vary(s, vary: str) -> None:
    """The varied name must be a parameter or start value of its FMU (a build parameter of a built
    FMU too), never an input a connection drives (ParameterError)."""
    fmu, _, name = vary.partition(".")
    for c in s.connections:
        if c.dst_fmu == fmu and c.dst_var == name:
            raise ParameterError(f"--vary '{vary}' is an input driven by the connection {c.src} -> {c.dst}: its "
                                 "value comes from that output, so varying it changes nothing; vary a parameter")
    info = (s._info or {}).get("fmus", {}).get(fmu)
    if info is None:
        return
    v = info.vars.get(name)
    if v is None:
        f = s.fmus[fmu]
        if f.model is not None:
            from .scenario import _declaration
            decl = _declaration(f.model)
            if name in decl.parameters or name in getattr(decl, "aliases", {}):
                return
        params = [n for n, x in info.vars.items() if x.causality == "parameter"]
        raise ParameterError(f"--vary '{vary}': FMU '{fmu}' has no variable or parameter '{name}' (its parameters: "
                             f"{', '.join(params) or 'none'})")
    if v.causality not in ("parameter", "input") or v.variability == "constant":
        raise ParameterError(f"--vary '{vary}' is {v.variability} {v.causality}; only a parameter (or an "
                             "unconnected input) can be varied")


def _search_steps(evaluate, k, lo, hi, steps, xtol, max_runs, amp_check: bool):
    """The onset searches at every macro step and the amplitude run: returns (searches, (run, run
    at half the perturbation) or None).  k = 1: :func:`_search_steps_serial`; k >= 2:
    :func:`_search_steps_parallel` (the two first steps overlapped)."""
    if k >= 2 and len(steps) >= 2:
        return _search_steps_parallel(evaluate, k, lo, hi, steps, xtol, max_runs, amp_check)
    return _search_steps_serial(evaluate, k, lo, hi, steps, xtol, max_runs, amp_check)


def _search_finer(evaluate, k, lo, hi, h, prev: OnsetSearch, xtol, max_runs, *, initial=(), piggyback=()):
    """The onset at macro step h from the coarser search ``prev``: in a narrow bracket around its
    onset (± 4 of its uncertainty, at least 2 % of the range), the whole range if that bracket
    shows no sign change."""
    w = max(4 * (prev.uncertainty or 0.0), 0.02 * (hi - lo))
    a, b = max(lo, prev.onset - w), min(hi, prev.onset + w)
    srch = find_onset(evaluate, a, b, h, xtol=xtol, max_runs=max_runs, k=k, piggyback=piggyback, initial=initial)
    if srch.onset is None and (a, b) != (lo, hi):
        first = srch.extra_runs
        srch = find_onset(evaluate, lo, hi, h, xtol=xtol, max_runs=max_runs, initial=srch.runs, k=k)
        srch.extra_runs = first
    return srch


def _later_steps(evaluate, k, lo, hi, steps, out: list, xtol, max_runs) -> list:
    """The searches at the steps after those in ``out``, one after the other."""
    for h in steps[len(out):]:
        prev = out[-1]
        out.append(find_onset(evaluate, lo, hi, h, xtol=xtol, max_runs=max_runs, k=k) if prev.onset is None
                   else _search_finer(evaluate, k, lo, hi, h, prev, xtol, max_runs))
    return out


def _search_steps_serial(evaluate, k, lo, hi, steps, xtol, max_runs, amp_check: bool):
    """The onset searches at every macro step, one step after the other (each finer one starting
    from a narrow bracket around the coarser onset), each in rounds of k points.  The amplitude
    check (the run nearest the first onset at half the perturbation) is submitted with the second
    step's first round.  (Searching the steps side by side over the whole range was measured
    slower: the finer step then cannot start from the coarser onset.)"""
    out: list[OnsetSearch] = []
    amp_run = None
    amp_pt = None
    for i, h in enumerate(steps):
        pig = []
        if i == 1 and amp_check and out[0].onset is not None:
            near = min((r for r in out[0].runs if r.status == "ok"), key=lambda r: abs(r.value - out[0].onset))
            amp_pt = near
            pig = [(near.value, near.step, 0.5)]
        if i == 0 or out[-1].onset is None:
            srch = find_onset(evaluate, lo, hi, h, xtol=xtol, max_runs=max_runs, k=k, piggyback=pig)
        else:
            srch = _search_finer(evaluate, k, lo, hi, h, out[-1], xtol, max_runs, piggyback=pig)
        if pig:
            amp_run = (amp_pt, srch.extra_runs[0] if srch.extra_runs else None)
        out.append(srch)
    if amp_check and amp_run is None and out[0].onset is not None:
        near = min((r for r in out[0].runs if r.status == "ok"), key=lambda r: abs(r.value - out[0].onset))
        amp_run = (near, evaluate([(near.value, near.step, 0.5)])[0])
    return out, amp_run


def _predict_finer(fine: RunRate, coarse: "_Search", lo: float, hi: float, xtol: float):
    """Where the growth rate at the finer step crosses zero, from one finer run: the coarse step's
    growth-rate curve near ``fine.value`` (the parabola through its three runs nearest to it, else
    its bracket's line) shifted by what the step changes there, σ_fine(x) ≈ σ_coarse(x) + Δ with
    Δ = σ_fine(x1) − σ_coarse(x1) (the step error of the onset is small against the bracket, so Δ
    is nearly constant across it).  Returns (z, half width ε of a bracket that holds the zero) or
    None: ε covers 3 fit errors, a fifth of the predicted move |z − x1| (the slope at the finer
    step differs a little: by 5 % for the delay tyre and 1 % for the creep tyre on the caster
    between 1 and 0.5 ms, measured), the coarse curve's own interpolation error and 2 xtol."""
    a, b = coarse.a, coarse.b
    poly = np.polyfit([a.value, b.value], [a.rate, b.rate], 1)
    ok = sorted((r for r in coarse.runs if r.status == "ok"), key=lambda r: abs(r.value - fine.value))[:3]
    if len(ok) == 3 and len({r.value for r in ok}) == 3:
        poly = np.polyfit([r.value for r in ok], [r.rate for r in ok], 2)
    x1 = fine.value
    q = np.array(poly, dtype=float)
    q[-1] += fine.rate - float(np.polyval(poly, x1))
    roots = np.roots(q)
    roots = roots[np.abs(roots.imag) <= 1e-12 * max(1.0, float(np.max(np.abs(roots))))].real
    roots = roots[(roots > lo) & (roots < hi)]
    d1 = np.polyder(q)
    if len(roots):
        z = float(roots[np.argmin(np.abs(roots - x1))])
    else:
        s1 = float(np.polyval(d1, x1))
        if not (math.isfinite(s1) and s1 != 0):
            return None
        z = x1 - fine.rate / s1
    slope = float(np.polyval(d1, z))
    if not (math.isfinite(z) and math.isfinite(slope) and slope != 0 and lo < z < hi):
        return None
    e_c = float(np.median([r.rate_error for r in ok])) if ok else fine.rate_error
    noise = math.hypot(fine.rate_error, e_c) / abs(slope)
    eps = max(3 * noise, 0.2 * abs(z - x1), coarse.result().refinement or 0.0, 2 * xtol)
    return z, eps


def _search_steps_parallel(evaluate, k, lo, hi, steps, xtol, max_runs, amp_check: bool):
    """The two first macro steps h, h2 overlapped, for k >= 2 workers (the rounds, not the runs,
    are the wall time; a run at h2 costs h/h2 runs at h):

    1. rounds of k points at h until its bracket has been refined once (the range's ends, then
       k points around the regula-falsi point);
    2. one round with the search at h's next point x1 at both steps (and at h at half the
       perturbation: the amplitude run), so the steps are compared at one value; the h points
       fill the other workers while the h2 run takes its longer time;
    3. one round of k points at h2 around the zero predicted from it (:func:`_predict_finer`,
       i.e. Richardson's shift of the h curve by the measured step effect); with the h2 run at
       x1 these give the h2 bracket, narrow and refined (three runs close to the zero);
    4. more rounds (regula falsi and inverse quadratic interpolation) only for a search not yet
       converged; a prediction that misses (no sign change among the h2 runs) falls back to the
       search around the h onset (:func:`_search_finer`).

    Later steps follow one after the other.  Returns (searches, amp run or None)."""
    h, h2 = steps[0], steps[1]
    s0 = _Search(lo, hi, h, k=k, xtol=xtol, max_runs=max_runs)
    while not s0.done and not s0.refined:
        s0.accept(evaluate([(float(x), h, 1.0) for x in s0.propose()]))
    if s0.a is None:      # no sign change at h (or a run failed): the finer step over the whole range
        out = [s0.result(), find_onset(evaluate, lo, hi, h2, xtol=xtol, max_runs=max_runs, k=k)]
        return _later_steps(evaluate, k, lo, hi, steps, out, xtol, max_runs), None
    # 2. the overlap round: the h2 run takes h/h2 times as long as an h run, so each of the other
    # k - 1 workers has room for about h/h2 runs at h (one of them the amplitude run)
    room = max(1, (k - 1) * max(1, int(h / h2 + 1e-9)) - (1 if amp_check else 0))
    xs = [] if s0.done else s0.propose(min(room, k))
    est = s0.result().onset
    x1 = min(xs, key=lambda x: abs(x - est)) if xs else est
    if amp_check:
        amp_v = x1 if xs else min((r for r in s0.runs if r.status == "ok"), key=lambda r: abs(r.value - est)).value
    batch = [(float(x1), h2, 1.0)] + [(float(x), h, 1.0) for x in xs]
    if amp_check:
        batch.append((float(amp_v), h, 0.5))
    res = evaluate(batch)
    fine = [res[0]]
    if xs:
        s0.accept(res[1:1 + len(xs)])
    amp_run = None
    if amp_check and s0.a is not None:
        near = next((r for r in s0.runs if r.value == amp_v and r.status == "ok"), None)
        amp_run = (near, res[-1]) if near is not None else None
    s1 = None
    failed = next((r for r in fine if r.status != "ok"), None)
    pred = _predict_finer(fine[0], s0, lo, hi, xtol) if failed is None and s0.a is not None else None
    if pred is not None:
        # 3. k points at h2 around the predicted zero (and the h search's next point beside them)
        z, eps = pred
        pts = [z - eps, z + eps] if k == 2 else list(np.linspace(z - eps, z + eps, k))
        pts = sorted({min(max(p, lo), hi) for p in pts} - {x1})
        extra = [] if s0.done else s0.propose(1)
        res = evaluate([(float(x), h2, 1.0) for x in pts] + [(float(x), h, 1.0) for x in extra])
        fine += res[:len(pts)]
        if extra:
            s0.accept(res[len(pts):])
        failed = next((r for r in fine if r.status != "ok"), None)
        if failed is None:
            s1 = _Search.from_runs(fine, h2, k=k, xtol=xtol, max_runs=max_runs)
            if s1 is not None:
                s1.rounds = 2
                # 4. until both have converged (the h search, nearly there, one point a round)
                while not (s0.done and s1.done):
                    p0 = [] if s0.done else s0.propose(None if s1.done else 1)
                    p1 = [] if s1.done else s1.propose()
                    res = evaluate([(float(x), h, 1.0) for x in p0] + [(float(x), h2, 1.0) for x in p1])
                    if p0:
                        s0.accept(res[:len(p0)])
                    if p1:
                        s1.accept(res[len(p0):])
    while not s0.done:
        s0.accept(evaluate([(float(x), h, 1.0) for x in s0.propose()]))
    first = s0.result()
    if failed is not None:
        second = OnsetSearch(h2, None, None, fine, f"the run at {failed.value:g} (step {h2:g} s) gave no growth "
                             f"rate: {failed.message}", rounds=2 if len(fine) > 1 else 1)
    elif s1 is not None:
        second = s1.result()
    elif first.onset is None:
        second = find_onset(evaluate, lo, hi, h2, xtol=xtol, max_runs=max_runs, k=k, initial=fine)
    else:
        second = _search_finer(evaluate, k, lo, hi, h2, first, xtol, max_runs, initial=fine)
    if first.onset is None:
        amp_run = None
    return _later_steps(evaluate, k, lo, hi, steps, [first, second], xtol, max_runs), amp_run


def analytic_onset(scenario: str | os.PathLike | Mapping, vary: str, lo: float, hi: float, *, base_dir=None) -> dict | None:
    """The in-process stability boundary of the scenario's wheel in [lo, hi], where the analysis
    knows it: one of our tyre models (``model`` = creep-tyre / delay-tyre, kind tyre) on the
    ``caster-vehicle``, or a towed-wheel FMU (creep-tyre, delay-tyre, string-tyre, schlippe-dietrich)
    behind the ``tow-vehicle``, varying a parameter of either.  The analysis parameters are the union of the
    tyre's build parameters and the vehicle's build parameters and start values (the two
    declarations share the names I_A, l, v).  Returns None when the scenario is not such a pair.
    ``scenario`` may be a loaded :class:`~.scenario.Scenario` (not loaded again)."""
    from .scenario import Scenario, load_scenario

    s = scenario if isinstance(scenario, Scenario) else load_scenario(scenario, base_dir=base_dir)
    wheels = [f for f in s.fmus.values() if f.model in ("creep-tyre", "delay-tyre", "string-tyre", "schlippe-dietrich")
              and f.kind == "towed-wheel"]
    tows = [f for f in s.fmus.values() if f.model == "tow-vehicle"]
    if len(wheels) == 1 and len(tows) == 1 and len(s.fmus) == 2:
        # a towed-wheel FMU behind the laterally rigid tow-vehicle: the wheel's own model, with the
        # vehicle's speed v (shimmy_fmu.harness.vehicles.tow_vehicle_model)
        tyres, cars = wheels, tows
    else:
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
            if k in ("psi_0", "Omega_0", "q0_0", "q1_0", "q2_0", "n_points", "history_points", "dt_max"):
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


