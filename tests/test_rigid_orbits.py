"""The branch of unstable cycles of the rigid wheel (Stépán 1998, Sec. 3, Eq. 3, Figure 2).

Expected values come from the paper's Eq. (3) (l_cr = R √(3 m_w/(2 m_c))), the Routh–Hurwitz
boundary derived in the model's docstring (for the damped case), the lead's independent Hopf
normal form (shimmy_fmu.analysis.ode.hopf_normal_form, Kuznetsov's formula), and single shooting
(shimmy_fmu.analysis.shooting, scipy DOP853), never from the collocation code itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from shimmy_fmu.analysis.ode import hopf_normal_form
from shimmy_fmu.analysis.orbits import continue_orbits, periodic_orbit
from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
from shimmy_fmu.equations import get_model

DAMPED = {"d_p": 5.0, "d_psi": 0.02}


def routh_l_cr(m_c=2.0, m_w=3.0, R=0.1, s=2000.0, v=1.0, d_p=0.0, d_psi=0.0) -> float:
    """Root in l of c₂ (s l² + d_p l v) − J s l v (model docstring: the characteristic polynomial
    J λ³ + c₂ λ² + (s l² + d_p l v) λ + s l v, J = m_c l²/3 + m_w R²/4,
    c₂ = m_c l v/2 + d_p l² + d_psi)."""
    def g(l):
        J = m_c * l * l / 3 + m_w * R * R / 4
        return (m_c * l * v / 2 + d_p * l * l + d_psi) * (s * l * l + d_p * l * v) - J * s * l * v
    return brentq(g, 0.01, 0.5)


def _onset_check(branch, hopf, l_cr_expected):
    """Near-onset orbits against the normal form: amplitude_coefficient·√(l − l_cr)."""
    assert branch.hopf["value"] == pytest.approx(l_cr_expected, rel=1e-9)
    assert hopf.value == pytest.approx(l_cr_expected, rel=1e-9)
    near = [(l, o) for l, o in zip(branch.values, branch.orbits) if 0 < l - hopf.value < 2e-4]
    assert len(near) >= 3
    for l, o in near:
        predicted = hopf.amplitude_coefficient * math.sqrt(l - hopf.value)
        assert o.amplitude == pytest.approx(predicted, rel=1e-2)
        assert not o.stable                       # subcritical: the cycle is a saddle
        assert abs(o.trivial_multiplier - 1) < 1e-8
    # the relative deviation must shrink towards onset (O(l − l_cr) corrections)
    dev = [abs(o.amplitude / (hopf.amplitude_coefficient * math.sqrt(l - hopf.value)) - 1) for l, o in near]
    assert dev[0] < dev[-1]


def test_undamped_branch_onset_against_normal_form_and_friction_limit():
    """Undamped wheel (defaults m_c = 2, m_w = 3, R = 0.1): the Hopf point is l_cr = R√(3m_w/(2m_c))
    = 0.15 (Eq. 3, to 1e-9: Newton on the exact Jacobian); it is subcritical (Sec. 3: an unstable
    cycle for l > l_cr), and the first orbits of the branch (l − l_cr < 2e-4, amplitude ≈ 0.025 rad)
    agree with the normal-form amplitude within 1 % (the issue's tolerance; the leading correction
    is O(l − l_cr) relative).  The branch grows in amplitude as l increases; the needed contact
    force reaches μ_s N (friction_use = 1, condition 4) at an amplitude between the small-amplitude
    orbits (friction_use ∝ amplitude) and the end of the branch, which is what we report."""
    m = get_model("rigid-wheel")
    h = hopf_normal_form(m, "l", 0.15)
    br = continue_orbits(m, "l", 0.15, 0.2, options={"ds": 0.01, "ds_max": 2.0, "intervals": 40,
                                                     "aux": ["friction_use"], "aux_limits": {"friction_use": 1.0}})
    _onset_check(br, h, 0.1 * math.sqrt(3 * 3.0 / (2 * 2.0)))
    amps = br.amplitudes()
    assert np.all(np.diff(amps) > 0) and np.all(np.diff(br.values) > 0)
    lim = br.aux_limits[0]
    assert lim["reached"] and amps[0] < lim["amplitude"] < amps[-1]
    # friction_use is linear in the amplitude for small cycles: F ∝ ψ (linearised forces)
    f0 = br.orbits[0].aux_max["friction_use"] / amps[0]
    f1 = br.orbits[1].aux_max["friction_use"] / amps[1]
    assert f1 == pytest.approx(f0, rel=2e-2)


def test_damped_branch_onset_against_normal_form():
    """With damping d_p = 5 N s/m, d_psi = 0.02 N m s/rad the Hopf point moves to the root of the
    Routh–Hurwitz condition (model docstring), l_cr ≈ 0.08483; the cycle is still subcritical and
    the first orbits agree with the normal form within 1 %."""
    m = get_model("rigid-wheel")
    lc = routh_l_cr(d_p=DAMPED["d_p"], d_psi=DAMPED["d_psi"])
    h = hopf_normal_form(m, "l", lc * 1.01, DAMPED)
    br = continue_orbits(m, "l", lc * 1.01, 0.09, DAMPED, options={"ds": 0.01, "ds_max": 2.0, "intervals": 40})
    _onset_check(br, h, lc)


def test_cycle_against_shooting():
    """A mid-amplitude unstable cycle (l = 0.16, undamped, ψ amplitude ≈ 0.17 rad) by collocation
    and by single shooting (Newton on the DOP853 flow map at rtol 1e-12, an independent method):
    period to 1e-9 relative, amplitude to 1e-6 (shooting samples 400 points per period, so its
    max |ψ| is itself only accurate to ~1e-5 relative: compared with rel 1e-4), the unstable Floquet
    multiplier to 1e-7, and the maximum friction use over the orbit (model aux, evaluated on the
    shooting samples) to 1e-4."""
    m = get_model("rigid-wheel")
    br = continue_orbits(m, "l", 0.15, 0.16, options={"ds": 0.01, "ds_max": 2.0})
    orb = periodic_orbit(m, {"l": 0.16}, br.orbits[-1], options={"intervals": 60, "aux": ["friction_use"]})
    t, x = orb.sample()
    sh = periodic_orbit_by_shooting(m, {"l": 0.16}, x[:, 0], orb.period, options={"rtol": 1e-12, "n_samples": 4000})
    assert orb.period == pytest.approx(sh.T, rel=1e-9)
    assert orb.amplitude == pytest.approx(sh.amplitude("psi"), rel=1e-4)
    mu_co = max(orb.multipliers, key=abs)
    mu_sh = max(sh.multipliers, key=abs)
    assert mu_co.real > 1 and mu_co.real == pytest.approx(mu_sh.real, rel=1e-7)
    aux = m.aux_function()
    i = m.aux_names().index("friction_use")
    vals = m.resolve({"l": 0.16})
    fu = np.array(aux.map(sh.x.shape[1])(sh.x, m.u_vector(), m.p_vector(vals)))[i]
    assert orb.aux_max["friction_use"] == pytest.approx(float(np.max(fu)), rel=1e-4)


def test_damped_fold_of_cycles_against_shooting():
    """With damping the unstable branch turns at a fold of cycles (l_f ≈ 0.1735, ψ amplitude ≈ 1.32)
    into a branch of stable large cycles (the κ > 0 diagram of Figure 2).  Independent check of the
    fold: at l = l_f − 0.003 single shooting (DOP853, rtol 1e-10), started from the two collocation
    orbits, converges to two distinct cycles, the inner one unstable (a real multiplier > 1) and
    the outer one stable (all nontrivial multipliers inside the unit circle): two cycles of
    opposite stability merging is what a fold of cycles is.  Collocation and shooting agree on the
    periods to 1e-6 relative (40 adaptive intervals at amplitude 1.3 resolve the period to ~1e-7)
    and on the nontrivial multipliers to 1e-3 (|trivial multiplier − 1| ≈ 5e-5 there)."""
    m = get_model("rigid-wheel")
    br = continue_orbits(m, "l", 0.0848, 0.5, DAMPED, options={"ds": 0.01, "ds_max": 2.0, "max_amplitude": 1.45})
    assert len(br.folds) == 1 and br.folds[0]["located"]
    lf = br.folds[0]["value"]
    assert 1.2 < br.folds[0]["amplitude"] < 1.45  # regression value (this code, 2026-12-13); the shooting check below is the independent one
    vals = np.array(br.values)
    kf = int(np.argmax(vals))
    assert vals[kf] <= lf + 1e-9
    lt = lf - 0.003
    inner = int(np.argmin(np.abs(vals[:kf] - lt)))
    outer = kf + int(np.argmin(np.abs(vals[kf:] - lt)))
    found = []
    for k in (inner, outer):
        o = periodic_orbit(m, {**DAMPED, "l": lt}, br.orbits[k])
        t, x = o.sample()
        sh = periodic_orbit_by_shooting(m, {**DAMPED, "l": lt}, x[:, 0], o.period, options={"rtol": 1e-10})
        assert o.period == pytest.approx(sh.T, rel=1e-6)
        nontriv_sh = sorted(np.delete(sh.multipliers, int(np.argmin(np.abs(sh.multipliers - 1)))), key=abs)
        nontriv_co = sorted(np.delete(o.multipliers, int(np.argmin(np.abs(o.multipliers - 1)))), key=abs)
        assert abs(nontriv_co[-1]) == pytest.approx(abs(nontriv_sh[-1]), rel=1e-3)
        found.append((o.amplitude, sh.T, abs(nontriv_sh[-1]) < 1, o.stable))
    (a_in, T_in, st_in_sh, st_in), (a_out, T_out, st_out_sh, st_out) = found
    assert a_in < br.folds[0]["amplitude"] < a_out and abs(T_in - T_out) > 1e-3
    assert (st_in_sh, st_out_sh) == (False, True) and (st_in, st_out) == (False, True)


def test_undamped_branch_saturates_far_from_singular_surface():
    """Where the undamped branch goes: followed to l = 4 (27 l_cr) its ψ amplitude grows
    monotonically but saturates near 0.528 rad, far from the singular surfaces ψ = ±π/2, and the
    far orbit is confirmed by single shooting (DOP853, rtol 1e-11; period to 1e-9 relative,
    amplitude to 1e-4 as shooting samples only 400 points per period)."""
    m = get_model("rigid-wheel")
    br = continue_orbits(m, "l", 0.15, 4.0, options={"ds": 0.01, "ds_max": 2.0})
    assert br.status.startswith("ok") and br.values[-1] > 4.0
    amps = br.amplitudes()
    assert np.all(np.diff(amps) > 0)
    assert 0.52 < amps[-1] < 0.54 and amps[-1] - amps[-5] < 0.01  # 0.528: regression value (this code); shooting at l = 4 checks it independently
    o = br.orbits[-1]
    t, x = o.sample()
    sh = periodic_orbit_by_shooting(m, {"l": br.values[-1]}, x[:, 0], o.period, options={"rtol": 1e-11})
    assert o.period == pytest.approx(sh.T, rel=1e-9)
    assert o.amplitude == pytest.approx(sh.amplitude("psi"), rel=1e-4)
    assert all(not o.stable for o in br.orbits)
