r"""Compiled (Numba) first pass of :func:`.roots.certified_spectrum` for one DDE in the
quasi-polynomial form λ^J D(λ) = p0(λ) + p1(λ) e^{−λτ}: :func:`certify` takes the coefficients
of the :class:`.linear.LinearDDE` and returns the sorted roots, the cut and both counts.

The same method, step for step, as the Python first pass of ``dde_roots._certified`` (chain and
real-axis seeds, Newton, deduplication, the line in the widest gap, the argument-principle counts
on that line and on the imaginary axis with the same disc test and the same bounds): the numpy
version spends ~90 % of its 1.5–2 ms per point in the per-call cost of small-array numpy
operations (~1 µs each, ~1,500 of them), which a compiled loop does not have.  Anything the first
pass cannot certify (count and list still disagree after the real-axis search is extended to the
cut, a count that fails) is handed back, and the caller runs the full Python method
(pseudospectral seeds, shifted lines) — so results are certified exactly as there.

Numba (a JIT compiler for numerical Python, the field's standard for tight loops) compiles this
module on first use and caches the machine code beside it (``cache=True``); without Numba, or if
compilation fails, :data:`AVAILABLE` is False and the Python path is used.
"""

from __future__ import annotations

import math

import numpy as np

try:                                    # optional accelerator: the Python path is complete without it
    import numba as _nb
    from numba.core.errors import NumbaError as CompileError
    AVAILABLE = True
except Exception:                       # pragma: no cover - depends on the installation
    _nb = None
    AVAILABLE = False

    class CompileError(Exception):
        """Stands for Numba's errors when Numba is absent."""

_GL24_X, _GL24_W = np.polynomial.legendre.leggauss(24)


def _njit(f):
    # error_model="numpy": x/0 gives inf/nan as numpy does (the Python method relies on that: a
    # diverging Newton start becomes non-finite and is dropped), instead of raising
    return _nb.njit(cache=True, nogil=True, error_model="numpy")(f) if AVAILABLE else f


@_njit
def _round12(x):
    """np.round(x, 12) (round half to even at the 12th decimal), as numpy does it."""
    return np.round(x * 1e12) / 1e12


@_njit
def _sort_desc(a):
    """A sorted copy of a, largest first (insertion sort: the arrays here are short)."""
    b = a.copy()
    for i in range(1, b.shape[0]):
        v = b[i]
        k = i - 1
        while k >= 0 and b[k] < v:
            b[k + 1] = b[k]
            k -= 1
        b[k + 1] = v
    return b


@_njit
def _cdiv(a, b):
    """a / b, NaN for b = 0 (numpy's answer; Numba raises ZeroDivisionError for complex b = 0)."""
    if b == 0:
        return complex(np.nan, np.nan)
    return a / b


@_njit
def _ev(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, exact):
    """D(λ), D′(λ): the quasi-polynomial (Horner on the four coefficient columns of C), D = F/λ^J,
    D′ = (F′ − J F/λ)/λ^J; for |λ| < rs (``exact``) the Gauss–Legendre sum of the kernel instead
    (``dde_roots._Lean``)."""
    if exact and rs > 0.0 and abs(lam) < rs:
        acc = 0j
        dacc = 0j
        for i in range(th.shape[0]):
            e = np.exp(lam * th[i])
            acc += e * wg[i]
            dacc += e * wgt[i]
        D = (m2 * lam + m1) * lam + m0 - acc
        dD = 2.0 * m2 * lam + m1 - dacc
        for k in range(db.shape[0]):
            eb = db[k] * np.exp(-lam * dt[k])
            D -= eb
            dD += dt[k] * eb
        return D, dD
    n = C.shape[0]
    c0 = 0j
    c1 = 0j
    c2 = 0j
    c3 = 0j
    for k in range(n - 1, -1, -1):
        c0 = c0 * lam + C[k, 0]
        c1 = c1 * lam + C[k, 1]
        c2 = c2 * lam + C[k, 2]
        c3 = c3 * lam + C[k, 3]
    e = np.exp(-tau * lam)
    F = c0 + c2 * e
    dF = c1 + c3 * e
    if J == 0:
        return F, dF
    lj = lam ** J
    return _cdiv(F, lj), _cdiv(dF - J * _cdiv(F, lam), lj)


@_njit
def _newton1(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt):
    """Newton from one start as ``dde_roots._newton``: 5 quasi-polynomial steps, up to 5 exact
    ones until |step| <= 1e-11 (1 + |λ|), one more; returns (λ, |D|, |D/D′|, converged)."""
    for _ in range(5):
        d, dd = _ev(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, False)
        st = _cdiv(d, dd)
        if np.isfinite(st.real) and np.isfinite(st.imag):
            lam = lam - st
    conv = False
    for _ in range(5):
        d, dd = _ev(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, True)
        st = _cdiv(d, dd)
        if not (np.isfinite(st.real) and np.isfinite(st.imag)):
            break
        lam = lam - st
        if abs(st) <= 1e-11 * (1.0 + abs(lam)):
            conv = True
            break
    d, dd = _ev(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, True)
    st = _cdiv(d, dd)
    if conv and np.isfinite(st.real) and np.isfinite(st.imag):
        lam = lam - st
    d, dd = _ev(lam, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, True)
    err = abs(_cdiv(d, dd))
    fin = np.isfinite(d.real) and np.isfinite(d.imag) and np.isfinite(err)
    return lam, abs(d), err, conv and fin


@_njit
def _bounds(c, tau, Kabs, db, dt, m2, glx, glw):
    """(B_Q, B_2) on the line Re λ = c, as ``dde_roots._bounds``."""
    J = Kabs.shape[0]
    bq = 0.0
    b2 = 0.0
    if tau > 0 and J > 0:
        npan = max(1, int(math.ceil(abs(c) * tau / 20.0)))
        h = tau / npan
        mom = np.zeros(J + 2)
        for p_ in range(npan):
            for i in range(glx.shape[0]):
                s = h * (p_ + (glx[i] + 1.0) / 2.0)
                w = h * glw[i] / 2.0 * math.exp(-c * s)
                sp = 1.0
                for q in range(J + 2):
                    mom[q] += sp * w
                    sp *= s
        for j in range(J):
            bq += Kabs[j] * mom[j]
            b2 += Kabs[j] * mom[j + 2]
        bq *= 1 + 1e-9
        b2 *= 1 + 1e-9
    for k in range(db.shape[0]):
        f = abs(db[k]) * math.exp(-c * dt[k])
        bq += f
        b2 += f * dt[k] * dt[k]
    return bq, b2 + 2 * m2


@_njit
def _sample(c, w, b2, first, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt):
    """D at c + iω and the largest step from there that keeps |D′| h + B2 h²/2 below |D| (the disc
    test of ``dde_roots.count_lines``); ok False where D is not finite (or 0 on the real axis)."""
    d, dd = _ev(c + 1j * w, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, True)
    if first:
        d = complex(d.real, 0.0)        # D is real on the real axis
        if d == 0:
            return d, 0.0, False
    if not (np.isfinite(d.real) and np.isfinite(d.imag) and np.isfinite(dd.real) and np.isfinite(dd.imag)):
        return d, 0.0, False
    a = abs(d)
    da = abs(dd)
    return d, 2 * a / (da + math.sqrt(da * da + 2 * b2 * a)), True


@_njit
def _push(sw, sD, sh, top, wl, Dl, hl, wr, Dr, hr):
    """Put the segment (ωl, Dl, hl)–(ωr, Dr, hr) on the stack; returns the new top."""
    sw[top, 0], sD[top, 0], sh[top, 0] = wl, Dl, hl
    sw[top, 1], sD[top, 1], sh[top, 1] = wr, Dr, hr
    return top + 1


@_njit
def _count(c, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, Kabs, taumax, glx, glw):
    """N(c), the number of roots right of Re λ = c (argument principle, ``dde_roots.count_lines``
    with the same tail, head sampling and disc test); −1 if the count fails."""
    bq, b2 = _bounds(c, tau, Kabs, db, dt, m2, glx, glw)
    if m2 > 0:
        W = (abs(m1) + math.sqrt(m1 * m1 + 4 * m2 * (abs(m0) + bq))) / (2 * m2)
        W = max(W, abs(m1) / (2 * m2))
        sq = np.sqrt(complex(m1 * m1 - 4 * m2 * m0))
        r1 = (-m1 + sq) / (2 * m2)
        r2 = (-m1 - sq) / (2 * m2)
        W = W * (1 + 1e-9) + 1e-9 + max(abs(r1.imag), abs(r2.imag))
        zt = c + 1j * W
        tail = (math.pi / 2 - np.angle(zt - r1)) + (math.pi / 2 - np.angle(zt - r2))
        Pz = (m2 * zt + m1) * zt + m0
        order = 2.0
    else:
        W = (abs(m0) + bq) / m1
        r1 = complex(-m0 / m1)
        W = W * (1 + 1e-9) + 1e-9 + abs(r1.imag)
        zt = c + 1j * W
        tail = math.pi / 2 - np.angle(zt - r1)
        Pz = m1 * zt + m0
        order = 1.0
    M = int(min(max(24.0, 0.5 * W * taumax + 12), 4096.0))
    # segments still to check, a stack: ω, D and admissible step h at the left (column 0) and the
    # right end (column 1)
    cap = 1 << 16
    sw = np.empty((cap, 2))
    sD = np.empty((cap, 2), dtype=np.complex128)
    sh = np.empty((cap, 2))
    top = 0
    total = 0.0
    D_end = 0j
    n_eval = 0
    for k in range(M):
        w = W * k / (M - 1)
        d, hr, ok = _sample(c, w, b2, k == 0, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt)
        n_eval += 1
        if not ok:
            return -1
        if k > 0:
            if top >= cap - 1:
                return -1
            top = _push(sw, sD, sh, top, sw[cap - 1, 0], sD[cap - 1, 0], sh[cap - 1, 0], w, d, hr)
        sw[cap - 1, 0], sD[cap - 1, 0], sh[cap - 1, 0] = w, d, hr     # the previous sample, kept in the last slot
        D_end = d
    while top > 0:
        top -= 1
        wl, Dl, hl = sw[top, 0], sD[top, 0], sh[top, 0]
        wr, Dr, hrr = sw[top, 1], sD[top, 1], sh[top, 1]
        h = wr - wl
        hmax = max(hl, hrr)
        if h < hmax * (1 - 1e-12):
            total += np.angle(_cdiv(Dr, Dl))
            continue
        if h < 1e-13 * max(1.0, wr):
            return -1
        npc = int(min(max(math.ceil(h / max(hmax, 1e-300) * 1.1), 2.0), 64.0))
        n_eval += npc - 1
        if n_eval > 100000 or top + npc >= cap - 1:
            return -1
        pw, pD, ph = wl, Dl, hl
        for q in range(1, npc + 1):
            if q < npc:
                w = wl + q / npc * h
                d, hh, ok = _sample(c, w, b2, False, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt)
                if not ok:
                    return -1
            else:
                w, d, hh = wr, Dr, hrr
            top = _push(sw, sD, sh, top, pw, pD, ph, w, d, hh)
            pw, pD, ph = w, d, hh
    tot = total + tail - np.angle(_cdiv(D_end, Pz))
    nv = order / 2 - tot / math.pi
    nr = int(round(nv))
    if abs(nv - nr) < 1e-6:
        return nr
    return -1


@_njit
def _real_seeds(lo, hi, G, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt):
    """Seeds for real roots in [lo, hi] (``dde_roots.real_seeds``): midpoints of the sign changes of
    D on a G-point grid, the local minima of |D|, and those minima just above the axis."""
    xg = np.empty(G)
    Dg = np.empty(G)
    for i in range(G):
        xg[i] = lo + (hi - lo) * i / (G - 1)
        d, dd = _ev(complex(xg[i], 0.0), C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, True)
        Dg[i] = d.real
    hg = xg[1] - xg[0]
    extra = np.empty(3 * G, dtype=np.complex128)
    ne = 0
    for i in range(G - 1):
        if np.sign(Dg[i]) * np.sign(Dg[i + 1]) <= 0:
            extra[ne] = 0.5 * (xg[i] + xg[i + 1])
            ne += 1
    nmin = 0
    for i in range(1, G - 1):
        if abs(Dg[i]) < abs(Dg[i - 1]) and abs(Dg[i]) < abs(Dg[i + 1]):
            extra[ne + nmin] = xg[i]
            nmin += 1
    for q in range(nmin):               # the same minima, just above the axis
        extra[ne + nmin + q] = extra[ne + q] + 1j * hg
    return extra[:ne + 2 * nmin]


@_njit
def first_pass(C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, Kabs, taumax, poly_seeds, rho, jmax,
               n_roots, glx, glw):
    """Seeds, Newton, the cut and the two counts (``dde_roots._certified``, first attempt).

    Returns (roots, residuals, errors, cut, count_cut, count_0); roots sorted rightmost first with
    conjugates; counts −1 when they failed; count_0 = −2 when not made (cut = 0)."""
    TWO_PI = 2 * math.pi
    # -- seeds (upper half-plane)
    ns = poly_seeds.shape[0] + 2 * (jmax + 1)
    s = np.empty(2 * ns + 256, dtype=np.complex128)
    m = 0
    for i in range(poly_seeds.shape[0]):
        s[m] = poly_seeds[i]
        m += 1
    # the root chains (p1 != 0 here: certify returns before otherwise)
    for j in range(jmax + 1):
        lam = (1j * (TWO_PI * j + math.pi) - 1.0) / tau
        for it in range(3):
            c0 = 0j
            c2 = 0j
            for k in range(C.shape[0] - 1, -1, -1):
                c0 = c0 * lam + C[k, 0]
                c2 = c2 * lam + C[k, 2]
            r = _cdiv(-c0, c2)
            if r == 0 or not (np.isfinite(r.real) and np.isfinite(r.imag)):
                lam = complex(np.nan, np.nan)
                break
            lam = (-np.log(r) + 1j * TWO_PI * j) / tau
            if it == 0 or it == 2:
                s[m] = lam
                m += 1
    k2 = 0
    for i in range(m):
        z = s[i]
        if not (np.isfinite(z.real) and np.isfinite(z.imag)):
            continue
        if z.imag < 0:
            z = z.conjugate()
        s[k2] = z
        k2 += 1
    m = k2
    mm = m
    for i in range(mm):                 # a real seed stays real under Newton: also start above the axis
        z = s[i]
        if abs(z.imag) < 1e-9 * (1 + abs(z)):
            s[m] = z + 0.05j * (1 + abs(z))
            m += 1
    if J > 0:
        k2 = 0
        for i in range(m):
            if abs(s[i]) * tau > 1e-6:
                s[k2] = s[i]
                k2 += 1
        m = k2
    # -- real-axis seeds: sign changes and local minima of D on a grid
    re = _sort_desc(s[:m].real.copy())
    if m > 0:
        lo = re[min(n_roots, m) - 1] - 2.0 / taumax
    else:
        lo = -20.0 / taumax
    real_lo = min(lo, -1.0 / taumax)
    extra = _real_seeds(real_lo, rho * 1.01 + 1e-3, 64, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt)
    allS = np.empty(m + extra.shape[0], dtype=np.complex128)
    allS[:m] = s[:m]
    allS[m:] = extra
    # the pool of distinct roots (upper half-plane), grown by each round of seeds
    L = np.empty(allS.shape[0] + 4096, dtype=np.complex128)
    R = np.empty(L.shape[0])
    E = np.empty(L.shape[0])
    nk = 0
    for _round in range(40):
        # -- Newton, keep the converged, snap real roots, deduplicate (``dde_roots._collect``)
        for i in range(allS.shape[0]):
            lam, res, err, conv = _newton1(allS[i], C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt)
            if not (conv and err <= 1e-10 * (1 + abs(lam))):
                continue
            if abs(lam.imag) <= 1e-12 * (1 + abs(lam)):
                lam = complex(lam.real, 0.0)
            if lam.imag < 0:
                lam = lam.conjugate()
            tol = 1e-8 * (1 + abs(lam))
            dup = False
            for k in range(nk):
                if abs(lam - L[k]) <= tol:
                    dup = True
                    break
            if dup or nk >= L.shape[0]:
                continue
            L[nk] = lam
            R[nk] = res
            E[nk] = err
            nk += 1
        roots, resid, errs, cut = _sorted_and_cut(L[:nk], R[:nk], E[:nk], n_roots)
        nf = roots.shape[0]
        if nf == 0:
            return roots, resid, errs, 0.0, -1, -2
        cc = _count(cut, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, Kabs, taumax, glx, glw)
        listed = 0
        for i in range(nf):
            if roots[i].real > cut:
                listed += 1
        if cc >= 0 and (cc != listed or listed < n_roots) and cut < real_lo:
            # the real axis was searched only down to real_lo: extend it to the cut (as the
            # Python method does) and go again
            new_lo = cut - 0.5 / taumax
            allS = _real_seeds(new_lo, real_lo, 48, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt)
            real_lo = new_lo
            continue
        if cut == 0.0:
            return roots, resid, errs, cut, cc, -2
        c0 = _count(0.0, C, J, tau, rs, th, wg, wgt, m2, m1, m0, db, dt, Kabs, taumax, glx, glw)
        return roots, resid, errs, cut, cc, c0
    return roots, resid, errs, cut, -1, -2


@_njit
def _sorted_and_cut(L, R, E, n_roots):
    """Conjugates added, rightmost first, upper before lower (``dde_roots._full``), and the line
    in the widest gap after the n-th root (``dde_roots._choose_cut``)."""
    nk = L.shape[0]
    nf = 0
    for i in range(nk):
        nf += 2 if L[i].imag > 0 else 1
    FL = np.empty(nf, dtype=np.complex128)
    FR = np.empty(nf)
    FE = np.empty(nf)
    q = 0
    for i in range(nk):
        FL[q], FR[q], FE[q] = L[i], R[i], E[i]
        q += 1
    for i in range(nk):
        if L[i].imag > 0:
            FL[q], FR[q], FE[q] = L[i].conjugate(), R[i], E[i]
            q += 1
    key1 = np.empty(nf)
    for i in range(nf):
        key1[i] = -_round12(FL[i].real)
    order = np.empty(nf, dtype=np.int64)
    for i in range(nf):
        order[i] = i
    for i in range(1, nf):              # insertion sort on (−Re rounded, −Im); stable as lexsort
        o = order[i]
        k = i - 1
        while k >= 0 and (key1[order[k]] > key1[o] or
                          (key1[order[k]] == key1[o] and -FL[order[k]].imag > -FL[o].imag)):
            order[k + 1] = order[k]
            k -= 1
        order[k + 1] = o
    roots = np.empty(nf, dtype=np.complex128)
    resid = np.empty(nf)
    errs = np.empty(nf)
    for i in range(nf):
        roots[i], resid[i], errs[i] = FL[order[i]], FR[order[i]], FE[order[i]]
    if nf == 0:
        return roots, resid, errs, 0.0
    dist = np.empty(nf)
    nd = 0
    for i in range(nf):
        x = _round12(roots[i].real)
        new = True
        for k in range(nd):
            if dist[k] == x:
                new = False
                break
        if new:
            dist[nd] = x
            nd += 1
    dd_ = _sort_desc(dist[:nd])
    rn = roots[min(n_roots, nf) - 1].real
    kk = 0
    for i in range(nd):
        if dd_[i] >= rn - 1e-9 * (1 + abs(rn)):
            kk += 1
    kk = max(kk, 1)
    if kk >= nd:
        cut = dd_[nd - 1] - 1.0
    else:
        best = kk
        bestv = -1e300
        for i in range(kk, min(kk + 4, nd)):
            v = (dd_[i - 1] - dd_[i]) / (1 + abs(dd_[i - 1]))
            if v > bestv:
                bestv = v
                best = i
        cut = 0.5 * (dd_[best - 1] + dd_[best])
    return roots, resid, errs, cut


_GL16_X, _GL16_W = np.polynomial.legendre.leggauss(16)


@_njit
def _companion_roots(a, b):
    """Zeros of two polynomials (coefficients by increasing power, trailing zeros allowed): the
    eigenvalues of one block-diagonal complex matrix of their companions (``dde_roots._roots``)."""
    da = a.shape[0] - 1
    while da > 0 and a[da] == 0:
        da -= 1
    db_ = b.shape[0] - 1
    while db_ > 0 and b[db_] == 0:
        db_ -= 1
    n = da + db_
    if n == 0:
        return np.zeros(0, dtype=np.complex128)
    M = np.zeros((n, n), dtype=np.complex128)
    o = 0
    for p, d in ((a, da), (b, db_)):
        for k in range(d):
            M[o, o + k] = -p[d - 1 - k] / p[d]
        for k in range(1, d):
            M[o + k, o + k - 1] = 1.0
        o += d
    return np.linalg.eigvals(M)


@_njit
def certify(m2, m1, m0, tau, K, db, dt, tau_q, taumax, mem, n_roots, jmax, extra_seeds, glx16, glw16, glx, glw):
    """The whole first pass from the DDE's coefficients: the quasi-polynomial (``quasi_polynomial``:
    λ^J D = p0 + p1 e^{−λτ_q}), its coefficient columns and quadrature (``_Lean``), the frequency
    bound (``LinearDDE.freq_bound``), the polynomial seeds, then :func:`first_pass`.  ``tau_q``: the delay
    of the quasi-polynomial, ``taumax``: the largest delay (``LinearDDE.tau_max``); ``jmax`` < 0:
    from the bound.  Returns (roots, residuals, errors, cut, count_cut, count_0), or an empty list with
    count −3 when the structure has no memory-free delay term to chain on."""
    J = K.shape[0] if mem else 0
    n = J + 3
    p0 = np.zeros(n)                    # increasing powers of λ
    p1 = np.zeros(n)
    if mem:
        A = np.zeros(J + 1)
        B = np.zeros(J + 1)
        A[1] = 1.0
        B[1] = -1.0
        SA = K[0] * A
        SB = K[0] * B
        for j in range(1, J):
            A2 = np.zeros(J + 1)
            B2 = np.zeros(J + 1)
            for q in range(1, J + 1):
                A2[q] = -j * A[q - 1]
                B2[q] = -j * B[q - 1]
            A = A2
            B = B2
            B[1] += -((-tau) ** j)
            SA = SA + K[j] * A
            SB = SB + K[j] * B
        for q in range(J + 1):
            p0[J - q] -= SA[q]
            p1[J - q] -= SB[q]
        p0[J + 2] += m2
        p0[J + 1] += m1
        p0[J] += m0
        for k in range(db.shape[0]):
            if dt[k] == 0:
                p0[J] -= db[k]
            elif db[k] != 0:
                p1[J] -= db[k]
    else:
        p0[2] = m2
        p0[1] = m1
        p0[0] = m0
        for k in range(db.shape[0]):
            if dt[k] == 0:
                p0[0] -= db[k]
            else:
                p1[0] -= db[k]
    has_p1 = False
    for k in range(n):
        if p1[k] != 0:
            has_p1 = True
    if not has_p1:
        return np.zeros(0, dtype=np.complex128), np.zeros(0), np.zeros(0), 0.0, -3, -2
    C = np.zeros((n, 4), dtype=np.complex128)
    for k in range(n):
        C[k, 0] = p0[k]
        C[k, 2] = p1[k]
        if k > 0:
            C[k - 1, 1] = k * p0[k]
            C[k - 1, 3] = k * p1[k]
    for k in range(n):
        C[k, 3] -= tau_q * C[k, 2]
    if mem:
        rs = (0.5 if J <= 3 else 1.0) / tau
        th = tau * (glx16 - 1) / 2
        g = np.zeros(th.shape[0])
        for j in range(J - 1, -1, -1):
            g = g * th + K[j]
        wg = (g * tau * glw16 / 2) + 0j
        wgt = wg * th
        Kabs = np.abs(K)
        B0 = 0.0
        for j in range(J):
            B0 += abs(K[j]) * tau ** (j + 1) / (j + 1)
    else:
        rs = 0.0
        th = np.zeros(0)
        wg = np.zeros(0, dtype=np.complex128)
        wgt = np.zeros(0, dtype=np.complex128)
        Kabs = np.zeros(0)
        B0 = 0.0
    Bd = 0.0
    for k in range(db.shape[0]):
        Bd += abs(db[k])
    Cb = abs(m0) + B0 + Bd
    if m2 > 0:
        rho = (abs(m1) + math.sqrt(m1 * m1 + 4 * m2 * Cb)) / (2 * m2)
    else:
        rho = Cb / m1
    if jmax < 0:
        jmax = int(min(200.0, math.ceil(rho * taumax / (2 * math.pi)))) + n_roots // 2 + 3
    s01 = p0 + p1
    ps0 = _companion_roots(p0, s01)
    ps = np.empty(ps0.shape[0] + extra_seeds.shape[0], dtype=np.complex128)
    ps[:ps0.shape[0]] = ps0
    ps[ps0.shape[0]:] = extra_seeds
    return first_pass(C, J, tau_q, rs, th, wg, wgt, m2, m1, m0, db, dt, Kabs, taumax, ps, rho, jmax, n_roots,
                      glx, glw)


#: When the compiled pass is used (environment variable ``SHIMMY_FMU_JIT``):
#: ``"background"`` (default): when Numba has machine code for it (compiled in this process or
#: cached by an earlier one, ~1 s to load once); while there is none, the same method runs in numpy
#: (~2 ms instead of ~0.25 ms per point) and one low-priority process compiles it in the background
#: (once per machine: a lock file beside the cache), so that the first command after installing
#: never waits 10–20 s for a compiler; ``"eager"``: compile in this process at first use (the wait
#: is announced once), or, while another process is compiling it, wait for that one and load its cache;
#: ``"off"``: numpy only.
JIT_MODES = ("background", "eager", "off")


def mode() -> str:
    """The policy in force (:data:`JIT_MODES`); an unknown value of ``SHIMMY_FMU_JIT`` is an error."""
    import os
    m = os.environ.get("SHIMMY_FMU_JIT", "background").strip().lower() or "background"
    if m not in JIT_MODES:
        from shimmy_fmu.errors import ParameterError
        raise ParameterError(f"SHIMMY_FMU_JIT = {m!r} is not one of {', '.join(JIT_MODES)}")
    return m


def _index_path() -> str | None:
    try:                                # Numba's cache index of certify (an internal path: best effort)
        return certify._cache._cache_file._index_path
    except AttributeError:              # pragma: no cover - another Numba version
        return None


def ready() -> bool:
    """True when :func:`certify` runs without compiling: compiled in this process, or Numba's cache
    holds it (then the first call only loads the machine code, ~1 s)."""
    import os
    if not AVAILABLE:
        return False
    if getattr(certify, "signatures", None):
        return True
    idx = _index_path()
    return idx is not None and os.path.exists(idx)


def use_compiled() -> bool:
    """Whether the caller should run :func:`certify` now, by :func:`mode`; in ``"background"``
    mode without machine code it starts the background compilation (once) and answers False."""
    if not AVAILABLE:
        return False
    m = mode()
    if m == "off":
        return False
    if ready():
        return True
    if m == "eager":
        if wait_for_background_compilation() and ready():
            return True                 # another process just compiled it: load its cache, no second compile
        announce_compilation()
        return True
    start_background_compilation()
    return False


_background_started = False


def _lock_path() -> str | None:
    import os
    idx = _index_path()
    return None if idx is None else os.path.join(os.path.dirname(idx), "shimmy_fmu_jit.lock")


def _compiling_pid() -> int | None:
    """The process id of a compilation running on this machine in another process (its lock file), or None
    (also in the compiling process itself, which must not wait for itself)."""
    import os
    lock = _lock_path()
    try:
        pid = int(open(lock).read().strip() or 0) if lock and os.path.exists(lock) else 0
        if pid and pid != os.getpid():
            os.kill(pid, 0)
            try:                        # a finished child of this process not reaped yet is no compilation
                with open(f"/proc/{pid}/stat") as f:
                    if f.read().rsplit(")", 1)[1].split()[0] == "Z":
                        return None
            except (OSError, IndexError):
                pass
            return pid
    except (OSError, ValueError):
        pass
    return None


def wait_for_background_compilation(timeout: float = 180.0) -> bool:
    """When another process is compiling :func:`certify` (:func:`start_background_compilation`), wait for
    it (at most ``timeout`` s) instead of compiling the same code a second time; True if one was waited
    for."""
    import time
    if _compiling_pid() is None:
        return False
    t_end = time.monotonic() + timeout
    while _compiling_pid() is not None and not ready() and time.monotonic() < t_end:
        time.sleep(0.2)
    return True


def start_background_compilation(nice: int = 19) -> bool:
    """Start one detached, low-priority (``nice``, default 19) Python process that compiles :func:`certify`
    into Numba's cache (:func:`.roots.warm_compiled_pass`), unless one is already running on this machine (a
    lock file beside the cache, with the process id; a lock of a dead process is taken over).  Returns True
    if this call started it.  Nothing is started where the cache folder is not writable."""
    global _background_started
    import os
    import subprocess
    import sys
    if _background_started or not AVAILABLE:
        return False
    _background_started = True
    idx = _index_path()
    if idx is None:
        return False
    folder = os.path.dirname(idx)
    lock = os.path.join(folder, "shimmy_fmu_jit.lock")
    try:
        os.makedirs(folder, exist_ok=True)
        if os.path.exists(lock):
            try:
                pid = int(open(lock).read().strip() or 0)
                os.kill(pid, 0)              # alive: it is compiling already
                return False
            except (ValueError, ProcessLookupError):
                os.unlink(lock)              # stale: its process is gone
            except PermissionError:
                return False
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except OSError:                          # read-only install or a race lost: numpy path stays
        return False
    code = ("import os, sys\n"
            f"os.nice({int(nice)})\n"
            "os.environ['SHIMMY_FMU_JIT'] = 'eager'\n"
            "from shimmy_fmu.analysis.dde import roots\n"
            "try:\n    roots.warm_compiled_pass()\n"
            "finally:\n"
            "    try:\n        os.unlink(sys.argv[1])\n    except OSError:\n        pass\n")
    try:
        proc = subprocess.Popen([sys.executable, "-c", code, lock], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:                          # pragma: no cover - cannot start a process here
        os.close(fd)
        os.unlink(lock)
        return False
    os.write(fd, str(proc.pid).encode())
    os.close(fd)
    import logging
    logging.getLogger("shimmy_fmu").info(
        "shimmy-fmu: compiling the certified DDE root finder in the background (once after installing, "
        "process %d; cache %s); until then the same method runs in numpy", proc.pid, folder)
    return True


def announce_compilation() -> None:
    """Say once, through the ``shimmy_fmu`` logger (printed to stderr when logging is not
    configured), that the pass is about to be compiled, when Numba has no cache of it yet: the
    first call after installing takes 10–20 s instead of a millisecond."""
    global _announced
    if _announced or not AVAILABLE:
        return
    _announced = True
    index = _index_path()
    if index is None:                   # pragma: no cover - another Numba version
        return
    import os
    if not os.path.exists(index):
        import logging
        logging.getLogger("shimmy_fmu").warning(
            "shimmy-fmu: compiling the certified DDE root finder (once after installing, 10-20 s; "
            "the machine code is cached in %s)", os.path.dirname(index))


_announced = False

