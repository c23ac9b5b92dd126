"""The engine that runs inside a shimmy-fmu FMU: hybrid ODE stepping with events (numpy only).

An FMU built by :func:`shimmy_fmu.fmu_build.build_fmu` carries a *spec* (JSON, written at build
time from the model declaration) and a library of CasADi-generated C functions.  The engine
reads both and advances the model between communication points:

* the right-hand side of the active mode is integrated with
  :class:`~.integrator.DormandPrince` — the same integrator (same code, bundled into the FMU) as
  the in-process :func:`shimmy_fmu.analysis.simulate.simulate` runs for hybrid models (modes,
  events); single-mode models without events run its compiled form instead, in both places
  (:mod:`.dopri_c`, the engine :class:`~.fmu_cstep.CStepEngine`);
* **communication points do not disturb the integration**: while the inputs stay the same, the
  integrator keeps stepping with its own error-controlled steps and the outputs at a
  communication point are read from its dense output.  So any communication step size gives the
  same trajectory (``canHandleVariableCommunicationStepSize`` is honest), and with the vehicle
  side held at rest the step sequence is the one of the in-process simulation.  When an input
  changes, the integrator restarts at the communication point from the (dense-output) state there;
* mode switches are events (zeros of the declared switching functions) located on the dense
  output by the integrator; the new mode's state is taken from the old mode's states and
  auxiliary expressions by name (continuity);
* a change of the towing speed ``v`` at a communication point (FMI inputs are constant over a
  step) is applied as the velocity jump ``x += (dx/dv) Δv`` generated at build time from the
  Lagrangian (see the build module); as the step shrinks this converges to the v̇ terms of
  Lagrange's equations;
* :meth:`OdeEngine.get_state` / :meth:`OdeEngine.set_state` copy *all* hidden state (integrator,
  mode, time, inputs, pending event), so that an FMU rolled back re-steps bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .integrator import DormandPrince, Event


class EngineError(RuntimeError):
    """A model-level failure inside the FMU (singular surface reached, too many events, non-finite
    state).  The FMU logs the message and refuses the step."""


def check_parameter(name: str, value: float, lo: float, hi: float, lo_incl: bool, hi_incl: bool) -> str | None:
    """The error message for a parameter value outside its declared interval, or None if it is admissible."""
    ok = math.isfinite(value)
    if ok and lo is not None and math.isfinite(lo):
        ok = value >= lo if lo_incl else value > lo
    if ok and hi is not None and math.isfinite(hi):
        ok = value <= hi if hi_incl else value < hi
    if ok:
        return None
    lo_s = "-inf" if lo is None or not math.isfinite(lo) else f"{lo:g}"
    hi_s = "inf" if hi is None or not math.isfinite(hi) else f"{hi:g}"
    lb = "[" if lo_incl and lo is not None and math.isfinite(lo) else "("
    rb = "]" if hi_incl and hi is not None and math.isfinite(hi) else ")"
    return f"parameter '{name}' = {value!r} is outside {lb}{lo_s}, {hi_s}{rb}"


class _Cached:
    """The switching-function vector of a mode, evaluated once per (t, x) the integrator asks about."""

    __slots__ = ("fn", "u", "p", "_t", "_x", "_val")

    def __init__(self, fn, u, p):
        self.fn, self.u, self.p = fn, u, p
        self._t, self._x, self._val = None, None, None

    def __call__(self, t, x):
        if x is not self._x or t != self._t:
            self._val = self.fn(x, self.u, self.p)
            self._t, self._x = t, x
        return self._val


class OdeEngine:
    """Hybrid ODE engine for one FMU instance.

    Args:
        spec: the build-time specification (see :mod:`shimmy_fmu.fmu_build`).
        funcs: name -> callable ``f(x, u, p) -> array`` (compiled C or the fallback).
    """

    def __init__(self, spec: dict, funcs: dict):
        self.spec = spec
        self.funcs = funcs
        self.modes = spec["modes"]
        self.p_names = list(spec["p_names"])
        self.p = np.array(spec["p_default"], dtype=float)
        self.u = np.array(spec["u_default"], dtype=float)
        self.mode = spec["default_mode"]
        self.t = 0.0
        self.x = np.zeros(len(self.modes[self.mode]["states"]))
        self.integ: DormandPrince | None = None
        self.pending = None  # a terminal event located beyond the last communication point
        self.rtol, self.atol = 1e-9, 1e-12
        self.t_stop = math.inf
        self.n_events = 0
        self.event_log: list = []

    # -- set-up ------------------------------------------------------------------------------
    def configure(self, params: dict, init: dict, u: np.ndarray, p_inputs: dict, t0: float,
                  t_stop: float | None, rtol: float, atol: float) -> None:
        """Set parameters, initial states, inputs and tolerances and start the integrator at t0."""
        for k, v in params.items():
            self.p[self.p_names.index(k)] = float(v)
        for k, v in p_inputs.items():
            self.p[self.p_names.index(k)] = float(v)
        self.u = np.array(u, dtype=float)
        self.mode = self.spec["default_mode"]
        states = self.modes[self.mode]["states"]
        self.x = np.array([float(init[s]) for s in states], dtype=float)
        self.t = float(t0)
        self.t_stop = math.inf if t_stop is None else float(t_stop)
        self.rtol, self.atol = float(rtol), float(atol)
        self.pending = None
        self.n_events = 0
        self._start()

    def _rhs(self):
        fn = self.funcs[self.modes[self.mode]["rhs"]]
        if hasattr(fn, "bind"):
            g = fn.bind(self.u, self.p)
            return lambda t, x: g(x)
        u, p = self.u.copy(), self.p.copy()
        return lambda t, x: fn(x, u, p)

    def _events(self):
        m = self.modes[self.mode]
        evs = []
        if m.get("switch") and m["events"]:
            cache = _Cached(self.funcs[m["switch"]], self.u.copy(), self.p.copy())
            for e in m["events"]:
                i = int(e["index"])
                evs.append(Event(e["name"], (lambda t, x, i=i: float(cache(t, x)[i])), int(e["direction"]), True))
        return evs

    def _start(self, h0: float | None = None) -> None:
        f = self._rhs()
        if not np.all(np.isfinite(f(self.t, self.x))):
            raise EngineError(f"non-finite derivative at t={self.t:g} in mode '{self.mode}' "
                              f"(state {self.x.tolist()}); check parameters and initial state")
        self.integ = DormandPrince(f, self.t, self.x, rtol=self.rtol, atol=self.atol, h0=h0, events=self._events())
        self.pending = None

    # -- inputs ----------------------------------------------------------------------------------
    def set_inputs(self, u: np.ndarray, p_inputs: dict) -> None:
        """New input values at the current communication point ``self.t``.  If anything changed, apply
        the speed jump (if declared) and restart the integrator at ``self.t``."""
        u = np.asarray(u, dtype=float)
        changed = not np.array_equal(u, self.u)
        dv = 0.0
        for k, v in p_inputs.items():
            j = self.p_names.index(k)
            if float(v) != self.p[j]:
                changed = True
                if k == self.spec.get("speed_parameter"):
                    dv = float(v) - self.p[j]
        if not changed:
            return
        x = self.state_at(self.t)
        jump = self.modes[self.mode].get("dv")
        if dv != 0.0 and jump:
            x = x + self.funcs[jump](x, self.u, self.p) * dv
        self.u = u.copy()
        for k, v in p_inputs.items():
            self.p[self.p_names.index(k)] = float(v)
        self.x = x
        # restart where the inputs changed, with the step size the error control had reached
        self._start(h0=self.integ.h if self.integ is not None else None)

    # -- stepping ----------------------------------------------------------------------------------
    def state_at(self, t: float) -> np.ndarray:
        """The state at ``t`` (between the integrator's last two points)."""
        integ = self.integ
        if t == integ.t or (t < integ.t and integ.t_old == integ.t):
            # at the end point, or in the gap between an event and the restart after it (the
            # restart state holds there, as in the in-process simulation's samples)
            return integ.x.copy()
        if not (integ.t_old <= t <= integ.t):
            raise EngineError(f"internal: state requested at t={t!r} outside the last step "
                              f"[{integ.t_old!r}, {integ.t!r}]")
        return integ.dense(t)

    def advance(self, t_end: float) -> None:
        """Advance from ``self.t`` to ``t_end`` (a communication point), switching modes at events."""
        max_events = int(self.spec.get("max_events_per_step", 1000))
        max_steps = int(self.spec.get("max_internal_steps", 5000))
        n_ev = n_steps = 0
        while True:
            if self.pending is not None and self.pending.t <= t_end:
                self._switch(self.pending)
                self.pending = None
                n_ev += 1
                if n_ev > max_events:
                    raise EngineError(f"more than {max_events} mode switches in one communication step at "
                                      f"t={self.t:g} (chattering); use a smaller step or check the parameters")
                continue
            if self.integ.t >= t_end:
                break
            if self.pending is not None:
                break
            n_steps += 1
            if n_steps > max_steps:   # bounded work per doStep: the host gets fmi2Error, not a hang
                raise EngineError(f"more than {max_steps} internal steps in one communication step (to t={t_end:g}), "
                                  f"the last of h={self.integ.h:.3g} at t={self.integ.t:.10g} in mode '{self.mode}' "
                                  f"(state {np.round(self.integ.x, 8).tolist()}): the model is too stiff or diverged "
                                  f"here; use a smaller communication step or less extreme parameters/inputs")
            limit = self.t_stop if self.t_stop > t_end else t_end
            hits = self.integ.step(limit)
            if hits and hits[-1].terminal:
                self.pending = hits[-1]
        self.t = t_end
        self.x = self.state_at(t_end)
        if not np.isfinite(self.x).all():
            raise EngineError(f"non-finite state {self.x.tolist()} at t={t_end:g} in mode '{self.mode}'")

    def _switch(self, hit) -> None:
        m = self.modes[self.mode]
        ev = m["events"][hit.index]
        action = ev.get("action", "switch")
        te, xe = float(hit.t), np.array(hit.x, dtype=float)
        if action == "error":
            raise EngineError(ev.get("message", f"event '{ev['name']}'") + f" at t={te:.12g} "
                              f"(state {np.round(xe, 10).tolist()})")
        target = ev["target"]
        guard = ev.get("guard")
        if guard is not None:
            tm = self.modes[target]
            xt = self._map_state(xe, target)
            val = float(self.funcs[tm["switch"]](xt, self.u, self.p)[int(guard["index"])])
            if not val >= float(guard.get("min", 0.0)):
                target = guard.get("else", self.mode)
        if target == self.mode:
            xnew = xe
        else:
            xnew = self._map_state(xe, target)
        self.event_log.append((te, ev["name"], self.mode, target))
        if len(self.event_log) > 64:  # bounded: only the latest switches are kept for diagnostics
            del self.event_log[:-64]
        self.n_events += 1
        self.mode = target
        self.t = te
        self.x = xnew
        self._start()

    def _map_state(self, x: np.ndarray, target: str) -> np.ndarray:
        src = self.modes[self.mode]
        names = src["states"]
        aux = None
        out = []
        for s in self.modes[target]["states"]:
            if s in names:
                out.append(x[names.index(s)])
            else:
                if aux is None:
                    aux = self.funcs[src["switch"]](x, self.u, self.p)
                out.append(aux[src["aux_names"].index(s)])
        return np.array(out, dtype=float)

    # -- outputs -----------------------------------------------------------------------------------
    def outputs(self, u: np.ndarray, p_inputs: dict) -> np.ndarray:
        """The Real port outputs at the current time for the inputs ``u``/``p_inputs`` now set (direct
        feedthrough: a new towing speed already shows its velocity jump)."""
        p = self.p.copy()
        dv = 0.0
        for k, v in p_inputs.items():
            j = self.p_names.index(k)
            if k == self.spec.get("speed_parameter"):
                dv = float(v) - p[j]
            p[j] = float(v)
        x = self.x
        jump = self.modes[self.mode].get("dv")
        if dv != 0.0 and jump:
            x = x + self.funcs[jump](x, self.u, self.p) * dv
        return self.funcs[self.modes[self.mode]["ports"]](x, np.asarray(u, dtype=float), p)

    # -- state ------------------------------------------------------------------------------------
    def get_state(self) -> dict[str, Any]:
        """Independent copies of all hidden state."""
        pend = None
        if self.pending is not None:
            h = self.pending
            pend = (h.name, h.index, float(h.t), np.array(h.x, dtype=float).copy(), h.direction, h.terminal)
        return {"t": self.t, "x": self.x.copy(), "mode": self.mode, "p": self.p.copy(), "u": self.u.copy(),
                "integ": self.integ.get_state() if self.integ is not None else None, "pending": pend,
                "n_events": self.n_events, "rtol": self.rtol, "atol": self.atol, "t_stop": self.t_stop,
                "event_log": list(self.event_log)}

    def set_state(self, s: dict[str, Any]) -> None:
        """Restore a state from :meth:`get_state` (copies; the argument can be restored again)."""
        from .integrator import EventHit

        self.t = float(s["t"])
        self.x = np.array(s["x"], dtype=float).copy()
        self.mode = s["mode"]
        self.p = np.array(s["p"], dtype=float).copy()
        self.u = np.array(s["u"], dtype=float).copy()
        self.rtol, self.atol, self.t_stop = float(s["rtol"]), float(s["atol"]), float(s["t_stop"])
        self.n_events = int(s["n_events"])
        self.event_log = list(s["event_log"])
        self.integ = DormandPrince(self._rhs(), self.t, self.x, rtol=self.rtol, atol=self.atol,
                                   events=self._events())
        if s["integ"] is not None:
            self.integ.set_state(s["integ"])
        p = s["pending"]
        self.pending = None if p is None else EventHit(p[0], p[1], p[2], np.array(p[3]).copy(), p[4], p[5])
