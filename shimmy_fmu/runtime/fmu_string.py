r"""Engine of the string-tyre towed-wheel FMU: the leading-point-path memory held inside the FMU
(numpy only).

The algorithm is that of the in-process reference :mod:`shimmy_fmu.analysis.dde.string_simulate`
(read its docstring first), generalised to what an FMU receives: a towing speed ``v`` and a lateral
king-pin velocity ``y_A_dot`` = w, both constant over a communication step.

* State: (ψ, Ω, q1) of the declaration and the king pin's ground position A = (ξ, η) (ξ' = v,
  η' = w, integrated exactly with the RK4 weights).  The declaration's right-hand side (its
  CasADi-generated C: Ω' = (M_memory + M_front − kΩ)/I_A and q1' of (9′)) is evaluated at the
  equivalent straight towing, speed V = hypot(v, w) along β = atan2(w, v), i.e. at ψ − β (exact: the
  leading edge's equation depends on the motion only through the wheel-frame velocity, see
  fmu_build/ports.py's creep-tyre derivation); at w = 0 the arguments are exactly ψ and v.
* Memory: the leading contact point's ground path P_L = A − (l − a) e_x + q1 e_y and its velocity
  Ṗ_L = (v, w) − (l − a) Ω e_y − q1 Ω e_x + q̇1 e_y, stored at the sub-step times, interpolated by
  cubic Hermite polynomials; inside a sub-step the live segment runs to the stage's own leading point.
  M_memory = −c [∫(l − x) q dx + σ(l + a + σ) q2] by Gauss–Legendre quadrature on the contact, τ of
  each node by Newton on (14′) from the linear value (a − x)/v — the reference's code.
* Bounded: the arrays have a fixed capacity (parameter ``history_points``); when they fill, the
  points older than twice the trailing edge's delay are dropped (and the x origin moved to keep
  the numbers small); if the needed window still does not fit (the towing speed fell by a large
  factor) the step is refused with a message naming the parameter to raise.
* History before t0: towed straight along x with ψ = 0, q ≡ 0 (the reference's; three points hold it,
  since the Hermite interpolation is exact on a straight uniform path), the initial state (ψ0, Ω0,
  q1_0) may have a kink against it.

``get_state``/``set_state`` copy everything (arrays, time, pose, inputs) for rollback.
"""

from __future__ import annotations

import math

import numpy as np

from .fmu_engine import EngineError


def _p(spec, p, name):
    return float(p[spec["p_names"].index(name)])


def default_step(a: float, sigma: float, v: float) -> float:
    """The reference's RK4 step rule min(T/200, σ/(2v)), T = 2a/v (string_simulate.simulate_string)."""
    return min(2 * a / v / 200, sigma / (2 * v))



def read_path(t, P, dP, last, i, tq, live):
    """The stored leading-point path (times ``t``, points ``P``, velocities ``dP``; ``last`` the index of the
    newest point) read at times ``tq`` in the segments starting at indices ``i``; times after the newest
    point use the live segment ``live`` = (t1, P1, dP1) of the current stage.  Returns (P, Ṗ).  Shared by
    this runtime and the in-process simulation (shimmy_fmu.analysis.dde.string_simulate), which differ only
    in how they find ``i`` (this runtime's history drops old points; the simulation's is uniform)."""
    tl = t[last]
    inlive = tq > tl
    t0 = t[i]
    t1 = t[i + 1]
    P0, P1, D0, D1 = P[i], P[i + 1], dP[i], dP[i + 1]
    if np.any(inlive):
        lt, lP, lD = live
        t0 = np.where(inlive, tl, t0)
        t1 = np.where(inlive, lt, t1)
        m = inlive[:, None]
        P0 = np.where(m, P[last], P0)
        D0 = np.where(m, dP[last], D0)
        P1 = np.where(m, lP, P1)
        D1 = np.where(m, lD, D1)
    return hermite(tq, t0, t1, P0, D0, P1, D1)

def hermite(tq, t0, t1, P0, D0, P1, D1):
    """The cubic Hermite interpolant of a path through (t0, P0, Ṗ0) and (t1, P1, Ṗ1) and its derivative at
    times tq (arrays; P and Ṗ rows of 2-vectors): (P, Ṗ)."""
    hh = t1 - t0
    hh = np.where(hh > 0, hh, 1.0)
    s = ((tq - t0) / hh)[:, None]
    H = hh[:, None]
    s2, s3 = s ** 2, s ** 3          # each power once (the same numbers: the formulas below are unchanged)
    h00 = 2 * s3 - 3 * s2 + 1
    h10 = s3 - 2 * s2 + s
    h01 = -2 * s3 + 3 * s2
    h11 = s3 - s2
    P = h00 * P0 + h10 * H * D0 + h01 * P1 + h11 * H * D1
    d00 = (6 * s2 - 6 * s) / H
    d10 = 3 * s2 - 4 * s + 1
    d01 = (-6 * s2 + 6 * s) / H
    d11 = 3 * s2 - 2 * s
    dP = d00 * P0 + d10 * D0 + d01 * P1 + d11 * D1
    return P, dP

class LeadingPath:
    """The leading point's ground path: times, positions, velocities (non-uniform times, bounded)."""

    def __init__(self, capacity: int):
        self.cap = int(capacity)
        self.t = np.zeros(self.cap)
        self.P = np.zeros((self.cap, 2))
        self.dP = np.zeros((self.cap, 2))
        self.n = 0

    def push(self, t, P, dP):
        if self.n >= self.cap:
            raise EngineError("string memory: push into a full buffer (internal error)")
        self.t[self.n] = t
        self.P[self.n] = P
        self.dP[self.n] = dP
        self.n += 1

    def drop_before(self, t_keep: float) -> None:
        """Drop the points before the last one at or before ``t_keep`` (the interval that holds it stays)."""
        j = int(np.searchsorted(self.t[: self.n], t_keep, side="right")) - 1
        j = max(0, j - 1)
        if j > 0:
            m = self.n - j
            self.t[:m] = self.t[j:self.n]
            self.P[:m] = self.P[j:self.n]
            self.dP[:m] = self.dP[j:self.n]
            self.n = m

    def eval(self, tq, live):
        """P_L, Ṗ_L at times tq; times after the last stored point use the live segment (t1, P1, dP1)."""
        last = self.n - 1
        i = np.searchsorted(self.t[: self.n], tq, side="right") - 1
        i = np.clip(i, 0, last - 1)
        return read_path(self.t, self.P, self.dP, last, i, tq, live)


class StringTowedEngine:
    """The towed caster with the string tyre's leading-point-path memory (one FMU instance)."""

    def __init__(self, spec: dict, funcs: dict):
        self.spec = spec
        self.funcs = funcs
        self.p_names = list(spec["p_names"])
        self.p = np.array(spec["p_default"], dtype=float)
        self.mode = spec["default_mode"]
        ex = spec["extra"]
        self.xg = np.array(ex["gauss_x"], dtype=float)
        self.wg = np.array(ex["gauss_w"], dtype=float)
        self.t = 0.0
        self.v = float(self.p[self.p_names.index("v")])
        self.w = 0.0
        self.X = np.zeros(3)        # psi, Omega, q1
        self.A = np.zeros(2)        # king pin (xi, eta)
        self.tau_max = 0.0
        self.tau_last = 0.0
        self.mem: LeadingPath | None = None
        self.n_events = 0
        self.event_log: list = []
        self.dt_max = 1e-4
        self._rhs = None

    # -- the declaration's right-hand side ------------------------------------------------------------
    def _make_rhs(self):
        f = self.funcs[self.spec["modes"][self.mode]["rhs"]]
        iv = self.p_names.index("v")
        iM = self.spec["u_names"].index("M_memory")
        if hasattr(f, "raw"):
            call, (xb, ub, pb), out = f.raw()
            ub[:] = 0.0
            pb[: len(self.p)] = self.p

            def rhs(X, M, v, w):
                if w:
                    xb[0] = X[0] - math.atan2(w, v)
                    pb[iv] = math.hypot(v, w)
                else:
                    xb[0] = X[0]
                    pb[iv] = v
                xb[1] = X[1]
                xb[2] = X[2]
                ub[iM] = M
                if call():
                    raise EngineError("the compiled right-hand side reported an evaluation error")
                return float(out[1]), float(out[2])
            return rhs
        p = self.p.copy()
        u = np.zeros(len(self.spec["u_names"]))

        def rhs(X, M, v, w):   # no-compiler fallback (CasADi serialisation)
            x = np.array([X[0] - math.atan2(w, v), X[1], X[2]])
            u[iM] = M
            p[iv] = math.hypot(v, w)
            r = f(x, u, p)
            return float(r[1]), float(r[2])
        return rhs

    def _pars(self):
        return tuple(_p(self.spec, self.p, k) for k in ("a", "sigma", "l", "c"))

    def _leading(self, X, A, dq1, v, w):
        a, s, l, c = self._pars()
        psi, om, q1 = X
        cp, sp = math.cos(psi), math.sin(psi)
        P = np.array([A[0] - (l - a) * cp - q1 * sp, A[1] - (l - a) * sp + q1 * cp])
        dP = np.array([v + (l - a) * om * sp - q1 * om * cp - dq1 * sp,
                       w - (l - a) * om * cp - q1 * om * sp + dq1 * cp])
        return P, dP

    def _memory(self, t, X, A, live, v):
        """(M_memory, ∫q dx over the contact, q2) from the stored path (string_simulate.memory_torque);
        the trailing edge's delay τ goes to ``self.tau_last``."""
        a, s, l, c = self._pars()
        psi = X[0]
        ex = np.array([math.cos(psi), math.sin(psi)])
        ey = np.array([-math.sin(psi), math.cos(psi)])
        x = np.concatenate([a * self.xg, [-a]])
        tau = (a - x) / v
        mem = self.mem
        for _ in range(30):
            P, dP = mem.eval(t - tau, live)
            f = (P - A) @ ex + (l - x)
            df = -(dP @ ex)
            if not np.all(np.abs(df) > 0):
                raise EngineError(f"string memory: the contact line is not laid forward at t = {t:g} (the leading "
                                  f"point stands still along the caster); the model needs v > 0")
            step = f / df
            tau = np.maximum(tau - step, 0.0)
            if np.max(np.abs(step)) * v < 1e-13:
                break
        if t - tau[-1] < mem.t[0]:
            raise EngineError(f"string memory: the contact line at t = {t:g} reaches back {tau[-1]:.3g} s, before the "
                              f"stored history ({mem.n} of {mem.cap} points): raise the parameter history_points")
        P, _ = mem.eval(t - tau, live)
        q = (P - A) @ ey
        self.tau_last = float(tau[-1])
        M = -c * (a * np.sum(self.wg * (l - x[:-1]) * q[:-1]) + s * (l + a + s) * q[-1])
        return float(M), float(a * np.sum(self.wg * q[:-1])), float(q[-1])

    def _f(self, t, X, A, v, w):
        """(Ẋ, leading point P, Ṗ) at a stage."""
        a, s, l, c = self._pars()
        # q1' does not depend on M: evaluate once with M = 0 for the live point, then with M
        _, dq1 = self._rhs(X, 0.0, v, w)
        P, dP = self._leading(X, A, dq1, v, w)
        M, _, _ = self._memory(t, X, A, (t, P, dP), v)
        self.tau_max = self.tau_last   # the stages' delay (not the outputs': reading them changes nothing)
        dom, dq1 = self._rhs(X, M, v, w)
        return np.array([X[1], dom, dq1]), P, dP

    # -- engine interface ------------------------------------------------------------------------------
    def configure(self, params, init, u, p_inputs, t0, t_stop, rtol, atol) -> None:
        for k, val in params.items():
            if k in self.p_names:
                self.p[self.p_names.index(k)] = float(val)
        self.v = float(p_inputs.get("v", self.v))
        self.p[self.p_names.index("v")] = self.v
        self.w = float(u[0]) if len(u) else 0.0
        a, s, l, c = self._pars()
        dt = params.get("dt_max")
        if dt is None or not dt > 0:
            dt = default_step(a, s, self.v)
        self.dt_max = float(dt)
        cap = int(round(params.get("history_points", self.spec["extra"]["history_default"])))
        self.t = float(t0)
        self.X = np.array([float(init.get("psi", 0.0)), float(init.get("Omega", 0.0)), float(init.get("q1", 0.0))])
        self.A = np.zeros(2)
        self._rhs = self._make_rhs()
        # the reference's straight history (P_L = (v t - (l - a), 0) before t0, t_back = 3T + 2 dt) is linear
        # in t, which the cubic Hermite interpolation reproduces on any interval: three points hold it, the
        # last two dt apart as the reference's (the kink of the initial state is in the last interval)
        T = 2 * a / self.v
        if cap < 16:
            raise EngineError(f"parameter history_points = {cap} is below 16")
        self.mem = LeadingPath(cap)
        for tk in (-(3 * T + 2 * dt), -dt, 0.0):
            self.mem.push(self.t + tk, (self.v * tk - (l - a), 0.0), (self.v, 0.0))
        _, dq1 = self._rhs(self.X, 0.0, self.v, self.w)
        P0, dP0 = self._leading(self.X, self.A, dq1, self.v, self.w)
        self.mem.P[self.mem.n - 1], self.mem.dP[self.mem.n - 1] = P0, dP0
        self.tau_max = T

    def set_inputs(self, u, p_inputs) -> None:
        self.v = float(p_inputs.get("v", self.v))
        self.w = float(u[0]) if len(u) else 0.0

    def _step(self, dt, v, w):
        t, X, A = self.t, self.X, self.A
        dA = np.array([v, w])
        k1, _, _ = self._f(t, X, A, v, w)
        k2, _, _ = self._f(t + dt / 2, X + dt / 2 * k1, A + dt / 2 * dA, v, w)
        k3, _, _ = self._f(t + dt / 2, X + dt / 2 * k2, A + dt / 2 * dA, v, w)
        k4, _, _ = self._f(t + dt, X + dt * k3, A + dt * dA, v, w)
        X = X + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(X)):
            raise EngineError(f"non-finite state at t={t + dt:g}; give a smaller dt_max (now {self.dt_max:g} s)")
        if abs(X[0]) >= 0.5 * math.pi:
            raise EngineError(f"|psi| reached pi/2 at t={t + dt:g} (the wheel is across the towing direction, outside "
                              f"the model)")
        self.X = X
        self.A = A + dt * dA
        self.t = t + dt
        _, dq1 = self._rhs(X, 0.0, v, w)
        P, dP = self._leading(X, self.A, dq1, v, w)
        mem = self.mem
        if mem.n >= mem.cap:
            mem.drop_before(self.t - 2 * self.tau_max - 4 * dt)
            shift = float(np.floor(mem.P[0, 0]))   # keep the positions small (an exact shift of the origin)
            if shift:
                mem.P[: mem.n, 0] -= shift
                self.A[0] -= shift
                P[0] -= shift
            if mem.n >= mem.cap - 1:
                raise EngineError(f"string memory: the {mem.cap} points of history_points do not hold the contact's "
                                  f"delay {self.tau_max:.3g} s at the sub-step {dt:.3g} s (the towing speed fell): "
                                  f"raise history_points")
        mem.push(self.t, P, dP)

    def advance(self, t_end: float) -> None:
        h = t_end - self.t
        n = max(1, int(math.ceil(h / self.dt_max - 1e-9)))
        cap = int(self.spec.get("max_internal_steps", 5000))
        if n > cap:
            raise EngineError(f"the step needs {n:.3g} RK4 sub-steps of at most dt_max = {self.dt_max:.3g} s over the "
                              f"communication step of {h:.3g} s, more than the {cap} allowed per communication step: "
                              f"use a smaller communication step")
        if not (math.isfinite(self.v) and self.v > 0 and math.isfinite(self.w)):
            raise EngineError(f"inputs v = {self.v!r}, y_A_dot = {self.w!r}: v must be a positive finite speed")
        dt = h / n
        for _ in range(n):
            self._step(dt, self.v, self.w)
        self.t = t_end

    def outputs(self, u, p_inputs) -> list:
        a, s, l, c = self._pars()
        X, A = self.X, self.A
        mem = self.mem
        live = (mem.t[mem.n - 1], mem.P[mem.n - 1], mem.dP[mem.n - 1])
        M, Iq, q2 = self._memory(self.t, X, A, live, self.v)
        q1 = float(X[2])
        F = c * (Iq + s * q1 + s * q2)
        M_front = -c * s * (l - a - s) * q1
        psi = float(X[0])
        return [F * math.cos(psi), 0.0, psi, float(X[1]), q1, q2, M, M + M_front, F]

    def get_state(self) -> dict:
        m = self.mem
        return {"t": self.t, "v": self.v, "w": self.w, "p": self.p.copy(), "dt_max": self.dt_max, "X": self.X.copy(),
                "A": self.A.copy(), "tau_max": self.tau_max, "cap": m.cap, "mt": m.t[: m.n].copy(),
                "mP": m.P[: m.n].copy(), "mdP": m.dP[: m.n].copy()}

    def set_state(self, s: dict) -> None:
        n = len(s["mt"])
        cap = int(s["cap"])
        if not (2 <= n <= cap) or np.shape(s["mP"]) != (n, 2) or np.shape(s["mdP"]) != (n, 2):
            raise ValueError("string memory state: arrays of inconsistent size")
        if np.any(np.diff(s["mt"]) <= 0):
            raise ValueError("string memory state: times not increasing")
        self.t, self.v, self.w = float(s["t"]), float(s["v"]), float(s["w"])
        self.p = np.array(s["p"], dtype=float).copy()
        self.dt_max = float(s["dt_max"])
        self.X = np.array(s["X"], dtype=float).copy()
        self.A = np.array(s["A"], dtype=float).copy()
        self.tau_max = float(s["tau_max"])
        self.mem = LeadingPath(cap)
        self.mem.t[:n] = s["mt"]
        self.mem.P[:n] = s["mP"]
        self.mem.dP[:n] = s["mdP"]
        self.mem.n = n
        self._rhs = self._make_rhs()
