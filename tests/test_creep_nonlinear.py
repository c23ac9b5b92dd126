r"""Model ``creep-tyre``: the nonlinear analysis (Hopf criticality, cycles, fold, simulation).

Expected numbers come from (i) the Hopf normal form (an independent method from the collocation
of the cycle); (ii) a first-order averaging (describing-function) formula derived here for the
damped case, where the q0|q0| term of the creep law (module doc) decides the criticality;
(iii) an event-restarted scipy integration as a second method for the generic simulator.

**Averaging formula** (derived here).  Near the Hopf point the state is x ≈ A Re(q e^{iωt}/q_ψ),
A the ψ amplitude.  The creep law gives G(q0) = l F_y + M_z ≈ K q0 − β q0|q0| with
β = (l + a + σ) k_F / q_m (module doc: F ≈ k_F q0 (1 − |q0|/q_m), M ≈ k_M q0 − (a+σ)(k_F/q_m) q0|q0|).
The first harmonic of q0|q0| for q0 = A_q cos θ is (8/3π) A_q² cos θ, so on the cycle the
stiffness is K_eff = K − (8/3π) β A_q, A_q = A |q_q0/q_ψ|, and the growth rate of the amplitude is
Re λ(l, K_eff) = Re λ(l) + Re(∂λ/∂K) (K_eff − K) + ½ Re(∂²λ/∂K²) (K_eff − K)² + O(A³), with
∂λ/∂K = −P_K/P_λ and ∂²λ/∂K² = −(P_λλ (∂λ/∂K)² + 2 P_λK ∂λ/∂K)/P_λ from the characteristic
polynomial P (module doc), which is linear in K: P_K = (l − a) λ + v, P_λK = l − a, P_KK = 0.  Without damping Re ∂λ/∂K = 0 on the boundary (it does not
depend on K): the O(A) term vanishes and the smooth normal form (cubic) decides.  With damping
Re ∂λ/∂K > 0 here, so the O(A) term b A, b = Re(∂λ/∂K)(8/3π) β |q_q0/q_ψ|, is stabilising and
dominates near onset: a *stable* cycle with A ≈ Re λ'(l_cr)(l − l_cr)/b (> 0: Re λ' < 0) on the
unstable side l < l_cr.  With the smooth cubic term e A², e = Re c1/(4|q_ψ|²) (> 0, subcritical) the
amplitude equation 0 = Re λ'(l − l_cr) − b A + (e + e₂) A², with the second-order stiffness term
e₂ = ½ Re(∂²λ/∂K²) ((8/3π) β |q_q0/q_ψ|)² (< 0 here), has a fold of cycles at A_f = b/(2(e + e₂)),
l_f = l_cr + b²/(4 (e + e₂) Re λ').  (Without e₂ the fold came out 11 % low against the
continuation: e₂ is of the same order as e and was the missing term.)  Neglected: the higher
orders in ΔK and in A (cross terms of the smooth quadratic terms with the non-smooth one).  As a
size estimate, solving Re λ(l, K_eff(A)) + e A² = 0 exactly in ΔK (the mode-shape change with the
frequency shift contributes only 0.02 % of it) moves the fold by about 2 % and lands 3–4 % from the
continuation.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shimmy_fmu.analysis import hopf_normal_form
from shimmy_fmu.analysis.orbits import continue_orbits, periodic_orbit
from shimmy_fmu.analysis.simulate import fast_function, simulate
from shimmy_fmu.equations import get_model

MODEL = get_model("creep-tyre")


def _averaging(over):
    """Hopf point plus the averaging coefficients b, e, e₂ of the module doc above."""
    h = hopf_normal_form(MODEL, "l", 0.19, over)
    vals = MODEL.resolve({**over, "l": h.value})
    a, s, c, N, mu, I, l, v, kap = (vals[k] for k in ("a", "sigma", "c", "N", "mu_d", "I_A", "l", "v", "kappa"))
    kF = 2 * c * (a + s) ** 2 / s
    kM = 2 * c * a / s * (s * (a + s) + a * a / 3)
    qm = mu * N / (2 * a * c)
    K = l * kF + kM
    Dp, Dq = 2 * kap * a * a * (l + a / 3), 2 * a * kap * l
    C = [I, I * v / s + Dp + Dq * (l - a), Dp * v / s + K * (l - a) + Dq * v, K * v]
    lam = 1j * h.omega
    P_lam = 3 * C[0] * lam**2 + 2 * C[1] * lam + C[2]
    dldK = -((l - a) * lam + v) / P_lam
    d2ldK2 = -((6 * C[0] * lam + 2 * C[1]) * dldK**2 + 2 * (l - a) * dldK) / P_lam
    q = np.asarray(h.extra["q"])
    gamma = 8 / (3 * math.pi) * (l + a + s) * kF / qm * abs(q[2] / q[0])   # -dK_eff/dA
    b = dldK.real * gamma
    e = h.c1.real / (4 * abs(q[0]) ** 2)
    e2 = 0.5 * d2ldK2.real * gamma**2
    return h, b, e, e2


def _rhs(over):
    f = fast_function(MODEL.rhs_function())
    p = MODEL.p_vector(MODEL.resolve(over)).tolist()
    return lambda t, x: f([float(z) for z in x], [], p)[0]


def test_undamped_cycle_amplitude_follows_normal_form():
    """κ = 0 (subcritical, paper Sec. 4): the unstable cycle computed by collocation at l = l_cr + ε
    has the ψ amplitude of the normal form, amplitude_coefficient·√ε, and the agreement improves as
    ε → 0.  The next term of the amplitude law comes from the q0|q0| part of the creep law and is
    O(A) relative (A ≈ 0.005 rad at ε = 1e-6): tolerance 1 % there; convergence checked at 1e-5."""
    h = hopf_normal_form(MODEL, "l", 0.2)
    errs = []
    for eps in (1e-5, 1e-6):
        br = continue_orbits(MODEL, "l", 0.2, 0.3, options={"max_points": 1, "intervals": 20, "start_step": eps})
        o = br.orbits[0]
        assert br.values[0] - h.value == pytest.approx(eps, rel=1e-6)
        assert not o.stable
        errs.append(abs(o.amplitude / (h.amplitude_coefficient * math.sqrt(eps)) - 1))
    assert errs[1] < 0.01 and errs[1] < errs[0]


def test_damped_onset_is_a_stable_cycle_with_linear_amplitude_law():
    """κ = 100 N s/m²: the generic normal form (smooth terms only) says subcritical, but the q0|q0|
    term dominates near onset (averaging formula above): cycles exist on the *unstable* side,
    with A ∝ (l_cr − l).  Collocation (tangent start) against the formula at A ≤ 0.005 rad,
    where the neglected e A² is < 5 % of b A: tolerance 6 %.  (Stability of these cycles follows from
    b > 0; their Floquet multipliers, 1 − b A T ≈ 1 − 1e-4, are within the collocation's error of the
    trivial multiplier on this non-smooth right-hand side, so they are not asserted.)"""
    over = {"kappa": 100.0}
    h, b, e, _ = _averaging(over)
    assert h.criticality == "subcritical"            # smooth normal form, kept as the generic tool reports it
    assert b > 0 and e > 0 and e * 0.005 < 0.05 * b
    br = continue_orbits(MODEL, "l", h.value, 0.3, over,
                         options={"start": "tangent", "start_step": 1e-4, "max_points": 10, "intervals": 30,
                                  "ds": 0.03, "ds_max": 0.05})
    checked = 0
    for lv, o in zip(br.values, br.orbits):
        if 5e-4 < o.amplitude < 0.005:
            pred = h.dlambda.real * (lv - h.value) / b
            assert lv < h.value
            assert o.amplitude == pytest.approx(pred, rel=0.06)
            checked += 1
    assert checked >= 2


def test_damped_fold_of_cycles_matches_amplitude_equation():
    """κ = 20 N s/m²: the small cycle of onset (stable, b > 0) folds into the cycle that continues
    to l > l_cr (the unstable branch of the undamped case).  The continuation's first fold is
    compared with the amplitude equation's fold A_f = b/(2(e + e₂)), l_f − l_cr = b²/(4(e + e₂) Re λ')
    (above; measured 1.1 % and 1.5 % off).  Both are ∝ 1/(e + e₂), so the neglected terms of the module
    doc (their size estimate lands 3–4 % from the continuation) enter both alike: tolerance 6 % on each."""
    over = {"kappa": 20.0}
    h, b, e, e2 = _averaging(over)
    assert e2 < 0 < e   # the second-order stiffness term lowers the cubic coefficient: the fold moves out
    A_f, dl_f = b / (2 * (e + e2)), b * b / (4 * (e + e2) * h.dlambda.real)
    br = continue_orbits(MODEL, "l", h.value, 0.3, over,
                         options={"start": "tangent", "start_step": 1e-5, "max_points": 16, "intervals": 30,
                                  "ds": 0.1, "ds_max": 0.3})
    assert br.folds, br.status
    f = br.folds[0]
    assert f["amplitude"] == pytest.approx(A_f, rel=0.06)
    assert f["value"] - h.value == pytest.approx(dl_f, rel=0.06)
    # the branch turns: amplitudes grow on both sides, l decreases before the fold, increases after
    before = [lv for lv, o in zip(br.values, br.orbits) if o.amplitude < 0.5 * f["amplitude"]]
    after = [lv for lv, o in zip(br.values, br.orbits) if o.amplitude > 2 * f["amplitude"]]
    assert before and after and max(before) < h.value and max(after) > h.value


def test_simulator_passes_the_saturation_kinks_accurately():
    """The generic simulator (one mode, the kinks of F_y at |q0| = q0_sl and q0 = 0 inside) against
    scipy's DOP853 restarted at every kink (events on |q0| − q0_sl and q0), over 0.3 s of the large
    stable cycle at κ = 500 N s/m², l = 0.16 m.  Both at rtol 1e-10: agreement 1e-6 of the amplitude."""
    over = {"kappa": 500.0, "l": 0.16}
    x0 = [0.3, 0.0, 0.0]
    r = simulate(MODEL, over, init=dict(zip(MODEL.states, x0)), t_end=0.3,
                 options={"rtol": 1e-10, "atol": 1e-13, "dt_out": 0.3})
    vals = MODEL.resolve(over)
    qsl = MODEL.aux_function()(np.zeros(3), [], MODEL.p_vector(vals))[MODEL.aux_names().index("q0_sl")]
    qsl = float(qsl)
    rhs = _rhs(over)
    ev1 = lambda t, x: abs(x[2]) - qsl  # noqa: E731
    ev2 = lambda t, x: x[2]             # noqa: E731
    ev1.terminal = ev2.terminal = True
    t, x, n_kinks = 0.0, np.array(x0), 0
    while t < 0.3:
        sol = solve_ivp(rhs, [t, 0.3], x, method="DOP853", rtol=1e-10, atol=1e-13, events=[ev1, ev2])
        t, x = sol.t[-1], sol.y[:, -1]
        if sol.status == 1:
            n_kinks += 1
            # step just past the kink so the event does not fire again at the restart point
            x = x + 1e-13 * np.asarray(rhs(t, x))
            t += 1e-13
    assert n_kinks > 10
    final = np.array([r.states[k][-1] for k in MODEL.states])
    scale = np.array([0.3, 0.3 * 170, 0.3 * 0.15 * 10])
    assert np.all(np.abs(final - x) < 1e-6 * scale), (final, x)


def test_large_stable_cycle_set_by_saturation():
    """κ = 500 N s/m², l = 0.16 m < l_cr: simulations from a small (0.02 rad) and a large (0.6 rad)
    initial angle settle on one cycle (it attracts: stable by simulation); collocation started from
    the simulated series gives an orbit of the same amplitude and period, which reaches full sliding
    (friction_use = 1: the amplitude is set by the saturation).  Two methods; tolerances: the two
    simulations 1e-4 (the cycle attracts slowly, the deviation shrinks ≈ 0.8 per period, measured:
    after 30 periods the transient is ~1e-5; samples every 1e-4 s, ~1300 per period, bias < 1e-5),
    collocation 1e-3 (60 intervals on a right-hand side with kinks converge at low order).  The
    collocation's Floquet multipliers are not used: with the kinks the trivial one is off 1 by ~10 %
    at 60 intervals (5 % at 150), so they cannot decide stability here."""
    over = {"kappa": 500.0, "l": 0.16}
    amps, runs = [], []
    for psi0 in (0.02, 0.6):
        r = simulate(MODEL, over, init={"psi": psi0}, t_end=5.0, options={"dt_out": 1e-4})
        assert r.status == "ok"
        tail = r.t > 4.0
        amps.append(np.max(np.abs(r.states["psi"][tail])))
        runs.append(r)
    assert amps[0] == pytest.approx(amps[1], rel=1e-4)
    r = runs[1]
    keep = r.t > 4.5
    series = {"t": r.t[keep], "states": {k: r.states[k][keep] for k in MODEL.states}}
    o = periodic_orbit(MODEL, over, series, options={"intervals": 60, "aux": ["friction_use"]})
    assert o.amplitude == pytest.approx(amps[0], rel=1e-3)
    assert o.aux_max["friction_use"] == pytest.approx(1.0, abs=1e-12)
    psi = r.states["psi"][keep]
    up = np.where((psi[:-1] < 0) & (psi[1:] >= 0))[0]
    T_sim = np.mean(np.diff(r.t[keep][up]))
    assert o.period == pytest.approx(T_sim, rel=1e-3)


def _poincare(over, x0, t_end):
    """Maxima of ψ (section Ω = 0 falling), or None when |ψ| reaches 1.5 rad (the caster turns
    across: outside the model's range)."""
    rhs = _rhs(over)
    esc = lambda t, x: abs(x[0]) - 1.5   # noqa: E731
    esc.terminal = True
    sec = lambda t, x: x[1]              # noqa: E731
    sec.direction = -1
    sol = solve_ivp(rhs, [0, t_end], x0, method="DOP853", rtol=1e-8, atol=1e-11, events=[esc, sec])
    if sol.t_events[0].size:
        return None
    return sol.y_events[1][:, 0]


@pytest.mark.parametrize("over, t_end, psi0s", [({"l": 0.25}, 1.5, (0.05, 0.7)), ({"l": 0.21}, 3.0, (0.7,)),
                                               ({"kappa": 500.0, "l": 0.16}, 2.5, (0.05, 0.7))])
def test_no_chaos_outside_the_unstable_cycle(over, t_end, psi0s):
    """Paper, Sec. 4: unlike the rigid wheel, no chaotic attractor and no transient chaos.  From 8
    initial states (4 for l = 0.21, near the unstable cycle, where runs are slow; ψ0 up to 0.7 rad,
    Ω0 = ±30 rad/s, q0 = ±0.01 m) every run either escapes (crosses the unstable cycle outwards:
    the caster turns across, |ψ| = 1.5 rad) or its Poincaré sequence (ψ maxima) is monotone from
    the first maximum on (no irregular transient) until it reaches the integration noise (1e-6
    relative: event location at rtol 1e-8), and it ends at the origin (κ = 0, l > l_cr) or on the
    stable cycle (κ = 500 N s/m², l < l_cr; differences contracting).  A chaotic or transiently
    chaotic sequence fails the monotonicity."""
    outcomes = {"escape": 0, "origin": 0, "cycle": 0}
    for psi0 in psi0s:
        for om0 in (-30.0, 30.0):
            for q00 in (-0.01, 0.01):
                pk = _poincare(over, [psi0, om0, q00], t_end)
                if pk is None:
                    outcomes["escape"] += 1
                    continue
                dif = np.diff(pk)
                live = np.abs(dif) > 1e-6 * np.abs(pk[1:])
                n_live = int(np.argmin(live)) if not live.all() else len(dif)
                assert np.all(live[n_live:] == False) or n_live == len(dif), pk  # noqa: E712
                head = dif[:n_live]
                assert np.all(head < 0) or np.all(head > 0), pk
                if head[-1] < 0 and pk[-1] < 0.1 * pk.max():  # shrinking towards straight running
                    outcomes["origin"] += 1
                else:
                    assert np.all(np.abs(head[1:] / head[:-1]) < 1), pk
                    outcomes["cycle"] += 1
    assert sum(outcomes.values()) == 4 * len(psi0s)
    if "kappa" in over:
        assert outcomes == {"escape": 0, "origin": 0, "cycle": 8}
    else:
        assert outcomes["origin"] > 0 and outcomes["cycle"] == 0
