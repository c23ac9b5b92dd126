r"""Orthogonal collocation of periodic orbits of an ODE model (the discretisation behind
:mod:`shimmy_fmu.analysis.orbits`).

A periodic orbit x(t) = x(t + T) of x' = f(x, u, p) is written in scaled time τ = t/T ∈ [0, 1] as
x'(τ) = T f(x(τ)).  The interval [0, 1] is split by a mesh 0 = τ_0 < … < τ_N = 1; on each mesh
interval x is a polynomial of degree m, represented by its values at m + 1 equally spaced nodes
(the last node of one interval is the first of the next, so x is continuous).  The unknowns are
the n (N m + 1) node values and T.  The equations (AUTO-07p, Doedel; Kuznetsov, *Elements*, Sec. 10.2)

* collocation at the m Gauss–Legendre points of every interval: x'(τ_ji) − T f(x(τ_ji)) = 0,
* periodicity x(1) − x(0) = 0,
* the integral phase condition ∫₀¹ x(τ)·x̂'(τ) dτ = 0 against a reference orbit x̂ (the previous
  orbit of a branch), evaluated with the same Gauss quadrature, which is exact for the
  polynomials of degree 2m − 1 it integrates up to the collocation error.

Gauss collocation of degree m has error O(h^m) inside intervals and O(h^{2m}) at the mesh points
(superconvergence), so with m = 4 and N = 40 the period and the Floquet multipliers of smooth
orbits are accurate to ~1e-10 relative.

The residual and its exact sparse Jacobian are built once per (model, mode, mesh, degree) as one
CasADi function (the right-hand side is mapped over all collocation points), so a Newton step is
one function call and one sparse LU factorisation.

The **monodromy matrix** comes from the same Jacobian: the collocation rows, linearised at the
orbit with T fixed, are the collocation discretisation of the variational equation
Y' = T J(x(τ)) Y; splitting their columns into the first node δx(0) (A₀) and the rest (A₁) gives
δx(1) = M δx(0) with M = −(A₁⁻¹ A₀) restricted to the last node (condensation of parameters).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

_CACHE: "weakref.WeakKeyDictionary[Any, dict]" = weakref.WeakKeyDictionary()


def _lagrange(nodes: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values and first derivatives of the Lagrange basis on ``nodes`` at points ``x``.

    Returns (L, D) of shape (len(nodes), len(x)): L[k, i] = ℓ_k(x_i), D[k, i] = ℓ_k'(x_i).
    """
    k = len(nodes)
    L = np.ones((k, len(x)))
    D = np.zeros((k, len(x)))
    for a in range(k):
        others = [b for b in range(k) if b != a]
        den = np.prod([nodes[a] - nodes[b] for b in others])
        for b in others:
            L[a] *= (x - nodes[b])
        L[a] /= den
        for c in others:
            term = np.ones(len(x))
            for b in others:
                if b != c:
                    term *= (x - nodes[b])
            D[a] += term
        D[a] /= den
    return L, D


@dataclass
class Mesh:
    """A collocation mesh: ``tau`` (N + 1 mesh points on [0, 1]) and the degree ``m``."""

    tau: np.ndarray
    m: int

    @property
    def N(self) -> int:
        return len(self.tau) - 1

    @property
    def n_nodes(self) -> int:
        return self.N * self.m + 1

    def nodes(self) -> np.ndarray:
        """Scaled times of all N m + 1 representation nodes."""
        h = np.diff(self.tau)
        s = np.arange(self.m) / self.m
        t = (self.tau[:-1, None] + h[:, None] * s[None, :]).ravel()
        return np.append(t, 1.0)

    def key(self) -> tuple:
        return (self.m, tuple(np.round(self.tau, 15)))

    @staticmethod
    def uniform(N: int, m: int) -> "Mesh":
        return Mesh(np.linspace(0.0, 1.0, N + 1), m)


class Collocation:
    """The collocation residual R(X, T; p) of one model mode on one mesh, with exact Jacobians.

    ``residual(W, P, U, r, dP)`` returns (R, dR/dW sparse, dR/dP · dP) where W = (vec X, T),
    ``X`` is n × (N m + 1) (column k = node k), ``r`` the phase weights (n × (N m + 1)), so that
    the phase condition reads Σ r ∘ X = 0.
    """

    def __init__(self, model, mode: str | None, mesh: Mesh):
        self.model = model
        self.mode = model.mode(mode).name
        self.mesh = mesh
        self.n = len(model.state_names(self.mode))
        n, m, N = self.n, mesh.m, mesh.N
        self.n_nodes = N * m + 1
        g, w = np.polynomial.legendre.leggauss(m)
        self.gauss = (g + 1) / 2
        self.gauss_w = w / 2
        s = np.arange(m + 1) / m
        Lg, Dg = _lagrange(s, self.gauss)
        h = np.diff(mesh.tau)
        nn, ng = self.n_nodes, N * m
        Lbig = np.zeros((nn, ng))
        Dbig = np.zeros((nn, ng))
        for j in range(N):
            Lbig[j * m:j * m + m + 1, j * m:(j + 1) * m] = Lg
            Dbig[j * m:j * m + m + 1, j * m:(j + 1) * m] = Dg / h[j]
        self.Lbig, self.Dbig = Lbig, Dbig
        self.qweights = (h[:, None] * self.gauss_w[None, :]).ravel()   # quadrature weights of the Gauss points
        # dense evaluation matrix for amplitudes and plots: 8 points per interval plus the end
        sd = np.linspace(0.0, 1.0, 9)[:-1]
        Ld, _ = _lagrange(s, sd)
        Edense = np.zeros((nn, N * len(sd) + 1))
        for j in range(N):
            Edense[j * m:j * m + m + 1, j * len(sd):(j + 1) * len(sd)] = Ld
        Edense[-1, -1] = 1.0
        self.Edense = Edense
        self.tau_dense = np.append((mesh.tau[:-1, None] + h[:, None] * sd[None, :]).ravel(), 1.0)
        self._fun = self._build()

    def _build(self) -> ca.Function:
        model, n, nn = self.model, self.n, self.n_nodes
        ng = self.mesh.N * self.mesh.m
        npar, nu = model.p_sym.numel(), model.u_sym.numel()
        f = model.rhs_function(self.mode)
        W = ca.MX.sym("W", n * nn + 1)
        P = ca.MX.sym("P", npar)
        U = ca.MX.sym("U", nu)
        r = ca.MX.sym("r", n, nn)
        dP = ca.MX.sym("dP", npar)
        X = ca.reshape(W[:n * nn], n, nn)
        T = W[n * nn]
        Xg = ca.mtimes(X, ca.DM(sp.csc_matrix(self.Lbig)))
        Xd = ca.mtimes(X, ca.DM(sp.csc_matrix(self.Dbig)))
        Fg = f.map(ng, "serial")(Xg, U, P)
        R = ca.vertcat(ca.vec(Xd - T * Fg), X[:, nn - 1] - X[:, 0], ca.sum1(ca.sum2(r * X)))
        return ca.Function("collocation", [W, P, U, r, dP], [R, ca.jacobian(R, W), ca.jtimes(R, P, dP)],
                           ["W", "P", "U", "r", "dP"], ["R", "J", "Rp"])

    def residual(self, W, P, U, r, dP):
        """(R, J as scipy csc, dR/dP · dP) at the given arguments."""
        R, J, Rp = self._fun(W, P, U, r, dP)
        return np.array(R).ravel(), J.sparse().tocsc(), np.array(Rp).ravel()

    # -- helpers on node values ----------------------------------------------------------
    def phase_weights(self, Xref: np.ndarray) -> np.ndarray:
        """r such that Σ r ∘ X = ∫ x(τ)·x̂'(τ) dτ by Gauss quadrature (x̂ = Xref, n × n_nodes)."""
        G = (Xref @ self.Dbig) * self.qweights[None, :]
        return G @ self.Lbig.T

    def dense(self, X: np.ndarray) -> np.ndarray:
        """The orbit on a dense grid (``tau_dense``), n × len(tau_dense)."""
        return X @ self.Edense

    def monodromy(self, J: sp.csc_matrix) -> np.ndarray:
        """Monodromy matrix from the collocation Jacobian (see the module docstring)."""
        n, nn = self.n, self.n_nodes
        rows = n * (nn - 1)
        A = J[:rows, :n * nn].tocsc()
        A0 = A[:, :n].toarray()
        A1 = A[:, n:]
        Z = spla.splu(A1.tocsc()).solve(-A0)
        return Z[-n:, :]

    def interpolate(self, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Node values n × n_nodes from samples x (n × len(t)) of one period, t scaled to [0, 1]."""
        nodes = self.mesh.nodes()
        return np.vstack([np.interp(nodes, t, xi) for xi in x])


def collocation_for(model, mode: str | None, mesh: Mesh) -> Collocation:
    """The cached :class:`Collocation` of (model, mode, mesh)."""
    per_model = _CACHE.setdefault(model, {})
    key = (model.mode(mode).name, mesh.key())
    if key not in per_model:
        per_model[key] = Collocation(model, mode, mesh)
    return per_model[key]
