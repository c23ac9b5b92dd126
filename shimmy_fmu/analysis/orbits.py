r"""Periodic orbits of ODE models: collocation, pseudo-arclength continuation, Floquet multipliers.

Generic for every ODE model declared with :mod:`shimmy_fmu.equations.core` (one mode at a time,
the default mode unless ``options["mode"]``).  The discretisation is orthogonal collocation at
Gauss–Legendre points with an integral phase condition (:mod:`shimmy_fmu.analysis.collocation`);
residual and sparse Jacobian come from the model's exact CasADi right-hand side and Jacobian.
The mesh (``intervals`` × ``degree``) is moved every ``adapt`` orbits to equidistribute the
collocation error estimate (AUTO-07p's strategy), keeping its size.

**Continuation** (Keller's pseudo-arclength, as in AUTO-07p): the unknowns y = (X, T, μ) (node
values, period, parameter) satisfy the n (N m + 1) + 1 collocation, periodicity and phase
equations G(y) = 0 plus ⟨y − y_k, t_k⟩ = Δs, where t_k is the unit tangent (the null vector of
G'(y_k), oriented along the previous one) and ⟨·,·⟩ the inner product that weights the node values
by 1/(N m + 1) (an approximation of ∫|x|² dτ), the period and the parameter by 1.  The step
Δs adapts to the Newton iteration count; a step is rejected when Newton fails or the tangent turns
by more than ``max_turn_deg`` (so that the branch is not switched).  The phase reference of each step
is the previous orbit.

**Start**: from the Hopf point of ``vary`` nearest ``start`` (:func:`shimmy_fmu.analysis.ode.
hopf_normal_form`): the first orbit is x ≈ x₀ + 2|z| Re(q e^{2πiτ}) with the normal-form amplitude
|z|² = −Re λ'(μ_c)(μ₁ − μ_c)/Re c1 at μ₁ = μ_c ± ``start_step`` on the cycle's side, corrected by
Newton at fixed μ₁.  With ``options["start"] = "tangent"`` the branch starts instead at the Hopf
point itself along its tangent (the eigen-orbit), which needs no normal form.  Or from a time
series (``options["initial_orbit"]``, e.g. a simulation): one period is cut out of it and
corrected by Newton at μ = ``start``.

**Floquet multipliers** come from the monodromy matrix condensed out of the collocation Jacobian.
The multiplier nearest 1 is the trivial one; the orbit is stable when all others lie inside the
unit circle.

The error of the monodromy matrix shows in |trivial multiplier − 1|, recorded per orbit
(``extra["trivial_multiplier_error"]``); the continuation stops when it exceeds
``max_trivial_error``.

**Bifurcations along the branch**: a *fold of cycles* is a sign change of the μ component of the
tangent; a *period doubling* a sign change of det(M + I) (a real multiplier crossing −1).  Each is
located by the Illinois variant of regula falsi on the arclength of the step that crosses it; so
are the points where the orbit maximum of an auxiliary expression reaches a limit
(``aux_limits``, e.g. the friction needed for rolling reaching μ_s N).  Neimark–Sacker
bifurcations (a complex pair crossing the unit circle) are not detected.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import AnalysisError, ParameterError

from .collocation import Collocation, Mesh, collocation_for
from .results import jsonable

_DEFAULTS = {
    "intervals": 40, "degree": 4, "tol": 1e-10, "max_newton": 12, "ds": 0.01, "ds_min": 1e-7,
    "ds_max": 1.0, "max_points": 200, "max_turn_deg": 30.0, "amplitude_center": 0.0,
    "max_amplitude": math.inf, "max_period": math.inf, "max_trivial_error": 1e-2, "start": "normal_form",
    "start_step": None,
    "adapt": 3, "aux": (), "aux_limits": None, "stop_at_aux_limit": False, "weight_T": 1.0, "weight_mu": 1.0,
}


# ---------------------------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------------------------
@dataclass
class PeriodicOrbit:
    """One periodic orbit.

    Attributes:
        model, parameters: the model name and all physical parameter values of the orbit.
        period: T in the model's time unit.
        tau: scaled times (t/T) of the collocation nodes; ``states`` name -> node values.
        multipliers: Floquet multipliers (complex, the trivial one included).
        stable: all nontrivial multipliers inside the unit circle.
        amplitude: max |x − amplitude_center| of state ``amplitude_of`` over the orbit.
        aux_max, aux_min: extremes over the orbit of the requested auxiliary expressions.
        status: "ok" or a message with a remedy.
    """

    model: str
    parameters: dict[str, float]
    period: float
    tau: np.ndarray
    states: dict[str, np.ndarray]
    multipliers: np.ndarray
    stable: bool
    amplitude: float
    amplitude_of: str
    aux_max: dict[str, float] = field(default_factory=dict)
    aux_min: dict[str, float] = field(default_factory=dict)
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)
    _coll: Any = field(default=None, repr=False, compare=False)

    @property
    def trivial_multiplier(self) -> complex:
        """The multiplier nearest 1 (exactly 1 for the exact orbit)."""
        m = np.asarray(self.multipliers)
        return complex(m[int(np.argmin(np.abs(m - 1)))])

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, x): the orbit on a dense grid of one period (8 points per mesh interval), x is n × len(t)."""
        X = np.vstack(list(self.states.values()))
        return self._coll.tau_dense * self.period, self._coll.dense(X)

    def to_dict(self) -> dict:
        d = {"parameters": self.parameters, "period": self.period, "amplitude": self.amplitude,
             "amplitude_of": self.amplitude_of, "stable": self.stable, "multipliers": list(self.multipliers),
             "status": self.status}
        if self.aux_max:
            d["aux_max"] = self.aux_max
            d["aux_min"] = self.aux_min
        d.update(self.extra)
        return jsonable(d)


@dataclass
class OrbitBranch:
    """A branch of periodic orbits along one parameter.

    Attributes:
        model, parameter: model name and the varied parameter (physical or alias).
        parameters: the fixed parameter values (those that move along the branch excluded: the varied one,
            and one an alias held fixed makes move, e.g. v at fixed V along L).
        orbits: the :class:`PeriodicOrbit` s in continuation order; ``values`` their parameter values.
        folds, period_doublings: located bifurcations, dicts {"value", "amplitude", "period", ...}.
        hopf: the Hopf point the branch started from (dict), if any.
        aux_limits: for each limit in ``options["aux_limits"]``, where the orbit maximum first reaches it
            ({"aux", "limit", "reached", "value", "amplitude", "period", "located"}).
        status: "ok: ..." or why the continuation ended and what to change.
    """

    model: str
    parameter: str
    parameters: dict[str, float]
    orbits: list[PeriodicOrbit]
    values: list[float]
    folds: list[dict] = field(default_factory=list)
    period_doublings: list[dict] = field(default_factory=list)
    hopf: dict | None = None
    aux_limits: list[dict] = field(default_factory=list)
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def amplitudes(self) -> np.ndarray:
        return np.array([o.amplitude for o in self.orbits])

    def periods(self) -> np.ndarray:
        return np.array([o.period for o in self.orbits])

    def to_dict(self) -> dict:
        orbits = []
        for v, o in zip(self.values, self.orbits):
            e = {"value": v, "amplitude": o.amplitude, "period": o.period, "stable": o.stable,
                 "multipliers": list(o.multipliers)}
            if o.aux_max:
                e["aux_max"] = o.aux_max
            orbits.append(e)
        d = {"model": self.model, "parameter": self.parameter, "parameters": self.parameters, "orbits": orbits,
             "folds": self.folds, "period_doublings": self.period_doublings, "status": self.status}
        if self.hopf is not None:
            d["hopf"] = self.hopf
        if self.aux_limits:
            d["aux_limits"] = self.aux_limits
        d.update(self.extra)
        return jsonable(d)


# ---------------------------------------------------------------------------------------------
# the problem: a model with all parameters fixed but one
# ---------------------------------------------------------------------------------------------
class _Problem:
    def __init__(self, model: Model, vary: str | None, params: Mapping[str, float] | None,
                 options: Mapping[str, Any]):
        self.model = model
        self.vary = vary
        self.params = dict(params or {})
        self.line = model.line(vary, params) if vary is not None else None
        self.mode = model.mode(options.get("mode")).name
        self.names = list(model.state_names(self.mode))
        self.n = len(self.names)
        self.u = model.u_vector(options.get("inputs"))
        N, m = int(options["intervals"]), int(options["degree"])
        if not (4 <= N <= 2000) or not (1 <= m <= 7):
            raise ParameterError(f"collocation mesh intervals={N}, degree={m} is not allowed; use 4 <= intervals "
                                 f"<= 2000 and 1 <= degree <= 7 (typical: 40 and 4)")
        self.coll: Collocation = collocation_for(model, self.mode, Mesh.uniform(N, m))
        self.nn = self.coll.n_nodes
        self.phys = self.line.phys if vary is not None else None
        self.pidx = self.line.index if vary is not None else None
        self.tol = float(options["tol"])
        self.max_newton = int(options["max_newton"])
        amp_of = options.get("amplitude_of") or ("psi" if "psi" in self.names else self.names[0])
        if amp_of not in self.names:
            raise ParameterError(f"amplitude_of '{amp_of}' is not a state of model {model.name} in mode "
                                 f"{self.mode} (states: {', '.join(self.names)})")
        self.amp_k = self.names.index(amp_of)
        self.amp_of = amp_of
        self.amp_center = float(options["amplitude_center"])
        aux_names = model.aux_names(self.mode)
        self.aux = list(options.get("aux") or ())
        bad = [a for a in self.aux if a not in aux_names]
        if bad:
            raise ParameterError(f"aux '{bad[0]}' is not an auxiliary expression of model {model.name} in mode "
                                 f"{self.mode} (aux: {', '.join(aux_names) or 'none'})")
        self.aux_idx = [aux_names.index(a) for a in self.aux]
        self.aux_fn = model.aux_function(self.mode) if self.aux else None
        self.w = np.concatenate([np.full(self.n * self.nn, 1.0 / self.nn),
                                 [float(options["weight_T"]), float(options["weight_mu"])]])

    # parameters ---------------------------------------------------------------------------
    def values(self, mu: float | None) -> dict[str, float]:
        over = dict(self.params)
        if self.vary is not None and mu is not None:
            over[self.vary] = mu
        return self.model.resolve(over)

    def dP(self, mu: float) -> dict[str, float]:
        """{physical parameter: d/dμ}: 1, or through the alias map by central differences."""
        if self.vary is None:
            return {}
        return self.line.dparams_dmu(mu)

    def eval(self, y: np.ndarray, r: np.ndarray):
        """(G, dG/d(X,T), dG/dμ) at y = (vec X, T, μ)."""
        mu = float(y[-1])
        P = self.model.p_vector(self.values(mu))
        R, J, Rp = self.coll.residual(y[:-1], P, self.u, r, self.dP(mu))
        return R, J, Rp

    # Newton --------------------------------------------------------------------------------
    def _converged(self, dy: np.ndarray, y: np.ndarray, R: np.ndarray) -> bool:
        return (np.max(np.abs(dy)) <= self.tol * (1.0 + np.max(np.abs(y)))
                and np.max(np.abs(R)) <= 1e-6 * (1.0 + np.max(np.abs(y))))

    def newton_fixed(self, y: np.ndarray, r: np.ndarray):
        """Newton on (X, T) at fixed μ; returns (y, J, Rp, iterations) or raises AnalysisError."""
        y = y.copy()
        for it in range(1, self.max_newton + 1):
            R, J, Rp = self.eval(y, r)
            if not np.all(np.isfinite(R)):
                break
            try:
                dz = spla.splu(J.tocsc()).solve(-R)
            except (RuntimeError, ValueError):
                break
            if not np.all(np.isfinite(dz)):
                break
            y[:-1] += dz
            if y[-2] <= 0:
                break
            if self._converged(dz, y[:-1], R):
                R, J, Rp = self.eval(y, r)
                return y, J, Rp, it
        where = f"{self.vary}={y[-1]:g}" if self.vary is not None else "the given parameters"
        raise AnalysisError(f"collocation Newton did not converge for model {self.model.name} at {where} "
                            f"(mesh of {self.coll.mesh.N} intervals); give a guess closer to the orbit, or more "
                            f"mesh intervals (options['intervals'], CLI --intervals)")

    def corrector(self, y_pred: np.ndarray, t: np.ndarray, r: np.ndarray):
        """Newton on the pseudo-arclength system; returns (y, J, Rp, iterations) or None."""
        y = y_pred.copy()
        wt = self.w * t
        for it in range(1, self.max_newton + 1):
            try:
                R, J, Rp = self.eval(y, r)
            except ParameterError:
                return None
            if not np.all(np.isfinite(R)):
                return None
            A = sp.vstack([sp.hstack([J, sp.csc_matrix(Rp[:, None])]), sp.csc_matrix(wt[None, :])], format="csc")
            rhs = -np.append(R, wt @ (y - y_pred))
            try:
                dy = spla.splu(A).solve(rhs)
            except (RuntimeError, ValueError):
                return None
            if not np.all(np.isfinite(dy)):
                return None
            y = y + dy
            if y[-2] <= 0:
                return None
            if self._converged(dy, y, R):
                try:
                    R, J, Rp = self.eval(y, r)
                except ParameterError:
                    return None
                return y, J, Rp, it
        return None

    def tangent(self, J, Rp, t_prev: np.ndarray) -> np.ndarray:
        """Unit tangent (in the weighted norm) of the branch, oriented along t_prev."""
        wt = self.w * t_prev
        A = sp.vstack([sp.hstack([J, sp.csc_matrix(Rp[:, None])]), sp.csc_matrix(wt[None, :])], format="csc")
        rhs = np.zeros(A.shape[0])
        rhs[-1] = 1.0
        t = spla.splu(A).solve(rhs)
        t /= math.sqrt(self.w @ (t * t))
        return t if (self.w * t) @ t_prev >= 0 else -t

    # orbit data ------------------------------------------------------------------------------
    def X(self, y: np.ndarray) -> np.ndarray:
        return y[:self.n * self.nn].reshape(self.nn, self.n).T

    def orbit(self, y: np.ndarray, J) -> PeriodicOrbit:
        X = self.X(y)
        T = float(y[-2])
        M = self.coll.monodromy(J)
        mult = np.linalg.eigvals(M).astype(complex)
        order = np.argsort(-np.abs(mult))
        mult = mult[order]
        k1 = int(np.argmin(np.abs(mult - 1)))
        others = np.delete(mult, k1)
        stable = bool(np.all(np.abs(others) < 1.0))
        Xd = self.coll.dense(X)
        amp = float(np.max(np.abs(Xd[self.amp_k] - self.amp_center)))
        vals = self.values(float(y[-1]))
        aux_max, aux_min = {}, {}
        if self.aux_fn is not None:
            P = self.model.p_vector(vals)
            F = self.aux_fn.map(Xd.shape[1])
            A = np.array(F(Xd, self.u, P))
            for name, i in zip(self.aux, self.aux_idx):
                aux_max[name] = float(np.max(A[i]))
                aux_min[name] = float(np.min(A[i]))
        orb = PeriodicOrbit(self.model.name, vals, T, self.coll.mesh.nodes(),
                            {nm: X[i].copy() for i, nm in enumerate(self.names)}, mult, stable, amp, self.amp_of,
                            aux_max, aux_min, _coll=self.coll)
        orb.extra["det_M_plus_I"] = float(np.real(np.prod(mult + 1.0)))
        # |trivial multiplier - 1| measures the discretisation error of the monodromy matrix
        orb.extra["trivial_multiplier_error"] = float(abs(mult[k1] - 1.0))
        return orb

    def remesh(self, y: np.ndarray, t: np.ndarray | None = None):
        """Move the mesh to equidistribute the error estimate of the orbit y (same number of
        intervals); returns y (and t) interpolated onto the new nodes."""
        old = self.coll
        mesh = old.adapted_mesh(self.X(y))
        if np.max(np.abs(mesh.tau - old.mesh.tau)) < 1e-3 / old.mesh.N:
            return (y, t) if t is not None else y
        self.coll = Collocation(self.model, self.mode, mesh)
        nodes = mesh.nodes()
        y2 = self.pack(old.evaluate(self.X(y), nodes), y[-2], y[-1])
        if t is None:
            return y2
        t2 = self.pack(old.evaluate(self.X(t), nodes), t[-2], t[-1])
        t2 /= math.sqrt(self.w @ (t2 * t2))
        return y2, t2

    def pack(self, X: np.ndarray, T: float, mu: float) -> np.ndarray:
        return np.concatenate([X.T.ravel(), [T, mu]])


_EXTRA_OPTIONS = ("mode", "inputs", "amplitude_of", "initial_orbit", "period")


def _options(options: Mapping[str, Any] | None) -> dict:
    opts = dict(_DEFAULTS)
    unknown = [k for k in (options or {}) if k not in _DEFAULTS and k not in _EXTRA_OPTIONS]
    if unknown:
        raise ParameterError(f"unknown orbit option '{unknown[0]}'; options: "
                             f"{', '.join(sorted(list(_DEFAULTS) + list(_EXTRA_OPTIONS)))}")
    opts.update(options or {})
    limits = opts.get("aux_limits") or {}
    if not isinstance(limits, Mapping):
        raise ParameterError(f"option aux_limits must map aux names to limits, e.g. {{'friction_use': 1.0}}; "
                             f"got {limits!r}")
    # a limited aux must be recorded
    opts["aux"] = list(opts.get("aux") or ()) + [k for k in limits if k not in (opts.get("aux") or ())]
    return opts


def _model(model: Model | str) -> Model:
    m = get_model(model) if isinstance(model, str) else model
    if m.kind != "ode":
        raise ParameterError(f"periodic orbits by collocation need an ODE model; model {m.name} is of kind "
                             f"'{m.kind}' (discretise it first)")
    return m


# ---------------------------------------------------------------------------------------------
# guesses from time series
# ---------------------------------------------------------------------------------------------
def _series(guess, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(t, x) from a SimulationResult, a PeriodicOrbit or a dict {"t", "states"|"x"}."""
    if isinstance(guess, PeriodicOrbit):
        t, x = guess.sample()
        return t, x
    if hasattr(guess, "t") and hasattr(guess, "states"):
        t, states = np.asarray(guess.t, float), guess.states
    elif isinstance(guess, Mapping) and "t" in guess and ("states" in guess or "x" in guess):
        t = np.asarray(guess["t"], float)
        if "x" in guess:
            x = np.asarray(guess["x"], float)
            if x.shape[0] != len(names):
                x = x.T
            if x.shape != (len(names), len(t)):
                raise ParameterError(f"initial orbit 'x' has shape {np.shape(guess['x'])}; expected "
                                     f"({len(names)}, {len(t)}) for states {', '.join(names)}")
            return t, x
        states = guess["states"]
    else:
        raise ParameterError("initial orbit must be a SimulationResult, a PeriodicOrbit or a dict with 't' and "
                             "'states' (name -> samples) or 'x' (n x len(t))")
    missing = [n for n in names if n not in states]
    if missing:
        raise ParameterError(f"initial orbit lacks state '{missing[0]}' (needs {', '.join(names)})")
    x = np.vstack([np.asarray(states[n], float) for n in names])
    if x.shape[1] != len(t) or len(t) < 8:
        raise ParameterError(f"initial orbit has {len(t)} times and {x.shape[1]} samples; give at least 8 "
                             f"samples of every state at the times 't'")
    return t, x


def _one_period(t: np.ndarray, x: np.ndarray, period: float | None) -> tuple[np.ndarray, np.ndarray, float]:
    """Cut the last full period out of a time series: by ``period`` if given, else between the last
    two upward crossings of the mid-range of the most varying state; a series without two
    crossings is taken as exactly one period."""
    if period is not None:
        T = float(period)
        if not 0 < T <= t[-1] - t[0]:
            raise ParameterError(f"period {T:g} is not within the time series span {t[-1] - t[0]:g}")
        sel = t >= t[-1] - T
        return t[sel] - t[-1] + T, x[:, sel], T
    k = int(np.argmax(np.ptp(x, axis=1)))
    c = 0.5 * (np.max(x[k]) + np.min(x[k]))
    s = x[k] - c
    up = np.nonzero((s[:-1] < 0) & (s[1:] >= 0))[0]
    if len(up) < 2:
        return t - t[0], x, float(t[-1] - t[0])
    tc = [t[i] - s[i] * (t[i + 1] - t[i]) / (s[i + 1] - s[i]) for i in up[-2:]]
    ta, tb = tc
    tt = np.linspace(ta, tb, max(200, 4 * int(np.sum((t >= ta) & (t <= tb)))))
    xx = np.vstack([np.interp(tt, t, xi) for xi in x])
    return tt - ta, xx, float(tb - ta)


# ---------------------------------------------------------------------------------------------
# public verbs
# ---------------------------------------------------------------------------------------------
def periodic_orbit(model: Model | str, params: Mapping[str, float] | None, guess, *,
                   options: Mapping[str, Any] | None = None) -> PeriodicOrbit:
    """One periodic orbit by collocation and Newton, at fixed parameters.

    Args:
        model: the model (object or registered name); must be of kind "ode".
        params: parameter overrides by name (physical or alias).
        guess: a time series covering at least one period: a SimulationResult, a PeriodicOrbit, or
            a dict {"t": times, "states": {name: samples}} or {"t", "x": n × len(t)}.  The last full
            period is cut out (``options["period"]`` fixes its length).
        options: ``intervals`` (40), ``degree`` (4), ``adapt`` (3; > 0: two mesh adaptations after
            the first convergence; 0: uniform mesh), ``tol`` (1e-10), ``max_newton``, ``mode``,
            ``inputs``, ``amplitude_of`` ("psi" or the first state), ``amplitude_center`` (0),
            ``aux`` (names of auxiliary expressions whose extremes are recorded), ``period``.

    Returns:
        The :class:`PeriodicOrbit` with its Floquet multipliers.

    Raises:
        ParameterError: bad model, parameter, option or guess.
        AnalysisError: Newton does not converge.
    """
    m = _model(model)
    opts = _options(options)
    pr = _Problem(m, None, params, opts)
    t, x = _series(guess, pr.names)
    t1, x1, T = _one_period(t, x, opts.get("period"))
    X = pr.coll.interpolate(t1 / T, x1)
    y = pr.pack(X, T, math.nan)
    r = pr.coll.phase_weights(X)
    y, J, _, it = pr.newton_fixed(y, r)
    for _ in range(2 if int(opts["adapt"]) > 0 else 0):
        y = pr.remesh(y)
        y, J, _, it2 = pr.newton_fixed(y, pr.coll.phase_weights(pr.X(y)))
        it += it2
    orb = pr.orbit(y, J)
    orb.extra["newton_iterations"] = it
    return orb


def _locate_hopf(pr: _Problem, start: float, opts) -> tuple[float, float, np.ndarray, np.ndarray]:
    """(μ_c, ω, x₀, q): the Hopf point nearest ``start`` by the secant method on Re λ(μ) of the
    complex eigenvalue nearest the imaginary axis, q the eigenvector with ‖q‖ = 1."""
    m, f_jac = pr.model, pr.model.jacobian_function(pr.mode)
    x = m.x_vector(mode=pr.mode)

    def spectrum(mu, x):
        vals = pr.values(mu)
        x = m.equilibrium(vals, opts.get("inputs"), x, pr.mode)
        A = np.array(f_jac(x, pr.u, m.p_vector(vals)))
        ev, V = np.linalg.eig(A)
        return x, ev, V

    try:
        x, ev, _ = spectrum(start, x)
    except AnalysisError as exc:
        raise AnalysisError(f"no equilibrium of model {m.name} at {pr.vary}={start:g} to start a branch from "
                            f"({exc}); give 'start' near a Hopf point or an initial orbit") from exc
    cand = [e for e in ev if e.imag > 1e-12 * max(1.0, abs(e))]
    if not cand:
        raise AnalysisError(f"no complex eigenvalue of the equilibrium of model {m.name} at {pr.vary}={start:g}: "
                            f"no Hopf point to start from; give 'start' near a Hopf point or an initial orbit")
    lam = min(cand, key=lambda e: abs(e.real))

    def re_lam(mu, x, lam):
        x, ev, V = spectrum(mu, x)
        k = int(np.argmin(np.abs(ev - lam)))
        return ev[k], x, V[:, k]

    h = 1e-4 * max(abs(start), 1e-2)
    mu0, mu1 = start, start + h
    l0, x, _ = re_lam(mu0, x, lam)
    l1, x, q = re_lam(mu1, x, l0)
    for _ in range(60):
        if abs(l1.real) <= 1e-13 * max(1.0, abs(l1)) or l1.real == l0.real:
            break
        mu2 = mu1 - l1.real * (mu1 - mu0) / (l1.real - l0.real)
        mu0, l0 = mu1, l1
        mu1 = mu2
        try:
            l1, x, q = re_lam(mu1, x, l0)
        except (ParameterError, AnalysisError) as exc:
            raise AnalysisError(f"no Hopf point of '{pr.vary}' found near {start:g} for model {m.name}: the "
                                f"secant search left the admissible range or lost the equilibrium at "
                                f"{mu1:g} ({exc}); give 'start' closer to a Hopf point") from exc
    if abs(l1.real) > 1e-8 * max(1.0, abs(l1)):
        raise AnalysisError(f"no Hopf point of '{pr.vary}' found near {start:g} for model {m.name} (Re lambda = "
                            f"{l1.real:.3g} at {mu1:g}); give 'start' closer to a Hopf point")
    q = q / np.linalg.norm(q)
    return float(mu1), float(abs(l1.imag)), x, (q if l1.imag > 0 else np.conj(q))


def _start_from_hopf(pr: _Problem, start: float, params, opts):
    """From the Hopf point nearest start: (y, t, hopf, r, converged): the first point of the
    branch, its tangent, the Hopf data, the phase weights for the first step and whether y is a
    converged orbit (False for the tangent start, where y is the Hopf point itself)."""
    from .ode import hopf_normal_form
    try:
        h = hopf_normal_form(pr.model, pr.vary, start, params,
                             options={"mode": pr.mode, "inputs": opts.get("inputs"), "amplitude_of": pr.amp_of})
    except AnalysisError:
        h = None
    if h is not None:
        q = np.array([complex(a, b) for a, b in jsonable(h.extra["q"])])
        x0 = np.array([h.extra["equilibrium"][n] for n in pr.names])
        mu_c, omega = float(h.value), float(h.omega)
        hopf = {"value": mu_c, "omega": omega, "l1": h.l1, "c1": h.c1, "criticality": h.criticality,
                "amplitude_coefficient": h.amplitude_coefficient, "cycle_side": h.cycle_side,
                "dlambda": h.dlambda, "source": "shimmy_fmu.analysis.ode.hopf_normal_form"}
    else:
        # the normal-form search found nothing (its window is relative to |start|): locate the Hopf
        # point alone and start along the tangent, which needs no normal form
        mu_c, omega, x0, q = _locate_hopf(pr, start, opts)
        hopf = {"value": mu_c, "omega": omega, "source": "orbits._locate_hopf (no normal form)"}
        opts = {**opts, "start": "tangent"}
    tau = pr.coll.mesh.nodes()
    wave = np.real(q[:, None] * np.exp(2j * np.pi * tau)[None, :])
    X_eq = np.repeat(x0[:, None], pr.nn, axis=1)
    if opts["start"] == "tangent":
        y0 = pr.pack(X_eq, 2 * np.pi / omega, mu_c)
        t0 = pr.pack(wave, 0.0, 0.0)
        t0 /= math.sqrt(pr.w @ (t0 * t0))
        return y0, t0, hopf, pr.coll.phase_weights(wave), False
    if opts["start"] != "normal_form":
        raise ParameterError(f"option start={opts['start']!r} is not allowed; use 'normal_form' or 'tangent'")
    sign = 1.0 if h.cycle_side == "above" else -1.0
    step = opts["start_step"]
    if step is None:
        step = 1e-3 * max(abs(mu_c), 1e-3)
    mu1 = mu_c + sign * abs(float(step))
    c1r = complex(h.c1).real
    dl = complex(h.dlambda).real
    if h.criticality == "degenerate" or c1r == 0 or not math.isfinite(c1r):
        raise AnalysisError(f"the Hopf point of '{pr.vary}' at {mu_c:g} is degenerate (Re c1 = 0): no normal-form "
                            f"amplitude; use options['start'] = 'tangent'")
    z = math.sqrt(abs(-dl * (mu1 - mu_c) / c1r))
    X = X_eq + 2 * z * wave
    # the first-order period correction of the normal form: Im lambda(mu1) + Im c1 |z|^2
    omega1 = omega + complex(h.dlambda).imag * (mu1 - mu_c) + complex(h.c1).imag * z * z
    y = pr.pack(X, 2 * np.pi / omega1, mu1)
    y, J, Rp, _ = pr.newton_fixed(y, pr.coll.phase_weights(X))
    # tangent guess: increasing amplitude, i.e. moving away from the Hopf point in mu
    t_guess = np.zeros_like(y)
    t_guess[-1] = sign
    return y, pr.tangent(J, Rp, t_guess), hopf, pr.coll.phase_weights(pr.X(y)), True


def continue_orbits(model: Model | str, vary: str, start: float, stop: float | None = None,
                    params: Mapping[str, float] | None = None, *,
                    options: Mapping[str, Any] | None = None) -> OrbitBranch:
    """A branch of periodic orbits of an ODE model along the parameter ``vary``.

    Args:
        model: the model (object or registered name); must be of kind "ode".
        vary: the continuation parameter (physical parameter or alias).
        start: the branch starts at the Hopf point of ``vary`` nearest this value, or, with
            ``options["initial_orbit"]`` (a time series, see :func:`periodic_orbit`), at this value.
        stop: the continuation ends when ``vary`` passes this value (optional).
        params: the other parameters by name (defaults otherwise).
        options: mesh: ``intervals`` (40), ``degree`` (4), ``adapt`` (3: move the mesh to
            equidistribute the error estimate after every 3rd orbit; 0: fixed uniform mesh);
            Newton: ``tol`` (1e-10), ``max_newton`` (12); steps: ``ds`` (0.01), ``ds_min`` (1e-7),
            ``ds_max`` (1.0), ``max_turn_deg`` (30), ``weight_T``, ``weight_mu`` (arclength weights
            of the period and the parameter, 1); limits: ``max_points`` (200), ``max_amplitude``,
            ``max_period``, ``max_trivial_error`` (1e-2: stop when |trivial multiplier − 1|
            exceeds it, i.e. the mesh no longer resolves the orbit); start: ``start``
            ("normal_form" or "tangent"), ``start_step`` (|μ₁ − μ_c| of the first orbit, default
            1e-3 |μ_c|), ``initial_orbit``, ``period``; output: ``amplitude_of`` ("psi" or the
            first state), ``amplitude_center`` (0), ``aux`` (names of auxiliary expressions whose
            extremes over each orbit are recorded), ``aux_limits`` ({name: limit}: locate where
            the orbit maximum first reaches the limit; the name is recorded too),
            ``stop_at_aux_limit`` (False); model: ``mode``, ``inputs``.

    Returns:
        The :class:`OrbitBranch` (``status`` says why it ended).

    Raises:
        ParameterError: bad model, parameter or option.
        AnalysisError: no Hopf point near ``start`` or the first orbit does not converge.
    """
    m = _model(model)
    opts = _options(options)
    pr = _Problem(m, vary, params, opts)
    start = float(start)
    hopf = None
    if opts.get("initial_orbit") is not None:
        t, x = _series(opts["initial_orbit"], pr.names)
        t1, x1, T = _one_period(t, x, opts.get("period"))
        X = pr.coll.interpolate(t1 / T, x1)
        y, J, Rp, _ = pr.newton_fixed(pr.pack(X, T, start), pr.coll.phase_weights(X))
        t_guess = np.zeros_like(y)
        t_guess[-1] = 1.0 if stop is None or stop >= start else -1.0
        t_dir = pr.tangent(J, Rp, t_guess)
        first_converged = True
        r_first = None
    else:
        y, t_dir, hopf, r_first, first_converged = _start_from_hopf(pr, start, params, opts)
        if first_converged:
            _, J, Rp = pr.eval(y, r_first)
    mu_ref = hopf["value"] if hopf else start
    direction = None if stop is None else (1.0 if stop >= mu_ref else -1.0)
    moving = set(pr.dP(float(y[-1]))) | {pr.phys}   # an alias held fixed can move another parameter
    fixed = {k: v for k, v in pr.values(float(y[-1])).items() if k not in moving}

    orbits: list[PeriodicOrbit] = []
    values: list[float] = []
    folds: list[dict] = []
    pds: list[dict] = []
    aux_hits: dict[str, dict] = {}
    if first_converged:
        orbits.append(pr.orbit(y, J))
        values.append(float(y[-1]))
    ds = float(opts["ds"])
    ds_min, ds_max = float(opts["ds_min"]), float(opts["ds_max"])
    cos_turn = math.cos(math.radians(float(opts["max_turn_deg"])))
    status = None
    max_points = int(opts["max_points"])
    while len(orbits) < max_points:
        r = pr.coll.phase_weights(pr.X(y)) if (orbits or r_first is None) else r_first
        res = pr.corrector(y + ds * t_dir, t_dir, r)
        t_new = None
        if res is not None:
            t_new = pr.tangent(res[1], res[2], t_dir)
            if (pr.w * t_new) @ t_dir < cos_turn and ds > ds_min:
                res = None
        if res is None:
            ds *= 0.5
            if ds < ds_min:
                status = (f"continuation stopped at {vary}={y[-1]:.6g}: no step of arclength >= ds_min={ds_min:g} "
                          f"converged (the branch may end at a singularity of the equations); try more mesh "
                          f"intervals (options['intervals'], CLI --intervals) or a smaller ds_min")
                break
            continue
        y_new, J, Rp, its = res
        orb = pr.orbit(y_new, J)
        # bifurcations crossed on this step
        if orbits and t_new[-1] * t_dir[-1] < 0:
            folds.append(_locate(pr, y, t_dir, r, ds, "fold", t_dir[-1], t_new[-1]))
        if orbits and orb.extra["det_M_plus_I"] * orbits[-1].extra["det_M_plus_I"] < 0:
            pds.append(_locate(pr, y, t_dir, r, ds, "period_doubling", orbits[-1].extra["det_M_plus_I"],
                               orb.extra["det_M_plus_I"]))
        for name, lim in (opts["aux_limits"] or {}).items():
            if orbits and orbits[-1].aux_max[name] < float(lim) <= orb.aux_max[name]:
                aux_hits.setdefault(name, _locate(pr, y, t_dir, r, ds, (name, float(lim)),
                                                  orbits[-1].aux_max[name] - float(lim),
                                                  orb.aux_max[name] - float(lim)))
        y, t_dir = y_new, t_new
        orbits.append(orb)
        values.append(float(y[-1]))
        if int(opts["adapt"]) > 0 and len(orbits) % int(opts["adapt"]) == 0:
            y, t_dir = pr.remesh(y, t_dir)
        if its <= 3:
            ds = min(1.5 * ds, ds_max)
        elif its >= 7:
            ds = max(0.5 * ds, ds_min)
        mu = float(y[-1])
        if direction is not None and (mu - float(stop)) * direction > 0:
            status = f"ok: {vary} passed stop={float(stop):g}"
            break
        if orb.extra["trivial_multiplier_error"] > float(opts["max_trivial_error"]):
            status = (f"stopped at {vary}={mu:.6g}: the trivial Floquet multiplier is off 1 by "
                      f"{orb.extra['trivial_multiplier_error']:.2g} > max_trivial_error="
                      f"{float(opts['max_trivial_error']):g}, the mesh no longer resolves the orbit; use more mesh "
                      f"intervals (options['intervals'], CLI --intervals)")
            break
        if orb.amplitude >= float(opts["max_amplitude"]):
            status = f"ok: amplitude of {pr.amp_of} reached max_amplitude={float(opts['max_amplitude']):g}"
            break
        if orb.period >= float(opts["max_period"]):
            status = (f"ok: period reached max_period={float(opts['max_period']):g} (approach to a homoclinic "
                      f"orbit?)")
            break
        if opts["stop_at_aux_limit"] and opts["aux_limits"] and any(
                orb.aux_max.get(k, -math.inf) >= float(v) for k, v in opts["aux_limits"].items()):
            status = "ok: an auxiliary limit (options['aux_limits']) was reached"
            break
    if status is None:
        status = (f"stopped after max_points={max_points} orbits at {vary}={y[-1]:.6g}; increase "
                  f"options['max_points'] (CLI --max-points) or ds_max to go further")
    branch = OrbitBranch(m.name, vary, fixed, orbits, values, folds, pds, hopf, status=status)
    branch.aux_limits = _aux_crossings(branch, opts.get("aux_limits"), aux_hits)
    branch.extra["mesh"] = {"intervals": pr.coll.mesh.N, "degree": pr.coll.mesh.m}
    err = max((o.extra["trivial_multiplier_error"] for o in orbits), default=0.0)
    branch.extra["max_trivial_multiplier_error"] = err
    if err > 1e-4:
        branch.status += (f" (warning: the trivial Floquet multiplier is off 1 by {err:.2g}: multipliers near 1 are "
                          f"unreliable; use more mesh intervals: options['intervals'], CLI --intervals)")
    return branch


def _aux_crossings(branch: OrbitBranch, limits: Mapping[str, float] | None, located: Mapping[str, dict]
                   ) -> list[dict]:
    """Where the orbit maximum of each limited aux first reaches its limit: the located crossing
    (regula falsi inside the step) or, failing that, linear interpolation between orbits."""
    out = []
    for name, lim in (limits or {}).items():
        if name in located and located[name].get("located"):
            out.append(located[name])
            continue
        vals = [o.aux_max.get(name) for o in branch.orbits]
        if any(v is None for v in vals):
            raise ParameterError(f"aux_limits names '{name}', which is not recorded; add it to options['aux']")
        vals = np.array(vals, float)
        hit = np.nonzero(vals >= float(lim))[0]
        if len(hit) == 0:
            out.append({"aux": name, "limit": float(lim), "reached": False,
                        "max_on_branch": float(np.max(vals)) if len(vals) else None})
            continue
        k = int(hit[0])
        if k == 0:
            out.append({"aux": name, "limit": float(lim), "reached": True, "value": branch.values[0],
                        "amplitude": branch.orbits[0].amplitude, "note": "already at the first orbit"})
            continue
        a = (float(lim) - vals[k - 1]) / (vals[k] - vals[k - 1])
        lerp = lambda u, v: float(u + a * (v - u))  # noqa: E731
        out.append({"aux": name, "limit": float(lim), "reached": True,
                    "value": lerp(branch.values[k - 1], branch.values[k]),
                    "amplitude": lerp(branch.orbits[k - 1].amplitude, branch.orbits[k].amplitude),
                    "period": lerp(branch.orbits[k - 1].period, branch.orbits[k].period)})
    return out


def _locate(pr: _Problem, y0: np.ndarray, t0: np.ndarray, r: np.ndarray, ds: float, kind: str,
            g0: float, g1: float) -> dict:
    """Locate a fold (tangent μ component = 0) or a period doubling (det(M + I) = 0) inside the step
    of arclength ds from y0 (test function g0 at 0, g1 at ds) by the Illinois method on the arclength."""
    def g(s):
        res = pr.corrector(y0 + s * t0, t0, r)
        if res is None:
            return None, None, None
        yy, J, Rp, _ = res
        if kind == "fold":
            return float(pr.tangent(J, Rp, t0)[-1]), yy, J
        if kind == "period_doubling":
            return pr.orbit(yy, J).extra["det_M_plus_I"], yy, J
        return pr.orbit(yy, J).aux_max[kind[0]] - kind[1], yy, J

    a, ga, b, gb = 0.0, float(g0), float(ds), float(g1)
    y_best = J_best = None
    located = False
    for _ in range(60):
        c = b - gb * (b - a) / (gb - ga)
        gc, yc, Jc = g(c)
        if gc is None:
            break
        y_best, J_best = yc, Jc
        if gc == 0 or abs(b - a) < 1e-10 * ds:
            located = True
            break
        if gc * gb < 0:
            a, ga = b, gb
        else:
            ga *= 0.5
        b, gb = c, gc
        if kind == "fold" and abs(gc) < 1e-9:
            located = True
            break
        if isinstance(kind, tuple) and abs(gc) < 1e-9 * max(1.0, abs(kind[1])):
            located = True
            break
    label = kind if isinstance(kind, str) else "aux_limit"
    if y_best is None:
        return {"value": float(y0[-1]), "kind": label, "located": False}
    orb = pr.orbit(y_best, J_best)
    out = {"value": float(y_best[-1]), "kind": label, "located": located, "amplitude": orb.amplitude,
           "period": orb.period, "multipliers": list(orb.multipliers)}
    if isinstance(kind, tuple):
        out = {"aux": kind[0], "limit": kind[1], "reached": True, **out}
        out.pop("multipliers")
    return out
