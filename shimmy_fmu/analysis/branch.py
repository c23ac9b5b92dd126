r"""Hopf branches in two parameters: pseudo-arclength continuation with l1 and special points.

Problem: the curve of Hopf points {(p1, p2, ω): D(iω; p1, p2) = 0} of a model, where D is

* for a DDE model (``kind == "dde"``): the characteristic function of ``extras["linear_dde"]``
  (dimensionless time t/T; ω per unit T, as the DDE backend reports it);
* for an ODE model: det(iω I − J(p)), J the exact Jacobian at the equilibrium (model time).

Method.  Two real equations (Re D, Im D) in three unknowns z = (p1, p2, ω), scaled by the start
point's magnitudes.  Keller's pseudo-arclength: the tangent t is the null vector of the 2 × 3
Jacobian [∂D/∂p1, ∂D/∂p2, i ∂D/∂λ] (oriented along the previous one, initially so that the varied
parameter moves towards ``to``); predictor z + Δs t; corrector Newton on (D = 0, t·(z − z_pred) = 0)
to |step| ≤ ``tol`` (1e-12, relative).  ∂D/∂λ is exact (closed-form kernel moments for a DDE,
det·tr((iωI − J)⁻¹) for an ODE).  ∂D/∂p is exact in the coefficients of D (D is linear in m2, m1,
m0, the kernel and the delay gains), times the coefficients' sensitivities to p by one-sided
differences of the declaration (step 1e-7 relative; they only enter Newton's Jacobian and the
tangent, never the residual).  Step control: Δs grows ×1.5 after ≤ 5 (chord) Newton iterations, halves on
failure or when the tangent turns by more than ``max_turn_deg``.  The last point lands on
p2 = ``to`` exactly (a natural-parameter corrector).

l1 at every point.  DDE: the characteristic-matrix formula of :mod:`.dde.hopf` (same normalisation,
q_ψ = 1, p Δ′(iω) q = 1), evaluated by a structure-exploiting path (:func:`dde_lyapunov`): the
derivatives of R(x_t) = f(x(0), x(−τ_j), ∫g) come from the chain rule through the small CasADi
functions f and g (their exact second and third directional derivatives, g mapped over the
Gauss–Legendre nodes), instead of differentiating the discretised functional as a whole.  Same
numbers as :func:`.dde.hopf.first_lyapunov` to rounding (test), ~30× faster.  ODE: Kuznetsov's
formula with ‖q‖ = 1 (as :mod:`.ode`).

Special points (``special_points``; each is located, not just bracketed):

* ``fold``: a turning point of the branch in p1 or in p2 (sign change of that tangent component),
  located by regula falsi inside the step, each iterate predicted by the cubic Hermite interpolant
  between the current bracket's ends and corrected onto the branch (and kept only if it stays on
  it); a ``note`` when it stops short of 1e-13, e.g. at a singular point of the branch where another
  Hopf curve crosses it (as where the delay tyre's lobes meet the L = 1 border, on which l1 = 0);
* ``bautin``: a sign change of l1 (generalised Hopf), located the same way (to |l1| < 1e-13 or a
  bracket of 1e-13; the record's ``l1`` is the value evaluated at the located point);
* ``double_hopf``: another pair of roots crosses the imaginary axis on the branch (a crossing with
  another lobe), detected as a change of the number of the *other* unstable roots (DDE: Stépán's
  count at points offset from the curve by 1e-7 along its normal; ODE: eigenvalues) and refined by
  Newton on D(iω1) = D(iω2) = 0 in (p1, p2, ω1, ω2) (a real root crossing gives ``zero_hopf``,
  bracketed only);
* ``asymptote`` (DDE, when the branch runs to p2 ≥ 4× its start): where it goes as p2 → ∞, followed
  from the last point by Newton at fixed p2 in steps p2 → 10 p2 up to 1e12·max(1, |to|) (for the
  delay tyre's lobes V → 1/(2jπ), ω → 2jπ, Eqs. 19–20; error there O(p2^{-1/2}) ≈ 1e-8).
"""

from __future__ import annotations

import cmath
import math
import time
from functools import lru_cache
from dataclasses import dataclass, field
from typing import Any, Mapping

import casadi as ca
import numpy as np

from shimmy_fmu.equations import Model, get_model
from shimmy_fmu.errors import AnalysisError, ParameterError

from .dde import linear as dl
from .dde.hopf import DDESystem, default_quad_nodes
from .results import jsonable

_DEFAULTS = {"ds": 0.02, "ds_min": 1e-9, "ds_max": 0.2, "tol": 1e-12, "max_newton": 20, "max_points": 2000,
             "max_turn_deg": 15.0, "l1": True, "special_points": True, "degenerate_tol": 1e-9, "offset": 1e-7}


# ----------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------
@dataclass
class HopfBranch:
    """A branch of Hopf points in two parameters.

    Attributes:
        model, description: the model's name and one-line description.
        names: (p1, p2): the two parameters; ``vary`` = p2 is the one driven to ``to``.
        points: list of dicts {p1: .., p2: .., "omega": .., "l1": .., "criticality": .., ...}.
        special_points: list of dicts {"kind": .., p1: .., p2: .., "omega": .., ...}.
        parameters: the fixed parameters (overrides).  time_unit: unit of ``omega``.
        status: "ok" or why the branch stopped early, with the remedy.
        extra: method, timings.
    """

    model: str
    description: str
    names: tuple[str, str]
    points: list[dict]
    special_points: list[dict]
    parameters: dict[str, float]
    time_unit: str
    status: str = "ok"
    extra: dict[str, Any] = field(default_factory=dict)

    def column(self, key: str) -> np.ndarray:
        """One column of the points, e.g. ``branch.column("L")``."""
        return np.array([p[key] for p in self.points], dtype=float)

    def to_dict(self) -> dict:
        return jsonable({"model": self.model, "model_description": self.description,
                         "parameters_varied": list(self.names), "points": self.points,
                         "special_points": self.special_points, "fixed_parameters": self.parameters,
                         "time_unit": self.time_unit, "status": self.status, **self.extra})


# ----------------------------------------------------------------------------------------------
# fast DDE normal form (chain rule through f and g)
# ----------------------------------------------------------------------------------------------
@lru_cache(maxsize=64)
def _leggauss(nq: int):
    return np.polynomial.legendre.leggauss(nq)


def _tensors(out, z):
    """CasADi expressions of the first three derivative tensors of ``out`` (no) in ``z`` (nz), stacked
    as (J, H, T) with H = ∂vec(J)/∂z and T = ∂vec(H)/∂z (reshape in Fortran order to [o, i, j(, l)])."""
    J = ca.jacobian(out, z)
    H = ca.jacobian(ca.vec(J), z)
    T = ca.jacobian(ca.vec(H), z)
    return J, H, T


class LyapunovEvaluator:
    """The first Lyapunov coefficient of a DDE family at many points, derivative tensors built once.

    The family is a dict as a model's ``extras["nonlinear_dde"]`` (then P is empty) or
    ``extras["nonlinear_dde_parametric"]()`` (f and g take the parameter vector P as their last
    input).  The derivative tensors of f (in its inputs) and of g (in (x(0), x(t+θ))) are CasADi
    functions of (z, P), differentiated once; each evaluation is two CasADi calls (g mapped over the
    Gauss–Legendre nodes) and complex numpy algebra for the formula of
    :func:`shimmy_fmu.analysis.dde.hopf.first_lyapunov` (same normalisation, q[0] = 1,
    p Δ′(iω) q = 1, same nodes).
    """

    def __init__(self, system: Mapping[str, Any]):
        f, g = system["f"], system.get("g")
        self.n = n = int(system["n"])
        self.delays = np.asarray(system.get("delays", ()), float)
        self.m = m = len(self.delays)
        self.tau = float(system.get("tau", 0.0))
        self.xs = np.zeros(n) if system.get("x_star") is None else np.asarray(system["x_star"], float).ravel()
        npar = f.size1_in(3) * f.size2_in(3) if f.n_in() > 3 else 0
        P = ca.SX.sym("P", npar)
        extra = [P] if npar else []
        self.npar = npar
        if g is not None:
            tt, zg = ca.SX.sym("t"), ca.SX.sym("z", 2 * n)
            gout = g(tt, zg[:n], zg[n:], *extra)
            self.k = int(gout.numel())
            self._gT = ca.Function("gT", [tt, zg, P], [gout] + list(_tensors(gout, zg)))
        else:
            self.k = 0
            self._gT = None
        self._gmaps: dict[int, ca.Function] = {}
        nu = n + n * m + self.k
        zu = ca.SX.sym("u", nu)
        fout = f(zu[:n], zu[n:n + n * m], zu[n + n * m:], *extra)
        self._fT = ca.Function("fT", [zu, P], list(_tensors(fout, zu)))
        self.nu = nu

    def __call__(self, omega: float, P=(), quad_nodes: int | None = None) -> dict:
        """c1, l1, q, p at the Hopf frequency ``omega`` for parameters P (see class docstring).

        Raises:
            AnalysisError: iω is not a characteristic root.
        """
        n, m, k, delays, xs = self.n, self.m, self.k, self.delays, self.xs
        P = np.asarray(P, float).ravel()
        nq = int(quad_nodes or default_quad_nodes(omega, self.tau if k else 0.0))
        if k:
            xg, wg = _leggauss(nq)
            th, w = self.tau * (xg - 1) / 2, self.tau * wg / 2
            if nq not in self._gmaps:
                self._gmaps[nq] = self._gT.map(nq)
            G, Jg, Hg, Tg = (np.array(M) for M in self._gmaps[nq](
                th[None, :], np.tile(np.concatenate([xs, xs])[:, None], (1, nq)), np.tile(P[:, None], (1, nq))))
            nz = 2 * n
            Jg = Jg.reshape((k, nz, nq), order="F")
            Hg = Hg.reshape((k, nz, nz, nq), order="F")
            Tg = Tg.reshape((k, nz, nz, nz, nq), order="F")
            Istar = G @ w
        else:
            th, w, Istar = np.zeros(0), np.zeros(0), np.zeros(0)
        nu = self.nu
        ustar = np.concatenate([xs, np.tile(xs, m), np.ravel(Istar)])
        Jf, Hf, Tf = (np.array(M) for M in self._fT(ustar, P))
        Hf = Hf.reshape((n, nu, nu), order="F")
        Tf = Tf.reshape((n, nu, nu, nu), order="F")
        fx0, fxd, fI = Jf[:, :n], Jf[:, n:n + n * m], Jf[:, n + n * m:]

        def hist(v, lam):
            """The history v e^{λθ}: (f-input direction without the integral, node matrix (2n, nq))."""
            v = np.asarray(v, complex)
            xd = np.concatenate([v * np.exp(-lam * t) for t in delays]) if m else np.zeros(0, complex)
            nodes = np.vstack([np.tile(v[:, None], (1, nq)), v[:, None] * np.exp(lam * th)[None, :]]) if k else None
            return np.concatenate([v, xd]), nodes

        if k:   # the quadrature weights folded in once; contractions as matrix-vector products
            nz = 2 * n
            Jw = (Jg * w).reshape(k, nz * nq)
            Hw = (Hg * w).reshape(k, nz * nz * nq)
            Tw = (Tg * w).reshape(k, nz * nz * nz * nq)

        def DI(h):
            return Jw @ h[1].reshape(-1) if k else np.zeros(0, complex)

        def gB(h1, h2):
            if not k:
                return np.zeros(0, complex)
            return Hw @ (h1[1][:, None, :] * h2[1][None, :, :]).reshape(-1)

        def gC(h1, h2, h3):
            if not k:
                return np.zeros(0, complex)
            return Tw @ (h1[1][:, None, None, :] * h2[1][None, :, None, :] * h3[1][None, None, :, :]).reshape(-1)

        def u_of(h):
            return np.concatenate([h[0], DI(h)])

        def zI(v):
            return np.concatenate([np.zeros(n + n * m, complex), v])

        def Bf(a, b):
            return np.einsum("oij,i,j->o", Hf, a, b)

        def BR(h1, h2):
            return Bf(u_of(h1), u_of(h2)) + (fI @ gB(h1, h2) if k else 0)

        def CR(h1, h2, h3):
            u1, u2, u3 = u_of(h1), u_of(h2), u_of(h3)
            out = np.einsum("oijl,i,j,l->o", Tf, u1, u2, u3)
            if k:
                out = out + Bf(u1, zI(gB(h2, h3))) + Bf(u2, zI(gB(h1, h3))) + Bf(u3, zI(gB(h1, h2)))
                out = out + fI @ gC(h1, h2, h3)
            return out

        Jg0 = np.einsum("kin,n->ki", Jg[:, :n, :], w) if k else None

        def Delta(lam, deriv=0):
            A = fx0.astype(complex) if deriv == 0 else np.zeros((n, n), complex)
            for j, t in enumerate(delays):
                A = A + fxd[:, j * n:(j + 1) * n] * (np.exp(-lam * t) * (-t) ** deriv)
            if k:
                G1 = np.einsum("kin,n->ki", Jg[:, n:, :], w * np.exp(lam * th) * th ** deriv)
                A = A + fI @ (G1 + (Jg0 if deriv == 0 else 0))
            return (lam if deriv == 0 else 1.0) * np.eye(n) - A

        lam = 1j * omega
        Dl = Delta(lam)
        U, S, Vh = np.linalg.svd(Dl)
        if S[-1] > 1e-6 * (np.linalg.norm(Dl, 2) + omega):
            raise AnalysisError(f"i*omega = {omega:.12g}i is not a characteristic root (smallest singular value "
                                f"{S[-1]:.3g}); locate the Hopf point first")
        q = np.conj(Vh[-1])
        q = q / q[0] if abs(q[0]) > 1e-8 * np.linalg.norm(q) else q / np.linalg.norm(q)
        p = np.conj(U[:, -1])
        p = p / (p @ Delta(lam, 1) @ q)
        phi, phib = hist(q, lam), hist(np.conj(q), -lam)
        h20 = np.linalg.solve(Delta(2 * lam), BR(phi, phi))
        h11 = np.linalg.solve(Delta(0.0), BR(phi, phib))
        c1 = 0.5 * p @ (CR(phi, phi, phib) + 2 * BR(phi, hist(h11, 0.0)) + BR(phib, hist(h20, 2 * lam)))
        return {"c1": complex(c1), "l1": float(c1.real / omega), "q": q, "p": p, "quad_nodes": nq}


def dde_lyapunov(system: Mapping[str, Any] | DDESystem, omega: float, quad_nodes: int | None = None) -> dict:
    """First Lyapunov coefficient of a DDE at a Hopf point (:class:`LyapunovEvaluator`, one point).

    Args:
        system: a :class:`~shimmy_fmu.analysis.dde.hopf.DDESystem` or its dict (a model's
            ``extras["nonlinear_dde"](values)``).
        omega: the Hopf frequency (iω a root; checked: σ_min(Δ(iω)) ≤ 1e-6 (‖Δ‖ + ω)).
        quad_nodes: Gauss–Legendre nodes (default as first_lyapunov).

    Returns:
        dict ``c1``, ``l1``, ``q``, ``p``, ``quad_nodes``.

    Raises:
        AnalysisError: iω is not a root.
    """
    if isinstance(system, DDESystem):
        system = {"n": system.n, "f": system.f, "delays": system.delays, "g": system.g, "tau": system.tau,
                  "x_star": system.x_star}
    return LyapunovEvaluator(system)(omega, (), quad_nodes)


# ----------------------------------------------------------------------------------------------
# characteristic functions of the two model kinds
# ----------------------------------------------------------------------------------------------
class _DDEChar:
    time_unit = "T (the model's time_scale); omega is per unit T, omega_over_alpha = omega/(alpha T)"

    def __init__(self, model: Model, names, params):
        for key in ("linear_dde",):
            if key not in model.extras:
                raise ParameterError(f"model {model.name} has no extras['{key}']; a DDE Hopf branch needs it")
        self.model, self.names, self.params = model, names, dict(params)
        self.has_nf = "nonlinear_dde" in model.extras
        self._lyap = None

    def values(self, p1, p2):
        return self.model.resolve({**self.params, self.names[0]: p1, self.names[1]: p2})

    def coeffs(self, p1, p2):
        d = self.model.extras["linear_dde"](self.values(p1, p2))
        return dl.from_dict(d, self.model.name), d

    @staticmethod
    def _cvec(dd):
        return np.concatenate([[dd.m3, dd.m2, dd.m1, dd.m0], dd.kernel, [b for b, _ in dd.delays]])

    @staticmethod
    def _basis(dd, lam):
        """∂D/∂(m3, m2, m1, m0, kernel_j, b_i) at λ (D is linear in them)."""
        M = _DDEChar._moments(complex(lam), dd.tau, len(dd.kernel) - 1)
        return np.concatenate([[lam ** 3, lam * lam, lam, 1.0], -np.asarray(M, complex),
                               [-np.exp(-lam * t) for _, t in dd.delays]])

    @staticmethod
    def _moments(lam: complex, tau: float, jmax: int) -> list[complex]:
        """M_j(λ) = ∫_{−τ}^0 θ^j e^{λθ} dθ, j = 0..jmax, by the recurrence M_j = (0^j − (−τ)^j e^{−λτ} −
        j M_{j−1})/λ (integration by parts; scalar, stable for |λτ| ≥ 1, the Hopf frequencies here);
        :func:`~shimmy_fmu.analysis.dde.linear.moments` below that (series, no cancellation)."""
        if abs(lam * tau) < 1.0:
            return [complex(x) for x in dl.moments(complex(lam), tau, jmax)]
        e = cmath.exp(-lam * tau)
        out = [(1 - e) / lam]
        for j in range(1, jmax + 1):
            out.append((-((-tau) ** j) * e - j * out[-1]) / lam)
        return out

    def _D(self, dd, lam, deriv=False):
        """D(λ) (and D′(λ)) of the coefficients, the closed form of LinearDDE.D/dD, scalar and fast."""
        k = dd.kernel
        M = self._moments(lam, dd.tau, len(k) - (0 if deriv else 1))
        D = ((dd.m3 * lam + dd.m2) * lam + dd.m1) * lam + dd.m0 - sum(float(k[j]) * M[j] for j in range(len(k)))
        for b, t in dd.delays:
            D -= b * cmath.exp(-lam * t)
        if not deriv:
            return D
        dD = (3 * dd.m3 * lam + 2 * dd.m2) * lam + dd.m1 - sum(float(k[j]) * M[j + 1] for j in range(len(k)))
        for b, t in dd.delays:
            dD += b * t * cmath.exp(-lam * t)
        return D, dD

    def F(self, z):
        dd, _ = self.coeffs(z[0], z[1])
        return self._D(dd, 1j * z[2])

    def FJ(self, z):
        """(D, [∂D/∂p1, ∂D/∂p2, ∂D/∂ω])."""
        dd, _ = self.coeffs(z[0], z[1])
        lam = 1j * z[2]
        basis = self._basis(dd, lam)
        J = np.zeros(3, complex)
        c0 = self._cvec(dd)
        for i in range(2):
            # one-sided difference of the coefficients (relative error ~1e-7: it enters only Newton's
            # Jacobian and the tangent, never the residual, so the points keep the 1e-12 tolerance)
            h = 1e-7 * max(abs(z[i]), 1e-3)
            zp = list(z[:2])
            zp[i] += h
            try:
                J[i] = basis @ (self._cvec(self.coeffs(*zp)[0]) - c0) / h
            except ParameterError:
                zp[i] -= 2 * h
                J[i] = basis @ (c0 - self._cvec(self.coeffs(*zp)[0])) / h
        Dv, dD = self._D(dd, lam, deriv=True)
        J[2] = 1j * dD
        return Dv, J

    def info(self, z):
        _, d = self.coeffs(z[0], z[1])
        T, alpha = float(d.get("time_scale", 1.0)), float(d.get("alpha", 1.0 / float(d.get("time_scale", 1.0))))
        return {"omega_over_alpha": z[2] / (alpha * T)}

    def normal_form(self, z):
        if not self.has_nf and "memory_torque_exact" in self.model.extras:
            # string-tyre: c1 from the exact memory (dde.string_hopf, seconds, |q| = 1), rescaled to
            # q_psi = 1 (c1 ~ |q|^2) and to the dimensionless time (c1 ~ 1/time): l1 = Re c1/omega
            from .dde import string_hopf
            vals = self.values(z[0], z[1])
            T = float(self.model.extras["linear_dde"](vals).get("time_scale", 1.0))
            r = string_hopf.cubic_coefficient(self.model, vals, float(z[2]) / T)
            c1 = complex(r["c1"]) / abs(r["q"][0]) ** 2 * T
            return c1.real / float(z[2]), c1
        if not self.has_nf:
            return math.nan, complex(math.nan)
        vals = self.values(z[0], z[1])
        par = self.model.extras.get("nonlinear_dde_parametric")
        if par is not None:     # the derivative tensors are built once per branch
            if self._lyap is None:
                self._par = par()
                self._lyap = LyapunovEvaluator(self._par)
            r = self._lyap(float(z[2]), self._par["groups"](vals))
        else:
            r = dde_lyapunov(self.model.extras["nonlinear_dde"](vals), float(z[2]))
        return r["l1"], r["c1"]

    def other_counts(self, Z, normals, offset):
        """Unstable counts at points offset from the branch along its normal, both sides in one call
        of Stépán's count; the smaller of the two is the count of the other roots."""
        dds = [self.coeffs(z[0] + sgn * offset * nv[0], z[1] + sgn * offset * nv[1])[0]
               for sgn in (1.0, -1.0) for z, nv in zip(Z, normals)]
        nd = max((len(d.delays) for d in dds), default=0)
        b = np.zeros((len(dds), nd))
        t = np.zeros((len(dds), nd))
        for i, d in enumerate(dds):
            for j, (bb, tt) in enumerate(d.delays):
                b[i, j], t[i, j] = bb, tt
        cnt, _ = dl.count_unstable([d.m2 for d in dds], [d.m1 for d in dds], [d.m0 for d in dds],
                                   [d.tau for d in dds], np.array([d.kernel for d in dds]), b, t,
                                   m3=[d.m3 for d in dds])
        cnt = np.asarray(cnt, int)
        return np.minimum(cnt[:len(Z)], cnt[len(Z):])   # the stable side of the curve: the other roots only

    def second_frequency(self, z):
        """Frequencies of other near-roots on the axis at z: local minima of |D(iω)| away from ω."""
        dd, _ = self.coeffs(z[0], z[1])
        wmax = dd.freq_bound() * 1.05
        ws = np.linspace(1e-3, wmax, 4000)
        mag = np.abs(dd.D(1j * ws))
        idx = [i for i in range(1, len(ws) - 1) if mag[i] <= mag[i - 1] and mag[i] <= mag[i + 1]
               and abs(ws[i] - z[2]) > 0.05 * z[2]]
        return [float(ws[i]) for i in sorted(idx, key=lambda i: mag[i])]


class _ODEChar:
    def __init__(self, model: Model, names, params):
        self.model, self.names, self.params = model, names, dict(params)
        self.f = model.rhs_function()
        self.Jf = model.jacobian_function()
        self.BC = model.directional_derivatives_function()
        self.u = model.u_vector()
        self.x_guess = model.x_vector()
        self.time_unit = "s (the model's time)"

    def values(self, p1, p2):
        return self.model.resolve({**self.params, self.names[0]: p1, self.names[1]: p2})

    def point(self, p1, p2):
        vals = self.values(p1, p2)
        p = self.model.p_vector(vals)
        x = self.x_guess
        r = np.array(self.f(x, self.u, p)).ravel()
        if not np.all(np.abs(r) <= 1e-14 * (1 + np.abs(x))):
            x = self.model.equilibrium(vals, None, x)
        return p, x, np.array(self.Jf(x, self.u, p))

    def F(self, z):
        _, _, A = self.point(z[0], z[1])
        return complex(np.linalg.det(1j * z[2] * np.eye(len(A)) - A))

    def FJ(self, z):
        _, _, A = self.point(z[0], z[1])
        n = len(A)
        M = 1j * z[2] * np.eye(n) - A
        d = complex(np.linalg.det(M))
        J = np.zeros(3, complex)
        # adjugate by the SVD (M is singular on the branch): adj M = det(U) det(Vh) Vh^H diag(Π_{j≠i} σ_j) U^H
        U, S, Vh = np.linalg.svd(M)
        cof = np.array([np.prod(np.delete(S, i)) for i in range(n)])
        Minv_adj = np.linalg.det(U) * np.linalg.det(Vh) * (Vh.conj().T * cof) @ U.conj().T
        for i in range(2):
            h = 1e-6 * max(abs(z[i]), 1e-3)
            zp, zm = list(z[:2]), list(z[:2])
            zp[i] += h
            zm[i] -= h
            dA = (self.point(*zp)[2] - self.point(*zm)[2]) / (2 * h)
            J[i] = -np.trace(Minv_adj @ dA)
        J[2] = 1j * np.trace(Minv_adj)
        return d, J

    def info(self, z):
        return {}

    def normal_form(self, z):
        p, x0, A = self.point(z[0], z[1])
        ev, V = np.linalg.eig(A)
        kq = int(np.argmin(np.abs(ev - 1j * z[2])))
        q = V[:, kq] / np.linalg.norm(V[:, kq])
        evl, W = np.linalg.eig(A.conj().T)
        w = W[:, int(np.argmin(np.abs(evl + 1j * z[2])))]
        pv = w / np.conj(np.conj(w) @ q)
        n = len(x0)

        def B(a, b):
            def r(u, v):
                return np.array(self.BC(x0, self.u, p, u, v, np.zeros_like(u))[0]).ravel()
            return r(a.real, b.real) - r(a.imag, b.imag) + 1j * (r(a.real, b.imag) + r(a.imag, b.real))

        def C(a, b, c):
            out = np.zeros(n, complex)
            for ua, fa in ((a.real, 1), (a.imag, 1j)):
                for vb, fb in ((b.real, 1), (b.imag, 1j)):
                    for wc, fc in ((c.real, 1), (c.imag, 1j)):
                        if np.any(ua) and np.any(vb) and np.any(wc):
                            out += fa * fb * fc * np.array(self.BC(x0, self.u, p, ua, vb, wc)[1]).ravel()
            return out
        om = float(ev[kq].imag)
        h11 = -np.linalg.solve(A, B(q, np.conj(q)))
        h20 = np.linalg.solve(2j * om * np.eye(n) - A, B(q, q))
        c1 = 0.5 * np.conj(pv) @ (C(q, q, np.conj(q)) + 2 * B(q, h11) + B(np.conj(q), h20))
        return float(c1.real / om), complex(c1)

    def other_counts(self, Z, normals, offset):
        out = []
        for z in Z:
            ev = np.linalg.eigvals(self.point(z[0], z[1])[2])
            ev = ev[np.argsort(np.abs(ev - 1j * z[2]))][1:]     # drop the critical root
            ev = ev[np.argsort(np.abs(ev + 1j * z[2]))][1:]     # and its conjugate
            out.append(int(np.sum(ev.real > 1e-9 * max(1.0, z[2]))))
        return np.array(out)

    def second_frequency(self, z):
        ev = np.linalg.eigvals(self.point(z[0], z[1])[2])
        ev = ev[np.abs(np.abs(ev.imag) - z[2]) > 1e-6 * max(1.0, z[2])]
        ev = ev[ev.imag >= 0]
        return [float(e.imag) for e in sorted(ev, key=lambda e: abs(e.real))]


# ----------------------------------------------------------------------------------------------
# continuation
# ----------------------------------------------------------------------------------------------
def _null(Jr: np.ndarray) -> np.ndarray:
    """Unit null vector of a 2×3 (or m×(m+1)) real matrix."""
    return np.linalg.svd(Jr)[2][-1]


class _Cont:
    def __init__(self, ch, scale, opts):
        self.ch, self.s, self.o = ch, np.asarray(scale, float), opts

    def resid(self, y):
        z = y * self.s
        Fv, J = self.ch.FJ(z)
        Jr = np.array([(J * self.s).real, (J * self.s).imag])
        return np.array([Fv.real, Fv.imag]), Jr

    def tangent(self, y, prev=None):
        _, Jr = self.resid(y)
        t = _null(Jr)
        if prev is not None and t @ prev < 0:
            t = -t
        return t

    def F(self, y):
        Fv = self.ch.F(y * self.s)
        return np.array([Fv.real, Fv.imag])

    def correct(self, yp, t, fix=None, Jr=None):
        """Newton on (D = 0, t·(y − yp) = 0) or, with ``fix`` = (index, value), on y[index] = value.

        Chord iterations: the Jacobian ``Jr`` (given, e.g. the previous point's, or evaluated at yp) is
        refreshed only when the chord iteration stops contracting."""
        y = yp.copy()
        if fix is None:
            row = t
        else:
            row = np.zeros(3)
            row[fix[0]] = 1.0
        prev = math.inf
        tol = self.o["tol"] * max(1.0, np.max(np.abs(y if fix is None else np.delete(y, fix[0]))))
        for it in range(1, int(self.o["max_newton"]) + 1):
            try:
                if Jr is None:
                    r, Jr = self.resid(y)
                else:
                    r = self.F(y)
            except (ParameterError, ZeroDivisionError, OverflowError, np.linalg.LinAlgError, AnalysisError):
                return None, it
            rhs = row @ (y - yp) if fix is None else y[fix[0]] - fix[1]
            try:
                step = np.linalg.solve(np.vstack([Jr, row]), -np.append(r, rhs))
            except np.linalg.LinAlgError:
                return None, it
            if not np.all(np.isfinite(step)):
                return None, it
            y = y + step
            size = np.max(np.abs(step))
            if size <= tol:
                return y, it
            if size > 0.3 * prev:     # not contracting fast: a fresh Jacobian next time
                Jr = None
            prev = size
        return None, int(self.o["max_newton"])


def _criticality(l1, c1, tol):
    if not math.isfinite(l1):
        return "unknown"
    if abs(c1.real) <= tol * abs(c1):
        return "degenerate"
    return "subcritical" if l1 > 0 else "supercritical"


def hopf_branch(model: Model | str, start: Mapping[str, float], vary: str, to: float,
                params: Mapping[str, float] | None = None, *, options: Mapping[str, Any] | None = None
                ) -> HopfBranch:
    """Continue the Hopf branch through ``start`` in two parameters, with l1 and special points.

    Args:
        model: any model (ODE or DDE), by object or name.
        start: the two parameters with a point near the Hopf curve, e.g. ``{"V": 0.2185, "L": 2}``;
            ``vary`` must be one of them (the other is the free one).  Give ``"omega"`` too (the
            unit of the result's omega) to select a lobe; otherwise Newton starts from the local
            minima of |D(iω)| (smallest first) and takes the first point within 5 % of ``start``'s
            free parameter, else the nearest converged one.
        vary: the parameter driven from its start value to ``to``.
        to: the end value of ``vary``.
        params: the other parameters, fixed.
        options: ``ds`` (0.02, initial step in scaled arclength), ``ds_min``, ``ds_max`` (0.2), ``tol``
            (1e-12), ``max_newton``, ``max_points`` (2000), ``max_turn_deg`` (15), ``l1`` (True),
            ``special_points`` (True), ``degenerate_tol`` (1e-9).

    Returns:
        :class:`HopfBranch` (status "ok" when ``to`` was reached).

    Raises:
        ParameterError: bad names, values or options.  AnalysisError: no Hopf point near ``start``.
    """
    m = get_model(model) if isinstance(model, str) else model
    opts = dict(_DEFAULTS)
    for k, v in dict(options or {}).items():
        if k not in _DEFAULTS:
            raise ParameterError(f"option '{k}' is not an option of hopf_branch (options: {', '.join(_DEFAULTS)})")
        opts[k] = v
    start = dict(start)
    w0 = start.pop("omega", None)
    if len(start) != 2 or vary not in start:
        raise ParameterError(f"start {dict(start)} must give exactly two parameters, one of them '{vary}' "
                             f"(e.g. --from V=0.2185,L=2 --vary L)")
    free = next(k for k in start if k != vary)
    names = (free, vary)
    params = dict(params or {})
    for nm in names:
        if nm in params:
            raise ParameterError(f"parameter '{nm}' is varied on the branch and also fixed (-p); give it once")
        m.line(nm, params)
    try:
        to = float(to)
    except (TypeError, ValueError):
        raise ParameterError(f"--to {to!r} is not a number") from None
    if not math.isfinite(to):
        raise ParameterError(f"--to {to!r} is not a finite number")
    m.resolve({**params, free: float(start[free]), vary: to})   # the end value must be admissible
    ch = _DDEChar(m, names, params) if m.kind == "dde" else _ODEChar(m, names, params)
    t_start = time.perf_counter()

    # -- the first point: Newton in (free, ω) at fixed vary, from frequency candidates --------------
    p1, p2 = float(start[free]), float(start[vary])
    cands = [float(w0)] if w0 is not None else ch.second_frequency([p1, p2, -1.0])[:12]
    if not cands:
        raise AnalysisError(f"no candidate Hopf frequency at {free}={p1:g}, {vary}={p2:g} (model {m.name}); "
                            f"give 'omega' in start")
    scale = np.array([max(abs(p1), 1e-3), max(abs(p2), 1e-3), max(cands[0], 1e-3)])
    best = None
    for wc in cands:
        cont = _Cont(ch, np.array([scale[0], scale[1], max(wc, 1e-3)]), opts)
        y0 = np.array([p1, p2, wc]) / cont.s
        y, _ = cont.correct(y0, None, fix=(1, y0[1]))
        if y is not None and y[2] > 0:
            z = y * cont.s
            d = abs(z[0] - p1) / scale[0]
            if best is None or d < best[0]:
                best = (d, z)
            if d < 0.05:      # candidates come smallest |D(iω)| first: a close one is the one
                break
    if best is None:
        raise AnalysisError(f"no Hopf point found near {free}={p1:g} at {vary}={p2:g} for model {m.name} (Newton on "
                            f"D(i omega) = 0 in ({free}, omega) did not converge); start closer to the boundary or "
                            f"give 'omega'")
    z = best[1]
    cont = _Cont(ch, np.array([max(abs(z[0]), 1e-3), max(abs(z[1]), 1e-3), max(z[2], 1e-3)]), opts)
    y = z / cont.s
    direction = 1.0 if to >= z[1] else -1.0
    t = cont.tangent(y)
    if t[1] * direction < 0:
        t = -t
    target = to / cont.s[1]

    Y, T = [y.copy()], [t.copy()]
    Jcur = cont.resid(y)[1]
    ds = float(opts["ds"])
    status = "ok"
    cos_max = math.cos(math.radians(float(opts["max_turn_deg"])))
    while True:
        if len(Y) >= int(opts["max_points"]):
            status = (f"stopped after max_points = {opts['max_points']} points at {vary} = {Y[-1][1] * cont.s[1]:.6g} "
                      f"before reaching {to:g}; give options max_points larger")
            break
        yp = y + ds * t
        last = (yp[1] - target) * direction >= 0
        if last:
            yn, it = cont.correct(y + t * (target - y[1]) / t[1] if abs(t[1]) > 1e-12 else yp, t, fix=(1, target),
                                  Jr=Jcur)
        else:
            yn, it = cont.correct(yp, t, Jr=Jcur)
        ok = yn is not None
        if ok:
            try:
                Jn = cont.resid(yn)[1]
                tn = _null(Jn)
                tn = tn if tn @ t >= 0 else -tn
            except (ParameterError, AnalysisError, np.linalg.LinAlgError):
                ok = False
        if ok and tn @ t < cos_max and not last:
            ok = False
        if not ok:
            ds *= 0.5
            if ds < float(opts["ds_min"]):
                status = (f"stopped at {vary} = {y[1] * cont.s[1]:.6g}: the corrector failed down to ds_min = "
                          f"{opts['ds_min']:g} (a singular point of the branch or the parameter bounds); try "
                          f"options ds smaller or start beyond it")
                break
            continue
        y, t, Jcur = yn, tn, Jn
        Y.append(y.copy())
        T.append(t.copy())
        if last:
            break
        if it <= 5:     # chord iterations: 5 is fast convergence
            ds = min(ds * 1.5, float(opts["ds_max"]))
    Z = np.array(Y) * cont.s
    t_cont = time.perf_counter() - t_start

    # -- l1 along the branch --------------------------------------------------------------------------
    tol = float(opts["degenerate_tol"])
    L1 = np.full(len(Z), math.nan)
    C1 = np.full(len(Z), complex(math.nan), dtype=complex)
    if opts["l1"]:
        for i, zz in enumerate(Z):
            try:
                L1[i], C1[i] = ch.normal_form(zz)
            except (AnalysisError, np.linalg.LinAlgError) as exc:
                status = f"l1 failed at point {i} ({exc})" if status == "ok" else status
    t_l1 = time.perf_counter() - t_start - t_cont
    points = []
    for i, zz in enumerate(Z):
        pt = {free: float(zz[0]), vary: float(zz[1]), "omega": float(zz[2]), "l1": float(L1[i]),
              "criticality": _criticality(L1[i], C1[i], tol)}
        pt.update(ch.info(zz))
        points.append(pt)

    # -- special points ---------------------------------------------------------------------------------
    specials: list[dict] = []
    if opts["special_points"] and len(Z) > 1:
        specials = _special_points(ch, cont, Y, T, L1, names, opts, to, direction)
    elapsed = time.perf_counter() - t_start
    return HopfBranch(m.name, m.description, names, points, specials, params, ch.time_unit, status,
                      extra={"method": "pseudo-arclength continuation of D(i omega; p1, p2) = 0 in (p1, p2, omega), "
                                       "tangent predictor, Newton corrector; l1 by the characteristic-matrix formula "
                                       "(q_psi = 1)" if m.kind == "dde" else
                                       "pseudo-arclength continuation of det(i omega I - J) = 0 in (p1, p2, omega); "
                                       "l1 by Kuznetsov's formula (|q| = 1)",
                             "normalisation": "q[0] = 1, p Delta'(i omega) q = 1 (as hopf)" if m.kind == "dde"
                             else "Kuznetsov, |q| = 1 (as hopf)",
                             "timing_s": {"continuation": t_cont, "l1": t_l1, "total": elapsed},
                             "points_per_second": len(Z) / elapsed if elapsed > 0 else math.inf})


def _special_points(ch, cont, Y, T, L1, names, opts, to, direction) -> list[dict]:
    out = []
    s = cont.s

    def record(kind, y, extra=None):
        z = y * s
        d = {"kind": kind, names[0]: float(z[0]), names[1]: float(z[1]), "omega": float(z[2])}
        d.update(ch.info(z))
        d.update(extra or {})
        out.append(d)

    def locate(i, g, gi0, gi1):
        """Regula falsi (Illinois) for g(y) = 0 on the step Y[i] -> Y[i+1].  The predictor of an iterate
        is the cubic Hermite interpolant (points and unit tangents) between the two current bracket
        ends, both corrected points of the branch, so it sharpens as the bracket shrinks (error
        O(bracket⁴)); the corrector works in the hyperplane normal to the interpolant's tangent.  An
        iterate is accepted only if it stays on the followed branch: its tangent within ~8° of the
        interpolant's (near a crossing with another curve of D = 0 Newton can land on that one, and
        at such a singular point the tangent is undefined); else the bracket's midpoint is tried.
        Returns (y, note): note is None when it converged (|g| < 1e-13 or the bracket ends 1e-13
        apart in scaled units); else y is the secant zero of g on the chord between the bracket's ends
        (error O(bracket²)), and the note says so with the bracket's length."""
        A = [Y[i], T[i], gi0, gi0]     # bracket ends: point, unit tangent (along the branch), g scaled, g
        B = [Y[i + 1], T[i + 1], gi1, gi1]
        fwd = T[i]                     # the branch's direction (it turns by < max_turn_deg per step)
        y, side = Y[i + 1], 0
        note = "not converged in 60 regula falsi steps"

        def herm(v):
            ya, yb = A[0], B[0]
            h = float(np.linalg.norm(yb - ya))
            d = np.sign(A[1] @ (yb - ya)) or 1.0      # the ends swap in the iteration: tangents along A -> B
            m0, m1 = d * h * A[1], d * h * B[1]
            p = ((2 * v - 3) * v * v + 1) * ya + ((v - 2) * v + 1) * v * m0 + (3 - 2 * v) * v * v * yb + (v - 1) * v * v * m1
            dp = 6 * v * (v - 1) * ya + ((3 * v - 4) * v + 1) * m0 + 6 * v * (1 - v) * yb + (3 * v - 2) * v * m1
            return p, dp / np.linalg.norm(dp)

        def on_branch(v):
            yp, tp = herm(v)
            yc, _ = cont.correct(yp, tp)
            if yc is None:
                return None, None
            try:
                tc = cont.tangent(yc, tp)
            except (ParameterError, AnalysisError, np.linalg.LinAlgError):
                return None, None
            if tc @ tp < 0.99:
                return None, None
            return yc, (tc if tc @ fwd >= 0 else -tc)      # g sees the tangent oriented along the branch

        for _ in range(60):
            v = A[2] / (A[2] - B[2])          # the secant zero, as a fraction of the bracket A -> B
            yc, tc = on_branch(v)
            if yc is None:      # off the branch or no convergence (a singular point near): bisect instead
                v = 0.5
                yc, tc = on_branch(v)
            if yc is None:
                w = A[3] / (A[3] - B[3])       # the unscaled g: the secant zero on the chord
                y = A[0] + w * (B[0] - A[0])
                note = (f"secant zero between the two closest iterates on the branch, "
                        f"{float(np.linalg.norm(B[0] - A[0])):.1e} apart (scaled units): closer in, the corrector "
                        f"leaves the branch or fails (a singular point of the branch, e.g. where another Hopf "
                        f"curve crosses it)")
                break
            y = yc
            gc = g(yc, tc)
            if abs(gc) < 1e-13 or float(np.linalg.norm(B[0] - A[0])) < 1e-13:
                note = None
                break
            if gc * B[2] < 0:          # the zero is between the new point and B: B becomes A
                A, B = B, [yc, tc, gc, gc]
                side = -1
            else:                       # between A and the new point; A kept twice running: halve its g
                B = [yc, tc, gc, gc]
                if side == 1:
                    A[2] *= 0.5
                side = 1
        return y, note

    # folds in either parameter
    for comp in (0, 1):
        for i in range(len(Y) - 1):
            if T[i][comp] * T[i + 1][comp] < 0:
                y, note = locate(i, lambda y, t: t[comp], T[i][comp], T[i + 1][comp])
                record("fold", y, {"parameter": names[comp], **({"note": note} if note else {})})
    # Bautin: l1 sign changes (steps with an l1 that failed are skipped, not the whole branch; a
    # point where l1 is exactly 0 is the Bautin point itself when l1 changes sign across it)
    def l1_of(y, t=None):
        return ch.normal_form(y * s)[0]
    for i in range(len(Y) - 1):
        a, b = L1[i], L1[i + 1]
        if not (math.isfinite(a) and math.isfinite(b)):
            continue
        note = None
        if a * b < 0:
            y, note = locate(i, l1_of, a, b)
        elif b == 0 and i + 2 < len(Y) and a * L1[i + 2] < 0:
            y = Y[i + 1]
        else:
            continue
        # the l1 evaluated at the located point (0 to the locator's tolerance, ~1e-13), not a nominal 0
        record("bautin", y, {"l1": float(l1_of(y)), **({"note": note} if note else {})})
    # double Hopf: other roots crossing the axis
    Z = np.array(Y) * s
    normals = []
    for t in T:
        nv = np.array([-t[1] * s[0], t[0] * s[1]])   # normal in (p1, p2), physical units
        nv = nv / max(np.linalg.norm(nv / s[:2]), 1e-300)
        normals.append(nv)
    try:
        cnt = ch.other_counts(Z, normals, float(opts["offset"]))
    except (ParameterError, AnalysisError):
        cnt = None
    if cnt is not None:
        for i in range(len(Y) - 1):
            if cnt[i] != cnt[i + 1]:
                pt = _double_hopf(ch, Z[i], Z[i + 1])
                if pt is not None:
                    zdh, w2 = pt
                    d = {"kind": "double_hopf", names[0]: float(zdh[0]), names[1]: float(zdh[1]),
                         "omega": float(zdh[2]), "omega2": float(w2)}
                    d.update({k + "_2" if k in ("omega_over_alpha",) else k: v
                              for k, v in ch.info([zdh[0], zdh[1], w2]).items()})
                    d.update(ch.info(zdh))
                    out.append(d)
                else:
                    zz = Z[i + 1]
                    out.append({"kind": "zero_hopf_or_unresolved", names[0]: float(zz[0]), names[1]: float(zz[1]),
                                "omega": float(zz[2]), "note": "the count of other unstable roots changes here; "
                                                                "no second Hopf frequency converged"})
    # asymptote of a DDE branch as the varied parameter grows without bound
    if isinstance(ch, _DDEChar) and direction > 0 and Z[-1][1] >= 4 * max(abs(Z[0][1]), 1e-300):
        # the branch heads for large p2: follow it there in steps p2 -> 10 p2 (each Newton from the
        # previous point, so the limit found is this branch's), then solve at p2 = big
        big = 1e12 * max(1.0, abs(to))
        zb, p2 = Z[-1], Z[-1][1]
        while zb is not None and p2 < big:
            p2 = min(10 * p2, big)
            zb = _fixed_p2_point(ch, zb[0], p2, zb[2])
        if zb is not None:
            d = {"kind": "asymptote", names[0]: float(zb[0]), names[1]: "inf", "omega": float(zb[2]),
                 "note": f"limit of the branch as {names[1]} -> inf (the Hopf point at {names[1]} = {big:.3g})"}
            d.update(ch.info(zb))
            out.append(d)
    return out


def _fixed_p2_point(ch, p1, p2, w, maxit=200):
    """Newton in (p1, ω) on D(iω; p1, p2) = 0 at fixed p2 (nearly singular at an asymptote: many
    iterations allowed)."""
    x = np.array([p1, w], float)
    A, prev = None, math.inf
    for _ in range(maxit):
        try:
            if A is None:      # chord iterations: a fresh Jacobian only when they stop contracting
                Fv, J = ch.FJ([x[0], p2, x[1]])
                A = np.array([[J[0].real, J[2].real], [J[0].imag, J[2].imag]])
            else:
                Fv = ch.F([x[0], p2, x[1]])
        except (ParameterError, AnalysisError, np.linalg.LinAlgError):
            return None
        try:
            step = np.linalg.solve(A, -np.array([Fv.real, Fv.imag]))
        except np.linalg.LinAlgError:
            return None
        x = x + step
        size = np.max(np.abs(step))
        if size > 0.3 * prev:
            A = None
        prev = size
        # the root is nearly double there (linear convergence, steps ~ rounding): stop on the residual
        if abs(Fv) < 1e-14 or np.max(np.abs(step) / np.maximum(np.abs(x), 1e-3)) < 1e-13:
            return np.array([x[0], p2, x[1]])
    return None


def _double_hopf(ch, za, zb):
    """Newton on D(iω1) = D(iω2) = 0 in (p1, p2, ω1, ω2) from the bracket [za, zb]."""
    z = 0.5 * (np.asarray(za) + np.asarray(zb))
    for w2 in ch.second_frequency(list(z))[:6]:
        x = np.array([z[0], z[1], z[2], w2], float)
        sc = np.maximum(np.abs(x), 1e-3)
        for _ in range(30):
            try:
                F1, J1 = ch.FJ([x[0], x[1], x[2]])
                F2, J2 = ch.FJ([x[0], x[1], x[3]])
            except (ParameterError, AnalysisError, np.linalg.LinAlgError):
                break
            A = np.array([[J1[0].real, J1[1].real, J1[2].real, 0], [J1[0].imag, J1[1].imag, J1[2].imag, 0],
                          [J2[0].real, J2[1].real, 0, J2[2].real], [J2[0].imag, J2[1].imag, 0, J2[2].imag]])
            try:
                step = np.linalg.solve(A * sc, -np.array([F1.real, F1.imag, F2.real, F2.imag])) * sc
            except np.linalg.LinAlgError:
                break
            x = x + step
            if np.max(np.abs(step / sc)) < 1e-12:
                if abs(x[3] - x[2]) > 1e-6 * x[2] and x[3] > 0:
                    lo, hi = np.minimum(za[:2], zb[:2]), np.maximum(za[:2], zb[:2])
                    span = hi - lo + 1e-6 * np.abs(hi)
                    if np.all(x[:2] >= lo - span) and np.all(x[:2] <= hi + span):
                        return np.array([x[0], x[1], x[2]]), float(x[3])
                break
    return None


__all__ = ["HopfBranch", "hopf_branch", "dde_lyapunov", "LyapunovEvaluator"]
