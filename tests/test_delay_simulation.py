"""Simulation of the delay tyre with the exact memory (shimmy_fmu.analysis.dde.simulate), issue 5 §6.

Reference values come from (a) the closed-form characteristic function of the linear DDE (17),
derived below, with roots polished by Newton; (b) the method-of-lines model ``delay-tyre-mol``
integrated by CasADi's CVODES (an independent discretisation and an independent integrator);
(c) the paper's definition of α as the natural frequency at v = 0.

Characteristic function (time in units of T = 2a/v), derived in ``tests/known_answers.py``:

    D(λ) = V²λ² + 1 − k [ (L − 1)(1 − e^{−λ})/λ − 2 e^{−λ}/λ + 2 (1 − e^{−λ})/λ² ],  k = (L − 1)/(L² + 1/3).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from shimmy_fmu.analysis.dde.simulate import simulate
from shimmy_fmu.equations.delay_tyre_mol import build as build_mol
from shimmy_fmu.errors import ParameterError

from known_answers import tyre_D, tyre_root


def double_hopf_point(V=0.1319, L=0.30, w1=8.2, w2=3.8):
    """(V, L, ω1, ω2) with D(iω1) = D(iω2) = 0: Newton on the four real equations."""
    def F(z):
        d1, d2 = tyre_D(1j * z[2], z[0], z[1]), tyre_D(1j * z[3], z[0], z[1])
        return np.array([d1.real, d1.imag, d2.real, d2.imag])
    z = np.array([V, L, w1, w2], dtype=float)
    for _ in range(40):
        J = np.empty((4, 4))
        for j in range(4):
            e = np.zeros(4)
            e[j] = 1e-7
            J[:, j] = (F(z + e) - F(z - e)) / 2e-7
        step = np.linalg.solve(J, F(z))
        z = z - step
        if np.max(np.abs(step)) < 1e-13:
            return z
    raise AssertionError("Newton for the double-Hopf point did not converge")


def _peaks(t, y):
    """Times and values of the local maxima of y, refined by a parabola through three samples."""
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return t[i] + d * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * d


@pytest.mark.parametrize("L, side", [(0.9, "unstable"), (1.1, "stable")])
def test_growth_and_decay_match_rightmost_root_across_L_equals_1(L, side):
    """On both sides of the border L = 1 (at V = 0.3) the small-amplitude motion grows or decays
    at the rate Re λ/T of the rightmost root of D (Newton-polished; next roots have Re λ ≈ −5,
    so after 3T their share is < 1e-6).  Rate from a log-linear fit of the peaks of ψ over
    12 periods.  Tolerance 1 % of |Re λ|: the memory's chord error at n = 128 and the chord of
    the default step shift Re λ by ~2e-4 relative (measured), the peak fit on a sampled signal
    adds ~1e-4."""
    V = 0.3
    lam = tyre_root(3.3j, V, L)
    assert (lam.real > 0) == (side == "unstable")
    probe = simulate("delay-tyre", {"V": V, "L": L}, t_end=1e-3, options={"dt": 1e-3})
    T = probe.extra["T"]
    t_end = 3 * T + 12 * 2 * math.pi * T / lam.imag
    r = simulate("delay-tyre", {"V": V, "L": L}, init={"psi": 1e-3}, t_end=t_end)
    assert r.status == "ok"
    tp, yp = _peaks(r.t, r.states["psi"])
    keep = tp > 3 * T
    rate = np.polyfit(tp[keep], np.log(yp[keep]), 1)[0]
    assert rate * T == pytest.approx(lam.real, rel=1e-2)
    assert 2 * math.pi / np.mean(np.diff(tp[keep])) * T == pytest.approx(lam.imag, rel=1e-3)


@pytest.mark.parametrize("L", [0.9, 1.1])
def test_damped_growth_and_decay_match_the_linear_spectrum(L):
    """With tread damping (κ = 0.02, delay-tyre's Kelvin–Voigt model, entering the simulation
    only through the declaration's M_damping) the rate again matches the rightmost root, here
    taken from delay-tyre's own linear DDE coefficients (``extras["linear_dde"]``) and H5a's
    pseudospectral ``dde_linear.spectrum``.  Tolerance 1 % as in the undamped test."""
    from shimmy_fmu.analysis.dde.linear import LinearDDE, spectrum
    from shimmy_fmu.equations import get_model
    V, kap = 0.3, 0.02
    model = get_model("delay-tyre")
    lin = model.extras["linear_dde"](model.resolve({"V": V, "L": L, "kappa": kap}))
    lam = spectrum(LinearDDE(lin["m2"], lin["m1"], lin["m0"], lin["tau"], lin["kernel"]), n_roots=4).roots[0]
    T = lin["time_scale"]
    r = simulate(model, {"V": V, "L": L, "kappa": kap}, init={"psi": 1e-3},
                 t_end=3 * T + 12 * 2 * math.pi * T / abs(lam.imag))
    tp, yp = _peaks(r.t, r.states["psi"])
    keep = tp > 3 * T
    assert np.polyfit(tp[keep], np.log(yp[keep]), 1)[0] * T == pytest.approx(lam.real, rel=1e-2)


def test_exact_memory_agrees_with_method_of_lines_nonlinear():
    """Second method: the PDE (12)–(13) by Chebyshev collocation (``delay-tyre-mol``, n = 32),
    integrated by CVODES (rtol 1e-10), against the exact memory, at large amplitude (ψ0 = 0.1,
    growing to ~0.19 rad at V = 0.3, L = 0.9), both from the constant history q = (a − x) tan ψ0.
    Step dt = T/400 (a quarter of the default), so that the chord of a step is well below the
    memory spacing.  Tolerance 2e-4 of max|ψ|: the memory's chord error at n = 128 is ~1e-5
    relative in torque (test_contact_memory); the MOL is spectrally accurate; the difference
    observed is ~4e-5 (~1e-4 at the default step)."""
    V, L, psi0 = 0.3, 0.9, 0.1
    m = build_mol(32)
    vals = m.resolve({"V": V, "L": L})
    a = vals["a"]
    T = 2 * a / vals["v"]
    r = simulate("delay-tyre", {"V": V, "L": L}, init={"psi": psi0}, t_end=8 * T,
                 options={"record_every": 10, "dt": T / 400})
    x = m.x_sym()
    ode = ca.substitute(m.rhs_expr(), m.p_sym, ca.DM(m.p_vector(vals)))
    F = ca.integrator("F", "cvodes", {"x": x, "ode": ode}, 0.0, list(r.t[1:]), {"abstol": 1e-12, "reltol": 1e-10})
    x0 = np.zeros(x.numel())
    x0[0] = psi0
    x0[2:] = (a - a * m.extras["nodes"]) * math.tan(psi0)
    psi_mol = np.r_[psi0, np.array(F(x0=x0)["xf"])[0]]
    amp = np.max(np.abs(r.states["psi"]))
    assert amp > 0.15   # the comparison is in the nonlinear regime
    assert np.max(np.abs(psi_mol - r.states["psi"])) < 2e-4 * amp


def test_double_hopf_point_quasi_periodic_two_frequencies():
    """Near the paper's point P (V = 0.1319) two pairs of roots are on the imaginary axis.  Its L
    and frequencies are computed here from D(iω1) = D(iω2) = 0 (Newton on four real equations):
    L ≈ 0.305, ω1/α ≈ 1.084 ("somewhat more than α"), ω2/α ≈ 0.503 ("about half of it"),
    as the paper says.  Simulated at P from ψ0 = 0.01 for 40 periods of 2π/α, the spectrum of ψ
    (Hann window) has its two largest peaks at these two frequencies, within 1.5 bins
    (bin = 1/40 in ω/α), with the third peak below 1e-3 of them: quasi-periodic motion with the
    two frequencies, neither dying out (the amplitude stays within 20 %)."""
    V, L, w1, w2 = double_hopf_point()
    assert V == pytest.approx(0.1319, abs=5e-5)
    f1, f2 = w1 * V, w2 * V   # ω/α = (ωT)·V
    assert 1.0 < f1 < 1.2 and 0.45 < f2 < 0.55
    probe = simulate("delay-tyre", {"V": V, "L": L}, t_end=1e-3, options={"dt": 1e-3})
    al, T = probe.extra["alpha"], probe.extra["T"]
    r = simulate("delay-tyre", {"V": V, "L": L}, init={"psi": 0.01}, t_end=40 * 2 * math.pi / al)
    keep = r.t > 5 * T
    t, y = r.t[keep], r.states["psi"][keep]
    y = y - y.mean()
    spec = np.abs(np.fft.rfft(y * np.hanning(y.size)))
    freq = np.fft.rfftfreq(y.size, t[1] - t[0]) * 2 * math.pi / al
    pk = [i for i in range(1, spec.size - 1) if spec[i] > spec[i - 1] and spec[i] >= spec[i + 1]]
    pk.sort(key=lambda i: -spec[i])
    found = sorted(freq[pk[:2]])
    bin_ = freq[1]
    assert found[0] == pytest.approx(f2, abs=1.5 * bin_)
    assert found[1] == pytest.approx(f1, abs=1.5 * bin_)
    assert spec[pk[2]] < 1e-3 * spec[pk[1]]
    n5 = y.size // 5
    assert np.max(np.abs(y[-n5:])) == pytest.approx(np.max(np.abs(y[:n5])), rel=0.2)


def test_stopping_gives_the_natural_frequency_alpha():
    """Speed history v(t) = v·max(0, 1 − t/T): the wheel brakes to standstill (no division by v
    anywhere).  At v = 0 the stuck tips only rotate about the king pin, so for small deformation
    the torque is −c ∫(l − x)² dx · (ψ − ψ*) and the caster oscillates at α² = 2ac(l² + a²/3)/I_A
    (the paper's definition of α, "the natural angular frequency at v = 0"), without damping.
    Tolerances: frequency 1e-3 (corrections O(q/l) ~ 1e-4 at ψ ~ 5e-3), amplitude constant to 1e-3
    over 10 periods (RK4 energy drift is far smaller)."""
    V, L = 0.3, 0.9
    probe = simulate("delay-tyre", {"V": V, "L": L}, t_end=1e-3, options={"dt": 1e-3})
    T, al, v = probe.extra["T"], probe.extra["alpha"], probe.parameters["v"]
    r = simulate("delay-tyre", {"V": V, "L": L}, init={"psi": 0.005}, t_end=T + 12 * 2 * math.pi / al,
                 options={"speed": lambda t: v * max(0.0, 1 - t / T)})
    assert r.status == "ok"
    assert r.outputs["v"][-1] == 0.0
    # distance travelled v·T/2; the kink of v(t) at t = T falls inside one step, where the step's
    # Simpson rule for ξ_A errs by O(v dt²/T), dt = T/400: tolerance 1e-6 relative
    assert r.outputs["xi_A"][-1] == pytest.approx(v * T / 2, rel=1e-6)
    keep = r.t > T + 2 * math.pi / al
    t, y = r.t[keep], r.states["psi"][keep]
    z = y - 0.5 * (y.max() + y.min())
    i = np.where((z[:-1] < 0) & (z[1:] >= 0))[0]
    tc = t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i])
    assert 2 * math.pi / np.mean(np.diff(tc)) == pytest.approx(al, rel=1e-3)
    first = np.ptp(y[(t >= tc[0]) & (t < tc[1])])
    last = np.ptp(y[(t >= tc[-2]) & (t < tc[-1])])
    assert last == pytest.approx(first, rel=1e-3)


def test_simulate_dispatch_from_generic_simulate():
    """H3a's generic ``simulate`` delegates kind "dde" to this backend with the same signature;
    the generic option ``dt_out`` (used by the CLI) gives samples every dt_out."""
    from shimmy_fmu.analysis.simulate import simulate as generic
    r = generic("delay-tyre", {"L": 3, "V": 0.1}, init={"psi": 0.01}, t_end=0.05, options={"dt_out": 0.01})
    assert r.model == "delay-tyre" and r.status == "ok"
    assert np.allclose(r.t, np.arange(6) * 0.01, rtol=0, atol=1e-15)
    assert set(r.states) == {"psi", "Omega"}
    assert {"M_contact", "M_damping", "F_y", "q_trailing"} <= set(r.outputs)


@pytest.mark.parametrize("kwargs, match", [
    ({"t_end": -1.0}, "t_end"),
    ({"t_end": 1.0, "init": {"p": 0.1}}, "not a state"),
    ({"t_end": 1.0, "options": {"foo": 1}}, "not an option"),
    ({"t_end": 1.0, "options": {"dt": 0.0}}, "dt"),
    ({"t_end": 1.0, "options": {"speed": -1.0}}, "speed"),
    ({"t_end": 1.0, "options": {"history": "bent"}}, "history"),
    ({"t_end": 1.0, "params": {"l": 0.1, "L": 2}}, "give only one"),
])
def test_bad_input_raises_parameter_error(kwargs, match):
    """Bad input is refused with a ParameterError naming the culprit."""
    params = kwargs.pop("params", None)
    with pytest.raises(ParameterError, match=match):
        simulate("delay-tyre", params, **kwargs)


@pytest.mark.parametrize("name", ["delay-tyre", "delay-tyre-mol"])
def test_python_translation_of_rhs_equals_casadi(name):
    """The simulation evaluates the declaration's right-hand side through a plain-Python
    translation of the CasADi SX algorithm (speed; ``simulate.fast_function``).  It must equal
    CasADi's own evaluation at random points to rounding (1e-13 relative): the same operations in
    the same order."""
    from shimmy_fmu.analysis.simulate import fast_function
    from shimmy_fmu.equations import get_model
    m = get_model(name)
    f = m.rhs_function()
    g = fast_function(f)
    rng = np.random.default_rng(3)
    p = m.p_vector(m.resolve({"kappa": 0.1}))
    for _ in range(5):
        x = rng.normal(0, 0.1, m.x_sym().numel())
        u = rng.normal(0, 1.0, m.u_sym.numel())
        want = np.array(f(x, u, p)).ravel()
        got = np.array(g(x, u, p)[0])
        assert np.allclose(got, want, rtol=1e-13, atol=1e-13 * np.max(np.abs(want)))
