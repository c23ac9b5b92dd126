r"""Hopf normal form of the stretched-string tyre (``string-tyre``) from its exact nonlinear model.

The state is x = (ψ, Ω, q1) (physical time, seconds) with the memory torque a functional of the
history.  Linear part: the characteristic matrix Δ(λ) of the declaration
(``extras["characteristic_matrix"]``, det Δ ∝ (σλ + v) D(λ)).  Nonlinear part: the declaration's
right-hand side (CasADi; its third state-derivatives at x = 0 give the cubic terms of (9′) exactly)
plus, in the Ω row, the exact contact memory ``extras["memory_torque_exact"]`` (Eqs. 11, 14′, 15′),
whose coefficient ∂Ω′/∂M_memory = 1/I_A is read from the declaration as well.

**No quadratic terms.**  The model is odd, x → −x (a symmetric tyre; tested in the time domain),
so B ≡ 0, h20 = h11 = 0 and the DDE formula of methods.md reduces to

    c1 = ½ p · C(φ, φ, φ̄),     φ(θ) = q e^{iωθ},   Δ(iω) q = 0,  p Δ(iω) = 0,  p Δ′(iω) q = 1,

with C the third derivative of the nonlinear functional at the zero history.  l1 = Re c1/ω (same
sign as Re c1: supercritical when negative).

**C of the memory torque, numerically.**  K(u) = C(u, u, u) along a real history u is the third
derivative of the odd function F(ε) = M_memory(εu): F(2ε) − 2F(ε) = ε³K + 30ε⁵R + …, and two
values of ε (ε0 and 2ε0, ε0 = 1e-3/|q|) remove the ε² term by Richardson (truncation O(ε⁴),
rounding ~1e-16/ε² relative: both ~1e-10).  The complex C(φ, φ, φ̄) follows by polarisation
with a = Re φ, b = Im φ:

    C(φ, φ, φ̄) = K(a) + C(a, b, b) + i [C(a, a, b) + K(b)],
    C(a, a, b) = [K(a+b) − K(a−b) − 2K(b)]/6,   C(a, b, b) = [K(a+b) + K(a−b) − 2K(a)]/6.

The ODE rows use the declaration's exact third directional derivative (CasADi ``jtimes``) at
θ = 0 with the same polarisation.

**Degenerate border l = a + σ.**  There q1 = σ tan ψ is invariant under the exact (9′)
(d/dt σ tan ψ = σΩ/cos²ψ equals its right-hand side), on it the leading point P_L = A − (σ/cos ψ)e_ξ
stays on the ξ axis, so the whole contact line does, the torque is a function of ψ alone and the
motion on that manifold is conservative: a centre, Re c1 = 0 exactly (the delay tyre's L = 1 border
is the case σ = 0).  Numerically |Re c1| ~ 1e-7 |c1| there; option ``degenerate_tol`` (1e-5,
relative to |c1|) reports it as "degenerate".

**Amplitude law** (convention-free): on the cycle ψ ≈ 2|z||q_ψ| cos(ωt + ·) with
|z|² = −Re λ′(μ_c)(μ − μ_c)/Re c1, so the ψ amplitude is A·sqrt(|μ − μ_c|) with
A = 2|q_ψ| sqrt(|Re λ′/Re c1|), on the side where Re λ′(μ − μ_c)/Re c1 < 0.
"""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import AnalysisError, ParameterError

from ..results import HopfResult
from .locate import locate_hopf

NORMALISATION = ("DDE, physical time: Delta(i omega) q = 0, p Delta(i omega) = 0, p Delta'(i omega) q = 1, "
                 "|q| = 1; c1 = 1/2 p.C(phi, phi, conj phi) (odd model: no quadratic terms), l1 = Re c1 / omega")


def _null(M: np.ndarray) -> np.ndarray:
    _, _, Vh = np.linalg.svd(M)
    return Vh[-1].conj()


def cubic_coefficient(model: Model, values: Mapping[str, float], omega: float, eps: float = 1e-3,
                      n: int = 64) -> dict:
    """c1, l1, q and p at a Hopf point λ = iω [rad/s] of ``string-tyre`` (module docstring).

    Returns:
        dict ``c1`` [1/s], ``l1``, ``q`` (|q| = 1, components ψ, Ω, q1), ``p``, ``residual`` |Δ(iω)q|.
    """
    Dm = model.extras["characteristic_matrix"]
    lam = 1j * float(omega)
    Delta = Dm(values, lam)
    q = _null(Delta)
    q = q / np.linalg.norm(q)
    p = _null(Delta.T)
    h = 1e-6 * max(1.0, abs(lam))
    dDelta = (Dm(values, lam + h) - Dm(values, lam - h)) / (2 * h)
    p = p / (p @ dDelta @ q)
    res = float(np.linalg.norm(Delta @ q))

    Mex = model.extras["memory_torque_exact"]

    def K_mem(u: np.ndarray) -> float:
        """C(u, u, u) of M_memory along the real history u(θ) = Re(u e^{iωθ}) (u complex 3-vector)."""
        w = float(omega)

        def F(e):
            psi = lambda tau: e * np.real(u[0] * np.exp(-1j * w * tau))
            dpsi = lambda tau: e * np.real(1j * w * u[0] * np.exp(-1j * w * tau))
            q1 = lambda tau: e * np.real(u[2] * np.exp(-1j * w * tau))
            dq1 = lambda tau: e * np.real(1j * w * u[2] * np.exp(-1j * w * tau))
            return Mex(values, psi, dpsi, q1, dq1, n=n)

        K1 = (F(2 * eps) - 2 * F(eps)) / eps ** 3
        K2 = (F(4 * eps) - 2 * F(2 * eps)) / (2 * eps) ** 3
        return (4 * K1 - K2) / 3

    BC = model.directional_derivatives_function()
    x0 = np.zeros(3)
    uv = model.u_vector()
    pv = model.p_vector(values)

    def K_ode(u: np.ndarray) -> np.ndarray:
        ur = np.real(u)
        return np.array(BC(x0, uv, pv, ur, ur, ur)[1]).ravel()

    # ∂Ω′/∂M_memory from the declaration (the functional enters the Ω row linearly)
    f = model.rhs_function()
    iM = len(model.inputs) + list(model.functionals).index("M_memory")
    e1 = np.zeros_like(uv)
    e1[iM] = 1.0
    dOm_dM = float(np.array(f(x0, e1, pv)).ravel()[1] - np.array(f(x0, 0 * e1, pv)).ravel()[1])

    def K_all(u):
        out = K_ode(u)
        out[1] += dOm_dM * K_mem(u)
        return out

    a, b = q.real + 0j, q.imag + 0j
    # the ODE rows act on the state at θ = 0: u = a or b there; the memory on the histories
    # Re(a e^{iωθ})... — so use the complex vectors a = q, b = −i q (Re(b e^{iωθ}) = Im(q e^{iωθ}))
    a, b = q, -1j * q
    Ka, Kb, Kp, Km = K_all(a), K_all(b), K_all(a + b), K_all(a - b)
    Caab = (Kp - Km - 2 * Kb) / 6
    Cabb = (Kp + Km - 2 * Ka) / 6
    C3 = Ka + Cabb + 1j * (Caab + Kb)
    c1 = 0.5 * complex(p @ C3)
    return {"c1": c1, "l1": c1.real / float(omega), "q": q, "p": p, "residual": res}


def hopf_normal_form(model: Model | str, vary: str, near: float, params=None, *, options=None) -> HopfResult:
    """The Hopf point of ``vary`` nearest ``near`` (Newton on D(iω) = 0, :func:`.locate.locate_hopf`) and
    its normal form from the exact nonlinear model (module docstring).

    Returns:
        HopfResult in physical time (``omega`` [rad/s], ``c1`` [1/s], ``dlambda`` [1/s per unit of
        ``vary``]), ``amplitude_coefficient`` for ψ [rad / sqrt(unit of vary)].

    Raises:
        ParameterError, AnalysisError: bad input; no Hopf point found.
    """
    model = get_model(model) if isinstance(model, str) else model
    for key in ("memory_torque_exact", "characteristic_matrix"):
        if key not in model.extras:
            raise ParameterError(f"model {model.name} has no extras['{key}']; the exact-memory Hopf normal form "
                                 f"needs it")
    opts = dict(options or {})
    bad = [k for k in opts if k not in ("eps", "degenerate_tol")]
    if bad:
        raise ParameterError(f"option '{bad[0]}' is not an option of the exact-memory Hopf normal form "
                             f"(options: eps, degenerate_tol)")
    cr = locate_hopf(model, vary, near, params)
    vals = model.resolve({**dict(params or {}), vary: cr.value})
    T = float(cr.extra["time_scale"])
    w = cr.omega / T
    r = cubic_coefficient(model, vals, w, eps=float(opts.get("eps", 1e-3)))
    dlam = complex(cr.extra["dlambda"]) / T           # per second per unit of vary
    rc = r["c1"].real
    if not math.isfinite(rc):
        raise AnalysisError(f"the cubic coefficient at {vary} = {cr.value:g} is not finite")
    tol = float(opts.get("degenerate_tol", 1e-5))
    # |Re c1| below tol·|c1|: zero within the accuracy of the numerical third derivative (~1e-7
    # relative), as on the border l = a + σ, where the model is exactly degenerate (docstring)
    crit = "degenerate" if abs(rc) <= tol * abs(r["c1"]) else "supercritical" if rc < 0 else "subcritical"
    if crit == "degenerate":
        A, side = math.nan, "undetermined"
    else:
        A = 2 * abs(r["q"][0]) * math.sqrt(abs(dlam.real / rc)) if dlam.real != 0 else math.nan
        side = "above" if dlam.real / rc < 0 else "below"
    return HopfResult(model.name, vary, float(cr.value), float(w), r["c1"], r["l1"], crit, dlam, A, side,
                      model.line(vary, params).report(cr.value), normalisation=NORMALISATION,
                      extra={"residual_Delta_q": r["residual"], "q": r["q"], "p": r["p"],
                             "time_unit": "s", "crossing": cr.to_dict() if hasattr(cr, "to_dict") else None})


def criticality_at(model: Model, points, params=None, *, degenerate_tol: float = 1e-5) -> list[str]:
    """"subcritical" / "supercritical" / "degenerate" at boundary points of a chart, each a dict
    with the chart's two parameter names and ``omega_over_alpha`` (ω/α, the backend's frequency
    on the curves): ω = (ω/α)·α rad/s, c1 by :func:`cubic_coefficient` (no Newton: the point is
    already on D(iω) = 0 to the curve's accuracy)."""
    out = []
    for pt in points:
        over = {k: float(v) for k, v in pt.items() if k != "omega_over_alpha"}
        vals = model.resolve({**dict(params or {}), **over})
        alpha = float(model.extras["linear_dde"](vals)["alpha"])
        c1 = cubic_coefficient(model, vals, float(pt["omega_over_alpha"]) * alpha)["c1"]
        rc = c1.real
        out.append("degenerate" if abs(rc) <= degenerate_tol * abs(c1) else
                   "supercritical" if rc < 0 else "subcritical")
    return out
