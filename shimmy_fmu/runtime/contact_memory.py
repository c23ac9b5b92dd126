r"""The exact contact-line memory of the delay tyre (Stépán 1998, Sec. 5), numpy only.

This module runs inside FMUs: it imports nothing heavier than numpy.  The in-process simulation
(:mod:`shimmy_fmu.analysis.dde.simulate`) and the FMUs call the same code (:class:`TowedCaster`
for the towed wheel, :class:`ContactMemory` alone for a tyre force element).

Physics
-------
Wheel frame: wheel centre C, heading ψ, e_x = (cos ψ, sin ψ), e_y = (−sin ψ, cos ψ); the contact
line is x ∈ [−a, a] along e_x, the leading edge L = C + a e_x.  With σ = 0 (rigid carcass) the
leading edge lays tread tips with q = 0 on the ground, where they stay (the whole contact line
sticks).  A stuck tip at ground point r has wheel-frame coordinates

    x = (r − C)·e_x,     q = (r − C)·e_y,

so the deformed contact line *is* the part of the leading edge's past ground path that maps into
x ∈ [−a, a].  The tread pulls the rim towards its tip with c q e_y per unit length, so

    F_y = c ∫ q dx,     M_z = c ∫ x q dx        (force and aligning moment about C),
    M_contact = −c ∫ (l − x) q dx = M_z − l F_y   (torque about a king pin at C + l e_x, Eq. 11).

Differentiating r = const gives back the PDE (12)–(13); this representation solves it exactly,
along its characteristics, for any motion of the wheel (no division by the speed anywhere).

Representation
--------------
* **What is laid.**  Tread arrives at the leading edge at the rate u = (dL/dt)·e_x (the forward
  speed of the wheel centre along its heading); lateral motion of the leading edge lays no tread
  (it only shears the tip last laid).  So the path is sampled by *rolled distance*: a point is
  committed every Δs = 2a/N of ∫ u dt, placed on the chord of the last accepted step (the rolled
  distance is measured along the mid-step heading).  Standing still (u = 0) lays nothing and
  turning on the spot only moves the wheel over the stuck tips; when rolling stops and when it
  resumes, the leading edge's position is committed as a point (it is a tip laid exactly there),
  so the path of the turn itself is never mistaken for laid tread and starting again continues
  from where the leading edge is: no division by v anywhere, exact for any speed history
  including standstill.  (Turning on the spot with l ≠ a pushes the newest tips slightly ahead of
  the leading edge, by (l − a)(1 − cos Δψ); they are then out of contact: the contact line is
  clipped at x = a as well.  Where old and new tread meet after such a turn the paper's model
  itself is ambiguous over that width.)  Between committed points the path is
  represented by its chord (piecewise-linear q), and the *live segment* joins the newest committed
  point to the current leading edge (a, 0), so the torque depends continuously on the current pose.
* **Quadrature.**  F_y and M_z are line integrals over this polyline, clipped at the trailing edge
  x = −a (the crossing point is found by linear interpolation).  For a polyline they are exact:
  per segment ∫ q dx and ∫ x q dx of a linear piece.  The error against the smooth path is
  therefore the chord error, second order in Δs: relative O((k Δs)²/12) for a deformation wave
  number k.  The integrals over the committed segments are kept as running (prefix) sums of the
  ground-frame moments ∫dr_k, ∫r_i dr_k, ∫r_i r_j dr_k of each segment, so an evaluation at any
  pose costs O(1), independent of N: two explicit end segments plus a contraction of 12 moments
  with the pose.  Folds of the path in x (possible only when turning on the spot) are integrated
  as signed line integrals.
* **Bounded memory.**  Points are kept in fixed arrays of ``capacity`` entries (default 4N + 64);
  at each commit the points more than four behind the trailing edge are dropped, and when the
  arrays are full the live window is moved to their start, the local origin is moved to the
  newest point and the prefix sums are recomputed (amortised O(1); it also keeps the moments'
  magnitudes bounded, so long runs lose no precision).  Memory use is constant for arbitrarily
  long runs.
* **Default resolution** ``DEFAULT_N`` = 128 points over the contact length (Δs = 2a/128).  The
  chord error is about (2π/p)²/12 relative for p points per deformation wavelength: a shimmy at
  ω ≈ α has ωT ≈ 1/V rad over the contact length, so p ≈ 2πN·V, i.e. p ≈ 80 at V = 0.1
  (error ~5e-4 of the oscillating part) and p ≈ 16 at V = 0.02 (~1 %); measured against the
  exact geometry for 0.8 waves per contact length: 2.6e-5 at N = 128 (tests).  The cost of an
  evaluation does not depend on N, only the memory (14·(4N + 64) doubles: 64.5 kB at N = 128),
  so raise N freely for slow towing.
* **Not modelled:** backward rolling (u < 0).  The rolled-distance counter then decreases and no
  point is committed, but committed points are never taken back, so a reversal is not exact.
  Turning on the spot brings ground behind the trailing edge into the contact line (by
  (l + a)(1 − cos Δψ)); the memory keeps four points (4Δs) behind the trailing edge for this, so
  turns up to Δψ ≈ (8Δs/(l + a))^½ (0.18 rad at the defaults) are exact; beyond that, the tips
  that had already left the contact line are missing and that sliver is left out.

State for rollback: :meth:`ContactMemory.get_state` returns an independent copy of everything
that determines the future, :meth:`ContactMemory.set_state` copies it in again; restoring and
re-stepping reproduces results bit for bit.
"""

from __future__ import annotations

import math
from array import array
from typing import Callable

import numpy as np

try:  # inside an FMU the package may be absent: fall back to plain bases
    from shimmy_fmu.errors import AnalysisError as _AnalysisBase
    from shimmy_fmu.errors import ParameterError as _ParameterBase
except ImportError:  # pragma: no cover - only in stripped-down FMU resources
    _AnalysisBase, _ParameterBase = RuntimeError, ValueError

DEFAULT_N = 128
_NMOM = 12  # D_x, D_y, S_00, S_01, S_10, S_11, T_00x, T_00y, T_01x, T_01y, T_11x, T_11y
_BEHIND = 4  # points kept behind the trailing edge (turning on the spot moves the far tips outwards)


class ContactMemoryError(_AnalysisBase):
    """The contact memory cannot represent the requested motion (capacity exceeded)."""


def _check_positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise _ParameterBase(f"contact memory: '{name}' = {value!r} is not a number; give a positive number")
    if not (math.isfinite(v) and v > 0):
        raise _ParameterBase(f"contact memory: '{name}' = {value!r} is outside (0, inf); give a positive number")
    return v


def _seg_moments(x0, y0, x1, y1):
    """Ground-frame moments of straight segments (vectorised): rows of _NMOM values.

    D_k = ∫dr_k, S_ik = ∫ r_i dr_k, T_ijk = ∫ r_i r_j dr_k (symmetric in i, j).
    """
    dx, dy = x1 - x0, y1 - y0
    mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    g00 = (x0 * x0 + x1 * x1 + x0 * x1) / 3
    g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6
    g11 = (y0 * y0 + y1 * y1 + y0 * y1) / 3
    return np.stack([dx, dy, mx * dx, mx * dy, my * dx, my * dy,
                     g00 * dx, g00 * dy, g01 * dx, g01 * dy, g11 * dx, g11 * dy], axis=-1)


def _segment_integrals(x0, q0, x1, q1):
    """(∫ q dx, ∫ x q dx) over a straight piece from (x0, q0) to (x1, q1) in the wheel frame."""
    dx, dq = x1 - x0, q1 - q0
    return dx * (q0 + q1) * 0.5, dx * (x0 * q0 + 0.5 * (x0 * dq + dx * q0) + dx * dq / 3.0)


class ContactMemory:
    """The stuck contact points laid by the leading edge, for general planar motion of the wheel.

    Poses are given as the wheel centre (X, Y) [m] on the ground and the heading ψ [rad]; ground
    coordinates may be absolute (a local origin is kept internally).  For a towed caster use
    :func:`wheel_centre` (king pin at (ξ_A, η_A), caster length l).

    Typical use per accepted time step: evaluate :meth:`integrals` (or :meth:`forces`,
    :meth:`caster_torque`) at as many trial poses as the integrator needs, then :meth:`commit`
    the accepted pose.

    Args:
        a: half contact length [m], > 0.
        n: points per contact length 2a (Δs = 2a/n), integer >= 4 (default ``DEFAULT_N``).
        capacity: size of the point arrays (default 4n + 64), >= 2n + 16.

    Raises:
        ParameterError: for a non-positive or non-finite ``a`` or a bad ``n``/``capacity``.
    """

    def __init__(self, a: float, n: int = DEFAULT_N, capacity: int | None = None):
        self.a = _check_positive("a", a)
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 4:
            raise _ParameterBase(f"contact memory: resolution n = {n!r} is not an integer >= 4; "
                                 f"give e.g. n={DEFAULT_N}")
        self.n = int(n)
        self.ds = 2.0 * self.a / self.n
        cap = 4 * self.n + 64 if capacity is None else capacity
        if isinstance(cap, bool) or not isinstance(cap, (int, np.integer)) or cap < 2 * self.n + 16:
            raise _ParameterBase(f"contact memory: capacity = {capacity!r} is not an integer >= 2n + 16 = "
                                 f"{2 * self.n + 16}; omit it for the default 4n + 64")
        self.capacity = int(cap)
        # fixed C-double buffers (constant memory); element access yields plain floats, which is
        # much cheaper in the per-evaluation code than numpy scalars.  numpy views for bulk work.
        K = self.capacity
        self._px = array("d", bytes(8 * K))
        self._py = array("d", bytes(8 * K))
        self._cum = array("d", bytes(8 * K * _NMOM))
        self._vx = np.asarray(memoryview(self._px))
        self._vy = np.asarray(memoryview(self._py))
        self._vcum = np.asarray(memoryview(self._cum)).reshape(K, _NMOM)
        self._o = 0          # index of the oldest kept point
        self._h = 0          # one past the newest committed point
        self._ox = 0.0       # local origin (ground coordinates)
        self._oy = 0.0
        self._s_live = 0.0   # rolled distance of the leading edge beyond the newest point [m]
        self._lx = 0.0       # leading edge at the last commit (local coordinates)
        self._ly = 0.0
        self._lpsi = 0.0     # heading at the last commit
        self._standing = False  # the last commit rolled no distance
        self._flip = False      # rolling backwards: the internal heading is psi + pi (see _reverse)
        self._run_n = 0         # stop/resume points laid since the last regular point (_append_kink)
        self._run_s = 0.0       # rolled distance since the first point of that run [m]
        self._back = 0.0        # backward rolled distance since the wheel last rolled forwards [m]
        self._fwd = 0.0         # forward rolled distance since the wheel stopped [m]
        self.n_thinned = 0      # times a full window was thinned (_thin); the FMUs log increases
        self.n_reversals = 0    # times the rolling direction reversed (_reverse)
        self._cache_key = -1
        self._cache = None
        self._khint = 0
        self.reset_straight(0.0, 0.0, 0.0)

    # -- initial history -------------------------------------------------------------------
    def reset_straight(self, X: float, Y: float, psi: float, path_angle: float | None = None) -> None:
        """Forget everything and lay a straight past path behind the current leading edge.

        The leading edge is assumed to have come along the straight line of direction
        ``path_angle`` (default ψ: the wheel rolled straight along its heading, so the tyre is
        undeformed, q ≡ 0).  ``path_angle`` = 0 with ψ ≠ 0 is a wheel towed along ξ at the
        constant angle ψ: q(x) = (a − x) tan ψ.

        Args:
            X, Y: wheel-centre ground position [m].
            psi: heading [rad].
            path_angle: direction of the past path of the leading edge [rad]; |path_angle − ψ| < π/2.

        Raises:
            ParameterError: for non-finite values or a path that does not run backwards.
        """
        vals = [X, Y, psi] + ([] if path_angle is None else [path_angle])
        if not all(math.isfinite(float(z)) for z in vals):
            raise _ParameterBase(f"contact memory: reset_straight got non-finite pose {vals}; give finite numbers")
        beta = float(psi) if path_angle is None else float(path_angle)
        cb = math.cos(beta - psi)
        if cb <= 1e-3:
            raise _ParameterBase(f"contact memory: path_angle − psi = {beta - psi:g} rad leaves no contact line "
                                 f"behind the leading edge; give |path_angle − psi| < pi/2")
        c, s = math.cos(psi), math.sin(psi)
        Lx, Ly = X + self.a * c, Y + self.a * s
        self._ox, self._oy = Lx, Ly
        # points at rolled distances j*ds behind L, along direction beta: ground spacing ds / cos(beta - psi)
        m = self.n + 4
        step = self.ds / cb
        cbeta, sbeta = math.cos(beta), math.sin(beta)
        j = np.arange(m, -1, -1, dtype=float) * step
        self._vx[:] = 0.0
        self._vy[:] = 0.0
        self._vx[: m + 1] = -j * cbeta
        self._vy[: m + 1] = -j * sbeta
        self._o, self._h = 0, m + 1
        self._khint = 0
        self._lx, self._ly, self._lpsi = 0.0, 0.0, float(psi)
        self._s_live = 0.0
        self._standing = False
        self._flip = False
        self._run_n, self._run_s, self._back, self._fwd = 0, 0.0, 0.0, 0.0
        self._recompute_cum()
        self._drop_behind(X - self._ox, Y - self._oy, c, s)

    def _recompute_cum(self) -> None:
        o, h = self._o, self._h
        self._vcum[o] = 0.0
        if h - o >= 2:
            x, y = self._vx[o:h], self._vy[o:h]
            np.cumsum(_seg_moments(x[:-1], y[:-1], x[1:], y[1:]), axis=0, out=self._vcum[o + 1:h])
        self._cache_key = -1

    # -- evaluation ------------------------------------------------------------------------
    def integrals(self, X: float, Y: float, psi: float) -> tuple[float, float]:
        """(∫ q dx [m²], ∫ x q dx [m³]) over the contact line x ∈ [−a, a] at a trial pose.

        Args:
            X, Y: wheel-centre ground position [m].
            psi: heading [rad].

        Returns:
            The two integrals; the force is c times the first, the aligning moment about the
            wheel centre c times the second.
        """
        return self._eval(X - self._ox, Y - self._oy, math.cos(psi), math.sin(psi))

    def _eval(self, cx: float, cy: float, c: float, s: float) -> tuple[float, float]:
        """The integrals at a pose given by local wheel centre and (cos, sin) of the heading,
        in the user's frame whatever the internal rolling direction."""
        if self._flip:
            return self._integrals_flipped(cx, cy, c, s)
        return self._integrals(cx, cy, c, s)

    def _integrals_flipped(self, cx: float, cy: float, c: float, s: float) -> tuple[float, float]:
        # rolling backwards: internal heading psi + pi, x' = -x, q' = -q (see _reverse)
        F, M = self._integrals(cx, cy, -c, -s)
        return -F, M

    def _integrals(self, cx: float, cy: float, c: float, s: float) -> tuple[float, float]:
        # Fast path for the usual configuration (trailing crossing on a committed segment, newest
        # point inside the contact line), everything inlined: this runs 4 times per RK4 step.
        a = self.a
        px, py = self._px, self._py
        nl = self._h - 1
        k = self._khint
        if k < self._o or k >= nl:
            return self._integrals_general(cx, cy, c, s)
        dxk, dyk = px[k] - cx, py[k] - cy
        xk = dxk * c + dyk * s
        if xk > -a:
            return self._integrals_general(cx, cy, c, s)
        dx1, dy1 = px[k + 1] - cx, py[k + 1] - cy
        xk1 = dx1 * c + dy1 * s
        while xk1 <= -a and k + 1 < nl:
            k += 1
            dxk, dyk, xk = dx1, dy1, xk1
            dx1, dy1 = px[k + 1] - cx, py[k + 1] - cy
            xk1 = dx1 * c + dy1 * s
        self._khint = k
        dxn, dyn = px[nl] - cx, py[nl] - cy
        xn = dxn * c + dyn * s
        if xn <= -a or xn > a or xk1 <= -a:
            return self._integrals_general(cx, cy, c, s)
        qn = dyn * c - dxn * s
        qk = dyk * c - dxk * s
        qk1 = dy1 * c - dx1 * s
        q0 = qk + (-a - xk) / (xk1 - xk) * (qk1 - qk)
        d, dq = xk1 + a, qk1 - q0            # trailing piece (−a, q0) → (x_{k+1}, q_{k+1})
        F = d * (q0 + qk1) * 0.5
        M = d * (-a * q0 + 0.5 * (d * q0 - a * dq) + d * dq / 3.0)
        d = a - xn                           # live segment (x_n, q_n) → (a, 0)
        F += d * qn * 0.5
        M += d * (xn * qn + 0.5 * (d * qn - xn * qn) - d * qn / 3.0)
        if k + 1 < nl:
            (Dx, Dy, S00, S01, S10, S11, T00x, T00y, T01x, T01y, T11x, T11y) = self._moments(k + 1, nl)
            Cx = cx * c + cy * s
            Cy = cy * c - cx * s
            Dex = Dx * c + Dy * s
            Sx0, Sx1 = S00 * c + S01 * s, S10 * c + S11 * s
            eySex = c * Sx1 - s * Sx0
            exSex = c * Sx0 + s * Sx1
            Texy = c * s * ((T11x - T00x) * c + (T11y - T00y) * s) + (c * c - s * s) * (T01x * c + T01y * s)
            F += eySex - Cy * Dex
            M += Texy - Cx * eySex - Cy * exSex + Cx * Cy * Dex
        return F, M

    def _integrals_general(self, cx: float, cy: float, c: float, s: float) -> tuple[float, float]:
        a = self.a
        px, py = self._px, self._py
        h = self._h
        nl = h - 1                      # newest committed point
        k = self._trailing_index(cx, cy, c, s)
        xk = (px[k] - cx) * c + (py[k] - cy) * s
        xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s
        xn = (px[nl] - cx) * c + (py[nl] - cy) * s
        qn = -(px[nl] - cx) * s + (py[nl] - cy) * c
        if xn <= -a:
            # every committed point is behind the trailing edge: only the live segment is in contact
            f = (-a - xn) / (a - xn)
            return _segment_integrals(-a, qn * (1 - f), a, 0.0)
        qk = -(px[k] - cx) * s + (py[k] - cy) * c
        qk1 = -(px[k + 1] - cx) * s + (py[k + 1] - cy) * c
        if xk < -a:
            f = (-a - xk) / (xk1 - xk)
            F1, M1 = _segment_integrals(-a, qk + f * (qk1 - qk), xk1, qk1)
        else:  # the oldest kept point is already inside (reversing motion): start there
            F1, M1 = _segment_integrals(xk, qk, xk1, qk1)
        end = nl
        if xn <= a:
            F2, M2 = _segment_integrals(xn, qn, a, 0.0)   # live segment to the leading edge (a, 0)
        else:
            # the newest tips are ahead of the leading edge (turning at standstill): the contact line
            # ends where the committed path crosses x = a, and the live segment is not in contact
            F2 = M2 = 0.0
            xj1, qj1 = xn, qn
            end -= 1
            xj = (px[end] - cx) * c + (py[end] - cy) * s
            while xj > a and end > k + 1:
                xj1 = xj
                end -= 1
                xj = (px[end] - cx) * c + (py[end] - cy) * s
            qj1 = -(px[end + 1] - cx) * s + (py[end + 1] - cy) * c
            if xj < a:
                qj = -(px[end] - cx) * s + (py[end] - cy) * c
                f = (a - xj) / (xj1 - xj)
                F2, M2 = _segment_integrals(xj, qj, a, qj + f * (qj1 - qj))
        F, M = F1 + F2, M1 + M2
        if k + 1 < end:
            (Dx, Dy, S00, S01, S10, S11, T00x, T00y, T01x, T01y, T11x, T11y) = self._moments(k + 1, end)
            ex0, ex1, ey0, ey1 = c, s, -s, c
            Cx = cx * ex0 + cy * ex1
            Cy = cx * ey0 + cy * ey1
            Dex = Dx * ex0 + Dy * ex1
            Sx0, Sx1 = S00 * ex0 + S01 * ex1, S10 * ex0 + S11 * ex1      # S_ik ex_k
            eySex = ey0 * Sx0 + ey1 * Sx1
            exSex = ex0 * Sx0 + ex1 * Sx1
            Tx00 = T00x * ex0 + T00y * ex1
            Tx01 = T01x * ex0 + T01y * ex1
            Tx11 = T11x * ex0 + T11y * ex1
            Texy = ex0 * ey0 * Tx00 + (ex0 * ey1 + ex1 * ey0) * Tx01 + ex1 * ey1 * Tx11
            F += eySex - Cy * Dex
            M += Texy - Cx * eySex - Cy * exSex + Cx * Cy * Dex
        return F, M

    def forces(self, X: float, Y: float, psi: float, c: float) -> tuple[float, float]:
        """Lateral force F_y = c∫q dx [N] (along e_y) and aligning moment M_z = c∫x q dx [N m]
        about the wheel centre, exerted by the ground on the wheel at a trial pose.

        Args:
            X, Y, psi: wheel-centre position [m] and heading [rad].
            c: lateral tread stiffness per unit length [N/m²].
        """
        F, M = self.integrals(X, Y, psi)
        return c * F, c * M

    def caster_torque(self, xi_A: float, eta_A: float, psi: float, l: float, c: float) -> float:
        """M_contact = −c ∫ (l − x) q dx [N m] about the king pin (Eq. 11) of a towed caster.

        Args:
            xi_A, eta_A: king-pin ground position [m].
            psi: caster angle [rad].
            l: caster length [m] (king pin to wheel centre).
            c: lateral tread stiffness per unit length [N/m²].
        """
        cp, sp = math.cos(psi), math.sin(psi)
        F, M = self._eval(xi_A - l * cp - self._ox, eta_A - l * sp - self._oy, cp, sp)
        return c * (M - l * F)

    def profile(self, X: float, Y: float, psi: float, x) -> np.ndarray:
        """The lateral deformation q(x) [m] at wheel-frame abscissae ``x`` ∈ [−a, a] (for output and
        tests; vectorised, O(N)).  Assumes the contact line is a graph over x (no fold)."""
        if self._flip:
            return -self._profile(X, Y, psi + math.pi, -np.asarray(x, dtype=float))
        return self._profile(X, Y, psi, x)

    def _profile(self, X: float, Y: float, psi: float, x) -> np.ndarray:
        c, s = math.cos(psi), math.sin(psi)
        cx, cy = X - self._ox, Y - self._oy
        o, h = self._o, self._h
        dxp, dyp = self._vx[o:h] - cx, self._vy[o:h] - cy
        xs = np.append(dxp * c + dyp * s, self.a)
        qs = np.append(-dxp * s + dyp * c, 0.0)
        return np.interp(np.asarray(x, dtype=float), xs, qs)

    def trailing_deflection(self, X: float, Y: float, psi: float) -> float:
        """q(−a) [m], the deformation at the trailing edge (interpolated on the contact polyline; O(1))."""
        if self._flip:
            return -self._leading(X, Y, psi + math.pi)
        return self._trailing(X, Y, psi)

    def _trailing(self, X: float, Y: float, psi: float) -> float:
        c, s = math.cos(psi), math.sin(psi)
        cx, cy = X - self._ox, Y - self._oy
        px, py, a = self._px, self._py, self.a
        nl = self._h - 1
        k = self._trailing_index(cx, cy, c, s)
        xk = (px[k] - cx) * c + (py[k] - cy) * s
        qk = -(px[k] - cx) * s + (py[k] - cy) * c
        if k + 1 > nl:
            xk1, qk1 = a, 0.0
        else:
            xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s
            qk1 = -(px[k + 1] - cx) * s + (py[k + 1] - cy) * c
        if xk1 <= -a and k + 1 == nl:     # only the live segment is in contact
            xk, qk, xk1, qk1 = xk1, qk1, a, 0.0
        if xk1 == xk:
            return qk1
        f = (-a - xk) / (xk1 - xk)
        return qk + f * (qk1 - qk)

    def leading_deflection(self, X: float, Y: float, psi: float) -> float:
        """q(a) [m] at the leading edge: 0 (σ = 0), except after turning on the spot, when the
        stuck tips there are sheared (the contact line is then clipped at x = a)."""
        if self._flip:
            return -self._trailing(X, Y, psi + math.pi)
        return self._leading(X, Y, psi)

    def _leading(self, X: float, Y: float, psi: float) -> float:
        c, s = math.cos(psi), math.sin(psi)
        cx, cy = X - self._ox, Y - self._oy
        px, py, a = self._px, self._py, self.a
        j = self._h - 1
        xj = (px[j] - cx) * c + (py[j] - cy) * s
        if xj <= a:
            return 0.0
        while j > self._o:
            xi = (px[j - 1] - cx) * c + (py[j - 1] - cy) * s
            if xi <= a:
                qi = -(px[j - 1] - cx) * s + (py[j - 1] - cy) * c
                qj = -(px[j] - cx) * s + (py[j] - cy) * c
                return qi + (a - xi) / (xj - xi) * (qj - qi)
            j, xj = j - 1, xi
        return 0.0

    def _trailing_index(self, cx: float, cy: float, c: float, s: float) -> int:
        """k with x_k <= -a < x_{k+1} (k + 1 <= newest), searched from the last one found."""
        px, py, a = self._px, self._py, self.a
        o, nl = self._o, self._h - 1
        k = min(max(self._khint, o), nl - 1)
        xk = (px[k] - cx) * c + (py[k] - cy) * s
        while xk > -a and k > o:
            k -= 1
            xk = (px[k] - cx) * c + (py[k] - cy) * s
        xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s
        while xk1 <= -a and k + 1 < nl:
            k += 1
            xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s
        self._khint = k
        return k

    # -- commit ----------------------------------------------------------------------------
    def commit(self, X: float, Y: float, psi: float) -> int:
        """Accept a pose: lay the points the leading edge has rolled over since the last commit.

        The rolled distance is (L_new − L_old)·e_x(ψ_mid) with ψ_mid the mid heading (the
        heading change is taken modulo 2π, so a heading given wrapped to (−π, π] is followed
        through ±π); a point is committed at every multiple of Δs, on the chord L_old → L_new.
        Rolling backwards (a rolled distance < 0) turns the memory round (:meth:`_reverse`: the
        edge that lays tread is the one in the direction of rolling).  Then points more than four
        behind the trailing edge are dropped.  The number of kept points is bounded for any
        motion (stop/resume points: at most two per Δs of rolled distance; a full window is
        thinned, see :attr:`n_thinned`), so a commit never fails for want of space.

        Args:
            X, Y, psi: accepted wheel-centre position [m] and heading [rad].

        Returns:
            The number of points committed.

        Raises:
            ParameterError: for a non-finite pose.
        """
        if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(psi)):
            raise _ParameterBase(f"contact memory: commit got a non-finite pose ({X}, {Y}, {psi}); "
                                 f"give finite numbers")
        a = self.a
        psi_i = psi + math.pi if self._flip else float(psi)   # the internal heading (rolling direction)
        c, s = math.cos(psi_i), math.sin(psi_i)
        cx, cy = X - self._ox, Y - self._oy
        Lx, Ly = cx + a * c, cy + a * s
        dpsi = math.remainder(psi_i - self._lpsi, 2.0 * math.pi)
        pm = self._lpsi + 0.5 * dpsi
        dLx, dLy = Lx - self._lx, Ly - self._ly
        rolled = dLx * math.cos(pm) + dLy * math.sin(pm)
        added = 0
        rebased = False
        if rolled < 0.0:
            self._back += rolled
        elif rolled > 1e-12 * a:
            self._back = 0.0
        if self._back < -0.5 * self.ds:
            # rolling backwards by more than half a spacing: the other edge lays the tread now
            # (turn the memory round at the last accepted pose, then this step rolls forwards in
            # the new direction).  A shorter backward motion (e.g. the correction of an
            # extrapolated pose at a communication point) slides the wheel over the stuck tips
            # like a turn on the spot: reversing for it would cut the contact line every time.
            self._back = 0.0
            added += self._reverse()
            psi_i += math.pi
            c, s = -c, -s
            Lx, Ly = cx + a * c, cy + a * s
            pm += math.pi
            dLx, dLy = Lx - self._lx, Ly - self._ly
            rolled = dLx * math.cos(pm) + dLy * math.sin(pm)
        s1 = self._s_live + rolled
        if self._standing:
            # rolling resumes once the wheel has rolled 1e-3 Δs forwards since it stopped: the
            # poses of a turn on the spot given with linearised kinematics (an FMU host's constant
            # velocities over a step, then the exact pose at the next communication point) move
            # the leading edge back and forth along e_x by O(h²); that is not rolling
            self._fwd = max(0.0, self._fwd + rolled)
            moving = self._fwd > 1e-3 * self.ds
        else:
            moving = rolled > 1e-12 * a   # roundoff of a turn on the spot is not rolling
            self._fwd = 0.0
        if moving:
            self._run_s += rolled
        if moving == self._standing:
            # rolling stops or resumes: the leading edge at the last accepted pose is a tip laid
            # exactly there (at a stop: the last tread laid; at a restart: the first tread laid
            # again).  Commit it, so that the turn on the spot in between shears the stuck tips
            # instead of being mistaken for laid tread.
            gap2 = (self._lx - self._px[self._h - 1]) ** 2 + (self._ly - self._py[self._h - 1]) ** 2
            if gap2 > (1e-9 * a) ** 2:
                self._append_kink(self._lx, self._ly)
                added += 1
                s1 = rolled
                self._s_live = 0.0
        self._standing = not moving
        if rolled > 0.0 and s1 >= self.ds:
            m = int(s1 // self.ds)
            first = 1
            # points more than a contact length behind the new leading edge would be dropped at once
            skip = m - (self.n + 8)
            if skip > 0:
                first = skip + 1
            s0, lx, ly = self._s_live, self._lx, self._ly
            ox0 = self._ox
            for j in range(first, m + 1):
                f = (j * self.ds - s0) / rolled
                self._append_safe(lx + f * dLx, ly + f * dLy)
                if self._ox != ox0:   # the window was re-based to make room: follow the origin
                    rebased, ox0 = True, self._ox
                    cx, cy = X - self._ox, Y - self._oy
                    Lx, Ly = cx + a * c, cy + a * s
                    lx, ly = Lx - dLx, Ly - dLy
            added += m - first + 1
            s1 -= m * self.ds
            self._run_n = 0   # a regular point ends a run of stop/resume points
        self._s_live = s1
        self._lx, self._ly, self._lpsi = Lx, Ly, psi_i
        self._drop_behind(cx, cy, c, s)
        # re-base when the arrays are full, or when the contact line is far from the local origin
        # (after a very long step), so that the moments never grow large and lose digits
        # (or after a re-base in the middle of a long step: the prefix sums then still span the
        # long segment to the points dropped since, and their differences would lose digits)
        if self._h >= self.capacity - 1 or abs(Lx) + abs(Ly) > 16.0 * a or rebased:
            self._compact()
        return added

    def _append_kink(self, x1: float, y1: float) -> None:
        """Append a stop/resume point, at most two per Δs of rolled distance.

        A *run* is the stop/resume points laid since the last regular point; its first point is
        kept, and a later point of a run that has rolled less than Δs since its first point
        replaces the run's newest point instead of being appended (the tread laid in between is
        shorter than the resolution Δs) — unless that newest point is a corner (more than 1e-3 Δs
        off the chord from the point before it to the new one), which is kept.  So a wheel that stops and starts at every
        communication step keeps a bounded number of points instead of two per step."""
        h = self._h
        replace = False
        if self._run_n >= 2 and self._run_s < self.ds and h - self._o > 2:
            # ... unless the run's newest point is a corner (off the chord from the point before it
            # to the new one by more than 1e-3 Δs): a turn on the spot sits there (n13b's evidence:
            # replacing it smeared a 0.01 rad turn over Δs, 3e-3 of the force)
            px, py = self._px, self._py
            dx, dy = px[h - 1] - px[h - 2], py[h - 1] - py[h - 2]
            ex, ey = x1 - px[h - 2], y1 - py[h - 2]
            cr = dx * ey - dy * ex
            replace = cr * cr <= (1e-3 * self.ds) ** 2 * (ex * ex + ey * ey)
        if replace:
            self._h -= 1            # replace the run's newest point (its prefix-sum row is rewritten)
            self._cache_key = -1
            self._khint = min(self._khint, self._h - 2)
        elif self._run_n == 0 or self._run_s >= self.ds:
            self._run_n, self._run_s = 1, 0.0
            self._append_safe(x1, y1)
            return
        else:
            self._run_n += 1
        self._append_safe(x1, y1)

    def _append_safe(self, x1: float, y1: float) -> None:
        """Append a point, making room first: re-base the window to the start of the arrays and,
        if it still fills them, thin it (:meth:`_thin`).  ``x1, y1`` are local coordinates of the
        current origin (re-basing moves the origin: the point is moved with it)."""
        if self._h >= self.capacity:
            ox, oy = self._ox, self._oy
            self._compact()
            x1, y1 = x1 + ox - self._ox, y1 + oy - self._oy
            if self._h >= self.capacity - 2:
                self._thin()
        self._append(x1, y1)

    def _thin(self) -> None:
        """Make room in a full window (a motion the resolution cannot follow, e.g. sustained
        turning on the spot back and forth): drop interior points closer than Δs/2 to the point
        kept before them; if that frees less than a quarter of the arrays, drop every second
        interior point (the resolution there becomes 2Δs).  The oldest point and the newest two
        are kept.  Counted in :attr:`n_thinned`, which the FMU engines log as a warning."""
        o, h = self._o, self._h
        x, y = self._vx[o:h].copy(), self._vy[o:h].copy()
        w = h - o
        keep = np.ones(w, dtype=bool)
        lim2 = (0.5 * self.ds) ** 2
        last = 0
        for i in range(1, w - 2):
            if (x[i] - x[last]) ** 2 + (y[i] - y[last]) ** 2 < lim2:
                keep[i] = False
            else:
                last = i
        if keep.sum() > 0.75 * self.capacity:
            idx = np.flatnonzero(keep)
            inner = idx[1:-2]
            keep[inner[1::2]] = False
        x, y = x[keep], y[keep]
        w = len(x)
        self._vx[:] = 0.0
        self._vy[:] = 0.0
        self._vx[:w], self._vy[:w] = x, y
        self._o, self._h = 0, w
        self._khint = 0
        self._run_n, self._run_s = 0, 0.0
        self._vcum[:] = 0.0
        self._recompute_cum()
        self.n_thinned += 1

    def _reverse(self) -> int:
        """Turn the memory round at the last accepted pose: the wheel starts rolling backwards.

        The tread is laid by the edge in the direction of rolling (the tyre is symmetric; with
        σ = 0 a tip enters contact undeformed, q = 0, at either edge).  Internally the heading is
        ψ + π while rolling backwards (x' = −x, q' = −q, so ∫q dx = −∫q' dx' and ∫x q dx =
        ∫x' q' dx'); the polyline is cut at the old trailing edge (the crossing, by linear
        interpolation on the chord, is a stuck tip), the old leading edge is added as the far
        end, the order is reversed, and the new leading edge (the old trailing edge) is laid as
        the newest point, so that tread laid from now on starts there.  Returns the points added."""
        a = self.a
        lpsi = self._lpsi
        c, s = math.cos(lpsi), math.sin(lpsi)
        Lx, Ly = self._lx, self._ly
        cx, cy = Lx - a * c, Ly - a * s            # wheel centre at the last accepted pose (local)
        o, h = self._o, self._h
        px, py = self._vx[o:h].copy(), self._vy[o:h].copy()
        xs = (px - cx) * c + (py - cy) * s
        inside = np.flatnonzero(xs > -a)
        if len(inside) == 0:
            k = len(xs)            # every point behind the trailing edge: only the live segment
        else:
            k = int(inside[0])
        if k > 0:
            # crossing of the trailing edge between k - 1 and k (or the last point and the leading edge)
            if k < len(xs):
                x0, x1 = xs[k - 1], xs[k]
                P1 = (px[k], py[k])
            else:
                x0, x1 = xs[k - 1], a
                P1 = (Lx, Ly)
            f = (-a - x0) / (x1 - x0) if x1 != x0 else 1.0
            cross = (px[k - 1] + f * (P1[0] - px[k - 1]), py[k - 1] + f * (P1[1] - py[k - 1]))
        else:
            cross = None
        kept_x, kept_y = list(px[k:]), list(py[k:])
        gap2 = (Lx - px[-1]) ** 2 + (Ly - py[-1]) ** 2
        if gap2 > (1e-9 * a) ** 2:
            kept_x.append(Lx)
            kept_y.append(Ly)
        kept_x.reverse()
        kept_y.reverse()
        if cross is not None:
            kept_x.append(cross[0])
            kept_y.append(cross[1])
        nLx, nLy = cx - a * c, cy - a * s          # the new leading edge: the old trailing edge
        if (nLx - kept_x[-1]) ** 2 + (nLy - kept_y[-1]) ** 2 > (1e-9 * a) ** 2:
            kept_x.append(nLx)
            kept_y.append(nLy)
        if len(kept_x) < 2:                       # keep a segment: duplicate the edge point
            kept_x.insert(0, kept_x[0] + a * c)
            kept_y.insert(0, kept_y[0] + a * s)
        w = len(kept_x)
        if w > self.capacity - 2:
            kept_x, kept_y = kept_x[w - self.capacity + 2:], kept_y[w - self.capacity + 2:]
            w = len(kept_x)
        self._vx[:] = 0.0
        self._vy[:] = 0.0
        self._vx[:w] = kept_x
        self._vy[:w] = kept_y
        self._o, self._h = 0, w
        self._recompute_cum()
        self._flip = not self._flip
        self._lx, self._ly, self._lpsi = nLx, nLy, lpsi + math.pi
        self._s_live = 0.0
        self._standing = False
        self._khint = 0
        self._run_n, self._run_s = 0, 0.0
        self.n_reversals += 1
        return w - (h - o)

    def _append(self, x1: float, y1: float) -> None:
        h = self._h
        px, py, cum = self._px, self._py, self._cum
        x0, y0 = px[h - 1], py[h - 1]
        px[h] = x1
        py[h] = y1
        # prefix sums: row h = row h-1 + the moments of segment (h-1, h) (see _seg_moments)
        dx, dy = x1 - x0, y1 - y0
        mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        g00 = (x0 * x0 + x1 * x1 + x0 * x1) / 3
        g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6
        g11 = (y0 * y0 + y1 * y1 + y0 * y1) / 3
        i = h * _NMOM
        j = i - _NMOM
        cum[i] = cum[j] + dx
        cum[i + 1] = cum[j + 1] + dy
        cum[i + 2] = cum[j + 2] + mx * dx
        cum[i + 3] = cum[j + 3] + mx * dy
        cum[i + 4] = cum[j + 4] + my * dx
        cum[i + 5] = cum[j + 5] + my * dy
        cum[i + 6] = cum[j + 6] + g00 * dx
        cum[i + 7] = cum[j + 7] + g00 * dy
        cum[i + 8] = cum[j + 8] + g01 * dx
        cum[i + 9] = cum[j + 9] + g01 * dy
        cum[i + 10] = cum[j + 10] + g11 * dx
        cum[i + 11] = cum[j + 11] + g11 * dy
        self._h = h + 1

    def _drop_behind(self, cx: float, cy: float, c: float, s: float) -> None:
        px, py, a = self._px, self._py, self.a
        o, h = self._o, self._h
        while h - o > _BEHIND + 1 and (px[o + _BEHIND] - cx) * c + (py[o + _BEHIND] - cy) * s <= -a:
            o += 1
        self._o = o

    def _compact(self) -> None:
        o, h = self._o, self._h
        w = h - o
        nx, ny = self._px[h - 1], self._py[h - 1]
        self._vx[:w] = self._vx[o:h] - nx
        self._vy[:w] = self._vy[o:h] - ny
        self._vx[w:] = 0.0
        self._vy[w:] = 0.0
        self._vcum[:] = 0.0
        self._ox += nx
        self._oy += ny
        self._lx -= nx
        self._ly -= ny
        self._o, self._h = 0, w
        self._khint = max(self._khint - o, 0)
        self._recompute_cum()

    # -- introspection and state -------------------------------------------------------------
    @property
    def n_points(self) -> int:
        """Number of committed points currently kept."""
        return self._h - self._o

    def points(self) -> np.ndarray:
        """Ground coordinates of the kept committed points, oldest first, shape (n_points, 2)."""
        o, h = self._o, self._h
        return np.column_stack([self._vx[o:h] + self._ox, self._vy[o:h] + self._oy])

    def nbytes(self) -> int:
        """Bytes held by the point and moment buffers (constant for the life of the memory)."""
        return int(self._vx.nbytes + self._vy.nbytes + self._vcum.nbytes)

    def _moments(self, i0: int, i1: int) -> list:
        """Ground-frame moments of the stored segments i0 … i1 − 1 (prefix-sum differences),
        cached for the last window asked for (the window changes only when points are laid)."""
        key = i0 * 1048576 + i1
        if key != self._cache_key:
            cum, j1, j0 = self._cum, i1 * _NMOM, i0 * _NMOM
            self._cache = [u - w for u, w in zip(cum[j1:j1 + _NMOM], cum[j0:j0 + _NMOM])]
            self._cache_key = key
        return self._cache

    def get_state(self) -> dict:
        """An independent copy of everything that determines the future (for FMU rollback)."""
        o, h = self._o, self._h
        return {"o": o, "h": h, "px": self._vx[o:h].copy(), "py": self._vy[o:h].copy(),
                "cum": self._vcum[o:h].copy(), "origin": (self._ox, self._oy), "s_live": self._s_live,
                "standing": self._standing, "khint": self._khint, "lead": (self._lx, self._ly, self._lpsi),
                "flip": self._flip, "run": (self._run_n, self._run_s, self._back, self._fwd),
                "counts": (self.n_thinned, self.n_reversals),
                "a": self.a, "n": self.n, "capacity": self.capacity}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (copied in; the argument stays unchanged).

        Raises:
            ParameterError: if the state belongs to a memory of different a, n or capacity.
        """
        if (state["a"], state["n"], state["capacity"]) != (self.a, self.n, self.capacity):
            raise _ParameterBase(f"contact memory: state of a memory with (a, n, capacity) = "
                                 f"{(state['a'], state['n'], state['capacity'])} cannot be restored into "
                                 f"{(self.a, self.n, self.capacity)}")
        o, h = int(state["o"]), int(state["h"])
        self._vx[:] = 0.0
        self._vy[:] = 0.0
        self._vcum[:] = 0.0
        self._vx[o:h] = state["px"]
        self._vy[o:h] = state["py"]
        self._vcum[o:h] = state["cum"]
        self._o, self._h = o, h
        self._ox, self._oy = state["origin"]
        self._s_live = float(state["s_live"])
        self._standing = bool(state["standing"])
        self._khint = int(state["khint"])
        self._lx, self._ly, self._lpsi = state["lead"]
        self._flip = bool(state.get("flip", False))
        rn, rs, rb, rf = state.get("run", (0, 0.0, 0.0, 0.0))
        self._run_n, self._run_s, self._back, self._fwd = int(rn), float(rs), float(rb), float(rf)
        self.n_thinned, self.n_reversals = (int(z) for z in state.get("counts", (0, 0)))
        self._cache_key = -1


def default_step(a: float, l: float, c: float, I_A: float, v: float) -> float:
    """The default time step [s] of :class:`TowedCaster` runs: min(T, 2π/α)/100 with T = 2a/v and
    α² = 2ac(l² + a²/3)/I_A, i.e. 100 steps per delay and per natural period (RK4 phase error
    ~1e-9 per period; the chord of one step is then about one memory spacing at N = 100).
    The in-process simulation and the FMUs both use it, so that they take the same steps.  At
    standstill (v = 0) only the natural period limits the step.

    Raises:
        ParameterError: for non-positive a, c, I_A, negative or non-finite v, or negative l.
    """
    a, c, I_A = (_check_positive(k, x) for k, x in (("a", a), ("c", c), ("I_A", I_A)))
    if not (math.isfinite(l) and l >= 0):
        raise _ParameterBase(f"contact memory: 'l' = {l!r} is outside [0, inf); give a non-negative length")
    if not (math.isfinite(v) and v >= 0):
        raise _ParameterBase(f"contact memory: 'v' = {v!r} is outside [0, inf); give a non-negative speed")
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    natural = 2 * math.pi / alpha
    return (min(2 * a / v, natural) if v > 0 else natural) / 100


def wheel_centre(xi_A: float, eta_A: float, psi: float, l: float) -> tuple[float, float]:
    """Wheel-centre ground position C = A − l e_x of a towed caster with king pin A = (ξ_A, η_A)."""
    return xi_A - l * math.cos(psi), eta_A - l * math.sin(psi)


# -- the towed caster: one stepping routine for simulation and FMU -------------------------------
RhsFunction = Callable[[float, float, float, float], float]


class TowedCaster:
    """The delay-tyre towed caster (Sec. 5): states ψ, Ω, king pin (ξ_A, η_A), the contact memory.

    ``step(dt, v0, v1, w)`` advances by one classical 4th-order Runge–Kutta step; the contact
    torque at every stage comes from the memory at the stage pose (the live segment follows the
    pose), and the accepted pose is committed at the end of the step.  The king pin moves with
    ξ_A' = v(t) (v linear between ``v0`` at t and ``v1`` at t + dt) and η_A' = w.

    Args:
        a, l, c: half contact length [m], caster length [m], tread stiffness [N/m²].
        omega_dot: ``f(psi, Omega, M_contact, v) -> dOmega/dt`` [rad/s²], the model's equation of
            motion (the declaration's right-hand side; inside an FMU its generated C).
        n: memory resolution (points per contact length).
        psi, Omega: initial caster angle [rad] and rate [rad/s].
        history: "constant" (towed along ξ at the constant angle psi before t = 0:
            q = (a − x) tan ψ) or "undeformed" (rolled along its own heading: q ≡ 0).
        t, xi_A, eta_A: initial time [s] and king-pin position [m].

    Raises:
        ParameterError: for bad parameters or history.
    """

    def __init__(self, a: float, l: float, c: float, omega_dot: RhsFunction, *, n: int = DEFAULT_N,
                 psi: float = 0.0, Omega: float = 0.0, history: str = "constant", t: float = 0.0,
                 xi_A: float = 0.0, eta_A: float = 0.0, capacity: int | None = None):
        self.a = _check_positive("a", a)
        self.l = float(l)
        if not (math.isfinite(self.l) and self.l >= 0):
            raise _ParameterBase(f"towed caster: 'l' = {l!r} is outside [0, inf); give a non-negative length")
        self.c = _check_positive("c", c)
        if not callable(omega_dot):
            raise _ParameterBase(f"towed caster: omega_dot = {omega_dot!r} is not callable; give "
                                 f"f(psi, Omega, M_contact, v) -> dOmega/dt")
        if history not in ("constant", "undeformed"):
            raise _ParameterBase(f"towed caster: history = {history!r} is not one of 'constant', 'undeformed'")
        self.omega_dot = omega_dot
        self.memory = ContactMemory(self.a, n, capacity)
        self.t = float(t)
        self.y = [float(psi), float(Omega), float(xi_A), float(eta_A)]
        X, Y = wheel_centre(xi_A, eta_A, psi, self.l)
        self.memory.reset_straight(X, Y, psi, 0.0 if history == "constant" else None)

    def torque(self, psi: float, xi_A: float, eta_A: float) -> float:
        """M_contact [N m] at a trial pose (memory unchanged)."""
        return self.memory.caster_torque(xi_A, eta_A, psi, self.l, self.c)

    def step(self, dt: float, v0: float, v1: float | None = None, w: float = 0.0) -> None:
        """Advance by one RK4 step of ``dt`` [s] and commit the memory.

        Args:
            dt: step [s], > 0.
            v0, v1: towing speed [m/s] at t and t + dt (``v1`` defaults to ``v0``).
            w: lateral king-pin speed dη_A/dt [m/s] over the step.
        """
        v1 = v0 if v1 is None else v1
        vm = 0.5 * (v0 + v1)
        psi, Om, xi, eta = self.y
        f = self.omega_dot
        mem = self.memory
        ev = mem._integrals_flipped if mem._flip else mem._integrals   # the direction changes only at commits
        l, c = self.l, self.c
        ox, oy = mem._ox, mem._oy   # the origin moves only at commits
        cos, sin = math.cos, math.sin
        h2 = 0.5 * dt
        # stage 1 (t)
        cp, sp = cos(psi), sin(psi)
        F, M = ev(xi - l * cp - ox, eta - l * sp - oy, cp, sp)
        k1p, k1o = Om, f(psi, Om, c * (M - l * F), v0)
        # stage 2 (t + dt/2)
        p2, o2, x2, e2 = psi + h2 * k1p, Om + h2 * k1o, xi + h2 * v0, eta + h2 * w
        cp, sp = cos(p2), sin(p2)
        F, M = ev(x2 - l * cp - ox, e2 - l * sp - oy, cp, sp)
        k2p, k2o = o2, f(p2, o2, c * (M - l * F), vm)
        # stage 3 (t + dt/2)
        p3, o3, x3 = psi + h2 * k2p, Om + h2 * k2o, xi + h2 * vm
        cp, sp = cos(p3), sin(p3)
        F, M = ev(x3 - l * cp - ox, e2 - l * sp - oy, cp, sp)
        k3p, k3o = o3, f(p3, o3, c * (M - l * F), vm)
        # stage 4 (t + dt)
        p4, o4, x4s, e4 = psi + dt * k3p, Om + dt * k3o, xi + dt * vm, eta + dt * w
        cp, sp = cos(p4), sin(p4)
        F, M = ev(x4s - l * cp - ox, e4 - l * sp - oy, cp, sp)
        k4o = f(p4, o4, c * (M - l * F), v1)
        psi_n = psi + dt / 6.0 * (k1p + 2 * k2p + 2 * k3p + o4)
        Om_n = Om + dt / 6.0 * (k1o + 2 * k2o + 2 * k3o + k4o)
        xi_n = xi + dt * (v0 + 4 * vm + v1) / 6.0   # exact for v linear in t
        self.y = [psi_n, Om_n, xi_n, e4]
        self.t += dt
        X, Y = wheel_centre(xi_n, e4, psi_n, l)
        mem.commit(X, Y, psi_n)

    def get_state(self) -> dict:
        """Independent copy of the complete state (time, ψ, Ω, king pin, memory)."""
        return {"t": self.t, "y": list(self.y), "memory": self.memory.get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (copied in)."""
        self.t = float(state["t"])
        self.y = [float(z) for z in state["y"]]
        self.memory.set_state(state["memory"])
