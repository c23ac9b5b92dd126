r"""The rolling/sliding transition rules of the rigid wheel (numpy only; one copy for both runners).

Used by the in-process hybrid simulation (:class:`shimmy_fmu.analysis.simulate.HybridSimulator`,
CasADi-derived functions) and by the FMU engine (:class:`.fmu_contact.RollingSlidingEngine`,
compiled functions), so that the FMU switches exactly as the in-process simulation does.  The
rules are derived and documented in the docstring of :mod:`shimmy_fmu.analysis.simulate`
("Rolling/sliding hybrid"); in short:

* rolling while ``stick_margin`` >= 0 and |cos ψ| > ``singular_tol``; at the zero of ``stick_margin``
  the sliding state is the rolling state plus the rolling aux ``p_dot``, ``phi_dot``
  (:func:`state_by_name`) and sliding starts from v_P = 0 in the friction direction that is
  consistent with the slip it produces (:meth:`SlidingContact.slip_start`);
* in sliding the event is |v_P| = ``slip_tol`` falling; :meth:`SlidingContact.slip_event` finds the
  zero of the slip and decides between a near miss (sliding goes on), rolling and a slip reversal;
* the chattering guard (:func:`is_chattering`) and the default slip threshold
  (:func:`default_slip_tol`).

This module may import nothing but numpy and the runtime integrator: it is bundled into every
rolling/sliding FMU (``fmu_build/build.py``, ``_RUNTIME_FILES``).  All functions of the model are
plain callables of ``(t, x)``; a runner whose functions do not depend on t ignores it.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from .integrator import DormandPrince, Event, IntegrationError, locate_root

#: default contact-rule tolerances (the in-process ``simulate`` options and the FMU spec's ``contact``)
CONTACT_DEFAULTS = {"slip_tol": None, "singular_tol": 1e-2, "chatter_count": 20, "chatter_dt": 1e-6}


def default_slip_tol(rtol: float, v: float, cap: float = 1e-4) -> float:
    """The default slip threshold ``min(1e3·rtol, cap)·max(v, 1e-3)`` (v: the towing speed), for
    the in-process simulation and the FMU alike.

    The loose integration chatters in a band ~ a few rtol·|v_P scale| around v_P = 0; the cap stops
    a larger threshold from taking near misses of v_P = 0 for sticks.
    """
    return min(1e3 * rtol, cap) * max(v, 1e-3)


def is_chattering(switch_times: Sequence[float], n: int, dt: float) -> bool:
    """The chattering guard: the last ``n`` switches each follow the previous one within ``dt``."""
    return len(switch_times) >= n and switch_times[-1] - switch_times[-n] < (n - 1) * dt and all(
        b - a < dt for a, b in zip(switch_times[-n:-1], switch_times[-n + 1:]))


def state_by_name(target: Sequence[str], names: Sequence[str], x, aux_names: Sequence[str] = (),
                  aux=None) -> np.ndarray:
    """The state of the names ``target`` from the state ``x`` (of ``names``), else from ``aux``."""
    out = []
    for n in target:
        if n in names:
            out.append(x[names.index(n)])
        else:
            out.append(aux[aux_names.index(n)])
    return np.array(out, dtype=float)


def stick_event(stick_margin: Callable) -> Event:
    """Rolling: terminal event where ``stick_margin`` = μ_s N − |F| falls through 0."""
    return Event("stick_margin", stick_margin, -1, True)


def singular_event(cos_psi: Callable, singular_tol: float) -> Event:
    """Rolling: terminal event where |cos ψ| falls to ``singular_tol``."""
    return Event("cos_psi", lambda t, x: abs(cos_psi(t, x)) - singular_tol, -1, True)


def slip_event(slip_speed: Callable, slip_tol: float) -> Event:
    """Sliding: terminal event where |v_P| falls to ``slip_tol``."""
    return Event("slip_speed", lambda t, x: slip_speed(t, x) - slip_tol, -1, True)


def can_roll(cos_psi: Callable, stick_margin: Callable, t: float, xr: np.ndarray, singular_tol: float) -> bool:
    """A rolling state is admissible: off the singular surface and static friction holds (condition 4)."""
    return abs(cos_psi(t, xr)) > singular_tol and stick_margin(t, xr) >= 0


class SlidingContact:
    """The sliding-mode contact rules, on plain callables of the sliding mode.

    Args:
        rhs: ``rhs(t, x)`` the sliding right-hand side (array).
        vP: ``vP(t, x)`` the contact-point velocity (2-vector).
        JvP: ``JvP(t, x)`` its Jacobian with respect to the sliding state (2 x n).
        slip_speed: ``slip_speed(t, x)`` the switching function |v_P| (float).
        slots: indices of ``p_dot``, ``phi_dot`` in the sliding state (v_P is affine in them).
        to_rolling: ``to_rolling(xs)`` the rolling state of a sliding state.
        cos_psi, stick_margin: rolling switching functions ``f(t, xr) -> float``.
        refine_errors: exceptions of the tight sub-integration that fall back to the event point.
    """

    def __init__(self, rhs: Callable, vP: Callable, JvP: Callable, slip_speed: Callable, slots: tuple[int, int],
                 to_rolling: Callable, cos_psi: Callable, stick_margin: Callable,
                 refine_errors: tuple = (IntegrationError,)):
        self.rhs, self.vP, self.JvP, self.slip_speed = rhs, vP, JvP, slip_speed
        self.slots = slots
        self.to_rolling = to_rolling
        self.cos_psi, self.stick_margin = cos_psi, stick_margin
        self.refine_errors = refine_errors

    def project_no_slip(self, t: float, xs: np.ndarray) -> np.ndarray:
        """Correct ṗ, φ̇ of a sliding state so that v_P = 0 (v_P is affine in them)."""
        i, j = self.slots
        J = self.JvP(t, xs)[:, [i, j]]
        x = xs.copy()
        x[[i, j]] -= np.linalg.solve(J, self.vP(t, xs))
        return x

    def rhs_with_slip_direction(self, t: float, x: np.ndarray, e) -> np.ndarray:
        """Sliding right-hand side at ``x`` with the friction direction forced to −e.

        ṗ, φ̇ are shifted so that v_P = ε e (ε = 1e-9 m/s; v_P is affine in them), which only changes
        the direction of v_P/|v_P| if v_P(x) ≈ 0.
        """
        i, j = self.slots
        J2 = self.JvP(t, x)[:, [i, j]]
        xe = x.copy()
        xe[[i, j]] += np.linalg.solve(J2, 1e-9 * np.asarray(e, dtype=float) - self.vP(t, x))
        return self.rhs(t, xe)

    def slip_start(self, t: float, xs: np.ndarray, slip_tol: float) -> tuple[float, np.ndarray, dict] | None:
        """Start sliding from a state with v_P = 0: the consistent friction direction and one Heun step.

        a_P(e) = a_0 + B e is measured at three directions; the root s of |(I − B/s)⁻¹ a_0| = s gives
        the direction e = a/|a|, then one Heun step of length τ = min(4·slip_tol/s, 1e-4 s).

        Returns:
            ``(t_start, x_start, info)`` or None if the friction μ_d N can hold the contact (no slip
            develops).  ``info`` has the slip direction ``e``, the slip acceleration ``s`` and the step ``tau``.
        """
        xs = self.project_no_slip(t, xs)
        J = self.JvP(t, xs)

        def acc(e):
            return J @ self.rhs_with_slip_direction(t, xs, e)

        ap, am, a2 = acc((1.0, 0.0)), acc((-1.0, 0.0)), acc((0.0, 1.0))
        a0 = 0.5 * (ap + am)
        B = np.column_stack([0.5 * (ap - am), a2 - a0])
        I2 = np.eye(2)

        def g(s):
            return float(np.linalg.norm(np.linalg.solve(I2 - B / s, a0)) - s)

        s_hi = float(np.linalg.norm(a0) + np.linalg.norm(B, 2)) * 1.01 + 1e-300
        s_lo = s_hi * 1e-12
        g_lo, g_hi = g(s_lo), g(s_hi)
        if not (g_lo > 0 > g_hi):
            return None
        s, _, _ = locate_root(g, s_hi, s_lo, g_hi, g_lo, tol=1e-13 * s_hi)
        a = np.linalg.solve(I2 - B / s, a0)
        e = a / np.linalg.norm(a)
        fe = self.rhs_with_slip_direction(t, xs, e)
        tau = min(4 * slip_tol / s, 1e-4)
        x1 = xs + tau * fe
        f1 = self.rhs(t + tau, x1)  # slip ≈ s·tau > 0 here: the friction direction is defined
        return t + tau, xs + 0.5 * tau * (fe + f1), {"e": e.tolist(), "s": s, "tau": tau}

    def refine_slip(self, tA: float, xA: np.ndarray, slip_tol: float) -> tuple[float, np.ndarray]:
        """Follow the slip from ``slip_tol`` down to ``slip_tol``/1000 at tight tolerances (rtol 1e-12).

        The loose-tolerance integration cannot approach v_P = 0 closer than a chattering band of a few
        ``rtol·|velocity|`` (the friction direction flips within accepted steps); over the last
        ~slip_tol/|a_P| seconds a tight sub-integration can.  Falls back to ``(tA, xA)`` if it fails.
        """
        lim = 1e-3 * slip_tol
        a = self.JvP(tA, xA) @ self.rhs(tA, xA)
        horizon = 20 * slip_tol / max(float(np.linalg.norm(a)), 1e-300)
        slip_speed = self.slip_speed
        try:
            sub = DormandPrince(self.rhs, tA, xA, rtol=1e-12, atol=1e-14, max_steps=5000,
                                events=[Event("slip", lambda t, x: slip_speed(t, x) - lim, -1)])
            hits = sub.advance_to(tA + horizon, max_steps=5000)
        except self.refine_errors:
            return tA, xA
        if hits and hits[-1].terminal:
            return hits[-1].t, hits[-1].x
        return tA, xA

    def slip_zero(self, tA: float, xA: np.ndarray, slip_tol: float) -> tuple[float, np.ndarray]:
        """From the slip-threshold event, extrapolate to the zero (minimum) of |v_P|.

        Two Newton corrections of t on v_P·a_P = 0, each followed by a Heun step whose friction
        direction is held at its value at the event (it does not turn before the zero).
        """
        tA, xA = self.refine_slip(tA, xA, slip_tol)
        v = self.vP(tA, xA)
        e = v / max(float(np.linalg.norm(v)), 1e-300)
        fA = self.rhs(tA, xA)
        t, x, f = tA, xA, fA
        for _ in range(2):
            v = self.vP(t, x)
            a = self.JvP(t, x) @ f
            aa = float(a @ a)
            if aa == 0.0:
                break
            dt = -float(v @ a) / aa
            dt = max(-abs(t - tA), min(dt, 8 * slip_tol / math.sqrt(aa)))
            t_new = t + dt
            xp = x + dt * f
            fp = self.rhs_with_slip_direction(t_new, xp, e)
            x = x + 0.5 * dt * (f + fp)
            t = t_new
            f = self.rhs_with_slip_direction(t, x, e)
        return t, x

    def slip_event(self, t: float, x: np.ndarray, slip_tol: float, singular_tol: float):
        """The transition after the slip speed fell to ``slip_tol`` at ``(t, x)``.

        Returns one of
            ``("near_miss", t, x, None)``: v_P only passes by the origin; sliding goes on from the event;
            ``("rolling", tz, xz, xr)``: the slip vanished at tz and rolling is admissible (sliding
            state ``xz`` and rolling state ``xr`` at tz);
            ``("slip_reversal", tz, xz, st)``: the slip vanished but rolling needs more than μ_s N;
            ``st`` is :meth:`slip_start` from ``(tz, xz)`` (None if no slip develops).
        """
        tz, xz = self.slip_zero(t, x, slip_tol)
        if float(np.linalg.norm(self.vP(tz, xz))) > 0.1 * slip_tol:
            return "near_miss", t, x, None
        xr = self.to_rolling(xz)
        if can_roll(self.cos_psi, self.stick_margin, tz, xr, singular_tol):
            return "rolling", tz, xz, xr
        return "slip_reversal", tz, xz, self.slip_start(tz, xz, slip_tol)


__all__ = ["CONTACT_DEFAULTS", "default_slip_tol", "is_chattering", "state_by_name", "stick_event",
           "singular_event", "slip_event", "can_roll", "SlidingContact"]
