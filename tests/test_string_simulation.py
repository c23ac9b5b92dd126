"""Time domain of the stretched-string tyre (issue 20, item 2): the exact contact-memory simulation
(:mod:`shimmy_fmu.analysis.dde.string_simulate`) against the certified linear roots and against the
delay tyre's independent exact-memory simulation (shimmy_fmu.runtime.contact_memory) at small σ."""

from __future__ import annotations

import numpy as np
import pytest

from shimmy_fmu.analysis import linear_stability
from shimmy_fmu.analysis.dde.simulate import simulate
from shimmy_fmu.analysis.dde.string_simulate import growth_rate, simulate_string
from shimmy_fmu.errors import ParameterError

P = {"a": 0.1, "sigma": 0.1, "l": 0.3, "c": 1e5, "I_A": 1.0}


@pytest.mark.parametrize("v, t_from, t_end", [(3.0, 1.0, 2.0), (10.0, 0.3, 0.8)])
def test_growth_rate_equals_the_rightmost_root(v, t_from, t_end):
    """A 1e-5 rad/s kick (linear regime: the cubic terms are 1e-10 relative) grows or decays at the
    rightmost certified root λ1: the Prony fit of ψ(t) over t >= t_from (the next roots, Re λ <=
    −13/s, have decayed by e^{−13} there) gives Re λ1 and Im λ1 to 1e-4 relative to |λ1| (the issue
    asks 1 %; RK4 and the Hermite memory are O(h⁴) with h = T/100: measured 9e-10–2.4e-8 here, and
    1.7e-10–8e-9 at the simulation's default T/200, which costs twice as much)."""
    st = linear_stability("string-tyre", {**P, "v": v})
    lam = st.extra["eigenvalues_per_second"]
    assert st.status == "ok" and lam[2].real < -13 and abs(lam[0].imag) > 0
    r = simulate_string(params={**P, "v": v}, t_end=t_end, init={"Omega": 1e-5}, record_every=5,
                        dt=2 * P["a"] / v / 100)
    g = growth_rate(r.t, r.psi, t_from)
    assert abs(g.real - lam[0].real) <= 1e-4 * abs(lam[0])
    assert abs(abs(g.imag) - abs(lam[0].imag)) <= 1e-4 * abs(lam[0])


def test_small_sigma_approaches_the_delay_tyre_simulation():
    """σ → 0 in the nonlinear time domain: from straight rolling with Ω(0) = 1 rad/s (ψ reaches
    ~0.02 rad, so the exact geometry is exercised), ψ(t) of the string tyre approaches the delay
    tyre's exact-memory simulation (an independent code: shimmy_fmu.runtime.contact_memory) linearly
    in σ: the maximal difference over 0.3 s falls about tenfold from σ = 1e-2 to 1e-3 (ratio 6-14)
    and is below 5 % of the amplitude at σ = 1e-3."""
    base = {k: P[k] for k in ("a", "l", "c", "I_A")} | {"v": 3.0}
    d = simulate("delay-tyre", base, init={"Omega": 1.0}, t_end=0.3, options={"dt": 1e-4})
    assert d.status == "ok"
    td, pd = np.asarray(d.t), np.asarray(d.states["psi"])
    errs = []
    for sig in (1e-2, 1e-3):
        r = simulate_string(params={**base, "sigma": sig}, t_end=0.3, init={"Omega": 1.0}, dt=2e-4)
        errs.append(np.max(np.abs(r.psi - np.interp(r.t, td, pd))))
    amp = np.max(np.abs(pd))
    assert 6 <= errs[0] / errs[1] <= 14
    assert errs[1] < 0.05 * amp


def test_odd_symmetry():
    """The tyre is symmetric: the mirrored initial state gives the mirrored trajectory (to rounding)
    at a finite amplitude (0.05 rad), where the geometry is nonlinear."""
    kw = dict(params={**P, "v": 3.0}, t_end=0.1, dt=2e-4)
    r1 = simulate_string(init={"psi": 0.05, "Omega": 0.3}, **kw)
    r2 = simulate_string(init={"psi": -0.05, "Omega": -0.3}, **kw)
    assert np.max(np.abs(r1.psi + r2.psi)) < 1e-12
    assert np.max(np.abs(r1.q1 + r2.q1)) < 1e-13


def test_bad_options_are_named():
    with pytest.raises(ParameterError, match="'x' is not a state of string-tyre"):
        simulate_string(params=P, t_end=0.1, init={"x": 1.0})
    with pytest.raises(ParameterError, match="t_end = -1"):
        simulate_string(params=P, t_end=-1)


def test_simulate_verb_and_cli(tmp_path, capsys):
    """The generic verb and the CLI dispatch string-tyre to the exact-memory simulation: the same
    trajectory as simulate_string (to rounding), samples every dt_out."""
    from shimmy_fmu.analysis.simulate import simulate as simulate_verb
    from shimmy_fmu.cli import main

    r = simulate_verb("string-tyre", {**P, "v": 3.0}, init={"Omega": 1.0}, t_end=0.1, options={"dt_out": 0.01})
    assert r.status == "ok" and len(r.t) == 11
    ref = simulate_string(params={**P, "v": 3.0}, t_end=0.1, init={"Omega": 1.0}, dt=0.01 / 30)
    assert np.max(np.abs(r.states["psi"] - ref.psi[::30])) < 1e-15
    f = tmp_path / "s.csv"
    assert main(["simulate", "string-tyre", "-p", "v=3", "--init", "Omega=1", "--t-end", "0.05", "--out", str(f)]) == 0
    assert f.read_text().splitlines()[0] == "t,psi,Omega,q1,M_memory"
