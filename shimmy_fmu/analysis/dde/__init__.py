"""shimmy_fmu.analysis.dde: the delay-differential-equation subsystem (models with ``kind == "dde"``,
e.g. ``delay-tyre``, ``delay-tyre-eq17``).

Modules, in the order data flows through them:

* :mod:`.linear` — the linear DDE of a declaration (``extras["linear_dde"]``): characteristic
  function, its moments, the pseudospectral matrix and Stépán's root counting;
* :mod:`.roots` — certified rightmost roots (Newton on the exact D, argument-principle counts),
  with its first pass compiled by Numba in :mod:`._jit`;
* :mod:`.locate` — one Hopf point along one parameter (Newton on D(iω; μ) = 0);
* :mod:`.hopf` — the Hopf normal form of a distributed-delay DDE (characteristic-matrix formula);
* :mod:`.backend` — the analysis verbs for DDE models (stability, boundaries, charts, Hopf points,
  codimension-two points), dispatched to by :mod:`shimmy_fmu.analysis`;
* :mod:`.simulate` — the nonlinear delay tyre with its exact contact memory;
* :mod:`.ps` — the pseudospectral method of lines of a DDE declaration; :mod:`.orbits` — the
  delay tyre's periodic orbits by that discretisation.

The verbs below are the backend's; the public entry points remain those of
:mod:`shimmy_fmu.analysis` (``linear_stability(model, ...)`` etc.), which dispatch here.
"""

from __future__ import annotations

from .backend import (codim2_points, hopf_normal_form, linear_stability, stability_boundaries, stability_chart,
                      tyre_lobe)
from .locate import LOCATE_OPTIONS, TIME_UNIT, locate_hopf

__all__ = ["linear_stability", "stability_boundaries", "stability_chart", "hopf_normal_form", "codim2_points",
           "tyre_lobe", "locate_hopf", "LOCATE_OPTIONS", "TIME_UNIT"]
