r"""Quasi-periodic motion near the double-Hopf point P of the delay tyre (Stépán 1998, Sec. 5).

At P (V ≈ 0.1319, Fig. 5) two pairs of roots are on the imaginary axis, at ω/α ≈ 0.503 and 1.084
(the paper: "one somewhat more than the natural frequency α …, the other at about the half of it").
Just past P on the side where both pairs are unstable, the exact model (the contact-line memory,
:mod:`.dde.simulate`) settles on a motion with both frequencies: a 2-torus.  :func:`torus_study`
locates P (:func:`shimmy_fmu.analysis.codim2_points`), simulates at P + ``offset`` from a small
perturbation, and returns the time history, the amplitude spectrum of ψ(t) over the second half
(Hann window), its peaks, and a Poincaré section (Σ: ψ = 0 upwards; the return map (Ω_k, Ω_{k+1})
of the caster rate there is a closed curve on a torus, finitely many points on a periodic orbit).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from shimmy_fmu.errors import AnalysisError

from .results import jsonable


@dataclass
class TorusStudy:
    """Result of :func:`torus_study` (frequencies as ω/α).

    Attributes:
        model, parameters: the model and the (V, L) simulated.  P: the double-Hopf point (V, L,
        omega1_over_alpha, omega2_over_alpha).  t, psi, Omega: the time history.  freq, amplitude:
        the spectrum of ψ over the second half.  peaks: the largest spectral peaks [(ω/α, relative
        amplitude)].  section: (Ω_k, Ω_{k+1}) at the upward zero crossings of ψ over the second half.
        status: "ok", or what is missing (e.g. one frequency died out: the motion is periodic).
    """

    model: str
    parameters: dict[str, float]
    P: dict[str, float]
    t: np.ndarray
    psi: np.ndarray
    Omega: np.ndarray
    freq: np.ndarray
    amplitude: np.ndarray
    peaks: list[tuple[float, float]]
    section: np.ndarray
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return jsonable({"model": self.model, "parameters": self.parameters, "P": self.P, "peaks": self.peaks,
                         "n_section_points": len(self.section), "status": self.status, **self.extra})


def _peaks(f, F, n, sep):
    idx = np.argsort(F)[::-1]
    out = []
    for i in idx:
        if 0 < i < len(F) - 1 and F[i] >= F[i - 1] and F[i] >= F[i + 1] and all(abs(f[i] - f[j]) > sep for j in out):
            out.append(i)
        if len(out) >= n:
            break
    return out


def torus_study(model: str = "delay-tyre", offset: tuple[float, float] = (-0.0005, -0.003), *,
                t_end: float = 600.0, init: Mapping[str, float] | None = None,
                options: Mapping[str, Any] | None = None) -> TorusStudy:
    """Simulate the exact delay tyre just past P on the doubly unstable side and analyse ψ(t).

    Args:
        model: the model (its (V, L) chart must contain P; default ``delay-tyre``).
        offset: (ΔV, ΔL) from P; the default lies in the quadrant where both pairs are unstable
            (checked: the result's ``extra["unstable_roots"]`` is 4).
        t_end: simulated time [s]; the analysis uses the second half.
        init: initial state (default ψ = 0.02 rad).
        options: passed to the simulation (e.g. ``dt_out``, default 0.05 s).

    Returns:
        :class:`TorusStudy`.

    Raises:
        AnalysisError: P not found in V ∈ [0.02, 0.4], L ∈ [0.2, 1].
    """
    from shimmy_fmu.analysis import codim2_points, linear_stability
    from shimmy_fmu.analysis.simulate import simulate

    pts = codim2_points(model, ("V", 0.02, 0.4), ("L", 0.2, 1.0))
    if not pts:
        raise AnalysisError(f"no double-Hopf point of model {model} in V in [0.02, 0.4], L in [0.2, 1]")
    P = min(pts, key=lambda p: abs(p.values["V"] - 0.1319))
    V, L = P.values["V"] + offset[0], P.values["L"] + offset[1]
    n_un = linear_stability(model, {"V": V, "L": L}).unstable_count
    opts = {"dt_out": 0.05, **dict(options or {})}
    r = simulate(model, {"V": V, "L": L}, init=dict(init or {"psi": 0.02}), t_end=t_end, options=opts)
    t, psi, Om = r.t, r.states["psi"], r.states["Omega"]
    alpha = float(r.extra["alpha"])
    sel = t >= t[-1] / 2
    x = psi[sel] - psi[sel].mean()
    dt = float(t[1] - t[0])
    F = np.abs(np.fft.rfft(x * np.hanning(len(x)))) * 4 / len(x)      # ≈ the amplitude of each sine
    f = np.fft.rfftfreq(len(x), dt) * 2 * np.pi / alpha
    pk = _peaks(f, F, 8, 0.02)
    peaks = [(float(f[i]), float(F[i] / F[pk[0]])) for i in pk]
    # Poincaré section ψ = 0 upwards: the caster rate Ω_k there (linear interpolation), return map
    xs, om = psi[sel], Om[sel]
    up = np.where((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    s_ = -xs[up] / (xs[up + 1] - xs[up])
    Ok = om[up] + s_ * (om[up + 1] - om[up])
    sec = np.column_stack([Ok[:-1], Ok[1:]]) if len(Ok) > 1 else np.zeros((0, 2))
    w1, w2 = sorted([P.omega1, P.omega2])
    T = float(r.extra["T"])
    Pd = {"V": P.values["V"], "L": P.values["L"], "omega1_over_alpha": w1 / (alpha * T) * 1.0,
          "omega2_over_alpha": w2 / (alpha * T)}
    # the ω/α of P with α and T at P itself (they move slightly with L): from the codim-2 result if given
    for k in ("omega1_over_alpha", "omega2_over_alpha"):
        if k in P.extra:
            Pd[k] = float(P.extra[k])
    Pd["omega1_over_alpha"], Pd["omega2_over_alpha"] = sorted([Pd["omega1_over_alpha"], Pd["omega2_over_alpha"]])
    near = [min(abs(p[0] - Pd[k]) for p in peaks[:2]) for k in ("omega1_over_alpha", "omega2_over_alpha")]
    status = r.status
    if status == "ok" and max(near) > 0.03:
        status = (f"the two largest peaks {[round(p[0], 4) for p in peaks[:2]]} are not both near P's frequencies "
                  f"({Pd['omega1_over_alpha']:.4f}, {Pd['omega2_over_alpha']:.4f}): one mode died out (a periodic "
                  f"orbit); try another offset or a longer t_end")
    return TorusStudy(model, {"V": V, "L": L}, Pd, t, psi, Om, f, F, peaks, sec, status,
                      extra={"unstable_roots": int(n_un), "alpha": alpha, "T": T, "t_end": t_end,
                             "method": r.extra.get("method", "")})


__all__ = ["TorusStudy", "torus_study"]
