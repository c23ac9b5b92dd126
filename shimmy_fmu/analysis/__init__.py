"""shimmy_fmu.analysis: stability, boundaries, charts, normal forms and orbits on a declaration.

The verbs take the problem (a model, by object or name, and parameter overrides by name),
the method and its options separately, and return result nouns (:mod:`.results`)::

    from shimmy_fmu.analysis import linear_stability, stability_boundaries, hopf_normal_form
    r = linear_stability("rigid-wheel", {"l": 0.1})
    b = stability_boundaries("rigid-wheel", "l", 0.05, 0.5)
    h = hopf_normal_form("rigid-wheel", "l", near=0.15)

Each verb dispatches on ``model.kind`` to a backend module implementing the same signatures:
``"ode"`` -> :mod:`.ode`, ``"dde"`` -> :mod:`.dde`.
"""

from __future__ import annotations

import importlib
from typing import Any, Mapping

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import ParameterError

from .results import BoundaryResult, Codim2Point, Crossing, HopfResult, StabilityChart, StabilityResult

_BACKENDS = {"ode": "shimmy_fmu.analysis.ode", "dde": "shimmy_fmu.analysis.dde"}


def _model(model: Model | str) -> Model:
    return get_model(model) if isinstance(model, str) else model


def _backend(model: Model, verb: str):
    mod = importlib.import_module(_BACKENDS[model.kind])
    fn = getattr(mod, verb, None)
    if fn is None:
        raise ParameterError(f"'{verb}' is not available for model {model.name} (kind {model.kind})")
    return fn


def _check_param(model: Model, name: str) -> None:
    model.line(name)   # the one check of a varied name (ParameterError naming the allowed ones)


def linear_stability(model: Model | str, params: Mapping[str, float] | None = None, *,
                     inputs: Mapping[str, float] | None = None, options: Mapping[str, Any] | None = None
                     ) -> StabilityResult:
    """Linear stability of the model's equilibrium (straight running) at the given parameters."""
    m = _model(model)
    return _backend(m, "linear_stability")(m, params, inputs=inputs, options=dict(options or {}))


def stability_boundaries(model: Model | str, vary: str, lo: float, hi: float,
                         params: Mapping[str, float] | None = None, *,
                         options: Mapping[str, Any] | None = None) -> BoundaryResult:
    """Every value of ``vary`` in [lo, hi] where the equilibrium loses or regains stability."""
    m = _model(model)
    _check_param(m, vary)
    if not lo < hi:
        raise ParameterError(f"range {lo:g}:{hi:g} of '{vary}' is empty; give LO < HI")
    return _backend(m, "stability_boundaries")(m, vary, float(lo), float(hi), params, options=dict(options or {}))


def stability_chart(model: Model | str, x: tuple, y: tuple, params: Mapping[str, float] | None = None, *,
                    method: str | None = None, options: Mapping[str, Any] | None = None) -> StabilityChart:
    """Number of unstable roots on a grid ``x = (name, lo, hi, n)`` × ``y = (name, lo, hi, n)``."""
    m = _model(model)
    for axis in (x, y):
        _check_param(m, axis[0])
        if not (axis[1] < axis[2] and int(axis[3]) >= 2):
            raise ParameterError(f"chart axis {axis[0]}={axis[1]:g}:{axis[2]:g}:{axis[3]} needs LO < HI and N >= 2")
    return _backend(m, "stability_chart")(m, x, y, params, method=method, options=dict(options or {}))


def hopf_normal_form(model: Model | str, vary: str, near: float, params: Mapping[str, float] | None = None, *,
                     options: Mapping[str, Any] | None = None) -> HopfResult:
    """The Hopf point of ``vary`` nearest ``near`` with its first Lyapunov coefficient."""
    m = _model(model)
    _check_param(m, vary)
    r = _backend(m, "hopf_normal_form")(m, vary, float(near), params, options=dict(options or {}))
    r.extra.setdefault("model_description", m.description)   # which model the result describes
    return r


def codim2_points(model: Model | str, x: tuple, y: tuple, params: Mapping[str, float] | None = None, *,
                  options: Mapping[str, Any] | None = None) -> list[Codim2Point]:
    """Codimension-two points (double Hopf) in the window ``x = (name, lo, hi)``, ``y = (name, lo, hi)``."""
    m = _model(model)
    for axis in (x, y):
        _check_param(m, axis[0])
    return _backend(m, "codim2_points")(m, x, y, params, options=dict(options or {}))


def hopf_branch(model: Model | str, start: Mapping[str, float], vary: str, to: float,
                params: Mapping[str, float] | None = None, *, options: Mapping[str, Any] | None = None):
    """The branch of Hopf points through ``start`` in two parameters, ``vary`` driven to ``to``, with l1
    and special points (:func:`shimmy_fmu.analysis.branch.hopf_branch`; every model kind)."""
    from .branch import hopf_branch as _hopf_branch   # lazy: CasADi tensors are built only when used
    return _hopf_branch(_model(model), start, vary, to, params, options=options)


__all__ = ["hopf_branch", "linear_stability", "stability_boundaries", "stability_chart", "hopf_normal_form", "codim2_points",
           "StabilityResult", "Crossing", "BoundaryResult", "StabilityChart", "HopfResult", "Codim2Point"]
