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
20, ``chatter_dt`` 1e-6 s) are the in-process defaults, stored in the FMU's spec.  This is a copy of
the in-process rules (which use CasADi and cannot run in an FMU); the tests compare the two.
"""

from __future__ import annotations

import math

import numpy as np

from .fmu_engine import EngineError, OdeEngine
from .integrator import DormandPrince, Event, IntegrationError, locate_root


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
            tol = self.singular_tol
            return [Event("stick_margin", lambda t, x: float(aux_fn(x, u, p)[i_st]), -1, True),
                    Event("cos_psi", lambda t, x: abs(float(aux_fn(x, u, p)[i_cs])) - tol, -1, True)]
        i_sl = ix["slip_speed"]
        tol = self.slip_tol
        return [Event("slip_speed", lambda t, x: float(aux_fn(x, u, p)[i_sl]) - tol, -1, True)]

    def _start(self, h0=None) -> None:
        f = self._rhs()
        if not np.all(np.isfinite(f(self.t, self.x))):
            raise EngineError(f"non-finite derivative at t={self.t:g} in mode '{self.mode}' "
                              f"(state {self.x.tolist()}); check parameters and initial state")
        self.integ = DormandPrince(f, self.t, self.x, rtol=self.rtol, atol=self.atol, h0=h0, events=self._events())
        self.pending = None

    def configure(self, *args, **kwargs) -> None:
        super().configure(*args, **kwargs)
        self.switch_times = []
        if self._slip_tol_opt is None:
            # as the in-process default: the loose integration chatters in a band ~ a few rtol·|v_P|
            # around v_P = 0 (v: the towing speed at initialisation)
            self.slip_tol = 1e3 * self.rtol * max(float(self.p[self.p_names.index("v")]), 1e-3)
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
            st = self._slip_start(self.t, xs)
            if st is not None:
                t0 = self.t
                self.mode, self.t, self.x = "sliding", st[0], st[1]
                self.event_log.append((t0, "stick_margin", "rolling", "sliding"))
                self.n_events += 1
                self._start()
                self.t = t0   # the FMU stays at the start time; the restart state holds until st[0]

    # -- state maps -----------------------------------------------------------------------------------
    def _rolling_to_sliding(self, xr):
        aux = self._aux("rolling", xr)
        rs = self.modes["rolling"]["states"]
        ix = self._ix["rolling"]
        return np.array([xr[rs.index(n)] if n in rs else aux[ix[n]] for n in self.modes["sliding"]["states"]])

    def _sliding_to_rolling(self, xs):
        ss = self.modes["sliding"]["states"]
        return np.array([xs[ss.index(n)] for n in self.modes["rolling"]["states"]])

    def _slots(self):
        s = self.modes["sliding"]["states"]
        return s.index("p_dot"), s.index("phi_dot")

    def _project_no_slip(self, xs):
        i, j = self._slots()
        J = self._JvP(xs)[:, [i, j]]
        x = xs.copy()
        x[[i, j]] -= np.linalg.solve(J, self._vP(xs))
        return x

    def _rhs_with_slip_direction(self, x, e):
        """Sliding right-hand side with the friction direction forced to −e (v_P shifted to 1e-9·e)."""
        i, j = self._slots()
        J2 = self._JvP(x)[:, [i, j]]
        xe = x.copy()
        xe[[i, j]] += np.linalg.solve(J2, 1e-9 * np.asarray(e, dtype=float) - self._vP(x))
        return self._rhs_of("sliding", xe)

    def _slip_start(self, t, xs):
        xs = self._project_no_slip(xs)
        J = self._JvP(xs)

        def acc(e):
            return J @ self._rhs_with_slip_direction(xs, e)

        ap, am, a2 = acc((1.0, 0.0)), acc((-1.0, 0.0)), acc((0.0, 1.0))
        a0 = 0.5 * (ap + am)
        B = np.column_stack([0.5 * (ap - am), a2 - a0])
        I2 = np.eye(2)

        def g(s):
            return float(np.linalg.norm(np.linalg.solve(I2 - B / s, a0)) - s)

        s_hi = float(np.linalg.norm(a0) + np.linalg.norm(B, 2)) * 1.01 + 1e-300
        s_lo = s_hi * 1e-12
        g_lo, g_hi = g(s_lo), g(s_hi)
        if not (g_lo > 0 > g_hi):
            return None
        s, _, _ = locate_root(g, s_hi, s_lo, g_hi, g_lo, tol=1e-13 * s_hi)
        a = np.linalg.solve(I2 - B / s, a0)
        e = a / np.linalg.norm(a)
        fe = self._rhs_with_slip_direction(xs, e)
        tau = min(4 * self.slip_tol / s, 1e-4)
        x1 = xs + tau * fe
        f1 = self._rhs_of("sliding", x1)
        return t + tau, xs + 0.5 * tau * (fe + f1)

    def _refine_slip(self, tA, xA):
        """Follow the slip from slip_tol down to slip_tol/1000 with a tight sub-integration."""
        lim = 1e-3 * self.slip_tol
        a = self._JvP(xA) @ self._rhs_of("sliding", xA)
        horizon = 20 * self.slip_tol / max(float(np.linalg.norm(a)), 1e-300)
        aux_fn = self.funcs[self.modes["sliding"]["switch"]]
        i_sl = self._ix["sliding"]["slip_speed"]
        u, p = self.u.copy(), self.p.copy()
        f = self.funcs[self.modes["sliding"]["rhs"]]
        try:
            sub = DormandPrince(lambda t, x: f(x, u, p), tA, xA, rtol=1e-12, atol=1e-14, max_steps=5000,
                                events=[Event("slip", lambda t, x: float(aux_fn(x, u, p)[i_sl]) - lim, -1)])
            hits = sub.advance_to(tA + horizon, max_steps=5000)
        except (IntegrationError, ValueError):
            return tA, xA
        if hits and hits[-1].terminal:
            return hits[-1].t, hits[-1].x
        return tA, xA

    def _slip_zero(self, tA, xA):
        tA, xA = self._refine_slip(tA, xA)
        v = self._vP(xA)
        e = v / max(float(np.linalg.norm(v)), 1e-300)
        fA = self._rhs_of("sliding", xA)
        t, x, f = tA, xA, fA
        for _ in range(2):
            v = self._vP(x)
            a = self._JvP(x) @ f
            aa = float(a @ a)
            if aa == 0.0:
                break
            dt = -float(v @ a) / aa
            dt = max(-abs(t - tA), min(dt, 8 * self.slip_tol / math.sqrt(aa)))
            t_new = t + dt
            xp = x + dt * f
            fp = self._rhs_with_slip_direction(xp, e)
            x = x + 0.5 * dt * (f + fp)
            t = t_new
            f = self._rhs_with_slip_direction(x, e)
        return t, x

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
            st = self._slip_start(te, xs)
            if st is None:
                raise EngineError(f"at t={te:.10g} rolling is no longer admissible but no slip develops (mu_d >= mu_s?)")
            new_mode, t_new, x_new, name, t_ev = "sliding", st[0], st[1], "stick_margin", te
        else:
            tz, xz = self._slip_zero(te, xe)
            if float(np.linalg.norm(self._vP(xz))) > 0.1 * self.slip_tol:
                # a near miss: v_P passes by the origin; sliding goes on from the event point
                self.mode, self.t, self.x = "sliding", te, xe
                self._start(h0=h_prev)
                return
            xr = self._sliding_to_rolling(xz)
            if (abs(self._sw("rolling", "cos_psi", xr)) > self.singular_tol
                    and self._sw("rolling", "stick_margin", xr) >= 0):
                new_mode, t_new, x_new, name, t_ev = "rolling", tz, xr, "slip_speed", tz
            else:
                st = self._slip_start(tz, xz)
                if st is None:
                    raise EngineError(f"at t={tz:.10g} the slip vanished, rolling needs more than mu_s N, yet no "
                                      f"slip develops (inconsistent friction data)")
                new_mode, t_new, x_new, name, t_ev = "sliding", st[0], st[1], "slip_reversal", tz
        self.switch_times.append(t_ev)
        if len(self.switch_times) > self.chatter_count:
            del self.switch_times[:-self.chatter_count]
        n = self.chatter_count
        st_ = self.switch_times
        if len(st_) >= n and st_[-1] - st_[-n] < (n - 1) * self.chatter_dt and all(
                b - a < self.chatter_dt for a, b in zip(st_[-n:-1], st_[-n + 1:])):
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
