"""Tests of the numpy-only Dormand–Prince 5(4) integrator (shimmy_fmu.runtime.integrator).

Expected values come from closed-form solutions (harmonic oscillator, polynomials), the published
tableau (cross-checked against scipy's independent transcription) and the method's theoretical
orders (5 at grid points, 4 for the continuous extension: Hairer, Nørsett & Wanner, Sec. II.6).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.runtime import integrator as rk
from shimmy_fmu.runtime.integrator import DormandPrince, Event, IntegrationError, integrate, locate_root


def _osc(t, x):
    return np.array([x[1], -x[0]])


def _fixed_step_errors(h: float, t_end: float = 2.0):
    """Integrate x'' = -x with constant steps h (tolerances so loose that every step is accepted at h_max)."""
    s = DormandPrince(_osc, 0.0, [1.0, 0.0], rtol=1e6, atol=1e6, h0=h, h_max=h)
    dense_err = 0.0
    while s.t < t_end - 1e-14:
        s.step(t_end)
        tm = 0.5 * (s.t_old + s.t)
        dense_err = max(dense_err, abs(s.dense(tm)[0] - math.cos(tm)))
    return abs(s.x[0] - math.cos(s.t)), dense_err, s.n_steps


def test_tableau_matches_scipy_transcription():
    """The coefficients equal scipy's independent transcription of Dormand–Prince (RK45)."""
    from scipy.integrate._ivp.rk import RK45
    # exact rationals typed twice independently: agreement to rounding (1e-15)
    np.testing.assert_allclose(rk._P, RK45.P, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rk._B, RK45.B, rtol=0, atol=1e-16)
    np.testing.assert_allclose(rk._E, RK45.E, rtol=0, atol=1e-16)
    np.testing.assert_allclose(rk._C, RK45.C, rtol=0, atol=1e-16)
    for i in range(1, 6):
        np.testing.assert_allclose(rk._A[i], RK45.A[i, :i], rtol=0, atol=1e-14)


def test_convergence_order_grid_and_dense():
    """Measured orders on x'' = -x (solution cos t): 5 at step ends, >= 4 for the dense output.

    Halving h should divide the grid error by 2^5 = 32 (order 5, Hairer et al. Table II.5.2) and
    the dense-output error by at least 2^4.  Tolerance on the measured order ±0.3: the asymptotic
    regime is reached for h <= 0.1 on this problem (errors 1e-8..1e-11, far above rounding).
    """
    hs = [0.2, 0.1, 0.05, 0.025]
    res = [_fixed_step_errors(h) for h in hs]
    grid = [r[0] for r in res]
    dense = [r[1] for r in res]
    orders = [math.log2(grid[i] / grid[i + 1]) for i in range(len(hs) - 1)]
    dense_orders = [math.log2(dense[i] / dense[i + 1]) for i in range(len(hs) - 1)]
    assert abs(orders[-1] - 5.0) < 0.3, orders
    assert dense_orders[-1] > 3.7, dense_orders


def test_adaptive_accuracy_follows_tolerance():
    """With rtol = atol = tol the global error at t = 10 on x'' = -x stays within 100·tol and decreases
    with tol (closed form cos 10).  The factor 100 allows for accumulation over ~1.6 periods."""
    errs = []
    for tol in (1e-6, 1e-9):
        r = integrate(_osc, (0.0, 10.0), [1.0, 0.0], rtol=tol, atol=tol)
        errs.append(abs(r["x_final"][0] - math.cos(10.0)))
        assert errs[-1] < 100 * tol
    assert errs[1] < errs[0]


def test_event_times_closed_form_with_direction():
    """Zeros of x = cos t located on the dense output: falling ones at π/2 + 2kπ, rising at 3π/2 + 2kπ.

    With rtol = 1e-11 the solution error is ~1e-11, so the event time error (|Δx|/|x'| with
    |x'| = 1 there) must be below 1e-9; the root bracket itself is 1e-12.
    """
    falling = Event("down", lambda t, x: x[0], direction=-1, terminal=False)
    rising = Event("up", lambda t, x: x[0], direction=+1, terminal=False)
    r = integrate(_osc, (0.0, 20.0), [1.0, 0.0], rtol=1e-11, atol=1e-13, events=[falling, rising])
    down = [e.t for e in r["events"] if e.name == "down"]
    up = [e.t for e in r["events"] if e.name == "up"]
    assert len(down) == 3 and len(up) == 3  # 13π/2 ≈ 20.4 is beyond t = 20
    np.testing.assert_allclose(down, [math.pi / 2 + 2 * k * math.pi for k in range(3)], rtol=0, atol=1e-9)
    np.testing.assert_allclose(up, [3 * math.pi / 2 + 2 * k * math.pi for k in range(3)], rtol=0, atol=1e-9)
    assert all(e.direction == -1 for e in r["events"] if e.name == "down")


def test_event_on_polynomial_is_exact_to_root_tolerance():
    """x' = -t, x(0) = 1 (x = 1 - t²/2) is reproduced exactly by the quartic dense output, so the
    terminal event x = 0 is at √2 to the bracket tolerance 1e-12 (plus rounding); the state returned
    lies on the far side of the crossing."""
    ev = Event("zero", lambda t, x: x[0], direction=-1, terminal=True)
    r = integrate(lambda t, x: np.array([-t]), (0.0, 5.0), [1.0], rtol=1e-6, atol=1e-8, events=[ev])
    assert len(r["events"]) == 1
    hit = r["events"][0]
    assert abs(hit.t - math.sqrt(2.0)) < 2e-12
    assert hit.x[0] <= 0.0
    assert r["t_final"] == hit.t


def test_locate_root_bracket_and_sides():
    """locate_root on cos (root π/2) returns a bracket of length <= tol with the end on b's side."""
    b_end, a_end, n = locate_root(math.cos, 0.0, 3.0, 1.0, math.cos(3.0), 1e-13)
    assert abs(b_end - a_end) <= 1e-13 and math.cos(b_end) <= 0 <= math.cos(a_end)
    assert abs(b_end - math.pi / 2) <= 1e-13
    assert n <= 25  # superlinear (measured 19); plain bisection would need 45


def test_state_save_restore_is_bit_for_bit():
    """get_state/set_state: after a rollback the integration is reproduced exactly (==), and the saved
    state is an independent copy (mutating the solver or the dict does not change the other)."""
    f = lambda t, x: np.array([x[1], -x[0] - 0.1 * x[1] ** 3])  # noqa: E731
    s = DormandPrince(f, 0.0, [1.0, 0.5], rtol=1e-9, atol=1e-12)
    s.advance_to(1.3)
    saved = s.get_state()
    saved_copy = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in saved.items()}
    s.advance_to(2.0)
    s.advance_to(3.7)
    first = (s.t, s.x.copy(), s.h, s.n_steps)
    s.x[0] = 123.0  # mutate the live solver: the saved dict must not change
    for k, v in saved_copy.items():
        assert np.array_equal(saved[k], v)
    s.set_state(saved)
    saved["x"][0] = -999.0  # mutate the dict after restoring: the solver must not change
    s.advance_to(2.0)
    s.advance_to(3.7)
    assert s.t == first[0] and np.array_equal(s.x, first[1]) and s.h == first[2] and s.n_steps == first[3]


def test_communication_points_exact_and_no_accuracy_loss():
    """advance_to lands exactly on each communication point, and communication intervals longer
    than the natural step (0.37 here, natural step ~0.07 at tol 1e-9) cost at most one extra
    (clipped) step per interval over the free run: the step-size proposal is kept across clipping;
    the error vs cos t stays in the same class (below 100·tol)."""
    tol = 1e-9
    free = DormandPrince(_osc, 0.0, [1.0, 0.0], rtol=tol, atol=tol)
    free.advance_to(0.37 * 100)
    s = DormandPrince(_osc, 0.0, [1.0, 0.0], rtol=tol, atol=tol)
    for k in range(1, 101):
        s.advance_to(0.37 * k)
        assert s.t == 0.37 * k
    assert abs(s.x[0] - math.cos(37.0)) < 100 * tol
    assert s.n_steps <= free.n_steps + 100 + 5


def test_step_size_underflow_is_reported():
    """x' = x² from x(0) = 1 blows up at t = 1 (closed form 1/(1 - t)): the integrator must stop with
    IntegrationError naming the time, close to 1 (within the solution's own error, 1e-6)."""
    s = DormandPrince(lambda t, x: x * x, 0.0, [1.0], rtol=1e-8, atol=1e-10)
    with pytest.raises(IntegrationError, match="t="):
        s.advance_to(2.0, max_steps=100000)
    assert abs(s.t - 1.0) < 1e-6


def test_integrator_imports_only_numpy():
    """The runtime module must not pull in scipy, casadi or matplotlib (it runs inside FMUs)."""
    import ast
    import inspect
    tree = ast.parse(inspect.getsource(rk))
    mods = {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    mods |= {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert mods <= {"__future__", "math", "dataclasses", "typing", "numpy", "shimmy_fmu"}, mods
