r"""Model ``delay-tyre-eq17``: the paper's own DDE (17), the memory tyre with the contact window fixed.

Stépán (1998), Sec. 5, turns the PDE (12)–(13) into a DDE by changing the variable of integration
in the torque (11) from the caster coordinate x to the delay τ with Eqs. (14) and (16), and then
integrates over the **fixed** window τ ∈ [0, T], T = 2a/v (θ = −τ/T ∈ [−1, 0]).  The exact window
is history dependent: the trailing edge x = −a belongs to the delay τ_E solving (14) with x = −a,
τ_E = T only to first order (``delay-tyre`` is the exact model, which keeps the moving window).
This model is Eq. (17) as the paper writes it: the fixed window, the integrand expanded to third
order.  Its linear part equals the exact model's (the window moves only at second order), its
cubic is different, and so is the criticality of the Hopf bifurcations (the first lobe is
supercritical here and subcritical in the exact model; see ``tests/test_delay_tyre_eq17.py``).

Derivation (ours; the copy of the paper we have prints f and g partly illegibly)
-------------------------------------------------------------------------------
With ψ = ψ(t), y = ψ(t + θ), y′ = ψ′(t + θ) (′ = d/d(t/T)), w = ψ − y, s = vτ = −2aθ, m = L − 1,
u = L − 1 − 2θ, Eqs. (14), (15) and (16) read, divided by a (resp. by v):

    (l − x)/a   = A = −2θ cos ψ + m cos w,                                            (14)
    q/a         = B = −2θ sin ψ + m sin w,                                            (15)
    −(dx/dτ)/v  = C = cos ψ − (m/2) y′ sin w,                                          (16)

(ψ̇(t − τ)(l − a)/v = y′ m/2 because v T = 2a).  The torque (11) with dx = −(dx/dτ) dτ over
the fixed window is M = −c ∫_0^T (l − x) q (−dx/dτ) dτ = −2a³c ∫_{−1}^{0} A B C dθ, and dividing
I_A ψ̈ = M + M_damping by I_A α² = 2a³c(L² + 1/3) gives V²ψ″ = −(1/(L²+1/3)) ∫ A B C dθ + damping.
To first order A B C = u (u ψ − m y) and ∫u² dθ = L² + 1/3: the linear part of ``delay-tyre``
(same D(λ)).  To third order (sympy-checkable; the test checks it numerically against the
untruncated A B C, :func:`fixed_window_integrand`)

    A B C |₃ = −u(sψ³ + m w³)/6 − (sψ² + m w²)(sψ + m w)/2 − u(sψ + m w)(ψ²/2 + (m/2) y′ w),

whose θ-integral, divided by L² + 1/3, sorts into (k = (L − 1)/(L² + 1/3))

    V²ψ″ + ψ − (7/6) ψ³ = k ( ∫_{−1}^{0} (L − 1 − 2θ) y dθ + f(ψ_t) + g(ψ_t, ψ′_t) ),          (17)

    f = −(5/2) ψ² ∫ (L−1−2θ) y dθ + 2ψ ∫ (L−1−θ) y² dθ − (1/3) ∫ (2L−2−θ) y³ dθ,
    g =  (1/2) ψ² ∫ (L−1−2θ)² y′ dθ − ψ ∫ (L−1−θ)(L−1−2θ) y y′ dθ + ((L−1)/2) ∫ (L−1−2θ) y² y′ dθ,

all integrals over θ ∈ [−1, 0].  (The ψ³ term: the part of −A B C|₃ with y = y′ = 0 integrates
to (7/6)(L² + 1/3)ψ³; every other term carries the factor m = L − 1.)

Where the derivation and our print differ
-----------------------------------------
* Left side: the print shows "V² 7 ψ(t) + ψ(t) 6 ψ³(t)", which we read as V²ψ̈ + ψ − (7/6)ψ³:
  agrees (signs are lost throughout our copy).
* f, first term: printed "5/2 ψ²(t) ∫(L−1−2θ)ψ(t+θ)dθ" without a legible sign; derived −5/2.
* f, second term: printed 2ψ(t)∫(L−1−θ)ψ²(t+θ)dθ: agrees.
* f, third term: printed "∫(L θ)ψ³(t+θ)dθ" (kernel illegible, no factor); derived
  −(1/3)∫(2L − 2 − θ)ψ³(t+θ)dθ.
* g, first and second terms: agree with the print (which writes "(l 1 2θ)" for (L − 1 − 2θ) and
  loses the dots on ψ̇).
* g, third term: printed factor (L − 1), derived (L − 1)/2.
The Hopf coefficients of this model at L = 2 and 3 agree with DDE-BIFTOOL's normal-form extension
run on Eq. (17) by a peer (l1 = −0.731 and −0.766, three digits; the test), which supports the
derived form.

Damping and everything else
---------------------------
The tread damping is the exact model's (its moment is an integral over x that does not involve the
window): −κVψ′ − κV(2L/(L² + 1/3)) sin ψ.  Parameters, aliases (L, V, κ) and states (ψ, Ω) are
``delay-tyre``'s, taken from its declaration.  The memory torque is the functional ``M_eq17``
[N m] (the fixed-window torque to third order); it is not supplied by the exact contact memory, so
:func:`shimmy_fmu.analysis.simulate.simulate` does not run this model: simulate it with
:func:`shimmy_fmu.analysis.dde.orbits.simulate_dde` (pseudospectral method of lines of the DDE).

Extras: ``linear_dde`` (the exact model's), ``nonlinear_dde`` (this DDE in first-order form, the
integrands of f and g explicit), ``cubic_integrand`` (θ, ψ, y, y′, L) -> the integrand of f + g,
``fixed_window_integrand`` (the untruncated A B C), ``nonlinear_dde_parametric`` (f, g with the groups
(V, L, κ) as an input, built once), ``dimensionless``, ``window`` = "fixed".
"""

from __future__ import annotations

from typing import Mapping

import casadi as ca
import numpy as np

from .core import Model, ModelBuilder
from .delay_tyre import build as build_exact, dimensionless, linear_dde

DESCRIPTION = ("Paper's Eq. (17): memory tyre with the contact window held fixed at [-1, 0] and the memory "
               "torque truncated at third order (Stepan 1998, Sec. 5)")


def cubic_integrand(theta, psi0, y, dy, L):
    """The integrand of f + g in (17): ∫_{−1}^{0} of this is f(ψ_t) + g(ψ_t, ψ′_t) (module docstring).

    Works on floats, numpy arrays and CasADi expressions.

    Args:
        theta: θ ∈ [−1, 0].  psi0: ψ(t).  y: ψ(t+θ).  dy: ψ′(t+θ) (d/d(t/T)).  L: l/a.
    """
    u = L - 1 - 2 * theta
    r = L - 1 - theta
    f = -2.5 * psi0 ** 2 * u * y + 2 * psi0 * r * y ** 2 - (2 * L - 2 - theta) * y ** 3 / 3
    g = (0.5 * psi0 ** 2 * u * u - psi0 * r * u * y + 0.5 * (L - 1) * u * y * y) * dy
    return f + g


def fixed_window_integrand(theta, psi0, y, dy, L, lib=ca):
    """A·B·C of the module docstring, untruncated: V²ψ″ = −∫_{−1}^{0} A B C dθ / (L² + 1/3) + damping.

    Args:
        theta, psi0, y, dy, L: as :func:`cubic_integrand`.  lib: ``casadi`` or ``numpy`` (sin, cos).
    """
    m = L - 1
    w = psi0 - y
    A = -2 * theta * lib.cos(psi0) + m * lib.cos(w)
    B = -2 * theta * lib.sin(psi0) + m * lib.sin(w)
    C = lib.cos(psi0) - 0.5 * m * dy * lib.sin(w)
    return A * B * C


def nonlinear_dde(values: Mapping[str, float]) -> dict[str, object]:
    """DDE (17) with the fixed window, to third order, first-order form x = (ψ, ψ′), time t/T.

    x′ = f(x(t), [], ∫_{−1}^{0} g(θ, x(t), x(t+θ)) dθ) with g = ((L−1−2θ) ψ(t+θ), integrand of f + g).

    Args:
        values: resolved physical parameters (SI).

    Returns:
        dict as ``delay-tyre``'s ``nonlinear_dde`` (``n``, ``delays`` = [], ``tau`` = 1, ``f``, ``g``,
        ``state_names``, ``time_scale``, ``alpha``).
    """
    dl = dimensionless(values)
    f, g = _dde_functions(dl["V"], dl["L"], dl["kappa"])
    return {"n": 2, "delays": [], "tau": 1.0, "f": f, "g": g, "state_names": ("psi", "psi_prime"),
            "time_scale": dl["T"], "alpha": dl["alpha"]}


def _dde_functions(V, L, kap, P=None):
    """f and g of :func:`nonlinear_dde` at the groups (V, L, κ): floats or the entries of the symbol P
    (then f and g take P as their last input)."""
    k = (L - 1) / (L * L + 1 / 3)
    N2 = L * L + 1 / 3
    x0 = ca.SX.sym("x0", 2)
    xd = ca.SX.sym("xd", 0)
    integ = ca.SX.sym("I", 2)
    th = ca.SX.sym("theta")
    xth = ca.SX.sym("xth", 2)
    psi, om = x0[0], x0[1]
    acc = (-kap * V * om - kap * V * (2 * L / N2) * ca.sin(psi) - psi + 7.0 / 6.0 * psi ** 3
           + k * (integ[0] + integ[1])) / (V * V)
    extra = [] if P is None else [P]
    f = ca.Function("delay_tyre_eq17_f", [x0, xd, integ] + extra, [ca.vertcat(om, acc)])
    g = ca.Function("delay_tyre_eq17_g", [th, x0, xth] + extra,
                    [ca.vertcat((L - 1 - 2 * th) * xth[0], cubic_integrand(th, psi, xth[0], xth[1], L))])
    return f, g


def nonlinear_dde_parametric() -> dict[str, object]:
    """:func:`nonlinear_dde` with the groups P = (V, L, κ) as a last input of f and g (built once)."""
    P = ca.SX.sym("P", 3)
    f, g = _dde_functions(P[0], P[1], P[2], P)
    return {"n": 2, "delays": [], "tau": 1.0, "f": f, "g": g,
            "groups": lambda values: np.array([dimensionless(values)[k] for k in ("V", "L", "kappa")])}


def build() -> Model:
    base = build_exact()
    b = ModelBuilder("delay-tyre-eq17", DESCRIPTION, doc=__doc__, kind="dde")
    par = {}
    for p in base.parameters.values():
        par[p.name] = b.parameter(p.name, unit=p.unit, default=p.default, description=p.description, min=p.min,
                                  max=p.max, ref=p.ref, min_inclusive=p.min_inclusive,
                                  max_inclusive=p.max_inclusive)
    for al in base.aliases.values():
        b.alias(al.name, unit=al.unit, description=al.description, determines=al.determines,
                to_physical=al.to_physical, from_physical=al.from_physical, min=al.min, max=al.max,
                min_inclusive=al.min_inclusive, max_inclusive=al.max_inclusive, ref=al.ref)
    a, l, I_A, v, d = (par[k] for k in ("a", "l", "I_A", "v", "d"))
    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    M = b.functional("M_eq17", unit="N.m",
                     description="memory torque of the fixed-window DDE (17) to third order, -c int_0^T (l-x) q "
                                 "(-dx/dtau) dtau (Eqs. 11, 14-16); supplied by extras['nonlinear_dde']")
    M_damp = -d * (2 * a * l * v * ca.sin(psi) + 2 * a * (l ** 2 + a ** 2 / 3) * Omega)
    b.mode("sticking", {psi: Omega, Omega: (M + M_damp) / I_A}, aux={"M_damping": M_damp},
           description="whole contact line sticking, fixed contact window (Eq. 17)")
    b.output("M_damping", M_damp, unit="N.m", description="torque of the tread damping about the king pin")
    b.extras.update({
        "linear_dde": linear_dde,
        "dimensionless": dimensionless,
        "nonlinear_dde": nonlinear_dde,
        "nonlinear_dde_parametric": nonlinear_dde_parametric,
        "cubic_integrand": cubic_integrand,
        "fixed_window_integrand": fixed_window_integrand,
        "window": "fixed",
        "base_model": "delay-tyre",
    })
    # the exact model's closed-form chart extras (branch d11) are valid here: same linear part (the
    # backend checks them against linear_dde before use)
    from . import delay_tyre as _exact
    if hasattr(_exact, "DDE_CHART"):
        b.extras["dde_chart"] = _exact.DDE_CHART
    return b.build()
