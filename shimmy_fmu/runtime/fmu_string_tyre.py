r"""Engine of the string-tyre *tyre* FMU: the delay tyre's contact-line memory carrying the string's
leading contact point (numpy only).

The derivation is in fmu_build/ports.py (``_string_tyre``); in short:

* state: the leading-edge deflection q1, driven by the declaration's (9′) under the creep tyre's
  substitution, q̇1 = −V_y − a r − (q1/σ)(V_x − q1 r) (the build's generated C function
  ``sticking_rhs`` of (q1; vx, y, vy, yaw, yaw_rate; p));
* memory: the delay tyre's :class:`~.contact_memory.ContactMemory` (sampled by rolled distance, so
  standstill is regular) committed at the *shifted* pose (C + q1 e_y, θ), whose leading edge is the
  string's leading contact point C + a e_x + q1 e_y; relative to the real centre every contact
  deflection is that of the memory plus q1;
* outputs: c q over the whole string (contact part from the memory, free parts in closed form).

Over a communication step of length h the pose moves with the given (constant) ground velocities and
yaw rate, as in :class:`~.fmu_delay.DelayTyreEngine` (this engine is that engine with q1 added: the
pose handling, the input-pose rule of issue 18 and the bounded-work check are its own).  The step is
cut into n equal sub-steps, n the larger of

* the rolled distance bound (|V| + (a + |q1|)|r|) h / Δs (the leading point rolls at most one point
  spacing Δs = 2a/n_points per sub-step: the trace is resolved), and
* the relaxation bound 2 (|V| + |q1 r|) h / σ (RK4 on q1 with dt (|V| + |q1 r|)/σ <= 1/2: the towed
  kind's rule dt <= σ/(2v) at r = 0; |∂q̇1/∂q1| = |V_x − 2 q1 r|/σ);

on each sub-step q1 takes one classical RK4 step (yaw θ0 + r s at the stages), then the shifted pose
at the sub-step's end is committed.  At standstill (vx = vy = yaw_rate = 0) n = 1, q̇1 = 0 and the
commit rolls nothing: the state is unchanged.
"""

from __future__ import annotations

import math

import numpy as np

from .fmu_delay import DelayTyreEngine, _check_work, _p, _report_thinning
from .fmu_engine import EngineError


class StringTyreEngine(DelayTyreEngine):
    """The string tyre on a wheel carrier in general planar motion (one FMU instance)."""

    def __init__(self, spec: dict, funcs: dict):
        super().__init__(spec, funcs)
        self.funcs = funcs
        self.q1 = 0.0
        self._rhs = None

    def _make_rhs(self):
        """q̇1(q1, vx, vy, yaw, r) from the build's generated function (compiled C, or the CasADi fallback)."""
        f = self.funcs[self.spec["modes"][self.mode]["rhs"]]
        if hasattr(f, "raw"):
            call, (xb, ub, pb), out = f.raw()
            ub[:] = 0.0
            pb[: len(self.p)] = self.p

            def rhs(q1, vx, vy, yaw, r):
                xb[0] = q1
                ub[0] = vx
                ub[2] = vy
                ub[3] = yaw
                ub[4] = r
                if call():
                    raise EngineError("the compiled right-hand side reported an evaluation error")
                return float(out[0])
            return rhs
        p = self.p.copy()

        def rhs(q1, vx, vy, yaw, r):   # no-compiler fallback (CasADi serialisation)
            return float(f(np.array([q1]), np.array([vx, 0.0, vy, yaw, r]), p)[0])
        return rhs

    @staticmethod
    def _shifted(X, Y, th, q1):
        """The centre C + q1 e_y whose leading edge is the string's leading contact point."""
        return X - q1 * math.sin(th), Y + q1 * math.cos(th)

    def configure(self, params, init, u, p_inputs, t0, t_stop, rtol, atol) -> None:
        super().configure(params, init, u, p_inputs, t0, t_stop, rtol, atol)   # history: straight, q = 0
        self.q1 = 0.0
        self._rhs = self._make_rhs()

    def _commit(self, X, Y, th):
        Xs, Ys = self._shifted(X, Y, th, self.q1)
        self.mem.commit(Xs, Ys, th)

    def advance(self, t_end: float) -> None:
        # the input pose (y, yaw) replaces the extrapolated one, as DelayTyreEngine.advance
        pose = (self.pose[0], float(self.u[1]), float(self.u[3]))
        if pose != self.pose:
            self._commit(*pose)
            self.pose = pose
        h = t_end - self.t
        vx, y, vy, yaw, r = (float(z) for z in self.u)
        X0, Y0, th0 = self.pose
        mem = self.mem
        a, sig = mem.a, _p(self.spec, self.p, "sigma")
        n_thin = mem.n_thinned
        speed = math.hypot(vx, vy)
        q1 = self.q1
        roll = (speed + (a + abs(q1)) * abs(r)) * h / mem.ds
        relax = 2.0 * (speed + abs(q1 * r)) * h / sig
        if not (math.isfinite(roll) and math.isfinite(relax)):
            raise EngineError(f"the inputs vx = {vx!r}, vy = {vy!r}, yaw_rate = {r!r} with q1 = {q1!r} move the "
                              f"string a non-finite distance in one step")
        n = max(1, int(math.ceil(max(roll, relax))))
        _check_work(self.spec, n, f"sub-steps (each rolls the leading point at most one point spacing {mem.ds:.3g} m "
                    f"and relaxes q1 over at most half the relaxation length sigma = {sig:.3g} m; vx = {vx:g}, "
                    f"vy = {vy:g}, yaw_rate = {r:g})")
        f = self._rhs
        dt = h / n
        for i in range(1, n + 1):
            s0 = h * (i - 1) / n
            s1 = h * i / n
            tm = th0 + r * (s0 + 0.5 * dt)
            k1 = f(q1, vx, vy, th0 + r * s0, r)
            k2 = f(q1 + 0.5 * dt * k1, vx, vy, tm, r)
            k3 = f(q1 + 0.5 * dt * k2, vx, vy, tm, r)
            k4 = f(q1 + dt * k3, vx, vy, th0 + r * s1, r)
            q1 = q1 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            if not math.isfinite(q1):
                raise EngineError(f"non-finite leading-edge deflection q1 at t = {self.t + s1:g}")
            self.q1 = q1
            self._commit(X0 + vx * s1, Y0 + vy * s1, th0 + r * s1)
        self.pose = (X0 + vx * h, Y0 + vy * h, th0 + r * h)
        self.t = t_end
        _report_thinning(self, mem, n_thin)

    def outputs(self, u, p_inputs) -> list:
        a, sig, c = (_p(self.spec, self.p, k) for k in ("a", "sigma", "c"))
        q1 = self.q1
        y, yaw = float(u[1]), float(u[3])
        Xs, Ys = self._shifted(self.pose[0], y, yaw, q1)
        I0, I1 = self.mem.integrals(Xs, Ys, yaw)
        q2 = self.mem.trailing_deflection(Xs, Ys, yaw) + q1
        Fy = c * (I0 + 2.0 * a * q1 + sig * (q1 + q2))
        Mz = c * (I1 + sig * (a + sig) * (q1 - q2))
        return [Fy, Mz, q2, q1]

    def get_state(self) -> dict:
        s = super().get_state()
        s["q1"] = self.q1
        return s

    def set_state(self, s: dict) -> None:
        q1 = float(s["q1"])
        if not math.isfinite(q1):
            raise ValueError("string tyre state: q1 is not finite")
        super().set_state(s)
        self.q1 = q1
        self._rhs = self._make_rhs()   # the parameter buffer of the generated function: the restored p
