r"""Model ``delay-tyre-mol``: method-of-lines discretisation of the memory tyre's PDE (Stépán 1998, Sec. 5).

The same physics as ``delay-tyre`` (rigid carcass, σ = 0, the whole contact line sticking; see
that module for the derivation), written as the coupled integro-partial differential equations
(11)–(13) and discretised in x on the contact line, so that it becomes an ordinary CasADi ODE
model (kind "ode") that every ODE tool of the package can analyse: the second method for the
DDE's spectrum and Hopf coefficients.

Equations (caster frame, x ∈ [−a, a], leading edge x = a):

    ψ̇ = Ω,
    I_A Ω̇ = M_contact + M_damping,     M_contact = −c ∫_{−a}^{a} (l − x) q dx                (11)
    q_t = v sin ψ + (l − x) Ω + q_x (v cos ψ − q Ω),     q(a, t) = 0                        (12, 13)
    M_damping = −d ∫_{−a}^{a} (l − x) (v sin ψ + (l − x) Ω) dx   (Kelvin–Voigt tread, as delay-tyre)

Discretisation: **Chebyshev collocation** (spectral).  Nodes x_j = a cos(jπ/n), j = 0 … n; the
inflow boundary x_0 = a carries the boundary condition q_0 = 0 (imposed strongly: it is not a
state), the states are q_j = q(x_j, t), j = 1 … n (x_n = −a is the outflow end, where the PDE is
collocated like every interior node).  q_x at the nodes is the derivative of the degree-n
interpolant (the Chebyshev differentiation matrix, Trefethen, *Spectral Methods in MATLAB*,
ch. 6), and the integrals use the Clenshaw–Curtis weights on the same nodes (exact for the
interpolant; exact for the damping integrand, a quadratic).  For the analytic solutions of the
linearised problem (q(x) ~ exponentials in x) the error decays spectrally, faster than any power
of 1/n; n must resolve the travelling wave: roughly n ≳ ω T/2 + 10 with ω T = (ω/α)/V, so n = 32
(the registered default) serves V ≳ 0.05, and V = 0.02 needs n ≈ 40–50.  Collocation of the
advection term also has spurious, strongly damped eigenvalues (real parts of order −n² v/a):
the model is stiff; use an implicit integrator (or a step ≲ a/(v n²)).

Variables: states ``psi`` [rad], ``Omega`` [rad/s], ``q_1`` … ``q_n`` [m] (q at x_1 … x_n,
from the leading edge backwards; ``extras["x"]`` holds the nodes x_1 … x_n [m] as a function of
a, see below).  Outputs ``M_contact``, ``M_damping`` [N m], ``q_trailing`` = q(−a) [m].
Parameters and aliases are those of ``delay-tyre`` (a, l, c, I_A, v, d; L, V, kappa), taken from
its declaration, not restated.

``build(n)`` builds the model for any grid size n >= 4 (the registry uses ``DEFAULT_N`` = 32);
``extras``: ``n``, ``nodes`` (Chebyshev nodes on [−1, 1], x = a·nodes, j = 1 … n), ``weights``
(Clenshaw–Curtis weights on [−1, 1] for j = 0 … n), ``order`` ("spectral").
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from shimmy_fmu.errors import ParameterError

from .spectral import chebyshev
from .core import Model, ModelBuilder

DEFAULT_N = 32


def build(n: int = DEFAULT_N) -> Model:
    """The method-of-lines model on n + 1 Chebyshev nodes (n states q_1 … q_n).

    Args:
        n: polynomial degree in x, integer >= 4.

    Raises:
        ParameterError: for a bad n.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 4:
        raise ParameterError(f"delay-tyre-mol: grid size n = {n!r} is not an integer >= 4; give e.g. n={DEFAULT_N}")
    n = int(n)
    from .delay_tyre import build as build_delay_tyre

    base = build_delay_tyre()
    b = ModelBuilder("delay-tyre-mol", f"Memory tyre as a PDE on the contact line, Chebyshev method of lines "
                     f"(n = {n}) (Stépán 1998, Sec. 5, Eqs. 11-13)", doc=__doc__, kind="ode")
    par = b.parameters_of(base)
    a, l, c, I_A, v, d = (par[k] for k in ("a", "l", "c", "I_A", "v", "d"))
    psi = b.state("psi", unit="rad", description="caster angle")
    Omega = b.state("Omega", unit="rad/s", description="caster angular velocity")
    xs, D, w = chebyshev(n)
    q = [b.state(f"q_{j}", unit="m", description=f"lateral deformation of the tread at x = {xs[j]:.6g} a "
                 f"(Chebyshev node {j} of {n} from the leading edge)") for j in range(1, n + 1)]
    qv = ca.vertcat(0, *q)                  # q_0 = 0: the boundary condition (13) at x_0 = a
    x = a * xs                              # nodes in metres (symbolic in a)
    qx = ca.mtimes(ca.DM(D), qv) / a
    sp, cp = ca.sin(psi), ca.cos(psi)
    M_contact = -c * a * sum(float(w[j]) * (l - x[j]) * qv[j] for j in range(1, n + 1))
    M_damp = -d * a * sum(float(w[j]) * (l - x[j]) * (v * sp + (l - x[j]) * Omega) for j in range(n + 1))
    rhs = {psi: Omega, Omega: (M_contact + M_damp) / I_A}   # state order: psi, Omega, q_1 ... q_n
    for j in range(1, n + 1):
        rhs[q[j - 1]] = v * sp + (l - x[j]) * Omega + qx[j] * (v * cp - q[j - 1] * Omega)
    b.mode("sticking", rhs, aux={"M_contact": M_contact, "M_damping": M_damp},
           description="whole contact line sticking, PDE (12)-(13) by Chebyshev collocation")
    b.output("M_contact", M_contact, unit="N.m", description="torque of the tread forces about the king pin (Eq. 11)")
    b.output("M_damping", M_damp, unit="N.m", description="torque of the tread damping about the king pin")
    b.output("q_trailing", q[-1], unit="m", description="lateral deformation at the trailing edge x = -a")
    b.extras.update({"n": n, "nodes": xs[1:].copy(), "weights": w.copy(), "order": "spectral",
                     "base_model": "delay-tyre"})
    return b.build()
