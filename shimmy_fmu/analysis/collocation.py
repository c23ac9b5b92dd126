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

The model's exact CasADi right-hand side and Jacobian are mapped over all Gauss points (one
vectorised call each, built once per (model, mode, mesh)); the sparse collocation Jacobian
(Dᵀ ⊗ I) − T diag(J(x_g)) (Lᵀ ⊗ I) is assembled from them with precomputed Kronecker factors, so a
Newton step costs two function calls and one sparse LU factorisation.  (Differentiating the whole
residual as one CasADi MX graph was ~100x slower to evaluate, and expanding it to SX took ~17 s to
build for the towed wheel.)

The **monodromy matrix** comes from the same Jacobian: the collocation rows, linearised at the
orbit with T fixed, are the collocation discretisation of the variational equation
Y' = T J(x(τ)) Y; splitting their columns into the first node δx(0) (A₀) and the rest (A₁) gives
δx(1) = M δx(0) with M = −(A₁⁻¹ A₀) restricted to the last node (condensation of parameters).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from typing import Any, Mapping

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

    ``residual(W, P, U, r, dparam)`` returns (R, dR/dW sparse, dR/dμ) where W = (vec X, T),
    ``X`` is n × (N m + 1) (column k = node k, vec X node by node), ``r`` the phase weights
    (n × (N m + 1)), so that the phase condition reads Σ r ∘ X = 0.
    """

    def __init__(self, model, mode: str | None, mesh: Mesh):
        self.model = model
        self.mode = model.mode(mode).name
        self.mesh = mesh
        self.n = len(model.state_names(self.mode))
        m, N = mesh.m, mesh.N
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
        # sparse transposes for X @ L products: dense BLAS on these thin products is slow under
        # thread contention on a shared machine, and the matrices are block-sparse anyway
        self._LT = sp.csr_matrix(Lbig.T)
        self._DT = sp.csr_matrix(Dbig.T)
        self._L = sp.csr_matrix(Lbig)
        self.qweights = (h[:, None] * self.gauss_w[None, :]).ravel()   # quadrature weights of the Gauss points
        # dense evaluation matrix for amplitudes and plots: 8 points per interval plus the end
        sd = np.linspace(0.0, 1.0, 9)[:-1]
        Ld, _ = _lagrange(s, sd)
        Edense = np.zeros((nn, N * len(sd) + 1))
        for j in range(N):
            Edense[j * m:j * m + m + 1, j * len(sd):(j + 1) * len(sd)] = Ld
        Edense[-1, -1] = 1.0
        self.Edense = Edense
        self._ET = sp.csr_matrix(Edense.T)
        self.tau_dense = np.append((mesh.tau[:-1, None] + h[:, None] * sd[None, :]).ravel(), 1.0)
        self._build()

    def _build(self):
        """Mapped right-hand side and Jacobian over all Gauss points, and the constant sparse
        pieces of the collocation Jacobian."""
        n, ng = self.n, self.mesh.N * self.mesh.m
        self._ng = ng
        self._fJ: dict[str | None, ca.Function] = {}
        I = sp.identity(n, format="csr")
        self._KL = sp.kron(sp.csr_matrix(self.Lbig.T), I, format="csr")   # vec X -> vec X(Gauss points)
        self._KD = sp.kron(sp.csr_matrix(self.Dbig.T), I, format="csr")   # vec X -> vec X'(Gauss points)
        nn = self.n_nodes
        per = sp.lil_matrix((n, n * nn))
        per[:, :n] = -sp.identity(n)
        per[:, n * (nn - 1):] = sp.identity(n)
        self._per = per.tocsr()
        return None

    def _fJ_map(self, names: tuple[str, ...]) -> ca.Function:
        """(f, ∂f/∂x[, ∂f/∂(names)]) mapped over the Gauss points, as one CasADi SX function so that
        the common subexpressions are evaluated once (the declaration's exact expressions;
        equivalent to rhs_function, jacobian_function and the last output of
        parameter_jacobian_function, at about half their combined cost)."""
        if names not in self._fJ:
            m = self.model
            x, f = m.x_sym(self.mode), m.rhs_expr(self.mode)
            outs = [f, ca.jacobian(f, x)]
            if names:
                outs.append(ca.jacobian(f, ca.vertcat(*[m.parameters[k].symbol for k in names])))
            single = ca.Function("fJ", [x, m.u_sym, m.p_sym], outs)
            self._fJ[names] = single.map(self._ng, "serial")
        return self._fJ[names]

    def residual(self, W, P, U, r, dparam: Mapping[str, float] | None = None):
        """(R, dR/dW as scipy csc, dR/dμ) at W = (vec X, T).

        ``dparam`` maps physical parameter names to dp/dμ (the chain rule of the varied parameter:
        one entry, or several when an alias held fixed moves another parameter along the line);
        dR/dμ is zero without it.  The Jacobian is exact: dR/dX = (Dᵀ ⊗ I) − T diag(J(x_g)) (Lᵀ ⊗ I)
        on the collocation rows, with the CasADi Jacobian J of the model at every Gauss point."""
        n, nn, ng = self.n, self.n_nodes, self._ng
        W = np.asarray(W, float)
        X = W[:n * nn].reshape(nn, n).T
        T = float(W[n * nn])
        Xg = (self._LT @ X.T).T
        dparam = {k: d for k, d in (dparam or {}).items() if d != 0}
        names = tuple(sorted(dparam))
        out = self._fJ_map(names)(Xg, U, P)
        F = np.array(out[0])
        Jg = np.array(out[1]).reshape(n, ng, n).transpose(1, 0, 2)  # J_g[i, j]
        C = (self._DT @ X.T).T - T * F
        R = np.concatenate([C.T.ravel(), X[:, -1] - X[:, 0], [float(np.sum(r * X))]])
        BD = sp.bsr_matrix((Jg, np.arange(ng), np.arange(ng + 1)), shape=(n * ng, n * ng)).tocsr()
        dC = self._KD - T * (BD @ self._KL)
        top = sp.hstack([dC, sp.csr_matrix(-F.T.reshape(-1, 1))])
        per = sp.hstack([self._per, sp.csr_matrix((n, 1))])
        ph = sp.csr_matrix(np.append(np.asarray(r).T.ravel(), 0.0)[None, :])
        J = sp.vstack([top, per, ph], format="csc")
        Rp = np.zeros(len(R))
        if names:
            Fp = np.array(out[2]).reshape(n, ng, len(names)) @ np.array([dparam[k] for k in names])
            Rp[:n * ng] = -T * Fp.T.ravel()
        return R, J, Rp

    # -- helpers on node values ----------------------------------------------------------
    def phase_weights(self, Xref: np.ndarray) -> np.ndarray:
        """r such that Σ r ∘ X = ∫ x(τ)·x̂'(τ) dτ by Gauss quadrature (x̂ = Xref, n × n_nodes)."""
        G = (self._DT @ np.asarray(Xref).T).T * self.qweights[None, :]
        return (self._L @ G.T).T

    def dense(self, X: np.ndarray) -> np.ndarray:
        """The orbit on a dense grid (``tau_dense``), n × len(tau_dense)."""
        return (self._ET @ np.asarray(X).T).T

    def monodromy(self, J: sp.csc_matrix) -> np.ndarray:
        """Monodromy matrix from the collocation Jacobian (see the module docstring)."""
        n, nn = self.n, self.n_nodes
        rows = n * (nn - 1)
        A = J[:rows, :n * nn].tocsc()
        A0 = A[:, :n].toarray()
        A1 = A[:, n:]
        Z = spla.splu(A1.tocsc()).solve(-A0)
        return Z[-n:, :]

    def evaluate(self, X: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """The piecewise polynomial with node values X (n × n_nodes) at scaled times ``tau`` in [0, 1]."""
        tau = np.clip(np.asarray(tau, float), 0.0, 1.0)
        m = self.mesh.m
        j = np.clip(np.searchsorted(self.mesh.tau, tau, side="right") - 1, 0, self.mesh.N - 1)
        h = np.diff(self.mesh.tau)
        s = (tau - self.mesh.tau[j]) / h[j]
        L, _ = _lagrange(np.arange(m + 1) / m, s)          # (m+1) × len(tau)
        idx = j[None, :] * m + np.arange(m + 1)[:, None]   # node index of each basis function
        return np.einsum("kt,nkt->nt", L, np.asarray(X)[:, idx])

    def adapted_mesh(self, X: np.ndarray) -> Mesh:
        """A mesh of the same size that equidistributes the collocation error estimate of X.

        As in AUTO-07p (after de Boor): the m-th derivative of the degree-m polynomial is constant
        on each interval; its jumps between neighbouring intervals estimate the (m+1)-th
        derivative d_j, and the error of interval j scales as h_j^{m+1} |d_j|, so the new mesh
        equidistributes ∫ |d|^{1/(m+1)} dτ.  States are scaled by their range over the orbit; a
        floor of 5 % of the largest density keeps every region resolved."""
        m, N = self.mesh.m, self.mesh.N
        h = np.diff(self.mesh.tau)
        s = np.arange(m + 1) / m
        lead = np.array([math.factorial(m) / np.prod([s[k] - s[q] for q in range(m + 1) if q != k])
                         for k in range(m + 1)])
        X = np.asarray(X)
        scale = np.maximum(np.ptp(X, axis=1), 1e-12 * (1 + np.max(np.abs(X))))
        idx = np.arange(N)[:, None] * m + np.arange(m + 1)[None, :]
        c = np.einsum("k,njk->nj", lead, X[:, idx]) / h[None, :] ** m / scale[:, None]   # n × N
        jump = (np.roll(c, -1, axis=1) - c) / (0.5 * (h + np.roll(h, -1)))[None, :]       # between j, j+1
        d = 0.5 * (np.linalg.norm(jump, axis=0) + np.linalg.norm(np.roll(jump, 1, axis=1), axis=0))
        rho = d ** (1.0 / (m + 1))
        if not np.all(np.isfinite(rho)) or np.max(rho) <= 0:
            return self.mesh
        rho = np.maximum(rho, 0.05 * np.max(rho))
        cum = np.concatenate([[0.0], np.cumsum(rho * h)])
        new = np.interp(np.linspace(0.0, cum[-1], N + 1), cum, self.mesh.tau)
        new[0], new[-1] = 0.0, 1.0
        return Mesh(new, m)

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
