r"""The analysis backend for ODE models (``model.kind == "ode"``).

Everything is computed from the declaration with exact CasADi derivatives:

* **Linear stability**: eigenvalues of the exact Jacobian at the equilibrium (Newton from the
  declared start values), sorted rightmost first; ``unstable_count`` counts Re λ > tol.
* **Boundaries along one parameter μ**: the spectrum on a grid of μ locates every change of the
  unstable count; each crossing is then refined by a safeguarded Newton iteration on the
  defining equation Re λ(μ) = 0 of the crossing eigenvalue λ, with the exact derivative

      dλ/dμ = pᴴ (∂J/∂μ + ∂J/∂x · dx₀/dμ) q / (pᴴ q),   dx₀/dμ = −J⁻¹ ∂f/∂μ,

  (q, p right and left eigenvectors; the ∂J/∂x · w term is the exact second directional
  derivative B(q, w)).  Crossings closer together than the grid spacing can be missed when their
  count changes cancel; refine with ``options={"n_grid": ...}``.
* **Charts**: the unstable count on a grid of two parameters, with the Jacobians of all grid points
  evaluated in one vectorised CasADi call (``Function.map``) and batched eigenvalues.
* **Hopf normal form** (Kuznetsov, *Elements of Applied Bifurcation Theory*, 3rd ed., Sec. 3.5 and
  10.2): with A q = iω q, Aᵀ p = −iω p, ⟨p, q⟩ = p̄ᵀ q = 1, ‖q‖ = 1,

      h11 = −A⁻¹ B(q, q̄),  h20 = (2iω I − A)⁻¹ B(q, q),
      c1 = ½ ⟨p, C(q, q, q̄) + 2 B(q, h11) + B(q̄, h20)⟩,  l1 = Re c1 / ω,

  where B and C are the exact second and third derivatives of the right-hand side.  The state on
  the bifurcating cycle is x ≈ x₀ + 2 Re(z q), and the normal form z' = λ(μ) z + c1 z|z|² gives
  |z|² = −Re λ'(μ_c) (μ − μ_c) / Re c1, so the amplitude of state ``psi`` is
  2 |q_psi| √(|Re λ' / Re c1|) · √|μ − μ_c|.  l1 > 0: subcritical (unstable cycle on the stable side).
  When |Re c1| ≤ ``options["degenerate_tol"]`` (default 1e-9) · |c1| the criticality is "degenerate"
  (a Bautin point, or a conservative system: the cubic term does not decide), as in the DDE backend.
  A model whose right-hand side is not C³ at the equilibrium says so with
  ``extras["hopf_caveat"](values) -> str | None``; the message becomes the result's ``status``
  ("warning: ...") because l1 then does not decide the criticality alone.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import AnalysisError, ParameterError

from .results import NORMALISATION_ODE, BoundaryResult, Crossing, HopfResult, StabilityChart, StabilityResult


def _sort_rightmost(ev: np.ndarray) -> np.ndarray:
    ev = np.asarray(ev, dtype=complex)
    return ev[np.lexsort((-ev.imag, -ev.real))]


def _unstable(ev: np.ndarray, tol: float) -> int:
    return int(np.sum(np.asarray(ev).real > tol))


def _tol(ev: np.ndarray, options: Mapping[str, Any]) -> float:
    """Real parts below this count as zero: relative to the spectrum's scale."""
    return float(options.get("tol", 1e-9 * max(1.0, float(np.max(np.abs(ev))) if len(ev) else 1.0)))


class _Problem:
    """A model at fixed parameters except ``vary``; evaluates equilibrium, Jacobian and derivatives."""

    def __init__(self, model: Model, params: Mapping[str, float] | None, vary: str | None,
                 inputs: Mapping[str, float] | None, options: Mapping[str, Any]):
        self.model = model
        self.params = dict(params or {})
        self.vary = vary
        self.line = model.line(vary, params) if vary is not None else None
        self.mode = options.get("mode")
        self.u = model.u_vector(inputs)
        self.x_guess = None if options.get("x0") is None else np.asarray(options["x0"], float)
        self.f = model.rhs_function(self.mode)
        self.J = model.jacobian_function(self.mode)
        self.BC = model.directional_derivatives_function(self.mode)

    def values(self, mu: float | None = None) -> dict[str, float]:
        over = dict(self.params)
        if self.vary is not None and mu is not None:
            over[self.vary] = mu
        return self.model.resolve(over)

    def point(self, mu: float | None = None):
        """(values, p vector, equilibrium, Jacobian) at mu: the equilibrium is the declared start
        state if it is one (straight running), else Newton from ``x0`` or the start state."""
        vals = self.values(mu)
        p = self.model.p_vector(vals)
        x = self.model.x_vector(mode=self.mode) if self.x_guess is None else self.x_guess
        r = np.array(self.f(x, self.u, p)).ravel()
        if not np.all(np.abs(r) <= 1e-14 * (1 + np.abs(x))):
            x = self.model.equilibrium(vals, None, x, self.mode)
        return vals, p, x, np.array(self.J(x, self.u, p))

    def bilinear(self, x0, p, a, b) -> np.ndarray:
        """B(a, b) for complex vectors (B is symmetric bilinear)."""
        def B(u, v):
            return np.array(self.BC(x0, self.u, p, u, v, np.zeros_like(u))[0]).ravel()
        ar, ai, br, bi = a.real, a.imag, b.real, b.imag
        return B(ar, br) - B(ai, bi) + 1j * (B(ar, bi) + B(ai, br))

    def trilinear(self, x0, p, a, b, c) -> np.ndarray:
        """C(a, b, c) for complex vectors, by trilinear expansion into real evaluations."""
        def C(u, v, w):
            return np.array(self.BC(x0, self.u, p, u, v, w)[1]).ravel()
        out = np.zeros(len(x0), dtype=complex)
        for ua, fa in ((a.real, 1), (a.imag, 1j)):
            for vb, fb in ((b.real, 1), (b.imag, 1j)):
                for wc, fc in ((c.real, 1), (c.imag, 1j)):
                    if np.any(ua) and np.any(vb) and np.any(wc):
                        out += fa * fb * fc * C(ua, vb, wc)
        return out

    def dlambda(self, mu: float, x0, p, A, lam, q, w) -> complex:
        """Exact d lambda / d mu for the simple eigenvalue lam with right/left eigenvectors q, w: the
        exact derivatives in every physical parameter that moves along the line, times its dp/dμ
        (:meth:`~shimmy_fmu.equations.core.ParameterLine.dparams_dmu`)."""
        n = A.shape[0]
        total = 0j
        for name, dp in self.line.dparams_dmu(mu).items():
            _, dJ, df = (np.array(z) for z in self.model.parameter_jacobian_function(name, self.mode)(x0, self.u, p))
            dA = dJ.reshape(n, n, order="F")  # jacobian of vec(J) (column major)
            dx = np.linalg.lstsq(A, -df.ravel(), rcond=None)[0] if np.any(df) else np.zeros(n)
            term = dA @ q + (self.bilinear(x0, p, q, dx.astype(complex)) if np.any(dx) else 0)
            total += complex(np.conj(w) @ term / (np.conj(w) @ q)) * dp
        return total


def _eig_lr(A: np.ndarray, lam_guess: complex):
    """Eigenvalue nearest lam_guess with right and left eigenvectors."""
    ev, V = np.linalg.eig(A)
    k = int(np.argmin(np.abs(ev - lam_guess)))
    lam = ev[k]
    q = V[:, k]
    evl, W = np.linalg.eig(A.conj().T)
    kl = int(np.argmin(np.abs(evl - np.conj(lam))))
    return lam, q, W[:, kl]


def _report_values(model: Model, vals: Mapping[str, float]) -> dict[str, float]:
    out = dict(vals)
    if model.aliases:
        out.update(model.alias_values(vals))
    return out


def linear_stability(model: Model, params=None, *, inputs=None, options=None) -> StabilityResult:
    options = dict(options or {})
    pr = _Problem(model, params, None, inputs, options)
    vals, p, x0, A = pr.point()
    if not np.all(np.isfinite(A)):
        raise AnalysisError(f"the Jacobian of model {model.name} is not finite at the equilibrium "
                            f"{list(np.round(x0, 6))}; check the parameters")
    ev = _sort_rightmost(np.linalg.eigvals(A))
    n_un = _unstable(ev, _tol(ev, options))
    names = model.state_names(pr.mode)
    return StabilityResult(model.name, _report_values(model, vals), ev, n_un, n_un == 0,
                           dict(zip(names, map(float, x0))), method="eigenvalues of the exact (CasADi) Jacobian")


def _refine_crossing(pr: _Problem, lo: float, hi: float, lam_lo: complex, tol_mu: float = 1e-13):
    """Newton on Re lambda(mu) = 0 for the eigenvalue tracked from ``lam_lo`` at ``lo``, started at
    the secant point of [lo, hi] and safeguarded by bisection while the ends have opposite signs.
    The result is accepted only if |Re lambda| is at rounding level."""
    def at(mu, guess):
        vals, p, x0, A = pr.point(mu)
        lam, q, w = _eig_lr(A, guess)
        if lam.imag < 0:
            lam, q, w = np.conj(lam), np.conj(q), np.conj(w)
        return lam, q, w, x0, p, A

    lam_hi = at(hi, lam_lo)[0]
    a, b, fa, fb = lo, hi, lam_lo.real, lam_hi.real
    bracket = fa * fb < 0
    mu = a - fa * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
    mu = min(max(mu, a), b)
    lam_prev = lam_lo + (lam_hi - lam_lo) * (mu - a) / (b - a)
    width = hi - lo
    for _ in range(60):
        lam, q, w, x0, p, A = at(mu, lam_prev)
        fm = lam.real
        if bracket:
            if np.sign(fm) == np.sign(fa):
                a, fa = mu, fm
            else:
                b, fb = mu, fm
        d = pr.dlambda(mu, x0, p, A, lam, q, w)
        new = mu - fm / d.real if d.real != 0 else math.nan
        if bracket and not (a <= new <= b):
            new = 0.5 * (a + b)
        elif not bracket and not (lo - width <= new <= hi + width):
            break
        lam_prev = lam
        if abs(new - mu) <= tol_mu * max(1.0, abs(mu)):
            lam, q, w, x0, p, A = at(new, lam_prev)
            if abs(lam.real) > 1e-9 * max(1.0, abs(lam)):
                break
            return new, lam, pr.dlambda(new, x0, p, A, lam, q, w), (q, w, x0, p, A)
        mu = new
    raise AnalysisError(f"Newton on Re lambda({pr.vary}) = 0 did not converge in [{lo:g}, {hi:g}]; "
                        f"try a finer grid (options n_grid)")


def stability_boundaries(model: Model, vary: str, lo: float, hi: float, params=None, *, options=None
                         ) -> BoundaryResult:
    options = dict(options or {})
    pr = _Problem(model, params, vary, options.get("inputs"), options)
    n = int(options.get("n_grid", 201))
    grid = np.linspace(lo, hi, n)
    spectra, counts = [], []
    for mu in grid:
        ev = _sort_rightmost(np.linalg.eigvals(pr.point(mu)[3]))
        spectra.append(ev)
        counts.append(_unstable(ev, _tol(ev, options)))
    crossings = []
    for i in range(n - 1):
        if counts[i] == counts[i + 1]:
            continue
        ev0, ev1 = spectra[i], spectra[i + 1]
        # the eigenvalue that changes side: the one at grid[i] whose continuation (nearest at
        # grid[i+1]) has a real part of the other sign; among candidates take the one nearest 0
        cand = []
        t0, t1 = _tol(ev0, options), _tol(ev1, options)
        for lam in ev0:
            if lam.imag < -1e-12:
                continue
            nxt = ev1[np.argmin(np.abs(ev1 - lam))]
            if (lam.real > t0) != (nxt.real > t1):   # changes side, in the sense of the unstable count
                cand.append(lam)
        if not cand:
            cand = [min((z for z in ev0 if z.imag >= -1e-12), key=lambda z: abs(z.real))]
        for lam0 in sorted(cand, key=lambda z: abs(z.real)):
            mu, lam, d, _ = _refine_crossing(pr, grid[i], grid[i + 1], lam0)
            kind = "hopf" if abs(lam.imag) > 1e-8 * max(1.0, abs(lam)) else "real"
            crossings.append(Crossing(float(mu), float(abs(lam.imag)) if kind == "hopf" else 0.0, kind,
                                      "destabilizing" if d.real > 0 else "stabilizing",
                                      {"dlambda": d, "residual_re_lambda": float(lam.real)}))
    status = "ok" if crossings else (f"no stability crossing of '{vary}' in [{lo:g}, {hi:g}] "
                                     f"(unstable count {counts[0]} throughout); widen the range")
    return BoundaryResult(model.name, vary, (lo, hi), _report_values(model, pr.values()), crossings,
                          method="grid of spectra + Newton on Re lambda = 0 with exact d lambda/d mu", status=status)


def _grid_values(model: Model, params, x, y):
    """Parameter vectors of every grid point (columns, y-major).  Physical axes are filled in
    vectorised form after checking their bounds; alias axes are resolved point by point."""
    xs = np.linspace(float(x[1]), float(x[2]), int(x[3]))
    ys = np.linspace(float(y[1]), float(y[2]), int(y[3]))
    params = dict(params or {})
    if x[0] in model.parameters and y[0] in model.parameters:
        for name, vals in ((x[0], xs), (y[0], ys)):
            for v in (vals[0], vals[-1]):       # bounds are intervals: the ends decide
                model.resolve({**params, name: v})
        base = model.p_vector(model.resolve({k: v for k, v in params.items() if k not in (x[0], y[0])}))
        P = np.tile(base[:, None], (1, len(ys) * len(xs)))
        names = list(model.parameters)
        P[names.index(x[0])] = np.tile(xs, len(ys))
        P[names.index(y[0])] = np.repeat(ys, len(xs))
        return xs, ys, P
    P = np.empty((len(model.parameters), len(ys) * len(xs)))
    k = 0
    for yv in ys:
        for xv in xs:
            P[:, k] = model.p_vector(model.resolve({**params, x[0]: xv, y[0]: yv}))
            k += 1
    return xs, ys, P


def jacobians_on_grid(model: Model, P: np.ndarray, *, mode=None, inputs=None, method="exact",
                      fd_step: float = 1e-7) -> np.ndarray:
    """Jacobians at the equilibrium (the declared start state, checked) for every column of P.

    ``method="exact"``: the CasADi Jacobian mapped over the grid; ``"fd"``: central finite
    differences of the mapped right-hand side (for comparison and benchmarks)."""
    n_pts = P.shape[1]
    x0 = model.x_vector(mode=mode)
    n = len(x0)
    u = model.u_vector(inputs)
    X = np.tile(x0[:, None], (1, n_pts))
    U = np.tile(u[:, None], (1, n_pts))
    f = model.rhs_function(mode).map(n_pts)
    r = np.array(f(X, U, P))
    if not np.all(np.abs(r) <= 1e-12 * (1 + np.abs(X))):
        raise AnalysisError(f"the start state of model {model.name} is not an equilibrium everywhere on the "
                            f"chart grid; charts need an equilibrium independent of the parameters")
    if method == "exact":
        Jm = np.array(model.jacobian_function(mode).map(n_pts)(X, U, P))  # n x (n*n_pts), blocks of columns
        return Jm.reshape(n, n_pts, n).transpose(1, 0, 2)
    if method == "fd":
        Js = np.empty((n_pts, n, n))
        for j in range(n):
            e = np.zeros((n, 1))
            e[j] = fd_step
            Js[:, :, j] = ((np.array(f(X + e, U, P)) - np.array(f(X - e, U, P))) / (2 * fd_step)).T
        return Js
    raise ParameterError(f"Jacobian method '{method}' is not known; use 'exact' or 'fd'")


def stability_chart(model: Model, x, y, params=None, *, method=None, options=None) -> StabilityChart:
    options = dict(options or {})
    method = method or "eigen"
    if method not in ("eigen", "eigen-fd"):
        raise ParameterError(f"chart method '{method}' is not known for ODE models; use 'eigen' or 'eigen-fd'")
    xs, ys, P = _grid_values(model, params, x, y)
    Js = jacobians_on_grid(model, P, mode=options.get("mode"), inputs=options.get("inputs"),
                           method="exact" if method == "eigen" else "fd")
    ev = np.linalg.eigvals(Js)
    scale = np.maximum(1.0, np.max(np.abs(ev), axis=1))
    counts = np.sum(ev.real > float(options.get("tol", 1e-9)) * scale[:, None], axis=1)
    counts = counts.reshape(len(ys), len(xs))
    fixed = _fixed_values(model, params, (x[0], y[0]))
    chart = StabilityChart(model.name, x[0], xs, y[0], ys, counts, fixed,
                           method=f"eigenvalues of the {'exact CasADi' if method == 'eigen' else 'finite-difference'} "
                                  f"Jacobian at every grid point")
    if options.get("boundaries"):
        chart.curves = boundary_points(model, params, chart, options)
    return chart


def _points_params(model: Model, params, xn: str, yn: str, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Parameter vectors (columns) at the points (px[k], py[k])."""
    params = dict(params or {})
    if xn in model.parameters and yn in model.parameters:
        base = model.p_vector(model.resolve({k: v for k, v in params.items() if k not in (xn, yn)}))
        P = np.tile(base[:, None], (1, len(px)))
        names = list(model.parameters)
        P[names.index(xn)] = px
        P[names.index(yn)] = py
        return P
    return np.column_stack([model.p_vector(model.resolve({**params, xn: a, yn: b})) for a, b in zip(px, py)])


def boundary_points(model: Model, params, chart: StabilityChart, options: Mapping[str, Any] | None = None
                    ) -> list[dict]:
    """The stability boundaries of a chart as exact points: wherever the unstable count changes between
    two neighbouring grid points (along a column or a row), the point between them where the k-th
    rightmost real part (k = the smaller count + 1) is zero, by bisection on the exact Jacobian's
    eigenvalues (``options["bisections"]``, default 30: the cell width / 1e9), all brackets at once.

    Returns:
        Curves for :attr:`StabilityChart.curves`: ``{"x", "y", "omega", "kind": "hopf"|"real", "points": True}``
        (points, not a polyline: they are ordered by column and row, not along the curve).
    """
    options = dict(options or {})
    xs, ys, C = np.asarray(chart.x_values), np.asarray(chart.y_values), np.asarray(chart.unstable_count)
    A, B, K = [], [], []
    for i in range(len(ys)):                     # brackets along x (rows) and along y (columns)
        for j in range(len(xs)):
            if j + 1 < len(xs) and C[i, j] != C[i, j + 1]:
                A.append((xs[j], ys[i]))
                B.append((xs[j + 1], ys[i]))
                K.append(min(C[i, j], C[i, j + 1]))
            if i + 1 < len(ys) and C[i, j] != C[i + 1, j]:
                A.append((xs[j], ys[i]))
                B.append((xs[j], ys[i + 1]))
                K.append(min(C[i, j], C[i + 1, j]))
    if not A:
        return []
    a, b, k = np.array(A, float), np.array(B, float), np.array(K, int)
    mode, inputs = options.get("mode"), options.get("inputs")

    def g(pts):
        Js = jacobians_on_grid(model, _points_params(model, params, chart.x_name, chart.y_name, pts[:, 0], pts[:, 1]),
                               mode=mode, inputs=inputs)
        ev = np.linalg.eigvals(Js)
        re = -np.sort(-ev.real, axis=1)
        return re[np.arange(len(pts)), k], ev

    ga, _ = g(a)
    for _ in range(int(options.get("bisections", 30))):
        m = 0.5 * (a + b)
        gm, _ = g(m)
        left = np.sign(gm) == np.sign(ga)
        a = np.where(left[:, None], m, a)
        ga = np.where(left, gm, ga)
        b = np.where(left[:, None], b, m)
    m = 0.5 * (a + b)
    _, ev = g(m)
    om = np.array([float(np.min(np.abs(e.imag[np.argsort(np.abs(e.real))[:2]]))) for e in ev])
    hopf = om > 1e-6 * np.maximum(1.0, np.max(np.abs(ev), axis=1))
    out = []
    for kind, sel in (("hopf", hopf), ("real", ~hopf)):
        if np.any(sel):
            out.append({"x": m[sel, 0], "y": m[sel, 1], "omega": om[sel], "kind": kind, "points": True})
    return out


def hopf_normal_form(model: Model, vary: str, near: float, params=None, *, options=None) -> HopfResult:
    options = dict(options or {})
    pr = _Problem(model, params, vary, options.get("inputs"), options)
    sw = float(options.get("search_width", 0.25))
    width = sw * abs(near) if near != 0 else sw
    lo, hi = near - width, near + width
    lo_allowed = pr.line.lower_bound(open_margin=1e-12)
    lo = max(lo, lo_allowed)
    bnd = stability_boundaries(model, vary, lo, hi, params, options={**options, "n_grid": options.get("n_grid", 41)})
    hopfs = [c for c in bnd.crossings if c.kind == "hopf"]
    if not hopfs:
        raise AnalysisError(f"no Hopf point of '{vary}' found in [{lo:g}, {hi:g}] near {near:g} for model "
                            f"{model.name}; give --near closer to a stability boundary (see 'boundary')")
    c = min(hopfs, key=lambda h: abs(h.value - near))
    mu = c.value
    vals, p, x0, A = pr.point(mu)
    lam, q, w = _eig_lr(A, 1j * c.omega)
    omega = float(lam.imag)
    q = q / np.linalg.norm(q)
    # left eigenvector: A^T p = -i omega p  <=>  A^H w = -i omega w for w = conj(p)... use w from A^H
    pvec = w / np.conj(np.conj(w) @ q)          # <p, q> = conj(p) . q = 1
    B = lambda a, b: pr.bilinear(x0, p, a, b)  # noqa: E731
    n = len(x0)
    h11 = -np.linalg.solve(A, B(q, np.conj(q)))
    h20 = np.linalg.solve(2j * omega * np.eye(n) - A, B(q, q))
    Cqqq = pr.trilinear(x0, p, q, q, np.conj(q))
    c1 = 0.5 * np.conj(pvec) @ (Cqqq + 2 * B(q, h11) + B(np.conj(q), h20))
    d = pr.dlambda(mu, x0, p, A, lam, q, w)
    l1 = float(c1.real / omega)
    names = model.state_names(pr.mode)
    amp_of = options.get("amplitude_of", "psi" if "psi" in names else names[0])
    if amp_of not in names:
        raise ParameterError(f"amplitude_of '{amp_of}' is not a state of model {model.name} ({', '.join(names)})")
    ratio = -d.real / c1.real if c1.real != 0 else math.inf
    coeff = 2 * abs(q[names.index(amp_of)]) * math.sqrt(abs(ratio))
    caveat = model.extras.get("hopf_caveat")
    caveat = caveat(vals) if caveat else None
    tiny = abs(c1.real) <= float(options.get("degenerate_tol", 1e-9)) * abs(c1)
    crit = "degenerate" if tiny else "subcritical" if l1 > 0 else "supercritical"
    if tiny and not caveat:
        caveat = (f"Re c1 = {c1.real:.3g} is zero to degenerate_tol·|c1| (|c1| = {abs(c1):.3g}): the cubic normal "
                  f"form does not decide the criticality (a Bautin point or a conservative system)")
    side = "undetermined" if tiny else "above" if ratio > 0 else "below"
    return HopfResult(model.name, vary, mu, omega, complex(c1), l1,
                      crit, d, math.nan if tiny else coeff, side,
                      _report_values(model, vals), NORMALISATION_ODE, amp_of,
                      status=f"warning: {caveat}" if caveat else "ok",
                      extra={"q": q, "p": pvec, "equilibrium": dict(zip(names, map(float, x0))),
                             "states": list(names)})


def _fixed_values(model: Model, params, axes) -> dict[str, float]:
    """Parameter values held fixed on a chart: all but the axes and what they determine or are
    determined by (an alias and its physical parameter vary together)."""
    vals = _report_values(model, model.resolve(params))
    linked = set(axes)
    for a in model.aliases.values():
        if a.name in axes or a.determines in axes:
            linked |= {a.name, a.determines}
    return {k: v for k, v in vals.items() if k not in linked}
