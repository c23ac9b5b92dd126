r"""Rolling/sliding contact transitions of the rigid wheel inside an FMU (numpy only).

These are the contact rules of the in-process hybrid simulation
(:class:`shimmy_fmu.analysis.simulate.HybridSimulator`, where they are derived and documented),
written against compiled functions so that the FMU switches exactly as the in-process
simulation does and reproduces it to rounding:

* rolling while ``stick_margin`` >= 0; at its zero the sliding state is the rolling state plus the
  rolling aux ``p_dot``, ``phi_dot``; sliding starts from v_P = 0 in the friction direction that is
  consistent with the slip it produces (a scalar root solved with ``locate_root``), after one
  Heun step of length τ = min(4·slip_tol/s, 1e-4 s);
* in sliding the event is |v_P| = slip_tol falling; a tight sub-integration follows the slip down
  to slip_tol/1000 and two Newton steps give its zero; a near miss (v_P passing by the origin)
  continues sliding; at the zero the wheel rolls on if the force needed for rolling is admissible,
  otherwise the slip reverses (sliding restarts from v_P = 0);
* the singular surface |cos ψ| = singular_tol of the rolling equations stops the FMU with an error;
* the chattering guard: ``chatter_count`` consecutive switches each within ``chatter_dt`` stop it.

Tolerances (``slip_tol`` = 1e3·rtol·v at initialisation, ``singular_tol`` 1e-2, ``chatter_count``
20, ``chatter_dt`` 1e-6 s) are the in-process defaults, stored in the FMU's spec.  The rules
themselves are not copied: both this engine and the in-process simulation call the numpy-only
:mod:`.hybrid_rules` (bundled into the FMU), here on the compiled functions; the tests compare the two.
"""

from __future__ import annotations

import numpy as np

from .fmu_engine import EngineError, OdeEngine
from .hybrid_rules import (SlidingContact, default_slip_tol, is_chattering, singular_event, slip_event, state_by_name,
                           stick_event)
from .integrator import IntegrationError


class RollingSlidingEngine(OdeEngine):
    """:class:`OdeEngine` with the rolling/sliding contact rules of the rigid wheel."""

    def __init__(self, spec: dict, funcs: dict):
        super().__init__(spec, funcs)
        c = spec["contact"]
        self._slip_tol_opt = c["slip_tol"]
        self.slip_tol = 1e-5 if c["slip_tol"] is None else float(c["slip_tol"])
        self.singular_tol = float(c["singular_tol"])
        self.chatter_count = int(c["chatter_count"])
        self.chatter_dt = float(c["chatter_dt"])
        self.switch_times: list[float] = []
        self._ix = {m: {n: i for i, n in enumerate(self.modes[m]["aux_names"])} for m in self.modes}
        s = self.modes["sliding"]["states"]
        # the rules of hybrid_rules on the compiled functions (u, p: the current inputs; t unused)
        self.contact = SlidingContact(
            lambda t, x: self._rhs_of("sliding", x), lambda t, x: self._vP(x), lambda t, x: self._JvP(x),
            lambda t, x: self._sw("sliding", "slip_speed", x), (s.index("p_dot"), s.index("phi_dot")),
            self._sliding_to_rolling, lambda t, x: self._sw("rolling", "cos_psi", x),
            lambda t, x: self._sw("rolling", "stick_margin", x), refine_errors=(IntegrationError, ValueError))

    # -- functions ------------------------------------------------------------------------------
    def _aux(self, mode, x):
        return self.funcs[self.modes[mode]["switch"]](x, self.u, self.p)

    def _sw(self, mode, name, x):
        return float(self._aux(mode, x)[self._ix[mode][name]])

    def _rhs_of(self, mode, x):
        return self.funcs[self.modes[mode]["rhs"]](x, self.u, self.p)

    def _vP(self, x):
        return self.funcs["sliding_vP"](x, self.u, self.p)

    def _JvP(self, x):
        n = len(self.modes["sliding"]["states"])
        return self.funcs["sliding_JvP"](x, self.u, self.p).reshape(n, 2).T

    # -- events: as the in-process simulation -------------------------------------------------------
    def _events(self):
        aux_fn = self.funcs[self.modes[self.mode]["switch"]]
        u, p = self.u.copy(), self.p.copy()
        ix = self._ix[self.mode]
        if self.mode == "rolling":
            i_st, i_cs = ix["stick_margin"], ix["cos_psi"]
            return [stick_event(lambda t, x: float(aux_fn(x, u, p)[i_st])),
                    singular_event(lambda t, x: float(aux_fn(x, u, p)[i_cs]), self.singular_tol)]
        i_sl = ix["slip_speed"]
        return [slip_event(lambda t, x: float(aux_fn(x, u, p)[i_sl]), self.slip_tol)]

    def configure(self, *args, **kwargs) -> None:
        super().configure(*args, **kwargs)
        self.switch_times = []
        if self._slip_tol_opt is None:
            # as the in-process default: the loose integration chatters in a band ~ a few rtol·|v_P|
            # around v_P = 0 (v: the towing speed at initialisation)
            self.slip_tol = default_slip_tol(self.rtol, float(self.p[self.p_names.index("v")]))
            self._start()
        if self.p[self.p_names.index("mu_d")] > self.p[self.p_names.index("mu_s")]:
            raise EngineError(f"mu_d = {self.p[self.p_names.index('mu_d')]:g} > mu_s = "
                              f"{self.p[self.p_names.index('mu_s')]:g}: dynamic friction above static friction "
                              f"makes stick/slip switching ill-posed; give mu_d <= mu_s")
        # an initial rolling state that static friction cannot hold starts sliding at once
        x = self.x
        if abs(self._sw("rolling", "cos_psi", x)) <= self.singular_tol:
            raise EngineError(f"initial psi = {x[0]:g} lies on the singular surface cos(psi) = 0 of the rolling "
                              f"equations; start with |psi| < pi/2")
        if self._sw("rolling", "stick_margin", x) < 0:
            xs = self._rolling_to_sliding(x)
            st = self.contact.slip_start(self.t, xs, self.slip_tol)
            if st is not None:
                t0 = self.t
                self.mode, self.t, self.x = "sliding", st[0], st[1]
                self.event_log.append((t0, "stick_margin", "rolling", "sliding"))
                self.n_events += 1
                self._start()
                self.t = t0   # the FMU stays at the start time; the restart state holds until st[0]

    # -- state maps -----------------------------------------------------------------------------------
    def _rolling_to_sliding(self, xr):
        r = self.modes["rolling"]
        return state_by_name(self.modes["sliding"]["states"], r["states"], xr, r["aux_names"], self._aux("rolling", xr))

    def _sliding_to_rolling(self, xs):
        return state_by_name(self.modes["rolling"]["states"], self.modes["sliding"]["states"], xs)

    # -- the switch ----------------------------------------------------------------------------------
    def _switch(self, hit) -> None:
        te, xe = float(hit.t), np.array(hit.x, dtype=float)
        h_prev = self.integ.h
        if hit.name == "cos_psi":
            raise EngineError(f"the caster reached the singular surface cos(psi) = 0 at t={te:.10g} (psi = "
                              f"{xe[0]:+.6f} rad, |cos psi| <= {self.singular_tol:g}) of the rolling equations (Eq. 2); "
                              f"the FMU cannot continue")
        if hit.name == "stick_margin":
            xs = self._rolling_to_sliding(xe)
            st = self.contact.slip_start(te, xs, self.slip_tol)
            if st is None:
                raise EngineError(f"at t={te:.10g} rolling is no longer admissible but no slip develops (mu_d >= mu_s?)")
            new_mode, t_new, x_new, name, t_ev = "sliding", st[0], st[1], "stick_margin", te
        else:
            kind, tz, xz, other = self.contact.slip_event(te, xe, self.slip_tol, self.singular_tol)
            if kind == "near_miss":
                # a near miss: v_P passes by the origin; sliding goes on from the event point
                self.mode, self.t, self.x = "sliding", te, xe
                self._start(h0=h_prev)
                return
            if kind == "rolling":
                new_mode, t_new, x_new, name, t_ev = "rolling", tz, other, "slip_speed", tz
            else:
                st = other
                if st is None:
                    raise EngineError(f"at t={tz:.10g} the slip vanished, rolling needs more than mu_s N, yet no "
                                      f"slip develops (inconsistent friction data)")
                new_mode, t_new, x_new, name, t_ev = "sliding", st[0], st[1], "slip_reversal", tz
        self.switch_times.append(t_ev)
        if len(self.switch_times) > self.chatter_count:
            del self.switch_times[:-self.chatter_count]
        n = self.chatter_count
        st_ = self.switch_times
        if is_chattering(st_, n, self.chatter_dt):
            raise EngineError(f"stick-slip chattering at t={st_[-1]:.10g}: {n} consecutive switches each within "
                              f"{self.chatter_dt:g} s (the trajectory grazes the boundary of condition (4))")
        self.event_log.append((t_ev, name, self.mode, new_mode))
        if len(self.event_log) > 64:
            del self.event_log[:-64]
        self.n_events += 1
        self.mode, self.t, self.x = new_mode, float(t_new), np.array(x_new, dtype=float)
        self._start(h0=h_prev)

    def get_state(self) -> dict:
        s = super().get_state()
        s["switch_times"] = list(self.switch_times)
        return s

    def set_state(self, s: dict) -> None:
        super().set_state(s)
        self.switch_times = list(s["switch_times"])
