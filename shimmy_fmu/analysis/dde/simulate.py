r"""Simulation of the delay tyre (Stépán 1998, Sec. 5) with the exact contact-line memory.

:func:`simulate` integrates the nonlinear model — the caster equation of the declaration
(``delay-tyre``: ψ' = Ω, Ω' = (M_contact + M_damping)/I_A) coupled to the stuck contact points
of :class:`shimmy_fmu.runtime.contact_memory.ContactMemory` — for any (V, L) and any speed
history.  Nothing is linearised or truncated: the torque at every instant is Eq. (11) evaluated
on the exact travelling-wave solution (14)–(16) of the PDE (12)–(13), represented by the points
the leading edge laid on the ground.

Method: classical 4th-order Runge–Kutta with a fixed step; at each stage the contact torque is
evaluated at the stage pose (the memory's live segment follows the pose), and the accepted pose
is committed to the memory at the end of each step.  The stepping code is
:class:`shimmy_fmu.runtime.contact_memory.TowedCaster`, the same code the delay-tyre FMU runs.
The memory is exact up to its chord error O(Δs²), Δs = 2a/n; the time stepping adds the RK4 error
and the chord error of the laid path within one step (second order in v·dt).

Initial history (documented default): ``"constant"`` — before t = 0 the caster was towed along
ξ at the constant angle ψ(0) (the DDE's constant initial function ψ(θ) = ψ(0), θ ∈ [−1, 0]):
q(x, 0) = (a − x) tan ψ(0); with ψ(0) = 0 this is straight rolling, q ≡ 0.  Option
``history="undeformed"``: the wheel rolled straight along its own heading, q ≡ 0 for any ψ(0).
Ω(0) is taken from ``init`` as given (the history of ψ may have a kink at t = 0).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.analysis.fastfn import fast_function
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.runtime.contact_memory import DEFAULT_N, TowedCaster, default_step, wheel_centre

from ..results import SimulationResult

_OPTIONS = ("dt", "dt_out", "n", "history", "speed", "record_every", "capacity")
_REQUIRED = ("a", "l", "c", "I_A", "v")


def _speed_function(speed: Any, v: float) -> Callable[[float], float]:
    if speed is None:
        return lambda t: v
    if callable(speed):
        return speed
    try:
        vc = float(speed)
    except (TypeError, ValueError):
        raise ParameterError(f"option 'speed' = {speed!r} is neither a number [m/s] nor a callable v(t)")
    if not (math.isfinite(vc) and vc >= 0):
        raise ParameterError(f"option 'speed' = {speed!r} is outside [0, inf); give a non-negative speed")
    return lambda t: vc



def _time_option(name: str, value: Any, t_end: float, what: str) -> float:
    """A time option in (0, t_end], or ParameterError naming it, the value and the range."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"option '{name}' = {value!r} is not a number; give {what}") from None
    if not (math.isfinite(value) and 0 < value <= t_end):
        raise ParameterError(f"option '{name}' = {value!r} is outside (0, t_end = {t_end:g}]; give {what}")
    return value


def omega_dot_function(model: Model, values: Mapping[str, float], mode: str | None = None,
                       inputs: Mapping[str, float] | None = None) -> Callable[[float, float, float, float], float]:
    """The declaration's Ω' as ``f(psi, Omega, M_contact, v) -> dOmega/dt`` (CasADi, in process).

    The speed ``v`` replaces the parameter ``v`` at each call, so a speed history enters the
    damping torque as well.

    Args:
        model: the delay-tyre declaration (states ψ, Ω; functional ``M_contact``).
        values: resolved physical parameters.
        mode: mode of the model (default mode if None).
        inputs: values of the model's inputs, if it has any.

    Raises:
        ParameterError: if the model lacks the states or the functional.
    """
    names = model.state_names(mode)
    if tuple(names) != ("psi", "Omega") or "M_contact" not in model.functionals:
        raise ParameterError(f"model {model.name} is not a delay-tyre declaration: it needs states (psi, Omega) "
                             f"and the functional M_contact (has states {names}, functionals "
                             f"{list(model.functionals)})")
    f = model.rhs_function(mode)
    p = model.p_vector(values)
    iv = list(model.parameters).index("v")
    u = model.u_vector(inputs)
    iM = len(model.inputs) + list(model.functionals).index("M_contact")

    g = fast_function(f)   # the CasADi expression as straight-line Python (CasADi on arithmetic errors)
    pl, ul = [float(z) for z in p], [float(z) for z in u]

    def omega_dot(psi: float, Omega: float, M: float, v: float) -> float:
        pl[iv] = v
        ul[iM] = M
        return g((psi, Omega), ul, pl)[0][1]

    return omega_dot

    def omega_dot(psi: float, Omega: float, M: float, v: float) -> float:  # noqa: F811 - CasADi fallback
        p[iv] = v
        u[iM] = M
        return float(f([psi, Omega], u, p)[1])

    return omega_dot


def simulate(model: Model | str, params: Mapping[str, float] | None = None, *,
             init: Mapping[str, float] | None = None, t_end: float,
             inputs: Mapping[str, float] | None = None, options: Mapping[str, Any] | None = None
             ) -> SimulationResult:
    """Simulate the delay tyre with the exact contact-line memory.

    Args:
        model: the ``delay-tyre`` model (object or name).
        params: parameter overrides by name; physical (``a, l, c, I_A, v, d``) or aliases
            (``L``, ``V``, ``kappa``), resolved by ``model.resolve``.
        init: initial states by name: ``psi`` [rad], ``Omega`` [rad/s] (default 0).
        t_end: end time [s], > 0.
        inputs: the model's inputs (delay-tyre has none).
        options: ``dt`` step [s] (default ``default_step``: min(T, 2π/α)/100, T = 2a/v); ``n`` memory points per
            contact length (default ``DEFAULT_N``); ``history`` "constant" (default) or
            "undeformed" (see module docstring); ``speed``: a number or a callable v(t) [m/s]
            (default: the constant parameter v; v(t) >= 0, standstill allowed; within a step v is
            taken linear between its values at the step's ends; T and the default dt use the
            parameter v); ``record_every``:
            keep every k-th step (default such that at most 20001 samples are kept); ``dt_out``:
            sample interval [s] instead (as in the generic ``simulate``; dt is reduced to divide it);
            ``capacity``: memory array size (default 4n + 64).

    Returns:
        :class:`SimulationResult` with states ``psi``, ``Omega`` and outputs ``M_contact``,
        ``M_damping`` [N m], ``F_y`` lateral force on the wheel [N], ``q_trailing`` q(−a) and ``q_leading`` q(a) [m]
        (q(a) = 0 except after turning at standstill),
        ``xi_A`` king-pin position [m], ``v`` [m/s]; ``extra`` holds the method, dt, n,
        history, T [s], α [rad/s], V and L.  ``status`` is "ok", or says where and why the run
        stopped (non-finite state, |ψ| reaching π/2).

    Raises:
        ParameterError: for bad parameters, initial states, options or t_end.
    """
    m = get_model(model) if isinstance(model, str) else model
    options = dict(options or {})
    bad = [k for k in options if k not in _OPTIONS]
    if bad:
        raise ParameterError(f"option '{bad[0]}' is not an option of the delay-tyre simulation "
                             f"(options: {', '.join(_OPTIONS)})")
    missing = [k for k in _REQUIRED if k not in m.parameters]
    if missing:
        raise ParameterError(f"model {m.name} has no parameter '{missing[0]}'; the delay-tyre simulation needs "
                             f"{', '.join(_REQUIRED)}")
    values = m.resolve(params)
    mode = None   # the declaration's default mode ("sticking")
    x0 = m.x_vector(init, mode)
    try:
        t_end = float(t_end)
    except (TypeError, ValueError):
        raise ParameterError(f"t_end = {t_end!r} is not a number; give the end time in s")
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"t_end = {t_end!r} is outside (0, inf); give a positive end time in s")
    a, l, c, I_A, v = (values[k] for k in _REQUIRED)
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    T = 2 * a / v
    dt = _time_option("dt", options.get("dt", default_step(a, l, c, I_A, v)), t_end, "a step in s")
    n = options.get("n", DEFAULT_N)
    history = options.get("history", "constant")
    speed = _speed_function(options.get("speed"), v)
    omega_dot = omega_dot_function(m, values, mode, inputs)
    dt_out = options.get("dt_out")
    if dt_out is not None:
        if "record_every" in options:
            raise ParameterError("options 'dt_out' and 'record_every' are both given; give only one")
        dt_out = _time_option("dt_out", dt_out, t_end, "a sample interval in s")
        k = int(math.ceil(dt_out / dt - 1e-9))
        dt = dt_out / k           # a whole number of steps per sample
        steps = int(math.ceil(t_end / dt - 1e-9))
        dt = t_end / steps if abs(steps * dt - t_end) > 1e-12 * t_end else dt
        every = k
    else:
        steps = int(math.ceil(t_end / dt - 1e-9))
        dt = t_end / steps
        every = options.get("record_every", max(1, int(math.ceil(steps / 20000))))
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ParameterError(f"option 'record_every' = {every!r} is not a positive integer")

    sim = TowedCaster(a, l, c, omega_dot, n=n, psi=float(x0[0]), Omega=float(x0[1]), history=history,
                      capacity=options.get("capacity"))
    mem = sim.memory
    n_rec = steps // every + 1
    rec = {k: np.full(n_rec, np.nan) for k in ("t", "psi", "Omega", "M_contact", "M_damping", "F_y",
                                                "q_leading", "q_trailing", "xi_A", "v")}

    def record(i: int, vt: float) -> None:
        psi, Om, xi, eta = sim.y
        X, Y = wheel_centre(xi, eta, psi, l)
        F, _ = mem.integrals(X, Y, psi)
        M = sim.torque(psi, xi, eta)
        rec["t"][i] = sim.t
        rec["psi"][i], rec["Omega"][i] = psi, Om
        rec["M_contact"][i] = M
        # the damping torque is what the declaration adds to M_contact in I_A Ω'
        rec["M_damping"][i] = I_A * omega_dot(psi, Om, M, vt) - M
        rec["F_y"][i] = c * F
        rec["q_trailing"][i] = mem.trailing_deflection(X, Y, psi)
        rec["q_leading"][i] = mem.leading_deflection(X, Y, psi)
        rec["xi_A"][i], rec["v"][i] = xi, vt

    def speed_at(t: float) -> float:
        try:
            vt = float(speed(t))
        except (TypeError, ValueError):
            raise ParameterError(f"speed history v({t:g}) is not a number; option 'speed' must return m/s")
        if not (math.isfinite(vt) and vt >= 0):
            raise ParameterError(f"speed history v({t:g}) = {vt!r} is outside [0, inf); give v(t) >= 0")
        return vt

    status = "ok"
    v0 = speed_at(0.0)
    record(0, v0)
    j = 1
    for i in range(1, steps + 1):
        t1 = i * dt
        v1 = speed_at(t1)
        sim.step(dt, v0, v1)
        sim.t = t1  # no drift of the time by repeated addition
        v0 = v1
        psi, Om = sim.y[0], sim.y[1]
        if not (math.isfinite(psi) and math.isfinite(Om)):
            status = (f"stopped at t = {t1:g} s: the state is not finite; try a smaller option 'dt' "
                      f"(now {dt:g} s)")
            break
        if abs(psi) >= 0.5 * math.pi:
            status = (f"stopped at t = {t1:g} s: |psi| reached pi/2 (the wheel is across the towing direction, "
                      f"outside the model)")
            if j < n_rec:
                record(j, v1)
                j += 1
            break
        if i % every == 0:
            record(j, v1)
            j += 1
    j = min(j, n_rec)
    out = {k: rec[k][:j] for k in rec}
    dims = {"T": T, "alpha": alpha, "V": 1 / (alpha * T), "L": l / a}
    return SimulationResult(
        model=m.name, parameters=dict(values), t=out.pop("t"),
        states={"psi": out.pop("psi"), "Omega": out.pop("Omega")}, outputs=out,
        mode=[m.mode(mode).name] * j, status=status,
        extra={"method": "RK4, fixed step, exact contact-line memory (shimmy_fmu.runtime.contact_memory)",
               "dt": dt, "n": int(mem.n), "history": history, **dims})


__all__ = ["simulate", "omega_dot_function"]
