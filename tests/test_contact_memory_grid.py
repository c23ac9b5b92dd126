r"""The delay-tyre contact memory over a grid of macro steps × speeds × resolutions (issue 10, sec. 6).

The tyre engine (:class:`shimmy_fmu.runtime.fmu_delay.DelayTyreEngine`, what the ``delay-tyre``
tyre FMU runs) is driven as fmpy drives it: at every communication point the wheel-carrier
kinematics (vx, y, vy, yaw, yaw_rate) are set, then one step of h.  Never an exception, and the
force integral F = ∫q dx and moment M = ∫x q dx stay within a derived bound of the **exact contact
line**, computed here independently of the memory's code from the closed-form motion:

Exact contact line (σ = 0).  Every tip stays where the laying edge put it (Stépán 1998, Sec. 5);
while the wheel rolls forwards the laying edge is the leading edge L(t) = C(t) + a e_x(ψ(t)),
while it rolls backwards (forward speed u = Ċ·e_x < 0) the rear edge C − a e_x.  So, once the
wheel has rolled more than a contact length in one direction, the contact line at time t is the
parametric curve t' ↦ (x, q)(t') = ((P(t') − C(t))·e_x(ψ(t)), (P(t') − C(t))·e_y(ψ(t))) of the laying
edge's path P, for the t' where |x| <= a.  The reference samples this curve at 20 000 points
(chord error (k·2a/20000)²/12, below 1e-9 relative for these motions) and integrates the
polyline; it shares no code with the memory.

Error bound used as tolerance (relative to the largest |F| of the run, two terms derived for the
memory's discretisation, times a safety factor 3):

* chord error of the polyline of spacing Δs = 2a/n through exact tips: (k Δs)²/12 with k the
  wave number of the deformation along the contact line (k = ω/v for a yaw oscillation of
  angular frequency ω rolled at speed v; k = 1/R_eff for a curved path);
* the engine holds the inputs over a macro step (constant velocities): for a yaw oscillation the
  laid path deviates from the true one by the linear-interpolation error (ωh)²/8 of the yaw.

Also: standstill turning about a king pin ahead of the wheel (closed form q = (l − x) tan ψ,
∫q dx = 2al tan ψ: exact to rounding), crabbing at constant ground velocity with a constant yaw
rate through several full turns (rolling backwards half of the time, yaw input wrapped to
(−π, π]), and the FMU itself over fmpy (the issue's failing case for n = 64 … 1024).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shimmy_fmu.runtime.fmu_delay import DelayTyreEngine

A = 0.05
C_TREAD = 2.0e5


def _engine(n):
    spec = {"p_names": ["a", "c"], "p_default": [A, C_TREAD], "default_mode": "sticking",
            "extra": {"n_default": 128}}
    return DelayTyreEngine(spec, {})


def _run(motion, h, T, n, samples):
    """Drive the tyre engine like an FMU host; return (t, F, M) at the sample times (multiples of h)."""
    eng = _engine(n)
    eng.configure({"n_points": n}, {}, motion(0.0), {}, 0.0, None, 1e-8, 1e-10)
    out = []
    k_s = {int(round(ts / h)) for ts in samples}
    steps = int(round(T / h))
    for k in range(steps + 1):
        t = k * h
        u = motion(t)
        if k in k_s:   # as an FMU's outputs after the inputs were set (taken by the engine at doStep)
            F, M = eng.mem.integrals(eng.pose[0], float(u[1]), float(u[3]))
            out.append((t, F, M))
        if k:
            eng.set_inputs(u, {})
        if k < steps:
            eng.advance(t + h)
    return np.array(out), eng


def _exact(C_of, psi_of, edge_sign_of, t, t_back, m=20000):
    """∫q dx, ∫x q dx of the exact contact line at time t (see the module docstring).

    C_of(t) -> (X, Y), psi_of(t): closed-form motion; edge_sign_of(t) = +1 (leading edge lays) or −1;
    t_back: how far back the laying edge's path is sampled (must reach beyond the far edge)."""
    tp = np.linspace(t - t_back, t, m)
    X, Y = C_of(tp)
    ps = psi_of(tp)
    sgn = edge_sign_of(t)
    Px, Py = X + sgn * A * np.cos(ps), Y + sgn * A * np.sin(ps)
    Xc, Yc = C_of(np.array([t]))
    c, s = math.cos(psi_of(np.array([t]))[0]), math.sin(psi_of(np.array([t]))[0])
    dx, dy = Px - Xc[0], Py - Yc[0]
    x, q = dx * c + dy * s, -dx * s + dy * c
    if sgn < 0:
        x, q = x[::-1], q[::-1]
    # the tips in contact: from the last crossing of the far edge to the laying edge
    far = np.flatnonzero(x <= -A) if sgn > 0 else np.flatnonzero(x >= A)
    if sgn > 0:
        i0 = far[-1]
        f = (-A - x[i0]) / (x[i0 + 1] - x[i0])
        xs = np.concatenate([[-A], x[i0 + 1:]])
        qs = np.concatenate([[q[i0] + f * (q[i0 + 1] - q[i0])], q[i0 + 1:]])
    else:
        i1 = far[0]
        f = (A - x[i1 - 1]) / (x[i1] - x[i1 - 1])
        xs = np.concatenate([x[:i1], [A]])
        qs = np.concatenate([q[:i1], [q[i1 - 1] + f * (q[i1] - q[i1 - 1])]])
    d = np.diff(xs)
    F = np.sum(d * (qs[:-1] + qs[1:]) / 2)
    # ∫ x q dx of each linear piece, exact: d/6 (2 x0 q0 + x0 q1 + x1 q0 + 2 x1 q1)
    M = np.sum(d * (2 * xs[:-1] * qs[:-1] + xs[:-1] * qs[1:] + xs[1:] * qs[:-1] + 2 * xs[1:] * qs[1:]) / 6)
    return F, M


# -- the issue's motion: yaw oscillation while rolling straight ------------------------------------
PSI0, OMEGA = 1e-3, 30.0


def _yaw_motion(v):
    def motion(t):
        return np.array([v, 0.0, 0.0, PSI0 * math.sin(OMEGA * t), PSI0 * OMEGA * math.cos(OMEGA * t)])
    return motion


GRID_H = [1e-5, 1e-4, 1e-3, 1e-2]
GRID_V = [0.641, 5.0]
GRID_N = [16, 128, 1024]


@pytest.mark.parametrize("h", GRID_H)
@pytest.mark.parametrize("v", GRID_V)
def test_yaw_oscillation_grid_matches_exact_contact_line(h, v):
    """Issue 10 sec. 6: macro steps 1e-5 … 1e-2 s × speeds × n_points = 16, 128, 1024, long runs
    (20 000 steps, at most 4 s: 25 … 400 contact lengths rolled): never an exception, and F, M
    within the derived bound (module docstring) of the exact contact line."""
    T = max(min(4.0, 20000 * h) if v < 1 else min(1.0, 20000 * h), 5 * A / v)   # beyond the start history
    samples = [T * f for f in (0.25, 0.5, 0.75, 1.0)]
    samples = [round(s / h) * h for s in samples if s > 3 * A / v]
    # every n at the coarse steps; at the fine ones (10 000 - 40 000 steps) the extremes only, to
    # keep the suite fast (the code path does not depend on n)
    for n in {1e-5: (128,), 1e-4: (16, 1024)}.get(h, GRID_N):
        got, eng = _run(_yaw_motion(v), h, T, n, samples)
        ref = np.array([_exact(lambda t: (v * t, 0 * t), lambda t: PSI0 * np.sin(OMEGA * t), lambda t: 1, ts,
                               3 * A / v) for ts in got[:, 0]])
        scaleF = np.max(np.abs(ref[:, 0]))
        scaleM = np.max(np.abs(ref[:, 1]))
        ds = 2 * A / n
        bound = 3 * ((OMEGA * ds / v) ** 2 / 12 + (OMEGA * h) ** 2 / 8) + 1e-9
        errF = np.max(np.abs(got[:, 1] - ref[:, 0])) / scaleF
        errM = np.max(np.abs(got[:, 2] - ref[:, 1])) / scaleM
        assert errF < bound and errM < bound, (n, errF, errM, bound)
        assert eng.mem.n_thinned == 0 and eng.mem.n_points <= eng.mem.capacity


def test_standstill_turn_about_king_pin_is_exact():
    """v = 0: the caster turns about its king pin A at l = 0.15 m ahead of the wheel centre, ψ =
    0.02 sin(30 t), over many macro step sizes.  The tips laid by the straight history stay on the
    ground line η = 0, so q = (l − x) tan ψ (closed form, see test_contact_memory.py's standstill
    test), ∫q dx = 2al tan ψ, ∫x q dx = −(2a³/3) tan ψ: exact up to rounding and the O(h) drift of the
    engine's internally integrated forward position (≤ h·max|vx| = h·l ψ0² ω, which changes q by
    tan ψ times it): tolerance 1e-9 + 2e-2·h relative."""
    l, p0 = 0.15, 0.02

    def motion(t):
        psi, Om = p0 * math.sin(OMEGA * t), p0 * OMEGA * math.cos(OMEGA * t)
        return np.array([l * Om * math.sin(psi), -l * math.sin(psi), -l * Om * math.cos(psi), psi, Om])

    for h in GRID_H:
        T = min(2.0, 5000 * h)
        samples = [round(T * f / h) * h for f in (0.3, 0.6, 1.0)]
        for n in (16, 128):
            got, eng = _run(motion, h, T, n, samples)
            for t, F, M in got:
                tp = math.tan(p0 * math.sin(OMEGA * t))
                scale = 2 * A * l * p0
                assert abs(F - 2 * A * l * tp) < (1e-9 + 2e-2 * h) * scale, (h, n, t, F, 2 * A * l * tp)
                assert abs(M + 2 * A ** 3 / 3 * tp) < (1e-9 + 2e-2 * h) * scale * A, (h, n, t)
            assert eng.mem.n_thinned == 0


@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
def test_crabbing_through_full_turns_and_backward_rolling(h):
    """Constant ground velocity (V, 0) = (1, 0) m/s with the heading turning at r = 2 rad/s for
    three full turns (the yaw input wrapped to (−π, π], so it jumps by 2π): the wheel rolls
    forwards while cos ψ > 0 and backwards while cos ψ < 0 (the rear edge lays the tread).  At
    times when it has rolled more than 3a in one direction the contact line is the laying edge's
    closed-form path (module docstring).  Bound: chord error (Δs/R)²/12 with the path's radius of
    curvature relative to the wheel (R ≥ V/r = 0.5 m, so kΔs ≤ 2Δs) — tiny — plus the
    discontinuity of q where tread laid after a reversal meets the older tread, absent once 3a
    have been rolled; tolerance 3·(2Δs)²/12 + 1e-6 relative to the largest |F| (1e-6: the
    reversal's chord of the half-spacing slid backwards before the memory turns round, whose
    tips have left contact by then, leaves only rounding)."""
    V, r = 1.0, 2.0

    def motion(t):
        psi = 0.3 + r * t
        return np.array([V, 0.0, 0.0, math.remainder(psi, 2 * math.pi), r])

    T = (3 if h >= 1e-3 else 1.2) * 2 * math.pi / r   # 1.2 turns at 1e-4 (38 000 steps): a fast suite
    # sample where |cos ψ| > 0.95: more than 3a rolled since the last reversal; after 1 s (the
    # straight start history has left the contact line)
    ts = np.arange(0.0, T, h)
    psi = 0.3 + r * ts
    ok = (np.abs(np.cos(psi)) > 0.95) & (ts > 1.0)
    samples = list(ts[ok][:: max(1, int(0.2 / h))])
    n = 64
    got, eng = _run(motion, h, T, n, samples)
    ref = []
    for t in got[:, 0]:
        sgn = 1 if math.cos(0.3 + r * t) > 0 else -1
        ref.append(_exact(lambda tt: (V * tt, 0 * tt), lambda tt: 0.3 + r * tt, lambda tt: sgn, t, 0.6))
    ref = np.array(ref)
    scale = np.max(np.abs(ref[:, 0]))
    err = np.max(np.abs(got[:, 1] - ref[:, 0])) / scale
    ds = 2 * A / n
    assert err < 3 * (2 * ds) ** 2 / 12 + 1e-6, err
    assert eng.mem.n_reversals >= (5 if h >= 1e-3 else 2), eng.mem.n_reversals
    assert eng.mem.n_points <= eng.mem.capacity


def test_oscillating_standstill_with_sign_changes_stays_bounded():
    """Stop-and-go back and forth at every step (vx = ±1e-4 m/s alternating, yaw jittering): the
    pathological motion for the stop/resume points.  Never an exception; the window stays within
    the arrays and the force stays finite and bounded by its largest possible value
    c·2a·max|q| with |q| <= 2a (+ the lateral travel)."""
    eng = _engine(32)
    eng.configure({"n_points": 32}, {}, np.zeros(5), {}, 0.0, None, 1e-8, 1e-10)
    rng = np.random.default_rng(1)
    h = 1e-3
    for k in range(20000):
        u = np.array([1e-4 * (-1) ** k, 1e-5 * rng.standard_normal(), 0.0, 0.3 * rng.standard_normal(), 0.0])
        eng.set_inputs(u, {})
        eng.advance((k + 1) * h)
        F, M = eng.mem.integrals(eng.pose[0], u[1], u[3])
        assert math.isfinite(F) and abs(F) < 2 * A * 4 * A
    assert eng.mem.n_points <= eng.mem.capacity


def test_fmu_issue_case_runs_for_every_resolution(tmp_path):
    """The issue's failing case through fmpy (the FMU built from this code, loaded in this process):
    h = 1e-4 s, vx = 0.641 m/s, yaw = 1e-3 sin(30 t) (yaw_rate consistent), for n_points = 64, 128,
    1024 it failed at t = 0.058, 0.21, 12 s; now 0.5 s (5000 steps, 2.4x the 128 failure time) pass
    and Fy agrees with the in-process engine to rounding (the same code), and with the exact
    contact line within the bound of the grid test.  Also a getFMUstate/setFMUstate round trip in
    the middle re-steps to rounding."""
    import sys
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from fmu_common import Loop
    from shimmy_fmu.fmu_build import build_fmu

    r = build_fmu("delay-tyre", {}, kind="tyre", out_dir=tmp_path)
    h, v, T = 1e-4, 0.641, 0.5
    motion = _yaw_motion(v)
    for n in (64, 1024):
        L = Loop(r.fmu, name=f"n{n}")
        L.s.setInteger([L.vr["n_points"]], [n])
        u = motion(0.0)
        L.init(vx=u[0], yaw=u[3], yaw_rate=u[4])
        state = None
        for k in range(int(round(T / h))):
            u = motion(k * h)
            if k == 2000:
                # state saved after a step, before the next inputs are set (see the note on
                # pending inputs in the v10 report)
                state = L.s.getFMUstate()
                L.set(vx=u[0], yaw=u[3], yaw_rate=u[4])
                L.step(h)
                first = L.get("Fy", "Mz")
                L.s.setFMUstate(state)
                L.t = k * h
            L.set(vx=u[0], yaw=u[3], yaw_rate=u[4])
            L.step(h)
            if k == 2000:
                # in-process the engine re-steps bit for bit (test_contact_memory.py); through the
                # FMU's state handling (fmu_slave, not this code) 3e-13 relative was measured
                assert L.get("Fy", "Mz") == pytest.approx(first, rel=1e-11, abs=1e-15)
        u = motion(T)
        L.set(vx=u[0], yaw=u[3], yaw_rate=u[4])
        Fy, Mz = L.get("Fy", "Mz")
        L.s.freeFMUstate(state)
        L.close()
        got, _ = _run(motion, h, T, n, [T])
        assert Fy == pytest.approx(C_TREAD * got[0, 1], rel=1e-12, abs=1e-12)
        ref = _exact(lambda t: (v * t, 0 * t), lambda t: PSI0 * np.sin(OMEGA * t), lambda t: 1, T, 3 * A / v)
        ds = 2 * A / n
        scale = 2 * A * A * PSI0 * C_TREAD   # |F| of a tyre at the angle PSI0 (order of the largest |Fy|)
        assert abs(Fy - C_TREAD * ref[0]) < 3 * ((OMEGA * ds / v) ** 2 / 12 + (OMEGA * h) ** 2 / 8) * scale + 1e-9


@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
def test_host_giving_yaw_without_its_rate_stays_bounded_and_first_order(h):
    """The issue's host that sets yaw = 1e-3 sin(30 t) but leaves yaw_rate at 0: the FMU holds the
    yaw over each step and follows the new yaw at the next communication point with a turn on the
    spot (the stop/resume corners of the memory).  The memory stays within its arrays without
    thinning, and the forces converge to the exact contact line of the smooth motion at first
    order: the held yaw lags by up to ωh ψ0, so the laid path is off by up to ωh of the
    deformation: tolerance 3·((ωΔs/v)²/12 + ωh) relative."""
    v = 0.641

    def motion(t):
        return np.array([v, 0.0, 0.0, PSI0 * math.sin(OMEGA * t), 0.0])

    T = max(min(4.0, 20000 * h), 5 * A / v)
    samples = [round(T * f / h) * h for f in (0.5, 1.0)]
    for n in (16, 128):
        got, eng = _run(motion, h, T, n, samples)
        ref = np.array([_exact(lambda t: (v * t, 0 * t), lambda t: PSI0 * np.sin(OMEGA * t), lambda t: 1, ts,
                               3 * A / v) for ts in got[:, 0]])
        err = np.max(np.abs(got[:, 1] - ref[:, 0])) / np.max(np.abs(ref[:, 0]))
        ds = 2 * A / n
        assert err < 3 * ((OMEGA * ds / v) ** 2 / 12 + OMEGA * h), (n, err)
        assert eng.mem.n_thinned == 0 and eng.mem.n_points < eng.mem.capacity


def test_caster_turned_round_cosimulation_matches_the_monolithic_caster():
    """The issue's second failure: the delay-tyre tyre FMU on the caster vehicle once the caster has
    turned round.  From ψ0 = 3 rad (the wheel rolls backwards: the memory turns round) the caster
    swings back through π/2 to straight running (v = 0.3 m/s, L = 3).  Two methods: the
    co-simulation (tyre FMU + caster FMU, Gauss–Seidel at 1 ms) and the monolithic in-process
    TowedCaster (RK4 at 0.1 ms, the same memory: Ω' = M_contact/I_A, the delay-tyre declaration with
    d = 0).  Gauss–Seidel with feedthrough is first order in the step (issue 10: +2.3 %/ms on the
    onset); measured 0.009 rad at 1 ms over the swing of 3 rad: tolerance 0.025 rad."""
    from shimmy_fmu.harness import load_scenario, run_scenario
    from shimmy_fmu.runtime.contact_memory import TowedCaster

    a, l, c, I, v, T = 0.05, 0.15, 2e5, 0.5, 0.3, 2.0
    data = {"connections": [[f"car.{k}", f"tyre.{k}"] for k in ("vx", "y", "vy", "yaw", "yaw_rate")]
            + [["tyre.Fy", "car.Fy"], ["tyre.Mz", "car.Mz"]],
            "record": ["car.psi", "tyre.Fy"],
            "experiment": {"t_end": T, "step": 1e-3, "algorithm": "gauss-seidel"},
            "fmus": {"car": {"model": "caster-vehicle", "kind": "generic", "params": {"I_A": I},
                             "start": {"l": l, "v": v, "psi_0": 3.0}},
                     "tyre": {"model": "delay-tyre", "kind": "tyre", "params": {"a": a, "c": c}}}}
    r = run_scenario(load_scenario(data))
    assert r.status == "ok", r.message
    sim = TowedCaster(a, l, c, lambda psi, Om, M, vv: M / I, psi=3.0, history="undeformed")
    ref = [3.0]
    for k in range(int(round(T / 1e-4))):
        sim.step(1e-4, v)
        if (k + 1) % 10 == 0:
            ref.append(sim.y[0])
    ref = np.array(ref)
    assert len(ref) == len(r.time)
    assert np.max(np.abs(r["car.psi"] - ref)) < 0.025
    assert ref[-1] < 1.3 and sim.memory.n_reversals >= 1       # it did swing back through pi/2
    assert np.all(np.isfinite(r["tyre.Fy"]))
