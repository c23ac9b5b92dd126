r"""Certified rightmost characteristic roots of a linear scalar retarded DDE (:class:`.dde_linear.LinearDDE`).

The list of roots is never silently incomplete: every answer carries an independent count of the
roots to the right of a vertical line, and is "certified" only when the count and the list agree.

Method
------
1. **Seeds.**  When every delay equals the kernel's ``tau`` (the distributed term only, or point
   delays at ``tau``), λ^J D(λ) = p0(λ) + p1(λ) e^{−λτ} with polynomials p0, p1 (J = number of
   kernel coefficients; from M_j = A_j(1/λ) + e^{−λτ} B_j(1/λ), A_0 = 1/λ, B_0 = −1/λ,
   A_j = −(j/λ) A_{j−1}, B_j = −(−τ)^j/λ − (j/λ) B_{j−1}).  Seeds are the zeros of p0 and of
   p0 + p1 (e^{−λτ} ≈ 0 or ≈ 1) and the **root chains** λ = (−Log(−p0(λ)/p1(λ)) + 2πij)/τ,
   j = 0, 1, …, iterated a few times (the fixed point is a root; for large |λ| the map contracts).
   Otherwise, or when the count below disagrees with the list, the seeds are the eigenvalues of
   the pseudospectral discretisation of the generator (:func:`.dde_linear.ps_matrix`), N doubled
   up to ``N_max``.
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

   The line c is put in the widest gap between the real parts of the found roots just after the
   requested ones, so that no root is near it.  N(0), the number of roots in the right half-plane,
   is counted the same way (an independent check of the unstable count).
4. **Agreement**: if N(c) equals the number of found roots with Re λ > c the list is complete in
   that half-plane ("certified"); otherwise the seeds are refined (pseudospectral, N doubled) until
   it is, or the result says "incomplete" and how many roots are missing right of which line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import dde_linear as dl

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
        out = dde.m2 * lam * lam + dde.m1 * lam + dde.m0
        dout = 2 * dde.m2 * lam + dde.m1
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
    for _ in range(blind):
        d, dd = ev(lam)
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

def quasi_polynomial(dde: dl.LinearDDE):
    """(p0, p1, J, τ) with λ^J D(λ) = p0(λ) + p1(λ) e^{−λτ} (numpy poly coefficients, highest
    first), or None when the DDE has more than one delay (module docstring).  Without a kernel
    term, J = 0 and τ is the one discrete delay."""
    mem = dde.tau > 0 and bool(np.any(dde.kernel))
    pos = sorted({t for b, t in dde.delays if t > 0 and b != 0})
    if mem:
        tau = dde.tau
        if any(abs(t - tau) > 1e-14 * max(1.0, tau) for t in pos):
            return None
    elif len(pos) == 1:
        tau = pos[0]
    else:
        return None
    if not mem:
        p0 = np.array([dde.m2, dde.m1, dde.m0 - sum(b for b, t in dde.delays if t == 0)])
        p1 = np.array([-sum(b for b, t in dde.delays if t > 0)])
        return _trim(p0), p1, 0, tau
    K = dde.kernel
    J = len(K)
    # A_j, B_j as coefficient vectors in u = 1/λ, index = power of u (0..J)
    A = np.zeros(J + 1)
    B = np.zeros(J + 1)
    A[1], B[1] = 1.0, -1.0
    SA = K[0] * A.copy()
    SB = K[0] * B.copy()
    for j in range(1, J):
        A = -j * np.roll(A, 1)
        B = -j * np.roll(B, 1)
        B[1] += -((-tau) ** j)
        SA += K[j] * A
        SB += K[j] * B
    # λ^J u^p = λ^{J−p}: coefficient of λ^{J−p}
    p0 = np.zeros(J + 3)      # index = power of λ
    p1 = np.zeros(J + 3)
    for p in range(J + 1):
        p0[J - p] -= SA[p]
        p1[J - p] -= SB[p]
    p0[J + 2] += dde.m2
    p0[J + 1] += dde.m1
    p0[J] += dde.m0
    for b, t in dde.delays:
        if t == 0:
            p0[J] -= b
        elif b:
            p1[J] -= b
    return _trim(p0[::-1]), _trim(p1[::-1]), J, tau


def _trim(p):
    nz = np.flatnonzero(p)
    return p[nz[0]:] if len(nz) else p[:0]


def chain_seeds(dde: dl.LinearDDE, jmax: int, iters: int = 3) -> np.ndarray | None:
    """Seeds in the upper half-plane from the quasi-polynomial form (module docstring), or None."""
    qp = quasi_polynomial(dde)
    if qp is None:
        return None
    p0, p1, J, tau = qp
    seeds = []
    if len(p0) > 1:
        seeds.append(np.roots(p0))
    s01 = _trim(np.polyadd(p0, p1))
    if len(s01) > 1:
        seeds.append(np.roots(s01))
    if len(p1) and np.any(p1):
        j = np.arange(0, jmax + 1)
        lam = (2j * np.pi * j + 1j * np.pi - 1.0) / tau
        with np.errstate(all="ignore"):
            for _ in range(iters):
                r = -np.polyval(p0, lam) / np.polyval(p1, lam)
                lam = (-np.log(r) + 2j * np.pi * j) / tau
                # every iterate is a seed: for small j the map need not contract and an early
                # iterate can be nearer a root than the last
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

    ∫_0^τ s^p e^{−cs} ds by Gauss–Legendre: 24 nodes for |c|τ <= 20 (relative error below
    (|c|τ/2)^48/48! < 1e-13), else 80; a relative margin of 1e-9 covers that and rounding."""
    K = np.abs(dde.kernel)
    J = len(K)
    bq = b1 = b2 = 0.0
    if dde.tau > 0 and K.any():
        X, Wt = (_GL_X, _GL_W) if abs(c) * dde.tau <= 20 else (_GL80_X, _GL80_W)
        s = dde.tau * (X + 1) / 2
        w = dde.tau * Wt / 2 * np.exp(-c * s)
        mom = (s[None, :] ** np.arange(J + 2)[:, None]) @ w          # ∫ s^p e^{−cs}, p = 0..J+1
        bq = float(K @ mom[:J]) * (1 + 1e-9)
        b1 = float(K @ mom[1:J + 1]) * (1 + 1e-9)
        b2 = float(K @ mom[2:J + 2]) * (1 + 1e-9)
    for b, t in dde.delays:
        f = abs(b) * math.exp(-c * t)
        bq += f
        b1 += f * t
        b2 += f * t * t
    return bq, b1, b2 + 2 * dde.m2


def _line_setup(dde: dl.LinearDDE, c: float, ev):
    """(W, tail, b2) for the line Re λ = c: the head [0, W], the exact tail change of argument and
    the bound of |D″| (module docstring)."""
    bq, _, b2 = _bounds(dde, c)
    m2, m1, m0 = dde.m2, dde.m1, dde.m0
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
    Dt, _ = ev(np.array([zt]))
    Pt = np.polyval(P, zt)
    tail = float(np.sum(np.pi / 2 - np.angle(zt - proots))) - float(np.angle(Dt[0] / Pt))
    return W, tail, b2


def count_lines(dde: dl.LinearDDE, cs, *, ev=None, max_rounds: int = 40, max_points: int = 100000):
    """N(c) for each c in ``cs`` (number of roots with Re λ > c, argument principle on the line;
    module docstring), all lines evaluated together.  Returns a list of counts (None where the
    count failed: a root on or too near that line)."""
    ev = ev or _Eval(dde)
    order = 2 if dde.m2 > 0 else 1
    setups = [_line_setup(dde, float(c), ev) for c in cs]
    oms, Ds, dDs, alive = [], [], [], []
    sizes = []
    for (W, _, _), c in zip(setups, cs):
        M = int(min(max(24, 3 * W * dde.tau_max + 12), 4096))
        oms.append(np.linspace(0.0, W, M))
        sizes.append(M)
    z = np.concatenate([c + 1j * om for c, om in zip(cs, oms)])
    Dall, dDall = ev(z)
    pos = np.cumsum([0] + sizes)
    for k in range(len(cs)):
        D = Dall[pos[k]:pos[k + 1]].copy()
        D[0] = D[0].real + 0j            # D is real on the real axis
        Ds.append(D)
        dDs.append(dDall[pos[k]:pos[k + 1]])
        alive.append(bool(abs(D[0]) > 0 and np.all(np.isfinite(D))))
    n_eval = len(z)
    done = [not a for a in alive]
    for _ in range(max_rounds):
        mids, bads = [], []
        for k in range(len(cs)):
            if done[k]:
                mids.append(None)
                bads.append(None)
                continue
            om, D, dD = oms[k], Ds[k], dDs[k]
            b2 = setups[k][2]
            h = np.diff(om)
            a = np.abs(D)
            da = np.abs(dD)
            # the largest step from each sample that keeps |D′| h + B2 h²/2 below |D|
            hr = 2 * a / (da + np.sqrt(da * da + 2 * b2 * a))
            hmax = np.maximum(hr[:-1], hr[1:])
            ok = h < hmax * (1 - 1e-12)
            if ok.all():
                done[k] = True
                mids.append(None)
                bads.append(None)
                continue
            bad = np.nonzero(~ok)[0]
            if np.min(h[bad]) < 1e-13 * max(1.0, om[-1]):
                alive[k] = False
                done[k] = True
                mids.append(None)
                bads.append(None)
                continue
            # split each failing segment into pieces of about the admissible size (at most 64
            # per round; the next round checks the new samples)
            npc = np.clip(np.ceil(h[bad] / np.maximum(hmax[bad], 1e-300) * 1.1), 2, 64).astype(int)
            rep = np.repeat(bad, npc - 1)
            first = np.repeat(np.cumsum(npc - 1) - (npc - 1), npc - 1)
            frac = (np.arange(rep.size) - first + 1) / np.repeat(npc, npc - 1)
            bads.append(rep)
            mids.append(om[rep] + frac * h[rep])
        if all(done):
            break
        zs = np.concatenate([cs[k] + 1j * m for k, m in enumerate(mids) if m is not None])
        n_eval += len(zs)
        if n_eval > max_points:
            return [None] * len(cs)
        Dm, dDm = ev(zs)
        p = 0
        for k, m in enumerate(mids):
            if m is None:
                continue
            n = len(m)
            oms[k] = np.insert(oms[k], bads[k] + 1, m)
            Ds[k] = np.insert(Ds[k], bads[k] + 1, Dm[p:p + n])
            dDs[k] = np.insert(dDs[k], bads[k] + 1, dDm[p:p + n])
            p += n
    out = []
    for k in range(len(cs)):
        assert np.all(np.diff(oms[k]) > 0)
        if not (alive[k] and done[k]):
            out.append(None)
            continue
        D = Ds[k]
        total = float(np.sum(np.angle(D[1:] / D[:-1]))) + setups[k][1]
        n = order / 2 - total / np.pi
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
    """A line Re λ = c with at least n listed roots right of it, in the widest gap of the next few."""
    re = np.unique(np.round(roots.real, 12))[::-1]           # distinct real parts, descending
    # index of the real part of the n-th root
    rn = roots[min(n, len(roots)) - 1].real
    k = int(np.searchsorted(-re, -rn + 1e-9 * (1 + abs(rn)), side="right"))
    k = max(k, 1)
    if k >= len(re):
        return float(re[-1]) - 1.0
    cands = range(k, min(k + 4, len(re)))
    best = max(cands, key=lambda i: (re[i - 1] - re[i]) / (1 + abs(re[i - 1])))
    return float(0.5 * (re[best - 1] + re[best]))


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


def _certified(dde, n_roots, extra_seeds, N_max, jmax):
    ev = _Eval(dde)
    history = []
    pool = np.zeros(0, complex)
    if jmax is None:
        jmax = int(min(200, math.ceil(dde.freq_bound() * dde.tau_max / (2 * math.pi)))) + n_roots // 2 + 3
    s = chain_seeds(dde, jmax)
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
        r = np.roots([dde.m2, dde.m1, dde.m0] if dde.m2 > 0 else [dde.m1, dde.m0]).astype(complex)
        r = r[r.imag >= 0]
        s = r
        how = "polynomial roots (no memory term)"
    finite = not np.any(dde.kernel) and not any(b for b, _ in dde.delays)
    if not finite:
        # real roots: a grid on the real axis from a little left of the n-th seed to the bound
        srt = np.sort(s.real)[::-1]
        lo = float(srt[min(n_roots, len(srt)) - 1]) - 2.0 / dde.tau_max if len(srt) else -20.0 / dde.tau_max
        real_lo = min(lo, -1.0 / dde.tau_max)
        s = np.concatenate([s, real_seeds(ev, real_lo, dde.freq_bound() * 1.01 + 1e-3)])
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
