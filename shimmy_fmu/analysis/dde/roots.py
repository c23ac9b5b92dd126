r"""Certified rightmost characteristic roots of a linear scalar retarded DDE (:class:`.linear.LinearDDE`).

The list of roots is never silently incomplete: every answer carries an independent count of the
roots to the right of a vertical line, and is "certified" only when the count and the list agree.

Method
------
1. **Seeds.**  When every delay equals the kernel's ``tau`` (the distributed term only, or point
   delays at ``tau``), λ^J D(λ) = p0(λ) + p1(λ) e^{−λτ} with polynomials p0, p1 (J = number of
   kernel coefficients; from M_j = A_j(1/λ) + e^{−λτ} B_j(1/λ), A_0 = 1/λ, B_0 = −1/λ,
   A_j = −(j/λ) A_{j−1}, B_j = −(−τ)^j/λ − (j/λ) B_{j−1}).  Seeds are the zeros of p0 and of
   p0 + p1 (e^{−λτ} ≈ 0 or ≈ 1) and the **root chains** λ = (−Log(−p0(λ)/p1(λ)) + 2πij)/τ,
   j = 0, 1, …, iterated a few times (the fixed point is a root; for large |λ| the map contracts);
   real roots are seeded by the sign changes and the local minima of |D| on a grid of the real
   axis (extended down to the count line when that lies further left).  Otherwise, or when the
   count below disagrees with the list, the seeds are the eigenvalues of the pseudospectral
   discretisation of the generator (:func:`.linear.ps_matrix`), N doubled up to ``N_max``.
   :func:`certified_spectra` runs the same steps for many DDEs at once (arrays over the points).
2. **Newton** on the closed-form D (vectorised over the seeds, upper half-plane only; conjugates
   added), to |step| <= 4e-16 (1 + |λ|); duplicates removed.
3. **Count** (argument principle on the half-plane Re λ > c; Stépán 1989, Thm 2.19 is the case
   c = 0): with n_o the order (2 if m2 > 0, else 1), D(λ) ~ m2 λ² (or m1 λ) at infinity, and D
   real on the real axis,

       N(c) = #{roots with Re λ > c} = n_o/2 − Δ_{ω ∈ [0, ∞)} arg D(c + iω) / π.

   The change of argument is taken exactly, without trusting a sampling density:

   * **tail** ω >= W: with D = P − Q, P = m2 λ² + m1 λ + m0 and the memory term bounded on the
     line, |Q(c + iω)| <= B_Q(c) = Σ_j |k_j| ∫_0^τ s^j e^{−cs} ds + Σ_i |b_i| e^{−cτ_i}; W is
     chosen so that |P| > B_Q for ω >= W, so Re(D/P) > 0 there and
     Δ_{[W, ∞)} arg D = Σ_{P(r)=0} (π/2 − Arg(c + iW − r)) − Arg(D/P)(c + iW) (both principal
     values are exact: Im(c + iω − r) > 0 and Re(D/P) > 0 on the tail);
   * **head** ω ∈ [0, W]: on a segment of length h from z_k, |D(z) − D(z_k)| <= |D′(z_k)| h +
     B_2 h²/2 with B_2 = 2 m2 + Σ_j |k_j| ∫_0^τ s^{j+2} e^{−cs} ds + Σ_i |b_i| τ_i² e^{−cτ_i} (a
     bound of |D″| on the line).  When that is below |D(z_k)| (or the same from z_{k+1}), D stays
     in a disc not containing 0 and the change of argument over the segment is the principal
     value of arg(D_{k+1}/D_k).  Segments failing the test are bisected (vectorised rounds); a
     segment that cannot be resolved (a root on or very near the line) makes the count fail,
     and another line is tried.

   * **third order** (m3 > 0, ``string-tyre``): n_o = 3, P = m3 λ³ + m2 λ² + m1 λ + m0, W the
     positive root of m3 r³ − |m2| r² − |m1| r − (|m0| + B_Q) (then |P| > B_Q for |λ| >= W), the
     zeros of P by np.roots, and |D″| <= B_2 + 6 m3 (|c| + W) on the head; the compiled first
     pass and the batch path of :func:`certified_spectra` are second order, so third-order DDEs
     run the Python method (seeds, Newton and count as above).

   The line c is put in the widest gap between the real parts of the found roots just after the
   requested ones, so that no root is near it.  N(0), the number of roots in the right half-plane,
   is counted the same way (an independent check of the unstable count).
4. **Agreement**: if N(c) equals the number of found roots with Re λ > c the list is complete in
   that half-plane ("certified"); otherwise the seeds are refined (pseudospectral, N doubled) until
   it is, or the result says "incomplete" and how many roots are missing right of which line.

Speed
-----
For a quasi-polynomial DDE, steps 1–4 (the quasi-polynomial, chain and real-axis seeds, Newton,
the cut, both counts, the real-axis extension) first run compiled from the coefficients alone
(:func:`._jit.certify`, Numba; ~0.25 ms per point of the delay tyre against ~1.9 ms in numpy:
``benchmarks/bench_dde_certified.py``); whatever that pass cannot certify runs again here in
Python with every fallback, where the characteristic function is evaluated by :class:`_Lean` (the
quasi-polynomial in one Vandermonde product).  In a new installation the compiled pass is made by a
low-priority background process (10–20 s, once; cached beside the module) while these calls run in
numpy; ``SHIMMY_FMU_JIT`` chooses (:data:`._jit.JIT_MODES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import linear as dl

_GL_X, _GL_W = np.polynomial.legendre.leggauss(24)
_GL16_X, _GL16_W = np.polynomial.legendre.leggauss(16)


@dataclass
class CertifiedSpectrum:
    """Rightmost characteristic roots with their independent count.

    Attributes:
        roots: the roots, rightmost first (conjugate pairs as two entries, upper one first): at
            least the requested number, and every root found with Re λ > ``cut``.
        residuals: |D(λ)| at each root.
        errors: Newton error estimate |D(λ)/D′(λ)| at each root.
        cut: the line Re λ = cut of the count (−inf if no count was made).
        count_right_of_cut: N(cut) by the argument principle (None if the count failed).
        count_unstable: N(0) by the argument principle (None if it failed).
        certified: the list and both counts agree.
        status: "ok" or a message naming what is missing and the remedy.
        seeds: "quasi-polynomial chains" or "pseudospectral N = …".
        history: one dict per attempt.
    """

    roots: np.ndarray
    residuals: np.ndarray
    errors: np.ndarray
    cut: float
    count_right_of_cut: int | None
    count_unstable: int | None
    certified: bool
    status: str
    seeds: str
    history: list = field(default_factory=list)

    @property
    def unstable_count(self) -> int:
        """Roots with Re λ > 0: the count when it succeeded, else the list's."""
        if self.count_unstable is not None:
            return int(self.count_unstable)
        return int(np.sum(self.roots.real > 0))


# -- the characteristic function, lean -------------------------------------------------------------

class _Eval:
    """D(λ) and D′(λ) of one LinearDDE for 1-d complex arrays: the moment recursion for
    |λτ| >= r, and below (where the recursion cancels; its relative error grows like
    ε J!/|λτ|^J) the kernel integral by 16-point Gauss–Legendre quadrature, exact to rounding
    there (it integrates polynomials of degree 31; the Taylor remainder of e^{λθ} at that degree
    is below r^{32−J}/(32−J)!).  r = 0.5 for J <= 3 kernel coefficients, else 1."""

    def __init__(self, dde: dl.LinearDDE):
        self.dde = dde
        self.K = dde.kernel
        self.J = len(self.K)
        self.tau = dde.tau
        self.mem = self.J > 0 and self.tau > 0 and bool(np.any(self.K))
        if self.mem:
            self.r = 0.5 if self.J <= 3 else 1.0
            x, w = _GL16_X, _GL16_W
            th = self.tau * (x - 1) / 2
            g = np.polyval(self.K[::-1], th) * self.tau * w / 2
            self.th = th
            self.wg = g
            self.wgt = g * th

    def __call__(self, lam):
        dde = self.dde
        lam = np.asarray(lam, dtype=complex)
        out = ((dde.m3 * lam + dde.m2) * lam + dde.m1) * lam + dde.m0
        dout = (3 * dde.m3 * lam + 2 * dde.m2) * lam + dde.m1
        if self.mem:
            tau, K, J = self.tau, self.K, self.J
            e = np.exp(-lam * tau)
            inv = 1.0 / lam
            m = (1 - e) * inv
            acc = K[0] * m
            dacc = 0j
            for j in range(1, J + 1):
                m = -((-tau) ** j) * e * inv - j * inv * m
                if j < J:
                    acc = acc + K[j] * m
                dacc = dacc + K[j - 1] * m
            small = np.abs(lam) * tau < self.r
            if small.any():
                E = np.exp(lam[small][:, None] * self.th[None, :])
                acc = np.array(acc, dtype=complex)
                dacc = np.array(dacc + 0 * lam, dtype=complex)
                acc[small] = E @ self.wg
                dacc[small] = E @ self.wgt
            out = out - acc
            dout = dout - dacc
        for b, t in dde.delays:
            e = b * np.exp(-lam * t)
            out = out - e
            dout = dout + t * e
        return out, dout


class _Lean:
    """D(λ), D′(λ) of one LinearDDE in the quasi-polynomial form λ^J D = p0(λ) + p1(λ) e^{−λτ}
    (:func:`quasi_polynomial`): F and F′ from one Vandermonde product with the four coefficient
    columns (p0, p0′, p1, p1′ − τ p1), then D = F/λ^J, D′ = (F′ − J F/λ)/λ^J.  That is the same
    arithmetic as the moment recursion of :class:`_Eval` (the same cancellation below |λτ| ~ 1,
    relative error ~ ε J!/|λτ|^J), in a fifth of the numpy calls; below |λτ| < r the kernel
    integral (and the point delays) are summed by 16-point Gauss–Legendre quadrature exactly as in
    :class:`_Eval`.  ``p0``, ``p1`` hold every delay term, so this applies whenever
    :func:`quasi_polynomial` does."""

    def __init__(self, dde: dl.LinearDDE, qp):
        p0, p1, J, tau = qp
        self.dde = dde
        self.J, self.tau = J, tau
        n = max(len(p0), len(p1), J + 1)
        a0 = [float(x) for x in p0[::-1]] + [0.0] * (n - len(p0))       # increasing powers
        a1 = [float(x) for x in p1[::-1]] + [0.0] * (n - len(p1))
        d0 = [k * a0[k] for k in range(1, n)] + [0.0]
        d1 = [k * a1[k] for k in range(1, n)] + [0.0]
        self.n = n
        self.C = np.array([a0, d0, a1, [x - tau * y for x, y in zip(d1, a1)]], dtype=complex).T.copy()
        self.mem = J > 0 and tau > 0 and bool(np.any(dde.kernel))
        if self.mem:                     # the quadrature of _Eval, for |λτ| < r
            self.rs = (0.5 if J <= 3 else 1.0) / tau
            th = tau * (_GL16_X - 1) / 2
            g = np.zeros_like(th)
            for k in dde.kernel[::-1]:
                g = g * th + k
            self.wg = (g * tau * _GL16_W / 2) + 0j
            self.th = th
            self.wgt = self.wg * th
        self.m3, self.m2, self.m1, self.m0 = float(dde.m3), float(dde.m2), float(dde.m1), float(dde.m0)
        self.delays = dde.delays

    def fast(self, lam):
        """D, D′ from the quasi-polynomial alone (no quadrature below |λτ| < r): for the first
        Newton steps, where only the direction matters; the last steps use ``__call__``."""
        V = np.vander(lam, self.n, increasing=True)
        c = V @ self.C
        e = np.exp(-self.tau * lam)
        F = c[:, 0] + c[:, 2] * e
        dF = c[:, 1] + c[:, 3] * e
        if not self.J:
            return F, dF
        lj = V[:, self.J]
        return F / lj, (dF - self.J * F / lam) / lj

    def __call__(self, lam):
        lam = np.asarray(lam, dtype=complex)
        D, dD = self.fast(lam)
        if self.mem:                     # (mem implies J > 0)
            small = np.abs(lam) < self.rs
            if small.any():
                ls = lam[small]
                E = np.exp(ls[:, None] * self.th[None, :])
                Ds = ((self.m3 * ls + self.m2) * ls + self.m1) * ls + self.m0 - E @ self.wg
                dDs = (3 * self.m3 * ls + 2 * self.m2) * ls + self.m1 - E @ self.wgt
                for b, t in self.delays:
                    eb = b * np.exp(-ls * t)
                    Ds = Ds - eb
                    dDs = dDs + t * eb
                D[small] = Ds
                dD[small] = dDs
        return D, dD


def _D_dD(dde: dl.LinearDDE, lam: np.ndarray):
    """D(λ) and D′(λ) for a 1-d complex array (see :class:`_Eval`)."""
    with np.errstate(all="ignore"):
        return _Eval(dde)(lam)


def _newton(ev, lam0, maxit: int = 10, blind: int = 5):
    """Newton from each λ0: ``blind`` steps on all starts, then on the unconverged ones until
    |step| <= 1e-11 (1 + |λ|), then one more step for all (quadratic convergence takes the error
    to rounding); returns (λ, |D|, |D/D′|, converged).  Call inside ``np.errstate(all="ignore")``
    (far-left starts overflow e^{−λτ}; they do not converge and are dropped)."""
    lam = np.array(lam0, dtype=complex, ndmin=1)
    fast = getattr(ev, "fast", ev)
    for _ in range(blind):
        d, dd = fast(lam)
        step = d / dd
        lam = np.where(np.isfinite(step), lam - step, lam)
    conv = np.zeros(lam.shape, dtype=bool)
    active = np.arange(len(lam))
    for _ in range(maxit - blind):
        if not len(active):
            break
        d, dd = ev(lam[active])
        step = d / dd
        bad = ~np.isfinite(step)
        step[bad] = 0
        lam[active] -= step
        done = (np.abs(step) <= 1e-11 * (1 + np.abs(lam[active]))) & ~bad
        conv[active[done]] = True
        active = active[~done & ~bad]
    d, dd = ev(lam)
    step = d / dd
    fin = np.isfinite(step)
    lam = np.where(fin & conv, lam - step, lam)
    d, dd = ev(lam)
    err = np.abs(d / dd)
    conv &= np.isfinite(d) & np.isfinite(err)
    return lam, np.abs(d), err, conv


# -- seeds ------------------------------------------------------------------------------------------

def _qp_structure(dde: dl.LinearDDE):
    """(mem, τ) when the DDE has one delay besides 0 (the kernel's τ, with any point delays there,
    or one point delay τ without a kernel; mem: there is a kernel term), else None."""
    mem = dde.tau > 0 and bool(np.any(dde.kernel))
    pos = {t for b, t in dde.delays if t > 0 and b != 0}
    if mem:
        tau = float(dde.tau)
        if any(abs(t - tau) > 1e-14 * max(1.0, tau) for t in pos):
            return None
        return True, tau
    if len(pos) == 1:
        return False, pos.pop()
    return None


def quasi_polynomial(dde: dl.LinearDDE):
    """(p0, p1, J, τ) with λ^J D(λ) = p0(λ) + p1(λ) e^{−λτ} (numpy poly coefficients, highest
    first), or None when the DDE has more than one delay (module docstring).  Without a kernel
    term, J = 0 and τ is the one discrete delay."""
    st = _qp_structure(dde)
    if st is None:
        return None
    mem, tau = st
    if not mem:
        p0 = np.array([dde.m3, dde.m2, dde.m1, dde.m0 - sum(b for b, t in dde.delays if t == 0)])
        p1 = np.array([-sum(b for b, t in dde.delays if t > 0)])
        return _trim(p0), p1, 0, tau
    K = [float(k) for k in dde.kernel]
    J = len(K)
    # A_j, B_j as coefficient lists in u = 1/λ, index = power of u (0..J); plain Python: J is small
    A = [0.0] * (J + 1)
    B = [0.0] * (J + 1)
    A[1], B[1] = 1.0, -1.0
    SA = [K[0] * x for x in A]
    SB = [K[0] * x for x in B]
    for j in range(1, J):
        A = [0.0] + [-j * x for x in A[:-1]]
        B = [0.0] + [-j * x for x in B[:-1]]
        B[1] += -((-tau) ** j)
        SA = [x + K[j] * y for x, y in zip(SA, A)]
        SB = [x + K[j] * y for x, y in zip(SB, B)]
    # λ^J u^p = λ^{J−p}: coefficient of λ^{J−p}
    p0 = [0.0] * (J + 4)      # index = power of λ
    p1 = [0.0] * (J + 4)
    for p in range(J + 1):
        p0[J - p] -= SA[p]
        p1[J - p] -= SB[p]
    p0[J + 3] += dde.m3
    p0[J + 2] += dde.m2
    p0[J + 1] += dde.m1
    p0[J] += dde.m0
    for b, t in dde.delays:
        if t == 0:
            p0[J] -= b
        elif b:
            p1[J] -= b
    return _trim(np.array(p0[::-1])), _trim(np.array(p1[::-1])), J, tau


def _roots(*polys):
    """Zeros of the polynomials (highest first, p[0] != 0; constants have none): the eigenvalues
    of one block-diagonal matrix of their companion matrices (one LAPACK call; np.roots without
    its checks, a fifth of its cost for two short polynomials)."""
    polys = [p for p in polys if len(p) > 1]
    n = sum(len(p) - 1 for p in polys)
    if not n:
        return np.zeros(0, complex)
    C = np.zeros((n, n))
    o = 0
    for p in polys:
        d = len(p) - 1
        C[o, o:o + d] = -p[1:] / p[0]
        C[np.arange(o + 1, o + d), np.arange(o, o + d - 1)] = 1.0
        o += d
    return np.linalg.eigvals(C).astype(complex)


def _trim(p):
    nz = np.flatnonzero(p)
    return p[nz[0]:] if len(nz) else p[:0]


def chain_seeds(dde: dl.LinearDDE, jmax: int, iters: int = 3, qp=None) -> np.ndarray | None:
    """Seeds in the upper half-plane from the quasi-polynomial form (module docstring), or None.
    ``qp``: :func:`quasi_polynomial` of ``dde`` if already computed."""
    qp = quasi_polynomial(dde) if qp is None else qp
    if qp is None:
        return None
    p0, p1, J, tau = qp
    seeds = [_roots(p0, _trim(np.polyadd(p0, p1)))]
    if len(p1) and np.any(p1):
        j = np.arange(0, jmax + 1)
        lam = (2j * np.pi * j + 1j * np.pi - 1.0) / tau
        pw = np.arange(max(len(p0), len(p1)))
        C = np.zeros((len(pw), 2), complex)            # p0, p1 by increasing power: one product
        C[:len(p0), 0] = p0[::-1]
        C[:len(p1), 1] = p1[::-1]
        with np.errstate(all="ignore"):
            for it in range(iters):
                c = np.vander(lam, len(pw), increasing=True) @ C
                lam = (-np.log(-c[:, 0] / c[:, 1]) + 2j * np.pi * j) / tau
                # the first and the last iterates are seeds: for small j the map need not
                # contract and an early iterate can be nearer a root than the last
                if it == 0 or it == iters - 1:
                    seeds.append(lam[np.isfinite(lam)])
    s = np.concatenate(seeds) if seeds else np.zeros(0, complex)
    s = s[np.isfinite(s)]
    s = np.where(s.imag < 0, s.conj(), s)
    # a real seed stays real under Newton: also start just above the axis (complex roots nearby)
    re = np.abs(s.imag) < 1e-9 * (1 + np.abs(s))
    s = np.concatenate([s, s[re] + 0.05j * (1 + np.abs(s[re]))])
    return s[np.abs(s) * tau > 1e-6] if J else s    # λ = 0 is a spurious J-fold zero of λ^J D


def real_seeds(ev, lo: float, hi: float, M: int = 64) -> np.ndarray:
    """Seeds for real roots in [lo, hi]: midpoints of the sign changes of D on a grid, and the
    local minima of |D| (a close pair of real roots, or a complex pair near the axis; also started
    just above the axis)."""
    x = np.linspace(lo, hi, M)
    D = ev(x + 0j)[0].real
    sg = np.sign(D)
    k = np.nonzero(sg[:-1] * sg[1:] <= 0)[0]
    a = np.abs(D)
    mins = np.nonzero((a[1:-1] < a[:-2]) & (a[1:-1] < a[2:]))[0] + 1
    h = x[1] - x[0]
    return np.concatenate([0.5 * (x[k] + x[k + 1]) + 0j, x[mins] + 0j, x[mins] + 1j * h])


def _ps_seeds(dde: dl.LinearDDE, N: int) -> np.ndarray:
    ev = np.linalg.eigvals(dl.ps_matrix(dde, N))
    ev = ev[np.isfinite(ev) & (ev.imag >= 0)]
    return ev[np.abs(ev) * dde.tau_max <= 1.4 * N - 8]


# -- the count --------------------------------------------------------------------------------------

_GL80_X, _GL80_W = np.polynomial.legendre.leggauss(80)


def _bounds(dde: dl.LinearDDE, c: float):
    """(B_Q, B_1, B_2): bounds of |Q|, |Q′| and |D″| on the line Re λ = c (module docstring).

    ∫_0^τ s^p e^{−cs} ds by Gauss–Legendre, 24 nodes on each of ⌈|c|τ/20⌉ panels (on a panel of
    |c|h <= 20 the relative error is below (|c|h/2)^48/48! < 1e-13 of that panel's integral of a
    positive integrand); a relative margin of 1e-9 covers that and rounding."""
    K = np.abs(dde.kernel)
    J = len(K)
    bq = b1 = b2 = 0.0
    if dde.tau > 0 and K.any():
        npan = max(1, int(math.ceil(abs(c) * dde.tau / 20)))
        h = dde.tau / npan
        s = (h * (np.arange(npan)[:, None] + (_GL_X[None, :] + 1) / 2)).ravel()
        w = np.tile(h * _GL_W / 2, npan) * np.exp(-c * s)
        mom = (s[None, :] ** np.arange(J + 2)[:, None]) @ w          # ∫ s^p e^{−cs}, p = 0..J+1
        bq = float(K @ mom[:J]) * (1 + 1e-9)
        b1 = float(K @ mom[1:J + 1]) * (1 + 1e-9)
        b2 = float(K @ mom[2:J + 2]) * (1 + 1e-9)
    for b, t in dde.delays:
        f = abs(b) * math.exp(-c * t)
        bq += f
        b1 += f * t
        b2 += f * t * t
    return bq, b1, b2 + 2 * abs(dde.m2)


def _line_setup(dde: dl.LinearDDE, c: float, ev):
    """(W, tail, b2) for the line Re λ = c: the head [0, W], the exact tail change of argument and
    the bound of |D″| (module docstring)."""
    bq, _, b2 = _bounds(dde, c)
    m2, m1, m0 = dde.m2, dde.m1, dde.m0
    if dde.m3 > 0:
        # |P(z)| >= m3|z|³ − |m2||z|² − |m1||z| − |m0| > B_Q for |z| >= W (|z| >= ω on the line)
        W = dl._cubic_bound(dde.m3, abs(m2), abs(m1), abs(m0) + bq)
        P = [dde.m3, m2, m1, m0]
        proots = np.roots(P).astype(complex)
        W = W * (1 + 1e-9) + 1e-9 + float(np.max(np.abs(proots.imag)))
        # |D″| on the head ω ∈ [0, W]: |6 m3 z| <= 6 m3 (|c| + W) besides the terms of _bounds
        b2 = b2 + 6 * dde.m3 * (abs(c) + W)
        zt = c + 1j * W
        tail = float(np.sum(np.pi / 2 - np.angle(zt - proots)))
        return W, tail, b2, P
    if m2 > 0:
        W = (abs(m1) + math.sqrt(m1 * m1 + 4 * m2 * (abs(m0) + bq))) / (2 * m2)
        W = max(W, abs(m1) / (2 * m2))
        disc = m1 * m1 - 4 * m2 * m0
        sq = np.sqrt(complex(disc))
        proots = np.array([(-m1 + sq) / (2 * m2), (-m1 - sq) / (2 * m2)])
        P = [m2, m1, m0]
    else:
        W = (abs(m0) + bq) / m1
        proots = np.array([-m0 / m1 + 0j])
        P = [m1, m0]
    W = W * (1 + 1e-9) + 1e-9 + float(np.max(np.abs(proots.imag)))
    zt = c + 1j * W
    # the tail's change of argument without its last term −Arg(D/P)(c + iW): the head's last
    # sample is c + iW, and count_lines adds that term from it
    tail = float(np.sum(np.pi / 2 - np.angle(zt - proots)))
    return W, tail, b2, P


def count_lines(dde: dl.LinearDDE, cs, *, ev=None, max_rounds: int = 40, max_points: int = 100000):
    """N(c) for each c in ``cs`` (number of roots with Re λ > c, argument principle on the line;
    module docstring), all lines evaluated together.  Returns a list of counts (None where the
    count failed: a root on or too near that line).

    The head [0, W] of each line is sampled uniformly, then only the segments that fail the disc
    test are kept and split (into about h/h_max pieces, at most 64), round after round, so the
    work per round is proportional to the segments still open; a segment that passes adds the
    principal value of arg(D_right/D_left) to its line's change of argument."""
    ev = ev or _Eval(dde)
    order = dde.order
    cs = [float(c) for c in cs]
    nl = len(cs)
    setups = [_line_setup(dde, c, ev) for c in cs]
    Ms = np.array([int(min(max(24, 0.5 * st[0] * dde.tau_max + 12), 4096)) for st in setups])
    Wl = np.array([st[0] for st in setups])
    b2 = np.array([st[2] for st in setups])
    cl = np.array(cs)
    lid = np.repeat(np.arange(nl), Ms)
    starts = np.cumsum(Ms) - Ms
    k = np.arange(lid.size) - starts[lid]
    om = Wl[lid] * k / (Ms[lid] - 1)
    D, dD = ev(cl[lid] + 1j * om)
    D[starts] = D[starts].real + 0j          # D is real on the real axis
    fin = np.isfinite(D) & np.isfinite(dD)
    failed = (np.bincount(lid, weights=~fin, minlength=nl) > 0) | (np.abs(D[starts]) == 0)
    a = np.abs(D)
    da = np.abs(dD)
    # the largest step from each sample that keeps |D′| h + B2 h²/2 below |D|
    hr = 2 * a / (da + np.sqrt(da * da + 2 * b2[lid] * a))
    last = starts + Ms - 1
    D_end = D[last]
    seg = np.ones(lid.size, dtype=bool)
    seg[last] = False
    li = np.nonzero(seg)[0]
    ri = li + 1
    oml, omr, Dl, Dr, hl, hrr, sl = om[li], om[ri], D[li], D[ri], hr[li], hr[ri], lid[li]
    total = np.zeros(nl)
    n_eval = lid.size
    done = False
    for _ in range(max_rounds):
        h = omr - oml
        hmax = np.maximum(hl, hrr)
        ok = h < hmax * (1 - 1e-12)
        if ok.any():
            total += np.bincount(sl[ok], weights=np.angle(Dr[ok] / Dl[ok]), minlength=nl)
        b = np.nonzero(~ok & ~failed[sl])[0]
        if not len(b):
            done = True
            break
        tiny = h[b] < 1e-13 * np.maximum(1.0, omr[b])
        if tiny.any():
            failed[sl[b[tiny]]] = True
            b = b[~failed[sl[b]]]
            if not len(b):
                done = True
                break
        # split each failing segment into pieces of about the admissible size (at most 64 per
        # round; the next round checks the new segments)
        npc = np.clip(np.ceil(h[b] / np.maximum(hmax[b], 1e-300) * 1.1), 2, 64).astype(int)
        nb = len(b)
        rep = np.repeat(np.arange(nb), npc - 1)
        noff = np.cumsum(npc - 1) - (npc - 1)
        frac = (np.arange(rep.size) - noff[rep] + 1) / npc[rep]
        new_om = oml[b][rep] + frac * h[b][rep]
        n_eval += rep.size
        if n_eval > max_points:
            return [None] * nl
        new_sl = sl[b][rep]
        Dm, dDm = ev(cl[new_sl] + 1j * new_om)
        am, dam = np.abs(Dm), np.abs(dDm)
        hm = 2 * am / (dam + np.sqrt(dam * dam + 2 * b2[new_sl] * am))
        bad_new = ~(np.isfinite(Dm) & np.isfinite(dDm))
        if bad_new.any():
            failed[new_sl[bad_new]] = True
        # the new segments of segment i: (l, m_1), (m_1, m_2), ..., (m_{npc−1}, r), indices into
        # the pool [lefts, rights, new points]
        segrep = np.repeat(np.arange(nb), npc)
        q = np.arange(segrep.size) - (np.cumsum(npc) - npc)[segrep]
        base = 2 * nb + noff[segrep] + q
        left = np.where(q == 0, segrep, base - 1)
        right = np.where(q == npc[segrep] - 1, nb + segrep, base)
        P_om = np.concatenate([oml[b], omr[b], new_om])
        P_D = np.concatenate([Dl[b], Dr[b], Dm])
        P_h = np.concatenate([hl[b], hrr[b], hm])
        sl = sl[b][segrep]
        oml, omr, Dl, Dr, hl, hrr = P_om[left], P_om[right], P_D[left], P_D[right], P_h[left], P_h[right]
    if not done:                # out of rounds: the lines with segments still open have no count
        failed[np.unique(sl)] = True
    out = []
    for k in range(nl):
        if failed[k]:
            out.append(None)
            continue
        zt = cs[k] + 1j * Wl[k]
        P = setups[k][3]
        Pz = np.polyval(P, zt)
        tot = float(total[k]) + setups[k][1] - float(np.angle(D_end[k] / Pz))
        n = order / 2 - tot / np.pi
        nr = int(round(n))
        out.append(nr if abs(n - nr) < 1e-6 else None)
    return out


def count_right(dde: dl.LinearDDE, c: float, ev=None):
    """N(c): the number of roots with Re λ > c (argument principle on the line Re λ = c), or None
    if a root lies on or too near the line."""
    with np.errstate(all="ignore"):
        return count_lines(dde, [float(c)], ev=ev)[0]


# -- the certified spectrum -------------------------------------------------------------------------

def _collect(ev, seeds):
    lam, res, err, conv = _newton(ev, seeds)
    ok = conv & (err <= 1e-10 * (1 + np.abs(lam)))
    lam, res, err = lam[ok], res[ok], err[ok]
    # real roots: a seed converging to the real axis
    real = np.abs(lam.imag) <= 1e-12 * (1 + np.abs(lam))
    lam = np.where(real, lam.real + 0j, lam)
    lam = np.where(lam.imag < 0, lam.conj(), lam)
    if not len(lam):
        return lam, res, err
    # deduplicate: keep a root unless an earlier one lies within 1e-8 (1 + |λ|)
    close = np.abs(lam[:, None] - lam[None, :]) <= 1e-8 * (1 + np.abs(lam))[:, None]
    keep = ~np.any(np.tril(close, -1), axis=1)
    return lam[keep], res[keep], err[keep]


def _full(lam, res, err):
    """Add conjugates; sort rightmost first (upper before lower)."""
    cx = lam.imag > 0
    L = np.concatenate([lam, lam[cx].conj()])
    R = np.concatenate([res, res[cx]])
    E = np.concatenate([err, err[cx]])
    o = np.lexsort((-L.imag, -np.round(L.real, 12)))
    return L[o], R[o], E[o]


def _choose_cut(roots: np.ndarray, n: int):
    """A line Re λ = c with at least n listed roots right of it, in the widest gap of the next few
    (plain Python: the arrays are short)."""
    re = sorted({round(float(x), 12) for x in roots.real}, reverse=True)      # distinct, descending
    rn = float(roots[min(n, len(roots)) - 1].real)
    k = sum(1 for x in re if x >= rn - 1e-9 * (1 + abs(rn)))
    k = max(k, 1)
    if k >= len(re):
        return re[-1] - 1.0
    best = max(range(k, min(k + 4, len(re))), key=lambda i: (re[i - 1] - re[i]) / (1 + abs(re[i - 1])))
    return 0.5 * (re[best - 1] + re[best])


def certified_spectrum(dde: dl.LinearDDE, n_roots: int = 6, *, extra_seeds=None, N_max: int = 256,
                       jmax: int | None = None) -> CertifiedSpectrum:
    """At least the ``n_roots`` rightmost roots of ``dde``, certified by an independent count.

    Args:
        dde: the linear DDE.
        n_roots: how many rightmost roots (conjugates counted separately); a conjugate pair is
            never split, and every found root right of the count line is returned.
        extra_seeds: optional starting points for Newton (e.g. a model's closed-form guesses).
        N_max: largest pseudospectral degree tried when the count and the list disagree.
        jmax: number of root chains to seed (default from the frequency bound).

    Returns:
        :class:`CertifiedSpectrum`.
    """
    with np.errstate(all="ignore"):
        return _certified(dde, max(1, int(n_roots)), extra_seeds, N_max, jmax)


def _jit_certify(dde, n_roots, extra_seeds, jmax):
    """The compiled first pass from the coefficients alone (:func:`._dde_jit.certify`): a
    certified result, or None (then the Python method runs)."""
    from . import _jit as _dde_jit
    if dde.m3 != 0 or not _dde_jit.use_compiled():   # the compiled pass is second order; no machine code yet
        return None
    st = _qp_structure(dde)
    if st is None:
        return None
    mem, tau_q = st
    db = np.array([b for b, _ in dde.delays], dtype=float)
    dt = np.array([t for _, t in dde.delays], dtype=float)
    es = np.zeros(0, complex) if extra_seeds is None else np.asarray(extra_seeds, complex).ravel()
    try:
        roots, resid, errs, cut, cnt, c0 = _dde_jit.certify(
            float(dde.m2), float(dde.m1), float(dde.m0), float(dde.tau), dde.kernel, db, dt, tau_q,
            float(dde.tau_max), mem, int(n_roots), -1 if jmax is None else int(jmax), es,
            _dde_jit._GL16_X, _dde_jit._GL16_W, _dde_jit._GL24_X, _dde_jit._GL24_W)
    except _dde_jit.CompileError:       # pragma: no cover - Numba cannot compile here: Python from now on
        _dde_jit.AVAILABLE = False
        return None
    if not len(roots) or cnt < 0:
        return None
    c0 = None if c0 < 0 else int(c0)
    listed = int(np.count_nonzero(roots.real > cut))
    if cnt != listed or listed < n_roots:
        return None
    hist = [{"seeds": "quasi-polynomial chains", "found": len(roots), "cut": float(cut), "count": int(cnt),
             "listed": listed, "count_unstable": c0}]
    res = _finish(roots, resid, errs, float(cut), int(cnt), c0, n_roots, False, N_max=None,
                  how="quasi-polynomial chains (compiled)", history=hist)
    return res if res.certified else None


def warm_compiled_pass() -> None:
    """Compile the compiled first pass (or load it from Numba's cache) through the path real calls
    take: the certified spectrum of the delay tyre's linear DDE at L = 3, V = 0.1 (what the
    background process of :func:`._jit.start_background_compilation` runs)."""
    from shimmy_fmu.equations import get_model
    m = get_model("delay-tyre")
    certified_spectrum(dl.from_dict(m.extras["linear_dde"](m.resolve({"L": 3.0, "V": 0.1})), m.name), 6)


def _certified(dde, n_roots, extra_seeds, N_max, jmax):
    fast = _jit_certify(dde, n_roots, extra_seeds, jmax)
    if fast is not None:
        return fast
    qp = quasi_polynomial(dde)
    ev = _Eval(dde) if qp is None else _Lean(dde, qp)
    rho = dde.freq_bound()
    if jmax is None:
        jmax = int(min(200, math.ceil(rho * dde.tau_max / (2 * math.pi)))) + n_roots // 2 + 3
    history = []
    pool = np.zeros(0, complex)
    s = None if qp is None else chain_seeds(dde, jmax, qp=qp)
    if extra_seeds is not None:
        es = np.asarray(extra_seeds, complex).ravel()
        es = np.where(es.imag < 0, es.conj(), es)
        s = es if s is None else np.concatenate([s, es])
    how = "quasi-polynomial chains"
    N = None
    if s is None or not len(s):
        N = max(16, int(math.ceil((1.2 * dde.freq_bound() * dde.tau_max + 8) / 1.4)))
        s = _ps_seeds(dde, N)
        how = f"pseudospectral N = {N}"
    if not np.any(dde.kernel) and not any(b for b, _ in dde.delays):
        r = np.roots(dde.poly).astype(complex)
        r = r[r.imag >= 0]
        s = r
        how = "polynomial roots (no memory term)"
    finite = not np.any(dde.kernel) and not any(b for b, _ in dde.delays)
    if not finite:
        # real roots: a grid on the real axis from a little left of the n-th seed to the bound
        srt = np.sort(s.real)[::-1]
        lo = float(srt[min(n_roots, len(srt)) - 1]) - 2.0 / dde.tau_max if len(srt) else -20.0 / dde.tau_max
        real_lo = min(lo, -1.0 / dde.tau_max)
        s = np.concatenate([s, real_seeds(ev, real_lo, rho * 1.01 + 1e-3)])
    else:
        real_lo = -np.inf
    c0 = None
    while True:
        lam, res, err = _collect(ev, np.concatenate([pool, s]))
        pool = lam
        roots, resid, errs = _full(lam, res, err)
        cnt = None
        if len(roots) == 0:
            cut = 0.0
        else:
            cut = _choose_cut(roots, n_roots)
            if finite:
                cut = float(np.min(roots.real)) - 1.0
            lines = [cut] if cut == 0.0 else [cut, 0.0]
            got = count_lines(dde, lines, ev=ev)
            cnt, c0 = got[0], got[-1]
            if cnt is None:           # a root too near the line: try shifted ones
                gap = 0.05 * (1 + abs(cut))
                for shift in (0.37, -0.29, 0.61, -0.53):
                    cnt = count_right(dde, cut + shift * gap, ev=ev)
                    if cnt is not None:
                        cut = cut + shift * gap
                        break
        listed = int(np.sum(roots.real > cut)) if len(roots) else 0
        history.append({"seeds": how, "found": len(roots), "cut": cut, "count": cnt, "listed": listed,
                        "count_unstable": c0})
        if cnt is not None and cnt == listed and (listed >= n_roots or finite):
            break
        if cut < real_lo:
            # the real axis was searched only down to real_lo: extend it to the cut first
            new_lo = cut - 0.5 / dde.tau_max
            s = real_seeds(ev, new_lo, real_lo, 48)
            real_lo = new_lo
            continue
        # disagreement, or complete but too short: more seeds
        N = (max(16, int(math.ceil((1.2 * dde.freq_bound() * dde.tau_max + 8) / 1.4))) if N is None else 2 * N)
        if N > N_max or finite:
            break
        s = _ps_seeds(dde, N)
        how = f"pseudospectral N = {N}"
    return _finish(roots, resid, errs, cut, cnt, c0, n_roots, finite, N_max=N_max, how=how, history=history)


def _finish(roots, resid, errs, cut, cnt, c0, n_roots, finite, *, N_max, how, history):
    """The :class:`CertifiedSpectrum` of a list, its cut and counts: certified when the count
    right of the cut equals the list there (and covers ``n_roots``) and the count right of 0
    equals the list's unstable roots; else a status naming what is missing."""
    listed = int(np.sum(roots.real > cut)) if len(roots) else 0
    keep = roots.real > cut
    if np.sum(keep) < n_roots:
        keep = np.zeros(len(roots), dtype=bool)
        keep[:n_roots] = True
    out = roots[keep], resid[keep], errs[keep]
    certified = cnt is not None and cnt == listed and (listed >= n_roots or finite)
    n_un_list = int(np.sum(roots.real > 0))
    on_axis = bool(np.any(np.abs(roots.real) <= 1e-9 * (1 + np.abs(roots))))
    if certified and cut < 0 and c0 is not None and c0 != n_un_list:
        certified = False
    if certified and cut < 0 and c0 is None and not on_axis:
        certified = False
    if certified:
        status = "ok"
    elif cnt is None:
        status = (f"incomplete: the root count right of Re lambda = {cut:.6g} failed (a root on or near the "
                  f"counting line); the {len(out[0])} roots listed are not certified: give n_roots larger or "
                  f"perturb the parameters")
    elif cnt != listed:
        status = (f"incomplete: the argument principle counts {cnt} roots with Re lambda > {cut:.6g}, the list "
                  f"has {listed} ({cnt - listed:+d} missing) after seeds up to N = {N_max}; give N_max larger")
    elif listed < n_roots:
        status = (f"incomplete: only {listed} roots right of Re lambda = {cut:.6g} were found and certified, "
                  f"{n_roots} requested; give N_max larger or n_roots smaller")
    else:
        status = (f"incomplete: the list has {n_un_list} roots with Re lambda > 0, the argument principle counts "
                  f"{c0}; give N_max larger")
    return CertifiedSpectrum(out[0], out[1], out[2], float(cut), cnt, c0, bool(certified), status, how, history)


# -- many DDEs at once ------------------------------------------------------------------------------

class _BatchEval:
    """D(λ), D′(λ) for many kernel-only DDEs: ``lam`` (n,) with point indices ``pid`` (n,)."""

    def __init__(self, m2, m1, m0, tau, K):
        self.m2, self.m1, self.m0, self.tau, self.K = m2, m1, m0, tau, K
        self.J = K.shape[1]
        self.r = 0.5 if self.J <= 3 else 1.0
        th = tau[:, None] * (_GL16_X[None, :] - 1) / 2                      # (P, 16)
        g = np.zeros_like(th)
        for j in range(self.J - 1, -1, -1):
            g = g * th + K[:, j:j + 1]
        self.wg = g * tau[:, None] * _GL16_W[None, :] / 2
        self.th = th

    def __call__(self, lam, pid=None):
        """``lam`` (n,) with point indices ``pid`` (n,), or ``lam`` (P, S) row by row (pid None)."""
        if pid is None:
            m2, m1, m0, tau = (a[:, None] for a in (self.m2, self.m1, self.m0, self.tau))
            Kc = [self.K[:, j:j + 1] for j in range(self.J)]
        else:
            m2, m1, m0, tau = self.m2[pid], self.m1[pid], self.m0[pid], self.tau[pid]
            Kc = [self.K[pid, j] for j in range(self.J)]
        out = (m2 * lam + m1) * lam + m0
        dout = 2 * m2 * lam + m1
        e = np.exp(-lam * tau)
        inv = 1.0 / lam
        m = (1 - e) * inv
        acc = Kc[0] * m
        dacc = 0
        J = self.J
        mt = -1.0
        for j in range(1, J + 1):
            mt = mt * (-tau)                            # −(−τ)^j
            m = (mt * e - j * m) * inv
            if j < J:
                acc = acc + Kc[j] * m
            dacc = dacc + Kc[j - 1] * m
        small = np.abs(lam) * tau < self.r
        if small.any():
            if pid is None:
                rows = np.nonzero(small)[0]
                ps = rows
            else:
                ps = pid[small]
            E = np.exp(lam[small][:, None] * self.th[ps])
            acc = np.array(acc, dtype=complex)
            dacc = np.array(dacc + 0 * lam, dtype=complex)
            acc[small] = np.sum(E * self.wg[ps], axis=1)
            dacc[small] = np.sum(E * self.wg[ps] * self.th[ps], axis=1)
        return out - acc, dout - dacc


def _poly_roots_batch(a):
    """Roots of the polynomials in the rows of ``a`` (P, d+1), a[:, 0] != 0: companion eigenvalues."""
    d = a.shape[1] - 1
    C = np.zeros((a.shape[0], d, d))
    C[:, 0, :] = -a[:, 1:] / a[:, :1]
    C[:, np.arange(1, d), np.arange(d - 1)] = 1.0
    return np.linalg.eigvals(C)


def _horner(a, lam):
    v = np.broadcast_to(a[:, :1], lam.shape).astype(complex)
    for k in range(1, a.shape[1]):
        v = v * lam + a[:, k:k + 1]
    return v


def _compact(s):
    """Rows of ``s`` with the finite entries first, cut to the longest row of finite entries."""
    bad = ~np.isfinite(s)
    o = np.argsort(bad, axis=1, kind="stable")
    s = np.take_along_axis(s, o, axis=1)
    k = int(np.max(np.sum(~bad, axis=1), initial=0))
    return s[:, :max(k, 1)]


def certified_spectra(ddes, n_roots: int = 6, *, chunk: int = 1000) -> list[CertifiedSpectrum]:
    """:func:`certified_spectrum` for many DDEs, vectorised over the points.

    Points of one structure (m2 > 0, a nonzero kernel on [−τ, 0], no point delays) go through the
    same method as :func:`certified_spectrum` in lockstep (chain and real-axis seeds, Newton, the
    line Re λ = c in the widest gap, the argument-principle counts on that line and on the
    imaginary axis); any point that is not certified there (or has another structure) is done
    again by :func:`certified_spectrum` itself, so the results are certified exactly as there.

    Args:
        ddes: a sequence of :class:`~.linear.LinearDDE`.
        n_roots: as for :func:`certified_spectrum`.
        chunk: points processed together (memory ~ chunk × 100 complex numbers per array).

    Returns:
        One :class:`CertifiedSpectrum` per DDE, in order.
    """
    ddes = list(ddes)
    out: list = [None] * len(ddes)
    J = max((len(d.kernel) for d in ddes), default=0)
    fit = [i for i, d in enumerate(ddes) if d.m3 == 0 and d.m2 > 0 and not d.delays and d.tau > 0
           and np.any(d.kernel)]
    if fit and J:
        with np.errstate(all="ignore"):
            for c0 in range(0, len(fit), chunk):       # bounded memory: P·S complex per array
                part = fit[c0:c0 + chunk]
                for i, r in zip(part, _batch(ddes, part, J, max(1, int(n_roots)))):
                    out[i] = r
    for i, d in enumerate(ddes):
        if out[i] is None:
            out[i] = certified_spectrum(d, n_roots)
    return out


def _batch(ddes, idx, J, n):
    P = len(idx)
    m2 = np.array([ddes[i].m2 for i in idx])
    m1 = np.array([ddes[i].m1 for i in idx])
    m0 = np.array([ddes[i].m0 for i in idx])
    tau = np.array([ddes[i].tau for i in idx])
    K = np.zeros((P, J))
    for r, i in enumerate(idx):
        K[r, :len(ddes[i].kernel)] = ddes[i].kernel
    ev = _BatchEval(m2, m1, m0, tau, K)
    # quasi-polynomial coefficients (module docstring), u = 1/λ powers 0..J
    A = np.zeros((P, J + 1))
    B = np.zeros((P, J + 1))
    A[:, 1], B[:, 1] = 1.0, -1.0
    SA = K[:, :1] * A
    SB = K[:, :1] * B
    for j in range(1, J):
        A = -j * np.roll(A, 1, axis=1)
        B = -j * np.roll(B, 1, axis=1)
        B[:, 1] -= (-tau) ** j
        SA = SA + K[:, j:j + 1] * A
        SB = SB + K[:, j:j + 1] * B
    p0 = np.zeros((P, J + 3))            # index = power of λ
    p1 = np.zeros((P, J + 3))
    for p in range(J + 1):
        p0[:, J - p] -= SA[:, p]
        p1[:, J - p] -= SB[:, p]
    p0[:, J + 2] += m2
    p0[:, J + 1] += m1
    p0[:, J] += m0
    p0 = p0[:, ::-1]
    p1 = p1[:, ::-1][:, 2:]              # degree <= J (λ^J u^1 is the highest power, J − 1)
    seeds = [_poly_roots_batch(p0), _poly_roots_batch(np.c_[p0[:, :2], p0[:, 2:] + p1])]
    # bound of |λ| for unstable roots, per point (dde_linear.freq_bound)
    B0, _, _ = dl._kernel_bounds(K, tau, np.zeros(P))
    rho = (np.abs(m1) + np.sqrt(m1 ** 2 + 4 * m2 * (np.abs(m0) + B0))) / (2 * m2)
    jp = np.minimum(200, np.ceil(rho * tau / (2 * np.pi))) + n // 2 + 3          # chains per point
    jmax = int(np.max(jp))
    jj = np.arange(jmax + 1)[None, :]
    lam = (2j * np.pi * jj + 1j * np.pi - 1.0) / tau[:, None] + 0 * m2[:, None]
    for it in range(3):
        lam = (-np.log(-_horner(p0, lam) / _horner(p1, lam)) + 2j * np.pi * jj) / tau[:, None]
        if it != 1:
            seeds.append(np.where(jj <= jp[:, None], lam, np.nan))
    s = np.concatenate(seeds, axis=1)
    s = np.where(np.abs(s) * tau[:, None] > 1e-6, s, np.nan)
    s = np.where(s.imag < 0, s.conj(), s)
    re_ = np.abs(s.imag) < 1e-9 * (1 + np.abs(s))
    s = np.concatenate([s, np.where(re_, s + 0.05j * (1 + np.abs(s)), np.nan)], axis=1)
    # real-axis seeds from a little left of the n-th seed to the bound
    sr = np.sort(np.where(np.isfinite(s.real), s.real, -np.inf), axis=1)[:, ::-1]
    lo = np.minimum(sr[:, min(n, sr.shape[1]) - 1] - 2.0 / tau, -1.0 / tau)
    # and down to the chains j <= n/2 + 1 (the n rightmost roots lie right of about there)
    ch = np.where(np.isfinite(lam.real[:, :n // 2 + 2]), lam.real[:, :n // 2 + 2], np.inf)
    lo = np.minimum(lo, np.min(ch, axis=1) - 1.0 / tau)
    lo = np.where(np.isfinite(lo), lo, -20.0 / tau)
    hi = rho * 1.01 + 1e-3
    M = 64
    x = lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, M)[None, :]
    Dx = ev(x + 0j)[0].real
    sg = np.sign(Dx)
    chg = sg[:, :-1] * sg[:, 1:] <= 0
    ax = np.abs(Dx)
    mins = (ax[:, 1:-1] < ax[:, :-2]) & (ax[:, 1:-1] < ax[:, 2:])
    h = (hi - lo)[:, None] / (M - 1)
    rs = np.concatenate([np.where(chg, 0.5 * (x[:, :-1] + x[:, 1:]), np.nan) + 0j,
                         np.where(mins, x[:, 1:-1], np.nan) + 0j,
                         np.where(mins, x[:, 1:-1] + 1j * h, np.nan)], axis=1)
    s = _compact(np.concatenate([s, _compact(rs)], axis=1))
    S = s.shape[1]
    # Newton, all points and seeds at once
    pid = np.repeat(np.arange(P), S)
    lam2 = s.copy()
    for _ in range(5):
        d, dd = ev(lam2)
        st = d / dd
        lam2 = np.where(np.isfinite(st), lam2 - st, lam2)
    lamf = lam2.ravel()
    conv = np.zeros(lamf.shape, dtype=bool)
    active = np.nonzero(np.isfinite(lamf))[0]
    for _ in range(5):
        if not len(active):
            break
        d, dd = ev(lamf[active], pid[active])
        st = d / dd
        bad = ~np.isfinite(st)
        st[bad] = 0
        lamf[active] -= st
        done = (np.abs(st) <= 1e-11 * (1 + np.abs(lamf[active]))) & ~bad
        conv[active[done]] = True
        active = active[~done & ~bad]
    d, dd = ev(lamf.reshape(P, S))
    st = (d / dd).ravel()
    lamf = np.where(conv & np.isfinite(st), lamf - st, lamf)
    d, dd = ev(lamf.reshape(P, S))
    d, dd = d.ravel(), dd.ravel()
    err = np.abs(d / dd)
    res = np.abs(d)
    ok = conv & np.isfinite(err) & (err <= 1e-10 * (1 + np.abs(lamf)))
    lamf = np.where(ok, lamf, np.nan)
    lamf = np.where(np.abs(lamf.imag) <= 1e-12 * (1 + np.abs(lamf)), lamf.real + 0j, lamf)
    lamf = np.where(lamf.imag < 0, lamf.conj(), lamf)
    L2 = lamf.reshape(P, S)
    R2 = res.reshape(P, S)
    E2 = err.reshape(P, S)
    # sort by real part, then drop a root equal to one of the 8 before it (duplicates from several
    # seeds agree to ~1e-15, so they are neighbours in this order; a missed duplicate would make
    # the list longer than the count and send the point to the one-point path)
    key = np.where(np.isfinite(L2), -L2.real, np.inf)
    o = np.argsort(key, axis=1, kind="stable")
    L2 = np.take_along_axis(L2, o, axis=1)
    R2 = np.take_along_axis(R2, o, axis=1)
    E2 = np.take_along_axis(E2, o, axis=1)
    fin = np.isfinite(L2)
    dup = np.zeros(L2.shape, dtype=bool)
    tol = 1e-8 * (1 + np.abs(L2))
    for q in range(1, min(9, S)):
        dq = np.abs(L2[:, q:] - L2[:, :-q]) <= tol[:, q:]
        dup[:, q:] |= dq & fin[:, :-q] & ~dup[:, :-q]
    valid = fin & ~dup
    key = np.where(valid, -np.round(L2.real, 12), np.inf)
    o = np.argsort(key, axis=1, kind="stable")
    L2 = np.take_along_axis(L2, o, axis=1)
    R2 = np.take_along_axis(R2, o, axis=1)
    E2 = np.take_along_axis(E2, o, axis=1)
    valid = np.take_along_axis(valid, o, axis=1)
    w = np.where(valid, np.where(L2.imag > 0, 2, 1), 0)
    cum = np.cumsum(w, axis=1)
    has_n = cum[:, -1] >= n
    i_n = np.argmax(cum >= n, axis=1)
    re = np.where(valid, L2.real, -np.inf)
    # the widest relative gap after the n-th root among the next four
    gaps = np.full((P, 4), -np.inf)
    for q in range(4):
        i = i_n + q
        inb = i + 1 < S
        i1 = np.minimum(i + 1, S - 1)
        i0 = np.minimum(i, S - 1)
        a_ = re[np.arange(P), i0]
        b_ = re[np.arange(P), i1]
        g = (a_ - b_) / (1 + np.abs(a_))
        gaps[:, q] = np.where(inb & np.isfinite(b_) & np.isfinite(a_) & (a_ - b_ > 1e-9 * (1 + np.abs(a_))), g,
                              -np.inf)
    qb = np.argmax(gaps, axis=1)
    good = has_n & np.isfinite(gaps[np.arange(P), qb])
    ib = np.minimum(i_n + qb, S - 2)
    cut = 0.5 * (re[np.arange(P), ib] + re[np.arange(P), np.minimum(ib + 1, S - 1)])
    cut = np.where(good, cut, -1.0)
    good &= np.abs(cut) > 1e-12
    listed = cum[np.arange(P), ib]
    unst = np.sum(np.where(valid & (L2.real > 0), w, 0), axis=1)
    cnt = _count_lines_batch(ev, m2, m1, m0, tau, K, np.r_[cut, np.zeros(P)], np.r_[np.arange(P), np.arange(P)])
    c_cut, c_0 = cnt[:P], cnt[P:]
    cert = good & (c_cut == listed) & (c_0 >= 0)
    cert &= np.where(cut < 0, c_0 == unst, True)
    # every root right of the cut, conjugates after their upper root (as _full orders them), all
    # points at once, then split per point
    keep = (np.arange(S)[None, :] <= ib[:, None]) & valid & cert[:, None]
    wk = np.where(keep, w, 0)
    flat_l = np.repeat(L2.ravel(), wk.ravel())
    flat_r = np.repeat(R2.ravel(), wk.ravel())
    flat_e = np.repeat(E2.ravel(), wk.ravel())
    second = np.zeros(flat_l.size, dtype=bool)
    second[1:] = (flat_l[1:] == flat_l[:-1]) & (flat_l[1:].imag > 0)
    second[1:] &= ~second[:-1]
    flat_l = np.where(second, flat_l.conj(), flat_l)
    bounds = np.cumsum(wk.sum(axis=1))[:-1]
    Ls, Rs, Es = np.split(flat_l, bounds), np.split(flat_r, bounds), np.split(flat_e, bounds)
    results = []
    for p in range(P):
        if not cert[p]:
            results.append(None)
            continue
        lam_p, res_p, err_p = Ls[p], Rs[p], Es[p]
        results.append(CertifiedSpectrum(lam_p, res_p, err_p, float(cut[p]), int(c_cut[p]), int(c_0[p]), True,
                                         "ok", "quasi-polynomial chains (vectorised over points)",
                                         [{"seeds": "batch", "found": int(valid[p].sum()), "cut": float(cut[p]),
                                           "count": int(c_cut[p]), "listed": int(listed[p]),
                                           "count_unstable": int(c_0[p])}]))
    return results


def _count_lines_batch(ev, m2, m1, m0, tau, K, cs, lp, max_rounds: int = 40):
    """N(c) (m2 > 0) for the lines Re λ = cs[l] of the points lp[l]; −1 where a count failed."""
    nl = len(cs)
    m2l, m1l, m0l, taul, Kl = m2[lp], m1[lp], m0[lp], tau[lp], np.abs(K[lp])
    J = K.shape[1]
    # 80 Gauss–Legendre nodes are exact to ~1e-13 for |c|τ <= 60 ((|c|τ/2)^160/160!); lines beyond
    # fail here and their points go to the one-point path (panels, :func:`_bounds`)
    X, Wt = (_GL_X, _GL_W) if np.all(np.abs(cs) * taul <= 20) else (_GL80_X, _GL80_W)
    too_far = np.abs(cs) * taul > 60
    s = taul[:, None] * (X[None, :] + 1) / 2
    wq = taul[:, None] * Wt[None, :] / 2 * np.exp(-cs[:, None] * s)
    mom = np.stack([np.sum(s ** p * wq, axis=1) for p in range(J + 2)], axis=1)
    bq = np.sum(Kl * mom[:, :J], axis=1) * (1 + 1e-9)
    b2 = np.sum(Kl * mom[:, 2:J + 2], axis=1) * (1 + 1e-9) + 2 * m2l
    W = (np.abs(m1l) + np.sqrt(m1l ** 2 + 4 * m2l * (np.abs(m0l) + bq))) / (2 * m2l)
    W = np.maximum(W, np.abs(m1l) / (2 * m2l))
    sq = np.sqrt((m1l ** 2 - 4 * m2l * m0l) + 0j)
    r1 = (-m1l + sq) / (2 * m2l)
    r2 = (-m1l - sq) / (2 * m2l)
    W = W * (1 + 1e-9) + 1e-9 + np.maximum(np.abs(r1.imag), np.abs(r2.imag))
    zt = cs + 1j * W
    Dt = ev(zt, lp)[0]
    Pt = m2l * zt * zt + m1l * zt + m0l
    tail = (np.pi / 2 - np.angle(zt - r1)) + (np.pi / 2 - np.angle(zt - r2)) - np.angle(Dt / Pt)
    Ml = np.clip(0.5 * W * taul + 12, 24, 4096).astype(int)
    lid = np.repeat(np.arange(nl), Ml)
    starts = np.cumsum(Ml) - Ml
    k = np.arange(lid.size) - starts[lid]
    om = W[lid] * k / (Ml[lid] - 1)
    D, dD = ev(cs[lid] + 1j * om, lp[lid])
    first = k == 0
    D = np.where(first, D.real + 0j, D)
    failed = too_far.copy()
    failed[lid[first & ((np.abs(D) == 0) | ~np.isfinite(D))]] = True
    for _ in range(max_rounds):
        same = lid[1:] == lid[:-1]
        h = np.diff(om)
        a = np.abs(D)
        da = np.abs(dD)
        b2e = b2[lid]
        hr = 2 * a / (da + np.sqrt(da * da + 2 * b2e * a))
        hmax = np.maximum(hr[:-1], hr[1:])
        bad = same & ~failed[lid[:-1]] & ~(h < hmax * (1 - 1e-12))
        if not bad.any():
            break
        bi = np.nonzero(bad)[0]
        tiny = h[bi] < 1e-13 * np.maximum(1.0, W[lid[bi]])
        if tiny.any():
            failed[lid[bi[tiny]]] = True
            bi = bi[~tiny]
            if not len(bi):
                continue
        npc = np.clip(np.ceil(h[bi] / np.maximum(hmax[bi], 1e-300) * 1.5), 2, 64).astype(int)
        rep = np.repeat(bi, npc - 1)
        f0 = np.repeat(np.cumsum(npc - 1) - (npc - 1), npc - 1)
        frac = (np.arange(rep.size) - f0 + 1) / np.repeat(npc, npc - 1)
        new_om = om[rep] + frac * h[rep]
        new_lid = lid[rep]
        Dm, dDm = ev(cs[new_lid] + 1j * new_om, lp[new_lid])
        om = np.insert(om, rep + 1, new_om)
        lid = np.insert(lid, rep + 1, new_lid)
        D = np.insert(D, rep + 1, Dm)
        dD = np.insert(dD, rep + 1, dDm)
        if om.size > 2_000_000:
            break
    else:
        failed[:] = True
    same = lid[1:] == lid[:-1]
    ang = np.angle(D[1:] / D[:-1])
    total = np.bincount(lid[:-1][same], weights=ang[same], minlength=nl) + tail
    nval = 1 - total / np.pi
    nr = np.round(nval).astype(int)
    return np.where(~failed & (np.abs(nval - nr) < 1e-6), nr, -1)
