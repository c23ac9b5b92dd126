r"""Adaptive Dormand–Prince 5(4) integrator with dense output and event location (numpy only).

This module runs inside FMUs, so it imports nothing heavier than numpy.  The same code is used by
the in-process simulation (:func:`shimmy_fmu.analysis.simulate.simulate`).

Method (Dormand & Prince 1980; Hairer, Nørsett & Wanner, *Solving ODEs I*, Sec. II.5 and II.6):

* 7-stage explicit Runge–Kutta pair of orders 5 and 4, first-same-as-last (6 new function
  evaluations per accepted step), local extrapolation (the 5th-order solution is propagated);
* error norm ``sqrt(mean((err_i / (atol + rtol max(|x_i|, |x_new,i|)))^2))``; a step is accepted
  when the norm is <= 1, the next step is ``h · min(10, max(0.2, 0.9 norm^(-1/5)))`` (no growth
  right after a rejection), capped at ``h_max`` (default :data:`H_MAX`, the compiled stepper's
  fixed cap), so that the step never depends on whether a stop time bounds it;
* the free 4th-order continuous extension (Shampine's coefficients, as in Hairer's DOPRI5 and
  scipy's RK45) gives ``x(t_old + θh)`` for θ ∈ [0, 1] from the stages of the last step, at no
  extra function evaluation;
* events: a user function ``g(t, x)`` with a wanted ``direction`` (+1: g goes from < 0 to >= 0,
  −1: from > 0 to <= 0, 0: either).  After each accepted step the sign of g at the end is compared
  with the sign at the start; a change is located on the dense output by the Illinois variant of
  regula falsi with a bisection safeguard, until the bracket is shorter than ``event_tol``
  (default 1e-12 s).  The event time returned is the end of the bracket *after* the crossing, so
  the state there already lies on the new side.  A terminal event truncates the step there.
  A g that is exactly 0 at the start of a step produces no event (the event just handled);
* communication points: :meth:`DormandPrince.advance_to` clips the last step so that it ends
  exactly at the requested time (no interpolation error is added at communication points), and
  keeps the step size the error controller had proposed, so that many short communication
  intervals do not ratchet the step size down;
* fixed memory: the stage array (7 × n) is allocated once; nothing grows with the number of steps;
* :meth:`DormandPrince.get_state` / :meth:`DormandPrince.set_state` return / take independent copies of
  everything that determines the future (t, x, f(t, x), proposed step, the last step's stages for
  dense output, the event signs, counters), so that a rolled-back FMU re-steps bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

try:  # inside an FMU the package may be absent: fall back to a plain RuntimeError base
    from shimmy_fmu.errors import AnalysisError as _ErrorBase
except ImportError:  # pragma: no cover - exercised only in stripped-down FMU resources
    _ErrorBase = RuntimeError


class IntegrationError(_ErrorBase):
    """The integration cannot continue (step-size underflow, non-finite derivatives, too many steps).

    The message names the time, the step size and a remedy."""


# Dormand–Prince 5(4) tableau (Hairer, Nørsett & Wanner, Table II.5.2) ---------------------------
_C = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0])
_A = [
    np.array([]),
    np.array([1 / 5]),
    np.array([3 / 40, 9 / 40]),
    np.array([44 / 45, -56 / 15, 32 / 9]),
    np.array([19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]),
    np.array([9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]),
]
_B = np.array([35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84])
# error weights b - b_hat over the 7 stages (the 7th is f at the new point, FSAL)
_E = np.array([-71 / 57600, 0.0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
# dense output: x(t_old + θ h) = x_old + h Σ_i K_i Σ_j P[i, j] θ^(j+1)
_P = np.array([
    [1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
    [0.0, 0.0, 0.0, 0.0],
    [0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
    [0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
    [0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
    [0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
    [0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423],
])
ORDER = 5
#: the largest step (s) of the FMUs' integrators (this one in the FMU engine and simulate, and the compiled
#: :mod:`.dopri_c`): a property of the problem class (shimmy, vehicle and tyre dynamics: accurate steps at the
#: tolerances used are far below 1 s), not of the stop time.  Without a cap the step grows by up to 10x per
#: accepted step wherever the local error estimate vanishes (frozen inputs make a caster's angle a polynomial
#: in t, which Dormand-Prince integrates exactly) until the trial state overflows and the dense output's
#: theta = (t - t_old)/h underflows: an FMU with no stop time (t_limit = inf) then returned wrong states.
H_MAX = 1.0


@dataclass(frozen=True)
class Event:
    """An event function for :class:`DormandPrince`.

    Attributes:
        name: label reported back in :class:`EventHit`.
        g: ``g(t, x) -> float``; the event is a zero of g.
        direction: +1 (g rising through 0), −1 (falling) or 0 (either).
        terminal: stop the step at the event (True) or only record it (False).
    """

    name: str
    g: Callable[[float, np.ndarray], float]
    direction: int = 0
    terminal: bool = True


@dataclass
class EventHit:
    """A located event: its time (bracket end after the crossing), the state there (a copy),
    the event's index in the event list, the crossing direction (+1/−1) and whether it was terminal."""

    name: str
    index: int
    t: float
    x: np.ndarray
    direction: int
    terminal: bool
    extra: dict = field(default_factory=dict)


def locate_root(fun: Callable[[float], float], a: float, b: float, fa: float, fb: float,
                tol: float, max_iter: int = 200) -> tuple[float, float, int]:
    """Bracketed root of ``fun`` on [a, b] (``fa``, ``fb`` of opposite sign, or ``fb`` == 0).

    Illinois regula falsi with a bisection step whenever the bracket fails to halve in two
    iterations (so the bracket always shrinks at least linearly).

    Returns:
        ``(b_end, a_end, n_evals)``: the final bracket, ``b_end`` on the side of ``b`` (after the
        crossing), ``|b_end − a_end| <= tol`` unless ``max_iter`` was reached.
    """
    n = 0
    if fb == 0.0:
        return b, a, n
    side = 0
    width = abs(b - a)
    stall = 0
    while abs(b - a) > tol and n < max_iter:
        if stall >= 2:
            c = 0.5 * (a + b)
            stall = 0
        else:
            c = b - fb * (b - a) / (fb - fa)
            lo, hi = min(a, b), max(a, b)
            if not (lo < c < hi):
                c = 0.5 * (a + b)
        fc = fun(c)
        n += 1
        if fc == 0.0:
            return c, c, n
        if (fc > 0) == (fb > 0):
            b, fb = c, fc
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = c, fc
            if side == -1:
                fb *= 0.5
            side = -1
        new_width = abs(b - a)
        stall = stall + 1 if new_width > 0.5 * width else 0
        if stall == 0:
            width = new_width
    return b, a, n


class DormandPrince:
    """Adaptive Dormand–Prince 5(4) over ``f(t, x) -> xdot`` (numpy arrays), with dense output and events.

    Args:
        f: right-hand side; must return a float array of the shape of ``x0``.
        t0, x0: initial time and state (copied).
        rtol, atol: relative and absolute tolerances (``atol`` scalar or per component).
        h0: first step (default: Hairer's starting-step heuristic).
        h_max: largest step (default :data:`H_MAX`, the compiled stepper's).
        max_steps: accepted + rejected steps allowed per call of :meth:`advance_to` (guards runaways).
        events: sequence of :class:`Event`.
        event_tol: length of the final event bracket in time (s).

    Raises:
        ValueError: for non-positive tolerances or a non-finite initial state or derivative.
    """

    def __init__(self, f: Callable[[float, np.ndarray], np.ndarray], t0: float, x0, *, rtol: float = 1e-8,
                 atol=1e-10, h0: float | None = None, h_max: float = H_MAX, max_steps: int = 1_000_000,
                 events: Sequence[Event] = (), event_tol: float = 1e-12):
        if not (rtol > 0 and np.all(np.asarray(atol) > 0)):
            raise ValueError(f"tolerances rtol={rtol!r}, atol={atol!r} must be > 0")
        if not (h_max > 0):
            raise ValueError(f"h_max={h_max!r} must be > 0")
        self.f = f
        self.rtol = float(rtol)
        self.atol = np.asarray(atol, dtype=float)
        self.h_max = float(h_max)
        self.max_steps = int(max_steps)
        self.event_tol = float(event_tol)
        self.t = float(t0)
        self.x = np.array(x0, dtype=float).ravel().copy()
        n = self.x.size
        self._K = np.zeros((7, n))
        self._x_old = self.x.copy()
        self._t_old = self.t
        self._h_last = 0.0
        self._Q = None  # dense-output coefficients of the last step (computed lazily)
        self.n_steps = 0
        self.n_rejected = 0
        self.n_fevals = 0
        self.k = self._eval(self.t, self.x)
        if not np.all(np.isfinite(self.k)) or not np.all(np.isfinite(self.x)):
            raise ValueError(f"non-finite initial state or derivative at t={self.t:g}: x={self.x}, f={self.k}")
        self.h = float(h0) if h0 is not None else self._initial_step()
        self.events: tuple[Event, ...] = ()
        self._g = np.zeros(0)
        self.set_events(events)

    # -- basics --------------------------------------------------------------------------------
    def _eval(self, t: float, x: np.ndarray) -> np.ndarray:
        self.n_fevals += 1
        return np.asarray(self.f(t, x), dtype=float).ravel()

    def _scale(self, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
        return self.atol + self.rtol * np.maximum(np.abs(x1), np.abs(x2))

    def _initial_step(self) -> float:
        """Hairer's heuristic (Solving ODEs I, Sec. II.4) for the first step."""
        sc = self._scale(self.x, self.x)
        d0 = math.sqrt(np.mean((self.x / sc) ** 2))
        d1 = math.sqrt(np.mean((self.k / sc) ** 2))
        h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
        h0 = min(h0, self.h_max)
        x1 = self.x + h0 * self.k
        f1 = self._eval(self.t + h0, x1)
        if not np.all(np.isfinite(f1)):
            return min(1e-6, h0)
        d2 = math.sqrt(np.mean(((f1 - self.k) / sc) ** 2)) / h0
        if max(d1, d2) <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / ORDER)
        return min(100 * h0, h1, self.h_max)

    def set_events(self, events: Sequence[Event]) -> None:
        """Replace the event list and record the signs of the new event functions at the current point."""
        self.events = tuple(events)
        self._g = np.array([float(ev.g(self.t, self.x)) for ev in self.events], dtype=float)

    def reset(self, t: float, x, f: Callable | None = None, events: Sequence[Event] | None = None) -> None:
        """Restart from ``(t, x)`` (e.g. after a mode switch), optionally with a new right-hand side and
        events.  The proposed step size is kept; dense output of the previous step is discarded."""
        if f is not None:
            self.f = f
        self.t = float(t)
        self.x = np.array(x, dtype=float).ravel().copy()
        if self.x.size != self._K.shape[1]:
            self._K = np.zeros((7, self.x.size))
        self._x_old = self.x.copy()
        self._t_old = self.t
        self._h_last = 0.0
        self._Q = None
        self.k = self._eval(self.t, self.x)
        if not np.all(np.isfinite(self.k)):
            raise IntegrationError(f"non-finite derivative at t={self.t:.17g} after reset (x={self.x.tolist()}); "
                                   f"the equations are singular at this state")
        self.set_events(self.events if events is None else events)

    # -- state save / restore (FMU rollback) -----------------------------------------------------
    def get_state(self) -> dict:
        """Independent copies of everything that determines the continuation of the integration."""
        return {"t": self.t, "x": self.x.copy(), "k": self.k.copy(), "h": self.h, "K": self._K.copy(),
                "x_old": self._x_old.copy(), "t_old": self._t_old, "h_last": self._h_last, "g": self._g.copy(),
                "n_steps": self.n_steps, "n_rejected": self.n_rejected, "n_fevals": self.n_fevals}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (copies are taken; the argument can be reused)."""
        self.t = float(state["t"])
        self.x = np.array(state["x"], dtype=float).copy()
        self.k = np.array(state["k"], dtype=float).copy()
        self.h = float(state["h"])
        self._K = np.array(state["K"], dtype=float).copy()
        self._x_old = np.array(state["x_old"], dtype=float).copy()
        self._t_old = float(state["t_old"])
        self._h_last = float(state["h_last"])
        self._g = np.array(state["g"], dtype=float).copy()
        self._Q = None
        self.n_steps = int(state["n_steps"])
        self.n_rejected = int(state["n_rejected"])
        self.n_fevals = int(state["n_fevals"])

    # -- dense output -----------------------------------------------------------------------------
    @property
    def t_old(self) -> float:
        """Start of the last step; :meth:`dense` is valid on [t_old, t]."""
        return self._t_old

    def dense(self, t: float) -> np.ndarray:
        """The 4th-order continuous extension of the last step at ``t`` ∈ [t_old, t] (a new array)."""
        if self._h_last == 0.0:
            return self.x.copy()
        if self._Q is None:
            self._Q = self._K.T @ _P  # n × 4
        th = (t - self._t_old) / self._h_last
        return self._x_old + self._h_last * (self._Q @ np.array([th, th * th, th ** 3, th ** 4]))

    # -- stepping ----------------------------------------------------------------------------------
    def step(self, t_limit: float = math.inf) -> list[EventHit]:
        """One accepted step, ending at ``t_limit`` at the latest (exactly there if it is reached).

        Returns:
            the events located in the step, in time order; if the last one is terminal the step was
            truncated at its time (``self.t`` is the event time).

        Raises:
            IntegrationError: if the step size underflows (singular or very stiff equations).
        """
        t, x, K = self.t, self.x, self._K
        if not t_limit > t:
            raise IntegrationError(f"step requested to t_limit={t_limit!r}, which is not after t={t!r}")
        h_prop = min(self.h, self.h_max)
        h = h_prop
        clipped = False
        if t + 1.01 * h >= t_limit:  # land exactly on t_limit, and avoid a sliver step after it
            h = t_limit - t
            clipped = True
        rejected = False
        # the underflow threshold from t alone: not from t_limit, so that it is the same with or without a stop time
        h_min = 16 * np.spacing(max(abs(t), 1e-300))
        while True:
            if h <= h_min:
                raise IntegrationError(
                    f"step size underflow at t={t:.17g} (h={h:.3g}): the equations are singular or extremely "
                    f"stiff here (state {np.round(x, 8).tolist()}); check the model/state or loosen rtol/atol")
            K[0] = self.k
            for i in range(1, 6):
                K[i] = self._eval(t + _C[i] * h, x + h * np.dot(_A[i], K[:i]))
            x_new = x + h * np.dot(_B, K[:6])
            t_new = t_limit if clipped else t + h
            K[6] = self._eval(t_new, x_new)
            r = h * np.dot(_E, K)
            r /= self.atol + self.rtol * np.maximum(np.abs(x), np.abs(x_new))
            en = math.sqrt(float(np.dot(r, r)) / r.size) if r.size else 0.0
            if not math.isfinite(en) or not np.isfinite(x_new).all():
                self.n_rejected += 1
                rejected, clipped = True, False
                h *= 0.25
                continue
            if en <= 1.0:
                fac = 10.0 if en == 0.0 else min(10.0, max(0.2, 0.9 * en ** (-1.0 / ORDER)))
                if rejected:
                    fac = min(1.0, fac)
                h_next = h * fac
                if clipped and not rejected:
                    h_next = max(h_next, h_prop)
                break
            self.n_rejected += 1
            rejected, clipped = True, False
            h *= max(0.2, 0.9 * en ** (-1.0 / ORDER))
        self.n_steps += 1
        self._x_old, self._t_old, self._h_last, self._Q = x.copy(), t, t_new - t, None
        self.h = min(h_next, self.h_max)
        hits = self._locate_events(t, t_new, x_new)
        if hits and hits[-1].terminal:
            te = hits[-1].t
            self.t = te
            self.x = hits[-1].x.copy()
            self.k = self._eval(te, self.x)
            self._g = np.array([float(ev.g(te, self.x)) for ev in self.events], dtype=float)
        else:
            self.t, self.x, self.k = t_new, x_new, K[6].copy()
            self._g = self._g_new
        return hits

    def _locate_events(self, t0: float, t1: float, x1: np.ndarray) -> list[EventHit]:
        if not self.events:
            self._g_new = self._g
            return []
        g_new = np.array([float(ev.g(t1, x1)) for ev in self.events], dtype=float)
        self._g_new = g_new
        hits = []
        for i, ev in enumerate(self.events):
            g0, g1 = self._g[i], g_new[i]
            if g0 == 0.0 or not math.isfinite(g0) or not math.isfinite(g1):
                continue
            if (g0 > 0) == (g1 > 0) and g1 != 0.0:
                continue
            d = 1 if g1 > g0 else -1
            if ev.direction and d != ev.direction:
                continue
            if g1 == 0.0:
                te = t1
            else:
                tol = max(self.event_tol, 4 * np.spacing(max(abs(t0), abs(t1))))
                te, _, _ = locate_root(lambda s, ev=ev: float(ev.g(s, self.dense(s))), t0, t1, g0, g1, tol)
            hits.append(EventHit(ev.name, i, te, x1.copy() if te == t1 else self.dense(te), d, ev.terminal))
        hits.sort(key=lambda e: e.t)
        for j, hit in enumerate(hits):
            if hit.terminal:
                return hits[:j + 1]
        return hits

    def advance_to(self, t_target: float, max_steps: int | None = None) -> list[EventHit]:
        """Step until ``t_target`` is reached exactly, or a terminal event occurs.

        Returns:
            every event located on the way (the last one terminal if the advance stopped early).

        Raises:
            IntegrationError: on step-size underflow or when more than ``max_steps`` steps are needed.
        """
        limit = self.max_steps if max_steps is None else int(max_steps)
        out: list[EventHit] = []
        n0 = self.n_steps
        while self.t < t_target:
            if self.n_steps - n0 >= limit:
                raise IntegrationError(f"more than {limit} steps needed between t={self.t:g} and {t_target:g}; "
                                       f"raise max_steps or check the model for stiffness")
            hits = self.step(t_target)
            out.extend(hits)
            if hits and hits[-1].terminal:
                break
        return out


def integrate(f: Callable[[float, np.ndarray], np.ndarray], t_span: tuple[float, float], x0, *,
              t_eval: Sequence[float] | None = None, rtol: float = 1e-8, atol=1e-10,
              events: Sequence[Event] = (), max_steps: int = 1_000_000) -> dict:
    """Integrate ``x' = f(t, x)`` over ``t_span`` and sample at ``t_eval`` (dense output).

    Stops at the first terminal event.

    Returns:
        dict with ``t`` (array), ``x`` (len(t) × n), ``events`` (list of :class:`EventHit`), ``t_final``,
        ``x_final``, ``n_steps``, ``n_fevals``.
    """
    t0, t1 = float(t_span[0]), float(t_span[1])
    solver = DormandPrince(f, t0, x0, rtol=rtol, atol=atol, events=events, max_steps=max_steps)
    te = np.asarray(t_eval if t_eval is not None else [t0, t1], dtype=float)
    ts, xs, evs = [], [], []
    j = 0
    while j < te.size and te[j] <= t0:
        ts.append(te[j])
        xs.append(solver.x.copy())
        j += 1
    while solver.t < t1:
        if solver.n_steps >= max_steps:
            raise IntegrationError(f"more than {max_steps} steps; raise max_steps")
        hits = solver.step(t1)
        evs.extend(hits)
        while j < te.size and te[j] <= solver.t:
            ts.append(te[j])
            xs.append(solver.x.copy() if te[j] == solver.t else solver.dense(te[j]))
            j += 1
        if hits and hits[-1].terminal:
            break
    return {"t": np.array(ts), "x": np.array(xs).reshape(len(ts), -1), "events": evs, "t_final": solver.t,
            "x_final": solver.x.copy(), "n_steps": solver.n_steps, "n_fevals": solver.n_fevals}


__all__ = ["DormandPrince", "Event", "EventHit", "IntegrationError", "integrate", "locate_root", "ORDER", "H_MAX"]
