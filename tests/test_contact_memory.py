"""The exact contact-line memory (shimmy_fmu.runtime.contact_memory) against closed-form geometry.

Geometry used for the expected values (module docstring of contact_memory): a stuck tip at ground
point r has wheel-frame coordinates x = (r − C)·e_x, q = (r − C)·e_y, C = A − l e_x the wheel
centre, A the king pin; M_contact = −c ∫(l − x) q dx (Eq. 11).
"""

from __future__ import annotations

import gc
import math
import sys

import numpy as np
import pytest

from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.runtime.contact_memory import DEFAULT_N, ContactMemory, TowedCaster, wheel_centre

A_HALF, L_CASTER, C_TREAD = 0.05, 0.15, 2.0e5


def _tow(mem, xi0, xi1, psi_of_xi, steps, l=L_CASTER):
    """Prescribed towing of the king pin along ξ from xi0 to xi1 with ψ = psi_of_xi(ξ)."""
    for xi in np.linspace(xi0, xi1, steps + 1)[1:]:
        psi = psi_of_xi(xi)
        X, Y = wheel_centre(xi, 0.0, psi, l)
        mem.commit(X, Y, psi)


def test_constant_angle_tow_gives_linear_profile():
    """Towed along ξ at a constant angle ψ, the leading edge lays the straight line through it in
    the ξ direction: a tip laid a towing distance s ago has x = a − s cos ψ, q = s sin ψ, so
    q(x) = (a − x) tan ψ (closed form), ∫q dx = 2a² tan ψ, ∫x q dx = −(2a³/3) tan ψ and
    M_contact = −c tan ψ (2a²l + 2a³/3).  The polyline through exact points of a straight path
    is exact, so only rounding remains: tolerance 1e-10 relative, after 3000 steps of 1 mm
    (several re-basings of the internal origin) and one long step of 100 m (most of the tread
    laid in it is dropped at once)."""
    psi = 0.4
    mem = ContactMemory(A_HALF)
    X, Y = wheel_centre(0.0, 0.0, psi, L_CASTER)
    mem.reset_straight(X, Y, psi, path_angle=0.0)
    _tow(mem, 0.0, 3.0, lambda xi: psi, 3000)
    _tow(mem, 3.0, 103.0, lambda xi: psi, 1)
    X, Y = wheel_centre(103.0, 0.0, psi, L_CASTER)
    F, M = mem.integrals(X, Y, psi)
    t = math.tan(psi)
    assert F == pytest.approx(2 * A_HALF ** 2 * t, rel=1e-10)
    assert M == pytest.approx(-2 * A_HALF ** 3 / 3 * t, rel=1e-10)
    torque = mem.caster_torque(103.0, 0.0, psi, L_CASTER, C_TREAD)
    assert torque == pytest.approx(-C_TREAD * t * (2 * A_HALF ** 2 * L_CASTER + 2 * A_HALF ** 3 / 3), rel=1e-10)
    x = np.linspace(-A_HALF, A_HALF, 11)
    assert np.allclose(mem.profile(X, Y, psi, x), (A_HALF - x) * t, rtol=0, atol=1e-13)
    assert mem.trailing_deflection(X, Y, psi) == pytest.approx(2 * A_HALF * t, rel=1e-10)


def _exact_torque_case(N, dt):
    """Memory torque after a prescribed large-amplitude oscillation, and H5b's exact torque."""
    m = get_model("delay-tyre")
    vals = m.resolve({})
    a, l, c, v = (vals[k] for k in ("a", "l", "c", "v"))
    amp, w, psi0 = 0.3, 0.8 * math.pi * v / a, 0.1

    def psi(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < 0, psi0, psi0 + amp * np.sin(w * t))

    def dpsi(t):
        t = np.asarray(t, dtype=float)
        return np.where(t < 0, 0.0, amp * w * np.cos(w * t))

    te = 0.25   # > 2a/v = 0.1 s: the whole contact line was laid during the oscillation
    mem = ContactMemory(a, N)
    X, Y = wheel_centre(0.0, 0.0, psi0, l)
    mem.reset_straight(X, Y, psi0, path_angle=0.0)
    steps = int(round(te / dt))
    for i in range(1, steps + 1):
        t = i * dt
        p = float(psi(t))
        X, Y = wheel_centre(v * t, 0.0, p, l)
        mem.commit(X, Y, p)
    got = mem.caster_torque(v * te, 0.0, float(psi(te)), l, c)
    exact = m.extras["contact_torque_exact"](vals, lambda tau: psi(te - tau), lambda tau: dpsi(te - tau), n=64)
    return got, exact


def test_oscillating_history_converges_to_exact_geometry_second_order():
    """Large-amplitude history ψ(t) = 0.1 + 0.3 sin(ωt) (0.8 deformation waves per contact
    length) at constant speed.  Independent reference: delay-tyre's ``contact_torque_exact``,
    which solves the travelling-wave relations (14)–(15) for τ(x) by Newton at 64 Gauss nodes
    (spectrally accurate).  The memory's error is the chord error of its polyline, second order
    in Δs = 2a/N: the measured error must fall by > 8 from N = 64 to N = 256 (16 for exact
    second order; the remaining O(dt²) chord error of the steps, dt = 1e-4 s, blurs it) and be
    below 3e-5 relative at N = 256 (0.8 waves, Δs = a/128: (2π·0.4/128)²/12 ≈ 3e-5 bound)."""
    errs = {}
    for N in (64, 256):
        got, exact = _exact_torque_case(N, 1e-4)
        errs[N] = abs(got - exact) / abs(exact)
    assert errs[64] / errs[256] > 8.0, errs
    assert errs[256] < 3e-5, errs


def test_standstill_turn_and_restart():
    """Slowing to standstill, turning on the spot, and starting again (no division by v).

    Towed straight at ψ = 0 and braked to v = 0 the tips lie on the line η = 0 (q ≡ 0).  Turning
    at standstill to ψ1 rotates the caster about A over these fixed tips: a tip with old abscissa
    x0 is at x = l − (l − x0) cos ψ1, q = (l − x0) sin ψ1, i.e. q = (l − x) tan ψ1 (closed form),
    so M_contact = −c tan ψ1 ∫(l − x)² dx = −c tan ψ1 · 2a(l² + a²/3), exact to rounding
    (straight path).  Turning back gives q ≡ 0 again.  Restarting at ψ2 and towing a distance s
    lays new tread along ξ from the leading edge: q = (a − x) tan ψ2 for x > x_b = a − s cos ψ2,
    while the old tips keep q = (l − x) tan ψ2 for x < x_b.  At the junction the paper's model is
    ambiguous over a width (l − a)(1 − cos ψ2) (the old tips were pushed that far ahead of the
    leading edge by the turn); with ψ2 = 0.02 that changes the torque by ~1e-5 relative,
    hence the tolerance 1e-4."""
    a, l, c = A_HALF, L_CASTER, C_TREAD
    mem = ContactMemory(a)
    X, Y = wheel_centre(0.0, 0.0, 0.0, l)
    mem.reset_straight(X, Y, 0.0)
    # brake from 1 m/s to 0 over 0.1 s, dt = 1 ms: ξ(t) = t − 5 t²
    for t in np.arange(1, 101) * 1e-3:
        X, Y = wheel_centre(t - 5 * t * t, 0.0, 0.0, l)
        mem.commit(X, Y, 0.0)
    xi_s = 0.1 - 5 * 0.01
    scale = c * 2 * a * (l * l + a * a / 3)
    assert abs(mem.caster_torque(xi_s, 0.0, 0.0, l, c)) < 1e-12 * scale
    # standing still (the same pose committed again and again, zero-length steps) changes nothing
    before, kept = mem.integrals(*wheel_centre(xi_s, 0.0, 0.0, l), 0.0), mem.n_points
    for _ in range(1000):
        mem.commit(*wheel_centre(xi_s, 0.0, 0.0, l), 0.0)
    assert mem.integrals(*wheel_centre(xi_s, 0.0, 0.0, l), 0.0) == before and mem.n_points == kept
    psi1 = 0.1
    for p in np.linspace(0.0, psi1, 51)[1:]:
        X, Y = wheel_centre(xi_s, 0.0, p, l)
        mem.commit(X, Y, p)
    assert mem.caster_torque(xi_s, 0.0, psi1, l, c) == pytest.approx(-math.tan(psi1) * scale, rel=1e-10)
    X, Y = wheel_centre(xi_s, 0.0, psi1, l)
    x = np.linspace(-a, a, 7)
    assert np.allclose(mem.profile(X, Y, psi1, x[:-1]), (l - x[:-1]) * math.tan(psi1), rtol=1e-10, atol=0)
    # the stuck tip at the leading edge is sheared too: q(a) = (l − a) tan ψ1
    assert mem.leading_deflection(X, Y, psi1) == pytest.approx((l - a) * math.tan(psi1), rel=1e-10)
    assert mem.trailing_deflection(X, Y, psi1) == pytest.approx((l + a) * math.tan(psi1), rel=1e-10)
    for p in np.linspace(psi1, 0.0, 51)[1:]:
        X, Y = wheel_centre(xi_s, 0.0, p, l)
        mem.commit(X, Y, p)
    assert abs(mem.caster_torque(xi_s, 0.0, 0.0, l, c)) < 1e-12 * scale
    psi2, s = 0.02, a
    for p in np.linspace(0.0, psi2, 11)[1:]:
        X, Y = wheel_centre(xi_s, 0.0, p, l)
        mem.commit(X, Y, p)
    _tow(mem, xi_s, xi_s + s, lambda xi: psi2, 200)
    xb = a - s * math.cos(psi2)
    t2 = math.tan(psi2)
    expected = -c * t2 * ((-(l - xb) ** 3 + (l + a) ** 3) / 3            # ∫_{-a}^{xb} (l − x)² dx
                          + _int_poly([l * a, -(l + a), 1.0], xb, a))   # ∫_{xb}^{a} (l − x)(a − x) dx
    got = mem.caster_torque(xi_s + s, 0.0, psi2, l, c)
    assert got == pytest.approx(expected, rel=1e-4)


def _int_poly(coef, lo, hi):
    """∫_lo^hi Σ coef[k] x^k dx."""
    return sum(ck * (hi ** (k + 1) - lo ** (k + 1)) / (k + 1) for k, ck in enumerate(coef))


def test_memory_is_bounded_over_long_runs():
    """Memory use is constant: after 1 000 and after 11 000 steps of oscillating towing (1 mm
    steps, many re-basings of the arrays) the number of kept points stays at most n + 7 (a
    contact length, the four kept behind the trailing edge, rounding), the buffer size is the
    same, and Python's count of allocated blocks does not grow (tolerance 500 blocks: interpreter
    and test-runner bookkeeping; a leak of one object per step would add 10 000)."""
    mem = ContactMemory(A_HALF, 64)
    psi = lambda xi: 0.05 * math.sin(20 * xi)  # noqa: E731
    _tow(mem, 0.0, 1.0, psi, 1000)
    gc.collect()
    blocks1, nb1, np1 = sys.getallocatedblocks(), mem.nbytes(), mem.n_points
    _tow(mem, 1.0, 11.0, psi, 10000)
    gc.collect()
    blocks2, nb2, np2 = sys.getallocatedblocks(), mem.nbytes(), mem.n_points
    assert nb1 == nb2
    assert max(np1, np2) <= 64 + 7, (np1, np2)
    assert blocks2 - blocks1 < 500, (blocks1, blocks2)


def test_state_roundtrip_is_bit_for_bit():
    """get_state returns an independent copy; restoring it and re-stepping reproduces the torque
    bit for bit (what FMU rollback needs), also across a re-basing of the arrays."""
    cas = TowedCaster(A_HALF, L_CASTER, C_TREAD, lambda psi, om, M, v: M / 0.5, n=32, psi=0.02)
    for _ in range(50):
        cas.step(1e-3, 1.0)
    saved = cas.get_state()
    run1 = []
    for _ in range(800):   # 800 mm at Δs = 3.1 mm: the arrays (capacity 192) are re-based on the way
        cas.step(1e-3, 1.0)
        run1.append((cas.y[0], cas.torque(cas.y[0], cas.y[2], cas.y[3])))
    mutated = cas.get_state()
    cas.set_state(saved)
    saved["memory"]["px"][0] = 123.0  # the restored state is a copy: mutating the saved one is harmless
    run2 = []
    for _ in range(800):
        cas.step(1e-3, 1.0)
        run2.append((cas.y[0], cas.torque(cas.y[0], cas.y[2], cas.y[3])))
    assert run1 == run2
    assert mutated["y"] == cas.get_state()["y"]


def test_rigid_motion_and_mirror_symmetry():
    """Property tests.  (i) Moving the whole scene rigidly (rotate the ground by β and translate)
    leaves ∫q dx and ∫x q dx unchanged; (ii) mirroring η → −η, ψ → −ψ flips both signs (a
    symmetric tyre).  Rounding tolerances: 1e-10 relative for the moved scene (its coordinates
    are 1e3 m large, which costs ~1e-13 m in every point), 1e-12 for the mirrored one."""
    def run(beta, shift, sign):
        cb, sb = math.cos(beta), math.sin(beta)
        mem = ContactMemory(A_HALF, 48)

        def pose(xi, psi):
            X, Y = wheel_centre(xi, 0.0, sign * psi, L_CASTER)   # mirrored pose for sign = -1
            return (shift[0] + cb * X - sb * Y, shift[1] + sb * X + cb * Y, beta + sign * psi)
        mem.reset_straight(*pose(0.0, 0.1), path_angle=beta)
        for xi in np.linspace(0, 0.3, 301)[1:]:
            mem.commit(*pose(xi, 0.1 + 0.2 * math.sin(30 * xi)))
        xi = 0.3
        return mem.integrals(*pose(xi, 0.1 + 0.2 * math.sin(30 * xi)))

    base = run(0.0, (0.0, 0.0), 1)
    moved = run(0.7, (1e3, -2e2), 1)
    mirrored = run(0.0, (0.0, 0.0), -1)
    assert moved == pytest.approx(base, rel=1e-10)
    assert mirrored == pytest.approx((-base[0], -base[1]), rel=1e-12)


@pytest.mark.parametrize("kwargs", [{"a": 0.0}, {"a": -1.0}, {"a": float("nan")}, {"a": 0.05, "n": 2},
                                    {"a": 0.05, "n": 10.5}, {"a": 0.05, "n": 16, "capacity": 10}])
def test_bad_construction_raises_parameter_error(kwargs):
    """Bad sizes are refused with a ParameterError naming the argument."""
    with pytest.raises(ParameterError, match="contact memory"):
        ContactMemory(**kwargs)


def test_default_resolution_documented():
    """DEFAULT_N is the value the module documents (Δs = 2a/128)."""
    assert DEFAULT_N == 128
    assert ContactMemory(0.05).ds == pytest.approx(0.1 / 128)


def test_fast_path_agrees_with_general_path_under_random_motion():
    """Property test of the two evaluation code paths (the inlined fast path and the general one
    with all special cases): random planar motion of the wheel (rolling, standing, slight
    reversing, lateral shear, yaw), random trial poses around each committed pose; the two
    agree to 1e-9 of the force and moment scales (rounding of differently ordered sums), and
    everything stays finite."""
    rng = np.random.default_rng(1)
    mem = ContactMemory(A_HALF, 32)
    X = Y = psi = 0.0
    mem.reset_straight(X, Y, psi)
    worst = 0.0
    for _ in range(3000):
        u = float(rng.choice([0.0, 1e-3, 3e-3, -2e-4], p=[0.2, 0.5, 0.25, 0.05]))
        psi += float(rng.normal(0, 0.01))
        lat = float(rng.normal(0, 2e-4))
        X += u * math.cos(psi) - lat * math.sin(psi)
        Y += u * math.sin(psi) + lat * math.cos(psi)
        mem.commit(X, Y, psi)
        tp = psi + float(rng.normal(0, 0.005))
        cx, cy = X + float(rng.normal(0, 5e-4)) - mem._ox, Y + float(rng.normal(0, 5e-4)) - mem._oy
        hint = mem._khint
        F1, M1 = mem._integrals(cx, cy, math.cos(tp), math.sin(tp))
        mem._khint = hint
        F2, M2 = mem._integrals_general(cx, cy, math.cos(tp), math.sin(tp))
        assert all(math.isfinite(z) for z in (F1, M1, F2, M2))
        worst = max(worst, abs(F1 - F2) / (2 * A_HALF * 1e-4), abs(M1 - M2) / (2 * A_HALF ** 2 * 1e-4))
    assert worst < 1e-9, worst


def test_default_step_at_standstill():
    """At v = 0 the delay T = 2a/v is infinite, so the step is set by the natural period alone:
    2π/α/100 with α² = 2ac(l² + a²/3)/I_A (closed form); no division by v."""
    import math

    from shimmy_fmu.runtime.contact_memory import default_step
    a, l, c, I_A = 0.05, 0.1, 2e5, 0.5
    alpha = math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
    assert default_step(a, l, c, I_A, 0.0) == pytest.approx(2 * math.pi / alpha / 100, rel=1e-15)
    assert default_step(a, l, c, I_A, 1e-9) == pytest.approx(2 * math.pi / alpha / 100, rel=1e-15)
