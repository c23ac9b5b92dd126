r"""Linear scalar retarded DDEs with a polynomial distributed kernel: characteristic function,
pseudospectral spectrum, Newton polish and Stépán's root counting.

The equation (dimensionless time, ``′ = d/dt``)::

    m3 ψ‴(t) + m2 ψ″(t) + m1 ψ′(t) + m0 ψ(t) = ∫_{−τ}^{0} g(θ) ψ(t+θ) dθ + Σ_i b_i ψ(t − τ_i),
    g(θ) = Σ_j kernel[j] θ^j,

is retarded when m3 > 0 (third order), m3 = 0, m2 > 0 (second order) or m3 = m2 = 0, m1 > 0
(first order).  ``m3`` (default 0) serves the stretched-string tyre (``string-tyre``), whose
characteristic function times the relaxation factor (σλ + v) is of this form; every method below
takes it, except Stépán's vectorised counting formula (second order only: third-order points are
counted by the argument principle of :mod:`.roots`).  The discrete delay terms
(b_i, τ_i) are the hook for models with point delays (e.g. x′ = −x(t − τ): m2 = 0, m1 = 1, m0 = 0,
b = −1).

Characteristic function
-----------------------
With ψ = e^{λt}::

    D(λ) = m2 λ² + m1 λ + m0 − Σ_j kernel[j] M_j(λ) − Σ_i b_i e^{−λτ_i},
    M_j(λ) = ∫_{−τ}^{0} θ^j e^{λθ} dθ.

Integrating by parts, M_0 = (1 − e^{−λτ})/λ and M_j = −(−τ)^j e^{−λτ}/λ − (j/λ) M_{j−1} (j ≥ 1);
for |λτ| < 1 the series M_j = Σ_n λ^n/n! · (−1)^{j+n} τ^{j+n+1}/(j+n+1) avoids the cancellation.
D′(λ) = 2 m2 λ + m1 − Σ_j kernel[j] M_{j+1}(λ) + Σ_i b_i τ_i e^{−λτ_i}.

Pseudospectral spectrum (Breda, Maset, Vermiglio)
-------------------------------------------------
The first-order form y = (ψ, ψ′) has the infinitesimal generator 𝒜u = u′ on C([−τ_max, 0], R²)
with the domain condition u′(0) = A0 u(0) + ∫ K(θ) u(θ) dθ + Σ B_i u(−τ_i).  Collocating u on the
Chebyshev extremal nodes θ_k = (τ_max/2)(cos(kπ/N) − 1), k = 0..N, gives a 2(N+1) matrix: rows
k ≥ 1 are the Chebyshev differentiation matrix, row 0 the domain condition, with the kernel
integral by Clenshaw–Curtis weights on the same nodes (exact for the interpolant) and point
delays by barycentric interpolation.  Its eigenvalues converge spectrally to the rightmost
characteristic roots; each is then Newton-polished on the closed-form D and reported with its
residual |D(λ)|.  Every root with Re λ >= 0 has |λ| <= ρ (there |e^{λθ}| <= 1, so
|m2λ² + m1λ + m0| <= B0 + Σ|b_i|); collocation of degree N resolves |λ|τ up to about 2(N − 10),
and its artefacts sit near |λ|τ ≈ 1.8 N, so only the disc |λ|τ <= 1.4 N − 8 is trusted and N
starts where that disc holds 1.2 ρ.  N is doubled until the requested rightmost roots are all
*resolved* (the collocation eigenvalue lies within 1e-7 (1 + |λ|) of its polished root, and no
unresolved trusted eigenvalue lies to their right).

Root counting (Stépán, Retarded Dynamical Systems, 1989, Thm 2.19)
-------------------------------------------------------------------
For m2 > 0 let R(ω) = Re D(iω), S(ω) = Im D(iω).  By the argument principle on the right half
plane, Δ_{ω∈[0,∞)} arg D(iω) = π (n/2 − N_u) with n = 2 (the exponential terms are dominated by
m2 λ² there).  Following the curve D(iω) from ω = 0 (on the real axis, sign R(0)) to ω → ∞
(argument → π) through its crossings of the imaginary axis (the positive zeros ρ of R) gives, in
the form we use and verified against the spectrum on grids,

    N_u = [R(0) < 0] + 2 Σ_{ρ: S(ρ) < 0} ε(ρ),   ε = +1 where R decreases through ρ, −1 where it increases.

For R(0) > 0 the zeros alternate decreasing/increasing from the smallest one, and this is exactly
Stépán's n/2 − Σ_k (−1)^{k−1} sgn S(ρ_k) with ρ1 ≥ ρ2 ≥ … (n = 2).  The form above is robust:
two zeros of R missed inside one sampling interval cancel unless S changes sign between them,
which only happens next to a boundary (D(iω) ≈ 0).

Zeros of R are confined to a window: |m0 − m2 ω²| = |Re K(iω)| ≤ B(ω) with
B(ω) = min(B0, B1/ω) + Σ|b_i|, B0 = ∫|g| ≤ Σ|kernel_j| τ^{j+1}/(j+1) and, integrating by parts,
B1 = |g(0)| + |g(−τ)| + ∫|g′|.  The window is O(1/τ) wide even when 1/√m2 is large, so a few
dozen samples per point suffice; all points of a chart are processed as arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from shimmy_fmu.equations.spectral import chebyshev

from shimmy_fmu.errors import AnalysisError, ParameterError


@dataclass
class LinearDDE:
    """Coefficients of ``m3 ψ‴ + m2 ψ″ + m1 ψ′ + m0 ψ = ∫_{−tau}^0 Σ_j kernel[j] θ^j ψ(t+θ) dθ
    + Σ b ψ(t−τ_b)``.

    ``delays`` is a tuple of ``(b, tau_b)`` pairs (discrete delay terms on the right-hand side);
    ``m3`` (keyword, default 0) the third-order coefficient.
    """

    m2: float
    m1: float
    m0: float
    tau: float
    kernel: np.ndarray
    delays: tuple = field(default_factory=tuple)
    m3: float = 0.0

    def __post_init__(self):
        self.kernel = np.atleast_1d(np.asarray(self.kernel, dtype=float))
        self.delays = tuple((float(b), float(t)) for b, t in self.delays)
        self.m3 = float(self.m3)
        bad = []
        if not all(math.isfinite(x) for x in (self.m3, self.m2, self.m1, self.m0, self.tau)) or not np.all(
                np.isfinite(self.kernel)):
            bad.append(f"coefficients must be finite (m3={self.m3}, m2={self.m2}, m1={self.m1}, m0={self.m0}, "
                       f"tau={self.tau}, kernel={list(self.kernel)})")
        if self.m3 < 0:
            bad.append(f"the DDE must be retarded: m3 >= 0 (got m3={self.m3})")
        elif self.m3 == 0 and (self.m2 < 0 or (self.m2 == 0 and self.m1 <= 0)):
            bad.append(f"the DDE must be retarded: m3 > 0, or m2 > 0, or m2 = 0 and m1 > 0 (got m3={self.m3}, "
                       f"m2={self.m2}, m1={self.m1})")
        if self.tau < 0 or any(t < 0 for _, t in self.delays):
            bad.append(f"delays must be >= 0 (tau={self.tau}, discrete {list(self.delays)})")
        if bad:
            raise ParameterError("linear DDE: " + "; ".join(bad))

    @property
    def order(self) -> int:
        return 3 if self.m3 > 0 else 2 if self.m2 > 0 else 1

    @property
    def poly(self) -> list[float]:
        """The polynomial part m3 λ³ + m2 λ² + m1 λ + m0, highest power first, leading zeros dropped."""
        c = [self.m3, self.m2, self.m1, self.m0]
        return c[3 - self.order:]

    @property
    def tau_max(self) -> float:
        return max([self.tau] + [t for _, t in self.delays])

    # -- characteristic function --------------------------------------------------------
    def D(self, lam):
        """D(λ) (vectorised over λ)."""
        lam = np.asarray(lam, dtype=complex)
        M = moments(lam, self.tau, len(self.kernel) - 1)
        out = ((self.m3 * lam + self.m2) * lam + self.m1) * lam + self.m0 - np.tensordot(self.kernel, M, axes=(0, 0))
        for b, t in self.delays:
            out = out - b * np.exp(-lam * t)
        return out

    def dD(self, lam):
        """D′(λ) (vectorised over λ)."""
        lam = np.asarray(lam, dtype=complex)
        M = moments(lam, self.tau, len(self.kernel))
        out = (3 * self.m3 * lam + 2 * self.m2) * lam + self.m1 - np.tensordot(self.kernel, M[1:], axes=(0, 0))
        for b, t in self.delays:
            out = out + b * t * np.exp(-lam * t)
        return out

    def freq_bound(self) -> float:
        """ρ with |λ| <= ρ for every root with Re λ >= 0 (there |e^{λθ}| <= 1, so
        |m2 λ² + m1 λ + m0| <= B0 + Σ|b_i|); for m2 > 0 it also bounds the zeros of Re D(iω).
        Third order: the positive root of m3 ρ³ − |m2| ρ² − |m1| ρ − C (C = |m0| + B0 + Σ|b_i|),
        beyond which |m3 λ³| exceeds every other term; with m2 > 0 also the second-order bound with
        m2, since |m3 λ + m2| >= Re(m3 λ + m2) >= m2 for Re λ >= 0 gives m2 |λ|² <= |m1||λ| + C (the
        smaller of the two is returned: the cubic one grows like m2/m3 as m3 -> 0)."""
        B0, B1, Bd = (float(np.ravel(x)[0]) for x in self.kernel_bounds())
        C = abs(self.m0) + B0 + Bd
        if self.m3 > 0:
            rho = _cubic_bound(self.m3, abs(self.m2), abs(self.m1), C)
            if self.m2 > 0:
                rho = min(rho, (abs(self.m1) + math.sqrt(self.m1 ** 2 + 4 * self.m2 * C)) / (2 * self.m2))
            return rho
        if self.m2 > 0:
            return (abs(self.m1) + math.sqrt(self.m1 ** 2 + 4 * self.m2 * C)) / (2 * self.m2)
        return C / self.m1

    def kernel_bounds(self) -> tuple[float, float, float]:
        """(B0, B1, Bd): |K(iω)| <= min(B0, B1/ω) for the kernel term, Bd = Σ|b_i|."""
        bd = np.array([sum(abs(b) for b, _ in self.delays)])
        return _kernel_bounds(self.kernel[None, :], np.array([self.tau]), bd)


def _cubic_bound(a3: float, a2: float, a1: float, a0: float) -> float:
    """The one positive root of a3 r³ − a2 r² − a1 r − a0 (a3 > 0, a2, a1, a0 >= 0; one sign
    change, Descartes), by Newton from above (the function is convex and increasing there)."""
    r = max(1e-300, 1.0 + max(a2, a1, a0) / a3)          # Cauchy's bound: above the root
    r = max(r, (a2 + math.sqrt(a2 * a2 + 3 * a3 * a1)) / (3 * a3))  # right of the last extremum
    for _ in range(200):
        f = ((a3 * r - a2) * r - a1) * r - a0
        df = (3 * a3 * r - 2 * a2) * r - a1
        if f <= 0 or df <= 0:
            break
        step = f / df
        r -= step
        if step <= 1e-15 * r:
            break
    return r * (1 + 1e-12) + 1e-300


def from_dict(d, name: str) -> LinearDDE:
    """The :class:`LinearDDE` of a model's ``extras["linear_dde"](values)`` dict (``m2, m1, m0,
    tau, kernel``, optionally ``delays`` and ``m3``); ``name`` (the model) is for the error message."""
    missing = [k for k in ("m2", "m1", "m0", "tau", "kernel") if k not in d]
    if missing:
        raise ParameterError(f"model {name}: extras['linear_dde'] returned no {', '.join(missing)}")
    return LinearDDE(float(d["m2"]), float(d["m1"]), float(d["m0"]), float(d["tau"]),
                     np.asarray(d["kernel"], dtype=float), tuple(d.get("delays", ())), float(d.get("m3", 0.0)))


def moments(lam, tau: float, jmax: int) -> np.ndarray:
    """M_j(λ) = ∫_{−τ}^0 θ^j e^{λθ} dθ for j = 0..jmax, shape (jmax+1,) + λ.shape."""
    lam = np.asarray(lam, dtype=complex)
    shape = lam.shape
    lam = lam.reshape(-1)
    out = np.empty((jmax + 1,) + lam.shape, dtype=complex)
    z = lam * tau
    small = np.abs(z) < 1.0
    big = ~small
    if np.any(big):
        lb = lam[big]
        e = np.exp(-lb * tau)
        m = (1 - e) / lb
        out[0][big] = m
        for j in range(1, jmax + 1):
            m = -((-tau) ** j) * e / lb - (j / lb) * m
            out[j][big] = m
    if np.any(small):
        ls = lam[small]
        for j in range(jmax + 1):
            # sum_n lam^n/n! (-1)^(j+n) tau^(j+n+1)/(j+n+1); |lam tau| < 1 -> 22 terms reach 1e-21
            acc = np.zeros(ls.shape, dtype=complex)
            term = np.ones(ls.shape, dtype=complex)  # lam^n / n! * (-tau)^n
            for n in range(22):
                acc = acc + term * ((-1) ** j) * tau ** (j + 1) / (j + n + 1)
                term = term * (-ls * tau) / (n + 1)
            out[j][small] = acc
    return out.reshape((jmax + 1,) + shape)


def _kernel_bounds(kernel: np.ndarray, tau: np.ndarray, bd: np.ndarray):
    """Vectorised (B0, B1, Bd) for kernels of shape (P, J)."""
    J = kernel.shape[1]
    j = np.arange(J)
    tj = tau[:, None] ** j[None, :]
    B0 = np.sum(np.abs(kernel) * tj * tau[:, None] / (j + 1), axis=1)
    g0 = np.abs(kernel[:, 0]) if J else np.zeros(len(tau))
    gt = np.abs(np.sum(kernel * ((-1.0) ** j) * tj, axis=1))
    dg = np.sum(np.abs(kernel[:, 1:]) * tj[:, 1:], axis=1) if J > 1 else np.zeros(len(tau))
    return B0, g0 + gt + dg, bd


# -- pseudospectral discretisation -----------------------------------------------------------

def _cheb(N: int):
    """Chebyshev extremal nodes x_k = cos(kπ/N) and the differentiation matrix (Trefethen)."""
    x, Dm, _ = chebyshev(N)
    return x, Dm


def _clencurt(N: int) -> np.ndarray:
    """Clenshaw–Curtis weights for the nodes cos(kπ/N) on [−1, 1] (Trefethen, Spectral Methods)."""
    return chebyshev(N)[2]


def _bary_row(x: np.ndarray, xi: float) -> np.ndarray:
    """Row of barycentric interpolation weights at xi for Chebyshev extremal nodes x."""
    N = len(x) - 1
    wb = (-1.0) ** np.arange(N + 1)
    wb[0] *= 0.5
    wb[-1] *= 0.5
    d = xi - x
    hit = np.where(np.abs(d) < 1e-15)[0]
    row = np.zeros(N + 1)
    if len(hit):
        row[hit[0]] = 1.0
        return row
    t = wb / d
    return t / t.sum()


def ps_matrix(dde: LinearDDE, N: int) -> np.ndarray:
    """The pseudospectral approximation of the infinitesimal generator, size order·(N+1)."""
    tm = dde.tau_max
    if tm <= 0:
        raise ParameterError("linear DDE: no delay (tau = 0 and no discrete delays); use an ODE eigenvalue solver")
    x, Dx = _cheb(N)
    theta = tm * (x - 1) / 2
    Dth = (2 / tm) * Dx
    # kernel on [-tau, 0] only: Clenshaw–Curtis on the sub-interval needs the interpolant there;
    # with tau == tau_max (the usual case) the nodes coincide
    if dde.tau > 0 and abs(dde.tau - tm) > 1e-14 * tm:
        # interpolate the collocation polynomial to CC nodes of [-tau, 0]
        xs, _ = _cheb(N)
        ths = dde.tau * (xs - 1) / 2
        ws = _clencurt(N) * dde.tau / 2
        P = np.array([_bary_row(x, 2 * t / tm + 1) for t in ths])
        gk = np.polyval(dde.kernel[::-1], ths)
        kw = (ws * gk) @ P
    elif dde.tau > 0:
        w = _clencurt(N) * tm / 2
        kw = w * np.polyval(dde.kernel[::-1], theta)
    else:
        kw = np.zeros(N + 1)
    dw = np.zeros(N + 1)
    for b, t in dde.delays:
        dw += b * _bary_row(x, 1 - 2 * t / tm)
    n1 = N + 1
    if dde.order == 3:
        # y = (ψ, ψ′, ψ″): blocks k = 0, 1, 2; row 0 of each block is its domain condition
        A = np.zeros((3 * n1, 3 * n1))
        for blk in range(3):
            A[blk * n1 + 1:(blk + 1) * n1, blk * n1:(blk + 1) * n1] = Dth[1:, :]
        A[0, n1] = 1.0                                   # ψ(0)′ = ψ′(0)
        A[n1, 2 * n1] = 1.0                              # ψ′(0)′ = ψ″(0)
        r = 2 * n1
        A[r, 0] = -dde.m0 / dde.m3
        A[r, n1] = -dde.m1 / dde.m3
        A[r, 2 * n1] = -dde.m2 / dde.m3
        A[r, 0:n1] += (kw + dw) / dde.m3
        return A
    if dde.order == 2:
        A = np.zeros((2 * n1, 2 * n1))
        A[1:n1, 0:n1] = Dth[1:, :]
        A[n1 + 1:, n1:] = Dth[1:, :]
        A[0, n1] = 1.0                                   # psi(0)' = psi'(0)
        A[n1, 0] = -dde.m0 / dde.m2
        A[n1, n1] = -dde.m1 / dde.m2
        A[n1, 0:n1] += (kw + dw) / dde.m2
        return A
    A = np.zeros((n1, n1))
    A[1:, :] = Dth[1:, :]
    A[0, 0] = -dde.m0 / dde.m1
    A[0, :] += (kw + dw) / dde.m1
    return A


def newton_polish(dde: LinearDDE, lam0, maxit: int = 40):
    """Newton on D from each λ0; returns (λ, |D(λ)|, converged) arrays."""
    with np.errstate(all="ignore"):      # far-left starts may overflow e^{−λτ}; they do not converge
        return _newton(dde, lam0, maxit)


def _newton(dde: LinearDDE, lam0, maxit: int):
    lam = np.array(lam0, dtype=complex, ndmin=1)
    conv = np.zeros(lam.shape, dtype=bool)
    for _ in range(maxit):
        d = dde.D(lam)
        dd = dde.dD(lam)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(conv, 0, d / dd)
        step = np.where(np.isfinite(step), step, 0)
        lam = lam - step
        conv |= np.abs(step) <= 4e-16 * (1 + np.abs(lam))
        if np.all(conv):
            break
    res = np.abs(dde.D(lam))
    conv &= np.isfinite(res)
    return lam, res, conv


@dataclass
class Spectrum:
    """Rightmost characteristic roots (polished), their residuals |D|, and the discretisation size."""

    roots: np.ndarray
    residuals: np.ndarray
    N: int
    raw: np.ndarray
    converged: bool
    history: list


def spectrum(dde: LinearDDE, n_roots: int = 10, N: int | None = None, N_max: int = 400,
             resolve_tol: float = 1e-7) -> Spectrum:
    """The ``n_roots`` rightmost characteristic roots of ``dde``.

    Args:
        dde: the linear DDE.
        n_roots: how many rightmost roots (conjugates counted separately) must be resolved.
        N: fixed collocation degree (no adaptation) if given.
        N_max: largest degree tried by the doubling.
        resolve_tol: a collocation eigenvalue is resolved when it lies within
            ``resolve_tol·(1+|λ|)`` of its Newton-polished root.

    Returns:
        :class:`Spectrum` (roots sorted rightmost first, each conjugate pair as two entries).
    """
    if N is None:
        N = max(16, int(math.ceil((1.2 * dde.freq_bound() * dde.tau_max + 8) / 1.4)))
        adapt = True
    else:
        adapt = False
    history = []
    tm = dde.tau_max
    if not np.any(dde.kernel) and not any(b for b, _ in dde.delays):
        # no memory term: D is the polynomial m3 λ³ + m2 λ² + m1 λ + m0
        r = np.roots(dde.poly).astype(complex)
        r = r[np.lexsort((-r.imag, -r.real))]
        return Spectrum(r, np.abs(dde.D(r)), 0, r, True, [{"N": 0, "resolved": len(r), "rightmost": complex(r[0])}])
    while True:
        ev = np.linalg.eigvals(ps_matrix(dde, N))
        ev = ev[np.isfinite(ev)]
        # collocation of degree N resolves |λ| τ up to about 2(N − 10); the discretisation
        # artefacts sit near |λ| τ ≈ 1.8 N, so only the disc |λ| τ <= 1.4 N − 8 is trusted
        ev = ev[np.abs(ev) * tm <= 1.4 * N - 8]
        ev = ev[np.argsort(-ev.real)]
        cand = ev[: 3 * n_roots + 8]
        pol, res, conv = newton_polish(dde, cand)
        ok = conv & (np.abs(pol - cand) <= resolve_tol * (1 + np.abs(cand)))
        roots, resid = _dedup(pol[ok], res[ok])
        if len(roots):
            srt = np.lexsort((-roots.imag, -roots.real))
            roots, resid = roots[srt], resid[srt]
        k = min(n_roots, len(roots))
        thresh = roots[k - 1].real if k else -np.inf
        unresolved_right = bool(np.any(~ok & (cand.real > thresh + 1e-9 * (1 + abs(thresh)))))
        # roots more than 20/τ left of the rightmost one decay e^20 times faster: when fewer than
        # n_roots lie within that depth, the resolved ones there are the whole relevant spectrum
        depth = roots[0].real - 20.0 / tm if len(roots) else np.inf
        shallow = bool(len(roots)) and not np.any(~ok & (cand.real > depth))
        good = (k >= min(n_roots, len(ev)) or shallow) and not unresolved_right
        history.append({"N": N, "resolved": int(ok.sum()), "rightmost": complex(roots[0]) if len(roots) else None})
        if good or not adapt or 2 * N > N_max:
            return Spectrum(roots[:n_roots], resid[:n_roots], N, ev, bool(good), history)
        N *= 2


def _dedup(lam: np.ndarray, res: np.ndarray, tol: float = 1e-9):
    keep_l, keep_r = [], []
    for z, r in zip(lam, res):
        if all(abs(z - w) > tol * (1 + abs(z)) for w in keep_l):
            keep_l.append(z)
            keep_r.append(r)
    return np.array(keep_l, dtype=complex), np.array(keep_r, dtype=float)


# -- vectorised root counting ------------------------------------------------------------------

def _Dvec(omega: np.ndarray, m2, m1, m0, tau, kernel, delays_b, delays_t):
    """D(iω) for arrays: omega (P, M) real > 0; coefficients (P,) / kernel (P, J); delays (P, nd)."""
    J = kernel.shape[1]
    t = tau[:, None]
    z = omega * t
    e = np.cos(z) - 1j * np.sin(z)
    inv = -1j / omega                      # 1/(iω)
    out = m0[:, None] - m2[:, None] * omega ** 2 + 1j * (m1[:, None] * omega)
    Mj = (1 - e) * inv
    acc = kernel[:, 0:1] * Mj
    for j in range(1, J):
        Mj = (-((-t) ** j) * e - j * Mj) * inv
        acc += kernel[:, j:j + 1] * Mj
    small = z < 1.0
    if np.any(small):
        # the recursion cancels for |ωτ| < 1: use the series there
        idx = np.nonzero(small)
        ls = 1j * omega[idx]
        ts = np.broadcast_to(t, omega.shape)[idx]
        ks = kernel[idx[0]]
        sacc = np.zeros(ls.shape, dtype=complex)
        for j in range(J):
            mj = np.zeros(ls.shape, dtype=complex)
            term = np.ones(ls.shape, dtype=complex)
            for n in range(22):
                mj = mj + term * ((-1) ** j) * ts ** (j + 1) / (j + n + 1)
                term = term * (-ls * ts) / (n + 1)
            sacc = sacc + ks[:, j] * mj
        acc[idx] = sacc
    out -= acc
    for i in range(delays_b.shape[1]):
        zt = omega * delays_t[:, i:i + 1]
        out -= delays_b[:, i:i + 1] * (np.cos(zt) - 1j * np.sin(zt))
    return out


def count_unstable(m2, m1, m0, tau, kernel, delays_b=None, delays_t=None, *, samples_per_unit: float = 4.0,
                   min_samples: int = 16, chunk: int = 20000, m3=None):
    """Number of characteristic roots with Re λ > 0 by Stépán's formula (module docstring), vectorised.

    Third order (``m3`` > 0, with m2 > 0): R = Re D(iω) does not contain m3, so its zeros ρ_k and
    their window are those of the second-order case; the change of argument is summed piece by
    piece between them (each piece stays in one half-plane, so it is fixed by the signs s_k of
    S(ρ_k) = Im D(iρ_k)), in units of π/2:

        Δ = (R(0) > 0 ? s_1 : −s_1) + Σ_k r_k (s_{k+1} − s_k) + (1 + s_K),

    r_k the sign of R between ρ_k and ρ_{k+1}; the last term takes arg D from s_K π/2 to the
    direction of −m2ω² − i m3ω³ (3π/2 seen from the left half-plane, where R < 0 beyond ρ_K);
    with no zero (R(0) < 0 throughout) Δ = 1.  Then N_u = 3/2 − Δ/2 (argument principle,
    n = 3).  (For n = 2 the same sum with the last term s_K gives the formula above.)

    Args:
        m2, m1, m0, tau: arrays (P,) (m2 > 0 required).
        kernel: array (P, J) of kernel polynomial coefficients.
        delays_b, delays_t: arrays (P, nd) of discrete delay coefficients and delays (optional).
        samples_per_unit: samples of ω per unit of ω·τ inside each point's window.
        min_samples: fewest samples per point.
        chunk: points processed at once (memory).
        m3: array (P,) of third-order coefficients (>= 0; default 0).

    Returns:
        (counts (P,) int, margin (P,) float): margin is min |S(ρ)| / scale over the zeros ρ, small
        near a boundary (the count there is the limit from one side).

    Raises:
        AnalysisError: if some m2 <= 0 (the formula here is for second-order equations).
    """
    m2, m1, m0, tau = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (m2, m1, m0, tau))
    P = len(m2)
    kernel = np.asarray(kernel, dtype=float).reshape(P, -1)
    if delays_b is None:
        delays_b = np.zeros((P, 0))
        delays_t = np.zeros((P, 0))
    delays_b = np.asarray(delays_b, dtype=float).reshape(P, -1)
    delays_t = np.asarray(delays_t, dtype=float).reshape(P, -1)
    m3 = np.zeros(P) if m3 is None else np.broadcast_to(np.asarray(m3, dtype=float), (P,)).copy()
    if np.any(m2 <= 0):
        raise AnalysisError("root counting by Stépán's formula is implemented for second-order DDEs (m2 > 0); "
                            "use method='spectrum'")
    counts = np.empty(P, dtype=int)
    margin = np.empty(P)
    # the sample count a point needs depends on its window width: process points in buckets of
    # similar need so that a few wide windows (strong kernels) do not slow down all the others
    B0, B1, _ = _kernel_bounds(kernel, tau, np.zeros(P))
    Bd = np.sum(np.abs(delays_b), axis=1)
    lo, hi = _window(m2, m0, B0, B1, Bd)
    tmax = np.maximum(tau, np.max(delays_t, axis=1) if delays_t.shape[1] else 0)
    need = np.maximum(min_samples, np.ceil((hi - lo) * tmax * samples_per_unit) + 2)
    level = np.ceil(np.log2(need / min_samples)).astype(int)
    for lev in np.unique(level):
        idx = np.nonzero(level == lev)[0]
        M = int(min_samples * 2 ** lev)
        step = max(1, int(chunk * 32 // M))
        for s0 in range(0, len(idx), step):
            sl = idx[s0:s0 + step]
            counts[sl], margin[sl] = _count_chunk(m2[sl], m1[sl], m0[sl], tau[sl], kernel[sl], delays_b[sl],
                                                  delays_t[sl], lo[sl], hi[sl], B0[sl], Bd[sl], M, m3[sl])
    return counts, margin


def _window(m2, m0, B0, B1, Bd):
    """[lo, hi] containing every positive zero of R (module docstring)."""
    P = len(m2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ws = np.where(B0 > 0, B1 / np.where(B0 > 0, B0, 1), 0.0)

    def Bt(w):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.minimum(B0, np.where(w > 0, B1 / w, np.inf)) + Bd

    # hi: unique root of m2 w^2 - m0 - Bt(w) (increasing)
    hi = np.sqrt(np.maximum(m0 + B0 + Bd, 0) / m2) + 1e-12
    lo_b = np.zeros(P)
    for _ in range(45):
        mid = 0.5 * (lo_b + hi)
        f = m2 * mid ** 2 - m0 - Bt(mid)
        hi = np.where(f > 0, mid, hi)
        lo_b = np.where(f > 0, lo_b, mid)
    hi = hi * (1 + 1e-9) + 1e-12
    # lo: first zero of g(w) = m0 - m2 w^2 - Bt(w): decreasing on [0, ws], concave after
    gws = m0 - m2 * ws ** 2 - B0 - Bd
    lo_a = np.sqrt(np.maximum(m0 - B0 - Bd, 0) / m2)
    a = ws.copy()
    b = hi.copy()
    for _ in range(45):
        mid = 0.5 * (a + b)
        g = m0 - m2 * mid ** 2 - Bt(mid)
        a = np.where(g > 0, mid, a)
        b = np.where(g > 0, b, mid)
    lo = np.where(gws > 0, a, np.minimum(lo_a, ws))
    return np.maximum(lo * (1 - 1e-9), 0.0), hi


def _count_chunk(m2, m1, m0, tau, kernel, db, dt, lo, hi, B0, Bd, M, m3=None):
    P = len(m2)
    J = kernel.shape[1]
    jj = np.arange(J)
    R0 = m0 - np.sum(kernel * ((-1.0) ** jj) * tau[:, None] ** (jj + 1) / (jj + 1), axis=1) - np.sum(db, axis=1)
    u = np.linspace(0.0, 1.0, M)
    om = lo[:, None] + (hi - lo)[:, None] * u[None, :]
    om[:, 0] = np.maximum(om[:, 0], 1e-300)
    Dv = _Dvec(om, m2, m1, m0, tau, kernel, db, dt)
    R = Dv.real
    sg = np.sign(R)
    zero_hit = sg == 0
    sg[zero_hit] = 1.0          # a zero exactly at a sample: counted on the neighbouring interval
    ch = sg[:, :-1] * sg[:, 1:] < 0
    counts = (R0 < 0).astype(int)
    margin = np.full(P, np.inf)
    pi, ki = np.nonzero(ch)
    if len(pi):
        # refine each bracket by a few regula falsi steps on the exact R (ρ is needed only well
        # enough to take the sign of S there)
        a = om[pi, ki].copy()
        b = om[pi, ki + 1].copy()
        fa = R[pi, ki].copy()
        fb = R[pi, ki + 1].copy()
        sub = (m2[pi], m1[pi], m0[pi], tau[pi], kernel[pi], db[pi], dt[pi])
        for _ in range(6):
            with np.errstate(divide="ignore", invalid="ignore"):
                c = b - fb * (b - a) / (fb - fa)
            c = np.where(np.isfinite(c) & (c > np.minimum(a, b)) & (c < np.maximum(a, b)), c, 0.5 * (a + b))
            fc = _Dvec(c[:, None], *sub)[:, 0].real
            left = np.sign(fc) == np.sign(fa)
            a = np.where(left, c, a)
            fa = np.where(left, fc, fa)
            b = np.where(left, b, c)
            fb = np.where(left, fb, fc)
        with np.errstate(divide="ignore", invalid="ignore"):
            rho = b - fb * (b - a) / (fb - fa)
        rho = np.where(np.isfinite(rho), rho, 0.5 * (a + b))
        Sr = _Dvec(rho[:, None], *sub)[:, 0].imag
        if m3 is not None:
            Sr = Sr - m3[pi] * rho ** 3          # the m3 λ³ term is imaginary on λ = iω
        decreasing = R[pi, ki] > 0
        eps = np.where(decreasing, 1, -1)
        contrib = np.where(Sr < 0, 2 * eps, 0)
        np.add.at(counts, pi, contrib)
        scale = np.abs(m0[pi]) + B0[pi] + Bd[pi] + np.abs(m1[pi]) * rho
        np.minimum.at(margin, pi, np.abs(Sr) / np.maximum(scale, 1e-300))
    margin[np.any(zero_hit, axis=1)] = 0.0
    if m3 is not None and np.any(m3 > 0):
        three = m3 > 0
        tot = np.where(R0 < 0, 1.0, 0.0)              # no zero of R: Δ = 1 (R(0) < 0 throughout)
        if len(pi):
            sgn = np.where(Sr < 0, -1.0, 1.0)
            first = np.r_[True, pi[1:] != pi[:-1]]
            last = np.r_[pi[1:] != pi[:-1], True]
            after = np.where(R[pi, ki + 1] >= 0, 1.0, -1.0)        # sign of R right after ρ_k
            piece = np.where(first, np.where(R0[pi] > 0, sgn, -sgn), 0.0)
            nxt = np.r_[sgn[1:], 0.0]
            piece = piece + np.where(~last, after * (nxt - sgn), 0.0) + np.where(last, 1.0 + sgn, 0.0)
            has = np.zeros(P, dtype=bool)
            has[pi] = True
            tot = np.where(has, 0.0, tot)
            np.add.at(tot, pi, piece)
        n3 = 1.5 - tot / 2
        counts = np.where(three, np.rint(n3).astype(int), counts)
    return counts, margin
