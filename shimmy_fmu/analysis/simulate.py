r"""Time simulation of a declared model: generic ODEs and the rolling/sliding hybrid wheel.

:func:`simulate` integrates a model with the Dormand–Prince 5(4) integrator the FMUs run, sampling
the dense output on a grid: for a run in one mode without switching events, with constant inputs,
the compiled C integrator of :mod:`shimmy_fmu.runtime.dopri_c` (option ``stepper``, default
``"auto"``: when a C compiler is found; the mode's right-hand side is generated as C by CasADi and
compiled once into a cache), sampled as the FMU engine samples at its communication points, so
that such an FMU reproduces the simulation bit for bit; otherwise (modes, events, inputs that are
functions of time) the numpy-only Python integrator of :mod:`shimmy_fmu.runtime.integrator` (the
code the hybrid FMUs run), which is the same method.  Models of kind ``"dde"`` are delegated to
:func:`shimmy_fmu.analysis.dde.simulate.simulate`.

**Generic ODE.**  One mode (the default or ``options["mode"]``) is integrated.  If that mode has
switching functions and no transition rule is known for the model, the run stops at the first
zero of one of them and says so in ``status``.

**Rolling/sliding hybrid** (models with a ``rolling`` mode whose switching functions are
``stick_margin`` and ``cos_psi`` and a ``sliding`` mode with ``slip_speed`` and aux ``v_Px``,
``v_Py``, e.g. ``rigid-wheel``; Stépán 1998, Sec. 3):

* *rolling* (Eq. 2) while ``stick_margin`` = μ_s N − |F| >= 0 (condition 4).  At its zero (located
  as a root, bracket < ``event_tol`` = 1e-12 s) the wheel starts *sliding*; the sliding state is the
  rolling state plus the rolling aux ``p_dot``, ``phi_dot`` (velocities are continuous; v_P = 0).
* *the start of sliding from v_P = 0.*  The sliding equations (Eq. 5) contain v_P/|v_P|, undefined at
  v_P = 0.  Friction enters them linearly, so the contact-point acceleration is affine in the
  friction direction e: a_P(e) = a_0 + B e with B = −μ_d N J_P M⁻¹ J_Pᵀ (negative definite).  The
  physical direction is the one consistent with the slip it produces, a_P ∥ e, |a_P| = s > 0:
  a = (I − B/s)⁻¹ a_0 with |a| = s, a scalar equation with a unique root (a_P is the minimiser of
  the strictly convex ½ aᵀW⁻¹a + μ_d N |a| − aᵀW⁻¹a_0, W = −B/(μ_d N)), which exists iff the force
  needed to stay stuck exceeds μ_d N.  a_0 and B are measured from the model's own sliding
  right-hand side at states with v_P = ε e (ε = 1e-9 m/s, three directions).  The integration then
  starts after one Heun step of length τ = min(4·slip_tol/s, 1e-4 s) with that friction direction
  (local error O(τ³)), where |v_P| ≈ 4·slip_tol and the direction are well defined.
* *back to rolling.*  In sliding the event is |v_P| = ``slip_tol`` falling (default
  min(1e3·rtol, 1e-4)·v, i.e. 1e-5 m/s at rtol = 1e-8: the loose-tolerance integration of the
  discontinuous friction law chatters in a band of a few rtol·|velocity| around v_P = 0 and never
  reaches a smaller threshold; a larger threshold than 1e-4·v takes near misses of v_P = 0 for
  sticks.  Use rtol <= 1e-7 for the hybrid model: at rtol = 1e-6 sticks may be missed or found
  late).  From there a tight sub-integration (rtol 1e-12) follows the slip down to
  slip_tol/1000, and two Newton steps on v_P·a_P = 0 (Heun steps with the friction direction held)
  give the zero t* of the slip.  If the predicted minimum of |v_P| is above slip_tol/10, the slip
  only passes by zero (v_P turns around the origin): no event, sliding goes on.  At t* the rolling
  state (ψ, Ω, p) is formed and the force needed for rolling is evaluated: if ``stick_margin`` >= 0
  (|F| <= μ_s N) the wheel rolls on; otherwise the slip reverses (event ``slip_reversal``,
  sliding → sliding) and sliding restarts from v_P = 0 as above.
* *chattering guard (documented rule).*  If ``chatter_count`` (default 20) consecutive switches each
  follow the previous one within ``chatter_dt`` (default 1e-6 s), the run stops with a status
  naming the time: the trajectory grazes the stick/slip boundary (a Zeno accumulation) and the
  hybrid model cannot continue meaningfully there.
* *the singular surface* cos ψ = 0 of the rolling equations is an event (|cos ψ| falls to
  ``singular_tol``, default 1e-2, i.e. |ψ| > 89.4°: the trajectories approach the surface only
  asymptotically, swinging ever closer to ±π/2); the run stops there and the status says so (the real wheel does
  not roll there; it slides first if μ_s is finite and switching is on).

Samples: on the grid ``dt_out``; at each event the state is sampled twice (old and new mode,
same time), as in Modelica result files.  A state not active in the current mode is taken from
the mode's aux expression of the same name if there is one (rolling: ``p_dot``, ``phi_dot``),
NaN otherwise.  Outputs: every aux and switching expression of the modes (NaN where a mode lacks
it) and the declared outputs (default mode only, NaN elsewhere).

**Energy balance** used by the tests (derived here, not in the model): with T, U the kinetic and
potential energies, the work–energy theorem for the wheel + caster reads
d(T+U)/dt = P_tow − d_psi Ω² − d_p ṗ (ṗ − ẏ_v) − s (p − y_v) ẏ_v + F·v_P, where F·v_P is the aux
``friction_power`` in sliding (0 in rolling: v_P = 0).  P_tow is the power of the force the vehicle
exerts on the king pin along ξ (it keeps ξ_A = v t).  The ξ-momentum balance of the two bodies,
with ξ_G = v t − (l/2) cos ψ and ξ_C = v t − l cos ψ, gives

    F_tow,ξ + F_ξ = m_c ξ̈_G + m_w ξ̈_C = (m_c/2 + m_w) l (Ω² cos ψ + Ω̇ sin ψ),
    F_ξ = F_x cos ψ − F_y sin ψ  (the ground force at P in ground axes),

so P_tow = v [(m_c/2 + m_w) l (Ω² cos ψ + Ω̇ sin ψ) − F_x cos ψ + F_y sin ψ].
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import casadi as ca
import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import AnalysisError, ParameterError
from shimmy_fmu.runtime.hybrid_rules import (CONTACT_DEFAULTS, SlidingContact, can_roll, default_slip_tol,
                                             is_chattering, singular_event, slip_event, state_by_name,
                                             stick_event)
from shimmy_fmu.runtime import dopri_c
from shimmy_fmu.runtime.integrator import H_MAX, DormandPrince, Event, IntegrationError

from .results import SimulationResult

from .fastfn import _python_source, fast_function  # noqa: F401  (moved there; names kept here)

# ------------------------------------------------------------------------------------------------
# numeric functions of one mode
# ------------------------------------------------------------------------------------------------
class _ModeFns:
    """Numeric right-hand side, aux and switching functions of one mode at fixed parameters."""

    def __init__(self, model: Model, mode: str, p: np.ndarray, u_of_t: Callable[[float], list]):
        self.name = mode
        self.states = model.state_names(mode)
        self.aux_names = model.aux_names(mode)
        self.switch_names = list(model.mode(mode).switching)
        self._p = p.tolist()
        self._u = u_of_t
        self._rhs = fast_function(model.rhs_function(mode))
        self._aux = fast_function(model.aux_function(mode))
        x, m = model.x_sym(mode), model.mode(mode)
        self._sw = {k: fast_function(ca.Function(f"sw_{mode}_{k}", [x, model.u_sym, model.p_sym], [e]))
                    for k, e in m.switching.items()}
        self._extra: dict[str, Callable] = {}
        if "v_Px" in m.aux and "v_Py" in m.aux:
            vp = ca.vertcat(m.aux["v_Px"], m.aux["v_Py"])
            self._extra["vP"] = fast_function(ca.Function(f"vP_{mode}", [x, model.u_sym, model.p_sym], [vp]))
            self._extra["JvP"] = fast_function(ca.Function(f"JvP_{mode}", [x, model.u_sym, model.p_sym],
                                                           [ca.densify(ca.jacobian(vp, x))]))

    def rhs(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.array(self._rhs(x.tolist(), self._u(t), self._p)[0])

    def aux(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.array(self._aux(x.tolist(), self._u(t), self._p)[0])

    def switching(self, name: str, t: float, x: np.ndarray) -> float:
        return self._sw[name](x.tolist(), self._u(t), self._p)[0][0]

    def vP(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.array(self._extra["vP"](x.tolist(), self._u(t), self._p)[0])

    def JvP(self, t: float, x: np.ndarray) -> np.ndarray:
        return np.array(self._extra["JvP"](x.tolist(), self._u(t), self._p)[0]).reshape(len(self.states), 2).T


def is_rolling_sliding(model: Model) -> bool:
    """True if the model has the rolling/sliding contact structure of ``rigid-wheel`` (see module doc)."""
    m = model.modes
    if "rolling" not in m or "sliding" not in m:
        return False
    r, s = m["rolling"], m["sliding"]
    return ({"stick_margin", "cos_psi"} <= set(r.switching) and "slip_speed" in s.switching
            and {"v_Px", "v_Py"} <= set(s.aux) and {"p_dot", "phi_dot"} <= set(r.aux)
            and set(r.states) <= set(s.states) and {"p_dot", "phi_dot"} <= set(s.states))


_OPTION_DEFAULTS: dict[str, Any] = {
    "dt_out": None, "rtol": 1e-8, "atol": 1e-10, "mode": None, "switching": True, "max_steps": 2_000_000,
    # the contact-rule tolerances: one source with the FMU (runtime/hybrid_rules.py)
    "slip_tol": CONTACT_DEFAULTS["slip_tol"], "singular_tol": CONTACT_DEFAULTS["singular_tol"],
    "chatter_count": CONTACT_DEFAULTS["chatter_count"], "chatter_dt": CONTACT_DEFAULTS["chatter_dt"],
    "max_events": 100_000,
    "event_tol": 1e-12, "event_samples": True, "h_max": H_MAX, "t0": 0.0,
    "stepper": "auto",
}

_STEPPERS = ("auto", "c", "python")


def _options(options: Mapping[str, Any] | None) -> dict:
    opts = dict(_OPTION_DEFAULTS)
    bad = [k for k in (options or {}) if k not in _OPTION_DEFAULTS]
    if bad:
        raise ParameterError(f"unknown simulate option '{bad[0]}'; options: {', '.join(_OPTION_DEFAULTS)}")
    opts.update(options or {})
    for k in ("rtol", "atol", "singular_tol", "chatter_dt", "event_tol", "h_max"):
        v = opts[k]
        if not (isinstance(v, (int, float)) and v > 0):
            raise ParameterError(f"simulate option '{k}' = {v!r} must be a number > 0")
    if opts["dt_out"] is not None and not (isinstance(opts["dt_out"], (int, float)) and opts["dt_out"] > 0):
        raise ParameterError(f"simulate option 'dt_out' = {opts['dt_out']!r} must be a number > 0")
    if opts["stepper"] not in _STEPPERS:
        raise ParameterError(f"simulate option 'stepper' = {opts['stepper']!r} is not one of "
                             f"{', '.join(repr(k) for k in _STEPPERS)}")
    return opts


class HybridSimulator:
    """Integrates a model's modes with mode switching (the engine behind :func:`simulate`).

    Also used directly by :mod:`shimmy_fmu.analysis.chaos` for many short runs without sampling.

    Args:
        model: the declaration.
        values: resolved physical parameter values (``model.resolve(...)``).
        inputs: input values (float) or functions of time, by name.
        options: as for :func:`simulate` (already validated by ``_options``).
    """

    def __init__(self, model: Model, values: Mapping[str, float], inputs: Mapping[str, Any] | None,
                 options: Mapping[str, Any]):
        self.model = model
        self.values = dict(values)
        self.opts = dict(options)
        inputs = dict(inputs or {})
        bad = [k for k in inputs if k not in model.inputs]
        if bad:
            raise ParameterError(f"'{bad[0]}' is not an input of model {model.name} "
                                 f"(inputs: {', '.join(model.inputs) or 'none'})")
        consts = {k: v for k, v in inputs.items() if not callable(v)}
        funcs = {k: v for k, v in inputs.items() if callable(v)}
        u0 = model.u_vector(consts).tolist()
        if funcs:
            names = list(model.inputs)

            def u_of_t(t, u0=u0, funcs=funcs, names=names):
                u = list(u0)
                for k, fn in funcs.items():
                    u[names.index(k)] = float(fn(t))
                return u
        else:
            def u_of_t(t, u0=u0):
                return u0
        self.u_of_t = u_of_t
        self.input_functions = sorted(funcs)
        p = model.p_vector(self.values)
        self.hybrid = bool(self.opts["switching"]) and is_rolling_sliding(model)
        if self.opts.get("slip_tol") is None:
            # the loose integration chatters in a band ~ a few rtol·|v_P scale| around v_P = 0
            # capped at 1e-4·v: a larger threshold takes near misses of v_P = 0 for sticks
            self.opts["slip_tol"] = default_slip_tol(self.opts["rtol"], float(self.values.get("v", 1.0)))
        elif not (isinstance(self.opts["slip_tol"], (int, float)) and self.opts["slip_tol"] > 0):
            raise ParameterError(f"simulate option 'slip_tol' = {self.opts['slip_tol']!r} must be a number > 0")
        wanted = list(model.modes) if self.hybrid else [self.opts["mode"] or model.default_mode]
        self.fns = {m: _ModeFns(model, m, p, u_of_t) for m in wanted}
        self.contact: SlidingContact | None = None
        if self.hybrid:
            fs, fr = self.fns["sliding"], self.fns["rolling"]
            self.contact = SlidingContact(
                fs.rhs, fs.vP, fs.JvP, lambda t, x: fs.switching("slip_speed", t, x), self._velocity_slots(),
                self.sliding_to_rolling_state, lambda t, x: fr.switching("cos_psi", t, x),
                lambda t, x: fr.switching("stick_margin", t, x))
        if self.hybrid and self.values.get("mu_d", 0.0) > self.values.get("mu_s", math.inf):
            raise ParameterError(f"mu_d = {self.values['mu_d']:g} > mu_s = {self.values['mu_s']:g} (model "
                                 f"{model.name}): dynamic friction above static friction makes the "
                                 f"stick/slip switching ill-posed; give mu_d <= mu_s")

    # -- events per mode ---------------------------------------------------------------------------
    def mode_events(self, mode: str, extra: tuple[Event, ...] = ()) -> tuple[Event, ...]:
        """Terminal switching events of ``mode`` followed by ``extra`` events."""
        fn = self.fns[mode]
        evs: list[Event] = []
        if self.hybrid and mode == "rolling":
            evs.append(stick_event(lambda t, x: fn.switching("stick_margin", t, x)))
        if self.hybrid or (is_rolling_sliding(self.model) and mode == "rolling"):
            if mode == "rolling":
                evs.append(singular_event(lambda t, x: fn.switching("cos_psi", t, x), self.opts["singular_tol"]))
        if self.hybrid and mode == "sliding":
            evs.append(slip_event(lambda t, x: fn.switching("slip_speed", t, x), self.opts["slip_tol"]))
        if not self.hybrid and not is_rolling_sliding(self.model):
            for k in fn.switch_names:
                evs.append(Event(k, lambda t, x, k=k: fn.switching(k, t, x), 0, True))
        return tuple(evs) + tuple(extra)

    # -- the contact transitions (the rules: shimmy_fmu.runtime.hybrid_rules, shared with the FMU) -------
    def _velocity_slots(self) -> tuple[int, int]:
        s = self.fns["sliding"].states
        return s.index("p_dot"), s.index("phi_dot")

    def rolling_to_sliding_state(self, t: float, xr: np.ndarray) -> np.ndarray:
        """Sliding state continuous with the rolling state ``xr`` (velocities from the rolling aux)."""
        fr, fs = self.fns["rolling"], self.fns["sliding"]
        return state_by_name(fs.states, fr.states, xr, fr.aux_names, fr.aux(t, xr))

    def sliding_to_rolling_state(self, xs: np.ndarray) -> np.ndarray:
        return state_by_name(self.fns["rolling"].states, self.fns["sliding"].states, xs)

    def project_no_slip(self, t: float, xs: np.ndarray) -> np.ndarray:
        """Correct ṗ, φ̇ of a sliding state so that v_P = 0 (see :meth:`SlidingContact.project_no_slip`)."""
        return self.contact.project_no_slip(t, xs)

    def rhs_with_slip_direction(self, t: float, x: np.ndarray, e) -> np.ndarray:
        """Sliding right-hand side with the friction direction forced to −e
        (see :meth:`SlidingContact.rhs_with_slip_direction`)."""
        return self.contact.rhs_with_slip_direction(t, x, e)

    def slip_start(self, t: float, xs: np.ndarray) -> tuple[float, np.ndarray, dict] | None:
        """Start sliding from a state with v_P = 0: the consistent friction direction and one Heun step.

        Returns:
            ``(t_start, x_start, info)`` or None if the friction μ_d N can hold the contact (no slip
            develops); see :meth:`SlidingContact.slip_start`.
        """
        return self.contact.slip_start(t, xs, self.opts["slip_tol"])

    def slip_zero(self, tA: float, xA: np.ndarray) -> tuple[float, np.ndarray]:
        """From the slip-threshold event, the zero (minimum) of |v_P| (see :meth:`SlidingContact.slip_zero`)."""
        return self.contact.slip_zero(tA, xA, self.opts["slip_tol"])

    # -- the run -----------------------------------------------------------------------------------
    def run(self, t0: float, x0: np.ndarray, mode: str, t_end: float, *, t_samples: np.ndarray | None = None,
            extra_events: Mapping[str, tuple[Event, ...]] | None = None,
            on_event: Callable[[str, Any], bool] | None = None) -> dict:
        """Integrate from ``(t0, x0)`` in ``mode`` to ``t_end``.

        Args:
            t_samples: increasing sample times (dense output); None for none.
            extra_events: mode -> non-terminal events to record (e.g. Poincaré sections).
            on_event: called as ``on_event(mode, hit)`` for every extra event hit; return True to stop.

        Returns:
            dict with ``samples`` (list of (t, mode, x)), ``events`` ([{t, name, from, to}]),
            ``hits`` (extra event hits as (mode, EventHit)), ``status``, ``t``, ``x``, ``mode``,
            ``n_steps``, ``n_fevals``, ``time_in`` (mode -> time spent).
        """
        o = self.opts
        extra_events = dict(extra_events or {})
        ts = np.asarray(t_samples if t_samples is not None else [], dtype=float)
        samples: list = []
        events: list[dict] = []
        hits_out: list = []
        switch_times: list[float] = []
        time_in = {m: 0.0 for m in self.fns}
        status = "ok"
        j = 0
        fn = self.fns[mode]
        x = np.array(x0, dtype=float)
        t = float(t0)

        def sample_upto(t_hi, solver, mode_name, inclusive=True):
            nonlocal j
            while j < ts.size and (ts[j] <= t_hi if inclusive else ts[j] < t_hi):
                tj = ts[j]
                xj = solver.x.copy() if tj >= solver.t else (solver.dense(tj) if tj >= solver.t_old else solver.x)
                samples.append((tj, mode_name, xj))
                j += 1

        # start-up decisions (the initial state may not be admissible for the requested mode)
        pending = self._initial_transition(t, x, mode) if self.hybrid else None
        if pending is not None:
            mode, t, x, evlist = pending
            events.extend(evlist)
            fn = self.fns[mode]
        try:
            solver = DormandPrince(fn.rhs, t, x, rtol=o["rtol"], atol=o["atol"], h_max=o["h_max"],
                                   events=self.mode_events(mode, extra_events.get(mode, ())),
                                   event_tol=o["event_tol"], max_steps=o["max_steps"])
        except ValueError as exc:
            raise AnalysisError(f"cannot start model {self.model.name} in mode {mode} at t={t:g}: {exc}; the "
                                f"equations are singular at this initial state (e.g. sliding with v_P = 0 and "
                                f"switching off); change the initial state or the mode") from None
        n_steps_total = 0
        while solver.t < t_end:
            if solver.n_steps >= o["max_steps"]:
                status = (f"stopped at t={solver.t:.10g}: more than max_steps={o['max_steps']} steps; raise the "
                          f"option max_steps or shorten t_end")
                break
            t_before = solver.t
            try:
                hits = solver.step(t_end)
            except IntegrationError as exc:
                status = f"stopped at t={solver.t:.10g} in mode {mode}: {exc}"
                break
            time_in[mode] += solver.t - t_before
            sample_upto(solver.t, solver, mode)
            stop = False
            for hit in hits:
                if not hit.terminal:
                    hits_out.append((mode, hit))
                    if on_event is not None and on_event(mode, hit):
                        stop = True
            if stop:
                status = "stopped by the caller's event handler"
                break
            if not (hits and hits[-1].terminal):
                continue
            hit = hits[-1]
            res = self._transition(mode, hit)
            if res[0] is None:  # stop (singular surface, unknown rule)
                events.append({"t": float(hit.t), "name": hit.name, "from": mode, "to": None})
                status = res[1]
                break
            new_mode, t_new, x_new, evlist, x_at_event, x_before = res
            for ev in evlist:
                ev["t"] = float(ev["t"])
            events.extend(evlist)
            for ev in evlist:
                switch_times.append(ev["t"])
            if o["event_samples"] and evlist:
                samples.append((evlist[0]["t"], mode, x_before))
                samples.append((evlist[0]["t"], new_mode, x_at_event))
            if len(events) > o["max_events"]:
                status = (f"stopped at t={hit.t:.10g}: more than max_events={o['max_events']} mode switches; "
                          f"raise the option max_events")
                break
            n = o["chatter_count"]
            if is_chattering(switch_times, n, o["chatter_dt"]):
                status = (f"stopped at t={switch_times[-1]:.10g}: stick-slip chattering, {n} consecutive switches "
                          f"each within chatter_dt={o['chatter_dt']:g} s (the trajectory grazes the boundary of "
                          f"condition (4)); change mu_s/mu_d or the initial state, or raise chatter_count")
                break
            n_steps_total += solver.n_steps
            mode = new_mode
            fn = self.fns[mode]
            # samples in the (tiny) gap between the event and the restart of the integration
            while j < ts.size and ts[j] < t_new:
                samples.append((ts[j], mode, x_new.copy()))
                j += 1
            try:
                solver = DormandPrince(fn.rhs, t_new, x_new, rtol=o["rtol"], atol=o["atol"], h_max=o["h_max"],
                                       h0=solver.h, events=self.mode_events(mode, extra_events.get(mode, ())),
                                       event_tol=o["event_tol"], max_steps=o["max_steps"])
            except ValueError as exc:
                status = f"stopped at t={t_new:.10g} entering mode {mode}: {exc}"
                break
        n_steps_total += solver.n_steps
        samples.sort(key=lambda s: s[0])  # stable: event pairs keep their order
        return {"samples": samples, "events": events, "hits": hits_out, "status": status, "t": solver.t,
                "x": solver.x.copy(), "mode": mode, "n_steps": n_steps_total, "time_in": time_in}

    # -- the compiled integrator (one mode, no events, constant inputs) ------------------------------
    def c_stepper_obstacle(self, mode: str) -> str | None:
        """Why the run in ``mode`` cannot use the compiled Dormand–Prince, or None if it can.

        The compiled integrator (:mod:`shimmy_fmu.runtime.dopri_c`, the one the FMUs run) integrates
        one right-hand side with constant inputs and parameters and locates no events."""
        if self.hybrid:
            return (f"model {self.model.name} switches between its modes {', '.join(self.model.modes)} "
                    f"(rolling/sliding rules), and the compiled stepper integrates one mode without events")
        evs = self.mode_events(mode)
        if evs:
            return (f"mode {mode} of model {self.model.name} has switching events "
                    f"({', '.join(e.name for e in evs)}), which the compiled stepper does not locate")
        if self.input_functions:
            return (f"input(s) {', '.join(self.input_functions)} are functions of time; the compiled stepper "
                    f"takes constant inputs")
        if self.opts["h_max"] != H_MAX:
            return (f"option h_max = {self.opts['h_max']!r} is set; the compiled stepper's step-size cap is fixed "
                    f"at {H_MAX!r} s (the FMUs')")
        return None

    def run_compiled(self, t0: float, x0: np.ndarray, mode: str, t_end: float, stepper: dopri_c.CDormandPrince,
                     *, t_samples: np.ndarray | None = None) -> dict:
        """As :meth:`run`, integrated by the compiled Dormand–Prince ``stepper`` (see
        :meth:`c_stepper_obstacle` for when that is possible).

        The sampling is the FMU engine's at its communication points: for each sample time the
        integrator steps (steps limited by ``t_end``, the FMU's stop time) until it is reached and the
        state there is read from the dense output; so an FMU of the model stepped on the sample grid
        with stop time ``t_end`` takes exactly these steps.

        Returns:
            the dict of :meth:`run` (no events, no hits).
        """
        o = self.opts
        c = stepper
        c.set_inputs(self.u_of_t(t0), self.model.p_vector(self.values))
        if c.start(t0, x0, o["rtol"], o["atol"]):
            raise AnalysisError(f"cannot start model {self.model.name} in mode {mode} at t={t0:g}: non-finite "
                                f"derivative at the initial state {np.asarray(x0).tolist()}; the equations are "
                                f"singular there: change the initial state or the parameters")
        ts = np.asarray(t_samples if t_samples is not None else [], dtype=float)
        ts = ts[ts <= t_end]
        keep = ts.size
        if keep == 0 or ts[-1] < t_end:
            ts = np.append(ts, t_end)  # integrate to the end even if nothing is sampled there
        rc, X = c.advance_grid(ts, t_end, o["max_steps"])
        samples = [(float(ts[j]), mode, X[j].copy()) for j in range(min(len(X), keep))]
        status = "ok"
        if rc == 3:
            status = (f"stopped at t={c.t:.10g}: more than max_steps={o['max_steps']} steps; raise the option "
                      f"max_steps or shorten t_end")
        elif rc:
            status = (f"stopped at t={c.t:.10g} in mode {mode}: {dopri_c.ERRORS.get(rc, rc)} at "
                      f"h={c.h:.3g} (state {np.round(c.x, 8).tolist()}); check the model/state or loosen "
                      f"rtol/atol")
        return {"samples": samples, "events": [], "hits": [], "status": status, "t": c.t, "x": c.x, "mode": mode,
                "n_steps": c.n_steps, "time_in": {m: (c.t - t0 if m == mode else 0.0) for m in self.fns}}

    def _initial_transition(self, t: float, x: np.ndarray, mode: str):
        """Apply the contact rules to an initial state that is not admissible for ``mode``."""
        if mode == "rolling":
            if abs(self.fns["rolling"].switching("cos_psi", t, x)) <= self.opts["singular_tol"]:
                raise ParameterError(f"initial psi = {x[0]:g} lies on the singular surface cos(psi) = 0 of the "
                                     f"rolling equations; start with |psi| < pi/2")
            if self.fns["rolling"].switching("stick_margin", t, x) < 0:
                xs = self.rolling_to_sliding_state(t, x)
                st = self.slip_start(t, xs)
                if st is not None:
                    return "sliding", st[0], st[1], [{"t": t, "name": "stick_margin", "from": "rolling",
                                                      "to": "sliding"}]
            return None
        if mode == "sliding" and self.fns["sliding"].switching("slip_speed", t, x) <= self.opts["slip_tol"]:
            xr = self.sliding_to_rolling_state(x)
            c = self.contact
            if can_roll(c.cos_psi, c.stick_margin, t, xr, self.opts["singular_tol"]):
                return "rolling", t, xr, [{"t": t, "name": "slip_speed", "from": "sliding", "to": "rolling"}]
            st = self.slip_start(t, x)
            if st is None:
                raise AnalysisError(f"initial sliding state at t={t:g} has no slip and cannot start slipping; "
                                    f"start in mode rolling")
            return "sliding", st[0], st[1], []
        return None

    def _transition(self, mode: str, hit):
        """The mode after a terminal event, as ``(new_mode, t_start, x_start, events, x_new_at_event,
        x_old_at_event)``, or ``(None, status)`` to stop."""
        t, x = hit.t, hit.x
        if not self.hybrid or hit.name not in ("stick_margin", "slip_speed"):
            if hit.name == "cos_psi":
                return (None, f"stopped at t={t:.10g}: the trajectory reached the singular surface cos(psi) = 0 "
                              f"(psi = {x[0]:+.6f} rad, |cos psi| <= {self.opts['singular_tol']:g}) of the rolling "
                              f"equations (Eq. 2); the real wheel would not roll there: it slides first when "
                              f"mu_s is finite and switching is on")
            return (None, f"stopped at t={t:.10g}: switching function '{hit.name}' of mode {mode} reached zero "
                          f"and no transition rule is known for model {self.model.name}")
        if hit.name == "stick_margin":
            xs = self.rolling_to_sliding_state(t, x)
            st = self.slip_start(t, xs)
            if st is None:  # only possible if mu_d N can hold what mu_s N cannot: excluded above
                return (None, f"stopped at t={t:.10g}: rolling is no longer admissible but no slip develops "
                              f"(mu_d >= mu_s?)")
            t1, x1, info = st
            return "sliding", t1, x1, [{"t": t, "name": "stick_margin", "from": "rolling", "to": "sliding"}], xs, x
        # slip speed fell to slip_tol: a true zero of v_P, or a near miss (v_P passes by the origin)?
        kind, tz, xz, other = self.contact.slip_event(t, x, self.opts["slip_tol"], self.opts["singular_tol"])
        if kind == "near_miss":
            return "sliding", t, x, [], x, x
        if kind == "rolling":
            xr = other
            return "rolling", tz, xr, [{"t": tz, "name": "slip_speed", "from": "sliding", "to": "rolling"}], xr, xz
        st = other
        if st is None:
            return (None, f"stopped at t={tz:.10g}: the slip vanished, rolling needs more than mu_s N, yet no "
                          f"slip develops (inconsistent friction data)")
        t1, x1, info = st
        return "sliding", t1, x1, [{"t": tz, "name": "slip_reversal", "from": "sliding", "to": "sliding"}], \
            self.project_no_slip(tz, xz), xz


def _resolve_model(model: Model | str) -> Model:
    return get_model(model) if isinstance(model, str) else model


def compiled_stepper(model: Model, mode: str, cc: str) -> dopri_c.CDormandPrince:
    """The compiled Dormand–Prince of one mode of ``model`` (the integrator the model's FMUs run).

    The mode's right-hand side (``Model.rhs_function``, densified as the FMU build does) is
    generated as C by CasADi's CodeGenerator, joined with the integrator's C
    (:func:`shimmy_fmu.runtime.dopri_c.c_source`) and compiled with the FMU build's flags into the
    cache of :func:`shimmy_fmu.runtime.dopri_c.compiled_library` (compiled once per content, loaded
    once per process).  Parameter values are not part of the C (they are an input), so one library
    serves every parameter set.

    Args:
        model: the declaration.
        mode: the mode to integrate.
        cc: the C compiler.

    Returns:
        a new :class:`~shimmy_fmu.runtime.dopri_c.CDormandPrince` (own buffers and state).

    Raises:
        AnalysisError: if compiling fails.
    """
    f = model.rhs_function(mode)
    if not f.sparsity_out(0).is_dense():  # as fmu_build: the stepper reads a dense derivative
        ins = f.sx_in()
        f = ca.Function(f"dense_{mode}_rhs", ins, [ca.densify(f.call(ins)[0])])
    cg = ca.CodeGenerator("rhs.c", {"with_header": False})
    cg.add(f)
    sources = {"rhs.c": cg.dump(),
               "stepper.c": dopri_c.c_source(f.name(), f.size1_in(0), f.size1_in(1), f.size1_in(2), f.sz_iw(),
                                             f.sz_w())}
    try:
        lib, _ = dopri_c.compiled_library(sources, cc)
    except dopri_c.CompileError as exc:
        raise AnalysisError(f"model {model.name}, mode {mode}: {exc}; use the option stepper='python'") from None
    return dopri_c.CDormandPrince(lib, f.size1_in(0), f.size1_in(1), f.size1_in(2))


def _choose_stepper(m: Model, sim: HybridSimulator, mode: str, wanted: str):
    """(stepper name, compiled stepper or None, reason the Python stepper runs or None)."""
    if wanted == "python":
        return "python", None, "option stepper='python'"
    reason = sim.c_stepper_obstacle(mode)
    cc = None
    if reason is None:
        cc = dopri_c.find_compiler()
        if cc is None:
            reason = "no C compiler was found (set $CC, or install cc, gcc or clang)"
    if reason is not None:
        if wanted == "c":
            raise ParameterError(f"simulate option stepper='c' cannot be used for model {m.name}: {reason}; use "
                                 f"stepper='auto' or 'python'")
        return "python", None, reason
    try:
        return "c", compiled_stepper(m, mode, cc), None
    except AnalysisError as exc:
        if wanted == "c":
            raise
        import warnings

        warnings.warn(f"simulate: the compiled stepper is unavailable, using the Python one: {exc}",
                      RuntimeWarning, stacklevel=3)
        return "python", None, str(exc)


def simulate(model: Model | str, params: Mapping[str, float] | None = None, *, init: Mapping[str, float] | None = None,
             t_end: float, inputs: Mapping[str, Any] | None = None,
             options: Mapping[str, Any] | None = None) -> SimulationResult:
    """Simulate a model from t0 (default 0) to ``t_end``.

    Args:
        model: a :class:`Model` or a registered model name.
        params: parameter overrides by name (physical parameters or aliases).
        init: initial states by name (of the start mode); others take their declared start values.
        t_end: final time (s), > t0.
        inputs: input values by name: numbers, or functions of time ``u(t)``.
        options: ``dt_out`` (sample interval, default (t_end − t0)/1000), ``rtol`` (1e-8), ``atol``
            (1e-10), ``mode`` (start mode; default the model's default mode), ``switching`` (True: use
            the rolling/sliding rules if the model has them; False: stay in the start mode),
            ``slip_tol`` (m/s, default min(1e3·rtol, 1e-4)·v), ``singular_tol`` (1e-2), ``chatter_count``
            (20), ``chatter_dt``
            (1e-6 s), ``max_events`` (100000), ``max_steps`` (2e6), ``event_tol`` (1e-12 s),
            ``event_samples`` (True: sample both sides of each event), ``h_max`` (largest step,
            default the FMUs' ``runtime.integrator.H_MAX`` = 1 s), ``t0`` (0),
            ``stepper`` (``"auto"``: the compiled Dormand–Prince — the FMUs' integrator — when the run
            is eligible (one mode without switching events, no rolling/sliding rules, constant inputs,
            the default ``h_max``) and a C compiler is found, else the Python one; ``"c"``: the compiled one or
            a ParameterError naming why not; ``"python"``).

    Returns:
        :class:`SimulationResult` with ``mode`` per sample and ``events`` [{t, name, from, to}];
        ``extra`` holds ``n_steps``, ``time_in_mode``, the final state, ``stepper`` (``"c"`` or
        ``"python"``: which integrator ran) and ``stepper_reason`` (why the Python one ran, or None).

    Raises:
        ParameterError: for unknown parameters, states, inputs, options or bad values (the message
            names the allowed ones); for ``stepper="c"`` when the run is not eligible or no compiler
            is found (the message names the reason).
        AnalysisError: if the initial state is singular, or ``stepper="c"`` and compiling fails.
    """
    m = _resolve_model(model)
    if m.kind == "dde" and "memory_torque_exact" in m.extras:      # string-tyre: its own exact memory
        from shimmy_fmu.analysis.dde.string_simulate import simulate as string_simulate
        return string_simulate(m, params, init=init, t_end=t_end, inputs=inputs, options=options)
    if m.kind == "dde":
        from shimmy_fmu.analysis.dde.simulate import simulate as dde_simulate  # lazy: optional backend
        return dde_simulate(m, params, init=init, t_end=t_end, inputs=inputs, options=options)
    opts = _options(options)
    values = m.resolve(params)
    t0 = float(opts["t0"])
    try:
        t_end = float(t_end)
    except (TypeError, ValueError):
        raise ParameterError(f"t_end = {t_end!r} is not a number; give the final time in s") from None
    if not (math.isfinite(t_end) and t_end > t0):
        raise ParameterError(f"t_end = {t_end!r} must be finite and > t0 = {t0:g}")
    start_mode = m.mode(opts["mode"]).name
    opts["mode"] = start_mode
    x0 = m.x_vector(init, mode=start_mode)
    sim = HybridSimulator(m, values, inputs, opts)
    dt = opts["dt_out"] or (t_end - t0) / 1000.0
    n = int(math.floor((t_end - t0) / dt + 1e-9))
    grid = t0 + dt * np.arange(n + 1)
    if grid[-1] > t_end:   # k·dt rounded past t_end (0.1·3 = 0.30000000000000004): the sample is t_end's
        grid[-1] = t_end
    elif grid[-1] < t_end - 1e-12 * max(1.0, abs(t_end)):
        grid = np.append(grid, t_end)
    name, stepper, reason = _choose_stepper(m, sim, start_mode, opts["stepper"])
    if stepper is not None:
        run = sim.run_compiled(t0, x0, start_mode, t_end, stepper, t_samples=grid)
    else:
        run = sim.run(t0, x0, start_mode, t_end, t_samples=grid)
    run["stepper"], run["stepper_reason"] = name, reason
    return _to_result(m, values, sim, run)


def _to_result(m: Model, values: dict, sim: HybridSimulator, run: dict) -> SimulationResult:
    samples = run["samples"]
    nS = len(samples)
    t = np.array([s[0] for s in samples], dtype=float)
    modes = [s[1] for s in samples]
    states = {k: np.full(nS, np.nan) for k in m.states}
    out_names: list[str] = []
    for fn in sim.fns.values():
        for k in fn.aux_names:
            if k not in m.states and k not in out_names:
                out_names.append(k)
    decl = [k for k in m.outputs if k not in out_names and k not in m.states]
    outputs = {k: np.full(nS, np.nan) for k in out_names + decl}
    yfun = fast_function(m.output_function()) if decl else None
    p = m.p_vector(values).tolist()
    for i, (ti, mode, x) in enumerate(samples):
        fn = sim.fns[mode]
        for k, v in zip(fn.states, x):
            states[k][i] = v
        aux = fn.aux(ti, x)
        for k, v in zip(fn.aux_names, aux):
            if k in m.states:
                if np.isnan(states[k][i]):
                    states[k][i] = v
            else:
                outputs[k][i] = v
        if yfun is not None and mode == m.default_mode:
            y = yfun(list(x), sim.u_of_t(ti), p)[0]
            for k, v in zip(m.outputs, y):
                if k in outputs:
                    outputs[k][i] = v
    extra = {"n_steps": run["n_steps"], "time_in_mode": run["time_in"], "final_mode": run["mode"],
             "final_time": run["t"], "final_state": dict(zip(sim.fns[run["mode"]].states, run["x"].tolist())),
             "hybrid": sim.hybrid, "stepper": run.get("stepper", "python"),
             "stepper_reason": run.get("stepper_reason")}
    return SimulationResult(m.name, values, t, states, outputs, modes, run["events"], run["status"], extra)


__all__ = ["simulate", "HybridSimulator", "compiled_stepper", "fast_function", "is_rolling_sliding"]
