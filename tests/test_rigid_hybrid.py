"""Cross-checks of the rolling/sliding simulation of ``rigid-wheel`` (Stépán 1998, Sec. 3).

Every expected value comes from outside the code under test: scipy's DOP853 (an independent
integrator), the closed-form characteristic polynomial of straight rolling (derived by hand in the
model docstring, Eq. 3), a fine-tolerance reference run, the work–energy theorem with the towing
power derived from the ξ-momentum balance (docstring of :mod:`shimmy_fmu.analysis.simulate`), and
physical continuity of positions and velocities at switches.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.analysis.simulate import HybridSimulator, _options, simulate
from shimmy_fmu.equations import get_model
from shimmy_fmu.errors import ParameterError
from shimmy_fmu.runtime.integrator import Event

MODEL = get_model("rigid-wheel")
L_ABOVE = {"l": 0.16}  # l_cr = R sqrt(3 m_w / (2 m_c)) = 0.1·sqrt(9/4) = 0.15 m (Eq. 3) at the defaults


@pytest.fixture(scope="module")
def hybrid_run():
    """A run from outside the unstable cycle: rolling -> sliding -> rolling (-> ...)."""
    return simulate(MODEL, L_ABOVE, init={"psi": 0.9}, t_end=3.5, options={"dt_out": 0.01})


def test_rolling_only_matches_scipy_dop853():
    """Rolling equations (Eq. 2) integrated by our DOPRI5 and by scipy's DOP853 (independent code,
    different method) agree to 1e-8 at t = 2 s (both run at rtol ~1e-11; the trajectory is
    non-chaotic, so the difference is bounded by the sum of the two global errors)."""
    from scipy.integrate import solve_ivp
    v = MODEL.resolve(L_ABOVE)
    f = MODEL.rhs_function("rolling")
    p, u = MODEL.p_vector(v), MODEL.u_vector()
    x0 = [0.3, 0.0, 0.0]
    ref = solve_ivp(lambda t, x: np.array(f(x, u, p)).ravel(), (0.0, 2.0), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    r = simulate(MODEL, L_ABOVE, init={"psi": 0.3}, t_end=2.0,
                 options={"switching": False, "rtol": 1e-11, "atol": 1e-13, "dt_out": 1.0})
    ours = np.array([r.states[k][-1] for k in ("psi", "Omega", "p")])
    np.testing.assert_allclose(ours, ref.y[:, -1], rtol=0, atol=1e-8)
    assert r.mode[-1] == "rolling" and not r.events


def _characteristic_roots(v: dict) -> np.ndarray:
    """Roots of J λ³ + c₂ λ² + (s l² + d_p l v) λ + s l v (model docstring, derived by hand)."""
    J = v["m_c"] * v["l"] ** 2 / 3 + v["m_w"] * v["R"] ** 2 / 4
    c2 = v["m_c"] * v["l"] * v["v"] / 2 + v["d_p"] * v["l"] ** 2 + v["d_psi"]
    return np.roots([J, c2, v["s"] * v["l"] ** 2 + v["d_p"] * v["l"] * v["v"], v["s"] * v["l"] * v["v"]])


@pytest.mark.parametrize("l", [0.14, 0.16])
def test_growth_and_decay_rates_near_l_cr(l):
    """Small oscillations (ψ0 = 1e-4) grow below l_cr and decay above it at the rate Re λ and
    frequency Im λ of the critical pair of the closed-form characteristic polynomial.

    Measured from successive upward crossings of ψ = 0 over t ∈ [2, 8] s (the real root ≈ −6/s has
    died out to e^-12 by t = 2): slope of ln Ω_k against t_k and the mean period.  Errors: nonlinear
    terms ~ψ0² ≈ 1e-8 relative, crossing times 1e-12 s, leftover of the real mode ~1e-7 relative;
    observed differences ~1e-7/s and ~1e-7 relative, so 1e-6/s and 1e-6 relative.
    """
    v = MODEL.resolve({"l": l})
    lam = max(_characteristic_roots(v), key=lambda z: z.imag)
    opts = _options({"switching": False, "rtol": 1e-11, "atol": 1e-15})
    sim = HybridSimulator(MODEL, v, None, opts)
    up = Event("psi_up", lambda t, x: x[0], +1, False)
    run = sim.run(0.0, np.array([1e-4, 0.0, 0.0]), "rolling", 8.0, extra_events={"rolling": (up,)})
    t = np.array([h.t for _, h in run["hits"] if h.t > 2.0])
    om = np.array([h.x[1] for _, h in run["hits"] if h.t > 2.0])
    rate = np.polyfit(t, np.log(om), 1)[0]
    omega = 2 * math.pi * (len(t) - 1) / (t[-1] - t[0])
    assert (lam.real > 0) == (l < 0.15)
    assert abs(rate - lam.real) < 1e-6, (rate, lam)
    assert abs(omega - lam.imag) < 1e-6 * lam.imag, (omega, lam)


def test_switch_sequence_and_event_times_vs_fine_reference(hybrid_run):
    """Default tolerances (rtol 1e-8) against a fine reference (rtol 1e-12, slip_tol 1e-7): same
    switch sequence; the first switch (a smooth root of stick_margin) within 1e-8 s, later ones
    within 1e-6 s (the sliding phase before them lasts 3 s; the observed difference is ~1e-7 s)."""
    ref = simulate(MODEL, L_ABOVE, init={"psi": 0.9}, t_end=3.5,
                   options={"dt_out": 0.5, "rtol": 1e-12, "atol": 1e-14, "slip_tol": 1e-7})
    ev, evr = hybrid_run.events, ref.events
    assert [(e["name"], e["from"], e["to"]) for e in ev] == [(e["name"], e["from"], e["to"]) for e in evr]
    assert ev[0]["name"] == "stick_margin" and ev[0]["to"] == "sliding"
    assert any(e["to"] == "rolling" for e in ev)
    assert abs(ev[0]["t"] - evr[0]["t"]) < 1e-8
    for a, b in zip(ev[1:], evr[1:]):
        assert abs(a["t"] - b["t"]) < 1e-6


def test_state_continuity_and_admissibility_at_switches(hybrid_run):
    """At every switch the positions and velocities are continuous: the two samples at the event time
    (old and new mode) have the same ψ, Ω, p, and the sliding ṗ, φ̇ equal the rolling constraint
    velocities (rolling aux, Eq. 2) — exactly at rolling→sliding (the sliding state is built from
    them), to ~slip_tol/|J_v| at sliding→rolling.  Entering rolling, the needed force satisfies
    condition (4), |F| <= μ_s N; leaving it, |F| = μ_s N to the event tolerance."""
    r = hybrid_run
    v = r.parameters
    mu_s_N = v["mu_s"] * (v["m_c"] / 2 + v["m_w"]) * v["g"]
    for ev in r.events:
        idx = [i for i, t in enumerate(r.t) if t == ev["t"]]
        assert len(idx) == 2, ev
        a, b = idx
        assert r.mode[a] == ev["from"] and r.mode[b] == ev["to"]
        for k in ("psi", "Omega", "p"):
            assert r.states[k][a] == pytest.approx(r.states[k][b], rel=0, abs=1e-12)
        for k in ("p_dot", "phi_dot"):
            tol = 1e-12 if ev["to"] == "sliding" and ev["from"] == "rolling" else 1e-3
            assert r.states[k][a] == pytest.approx(r.states[k][b], rel=0, abs=tol), (k, ev)
        roll = a if r.mode[a] == "rolling" else b
        F = r.outputs["F_abs"][roll]
        if ev["to"] == "rolling":
            assert F <= mu_s_N
        else:
            assert F == pytest.approx(mu_s_N, rel=1e-7)


def test_energy_balance_across_switches():
    """Work–energy theorem along a rolling→sliding→rolling run with damping: T + U changes by the
    integral of P_tow − d_psi Ω² − d_p ṗ² + F·v_P (towing power from the ξ-momentum balance, see
    the simulate module docstring; F·v_P <= 0 is the sliding friction power).

    The integral is a piecewise trapezoid rule on samples 1e-4 s apart (the switch instants are
    samples, so no integrand jump lies inside an interval); its error ~T·dt²·max|P''|/12 is below
    1e-4 J here, against energy swings of ~6 J, so 2e-5 of the swing is the tolerance.  The energy
    is continuous at each switch (velocities are), to 1e-7 J.
    """
    par = {"l": 0.16, "d_p": 5.0, "d_psi": 0.05}
    r = simulate(MODEL, par, init={"psi": 0.9}, t_end=1.0, options={"dt_out": 1e-4})
    assert {e["to"] for e in r.events} == {"sliding", "rolling"}
    v = r.parameters
    E = r.outputs["kinetic_energy"] + r.outputs["potential_energy"]
    u, p = MODEL.u_vector(), MODEL.p_vector(v)
    f = {m: MODEL.rhs_function(m) for m in ("rolling", "sliding")}
    psi, Om, pd = r.states["psi"], r.states["Omega"], r.states["p_dot"]
    Od = np.array([float(f[md]([r.states[k][i] for k in MODEL.state_names(md)], u, p)[1])
                   for i, md in enumerate(r.mode)])
    Fx, Fy = r.outputs["F_x"], r.outputs["F_y"]
    P_tow = v["v"] * ((v["m_c"] / 2 + v["m_w"]) * v["l"] * (Om ** 2 * np.cos(psi) + Od * np.sin(psi))
                      - Fx * np.cos(psi) + Fy * np.sin(psi))
    P = P_tow - v["d_psi"] * Om ** 2 - v["d_p"] * pd ** 2 + np.nan_to_num(r.outputs["friction_power"])
    dt = np.diff(r.t)
    W = np.concatenate([[0.0], np.cumsum(0.5 * (P[1:] + P[:-1]) * dt)])
    swing = np.ptp(E)
    assert swing > 1.0
    assert np.max(np.abs(E - E[0] - W)) < 2e-5 * swing
    assert np.max(np.abs(np.diff(E)[dt == 0])) < 1e-7
    # sliding dissipates: friction power is never positive
    fp = r.outputs["friction_power"]
    assert np.nanmax(fp) <= 1e-12 and np.nanmin(fp) < 0


def test_singular_surface_is_detected_not_crossed():
    """Rolling only (switching off), started far outside the unstable cycle: ψ swings towards ±π/2
    (Sec. 3: 'the trajectories run to some singular surfaces at ψ = ±π/2').  With singular_tol 0.05
    the run must stop where |cos ψ| = 0.05 (to the root tolerance; |d cos ψ/dt| <= 50/s here, so
    1e-9 in cos ψ), report it in status, and never sample beyond it."""
    r = simulate(MODEL, {"l": 0.14}, init={"psi": 1.3, "Omega": 5.0}, t_end=5.0,
                 options={"switching": False, "singular_tol": 0.05, "dt_out": 0.01})
    assert "singular surface" in r.status
    assert r.events[-1]["name"] == "cos_psi" and r.events[-1]["to"] is None
    assert abs(abs(math.cos(r.extra["final_state"]["psi"])) - 0.05) < 1e-9
    assert np.all(np.abs(np.cos(r.states["psi"])) >= 0.05 - 1e-9)
    assert r.t[-1] <= r.events[-1]["t"]


def test_start_in_sliding_without_slip_decides_by_condition_4():
    """A sliding start with v_P = 0 at rest (straight, ψ = 0, towing speed v: the rolling force needed
    is 0 <= μ_s N) must switch to rolling at t = 0; with a huge initial Ω (needed force > μ_s N) it
    must keep sliding and the slip must grow from 0 (condition 4 decides, Sec. 3)."""
    v = MODEL.resolve(L_ABOVE)
    still = {"psi": 0.0, "Omega": 0.0, "p": 0.0, "p_dot": 0.0, "phi_dot": v["v"] / v["R"]}
    r = simulate(MODEL, L_ABOVE, init=still, t_end=0.1, options={"mode": "sliding", "dt_out": 0.05})
    assert r.events[0]["from"] == "sliding" and r.events[0]["to"] == "rolling" and r.events[0]["t"] == 0.0
    fast = dict(still, Omega=40.0, p_dot=v["l"] * 40.0)  # v_Py = p_dot - l Omega = 0, v_Px = 0
    r2 = simulate(MODEL, L_ABOVE, init=fast, t_end=0.01, options={"mode": "sliding", "dt_out": 0.005})
    assert r2.mode[0] == "sliding" and r2.outputs["slip_speed"][-1] > 1e-3


def test_bad_names_and_values_raise_parameter_error():
    """Unknown states (per mode), options and bad t_end give ParameterError naming what is allowed."""
    with pytest.raises(ParameterError, match=r"states: psi, Omega, p"):
        simulate(MODEL, init={"p_dot": 0.1}, t_end=1.0)
    with pytest.raises(ParameterError, match="options:"):
        simulate(MODEL, t_end=1.0, options={"dt": 0.1})
    with pytest.raises(ParameterError, match="t_end"):
        simulate(MODEL, t_end=-1.0)
    with pytest.raises(ParameterError, match="mu_d"):
        simulate(MODEL, {"mu_s": 0.3, "mu_d": 0.5}, t_end=1.0)


def test_chattering_guard_rule():
    """The documented guard stops a run when ``chatter_count`` consecutive switches each follow the
    previous one within ``chatter_dt``.  The run from ψ0 = 0.9 has its first two switches 3.1 s
    apart (see the reference test), so chatter_count = 2 with chatter_dt = 10 s must stop it at the
    second switch, and chatter_dt = 1 s must not."""
    opts = {"dt_out": 0.1, "chatter_count": 2}
    r = simulate(MODEL, L_ABOVE, init={"psi": 0.9}, t_end=3.5, options=dict(opts, chatter_dt=10.0))
    assert "chattering" in r.status and len(r.events) == 2
    assert r.extra["final_time"] == pytest.approx(r.events[-1]["t"], abs=1e-3)
    r2 = simulate(MODEL, L_ABOVE, init={"psi": 0.9}, t_end=3.5, options=dict(opts, chatter_dt=1.0))
    assert r2.status == "ok" and len(r2.events) == 2

