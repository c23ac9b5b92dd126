r"""Time-domain simulation of the stretched-string tyre (``string-tyre``) with the exact contact-line
memory and the exact geometric nonlinearity of the caster kinematics.

Nothing is linearised: the state is (ψ, Ω, q1) of the declaration (ψ' = Ω, Ω' = (M_memory +
M_front − kΩ)/I_A, q1' from (9′)), and at every instant M_memory is evaluated on the stuck
contact points, as follows (notation of :mod:`shimmy_fmu.equations.string_tyre`).

**The memory is the path of the leading contact point.**  A contact point keeps the ground
position it had when the leading edge laid it down, so the whole contact line at time t is the
ground path P_L(t′), t′ <= t, of the leading point

    P_L = A − (l − a) e_x(ψ) + q1 e_y(ψ),
    Ṗ_L = v e_ξ − (l − a) Ω e_y − q1 Ω e_x + q̇1 e_y

(A = (∫v dt, 0) the king pin).  The contact point found at caster coordinate x at time t was laid
at t − τ with (P_L(t − τ) − A(t))·e_x(t) = −(l − x) — this is (14′) — and its deflection is
q = (P_L(t − τ) − A(t))·e_y(t), which is (15′).  The trailing edge gives q2 = q(−a), and

    M_memory = −c [ ∫_{−a}^{a} (l − x) q dx + σ (l + a + σ) q2 ]

by n-point Gauss–Legendre quadrature in x.  For each node, τ solves (14′) by Newton from the
linear value (a − x)/v, with the exact derivative −Ṗ_L(t − τ)·e_x(t).

**History.**  P_L and Ṗ_L are stored at the step times and interpolated by cubic Hermite
polynomials (error O(h⁴)); inside the current step the live segment runs from the last stored
point to the stage's own leading point (known from the stage state), so every stage sees an
exact-to-O(h⁴) contact line.  Before t = 0 the wheel rolled straight along ξ with ψ = 0, q ≡ 0
(P_L(t) = (v t − (l − a), 0)); the initial state (ψ0, Ω0, q1_0) may have a kink against it.

**Stepping.**  Classical RK4 with a fixed step h (default T/200, T = 2a/v, and at most σ/(2v) for
the relaxation rate v/σ); the accepted step's leading point is then committed to the history.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.runtime.fmu_string import read_path


@dataclass
class StringSimulation:
    """Result of :func:`simulate_string`: times [s] and states ψ [rad], Ω [rad/s], q1 [m], and the
    memory torque [N m] at the recorded times."""

    t: np.ndarray
    psi: np.ndarray
    Omega: np.ndarray
    q1: np.ndarray
    M_memory: np.ndarray
    values: dict
    options: dict = field(default_factory=dict)


class _Memory:
    """The leading point's path: times, positions, velocities (uniform step h)."""

    def __init__(self, h: float, t_back: float, v: float, la: float, capacity: int):
        nb = int(math.ceil(t_back / h)) + 4
        self.h = h
        self.cap = capacity + nb + 4
        self.t = np.empty(self.cap)
        self.P = np.empty((self.cap, 2))
        self.dP = np.empty((self.cap, 2))
        k = np.arange(-nb, 1)
        tk = k * h
        self.t[:nb + 1] = tk
        self.P[:nb + 1, 0] = v * tk - la
        self.P[:nb + 1, 1] = 0.0
        self.dP[:nb + 1] = (v, 0.0)
        self.n = nb + 1            # points stored; the last one is at the current step time
        self.t0 = tk[0]

    def push(self, t, P, dP):
        self.t[self.n] = t
        self.P[self.n] = P
        self.dP[self.n] = dP
        self.n += 1

    def eval(self, tq, live):
        """P_L, Ṗ_L at times tq (array); times after the last stored point use the live segment
        ``live`` = (t1, P1, dP1) of the current stage."""
        last = self.n - 1
        i = np.floor((tq - self.t0) / self.h + 1e-12).astype(int)
        i = np.clip(i, 0, last - 1)
        return read_path(self.t, self.P, self.dP, last, i, tq, live)


def _leading(t, X, vals):
    """P_L, Ṗ_L and q̇1 at the state X = (ψ, Ω, q1) at time t (constant speed)."""
    a, s, l, v = vals["a"], vals["sigma"], vals["l"], vals["v"]
    psi, om, q1 = X
    ex = np.array([math.cos(psi), math.sin(psi)])
    ey = np.array([-math.sin(psi), math.cos(psi)])
    dq1 = v * math.sin(psi) + (l - a) * om - (q1 / s) * (v * math.cos(psi) - q1 * om)
    A = np.array([v * t, 0.0])
    P = A - (l - a) * ex + q1 * ey
    dP = np.array([v, 0.0]) - (l - a) * om * ey - q1 * om * ex + dq1 * ey
    return P, dP, dq1


def memory_torque(mem: _Memory, t, X, vals, xg, wg, live, tol=1e-13):
    """M_memory [N m] at time t and state X from the stored path (module docstring)."""
    a, s, l, c, v = vals["a"], vals["sigma"], vals["l"], vals["c"], vals["v"]
    psi = X[0]
    ex = np.array([math.cos(psi), math.sin(psi)])
    ey = np.array([-math.sin(psi), math.cos(psi)])
    A = np.array([v * t, 0.0])
    x = np.concatenate([a * xg, [-a]])
    tau = (a - x) / v
    for _ in range(30):
        P, dP = mem.eval(t - tau, live)
        f = (P - A) @ ex + (l - x)
        df = -(dP @ ex)
        step = f / df
        tau = np.maximum(tau - step, 0.0)
        if np.max(np.abs(step)) * v < tol:
            break
    P, _ = mem.eval(t - tau, live)
    q = (P - A) @ ey
    return -c * (a * np.sum(wg * (l - x[:-1]) * q[:-1]) + s * (l + a + s) * q[-1])


def simulate_string(model: Model | str = "string-tyre", params: Mapping[str, float] | None = None, *,
                    t_end: float, init: Mapping[str, float] | None = None, dt: float | None = None,
                    n: int = 32, record_every: int = 1) -> StringSimulation:
    """Simulate ``string-tyre`` from straight rolling with an initial disturbance.

    Args:
        model: the ``string-tyre`` declaration or its name.
        params: parameter overrides by name.
        t_end: end time [s] (> 0).
        init: initial ``psi`` [rad], ``Omega`` [rad/s], ``q1`` [m] (default 0).
        dt: RK4 step [s] (default min(T/200, σ/(2v)), T = 2a/v).
        n: Gauss–Legendre nodes on the contact.
        record_every: keep every k-th step.

    Returns:
        :class:`StringSimulation`.

    Raises:
        ParameterError: bad parameters or options.
    """
    model = get_model(model) if isinstance(model, str) else model
    if model.name != "string-tyre":
        raise ParameterError(f"simulate_string: model {model.name!r} is not 'string-tyre'")
    vals = model.resolve(params)
    try:
        t_end = float(t_end)
    except (TypeError, ValueError):
        raise ParameterError(f"simulate_string: t_end = {t_end!r} is not a number") from None
    if not (math.isfinite(t_end) and t_end > 0):
        raise ParameterError(f"simulate_string: t_end = {t_end!r} is outside (0, inf)")
    a, s, l, I_A, v, c, k = (vals[q] for q in ("a", "sigma", "l", "I_A", "v", "c", "k"))
    T = 2 * a / v
    h = float(dt) if dt is not None else min(T / 200, s / (2 * v))
    if not (math.isfinite(h) and 0 < h <= t_end):
        raise ParameterError(f"simulate_string: dt = {dt!r} is outside (0, t_end = {t_end:g}]")
    init = dict(init or {})
    bad = [q for q in init if q not in ("psi", "Omega", "q1")]
    if bad:
        raise ParameterError(f"simulate_string: '{bad[0]}' is not a state of string-tyre (states: psi, Omega, q1)")
    X = np.array([float(init.get("psi", 0.0)), float(init.get("Omega", 0.0)), float(init.get("q1", 0.0))])
    steps = int(math.ceil(t_end / h - 1e-9))
    xg, wg = np.polynomial.legendre.leggauss(int(n))
    mem = _Memory(h, 2 * T * 1.5 + 2 * h, v, l - a, steps + 2)
    # the state at t = 0 may differ from the straight history: replace the last stored point
    P0, dP0, _ = _leading(0.0, X, vals)
    mem.P[mem.n - 1], mem.dP[mem.n - 1] = P0, dP0

    def rhs(t, Xs):
        P, dP, dq1 = _leading(t, Xs, vals)
        M = memory_torque(mem, t, Xs, vals, xg, wg, (t, P, dP))
        Mf = -c * s * (l - a - s) * Xs[2]
        return np.array([Xs[1], (M + Mf - k * Xs[1]) / I_A, dq1]), M

    rec_t, rec_X, rec_M = [0.0], [X.copy()], [rhs(0.0, X)[1]]
    t = 0.0
    for i in range(steps):
        k1, _ = rhs(t, X)
        k2, _ = rhs(t + h / 2, X + h / 2 * k1)
        k3, _ = rhs(t + h / 2, X + h / 2 * k2)
        k4, _ = rhs(t + h, X + h * k3)
        X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = (i + 1) * h
        P, dP, _ = _leading(t, X, vals)
        mem.push(t, P, dP)
        if (i + 1) % record_every == 0 or i == steps - 1:
            rec_t.append(t)
            rec_X.append(X.copy())
            rec_M.append(memory_torque(mem, t, X, vals, xg, wg, (t, P, dP)))
    Xa = np.array(rec_X)
    return StringSimulation(np.array(rec_t), Xa[:, 0], Xa[:, 1], Xa[:, 2], np.array(rec_M), vals,
                            {"dt": h, "n": int(n)})


def growth_rate(t: np.ndarray, y: np.ndarray, t_from: float, order: int = 2) -> complex:
    """The dominant exponent λ of a sampled decaying/growing oscillation y(t), t >= t_from, by a
    least-squares linear recurrence of the given order (Prony): y_{j+order} = Σ a_i y_{j+i}; the
    root of the recurrence with the largest modulus is e^{λΔ}."""
    sel = t >= t_from
    yy = y[sel]
    dtt = float(np.mean(np.diff(t[sel])))
    rows = np.array([yy[j:j + order] for j in range(len(yy) - order)])
    rhs = yy[order:]
    coef, *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    z = np.roots(np.r_[1.0, -coef[::-1]])
    zmax = z[np.argmax(np.abs(z))]
    return complex(np.log(zmax) / dtt)


_OPTIONS = ("dt", "n", "record_every", "dt_out")


def simulate(model: Model | str, params: Mapping[str, float] | None = None, *, init: Mapping[str, float] | None = None,
             t_end: float, inputs: Mapping[str, float] | None = None, options: Mapping[str, object] | None = None):
    """:func:`simulate_string` as the generic ``simulate`` verb (``shimmy_fmu.analysis.simulate``
    dispatches string-tyre here): a :class:`~shimmy_fmu.analysis.results.SimulationResult` with
    states ``psi``, ``Omega``, ``q1`` and output ``M_memory`` [N m].

    Args:
        options: ``dt`` [s], ``n`` (Gauss nodes), ``record_every``, or ``dt_out`` [s] (sample
            interval; dt is reduced to divide it).

    Raises:
        ParameterError: bad parameters, inputs or options.
    """
    from ..results import SimulationResult

    if inputs:
        raise ParameterError(f"model string-tyre has no inputs (got {', '.join(inputs)})")
    opts = dict(options or {})
    bad = [k for k in opts if k not in _OPTIONS]
    if bad:
        raise ParameterError(f"option '{bad[0]}' is not an option of the string-tyre simulation "
                             f"(options: {', '.join(_OPTIONS)})")
    dt, every = opts.get("dt"), int(opts.get("record_every", 1))
    if opts.get("dt_out") is not None:
        m0 = get_model(model) if isinstance(model, str) else model
        vals0 = m0.resolve(params)
        h0 = float(dt) if dt is not None else min(2 * vals0["a"] / vals0["v"] / 200, vals0["sigma"] / (2 * vals0["v"]))
        try:
            dto = float(opts["dt_out"])
        except (TypeError, ValueError):
            raise ParameterError(f"option 'dt_out' = {opts['dt_out']!r} is not a number [s]") from None
        if not (math.isfinite(dto) and dto > 0):
            raise ParameterError(f"option 'dt_out' = {opts['dt_out']!r} is outside (0, inf)")
        every = max(1, int(math.ceil(dto / h0 - 1e-9)))
        dt = dto / every
    r = simulate_string(model, params, t_end=t_end, init=init, dt=dt, n=int(opts.get("n", 32)), record_every=every)
    ok = np.all(np.isfinite(r.psi))
    m = get_model(model) if isinstance(model, str) else model
    vals = dict(r.values)
    return SimulationResult(m.name, {**vals, **m.alias_values(vals)}, r.t,
                            {"psi": r.psi, "Omega": r.Omega, "q1": r.q1}, {"M_memory": r.M_memory},
                            status="ok" if ok else "the state became non-finite; reduce dt",
                            extra={"method": "RK4, fixed step, exact contact memory (leading-point path, Hermite; "
                                             "shimmy_fmu.analysis.dde.string_simulate)", **r.options})
