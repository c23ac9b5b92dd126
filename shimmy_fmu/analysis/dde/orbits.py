r"""Periodic orbits of the delay tyres through their ODE discretisations, refined until converged.

The DDE models have no collocation of their own here; their orbits are those of the ODE models that
discretise them spectrally — ``delay-tyre-mol`` (the exact PDE (12)–(13) on n Chebyshev points in x)
for ``delay-tyre``, ``delay-tyre-eq17-ps`` (the DDE (17) on N Chebyshev points of the history) for
``delay-tyre-eq17`` — continued by :func:`shimmy_fmu.analysis.orbits.continue_orbits` (collocation,
pseudo-arclength, Floquet multipliers, folds).  :func:`delay_orbit_branch` runs the continuation for
an increasing list of grid sizes and compares successive branches at common ψ amplitudes (cubic
splines of the period and of the varied parameter over the amplitude :func:`psi_amplitude`, which
are smooth there, unlike the amplitude over the parameter near onset; see :func:`_compare`):
``converged`` when period and amplitude change by less than ``tol`` (default 1e-6, relative).  It
also compares the first orbits with the DDE normal form's amplitude law
ψ_amp ≈ amplitude_coefficient · √|μ − μ_c| (a convention-free check of l1: two formulations, two
methods).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from shimmy_fmu.errors import ParameterError

from ..results import jsonable

_DISCRETISATIONS = {"delay-tyre": ("shimmy_fmu.equations.delay_tyre_mol", "n"),
                    "delay-tyre-eq17": ("shimmy_fmu.equations.delay_tyre_eq17_ps", "N")}


@dataclass
class DelayOrbitBranch:
    """Result of :func:`delay_orbit_branch`.

    Attributes:
        model: the DDE model; ``discretisation`` the ODE model used; ``sizes`` the grid sizes run.
        branches: the :class:`~shimmy_fmu.analysis.orbits.OrbitBranch` per size (last = finest).
        changes: per refinement, the largest relative change of period and amplitude at common values.
        converged: the last change below ``tol``.  hopf: the DDE normal form at the start.
        amplitude_law: first orbits of the finest branch against the normal form (value, amplitude,
            predicted).  folds: folds of the finest branch.  status: "ok" or what to change.
    """

    model: str
    discretisation: str
    sizes: list[int]
    branches: list[Any]
    changes: list[dict]
    converged: bool
    hopf: dict
    amplitude_law: list[dict]
    folds: list[dict]
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        fin = self.branches[-1]
        return jsonable({"model": self.model, "discretisation": self.discretisation, "sizes": self.sizes,
                         "changes": self.changes, "converged": self.converged, "hopf": self.hopf,
                         "amplitude_law": self.amplitude_law, "folds": self.folds,
                         "orbits": fin.to_dict()["orbits"], "status": self.status, **self.extra})


def psi_amplitude(orbit) -> float:
    """max |ψ| over the orbit: the largest dense sample refined by the parabola through it and its two
    neighbours (the dense grid alone is only O(h²) accurate; this is O(h³) and below 1e-7 here)."""
    _, X = orbit.sample()
    x = np.abs(np.asarray(X[0], float))
    i = int(np.argmax(x))
    a, b, c = x[(i - 1) % len(x)], x[i], x[(i + 1) % len(x)]
    den = a - 2 * b + c
    return float(b - (a - c) ** 2 / (8 * den)) if den < 0 else float(b)


def _compare(b0, b1, vary):
    """Largest relative changes of period and ψ amplitude between two branches at common values.

    Compared at common amplitudes, where V(A) and T(A) are smooth (V − V_c ∝ A² near onset; a spline
    of A(V) is not, A ∝ √(V − V_c)): the period change at fixed A, and the amplitude change at fixed
    V as |ΔV(A)| / |dV/dA| (first order)."""
    from scipy.interpolate import CubicSpline

    def curves(b):
        A = np.array([psi_amplitude(o) for o in b.orbits])
        order = np.argsort(A)
        A = A[order]
        keep = np.concatenate([[True], np.diff(A) > 0])
        return A[keep], np.array(b.values, float)[order][keep], b.periods()[order][keep]

    A0, m0, T0 = curves(b0)
    A1, m1, T1 = curves(b1)
    lo, hi = max(A0[0], A1[0]), min(A0[-1], A1[-1])
    if len(A0) < 4 or len(A1) < 4 or not hi > lo:
        return None
    As = np.linspace(lo, hi, 9)
    s0, s1 = CubicSpline(A0, m0), CubicSpline(A1, m1)
    dT = np.max(np.abs(CubicSpline(A1, T1)(As) - CubicSpline(A0, T0)(As)) / np.abs(CubicSpline(A1, T1)(As)))
    dA = np.max(np.abs(s1(As) - s0(As)) / np.maximum(np.abs(s1(As, 1)), 1e-300) / As)
    return {"period": float(dT), "amplitude": float(dA), "amplitude_range": [float(lo), float(hi)]}


def delay_orbit_branch(model: str, vary: str, start: float, stop: float,
                       params: Mapping[str, float] | None = None, *, sizes: Sequence[int] = (16, 24, 32),
                       tol: float = 1e-6, options: Mapping[str, Any] | None = None) -> DelayOrbitBranch:
    """Branch of periodic orbits from the Hopf point of ``vary`` near ``start`` of a delay-tyre model.

    Args:
        model: "delay-tyre" (through ``delay-tyre-mol``) or "delay-tyre-eq17" (through
            ``delay-tyre-eq17-ps``).
        vary, start, stop, params: as :func:`shimmy_fmu.analysis.orbits.continue_orbits`.
        sizes: the grid sizes, increasing (n of the MOL, N of the PS model).
        tol: relative change of period and amplitude below which the branch counts as converged.
        options: passed to ``continue_orbits`` (e.g. ``max_points``, ``intervals``, ``start_step``).

    Returns:
        :class:`DelayOrbitBranch`.

    Raises:
        ParameterError: unknown model or bad sizes.
    """
    import importlib

    from shimmy_fmu.analysis import hopf_normal_form
    from ..orbits import continue_orbits

    if model not in _DISCRETISATIONS:
        raise ParameterError(f"model '{model}' has no ODE discretisation here; use one of {', '.join(_DISCRETISATIONS)}")
    sizes = [int(s) for s in sizes]
    if not sizes or any(b <= a for a, b in zip(sizes, sizes[1:])):
        raise ParameterError(f"sizes {sizes} must be a non-empty increasing list of grid sizes")
    modname, _ = _DISCRETISATIONS[model]
    build = importlib.import_module(modname).build
    h = hopf_normal_form(model, vary, start, params)
    branches, changes = [], []
    for n in sizes:
        m = build(n)
        br = continue_orbits(m, vary, h.value, stop, params, options=dict(options or {}))
        if branches:
            ch = _compare(branches[-1], br, vary)
            changes.append({"from": sizes[len(branches) - 1], "to": n, **(ch or {"period": None, "amplitude": None})})
        branches.append(br)
    last = changes[-1] if changes else None
    converged = bool(last and last["period"] is not None and max(last["period"], last["amplitude"]) < tol)
    fin = branches[-1]
    law = []
    for v, o in list(zip(fin.values, fin.orbits))[:3]:
        law.append({"value": float(v), "amplitude": psi_amplitude(o),
                    "predicted": float(h.amplitude_coefficient * np.sqrt(abs(v - h.value)))})
    status = "ok" if converged else (f"not converged to {tol:g}: last refinement changed period/amplitude by "
                                     f"{last and last['period']}/{last and last['amplitude']}; add a larger size")
    return DelayOrbitBranch(model, fin.model, sizes, branches, changes, converged,
                            {"value": h.value, "l1": h.l1, "criticality": h.criticality,
                             "amplitude_coefficient": h.amplitude_coefficient, "cycle_side": h.cycle_side},
                            law, list(fin.folds), status)


__all__ = ["DelayOrbitBranch", "delay_orbit_branch", "psi_amplitude"]
