"""The declaration core: validation reports every problem at once; values are validated by name;
derived functions (right-hand side, generated C) agree with the declaration."""

import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from shimmy_fmu.equations import ModelBuilder, get_model, model_names
from shimmy_fmu.errors import DeclarationError, ParameterError, UnknownModelError


def _oscillator(**changes):
    b = ModelBuilder("osc", "damped oscillator")
    k = b.parameter("k", unit="N/m", default=4.0, min=0, min_inclusive=False, description="stiffness")
    m = b.parameter("m", unit="kg", default=1.0, min=0, min_inclusive=False, description="mass")
    x = b.state("x", unit="m", description="position", start=0.0)
    xd = b.state("xd", unit="m/s", description="velocity")
    b.alias("omega0", unit="rad/s", description="natural frequency", determines="k",
            to_physical=lambda vals, w: vals["m"] * w**2, from_physical=lambda vals: math.sqrt(vals["k"] / vals["m"]),
            min=0, min_inclusive=False)
    b.output("force", -k * x, unit="N", description="spring force")
    b.mode("default", {x: xd, xd: -k / m * x})
    return b.build()


def test_declaration_reports_every_problem_at_once():
    """Five independent mistakes give one DeclarationError that lists all five."""
    b = ModelBuilder("bad", "a model with many mistakes")
    k = b.parameter("k", unit="N/m", default=-1.0, min=0, description="stiffness")      # default out of bounds
    b.parameter("k", unit="N/m", default=1.0, description="again")                       # duplicate
    b.parameter("c", unit="", default=1.0, description="no unit")                        # missing unit
    x = b.state("x", unit="m", description="")                                           # missing description
    y = b.state("y", unit="m", description="second state")
    ghost = ca.SX.sym("ghost")
    b.mode("default", {x: k * x + ghost})                                                # no rhs for y; ghost
    with pytest.raises(DeclarationError) as err:
        b.build()
    text = str(err.value)
    for needle in ("default -1 is outside [0, inf)", "duplicate name 'k'", "'c' has no unit",
                   "'x' has no description", "undeclared symbol 'ghost'"):
        assert needle in text, needle
    assert len(err.value.problems) >= 5
    del y


def test_missing_rhs_is_reported():
    """A state without a right-hand side in the default mode cannot be analysed: the validated
    modes must name their active states, and outputs using an inactive state are an error."""
    b = ModelBuilder("half", "rhs for one of two states")
    x = b.state("x", unit="m", description="x")
    y = b.state("y", unit="m", description="y")
    b.output("yy", y, unit="m", description="uses y")
    b.mode("default", {x: -x})
    with pytest.raises(DeclarationError, match="output 'yy' uses state 'y', not active"):
        b.build()


def test_resolve_messages_name_value_and_bounds():
    m = _oscillator()
    with pytest.raises(ParameterError, match=r"parameter 'k' = -2 is outside \(0, inf\) \(model osc\)"):
        m.resolve({"k": -2})
    with pytest.raises(ParameterError, match="'kk' is not a parameter of model osc"):
        m.resolve({"kk": 1})
    with pytest.raises(ParameterError, match="'k' and 'omega0' are both given"):
        m.resolve({"k": 1, "omega0": 2})


def test_alias_determines_physical_parameter():
    """omega0 = sqrt(k/m) (closed form): giving omega0 = 3 with m = 2 sets k = 18."""
    m = _oscillator()
    vals = m.resolve({"omega0": 3.0, "m": 2.0})
    assert vals["k"] == pytest.approx(18.0, rel=1e-15)
    assert m.alias_values(vals)["omega0"] == pytest.approx(3.0, rel=1e-15)


def test_rhs_and_outputs_from_declaration():
    """x'' = -(k/m) x: the derived rhs at (x, xd) = (0.5, 0.2) is (0.2, -2.0) for k = 4, m = 1."""
    m = _oscillator()
    p = m.p_vector(m.resolve({}))
    assert np.allclose(np.array(m.rhs_function()([0.5, 0.2], m.u_vector(), p)).ravel(), [0.2, -2.0], rtol=0, atol=1e-15)
    assert float(m.output_function()([0.5, 0.2], m.u_vector(), p)) == pytest.approx(-2.0, abs=1e-15)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs a C compiler")
def test_generated_c_matches_casadi(tmp_path):
    """CasADi-generated C, compiled with gcc and loaded back, evaluates the rigid wheel's rolling
    and sliding right-hand sides exactly as the symbolic functions (to rounding, 1e-12 relative)."""
    m = get_model("rigid-wheel")
    src = m.generate_c(str(tmp_path), "rw_gen")
    lib = tmp_path / "rw_gen.so"
    subprocess.run(["gcc", "-O2", "-fPIC", "-shared", src, "-o", str(lib), "-lm"], check=True)
    p = m.p_vector(m.resolve({}))
    u = m.u_vector()
    for mode, x in (("rolling", [0.1, -2.0, 0.01]), ("sliding", [0.1, -2.0, 0.01, 0.3, 9.0])):
        f = m.rhs_function(mode)
        ext = ca.external(f.name(), str(lib))
        a = np.array(f(x, u, p)).ravel()
        b = np.array(ext(x, u, p)).ravel()
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)


def test_registry():
    assert "rigid-wheel" in model_names()
    with pytest.raises(UnknownModelError, match="unknown model .nope.; models: .*rigid-wheel"):
        get_model("nope")


def test_describe_lists_units_and_bounds():
    d = get_model("rigid-wheel").describe()
    names = [p["name"] for p in d["parameters"]]
    for n in ("m_c", "m_w", "R", "l", "s", "d_p", "d_psi", "v", "mu_s", "mu_d", "g"):
        assert n in names
    assert all(p["unit"] and p["description"] for p in d["parameters"])
    assert [s["name"] for s in d["states"]][:3] == ["psi", "Omega", "p"]


def test_parameter_line_derivatives_and_bounds():
    """``Model.line``: along an alias (ω0 -> k = m ω0²) dk/dω0 = 2 m ω0 (closed form); along the
    delay tyre's L with V held, l = aL and v = 2aα(l)V move together, α² = 2ac(l² + a²/3)/I_A, so
    dl/dL = a and dv/dL = 2aV·a·dα/dl = 4a³cVl/(I_A α) (closed form; central differences, step
    1e-6: tolerance 1e-8 relative).  An open lower bound is the infimum (0 for V, not admissible),
    and next to it the derivative is taken one-sided instead of failing."""
    osc = _oscillator()
    line = osc.line("omega0", {"m": 2.0})
    assert line.phys == "k" and line.is_alias and not line.coupled
    assert line.dparams_dmu(3.0) == pytest.approx({"k": 2 * 2.0 * 3.0}, rel=1e-8)
    assert osc.line("k").dparams_dmu(4.0) == {"k": 1.0}
    tyre = get_model("delay-tyre")
    line = tyre.line("L", {"V": 0.2})
    assert line.coupled
    L = 2.5
    vals = line.values(L)
    a, c, I_A, l = vals["a"], vals["c"], vals["I_A"], vals["l"]
    alpha = _alpha(vals)
    d = line.dparams_dmu(L)
    assert set(d) == {"l", "v"}
    assert d["l"] == pytest.approx(a, rel=1e-8)
    assert d["v"] == pytest.approx(4 * a ** 3 * c * 0.2 * l / (I_A * alpha), rel=1e-8)
    vline = tyre.line("V")
    assert vline.lower_bound() == 0.0 and vline.lower_bound(open_margin=1e-12) == 1e-12
    dflt = tyre.resolve({})
    assert vline.dparams_dmu(5e-7)["v"] == pytest.approx(2 * dflt["a"] * _alpha(dflt), rel=1e-8)
    with pytest.raises(ParameterError, match="'zz' is not a parameter of model delay-tyre"):
        tyre.line("zz")
    with pytest.raises(ParameterError, match="'L' is varied and also given as a fixed value"):
        tyre.line("L", {"L": 3.0})


def _alpha(vals):
    """α = sqrt(2ac(l² + a²/3)/I_A) of the delay tyre (Eq. 11, hand-derived as above)."""
    a, c, I_A, l = vals["a"], vals["c"], vals["I_A"], vals["l"]
    return math.sqrt(2 * a * c * (l * l + a * a / 3) / I_A)
