"""Result objects of the analyses (nouns; the analyses are verbs in :mod:`shimmy_fmu.analysis`).

Every result carries ``status`` ("ok" or a message that includes the remedy) and converts to a
JSON-ready dict with :meth:`to_dict`.  Complex numbers are written as ``[re, im]``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import Any

import numpy as np


def jsonable(obj: Any) -> Any:
    """Convert numpy/complex/dataclass values into JSON-ready Python values."""
    if is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(obj.to_dict() if hasattr(obj, "to_dict") else asdict(obj))
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (complex, np.complexfloating)):
        return [jsonable(float(np.real(obj))), jsonable(float(np.imag(obj)))]
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


@dataclass
class StabilityResult:
    """Linear stability of an equilibrium.

    ``eigenvalues`` are sorted rightmost first (for a DDE: the rightmost characteristic roots
    found, each with its residual in ``extra['residuals']``)."""

    model: str
    parameters: dict[str, float]
    eigenvalues: np.ndarray
    unstable_count: int
    stable: bool
    equilibrium: dict[str, float] = field(default_factory=dict)
    method: str = ""
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {
            "model": self.model,
            "parameters": self.parameters,
            "stable": self.stable,
            "unstable_count": self.unstable_count,
            "eigenvalues": [[float(z.real), float(z.imag)] for z in np.asarray(self.eigenvalues)],
            "equilibrium": self.equilibrium,
            "method": self.method,
            "status": self.status,
        }
        d.update(self.extra)
        return jsonable(d)


@dataclass
class Crossing:
    """A value of the varied parameter where the equilibrium loses or regains stability.

    ``kind`` is "hopf" (a complex pair crosses, frequency ``omega`` > 0 in rad/s of the model's
    time) or "real" (a real root crosses at 0, ``omega`` = 0); ``direction`` is "destabilizing"
    or "stabilizing" as the parameter increases."""

    value: float
    omega: float
    kind: str
    direction: str
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"value": self.value, "omega": self.omega, "kind": self.kind, "direction": self.direction}
        d.update(self.extra)
        return jsonable(d)


@dataclass
class BoundaryResult:
    """Every stability crossing of one parameter in a range."""

    model: str
    parameter: str
    range: tuple[float, float]
    parameters: dict[str, float]
    crossings: list[Crossing]
    method: str = ""
    status: str = "ok"

    def to_dict(self) -> dict:
        return jsonable({"model": self.model, "parameter": self.parameter, "range": list(self.range),
                         "parameters": self.parameters, "crossings": [c.to_dict() for c in self.crossings],
                         "method": self.method, "status": self.status})


@dataclass
class StabilityChart:
    """Number of unstable roots on a grid of two parameters.

    ``unstable_count[i, j]`` belongs to ``y_values[i]``, ``x_values[j]``.  ``curves`` optionally
    holds boundary curves: a list of ``{"x": [...], "y": [...], "omega": [...], "kind": ...}``."""

    model: str
    x_name: str
    x_values: np.ndarray
    y_name: str
    y_values: np.ndarray
    unstable_count: np.ndarray
    parameters: dict[str, float]
    method: str = ""
    curves: list[dict] = field(default_factory=list)
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"model": self.model, "x": {"name": self.x_name, "values": self.x_values},
             "y": {"name": self.y_name, "values": self.y_values},
             "unstable_count": np.asarray(self.unstable_count, dtype=int), "parameters": self.parameters,
             "method": self.method, "curves": self.curves, "status": self.status}
        d.update(self.extra)
        return jsonable(d)


NORMALISATION_ODE = ("Kuznetsov: A q = i omega q, A^T p = -i omega p, <p, q> = conj(p).q = 1, |q| = 1; "
                     "c1 = 1/2 <p, C(q,q,conj q) + 2 B(q,h11) + B(conj q,h20)>, l1 = Re c1 / omega; "
                     "the state on the cycle is x ~ x0 + 2 Re(z q), |z|^2 = -Re lambda'(mu_c) (mu - mu_c) / Re c1")


@dataclass
class HopfResult:
    """A Hopf point and its first Lyapunov coefficient.

    ``c1`` is the complex cubic coefficient of the normal form z' = lambda(mu) z + c1 z|z|^2 in the
    normalisation ``normalisation``; ``l1`` = Re c1 / omega.  ``dlambda`` is d lambda/d mu at the
    critical root.  ``amplitude_coefficient``: the amplitude of psi on the bifurcating cycle is
    ≈ amplitude_coefficient · sqrt(|mu − value|), on the side ``cycle_side`` ("below"/"above"; for a
    "degenerate" criticality "undetermined", with amplitude_coefficient NaN)."""

    model: str
    parameter: str
    value: float
    omega: float
    c1: complex
    l1: float
    criticality: str
    dlambda: complex
    amplitude_coefficient: float
    cycle_side: str
    parameters: dict[str, float]
    normalisation: str = NORMALISATION_ODE
    amplitude_of: str = "psi"
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = {"model": self.model, "parameter": self.parameter, "value": self.value, "omega": self.omega,
             "l1": self.l1, "c1": self.c1, "criticality": self.criticality, "dlambda": self.dlambda,
             "amplitude_coefficient": self.amplitude_coefficient, "amplitude_of": self.amplitude_of,
             "cycle_side": self.cycle_side, "parameters": self.parameters,
             "normalisation": self.normalisation, "status": self.status}
        d.update(self.extra)
        return jsonable(d)


@dataclass
class Codim2Point:
    """A codimension-two point of a two-parameter chart (e.g. a double Hopf point)."""

    values: dict[str, float]
    omega1: float
    omega2: float
    kind: str = "double-hopf"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = dict(self.values)
        d.update({"omega1": self.omega1, "omega2": self.omega2, "kind": self.kind})
        d.update(self.extra)
        return jsonable(d)


@dataclass
class SimulationResult:
    """A simulated trajectory.

    ``t`` (n,), ``states``/``outputs``: name -> array (n,) (a state not active in a mode is NaN
    there), ``mode``: list of mode names (n,), ``events``: list of dicts
    ``{"t", "name", "from", "to"}`` in time order."""

    model: str
    parameters: dict[str, float]
    t: np.ndarray
    states: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray] = field(default_factory=dict)
    mode: list[str] = field(default_factory=list)
    events: list[dict] = field(default_factory=list)
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def columns(self) -> dict[str, np.ndarray]:
        cols = {"t": np.asarray(self.t)}
        cols.update({k: np.asarray(v) for k, v in self.states.items()})
        cols.update({k: np.asarray(v) for k, v in self.outputs.items()})
        return cols

    def to_csv(self, path) -> None:
        """Write t, states, outputs (and ``mode`` if any) as CSV with a header row."""
        import csv
        cols = self.columns()
        names = list(cols)
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names + (["mode"] if self.mode else []))
            for i in range(len(self.t)):
                row = [repr(float(cols[n][i])) for n in names]
                if self.mode:
                    row.append(self.mode[i])
                w.writerow(row)

    def to_dict(self) -> dict:
        d = {"model": self.model, "parameters": self.parameters, "events": self.events, "status": self.status,
             "n_samples": len(self.t), "t_end": float(self.t[-1]) if len(self.t) else None}
        d.update(self.extra)
        return jsonable(d)
