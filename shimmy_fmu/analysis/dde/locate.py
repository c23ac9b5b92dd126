r"""Locating a Hopf point of a linear DDE model along one parameter (the one implementation).

:func:`locate_hopf` is the public entry point (re-exported by :mod:`.dde` as
``shimmy_fmu.analysis.dde.locate_hopf``; :func:`shimmy_fmu.analysis.dde.hopf.hopf_normal_form` uses it
too, and ``dde_hopf.locate_hopf`` is a deprecated alias).  It lives in its own module, below both
:mod:`.dde` (the backend) and :mod:`.hopf` (normal forms), so that neither imports the other's
way round (no import cycle).

Problem: a model with ``extras["linear_dde"]`` (see :mod:`.dde`), one parameter μ varied, the others
fixed.  Find (μ, ω), ω > 0, with D(iω; μ) = 0 (D the exact characteristic function in dimensionless
time, closed-form kernel integrals: :mod:`.linear`).

Method: Newton in (ω, μ) on (Re D, Im D) = 0, ∂D/∂λ exact, ∂D/∂μ by central differences of the
declared coefficients (Jacobian only: the residual is the exact D, so the point is as accurate as D),
steps damped to stay admissible, converged when both steps are ≤ ``tol`` relative.  Starts: the given
``omega_guess``, else *both* (a) the imaginary parts of the rightmost roots at μ = ``near`` (certified
spectrum, nearest the axis first, at most 5) and (b) the local minima of |D(iω)| over ω/α on a grid
(``omega_over_alpha_grid``, default 400 geometric values in [0.02, 4], smallest |D| first, at most
``max_starts``).  The converged point with the smallest |μ − near| (then the smallest ω) within
``search_width`` · |near| of ``near`` is returned.

Numerics: this replaces two earlier locators (this backend's, root-based starts only, and
``dde_hopf``'s, grid starts only, Newton in rad/s with its own characteristic-function path, about
15x slower per call on the delay tyre); the union of the starts keeps the nearest point of either.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from shimmy_fmu.equations import Model
from shimmy_fmu.errors import AnalysisError, ParameterError

from . import linear as dl
from . import roots as dde_roots
from ..results import Crossing

TIME_UNIT = "T (the model's time_scale, T = 2a/v for delay-tyre); eigenvalues and omega are per unit T"


# -- the problem: model + fixed parameters ------------------------------------------------------------

class _Problem:
    """A DDE model at fixed parameters, evaluating the linear DDE at overrides of some parameters."""

    def __init__(self, model: Model, params: Mapping[str, float] | None, vary: tuple[str, ...] = ()):
        if "linear_dde" not in model.extras:
            raise ParameterError(f"model {model.name} (kind {model.kind}) has no extras['linear_dde']; "
                                 f"a DDE model must declare its linear part")
        self.model = model
        self.params = dict(params or {})
        self.vary = tuple(vary)
        for v in self.vary:
            model.line(v, params)   # validates each varied name against the fixed values
        self._fn = model.extras["linear_dde"]

    def values(self, over: Mapping[str, float] | None = None) -> dict[str, float]:
        return self.model.resolve({**self.params, **dict(over or {})})

    def raw(self, over: Mapping[str, float] | None = None) -> dict:
        return self._fn(self.values(over))

    def dde(self, over: Mapping[str, float] | None = None) -> tuple[dl.LinearDDE, dict]:
        d = self.raw(over)
        return _to_dde(d, self.model.name), d

    def report(self, over: Mapping[str, float] | None = None) -> dict[str, float]:
        vals = self.values(over)
        out = dict(vals)
        out.update(self.model.alias_values(vals))
        return out

    def D(self, lam: complex, over: Mapping[str, float]) -> complex:
        return complex(self.dde(over)[0].D(lam))

    def dD_dpar(self, lam: complex, over: Mapping[str, float], name: str) -> complex:
        """∂D/∂(name) at fixed λ by central differences of the declared coefficients (one-sided at
        a bound)."""
        mu = float(over[name])
        h = 1e-6 * max(abs(mu), 1e-3)
        try:
            return (self.D(lam, {**over, name: mu + h}) - self.D(lam, {**over, name: mu - h})) / (2 * h)
        except ParameterError:
            return (self.D(lam, {**over, name: mu + h}) - self.D(lam, over)) / h


_to_dde = dl.from_dict      # the one conversion of a model's extras['linear_dde'] dict (name kept)


def _freq_factor(d: Mapping[str, Any]) -> float:
    """ω/α per unit dimensionless ω: 1/(α T)."""
    T = float(d.get("time_scale", 1.0))
    a = float(d.get("alpha", 1.0 / T))
    return 1.0 / (a * T)


def _rightmost(d: dl.LinearDDE, n: int):
    """At least the n rightmost roots (certified when possible; :mod:`.roots`), as starts for
    the Newton solvers of crossings."""
    return dde_roots.certified_spectrum(d, n)


# -- Newton on the boundary -------------------------------------------------------------------------------

def _newton_hopf(pr: _Problem, name: str, mu0: float, omega0: float, base: Mapping[str, float] | None = None,
                 tol: float = 1e-13, maxit: int = 40):
    """Solve D(iω; name = μ) = 0 for (ω, μ); returns (ω, μ) or raises AnalysisError."""
    base = dict(base or {})
    w, mu = float(omega0), float(mu0)
    for _ in range(maxit):
        over = {**base, name: mu}
        dde, _ = pr.dde(over)
        lam = 1j * w
        Dv = complex(dde.D(lam))
        Dw = 1j * complex(dde.dD(lam))
        Dm = pr.dD_dpar(lam, over, name)
        J = np.array([[Dw.real, Dm.real], [Dw.imag, Dm.imag]])
        try:
            step = np.linalg.solve(J, [-Dv.real, -Dv.imag])
        except np.linalg.LinAlgError:
            break
        # damp steps that would leave the admissible range
        for damp in (1.0, 0.5, 0.25, 0.125, 0.0625):
            try:
                pr.values({**base, name: mu + damp * step[1]})
                break
            except ParameterError:
                continue
        w, mu = w + damp * step[0], mu + damp * step[1]
        if abs(step[0]) <= tol * max(1.0, abs(w)) and abs(step[1]) <= tol * max(1.0, abs(mu)):
            return w, mu
    raise AnalysisError(f"Newton on D(i omega; {name}) = 0 did not converge from {name} = {mu0:g}, "
                        f"omega = {omega0:g}; give 'near' closer to a boundary or an omega_guess")


def _crossing(pr: _Problem, name: str, mu: float, w: float, base=None) -> Crossing:
    base = dict(base or {})
    over = {**base, name: mu}
    dde, raw = pr.dde(over)
    lam = 1j * w
    dlam = -pr.dD_dpar(lam, over, name) / complex(dde.dD(lam))
    res = abs(complex(dde.D(lam)))
    kind = "hopf" if w > 1e-9 else "real"
    ff = _freq_factor(raw)
    return Crossing(float(mu), float(abs(w)), kind, "destabilizing" if dlam.real > 0 else "stabilizing",
                    {"omega_over_alpha": float(abs(w) * ff), "dlambda": dlam, "residual": res,
                     "time_unit": TIME_UNIT, "time_scale": float(raw.get("time_scale", 1.0)),
                     "omega_per_second": float(abs(w) / float(raw.get("time_scale", 1.0))),
                     "parameters": pr.report(over)})


LOCATE_OPTIONS = {"tol": 1e-13, "search_width": 1.0, "max_starts": 12, "omega_over_alpha_grid": None}


def locate_hopf(model: Model, vary: str, near: float, params=None, omega_guess: float | None = None,
                options=None) -> Crossing:
    """The Hopf point of ``vary`` nearest ``near``: Newton on D(iω; μ) = 0 in (ω, μ) (module docstring).

    Args:
        model: a DDE model (``extras["linear_dde"]``).
        vary: the parameter (physical or alias) to vary.
        near: starting value of ``vary``.
        params: the other parameters.
        omega_guess: dimensionless starting frequency (per unit T; then one Newton run only);
            default: the rightmost roots' and |D(iω)|'s minima starts (module docstring).
        options: ``tol`` (1e-13, relative Newton step), ``search_width`` (1: points farther than
            search_width·|near| from ``near`` are discarded), ``max_starts`` (12),
            ``omega_over_alpha_grid`` (the ω/α values scanned for minima of |D|).

    Returns:
        Crossing with dimensionless ``omega`` and extra ``omega_over_alpha``, ``omega_per_second``,
        ``dlambda`` (dλ/dμ), ``residual`` |D(iω)|, ``time_scale``, ``parameters``.

    Raises:
        ParameterError: bad names, values or options.  AnalysisError: Newton converges from no start
            to a point within the search width.
    """
    opts = dict(LOCATE_OPTIONS)
    for k, v in dict(options or {}).items():
        if k not in LOCATE_OPTIONS:
            raise ParameterError(f"option '{k}' is not an option of locate_hopf (options: {', '.join(LOCATE_OPTIONS)})")
        opts[k] = v
    pr = _Problem(model, params, (vary,))
    near = float(near)
    tol = float(opts["tol"])
    sw = float(opts["search_width"])
    if not (math.isfinite(sw) and sw > 0):
        raise ParameterError(f"option search_width = {opts['search_width']!r} must be a positive number")
    width = sw * max(abs(near), 1e-12)

    def newton_from(guesses):
        found = []
        for g in guesses:
            try:
                w, mu = _newton_hopf(pr, vary, near, g, tol=tol)
            except (AnalysisError, ParameterError, ZeroDivisionError, OverflowError):
                continue
            if w > 0 and abs(mu - near) <= width:
                found.append((w, mu))
        return found

    if omega_guess is not None:
        guesses = [float(omega_guess)]
    else:
        dde0, raw = pr.dde({vary: near})
        sp = _rightmost(dde0, 8)
        up = [z for z in sp.roots if z.imag > 1e-9]
        guesses = [float(z.imag) for z in sorted(up, key=lambda z: abs(z.real))][:5]
        grid = opts["omega_over_alpha_grid"]
        ws = np.asarray(grid if grid is not None else np.geomspace(0.02, 4.0, 400), float) / _freq_factor(raw)
        mag = np.abs(dde0.D(1j * ws))
        idx = [i for i in range(len(ws)) if (i == 0 or mag[i] <= mag[i - 1]) and
               (i == len(ws) - 1 or mag[i] <= mag[i + 1])]
        for i in sorted(idx, key=lambda i: mag[i])[:int(opts["max_starts"])]:
            if all(abs(ws[i] - g) > 1e-6 * max(abs(g), 1e-12) for g in guesses):
                guesses.append(float(ws[i]))
    found = newton_from(guesses)
    if not found:
        raise AnalysisError(f"no Hopf point of '{vary}' found within {sw:g}*|{near:g}| of {near:g} for model "
                            f"{model.name} (Newton on D(i omega) = 0 from omega = "
                            f"{', '.join(f'{g:.4g}' for g in guesses) or 'no start'}); give 'near' closer to a "
                            f"boundary (see 'boundary') or an omega_guess")
    w, mu = min(found, key=lambda s: (abs(s[1] - near), s[0]))
    return _crossing(pr, vary, mu, w)


__all__ = ["locate_hopf", "LOCATE_OPTIONS", "TIME_UNIT"]
