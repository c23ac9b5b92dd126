r"""The analysis backend for DDE models (``model.kind == "dde"``), e.g. ``delay-tyre``.

A DDE model provides ``model.extras["linear_dde"](values) -> dict`` with keys ``m2, m1, m0, tau,
kernel, time_scale, alpha`` (optionally ``delays``: list of ``(b, tau_b)``, and ``m3``), meaning

    m3 ψ‴ + m2 ψ″ + m1 ψ′ + m0 ψ = ∫_{−tau}^{0} (Σ_j kernel[j] θ^j) ψ(t+θ) dθ + Σ b ψ(t − tau_b)

in dimensionless time (``time_scale`` = T seconds per unit; ``alpha`` the natural frequency in
rad/s, so a dimensionless frequency ω is ω/T rad/s and ω/α = ω/(α T), which is ω·V for the delay
tyre).  The mathematics (characteristic function, pseudospectral spectrum, Stépán's counting) is in
:mod:`.linear`.

**Units.**  Eigenvalues, ``omega`` of crossings and codim-2 points are *dimensionless* (unit 1/T;
``extra["time_unit"]``); every result also carries ``omega_over_alpha`` and the time scale T so that
physical values are λ/T.

Spectra (:func:`linear_stability`): the rightmost roots, Newton-polished on the exact D and
certified complete by an argument-principle count (:mod:`.roots`).

One Hopf point along one parameter (:func:`locate_hopf`, implemented in :mod:`.locate`): Newton on
D(iω; μ) = 0, returning a :class:`~shimmy_fmu.analysis.results.Crossing` (the entry point; the
normal form at the point is :func:`hopf_normal_form`).

Charts with closed forms (optional model extras)
-------------------------------------------------
A model may declare ``extras["dde_chart"]`` (the delay tyre does:
:data:`shimmy_fmu.equations.delay_tyre.DDE_CHART`, where the derivation is): ``x``, ``y``,
``fixed`` (parameter names), ``coefficients(x, y, fixed)`` (vectorised), ``lobe(j, n)``,
``lobes_for(x_min)``, ``border_lines(x_range, y_range)``, ``damped_E(omega, y, fixed)`` and
``omega_over_alpha(omega, x, y)``.  For a chart in that (x, y) with ``fixed`` constant, after
checking ``coefficients`` against ``extras["linear_dde"]`` at five points of the chart (to 1e-11),
the backend uses the vectorised coefficients on the grid and, for the boundaries, either the
explicit lobes (``fixed`` = 0: each ω gives a point (x(ω), y(ω)) of a lobe) or, ``fixed`` > 0, the
zero contour of ``damped_E`` on a dense (ω, y) grid (exact boundary points, polished by Newton
along ∇E), which only seeds a pseudo-arclength continuation of {(x, y, ω): D(iω; x, y) = 0} (two
real equations, three unknowns; step control on the correction and on the turning of the
tangent; a closed lobe ends when the trace returns to its seed with the same tangent).  Otherwise,
or with ``options["closed_form"] = False``, the generic path below (same counts, same curves,
slower).

General path (any other pair of parameters): the same continuation, seeded where the unstable
count changes between neighbouring points of a ``seed_grid`` × ``seed_grid`` grid (the seed is
Newton-corrected on D(iω) = 0 in (y, ω) at fixed x).  A lobe that fits between two grid lines
can be missed there: refine ``seed_grid``.  Parameter derivatives are central differences of the
declared coefficients; the residual is always the exact D, so every point is as accurate as D.

Unstable-root counts on a chart: ``method="counting"`` (default; Stépán's formula, vectorised) or
``method="spectrum"`` (certified roots at every point, vectorised over the points).

Double-Hopf points: intersections of two boundary curves (or two non-adjacent pieces of one) with
different frequencies, refined by Newton on D(iω1; x, y) = D(iω2; x, y) = 0 (four real unknowns).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Mapping

import numpy as np

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import AnalysisError, ParameterError

from . import linear as dl
from . import roots as dde_roots
# the Hopf-point locator and the problem wrapper (own module, so that dde_hopf can use them too);
# locate_hopf is this backend's public entry point for a single Hopf point
from .locate import TIME_UNIT, _crossing, _freq_factor, _newton_hopf, _Problem, _rightmost, locate_hopf  # noqa: F401
from ..results import BoundaryResult, Codim2Point, Crossing, StabilityChart, StabilityResult




# -- linear stability -----------------------------------------------------------------------------------

def linear_stability(model: Model, params=None, *, inputs=None, options=None) -> StabilityResult:
    """Rightmost characteristic roots of the straight running (ψ ≡ 0), certified complete.

    The roots are Newton-polished on the exact D(λ) and confirmed by an independent count
    (argument principle on a vertical line Re λ = c, :mod:`.roots`): ``status`` is "ok" only
    when the number of roots right of c and the number in the right half-plane counted that way
    equal the numbers in the list; otherwise it says "incomplete: ..." and what is missing.

    Args:
        model: a DDE model with ``extras['linear_dde']``.
        params: parameter overrides by name (physical or aliases).
        inputs: ignored (the linear DDE has no inputs).
        options: ``n_roots`` (10): at least this many rightmost roots (conjugates counted
            separately; a pair is never split, and every found root right of the count line is
            listed); ``N_max`` (256): largest pseudospectral degree of the fallback seeds;
            ``tol`` (Re λ above this counts as unstable in the list, 1e-10).

    Returns:
        StabilityResult with dimensionless ``eigenvalues`` (unit 1/T); ``unstable_count`` is the
        argument-principle count of the right half-plane (the list's when that count fails,
        e.g. with a root on the imaginary axis).  ``extra`` holds ``time_unit``, ``time_scale``,
        ``residuals`` |D(λ)|, ``errors`` |D/D′|, ``omega_over_alpha``, ``eigenvalues_per_second``,
        ``certified``, ``count_line`` c, ``count_right_of_line``, ``unstable_count_formula``
        (the count at c = 0, Stépán's Thm 2.19), ``seeds``.

    Raises:
        ParameterError: bad parameters or options.
    """
    options = dict(options or {})
    try:
        n_roots = int(options.get("n_roots", 10))
    except (TypeError, ValueError):
        raise ParameterError(f"option n_roots = {options.get('n_roots')!r} must be an integer >= 1") from None
    if n_roots < 1:
        raise ParameterError(f"option n_roots = {n_roots} must be an integer >= 1")
    pr = _Problem(model, params)
    dde, raw = pr.dde()
    cs = dde_roots.certified_spectrum(dde, n_roots, N_max=int(options.get("N_max", 256)))
    tol = float(options.get("tol", 1e-10))
    n_list = int(np.sum(cs.roots.real > tol))
    n_un = int(cs.count_unstable) if cs.count_unstable is not None else n_list
    T = float(raw.get("time_scale", 1.0))
    extra = {"time_unit": TIME_UNIT, "time_scale": T, "residuals": cs.residuals, "errors": cs.errors,
             "omega_over_alpha": np.abs(cs.roots.imag) * _freq_factor(raw),
             "eigenvalues_per_second": cs.roots / T, "certified": cs.certified, "count_line": cs.cut,
             "count_right_of_line": cs.count_right_of_cut, "seeds": cs.seeds}
    if cs.count_unstable is not None:
        extra["unstable_count_formula"] = int(cs.count_unstable)
    return StabilityResult(model.name, pr.report(), cs.roots, n_un, n_un == 0, {"psi": 0.0},
                           method=("characteristic roots by Newton on the exact D(lambda) from " + cs.seeds +
                                   " seeds, counted by the argument principle on Re lambda = "
                                   f"{cs.cut:.6g}" + (" and on the imaginary axis" if cs.count_unstable is not None
                                                      else " (a root on the imaginary axis: no count there)")),
                           status=cs.status, extra=extra)


def _linear_stability_adaptive_ps(model: Model, params=None, *, inputs=None, options=None) -> StabilityResult:
    """The previous implementation (adaptive pseudospectral collocation + Newton polish, no
    completeness certificate), kept for the benchmarks' side-by-side comparison only."""
    options = dict(options or {})
    pr = _Problem(model, params)
    dde, raw = pr.dde()
    sp = dl.spectrum(dde, n_roots=int(options.get("n_roots", 10)), N=options.get("N"))
    tol = float(options.get("tol", 1e-10))
    n_un = int(np.sum(sp.roots.real > tol))
    extra = {"time_unit": TIME_UNIT, "time_scale": float(raw.get("time_scale", 1.0)),
             "residuals": sp.residuals, "omega_over_alpha": np.abs(sp.roots.imag) * _freq_factor(raw),
             "N": sp.N, "eigenvalues_per_second": sp.roots / float(raw.get("time_scale", 1.0))}
    status = "ok"
    if not sp.converged:
        status = (f"the pseudospectral roots did not settle up to N = {sp.N}; the rightmost roots may be "
                  f"inaccurate: give options N larger or n_roots smaller")
    if dde.m2 > 0:
        cnt, margin = dl.count_unstable([dde.m2], [dde.m1], [dde.m0], [dde.tau], dde.kernel[None, :],
                                        *_delay_arrays([dde]))
        extra["unstable_count_formula"] = int(cnt[0])
        if int(cnt[0]) != n_un and margin[0] > 1e-8:
            status = (f"the spectrum ({n_un} unstable roots) and Stépán's counting formula ({int(cnt[0])}) "
                      f"disagree; give options N larger")
    return StabilityResult(model.name, pr.report(), sp.roots, n_un, n_un == 0, {"psi": 0.0},
                           method=f"pseudospectral collocation (N = {sp.N}) + Newton polish on the exact D(lambda)",
                           status=status, extra=extra)


def _delay_arrays(ddes):
    nd = max((len(d.delays) for d in ddes), default=0)
    b = np.zeros((len(ddes), nd))
    t = np.zeros((len(ddes), nd))
    for i, d in enumerate(ddes):
        for k, (bb, tt) in enumerate(d.delays):
            b[i, k], t[i, k] = bb, tt
    return b, t


def _stack(ddes):
    J = max(len(d.kernel) for d in ddes)
    K = np.zeros((len(ddes), J))
    for i, d in enumerate(ddes):
        K[i, :len(d.kernel)] = d.kernel
    m2 = np.array([d.m2 for d in ddes])
    m1 = np.array([d.m1 for d in ddes])
    m0 = np.array([d.m0 for d in ddes])
    tau = np.array([d.tau for d in ddes])
    return (m2, m1, m0, tau, K) + _delay_arrays(ddes)


def _counts(ddes, method: str):
    """Unstable counts of a list of LinearDDEs by 'counting' (Stépán's formula; third order, m3 > 0,
    by its piecewise form in :func:`.linear.count_unstable`) or 'spectrum' (certified roots)."""
    if method == "counting" and all(d.m2 > 0 for d in ddes):
        return dl.count_unstable(*_stack(ddes), m3=[d.m3 for d in ddes])[0]
    return np.array([cs.unstable_count for cs in dde_roots.certified_spectra(ddes, 6)])


# -- boundaries along one parameter --------------------------------------------------------------------

def stability_boundaries(model: Model, vary: str, lo: float, hi: float, params=None, *, options=None
                         ) -> BoundaryResult:
    """Every crossing of the imaginary axis as ``vary`` runs over [lo, hi].

    The unstable count (Stépán's formula, or the spectrum for first-order DDEs) on a grid of
    values brackets the crossings: without ``options['n_grid']`` 201 uniform values plus, where the
    lobes are dense, at least 8 values per lobe (:func:`_lobe_grid`: the lobes of a delay model are spaced
    by 2π in the phase ω·τ, e.g. the string tyre's low-speed lobes like the delay 2a/v); with ``n_grid`` a
    uniform grid, and a RuntimeWarning (also in the status) where it is coarser than the lobe spacing; in each bracket the crossing root is
    matched between the spectra at the two ends (one to one, nearest first) and refined by Newton on
    D(iω; μ) = 0 (two real unknowns), or on D(0; μ) = 0 for a real root.  Two crossings inside one grid
    cell whose count changes cancel are missed: refine with ``n_grid``.  Each crossing is reported once
    (:func:`_distinct_crossings`: a crossing on a grid node, found from both cells, or from several
    roots of one end, is one crossing); crossings at the same value with different ω (a double-Hopf
    point) are kept apart.

    Returns:
        BoundaryResult with Crossings (``omega`` dimensionless, extra ``omega_over_alpha``).
    """
    options = dict(options or {})
    pr = _Problem(model, params, (vary,))
    notes = []
    if options.get("n_grid") is None:
        grid = _lobe_grid(pr, vary, lo, hi, 201)
    else:
        n = int(options["n_grid"])
        grid = np.linspace(lo, hi, n)
        coarse = _coarse_cells(pr, vary, grid)
        if coarse:
            msg = (f"stability_boundaries: n_grid = {n} is coarser than the lobe spacing of {model.name} in "
                   f"'{vary}' ({coarse} of {n - 1} cells span more than one lobe, where two crossings "
                   f"can cancel unseen); omit n_grid for the adapted grid, or raise it")
            warnings.warn(msg, RuntimeWarning, stacklevel=3)
            notes.append(msg)
    n = len(grid)
    ddes = [pr.dde({vary: mu})[0] for mu in grid]
    counts = _counts(ddes, options.get("method", "counting"))
    crossings: list[Crossing] = []
    for i in range(n - 1):
        if counts[i] == counts[i + 1]:
            continue
        crossings.extend(_refine_bracket(pr, vary, grid[i], grid[i + 1], ddes[i], ddes[i + 1]))
    crossings = _distinct_crossings(crossings)
    status = "ok" if crossings else (f"no stability crossing of '{vary}' in [{lo:g}, {hi:g}] (unstable count "
                                     f"{int(counts[0])} throughout); widen the range")
    if notes:
        status = "; ".join([status] + notes)
    return BoundaryResult(model.name, vary, (lo, hi), pr.report(), crossings,
                          method=f"Stépán root counting on a grid of {n} values (adapted to the lobe spacing unless "
                                 f"n_grid is given) + Newton on D(i omega; mu) = 0", status=status)


#: grid points per 2π of the phase ω·τ (:func:`_phase`): a lobe (two crossings) spans about 2π, so a
#: cell spans at most a quarter of a lobe
_POINTS_PER_LOBE = 8


def _phase(d: dl.LinearDDE) -> float:
    """An upper estimate of the phase ω·τ_max [rad] of the oscillation a DDE's roots can cross the axis with:
    ω² ≈ (|m0| + Σ|kernel_j| τ^(j+1) + Σ|b|) / m2 (every restoring term at once; an overestimate is safe:
    it only adds grid points), τ_max the longest delay.  The lobes of a delay model are where ω·τ_max passes
    multiples of 2π, so their spacing in a parameter is about 2π / |d(ω τ_max)/dμ|."""
    tau = max([d.tau] + [t for _, t in d.delays])
    stiff = abs(d.m0) + sum(abs(k) * d.tau ** (j + 1) for j, k in enumerate(d.kernel)) + sum(abs(b) for b, _ in d.delays)
    if d.m2 > 0:
        w = math.sqrt(stiff / d.m2)
    elif d.m1 > 0:
        w = stiff / d.m1
    else:
        w = 0.0
    return w * tau


def _lobe_grid(pr: "_Problem", vary: str, lo: float, hi: float, n0: int, cap: int = 20001) -> np.ndarray:
    """The uniform grid of n0 values plus, in every cell of a 4·n0 probe where the phase (:func:`_phase`)
    changes by Δ, ceil(Δ·_POINTS_PER_LOBE/2π) values: at least _POINTS_PER_LOBE per lobe wherever the lobes
    are (e.g. the string tyre's low-speed lobes, spaced like the delay 2a/v), at most ``cap`` in all."""
    probe = np.linspace(lo, hi, 4 * (n0 - 1) + 1)
    ph = np.array([_phase(pr.dde({vary: mu})[0]) for mu in probe])
    extra = [np.linspace(lo, hi, n0)]
    need = np.ceil(np.abs(np.diff(ph)) * _POINTS_PER_LOBE / (2 * math.pi)).astype(int)
    total = int(need.sum())
    if total + n0 > cap:
        need = np.ceil(need * (cap - n0) / max(total, 1)).astype(int)
    for i in np.nonzero(need > 1)[0]:
        extra.append(np.linspace(probe[i], probe[i + 1], need[i] + 1))
    return np.unique(np.concatenate(extra))


def _coarse_cells(pr: "_Problem", vary: str, grid: np.ndarray) -> int:
    """Cells of ``grid`` over which the phase changes by more than 2π: wider than a lobe (its unstable and
    stable parts together), so such a cell can hold both crossings of a lobe unseen."""
    ph = np.array([_phase(pr.dde({vary: mu})[0]) for mu in grid])
    return int(np.sum(np.abs(np.diff(ph)) > 2 * math.pi))


def _refine_bracket(pr: _Problem, name: str, a: float, b: float, da: dl.LinearDDE, db: dl.LinearDDE,
                    depth: int = 0) -> list[Crossing]:
    sa = _rightmost(da, 8).roots
    sb = _rightmost(db, 8).roots
    out = []
    # match the roots of the two ends one to one, nearest pairs first: where one end has fewer roots
    # (e.g. the delay tyre at L = 1, D = V²λ² + 1, two roots only) several roots of the other end
    # would otherwise all take the same partner and report the same crossing again and again
    ua = [z for z in sa if z.imag >= -1e-12]
    ub = [z for z in sb if z.imag >= -1e-12]
    pairs = sorted(((abs(z - w), i, j) for i, z in enumerate(ua) for j, w in enumerate(ub)), key=lambda t: t[0])
    used_a, used_b, matched = set(), set(), []
    for _, i, j in pairs:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            matched.append((ua[i], ub[j]))
    for z, zb in matched:
        # a crossing: unstable (Re > 0) at one end only; a root exactly on the axis at an end counts as
        # not unstable, as in the counts that bracketed the cell
        if (z.real > 0) == (zb.real > 0):
            continue
        t = z.real / (z.real - zb.real)
        mu0 = a + t * (b - a)
        w0 = z.imag + t * (zb.imag - z.imag)
        if abs(w0) < 1e-8 and abs(z.imag) < 1e-10:
            mu = _newton_real(pr, name, mu0)
            if mu is not None and a - 1e-9 <= mu <= b + 1e-9:
                out.append(_crossing(pr, name, mu, 0.0))
            continue
        try:
            w, mu = _newton_hopf(pr, name, mu0, w0)
        except AnalysisError:
            w, mu = None, None
        if w is not None and a - 1e-9 * max(1, abs(a)) <= mu <= b + 1e-9 * max(1, abs(b)):
            out.append(_crossing(pr, name, mu, abs(w)))
    if not out and depth < 3:
        # the root moved too far between the ends to be matched: subdivide
        mids = np.linspace(a, b, 5)
        dd = [pr.dde({name: m})[0] for m in mids]
        cs = _counts(dd, "counting")
        for k in range(4):
            if cs[k] != cs[k + 1]:
                out.extend(_refine_bracket(pr, name, mids[k], mids[k + 1], dd[k], dd[k + 1], depth + 1))
    return out


def _distinct_crossings(crossings: list[Crossing], rtol: float = 1e-9) -> list[Crossing]:
    """The crossings sorted by value, each once: two are the same crossing when their values and their
    frequencies agree to ``rtol`` relative (scale max(1, |·|)).  Newton converges each to ~1e-13, so
    copies agree to rounding, while distinct crossings differ by far more than 1e-9; crossings at one
    value with different ω (a double-Hopf point on the line) stay separate."""
    out: list[Crossing] = []
    for c in sorted(crossings, key=lambda c: (c.value, c.omega)):
        if any(abs(c.value - o.value) <= rtol * max(1.0, abs(o.value)) and
               abs(c.omega - o.omega) <= rtol * max(1.0, abs(o.omega)) for o in out):
            continue
        out.append(c)
    return out


def _newton_real(pr: _Problem, name: str, mu0: float):
    mu = mu0
    for _ in range(40):
        over = {name: mu}
        f = pr.D(0.0, over).real
        d = pr.dD_dpar(0.0, over, name).real
        if d == 0:
            return None
        step = -f / d
        mu += step
        if abs(step) <= 1e-13 * max(1, abs(mu)):
            return mu
    return None


# -- charts -----------------------------------------------------------------------------------------------

def _axis(ax) -> tuple[str, float, float, int]:
    return str(ax[0]), float(ax[1]), float(ax[2]), int(ax[3]) if len(ax) > 3 else 2


class _ClosedForm:
    """A model's optional ``extras["dde_chart"]`` closed forms for a chart in its (x, y) with the
    ``fixed`` parameter constant (value ``kap``); ``swap`` when the chart's x is the model's y."""

    def __init__(self, ext: Mapping[str, Any], kap: float, xname: str):
        self.ext, self.kap = ext, float(kap)
        self.swap = xname != ext["x"]

    def coefficients(self, a, b):
        """Coefficient arrays at the model's (x, y) = (a, b)."""
        return self.ext["coefficients"](a, b, self.kap)


def _chart_extras(model_name: str = "delay-tyre") -> Mapping[str, Any]:
    from shimmy_fmu.equations import get_model

    return get_model(model_name).extras["dde_chart"]


def _tyre_closed_form(V, L, kappa):
    """Coefficients of the delay tyre's D in (V, L, κ), vectorised (the model's
    ``extras["dde_chart"]["coefficients"]``; kept for the benchmarks and tests)."""
    return _chart_extras()["coefficients"](V, L, kappa)


def _tyre_structure(pr: _Problem, xname: str, yname: str, xs, ys) -> _ClosedForm | None:
    """If the model declares ``extras["dde_chart"]``, the chart is in its (x, y), its ``fixed``
    parameter is constant over the chart and the closed-form coefficients equal
    ``extras["linear_dde"]`` at five sample points (to 1e-11), the closed forms; else None."""
    ext = pr.model.extras.get("dde_chart")
    if ext is None or {xname, yname} != {ext["x"], ext["y"]}:
        return None
    pts = [(xs[0], ys[0]), (xs[-1], ys[-1]), (xs[0], ys[-1]), (xs[-1], ys[0]),
           (xs[len(xs) // 2], ys[len(ys) // 3])]
    kap = None
    for xv, yv in pts:
        over = {xname: xv, yname: yv}
        vals = pr.values(over)
        al = {**vals, **pr.model.alias_values(vals)}
        raw = pr._fn(vals)
        if kap is None:
            kap = al[ext["fixed"]]
        if abs(al[ext["fixed"]] - kap) > 1e-12 * max(1, abs(kap)):
            return None
        m2, m1, m0, tau, K = ext["coefficients"](al[ext["x"]], al[ext["y"]], kap)
        got = np.r_[raw["m2"], raw["m1"], raw["m0"], raw["tau"], np.asarray(raw["kernel"], float)]
        ref = np.r_[m2, m1, m0, tau, K]
        if raw.get("delays") or got.shape != ref.shape or not np.allclose(got, ref, rtol=1e-11, atol=1e-13):
            return None
    return _ClosedForm(ext, kap, xname)


def stability_chart(model: Model, x, y, params=None, *, method=None, options=None) -> StabilityChart:
    """Unstable-root counts on a grid, with the boundary curves (D-subdivision).

    Args:
        model: a DDE model.
        x, y: ``(name, lo, hi, n)``; names physical or aliases (``("V", 0.02, 1, 400)``).
        params: the other parameters.
        method: ``"counting"`` (Stépán's formula, default) or ``"spectrum"`` (pseudospectral roots).
        options: ``curves`` (True): compute boundary curves; ``n_omega`` samples per lobe (4000)
            for the explicit (V, L) D-subdivision; ``n_L`` (600), ``d_omega`` (0.025) for the
            damped (ω, L) scan; ``curve_method="trace"`` forces the general tracer, whose
            ``seed_grid`` (60) sets the seed grid; ``criticality`` (0): if n > 0, the Hopf normal
            form at n points per curve gives each curve a ``criticality`` list (~1 ms/point);
            ``closed_form`` (True): use the model's ``extras["dde_chart"]`` when it applies.

    Returns:
        StabilityChart: ``unstable_count[i, j]`` at ``y_values[i]``, ``x_values[j]``; ``curves`` a
        list of dicts ``x, y, omega, omega_over_alpha, kind, lobe``; ``extra['curve_method']``.

    Raises:
        ParameterError: unknown method or parameter.
    """
    options = dict(options or {})
    method = method or "counting"
    if method not in ("counting", "spectrum"):
        raise ParameterError(f"chart method '{method}' is not known for DDE models; use 'counting' or 'spectrum'")
    xn, xlo, xhi, nx = _axis(x)
    yn, ylo, yhi, ny = _axis(y)
    pr = _Problem(model, params, (xn, yn))
    xs = np.linspace(xlo, xhi, nx)
    ys = np.linspace(ylo, yhi, ny)
    cf = _tyre_structure(pr, xn, yn, xs, ys) if options.get("closed_form", True) else None
    counts, margin = _grid_counts(pr, xn, yn, xs, ys, method, cf)
    curves: list[dict] = []
    curve_method = "none"
    if options.get("curves", True):
        force_trace = options.get("curve_method") == "trace"
        if cf is not None and cf.kap == 0.0 and not force_trace:
            curves = _tyre_curves(xn, yn, (xlo, xhi), (ylo, yhi), int(options.get("n_omega", 4000)), cf)
            curve_method = "explicit D-subdivision: L(omega) from Im D = 0, V(omega) from Re D = 0"
        elif cf is not None and not force_trace:
            curves = _tyre_damped_curves(xn, yn, (xlo, xhi), (ylo, yhi), cf, options)
            curve_method = ("D-subdivision with damping: V = k Im F/(kappa omega) from Im D = 0, zero contour "
                            "of Re D in a dense (omega, L) scan, Newton-polished in L")
        else:
            curves = _trace_curves(pr, xn, yn, (xlo, xhi), (ylo, yhi), options)
            curve_method = "pseudo-arclength continuation of D(i omega; x, y) = 0 from grid seeds"
    n_crit = int(options.get("criticality", 0))
    if n_crit > 0 and curves:
        _add_criticality(model, params, xn, yn, curves, n_crit)
    fixed = pr.report({xn: xs[0], yn: ys[0]})
    for nm in (xn, yn):
        fixed.pop(nm, None)
        if nm in model.aliases:                 # the physical parameter it sets varies too
            fixed.pop(model.aliases[nm].determines, None)
    return StabilityChart(model.name, xn, xs, yn, ys, counts, fixed,
                          method=("Stépán's root-counting formula (Thm 2.19), vectorised" if method == "counting"
                                  else "certified characteristic roots (Newton + argument principle) at every "
                                       "grid point, vectorised"),
                          curves=curves,
                          extra={"curve_method": curve_method, "time_unit": TIME_UNIT,
                                 "coefficients": "closed form (extras['dde_chart']), verified against the model" if cf is not None
                                 else "model.extras['linear_dde'] at every grid point",
                                 "near_boundary": int(np.sum(margin < 1e-9))})


def _add_criticality(model, params, xn, yn, curves, n):
    """``curve["criticality"]``: the sign of the first Lyapunov coefficient at ``n`` points per curve,
    assigned to every vertex from the nearest evaluated one ("unknown" where it failed).

    The curve points are already Newton-refined Hopf points (x, y, ω), so l1 is evaluated there
    directly by the structure-exploiting formula of the Hopf branch
    (:class:`shimmy_fmu.analysis.branch.LyapunovEvaluator`, derivative tensors built once per chart;
    the same normalisation and numbers as :func:`.hopf.first_lyapunov` to rounding, ~30× faster)
    when the model declares ``extras["nonlinear_dde_parametric"]``; a point it refuses (iω not a
    root to its tolerance) and models without that extra take the full normal form
    (:func:`.hopf.criticality_along`: relocate the point, then l1; for the string tyre, whose memory
    is exact and has no cubic truncation, :func:`.string_hopf.criticality_at`)."""
    from . import hopf as dde_hopf

    par = model.extras.get("nonlinear_dde_parametric")
    lyap = None
    if par is not None:
        from ..branch import LyapunovEvaluator
        par = par()
        lyap = LyapunovEvaluator(par)
    tol = 1e-9          # "degenerate" when |Re c1| <= tol |c1|, as hopf_normal_form decides
    exact = "nonlinear_dde" not in model.extras and "memory_torque_exact" in model.extras

    def one(pt):
        if lyap is not None:
            try:
                vals = model.resolve({**dict(params or {}), xn: pt[xn], yn: pt[yn]})
                c1 = complex(lyap(float(pt["omega"]), par["groups"](vals))["c1"])
                return "degenerate" if abs(c1.real) <= tol * abs(c1) else \
                    "subcritical" if c1.real > 0 else "supercritical"
            except (AnalysisError, ParameterError):
                pass
        point = {xn: pt[xn], yn: pt[yn], "omega_over_alpha": pt["omega_over_alpha"]}
        try:
            if exact:                  # string-tyre: the exact-memory normal form
                from . import string_hopf
                return string_hopf.criticality_at(model, [point], params)[0]
            return dde_hopf.criticality_along(model, [point], params)[0]
        except (AnalysisError, ParameterError):
            return "unknown"

    for c in curves:
        m = len(c["x"])
        idx = np.unique(np.linspace(0, m - 1, min(n, m)).round().astype(int))
        crit = [one({xn: c["x"][i], yn: c["y"][i], "omega": c["omega"][i],
                     "omega_over_alpha": c["omega_over_alpha"][i]}) for i in idx]
        nearest = np.abs(np.arange(m)[:, None] - idx[None, :]).argmin(axis=1)
        c["criticality"] = [crit[k] for k in nearest]


def hopf_normal_form(model: Model, vary: str, near: float, params=None, *, options=None):
    """The DDE Hopf normal form: delegates to :func:`shimmy_fmu.analysis.dde.hopf.hopf_normal_form`
    (so that :func:`shimmy_fmu.analysis.hopf_normal_form` dispatches for ``kind == "dde"``)."""
    from . import hopf as dde_hopf

    if "nonlinear_dde" not in model.extras and "memory_torque_exact" in model.extras:
        # string-tyre: the normal form from the exact memory (numerical third derivative), in seconds
        from . import string_hopf
        return string_hopf.hopf_normal_form(model, vary, near, params, options=options)
    r = dde_hopf.hopf_normal_form(model, vary, near, params, options=options)
    # Report in this backend's time unit (per unit T, like every eigenvalue and crossing here);
    # l1 = Re c1 / omega and the amplitude law do not depend on the time unit.
    dim = r.extra.get("dimensionless", {})
    r.extra["per_second"] = {"omega": r.omega, "c1": r.c1, "dlambda": r.dlambda}
    r.extra["time_unit"] = TIME_UNIT
    r.omega, r.c1, r.dlambda = float(dim["omega"]), complex(dim["c1"]), complex(dim["dlambda"])
    r.normalisation = r.normalisation.replace("in the model's time (s)", "per unit of the dimensionless time t/T")
    return r


def _grid_coeffs(pr: _Problem, xn, yn, xs, ys, cf):
    """Stacked coefficient arrays over the grid (row-major, y outer)."""
    X, Y = np.meshgrid(xs, ys)
    if cf is not None:
        a, b = (Y, X) if cf.swap else (X, Y)
        m2, m1, m0, tau, K = cf.coefficients(a.ravel(), b.ravel())
        P = len(m2)
        return m2, m1, m0, tau, K, np.zeros((P, 0)), np.zeros((P, 0))
    ddes = [pr.dde({xn: xv, yn: yv})[0] for xv, yv in zip(X.ravel(), Y.ravel())]
    if any(d.m3 != 0 for d in ddes):
        return ddes                      # third order: counted with m3 (_grid_counts)
    return _stack(ddes)


def _grid_counts(pr, xn, yn, xs, ys, method, cf):
    co = _grid_coeffs(pr, xn, yn, xs, ys, cf)
    shape = (len(ys), len(xs))
    if isinstance(co, list) and method == "counting" and all(d.m2 > 0 for d in co):
        # third order (m3 > 0): the piecewise form of Stépán's count (linear.count_unstable)
        c, m = dl.count_unstable(*_stack(co), m3=[d.m3 for d in co])
        return c.reshape(shape), m.reshape(shape)
    if isinstance(co, list):
        res = dde_roots.certified_spectra(co, 6)
        c = np.array([r.unstable_count for r in res], dtype=int)
        m = np.array([abs(float(r.roots[0].real)) if (r.certified and len(r.roots)) else 0.0 for r in res])
        return c.reshape(shape), m.reshape(shape)
    if method == "counting":
        if np.any(co[0] <= 0):
            raise AnalysisError("root counting needs a second-order DDE (m2 > 0) everywhere on the chart; "
                                "use method='spectrum'")
        c, m = dl.count_unstable(*co)
        return c.reshape(shape), m.reshape(shape)
    m2, m1, m0, tau, K, db, dt = co
    ddes = [dl.LinearDDE(m2[i], m1[i], m0[i], tau[i], K[i], tuple((b, t) for b, t in zip(db[i], dt[i]) if b))
            for i in range(len(m2))]
    res = dde_roots.certified_spectra(ddes, 6)
    c = np.array([r.unstable_count for r in res], dtype=int)
    # margin: distance of the rightmost root from the axis (0 where a count was not certified)
    m = np.array([abs(float(r.roots[0].real)) if (r.certified and len(r.roots)) else 0.0 for r in res])
    return c.reshape(shape), m.reshape(shape)


def tyre_lobe(j: int, n: int = 4000):
    """Lobe j >= 1 of the delay tyre's κ = 0 D-subdivision: arrays (omega, L, V²) for ω in
    (2π(j−1), 2πj); points with V² <= 0 are not on the boundary (the model's
    ``extras["dde_chart"]["lobe"]``, :func:`shimmy_fmu.equations.delay_tyre.chart_lobe`)."""
    return _chart_extras()["lobe"](j, n)


def _tyre_curves(xn, yn, xr, yr, n, cf: _ClosedForm):
    """κ = 0 (``fixed`` = 0): the explicit D-subdivision lobes and border lines of the closed forms."""
    ext = cf.ext
    Vr, Lr = (yr, xr) if cf.swap else (xr, yr)
    curves = []

    def emit(V, L, w, kind, lobe):
        cx, cy = (L, V) if cf.swap else (V, L)
        curves.append({"x": list(map(float, cx)), "y": list(map(float, cy)), "omega": list(map(float, w)),
                       "omega_over_alpha": list(map(float, ext["omega_over_alpha"](w, V, L))), "kind": kind,
                       "lobe": lobe})

    for V, L, w in ext["border_lines"](Vr, Lr):
        emit(V, L, w, "hopf", 0)
    for j in ext["lobes_for"](Vr[0]):
        w, L, V2 = ext["lobe"](j, n)
        V = np.sqrt(np.where(V2 > 0, V2, np.nan))
        inside = (V2 > 0) & (V >= Vr[0]) & (V <= Vr[1]) & (L >= Lr[0]) & (L <= Lr[1])
        # contiguous runs inside the window
        idx = np.nonzero(inside)[0]
        if not len(idx):
            continue
        breaks = np.nonzero(np.diff(idx) > 1)[0]
        for seg in np.split(idx, breaks + 1):
            if len(seg) >= 2:
                emit(V[seg], L[seg], w[seg], "hopf", j)
    return curves


def _tyre_E(w, L, cf: _ClosedForm):
    """Re D(iω) after eliminating the x parameter with Im D = 0 (``fixed`` > 0), and that x:
    the model's ``extras["dde_chart"]["damped_E"]``; returns (E, V)."""
    return cf.ext["damped_E"](w, L, cf.kap)


def _polish_E(w, L, cf: _ClosedForm):
    """Newton along the gradient of E(ω, L) (also where the contour turns in L or in ω)."""
    for _ in range(6):
        hL = 1e-7 * np.maximum(1, np.abs(L))
        hw = 1e-7 * np.maximum(1, np.abs(w))
        e0, _ = _tyre_E(w, L, cf)
        gL = (_tyre_E(w, L + hL, cf)[0] - _tyre_E(w, L - hL, cf)[0]) / (2 * hL)
        gw = (_tyre_E(w + hw, L, cf)[0] - _tyre_E(w - hw, L, cf)[0]) / (2 * hw)
        g2 = gL * gL + gw * gw
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.nan_to_num(np.where(g2 > 0, e0 / g2, 0.0))
        L = L - np.clip(f * gL, -0.05, 0.05)
        w = w - np.clip(f * gw, -0.05, 0.05)
    return w, L


def _tyre_damped_curves(xn, yn, xr, yr, cf, options):
    """κ > 0: Im D = κVω − k Im F = 0 gives V = k Im F/(κω) explicitly; the boundary is the zero
    contour of E(ω, L) = Re D(iω; V(ω, L), L) on a dense (ω, L) grid, polished by Newton in L."""
    import contourpy

    Vr, Lr = (yr, xr) if cf.swap else (xr, yr)
    nL = int(options.get("n_L", 600))
    dw = float(options.get("d_omega", 0.025))
    Lg = np.linspace(Lr[0], Lr[1], nL)
    # every boundary frequency is below the root-modulus bound at the smallest V
    m2, m1, m0, tau, K = cf.coefficients(np.full_like(Lg, Vr[0]), Lg)
    B0, _, _ = dl._kernel_bounds(K, tau, np.zeros(len(Lg)))
    C = np.abs(m0) + B0
    wmax = float(np.max((np.abs(m1) + np.sqrt(m1 ** 2 + 4 * m2 * C)) / (2 * m2)))
    wg = np.arange(dw, wmax + 2 * dw, dw)
    W, LL = np.meshgrid(wg, Lg)
    E, V = _tyre_E(W, LL, cf)
    gen = contourpy.contour_generator(x=wg, y=Lg, z=E)
    seeds = []
    span = np.array([Vr[1] - Vr[0], Lr[1] - Lr[0]])
    for line in gen.lines(0.0):
        if len(line) < 2:
            continue
        w, L = _polish_E(line[:, 0].copy(), line[:, 1].copy(), cf)
        # V = k Im F/(κω) can be very sensitive to (ω, L) at small κ: insert (ω, L) midpoints,
        # polished, until consecutive points are close in the (V, L) window as well
        for _ in range(8):
            Vv = _tyre_E(w, L, cf)[1]
            inwin = (Vv >= Vr[0] - span[0]) & (Vv <= Vr[1] + span[0])
            gap = np.hypot(np.diff(Vv) / span[0], np.diff(L) / span[1])
            need = (gap > 0.004) & (inwin[:-1] | inwin[1:])
            if not np.any(need):
                break
            k = np.nonzero(need)[0]
            wm, Lm = _polish_E(0.5 * (w[k] + w[k + 1]), 0.5 * (L[k] + L[k + 1]), cf)
            w = np.insert(w, k + 1, wm)
            L = np.insert(L, k + 1, Lm)
        E1, Vv = _tyre_E(w, L, cf)
        E1 = E1 / (1 + np.abs(Vv * w) ** 2)
        ok = (np.abs(E1) < 1e-9) & (Vv >= Vr[0]) & (Vv <= Vr[1]) & (L >= Lr[0]) & (L <= Lr[1])
        seeds.append(np.c_[Vv[ok], L[ok], w[ok]])
    seeds = np.vstack(seeds) if seeds else np.zeros((0, 3))
    # the contour points are exact boundary points but may be sparse where V is sensitive; trace
    # each boundary through them by pseudo-arclength continuation in (V, L, ω)
    swap = cf.swap
    ev = _TyreEval(xn, yn, cf)
    xr_, yr_ = (Lr, Vr) if swap else (Vr, Lr)
    used = np.zeros(len(seeds), dtype=bool)
    order = np.argsort(-seeds[:, 2]) if len(seeds) else []
    curves = []
    for i in order:
        if used[i]:
            continue
        Vs, Ls, ws = seeds[i]
        z0 = np.array([Ls, Vs, ws]) if swap else np.array([Vs, Ls, ws])
        pts = _trace_one(ev, z0, xr_, yr_, 1e-3, int(options.get("max_steps", 3000)))
        V_, L_ = (pts[:, 1], pts[:, 0]) if swap else (pts[:, 0], pts[:, 1])
        near = _near_polyline(seeds[:, :2], seeds[:, 2], np.c_[V_, L_], pts[:, 2], span)
        used |= near
        used[i] = True
        inside = (V_ >= Vr[0]) & (V_ <= Vr[1]) & (L_ >= Lr[0]) & (L_ <= Lr[1])
        idx = np.nonzero(inside)[0]
        for seg in np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1) if len(idx) else []:
            if len(seg) < 2:
                continue
            curves.append({"x": pts[seg, 0].tolist(), "y": pts[seg, 1].tolist(), "omega": pts[seg, 2].tolist(),
                           "omega_over_alpha": cf.ext["omega_over_alpha"](pts[seg, 2], V_[seg], L_[seg]).tolist(),
                           "kind": "hopf",
                           "lobe": len(curves) + 1})
    return curves


def _near_polyline(P, wP, Q, wQ, span, tol=0.01):
    """Which points P (with frequencies wP) lie within tol (window-scaled) of polyline Q."""
    if not len(P) or not len(Q):
        return np.zeros(len(P), dtype=bool)
    # densify the polyline (its steps are up to 0.03 of the window)
    f = np.linspace(0, 1, 8, endpoint=False)
    Q = np.vstack([(Q[:-1, None, :] + f[None, :, None] * np.diff(Q, axis=0)[:, None, :]).reshape(-1, 2), Q[-1:]])
    wQ = np.r_[(wQ[:-1, None] + f[None, :] * np.diff(wQ)[:, None]).ravel(), wQ[-1:]]
    Ps = P / span
    Qs = Q / span
    out = np.zeros(len(P), dtype=bool)
    for s0 in range(0, len(Qs), 200):
        d = np.hypot(Ps[:, None, 0] - Qs[None, s0:s0 + 200, 0], Ps[:, None, 1] - Qs[None, s0:s0 + 200, 1])
        dw = np.abs(wP[:, None] - wQ[None, s0:s0 + 200]) / np.maximum(1, np.abs(wP[:, None]))
        out |= np.any((d < tol) & (dw < 0.03), axis=1)
    return out


# -- general boundary tracing -----------------------------------------------------------------------------

class _PrEval:
    """D(iω; x, y) and its derivatives through the model's declared coefficients."""

    def __init__(self, pr: _Problem, xn: str, yn: str):
        self.pr, self.xn, self.yn = pr, xn, yn

    def F(self, z):
        d = self.pr.D(1j * z[2], {self.xn: z[0], self.yn: z[1]})
        return np.array([d.real, d.imag])

    def J(self, z):
        over = {self.xn: z[0], self.yn: z[1]}
        dde, _ = self.pr.dde(over)
        lam = 1j * z[2]
        dx = self.pr.dD_dpar(lam, over, self.xn)
        dy = self.pr.dD_dpar(lam, over, self.yn)
        dw = 1j * complex(dde.dD(lam))
        return np.array([[dx.real, dy.real, dw.real], [dx.imag, dy.imag, dw.imag]])


class _TyreEval:
    """The same from a model's closed-form coefficients (``extras["dde_chart"]``, verified against
    the model)."""

    def __init__(self, xn: str, yn: str, cf: _ClosedForm):
        self.swap = cf.swap
        self.cf = cf

    def _dde(self, x, y):
        a, b = (y, x) if self.swap else (x, y)
        m2, m1, m0, tau, K = self.cf.coefficients(a, b)
        return dl.LinearDDE(float(m2), float(m1), float(m0), float(tau), K)

    def F(self, z):
        d = complex(self._dde(z[0], z[1]).D(1j * z[2]))
        return np.array([d.real, d.imag])

    def J(self, z):
        lam = 1j * z[2]
        hx = 1e-7 * max(abs(z[0]), 1e-3)
        hy = 1e-7 * max(abs(z[1]), 1e-3)
        dx = (complex(self._dde(z[0] + hx, z[1]).D(lam)) - complex(self._dde(z[0] - hx, z[1]).D(lam))) / (2 * hx)
        dy = (complex(self._dde(z[0], z[1] + hy).D(lam)) - complex(self._dde(z[0], z[1] - hy).D(lam))) / (2 * hy)
        dw = 1j * complex(self._dde(z[0], z[1]).dD(lam))
        return np.array([[dx.real, dy.real, dw.real], [dx.imag, dy.imag, dw.imag]])


def _correct(ev, z, t=None, z0=None, fix=None, tol=1e-12, maxit=20):
    """Newton on D(iω; x, y) = 0 with either an arclength row t·(z − z0) = 0 or a fixed coordinate."""
    z = np.array(z, dtype=float)
    for _ in range(maxit):
        try:
            F = ev.F(z)
            J = ev.J(z)
        except ParameterError:
            return None
        if fix is not None:
            row = np.zeros(3)
            row[fix] = 1.0
            g = 0.0
        else:
            row, g = t, float(t @ (z - z0))
        A = np.vstack([J, row])
        try:
            dz = np.linalg.solve(A, -np.r_[F, g])
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        if np.max(np.abs(dz) / np.maximum(1, np.abs(z))) < tol:
            return z
    return None


def _tangent(J, prev=None):
    _, _, Vt = np.linalg.svd(J)
    t = Vt[-1]
    if prev is not None and t @ prev < 0:
        t = -t
    return t


def _trace_one(ev, z0, xr, yr, h0, max_steps):
    """Trace the boundary through z0 both ways until it leaves the window; returns (n, 3) points."""
    scale = np.array([xr[1] - xr[0], yr[1] - yr[0], max(1.0, abs(z0[2]))])
    out = []
    closed = False
    h_max = 0.03
    for sgn in (1, -1):
        z = z0.copy()
        t = _tangent(ev.J(z) * scale[None, :]) * sgn
        t0 = t.copy()
        pts = []
        h = h0
        for _ in range(max_steps):
            zp = z + h * t * scale
            zn = _correct(ev, zp, t=t / scale, z0=zp)
            if zn is None or np.linalg.norm((zn - zp) / scale) > 0.5 * h or zn[2] <= 0:
                h *= 0.5
                if h < 1e-7:
                    break
                continue
            tn = _tangent(ev.J(zn) * scale[None, :], t)
            if tn @ t < 0.98 and h > 1e-6:
                h *= 0.5        # turning too fast for this step
                continue
            z, t = zn, tn
            pts.append(z.copy())
            h = min(h * 1.5, h_max)
            if not (xr[0] <= z[0] <= xr[1] and yr[0] <= z[1] <= yr[1]):
                break
            if len(pts) > 5 and np.linalg.norm((z - z0) / scale) < 1.5 * h and t @ t0 > 0.5:
                closed = True       # back at the seed: a closed lobe
                break
        out.append(pts)
        if closed:
            return np.array([z0] + pts + [z0])
    pts = out[1][::-1] + [z0] + out[0]
    return np.array(pts)


def _trace_curves(pr, xn, yn, xr, yr, options):
    """Boundary curves by continuation from seeds where the count changes on a coarse grid."""
    ng = int(options.get("seed_grid", 60))
    xs = np.linspace(xr[0], xr[1], ng)
    ys = np.linspace(yr[0], yr[1], ng)
    cf = _tyre_structure(pr, xn, yn, xs, ys) if options.get("closed_form", True) else None
    c, _ = _grid_counts(pr, xn, yn, xs, ys, "counting", cf)
    covered = np.zeros((ng - 1, ng), dtype=bool)
    curves = []
    max_steps = int(options.get("max_steps", 4000))
    for j in range(ng):
        for i in range(ng - 1):
            if c[i, j] == c[i + 1, j] or covered[i, j]:
                continue
            da, _ = pr.dde({xn: xs[j], yn: ys[i]})
            db, _ = pr.dde({xn: xs[j], yn: ys[i + 1]})
            seeds = _bracket_seeds(pr, xn, yn, xs[j], ys[i], ys[i + 1], da, db)
            for z0 in seeds:
                pts = _trace_one(_PrEval(pr, xn, yn), z0, xr, yr, 0.01, max_steps)
                # mark covered grid edges
                for p in pts:
                    jj = int(round((p[0] - xr[0]) / (xr[1] - xr[0]) * (ng - 1)))
                    ii = int(math.floor((p[1] - yr[0]) / (yr[1] - yr[0]) * (ng - 1)))
                    if 0 <= jj < ng and 0 <= ii < ng - 1:
                        covered[ii, jj] = True
                covered[i, j] = True
                inside = (pts[:, 0] >= xr[0]) & (pts[:, 0] <= xr[1]) & (pts[:, 1] >= yr[0]) & (pts[:, 1] <= yr[1])
                pts = pts[inside]
                if len(pts) < 2:
                    continue
                ff = np.array([_freq_factor(pr.raw({xn: p[0], yn: p[1]})) for p in pts[:: max(1, len(pts) // 50)]])
                ffi = np.interp(np.arange(len(pts)), np.arange(len(pts))[:: max(1, len(pts) // 50)], ff)
                curves.append({"x": pts[:, 0].tolist(), "y": pts[:, 1].tolist(), "omega": pts[:, 2].tolist(),
                               "omega_over_alpha": (pts[:, 2] * ffi).tolist(), "kind": "hopf",
                               "lobe": len(curves) + 1})
    return curves


def _bracket_seeds(pr, xn, yn, xv, ya, yb, da, db):
    sa = _rightmost(da, 8).roots
    sb = _rightmost(db, 8).roots
    seeds = []
    for z in sa:
        if z.imag <= 1e-9:
            continue
        zb = sb[np.argmin(np.abs(sb - z))]
        if np.sign(z.real) == np.sign(zb.real):
            continue
        t = z.real / (z.real - zb.real)
        z0 = np.array([xv, ya + t * (yb - ya), z.imag + t * (zb.imag - z.imag)])
        zc = _correct(_PrEval(pr, xn, yn), z0, fix=0)
        if zc is not None and zc[2] > 0:
            seeds.append(zc)
    return seeds


# -- double-Hopf points ---------------------------------------------------------------------------------

def _seg_intersections(P: np.ndarray, Q: np.ndarray):
    """Intersections of polylines P (n,2), Q (m,2): list of (i, j, s, t)."""
    a = P[:-1][:, None, :]
    b = P[1:][:, None, :]
    c = Q[:-1][None, :, :]
    d = Q[1:][None, :, :]
    r = b - a
    s = d - c
    den = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = c - a
    with np.errstate(all="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / den
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / den
    i, j = np.nonzero((t >= 0) & (t < 1) & (u >= 0) & (u < 1))
    return [(int(ii), int(jj), float(t[ii, jj]), float(u[ii, jj])) for ii, jj in zip(i, j)]


def _newton_dh(pr, xn, yn, z, tol=1e-13, maxit=30):
    """Newton on D(iω1; x, y) = D(iω2; x, y) = 0, z = (x, y, ω1, ω2)."""
    z = np.array(z, dtype=float)
    for _ in range(maxit):
        over = {xn: z[0], yn: z[1]}
        dde, _ = pr.dde(over)
        rows, F = [], []
        for w in (z[2], z[3]):
            lam = 1j * w
            d = complex(dde.D(lam))
            dx = pr.dD_dpar(lam, over, xn)
            dy = pr.dD_dpar(lam, over, yn)
            dw = 1j * complex(dde.dD(lam))
            F += [d.real, d.imag]
            rows.append((dx, dy, dw))
        J = np.zeros((4, 4))
        for k, (dx, dy, dw) in enumerate(rows):
            J[2 * k] = [dx.real, dy.real, 0, 0]
            J[2 * k + 1] = [dx.imag, dy.imag, 0, 0]
            J[2 * k, 2 + k] = dw.real
            J[2 * k + 1, 2 + k] = dw.imag
        try:
            dz = np.linalg.solve(J, -np.array(F))
        except np.linalg.LinAlgError:
            return None
        z = z + dz
        try:
            pr.values({xn: z[0], yn: z[1]})
        except ParameterError:
            return None
        if np.max(np.abs(dz) / np.maximum(1, np.abs(z))) < tol:
            return z
    return None


def codim2_points(model: Model, x, y, params=None, *, options=None) -> list[Codim2Point]:
    """Double-Hopf points in the window: crossings of two boundary curves, Newton-refined.

    Args:
        model: a DDE model.
        x, y: ``(name, lo, hi)`` (a fourth entry, the grid size, is ignored).
        params: the other parameters.
        options: passed to :func:`stability_chart` for the curves (``n_omega``, ``seed_grid``).

    Returns:
        Codim2Points sorted by x, each with ``values`` {x name, y name}, dimensionless
        ``omega1`` < ``omega2`` and extra ``omega1_over_alpha``, ``omega2_over_alpha``,
        ``residual`` and ``parameters``.
    """
    options = dict(options or {})
    xn, xlo, xhi = str(x[0]), float(x[1]), float(x[2])
    yn, ylo, yhi = str(y[0]), float(y[1]), float(y[2])
    ch = stability_chart(model, (xn, xlo, xhi, 5), (yn, ylo, yhi, 5), params, options=options)
    pr = _Problem(model, params, (xn, yn))
    curves = []
    for c in ch.curves:
        # detection on at most ~400 vertices per curve (Newton does the accuracy); coordinates
        # scaled to the window so that the tests are isotropic
        stride = max(1, len(c["x"]) // 400)
        xy = np.c_[c["x"], c["y"]]
        keep = np.r_[np.arange(0, len(xy), stride), len(xy) - 1]
        keep = np.unique(keep)
        xy_s = (xy[keep] - [xlo, ylo]) / [xhi - xlo, yhi - ylo]
        curves.append((xy_s, np.asarray(c["omega"])[keep]))
    found: list[np.ndarray] = []
    for a in range(len(curves)):
        for b in range(a, len(curves)):
            P, wP = curves[a]
            Q, wQ = curves[b]
            if (P[:, 0].max() < Q[:, 0].min() or Q[:, 0].max() < P[:, 0].min()
                    or P[:, 1].max() < Q[:, 1].min() or Q[:, 1].max() < P[:, 1].min()):
                continue
            for i, j, s, t in _seg_intersections(P, Q):
                if a == b and abs(i - j) <= 2:
                    continue
                x0 = (P[i] + s * (P[i + 1] - P[i])) * [xhi - xlo, yhi - ylo] + [xlo, ylo]
                w1 = wP[i] + s * (wP[i + 1] - wP[i])
                w2 = wQ[j] + t * (wQ[j + 1] - wQ[j])
                if abs(w1 - w2) <= 1e-3 * max(abs(w1), abs(w2)):
                    continue     # the same root pair (e.g. a lobe meeting L = 1 where k(L) = 0)
                z = _newton_dh(pr, xn, yn, [x0[0], x0[1], min(w1, w2), max(w1, w2)])
                if z is None or abs(z[2] - z[3]) <= 1e-6 * z[3] or min(z[2], z[3]) <= 0:
                    continue
                if not (xlo <= z[0] <= xhi and ylo <= z[1] <= yhi):
                    continue
                if any(np.allclose(z, f, rtol=1e-8, atol=1e-10) for f in found):
                    continue
                found.append(z)
    pts = []
    for z in sorted(found, key=lambda q: q[0]):
        over = {xn: float(z[0]), yn: float(z[1])}
        dde, raw = pr.dde(over)
        ff = _freq_factor(raw)
        res = max(abs(complex(dde.D(1j * z[2]))), abs(complex(dde.D(1j * z[3]))))
        pts.append(Codim2Point({xn: float(z[0]), yn: float(z[1])}, float(z[2]), float(z[3]), "double-hopf",
                               {"omega1_over_alpha": float(z[2] * ff), "omega2_over_alpha": float(z[3] * ff),
                                "residual": res, "time_unit": TIME_UNIT, "parameters": pr.report(over)}))
    return pts
