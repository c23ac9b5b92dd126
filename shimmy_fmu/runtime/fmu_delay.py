r"""Engines of the delay-tyre FMUs: the exact contact-line memory held inside the FMU (numpy only).

Both engines run the code of :mod:`.contact_memory` (bundled into the FMU under the FMU's
unique package name), the same code as the in-process simulation
:func:`shimmy_fmu.analysis.dde.simulate.simulate`:

* :class:`DelayTowedEngine` (kind ``towed-wheel``) steps :class:`~.contact_memory.TowedCaster` —
  classical RK4 with the memory committed at every accepted sub-step, the declaration's Ω'
  evaluated by its CasADi-generated C.  A communication step of length h is cut into
  ``ceil(h / dt_max)`` equal sub-steps (``dt_max`` a parameter whose default is the in-process
  simulation's step rule), so any communication step size is correct;
* :class:`DelayTyreEngine` (kind ``tyre``) holds a :class:`~.contact_memory.ContactMemory` for a
  wheel carrier in general planar motion: over a communication step the pose moves with the
  given (constant) velocities, and the memory is committed at sub-steps that roll at most one
  point spacing (so the laid path is resolved however long the step).

The memory is bounded (ring buffer, constant memory over arbitrarily long runs) and exact for
any speed history including standstill (sampling by rolled distance; no division by the speed).
``get_state``/``set_state`` copy everything (memory, time, pose, inputs) for rollback.
"""

from __future__ import annotations

import math

import numpy as np

from .contact_memory import ContactMemory, TowedCaster, default_step, wheel_centre
from .fmu_engine import EngineError


def _p(spec, p, name):
    return float(p[spec["p_names"].index(name)])


def _report_thinning(engine, mem, n_before: int) -> None:
    """Log a thinning of the contact-line memory (its window filled the arrays: a motion the
    resolution cannot follow, e.g. sustained turning on the spot back and forth).  The FMU's
    only message channel from an engine is its event log (logged by fmu_slave at every step)."""
    if mem.n_thinned != n_before:
        engine.event_log.append((engine.t, f"contact memory: the window filled its capacity {mem.capacity} and was "
                                 f"thinned ({mem.n_thinned} times so far): the resolution there is about 2*ds; raise "
                                 f"n_points (now {mem.n}) or shorten the communication step", engine.mode, engine.mode))
        if len(engine.event_log) > 64:
            del engine.event_log[:-64]
        engine.n_events += 1


def _check_work(spec: dict, n: int, what: str) -> None:
    """Bounded work per doStep (issue 13): refuse a step that needs more than
    ``spec["max_internal_steps"]`` internal steps, naming the cause, instead of hanging the host."""
    cap = int(spec.get("max_internal_steps", 5000))
    if n > cap:
        raise EngineError(f"the step needs {n:.3g} {what}, more than the {cap} allowed per communication step: "
                          f"use a smaller communication step or less extreme parameters/inputs")


class DelayTowedEngine:
    """The towed caster with the contact-line memory (one FMU instance)."""

    def __init__(self, spec: dict, funcs: dict):
        self.spec = spec
        self.funcs = funcs
        self.p_names = list(spec["p_names"])
        self.p = np.array(spec["p_default"], dtype=float)
        self.mode = spec["default_mode"]
        self.t = 0.0
        self.v = float(self.p[self.p_names.index("v")])
        self.w = 0.0
        self.sim: TowedCaster | None = None
        self.n_events = 0
        self.event_log: list = []
        self.dt_max = 1e-4

    def _omega_dot(self):
        """The declaration's Ω'(ψ, Ω, M_contact, v) from its generated C, written into the function's
        own buffers (four RK4 stages per sub-step: the call overhead matters).

        With a lateral king-pin velocity w the declaration is evaluated at the equivalent straight
        towing: speed V = hypot(v, w) along the direction β = atan2(w, v), i.e. at ψ − β (its tread
        damping depends on the motion only through the wheel-frame velocity, see fmu_build/ports.py's
        creep-tyre derivation); at w = 0 the arguments are exactly ψ and v."""
        f = self.funcs[self.spec["modes"][self.mode]["rhs"]]
        iv = self.p_names.index("v")
        iM = self.spec["u_names"].index("M_contact")
        if hasattr(f, "raw"):
            call, (xb, ub, pb), out = f.raw()
            ub[:] = 0.0
            pb[: len(self.p)] = self.p

            def omega_dot(psi, Omega, M, v):
                w = self.w
                if w:
                    xb[0] = psi - math.atan2(w, v)
                    pb[iv] = math.hypot(v, w)
                else:  # the same values, without the two calls (four RK4 stages per sub-step)
                    xb[0] = psi
                    pb[iv] = v
                xb[1] = Omega
                ub[iM] = M
                if call():
                    raise EngineError("the compiled right-hand side reported an evaluation error")
                return float(out[1])
            return omega_dot
        p = self.p.copy()
        u = np.zeros(len(self.spec["u_names"]))
        x = np.zeros(2)

        def omega_dot(psi, Omega, M, v):   # no-compiler fallback (CasADi serialisation)
            w = self.w
            x[0], x[1] = psi - math.atan2(w, v), Omega
            u[iM] = M
            p[iv] = math.hypot(v, w)
            return float(f(x, u, p)[1])
        return omega_dot

    def configure(self, params, init, u, p_inputs, t0, t_stop, rtol, atol) -> None:
        for k, v in params.items():
            if k in self.p_names:
                self.p[self.p_names.index(k)] = float(v)
        self.v = float(p_inputs.get("v", self.v))
        self.p[self.p_names.index("v")] = self.v
        self.w = float(u[0]) if len(u) else 0.0
        a, l, c, I_A = (_p(self.spec, self.p, k) for k in ("a", "l", "c", "I_A"))
        n = int(round(params.get("n_points", self.spec["extra"]["n_default"])))
        dt = params.get("dt_max")
        if dt is None or not dt > 0:   # the in-process simulation's rule, one definition for both
            dt = default_step(a, l, c, I_A, max(self.v, 0.0))
        self.dt_max = float(dt)
        self.t = float(t0)
        self.sim = TowedCaster(a, l, c, self._omega_dot(), n=n, psi=float(init.get("psi", 0.0)),
                               Omega=float(init.get("Omega", 0.0)), history="constant", t=self.t)

    def set_inputs(self, u, p_inputs) -> None:
        self.v = float(p_inputs.get("v", self.v))
        self.w = float(u[0]) if len(u) else 0.0

    def advance(self, t_end: float) -> None:
        h = t_end - self.t
        n = max(1, int(math.ceil(h / self.dt_max - 1e-9)))
        _check_work(self.spec, n, f"RK4 sub-steps of at most dt_max = {self.dt_max:.3g} s over the communication "
                    f"step of {h:.3g} s")
        dt = h / n
        sim = self.sim
        n_thin = sim.memory.n_thinned
        for _ in range(n):
            sim.step(dt, self.v, self.v, self.w)
            psi, Om = sim.y[0], sim.y[1]
            if not (math.isfinite(psi) and math.isfinite(Om)):
                raise EngineError(f"non-finite state at t={sim.t:g}; give a smaller dt_max (now {self.dt_max:g} s)")
            if abs(psi) >= 0.5 * math.pi:
                raise EngineError(f"|psi| reached pi/2 at t={sim.t:g} (the wheel is across the towing direction, "
                                  f"outside the model)")
        sim.t = t_end
        self.t = t_end
        _report_thinning(self, sim.memory, n_thin)

    def outputs(self, u, p_inputs) -> list:
        psi, Om, xi, eta = self.sim.y
        l, c = _p(self.spec, self.p, "l"), _p(self.spec, self.p, "c")
        mem = self.sim.memory
        X, Y = wheel_centre(xi, eta, psi, l)
        F, _ = mem.integrals(X, Y, psi)
        M = self.sim.torque(psi, xi, eta)
        return [c * F * math.cos(psi), 0.0, psi, Om, M, c * F, mem.trailing_deflection(X, Y, psi)]

    def get_state(self) -> dict:
        return {"t": self.t, "v": self.v, "w": self.w, "p": self.p.copy(), "dt_max": self.dt_max,
                "sim": self.sim.get_state(), "n": self.sim.memory.n, "capacity": self.sim.memory.capacity}

    def set_state(self, s: dict) -> None:
        self.t, self.v, self.w = float(s["t"]), float(s["v"]), float(s["w"])
        self.p = np.array(s["p"], dtype=float).copy()
        self.dt_max = float(s["dt_max"])
        a, l, c = (_p(self.spec, self.p, k) for k in ("a", "l", "c"))
        if self.sim is None or self.sim.memory.n != s["n"] or self.sim.memory.capacity != s["capacity"]:
            self.sim = TowedCaster(a, l, c, self._omega_dot(), n=int(s["n"]), capacity=int(s["capacity"]))
        self.sim.set_state(s["sim"])


class DelayTyreEngine:
    """The contact-line memory of a tyre on a wheel carrier in general planar motion."""

    def __init__(self, spec: dict, funcs: dict):
        self.spec = spec
        self.p_names = list(spec["p_names"])
        self.p = np.array(spec["p_default"], dtype=float)
        self.mode = spec["default_mode"]
        self.t = 0.0
        self.X = 0.0
        self.u = np.zeros(5)   # vx, y, vy, yaw, yaw_rate
        self.pose = (0.0, 0.0, 0.0)  # X, Y, yaw at self.t (the committed pose)
        self.mem: ContactMemory | None = None
        self.n_events = 0
        self.event_log: list = []

    def configure(self, params, init, u, p_inputs, t0, t_stop, rtol, atol) -> None:
        for k, v in params.items():
            if k in self.p_names:
                self.p[self.p_names.index(k)] = float(v)
        a = _p(self.spec, self.p, "a")
        n = int(round(params.get("n_points", self.spec["extra"]["n_default"])))
        self.mem = ContactMemory(a, n)
        self.u = np.array(u, dtype=float)
        self.t = float(t0)
        self.X = 0.0
        vx, y, vy, yaw, r = self.u
        # history: the wheel came straight along its heading (undeformed tyre, q = 0)
        self.mem.reset_straight(self.X, y, yaw)
        self.pose = (self.X, y, yaw)

    def set_inputs(self, u, p_inputs) -> None:
        self.u = np.array(u, dtype=float)

    def advance(self, t_end: float) -> None:
        # every step starts from the input pose (y, yaw), which replaces the extrapolated one (X is
        # integrated internally): the result is a function of the input values, not of when the host
        # set them (setting an input to the value it has changes nothing, issue 18)
        pose = (self.pose[0], float(self.u[1]), float(self.u[3]))
        if pose != self.pose:
            self.mem.commit(*pose)   # the carrier moved differently from the extrapolation: follow it
            self.pose = pose
        h = t_end - self.t
        vx, y, vy, yaw, r = (float(z) for z in self.u)
        X0, Y0, th0 = self.pose
        mem = self.mem
        a = mem.a
        n_thin = mem.n_thinned
        # rolled distance of the leading edge is at most (|v| + a|r|) h; sub-steps roll <= ds
        roll = (math.hypot(vx, vy) + a * abs(r)) * h / mem.ds
        if not math.isfinite(roll):
            raise EngineError(f"the inputs vx = {vx!r}, vy = {vy!r}, yaw_rate = {r!r} roll the contact line a "
                              f"non-finite distance in one step")
        n = max(1, int(math.ceil(roll)))
        _check_work(self.spec, n, f"memory commits (the leading edge rolls (|v| + a|yaw_rate|) h = "
                    f"{roll * mem.ds:.3g} m at most one point spacing {mem.ds:.3g} m each; vx = {vx:g}, vy = {vy:g}, "
                    f"yaw_rate = {r:g})")
        for i in range(1, n + 1):
            s = h * i / n
            mem.commit(X0 + vx * s, Y0 + vy * s, th0 + r * s)
        self.pose = (X0 + vx * h, Y0 + vy * h, th0 + r * h)
        self.t = t_end
        _report_thinning(self, mem, n_thin)

    def outputs(self, u, p_inputs) -> list:
        c = _p(self.spec, self.p, "c")
        X = self.pose[0]
        y, yaw = float(u[1]), float(u[3])
        F, M = self.mem.integrals(X, y, yaw)
        return [c * F, c * M, self.mem.trailing_deflection(X, y, yaw)]

    def get_state(self) -> dict:
        return {"t": self.t, "u": self.u.copy(), "pose": tuple(self.pose), "p": self.p.copy(),
                "mem": self.mem.get_state(), "n": self.mem.n, "capacity": self.mem.capacity}

    def set_state(self, s: dict) -> None:
        self.t = float(s["t"])
        self.u = np.array(s["u"], dtype=float).copy()
        self.pose = tuple(float(z) for z in s["pose"])
        self.p = np.array(s["p"], dtype=float).copy()
        if self.mem is None or self.mem.n != s["n"] or self.mem.capacity != s["capacity"]:
            self.mem = ContactMemory(_p(self.spec, self.p, "a"), int(s["n"]), int(s["capacity"]))
        self.mem.set_state(s["mem"])
