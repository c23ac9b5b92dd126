r"""Closed forms shared by several test files, derived from the paper (the tread damping: from our declared
model) independently of the code under test.

**Rigid wheel, Eq. (3)** (with the square root our copy of the paper lost): the undamped
rolling wheel loses stability at the caster length l_cr = R √(3 m_w / (2 m_c)), whatever v and s
(derivation: the hand linearisation in ``equations/rigid_wheel.py``'s docstring; its Routh–Hurwitz
condition is checked against the symbolic report in ``tests/test_rigid_wheel.py``).

**Delay tyre, linear DDE (17)** (time in units of T = 2a/v; V = v/(2aα), L = l/a).  Linearising the
travelling wave (14)–(15): a tip laid τ ago sits at x = a − vτ with q = vτ ψ(t) + (l − a)(ψ(t) − ψ(t − τ));
inserting in (11), ∫(l − x)² dx = 2a(l² + a²/3) and dividing by I_A α² gives the paper's equation
(κ = 0).  The damping terms are our model's, not the paper's (``equations/delay_tyre.py``: a
Kelvin–Voigt tread, moment M_d = −d [2alvψ + 2a(l² + a²/3)ψ̇] linearised, κ = dα/c): divided by
I_A α² they are −κVψ′ and −κV·2L/(L² + 1/3) ψ.  Together

    V²ψ'' + κVψ' + (1 + 2κVL/(L² + 1/3)) ψ = k ∫_{−1}^{0} (L − 1 − 2θ) ψ(t + θ) dθ,
    k = (L − 1)/(L² + 1/3),

and with ∫e^{λθ}dθ = (1 − e^{−λ})/λ and ∫θ e^{λθ}dθ = e^{−λ}/λ − (1 − e^{−λ})/λ² (over [−1, 0]):

    D(λ) = V²λ² + κVλ + 1 + 2κVL/(L² + 1/3) − k [ (L − 1)(1 − e^{−λ})/λ − 2e^{−λ}/λ + 2(1 − e^{−λ})/λ² ].
"""

from __future__ import annotations

import math

import numpy as np


def rigid_wheel_l_cr(R: float, m_w: float, m_c: float) -> float:
    """Eq. (3): the critical caster length of the undamped rigid wheel [m]."""
    return R * math.sqrt(1.5 * m_w / m_c)


def tyre_k(L):
    """The kernel factor k = (L − 1)/(L² + 1/3) of the delay tyre's linear DDE."""
    return (L - 1) / (L * L + 1 / 3)


def tyre_D(lam, V, L, kappa=0.0):
    """The characteristic function D(λ) of the module docstring (numpy; arrays broadcast)."""
    k = tyre_k(L)
    e = np.exp(-lam)
    return (V * V * lam * lam + kappa * V * lam + 1 + kappa * V * 2 * L / (L * L + 1 / 3)
            - k * ((L - 1) * (1 - e) / lam - 2 * e / lam + 2 * (1 - e) / lam ** 2))


def tyre_linear_dde(V, L, kappa=0.0):
    """The same DDE as a :class:`~shimmy_fmu.analysis.dde.linear.LinearDDE` (used as a container of the
    coefficients written out above, not of the model's own)."""
    from shimmy_fmu.analysis.dde import linear as dl

    k = tyre_k(L)
    return dl.LinearDDE(V * V, kappa * V, 1 + kappa * V * 2 * L / (L * L + 1 / 3), 1.0, [k * (L - 1), -2 * k])


def tyre_root(lam, V, L, kappa=0.0):
    """A root of :func:`tyre_D` by Newton from ``lam`` (derivative by a complex central difference)."""
    for _ in range(60):
        h = 1e-6
        step = tyre_D(lam, V, L, kappa) / ((tyre_D(lam + h, V, L, kappa) - tyre_D(lam - h, V, L, kappa)) / (2 * h))
        lam -= step
        if abs(step) < 1e-14:
            return lam
    raise AssertionError("Newton on D did not converge")
