r"""The exact contact-line memory of the delay tyre (Stépán 1998, Sec. 5), numpy only.

This module runs inside FMUs: it imports nothing heavier than numpy.  The in-process simulation
(:mod:`shimmy_fmu.analysis.dde_simulate`) and the FMUs call the same code (:class:`TowedCaster`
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
  distance is measured along the mid-step heading).  Standing still (u = 0) lays nothing, turning
  on the spot shears the stuck tips exactly, and starting again continues the path: the memory is
  exact for any speed history including standstill.  Between committed points the path is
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
  at each commit the points more than two behind the trailing edge are dropped, and when the
  arrays are full the live window is moved to their start, the local origin is moved to the
  newest point and the prefix sums are recomputed (amortised O(1); it also keeps the moments'
  magnitudes bounded, so long runs lose no precision).  Memory use is constant for arbitrarily
  long runs.
* **Default resolution** ``DEFAULT_N`` = 128 points over the contact length (Δs = 2a/128).  At
  V ≥ 0.1 the shimmy wave has ≳ 80 points per wavelength (torque error ~5e-4 relative); at
  V = 0.02 about 16 (~1 %).  The cost of an evaluation does not depend on N, only the memory
  (≈ 14·(4N + 64) floats).
* **Not modelled:** backward rolling (u < 0).  The rolled-distance counter then decreases and no
  point is committed, but committed points are never taken back, so a reversal is not exact.

State for rollback: :meth:`ContactMemory.get_state` returns an independent copy of everything
that determines the future, :meth:`ContactMemory.set_state` copies it in again; restoring and
re-stepping reproduces results bit for bit.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

try:  # inside an FMU the package may be absent: fall back to plain bases
    from shimmy_fmu.errors import AnalysisError as _AnalysisBase
    from shimmy_fmu.errors import ParameterError as _ParameterBase
except ImportError:  # pragma: no cover - only in stripped-down FMU resources
    _AnalysisBase, _ParameterBase = RuntimeError, ValueError

DEFAULT_N = 128
_NMOM = 12  # D_x, D_y, S_00, S_01, S_10, S_11, T_00x, T_00y, T_01x, T_01y, T_11x, T_11y
_ZERO = (0.0,) * _NMOM


class MemoryError_(_AnalysisBase):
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
    g00 = (x0 * x0 + x1 * x1) / 3 + x0 * x1 / 3
    g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6
    g11 = (y0 * y0 + y1 * y1) / 3 + y0 * y1 / 3
    return np.stack([dx, dy, mx * dx, mx * dy, my * dx, my * dy,
                     g00 * dx, g00 * dy, g01 * dx, g01 * dy, g11 * dx, g11 * dy], axis=-1)


def _seg_moments_scalar(x0, y0, x1, y1):
    dx, dy = x1 - x0, y1 - y0
    mx, my = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    g00 = (x0 * x0 + x1 * x1) / 3 + x0 * x1 / 3
    g01 = (x0 * y0 + x1 * y1) / 3 + (x0 * y1 + x1 * y0) / 6
    g11 = (y0 * y0 + y1 * y1) / 3 + y0 * y1 / 3
    return (dx, dy, mx * dx, mx * dy, my * dx, my * dy,
            g00 * dx, g00 * dy, g01 * dx, g01 * dy, g11 * dx, g11 * dy)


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
        # plain lists: element access in the per-evaluation code is much cheaper than on arrays
        self._px = [0.0] * self.capacity
        self._py = [0.0] * self.capacity
        self._cum = [_ZERO] * self.capacity
        self._o = 0          # index of the oldest kept point
        self._h = 0          # one past the newest committed point
        self._ox = 0.0       # local origin (ground coordinates)
        self._oy = 0.0
        self._s_live = 0.0   # rolled distance of the leading edge beyond the newest point [m]
        self._lx = 0.0       # leading edge at the last commit (local coordinates)
        self._ly = 0.0
        self._lpsi = 0.0     # heading at the last commit
        self._standing = False  # the last commit rolled no distance
        self._cache_key = (-1, -1)
        self._cache = None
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
        K = self.capacity
        self._px = [-(m - i) * step * cbeta for i in range(m + 1)] + [0.0] * (K - m - 1)
        self._py = [-(m - i) * step * sbeta for i in range(m + 1)] + [0.0] * (K - m - 1)
        self._o, self._h = 0, m + 1
        self._lx, self._ly, self._lpsi = 0.0, 0.0, float(psi)
        self._s_live = 0.0
        self._standing = False
        self._recompute_cum()
        self._drop_behind(X - self._ox, Y - self._oy, c, s)

    def _recompute_cum(self) -> None:
        o, h = self._o, self._h
        self._cum[o] = _ZERO
        if h - o >= 2:
            x = np.array(self._px[o:h])
            y = np.array(self._py[o:h])
            cum = np.cumsum(_seg_moments(x[:-1], y[:-1], x[1:], y[1:]), axis=0)
            self._cum[o + 1:h] = [tuple(r) for r in cum.tolist()]
        self._cache_key = (-1, -1)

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
        return self._integrals(X - self._ox, Y - self._oy, math.cos(psi), math.sin(psi))

    def _integrals(self, cx: float, cy: float, c: float, s: float) -> tuple[float, float]:
        a = self.a
        px, py = self._px, self._py
        o, h = self._o, self._h
        nl = h - 1                      # newest committed point
        # trailing crossing: first k with x_k <= -a < x_{k+1} (usually k = o or o + 1)
        k = o
        xk = (px[k] - cx) * c + (py[k] - cy) * s
        xk1 = (px[k + 1] - cx) * c + (py[k + 1] - cy) * s
        while xk1 <= -a and k + 1 < nl:
            k += 1
            xk = xk1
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
            key = (k + 1, end)
            if key != self._cache_key:
                self._cache = [u - w for u, w in zip(self._cum[end], self._cum[k + 1])]
                self._cache_key = key
            (Dx, Dy, S00, S01, S10, S11, T00x, T00y, T01x, T01y, T11x, T11y) = self._cache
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
        F, M = self._integrals(xi_A - l * cp - self._ox, eta_A - l * sp - self._oy, cp, sp)
        return c * (M - l * F)

    def profile(self, X: float, Y: float, psi: float, x) -> np.ndarray:
        """The lateral deformation q(x) [m] at wheel-frame abscissae ``x`` ∈ [−a, a] (for output and
        tests; vectorised, O(N)).  Assumes the contact line is a graph over x (no fold)."""
        c, s = math.cos(psi), math.sin(psi)
        cx, cy = X - self._ox, Y - self._oy
        o, h = self._o, self._h
        dxp, dyp = np.array(self._px[o:h]) - cx, np.array(self._py[o:h]) - cy
        xs = np.append(dxp * c + dyp * s, self.a)
        qs = np.append(-dxp * s + dyp * c, 0.0)
        return np.interp(np.asarray(x, dtype=float), xs, qs)

    def trailing_deflection(self, X: float, Y: float, psi: float) -> float:
        """q(−a) [m], the deformation at the trailing edge (interpolated)."""
        return float(self.profile(X, Y, psi, -self.a))

    # -- commit ----------------------------------------------------------------------------
    def commit(self, X: float, Y: float, psi: float) -> int:
        """Accept a pose: lay the points the leading edge has rolled over since the last commit.

        The rolled distance is (L_new − L_old)·e_x(ψ_mid) with ψ_mid the mid heading; a point is
        committed at every multiple of Δs, on the chord L_old → L_new.  Then points more than two
        behind the trailing edge are dropped.

        Args:
            X, Y, psi: accepted wheel-centre position [m] and heading [rad].

        Returns:
            The number of points committed.

        Raises:
            ParameterError: for a non-finite pose.
            AnalysisError: if the arrays cannot hold the contact line (pathological motion).
        """
        if not (math.isfinite(X) and math.isfinite(Y) and math.isfinite(psi)):
            raise _ParameterBase(f"contact memory: commit got a non-finite pose ({X}, {Y}, {psi}); "
                                 f"give finite numbers")
        c, s = math.cos(psi), math.sin(psi)
        cx, cy = X - self._ox, Y - self._oy
        Lx, Ly = cx + self.a * c, cy + self.a * s
        pm = 0.5 * (psi + self._lpsi)
        dLx, dLy = Lx - self._lx, Ly - self._ly
        rolled = dLx * math.cos(pm) + dLy * math.sin(pm)
        s1 = self._s_live + rolled
        added = 0
        moving = rolled > 1e-12 * self.a   # roundoff of a turn on the spot is not rolling
        if moving == self._standing:
            # rolling stops or resumes: the leading edge at the last accepted pose is a tip laid
            # exactly there (at a stop: the last tread laid; at a restart: the first tread laid
            # again).  Commit it, so that the turn on the spot in between shears the stuck tips
            # instead of being mistaken for laid tread.
            if (self._lx - self._px[self._h - 1]) ** 2 + (self._ly - self._py[self._h - 1]) ** 2 > (1e-9 * self.a) ** 2:
                if self._h + 1 > self.capacity - 1:
                    self._compact()
                    cx, cy = X - self._ox, Y - self._oy
                    Lx, Ly = cx + self.a * c, cy + self.a * s
                self._append(self._lx, self._ly)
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
            if self._h + (m - first + 1) > self.capacity:
                self._compact()
                cx, cy = X - self._ox, Y - self._oy
                Lx, Ly = cx + self.a * c, cy + self.a * s
            if self._h + (m - first + 1) > self.capacity:
                raise MemoryError_(f"contact memory: {m - first + 1} new points do not fit into capacity "
                                   f"{self.capacity} (window {self._h - self._o}); give a larger capacity")
            s0, lx, ly = self._s_live, self._lx, self._ly
            for j in range(first, m + 1):
                f = (j * self.ds - s0) / rolled
                self._append(lx + f * dLx, ly + f * dLy)
            added += m - first + 1
            s1 -= m * self.ds
        self._s_live = s1
        self._lx, self._ly, self._lpsi = Lx, Ly, float(psi)
        self._drop_behind(cx, cy, c, s)
        if self._h >= self.capacity - 1:
            self._compact()
        return added

    def _append(self, x: float, y: float) -> None:
        h = self._h
        px, py = self._px, self._py
        seg = _seg_moments_scalar(px[h - 1], py[h - 1], x, y)
        px[h] = x
        py[h] = y
        self._cum[h] = tuple([u + w for u, w in zip(self._cum[h - 1], seg)])
        self._h = h + 1

    def _drop_behind(self, cx: float, cy: float, c: float, s: float) -> None:
        px, py, a = self._px, self._py, self.a
        o, h = self._o, self._h
        while h - o > 3 and (px[o + 2] - cx) * c + (py[o + 2] - cy) * s <= -a:
            o += 1
        self._o = o

    def _compact(self) -> None:
        o, h = self._o, self._h
        w = h - o
        nx, ny = self._px[h - 1], self._py[h - 1]
        K = self.capacity
        self._px = [u - nx for u in self._px[o:h]] + [0.0] * (K - w)
        self._py = [u - ny for u in self._py[o:h]] + [0.0] * (K - w)
        self._cum = [_ZERO] * K
        self._ox += nx
        self._oy += ny
        self._lx -= nx
        self._ly -= ny
        self._o, self._h = 0, w
        self._recompute_cum()

    # -- introspection and state -------------------------------------------------------------
    @property
    def n_points(self) -> int:
        """Number of committed points currently kept."""
        return self._h - self._o

    def points(self) -> np.ndarray:
        """Ground coordinates of the kept committed points, oldest first, shape (n_points, 2)."""
        o, h = self._o, self._h
        return np.column_stack([np.array(self._px[o:h]) + self._ox, np.array(self._py[o:h]) + self._oy])

    def nbytes(self) -> int:
        """Bytes held by the point and moment storage: fixed-length lists of ``capacity`` entries
        (list slots plus float and tuple objects), constant for the life of the memory."""
        K = self.capacity
        return int(2 * K * (8 + 24) + K * (8 + 56 + 8 * _NMOM + 24 * _NMOM))

    def get_state(self) -> dict:
        """An independent copy of everything that determines the future (for FMU rollback)."""
        o, h = self._o, self._h
        return {"o": o, "h": h, "px": self._px[o:h], "py": self._py[o:h],
                "cum": self._cum[o:h], "origin": (self._ox, self._oy), "s_live": self._s_live,
                "standing": self._standing, "lead": (self._lx, self._ly, self._lpsi), "a": self.a, "n": self.n, "capacity": self.capacity}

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
        K = self.capacity
        self._px = [0.0] * o + [float(u) for u in state["px"]] + [0.0] * (K - h)
        self._py = [0.0] * o + [float(u) for u in state["py"]] + [0.0] * (K - h)
        self._cum = [_ZERO] * o + [tuple(r) for r in state["cum"]] + [_ZERO] * (K - h)
        self._o, self._h = o, h
        self._ox, self._oy = state["origin"]
        self._s_live = float(state["s_live"])
        self._standing = bool(state["standing"])
        self._lx, self._ly, self._lpsi = state["lead"]
        self._cache_key = (-1, -1)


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
        f, T = self.omega_dot, self.torque
        h2 = 0.5 * dt
        k1p, k1o = Om, f(psi, Om, T(psi, xi, eta), v0)
        p2, o2, x2, e2 = psi + h2 * k1p, Om + h2 * k1o, xi + h2 * v0, eta + h2 * w
        k2p, k2o = o2, f(p2, o2, T(p2, x2, e2), vm)
        x3 = xi + h2 * vm
        p3, o3 = psi + h2 * k2p, Om + h2 * k2o
        k3p, k3o = o3, f(p3, o3, T(p3, x3, e2), vm)
        p4, o4 = psi + dt * k3p, Om + dt * k3o
        x4 = xi + dt * (v0 + 4 * vm + v1) / 6.0   # exact for v linear in t
        e4 = eta + dt * w
        k4o = f(p4, o4, T(p4, xi + dt * vm, e4), v1)
        psi_n = psi + dt / 6.0 * (k1p + 2 * k2p + 2 * k3p + o4)
        Om_n = Om + dt / 6.0 * (k1o + 2 * k2o + 2 * k3o + k4o)
        self.y = [psi_n, Om_n, x4, e4]
        self.t += dt
        X, Y = wheel_centre(x4, e4, psi_n, self.l)
        self.memory.commit(X, Y, psi_n)

    def get_state(self) -> dict:
        """Independent copy of the complete state (time, ψ, Ω, king pin, memory)."""
        return {"t": self.t, "y": list(self.y), "memory": self.memory.get_state()}

    def set_state(self, state: dict) -> None:
        """Restore a state from :meth:`get_state` (copied in)."""
        self.t = float(state["t"])
        self.y = [float(z) for z in state["y"]]
        self.memory.set_state(state["memory"])
