"""Tests of the generic ODE path of :func:`shimmy_fmu.analysis.simulate.simulate`.

Expected values are closed-form solutions of small models declared here; the CasADi-to-Python
translation (fast_function) is checked against CasADi's own evaluation.
"""

from __future__ import annotations

import math
import sys
import types

import casadi as ca
import numpy as np
import pytest

from shimmy_fmu.analysis.results import SimulationResult
from shimmy_fmu.analysis.simulate import fast_function, simulate
from shimmy_fmu.equations import ModelBuilder, get_model
from shimmy_fmu.errors import ParameterError


def _oscillator(kind: str = "ode", with_switch: bool = False):
    b = ModelBuilder("osc-test", "damped oscillator x'' + 2 zeta w x' + w^2 x = u", kind=kind)
    w = b.parameter("w", unit="rad/s", default=2.0, min=0, min_inclusive=False, description="natural frequency")
    z = b.parameter("zeta", unit="1", default=0.1, min=0, description="damping ratio")
    u = b.input("u", unit="m/s2", description="forcing")
    x = b.state("x", unit="m", description="position", start=1.0)
    xd = b.state("xd", unit="m/s", description="velocity")
    b.output("energy", 0.5 * xd ** 2 + 0.5 * w ** 2 * x ** 2, unit="J/kg", description="energy per mass")
    b.mode("default", {x: xd, xd: -2 * z * w * xd - w ** 2 * x + u},
           switching={"x_zero": x} if with_switch else None)
    return b.build()


def test_damped_oscillator_closed_form():
    """x(t) = e^{-ζωt}(cos ω_d t + ζω/ω_d sin ω_d t), ω_d = ω√(1-ζ²), from x(0) = 1, x'(0) = 0.

    rtol 1e-10 gives a global error ~1e-10 over 5 s (~1.6 periods), so 1e-8 is the tolerance; the
    declared output (energy) is checked from the same closed form."""
    m = _oscillator()
    r = simulate(m, t_end=5.0, options={"dt_out": 0.05, "rtol": 1e-10, "atol": 1e-12})
    w, z = 2.0, 0.1
    wd = w * math.sqrt(1 - z * z)
    t = r.t
    x = np.exp(-z * w * t) * (np.cos(wd * t) + z * w / wd * np.sin(wd * t))
    xd = -np.exp(-z * w * t) * (w * w / wd) * np.sin(wd * t)
    assert isinstance(r, SimulationResult) and r.status == "ok"
    assert len(t) == 101 and t[0] == 0.0 and t[-1] == pytest.approx(5.0, abs=1e-12)
    np.testing.assert_allclose(r.states["x"], x, rtol=0, atol=1e-8)
    np.testing.assert_allclose(r.outputs["energy"], 0.5 * xd ** 2 + 0.5 * w * w * x ** 2, rtol=0, atol=1e-7)
    assert set(r.mode) == {"default"} and r.events == []


def test_time_dependent_input_and_params():
    """x'' + ω² x = u(t) with ω = 1, ζ = 0, u = cos(2t), x(0)=1, x'(0)=0 has the closed form
    x = (4/3) cos t − (1/3) cos 2t (undetermined coefficients); tolerance as above."""
    m = _oscillator()
    r = simulate(m, {"w": 1.0, "zeta": 0.0}, t_end=4.0, inputs={"u": lambda t: math.cos(2 * t)},
                 options={"dt_out": 0.1, "rtol": 1e-10, "atol": 1e-12})
    np.testing.assert_allclose(r.states["x"], 4 / 3 * np.cos(r.t) - 1 / 3 * np.cos(2 * r.t), rtol=0, atol=1e-8)


def test_init_by_name_and_errors():
    """Initial states by name; unknown state, parameter or input names raise ParameterError naming the
    allowed ones."""
    m = _oscillator()
    r = simulate(m, init={"x": 0.0, "xd": 2.0}, t_end=0.1, options={"dt_out": 0.1})
    assert r.states["x"][0] == 0.0 and r.states["xd"][0] == 2.0
    with pytest.raises(ParameterError, match="states: x, xd"):
        simulate(m, init={"y": 1.0}, t_end=1.0)
    with pytest.raises(ParameterError, match="parameters: w, zeta"):
        simulate(m, {"k": 1.0}, t_end=1.0)
    with pytest.raises(ParameterError, match="inputs: u"):
        simulate(m, inputs={"v": 1.0}, t_end=1.0)
    with pytest.raises(ParameterError, match="dt_out"):
        simulate(m, t_end=1.0, options={"dt_out": 0})


def test_switching_function_without_rule_stops_with_status():
    """A mode with a switching function and no known transition rule stops at its first zero:
    x = cos t (ζ = 0, ω = 1) first vanishes at π/2 (closed form), located to 1e-9 at rtol 1e-11."""
    m = _oscillator(with_switch=True)
    r = simulate(m, {"w": 1.0, "zeta": 0.0}, t_end=5.0, options={"rtol": 1e-11, "atol": 1e-13})
    assert "no transition rule" in r.status
    assert r.events[-1]["name"] == "x_zero" and abs(r.events[-1]["t"] - math.pi / 2) < 1e-9


def test_dde_models_are_delegated(monkeypatch):
    """kind 'dde' goes to shimmy_fmu.analysis.dde.simulate.simulate with the same arguments."""
    calls = {}
    fake = types.ModuleType("shimmy_fmu.analysis.dde.simulate")

    def fake_sim(model, params=None, *, init=None, t_end, inputs=None, options=None):
        calls.update(model=model.name, params=params, init=init, t_end=t_end, options=options)
        return "delegated"
    fake.simulate = fake_sim
    monkeypatch.setitem(sys.modules, "shimmy_fmu.analysis.dde.simulate", fake)
    m = _oscillator(kind="dde")
    assert simulate(m, {"w": 3.0}, init={"x": 0.5}, t_end=2.0, options={"dt_out": 0.1}) == "delegated"
    assert calls == {"model": "osc-test", "params": {"w": 3.0}, "init": {"x": 0.5}, "t_end": 2.0,
                     "options": {"dt_out": 0.1}}


def test_fast_function_matches_casadi():
    """The Python translation of SX functions equals CasADi's evaluation (to rounding, 1e-12 relative)
    on the rigid wheel's rolling and sliding functions at random states, including NaN where CasADi
    gives NaN (sliding at v_P = 0, 0/0)."""
    m = get_model("rigid-wheel")
    p, u = m.p_vector(m.resolve()).tolist(), m.u_vector().tolist()
    rng = np.random.default_rng(1)
    for mode in ("rolling", "sliding"):
        for F in (m.rhs_function(mode), m.aux_function(mode), m.jacobian_function(mode)):
            fast = fast_function(F)
            for _ in range(5):
                x = rng.normal(scale=0.5, size=len(m.state_names(mode))).tolist()
                ref = np.array(F(x, u, p)).ravel(order="F")
                np.testing.assert_allclose(np.array(fast(x, u, p)[0]), ref, rtol=1e-12, atol=1e-12)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [ca.sqrt(x) / x])
    assert math.isnan(fast_function(f)([0.0])[0][0]) == math.isnan(float(f(0.0)))


@pytest.mark.parametrize("stepper", ["python", "c"])
def test_the_last_sample_is_t_end_when_k_dt_rounds_past_it(stepper):
    """t_end = 0.3 with dt_out = 0.1: 3·0.1 = 0.30000000000000004 > 0.3 in floating point, and that
    sample used to be dropped (3 samples).  Expected (by definition of the grid): 4 samples
    0, 0.1, 0.2, 0.3, the last exactly at t_end, for both integrators."""
    if stepper == "c":
        from shimmy_fmu.runtime.dopri_c import find_compiler
        if find_compiler() is None:
            pytest.skip("no C compiler: the compiled stepper is not available")
    for t_end, n in ((0.3, 4), (0.7, 8)):
        r = simulate(_oscillator(), t_end=t_end, options={"dt_out": 0.1, "stepper": stepper})
        assert len(r.t) == n and r.t[-1] == t_end and np.all(np.diff(r.t) > 0)
        assert np.all(np.isfinite(r.states["x"]))
