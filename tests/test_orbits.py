"""Known-answer tests of periodic-orbit collocation, continuation and Floquet multipliers
(shimmy_fmu.analysis.orbits) on small ODE models declared with the builder.

Every expected number is a closed form derived in the test's docstring, or comes from an
independent method (single shooting with scipy's DOP853, shimmy_fmu.analysis.shooting).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shimmy_fmu.analysis.orbits import OrbitBranch, PeriodicOrbit, continue_orbits, periodic_orbit
from shimmy_fmu.equations import ModelBuilder
from shimmy_fmu.errors import AnalysisError, ParameterError


def cartesian_hopf(a: float, b: float, omega: float, c5: float = 0.0, alias: bool = False):
    """x' = μx − ωy + (ax − by)r² + c5·x r⁴, y' = ωx + μy + (bx + ay)r² + c5·y r⁴, r² = x² + y².
    In polar coordinates r' = μr + a r³ + c5 r⁵, θ' = ω + b r²."""
    B = ModelBuilder("cartesian-hopf", "Cartesian Hopf normal form (test model)")
    mu = B.parameter("mu", unit="1", default=0.0, description="unfolding parameter")
    A = B.parameter("a", unit="1", default=a, description="real part of the cubic coefficient")
    Bb = B.parameter("b", unit="1", default=b, description="imaginary part of the cubic coefficient")
    w = B.parameter("omega", unit="1", default=omega, description="linear frequency")
    C5 = B.parameter("c5", unit="1", default=c5, description="quintic coefficient")
    if alias:
        B.alias("nu", unit="1", description="twice the unfolding parameter", determines="mu",
                to_physical=lambda values, nu: nu / 2, from_physical=lambda values: 2 * values["mu"])
    x = B.state("x", unit="1", description="first coordinate")
    y = B.state("y", unit="1", description="second coordinate")
    r2 = x * x + y * y
    B.mode("default", rhs={x: mu * x - w * y + (A * x - Bb * y) * r2 + C5 * x * r2 * r2,
                           y: w * x + mu * y + (Bb * x + A * y) * r2 + C5 * y * r2 * r2})
    return B.build()


def brusselator(A: float):
    """x' = A − (B+1)x + x²y, y' = Bx − x²y."""
    b = ModelBuilder("brusselator", "Brusselator (test model)")
    Ap = b.parameter("A", unit="1", default=A, min=0, min_inclusive=False, description="feed")
    Bp = b.parameter("B", unit="1", default=1.0 + A * A, min=0, description="control parameter")
    x = b.state("x", unit="1", description="activator", start=A)
    y = b.state("y", unit="1", description="inhibitor", start=1.0 / A * (1.0 + A * A))
    b.mode("default", rhs={x: Ap - (Bp + 1) * x + x * x * y, y: Bp * x - x * x * y})
    return b.build()


def twisted_cycle(omega: float = 1.0, beta: float = -0.5):
    """A circle r = 1 whose transverse plane (s = r − 1, z) turns by half a revolution per period.

    With θ = atan2(y, x), (s, z) = Rot(θ/2)(a, b), a' = α a, b' = β b and θ' = ω:
    (s, z)' = [(ω/2) J + (α+β)/2 I + (α−β)/2 [[cos θ, sin θ], [sin θ, −cos θ]]] (s, z),
    J = [[0, −1], [1, 0]]; then x' = s' x/r − ω y, y' = s' y/r + ω x.
    """
    import casadi as ca
    b = ModelBuilder("twisted-cycle", "cycle with a half-twisted transverse bundle (test model)")
    al = b.parameter("alpha", unit="1", default=0.0, description="transverse rate a' = alpha a")
    be = b.parameter("beta", unit="1", default=beta, description="transverse rate b' = beta b")
    w = b.parameter("omega", unit="1", default=omega, description="angular speed")
    x = b.state("x", unit="1", description="first coordinate", start=1.0)
    y = b.state("y", unit="1", description="second coordinate")
    z = b.state("z", unit="1", description="transverse coordinate")
    r = ca.sqrt(x * x + y * y)
    c, s_ = x / r, y / r
    s = r - 1
    ds = (al + be) / 2 * s + (al - be) / 2 * (c * s + s_ * z) - w / 2 * z
    dz = (al + be) / 2 * z + (al - be) / 2 * (s_ * s - c * z) + w / 2 * s
    b.mode("default", rhs={x: ds * c - w * y, y: ds * s_ + w * x, z: dz})
    return b.build()


def test_cartesian_normal_form_circle_period_and_multipliers():
    """Cartesian Hopf normal form with a = −1, b = 0.5, ω = 1 (methods.md known answer 1).

    Derivation: in polar form r' = μr + a r³, θ' = ω + b r².  For μ/a < 0 the circle r² = −μ/a is
    a cycle with period T = 2π/(ω + b r²) = 2π/(ω − bμ/a).  Linearising r' at the cycle:
    d(μr + a r³)/dr = μ + 3a r² = μ − 3μ = −2μ, and θ does not feed back into r, so the
    nontrivial Floquet multiplier is exp(−2μT) (stable for μ > 0 since a < 0); the trivial one is 1.

    Tolerances: Gauss collocation with m = 4 on 40 intervals is superconvergent at the mesh
    points (error O(h^8) ~ 1e-12 for this smooth orbit), so the period, the radius at the nodes
    (max |x| is attained at τ = 0, a mesh node) and the multipliers are asserted to 1e-8; the
    interior nodes carry O(h^5) error, asserted to 1e-6.
    """
    a, b, omega = -1.0, 0.5, 1.0
    m = cartesian_hopf(a, b, omega)
    br = continue_orbits(m, "mu", 0.0, 0.6, options={"amplitude_of": "x", "ds": 0.05, "ds_max": 0.2})
    assert br.status.startswith("ok")
    assert abs(br.hopf["value"]) < 1e-12 and abs(br.hopf["omega"] - omega) < 1e-12
    assert len(br.orbits) >= 8
    for mu, o in zip(br.values, br.orbits):
        r = math.sqrt(-mu / a)
        T = 2 * math.pi / (omega - b * mu / a)
        assert o.amplitude == pytest.approx(r, rel=1e-8)
        radius = np.hypot(o.states["x"], o.states["y"])
        assert np.max(np.abs(radius - r)) < 1e-6 * r
        assert o.period == pytest.approx(T, rel=1e-8)
        assert abs(o.trivial_multiplier - 1) < 1e-9
        k = int(np.argmax(np.abs(o.multipliers - 1)))
        assert complex(o.multipliers[k]).real == pytest.approx(math.exp(-2 * mu * T), rel=1e-7, abs=1e-10)
        assert o.stable
    assert br.values[-1] > 0.6 and not br.folds and not br.period_doublings


def test_subcritical_normal_form_unstable_cycles():
    """a = +1, b = −0.3, ω = 2: the cycles r² = −μ/a exist for μ < 0 and are unstable, with
    nontrivial multiplier exp(−2μT) > 1 (same derivation as above), T = 2π/(ω − bμ/a).
    Same tolerances as the supercritical case."""
    a, b, omega = 1.0, -0.3, 2.0
    m = cartesian_hopf(a, b, omega)
    br = continue_orbits(m, "mu", 0.0, -0.3, options={"amplitude_of": "y", "ds": 0.05, "start": "tangent"})
    assert br.values[-1] < -0.3
    for mu, o in zip(br.values, br.orbits):
        assert mu < 0
        T = 2 * math.pi / (omega - b * mu / a)
        assert o.amplitude == pytest.approx(math.sqrt(-mu / a), rel=1e-8)
        assert o.period == pytest.approx(T, rel=1e-8)
        k = int(np.argmax(np.abs(o.multipliers - 1)))
        assert complex(o.multipliers[k]).real == pytest.approx(math.exp(-2 * mu * T), rel=1e-7)
        assert not o.stable


def test_fold_of_cycles_bautin():
    """Fold of cycles of r' = r(μ + r² − r⁴) (a = 1, c5 = −1, b = 0), θ' = ω.

    Derivation: cycles satisfy μ = r⁴ − r²; dμ/d(r²) = 2r² − 1 = 0 gives the fold at r² = 1/2,
    μ_f = −1/4, period 2π/ω.  Multiplier: exp(T·d/dr[r(μ + r² − r⁴)]) = exp(T(2r² − 4r⁴)) on the
    cycle: > 1 (unstable) for r² < 1/2, < 1 (stable) for r² > 1/2.  The fold is located by regula
    falsi on the tangent's μ component; the tolerance 1e-8 on μ_f reflects the quadratic shape of
    the branch at the fold (an arclength error δ gives a μ error ~δ²) and the collocation accuracy.
    """
    m = cartesian_hopf(1.0, 0.0, 1.5, c5=-1.0)
    br = continue_orbits(m, "mu", 0.0, 0.5, options={"amplitude_of": "x", "ds": 0.05, "ds_max": 0.1,
                                                     "max_points": 80})
    assert len(br.folds) == 1
    f = br.folds[0]
    assert f["located"]
    assert f["value"] == pytest.approx(-0.25, abs=1e-8)
    assert f["amplitude"] == pytest.approx(math.sqrt(0.5), rel=1e-6)
    assert f["period"] == pytest.approx(2 * math.pi / 1.5, rel=1e-9)
    for mu, o in zip(br.values, br.orbits):
        r2 = o.amplitude ** 2
        assert mu == pytest.approx(r2 * r2 - r2, abs=1e-8)
        k = int(np.argmax(np.abs(o.multipliers - 1)))
        assert complex(o.multipliers[k]).real == pytest.approx(math.exp(o.period * (2 * r2 - 4 * r2 * r2)),
                                                               rel=1e-6)
        if abs(r2 - 0.5) > 1e-3:
            assert o.stable == (r2 > 0.5)
    d = br.to_dict()
    assert d["folds"][0]["value"] == pytest.approx(-0.25, abs=1e-8)
    assert {"value", "amplitude", "period", "stable", "multipliers"} <= set(d["orbits"][0])


def test_brusselator_amplitude_law():
    """Brusselator with A = 2 near its Hopf point B_c = 1 + A² = 5 (methods.md known answer 2).

    Closed form (derived here, not taken from the code): at B_c the Jacobian at (A, B/A) is
    [[A², A²], [−(1+A²), −A²]], ω = A; the eigenvector for iA has q_y = −(1 − i/A) q_x, so with
    ‖q‖ = 1, |q_x| = A/√(2A² + 1).  With Re λ' = ½ and l1 = −(A²+2)/(2A(2A²+1)), Re c1 = l1 ω,
    |z|² = −Re λ'(B − B_c)/Re c1 = (2A²+1)(B − B_c)/(A²+2), and x ≈ A + 2 Re(z q_x e^{iωt}) has
    amplitude 2|z||q_x|, i.e. amplitude² = 4A²(B − B_c)/(A² + 2) = (8/3)(B − B_c) for A = 2
    (normalisation-free).  The law holds up to O(B − B_c) relative corrections; the test fits
    amplitude²/(B − B_c) = k0 + k1 (B − B_c) on the first orbits (B − B_c < 0.02) and asserts
    k0 = 8/3 to 0.5 %, and each orbit with B − B_c < 0.005 to 1 %.  The amplitude is the half
    range of x over the orbit (the even harmonics shift the mean at second order).
    """
    A = 2.0
    m = brusselator(A)
    br = continue_orbits(m, "B", 5.01, 5.05, options={"amplitude_of": "x", "ds": 0.002, "ds_max": 0.01,
                                                     "start_step": 5e-4})
    assert br.hopf["value"] == pytest.approx(5.0, abs=1e-10)
    assert br.hopf["omega"] == pytest.approx(A, abs=1e-10)
    eps, amp2 = [], []
    for B, o in zip(br.values, br.orbits):
        half = 0.5 * (np.max(o.sample()[1][0]) - np.min(o.sample()[1][0]))
        e = B - 5.0
        assert e > 0
        if e < 0.005:
            assert half ** 2 / e == pytest.approx(8 / 3, rel=1e-2)
        if e < 0.02:
            eps.append(e)
            amp2.append(half ** 2)
        assert abs(o.trivial_multiplier - 1) < 1e-9
        assert o.stable   # supercritical: l1 < 0
    assert len(eps) >= 4
    k1, k0 = np.polyfit(eps, np.array(amp2) / np.array(eps), 1)
    assert k0 == pytest.approx(8 / 3, rel=5e-3)


def test_brusselator_orbit_against_shooting_and_from_time_series():
    """A Brusselator cycle (A = 1, B = 2.5: supercritical, stable) by collocation from two simulated
    time series (scipy's solve_ivp as a dict, and a SimulationResult of shimmy_fmu.analysis.simulate)
    and by shooting.

    Reference: single shooting (Newton on the flow map of scipy's DOP853 at rtol 1e-12,
    shimmy_fmu.analysis.shooting), independent of collocation.  The collocation orbit is started
    from a simulated time series (solve_ivp, transients discarded) and must give the same period
    to 1e-8 relative (shooting ~1e-11, collocation with 60 intervals ~1e-10) and the same
    nontrivial Floquet multiplier to 1e-6 (shooting's variational equation at rtol 1e-12).
    """
    from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
    m = brusselator(1.0)
    par = {"B": 2.5}
    rhs = lambda t, u: [1 - 3.5 * u[0] + u[0] ** 2 * u[1], 2.5 * u[0] - u[0] ** 2 * u[1]]  # noqa: E731
    sol = solve_ivp(rhs, (0, 200), [1.2, 2.0], method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=np.linspace(150, 200, 5001))
    series = {"t": sol.t, "states": {"x": sol.y[0], "y": sol.y[1]}}
    orb = periodic_orbit(m, par, series, options={"intervals": 60, "amplitude_of": "x"})
    assert isinstance(orb, PeriodicOrbit)
    sh = periodic_orbit_by_shooting(m, par, sol.y[:, -1], orb.period, options={"rtol": 1e-12})
    assert orb.period == pytest.approx(sh.T, rel=1e-8)
    k_sh = int(np.argmin(np.abs(sh.multipliers)))
    k_co = int(np.argmin(np.abs(orb.multipliers)))
    assert orb.multipliers[k_co].real == pytest.approx(sh.multipliers[k_sh].real, rel=1e-6)
    assert orb.amplitude == pytest.approx(float(np.max(np.abs(sh.x[0]))), rel=1e-4)
    # a SimulationResult of the project's integrator is accepted as the guess as well
    from shimmy_fmu.analysis.simulate import simulate
    res = simulate(m, par, init={"x": 1.2, "y": 2.0}, t_end=120.0, options={"dt_out": 0.01, "rtol": 1e-10,
                                                                          "atol": 1e-12})
    orb2 = periodic_orbit(m, par, res, options={"amplitude_of": "x"})
    assert orb2.period == pytest.approx(sh.T, rel=1e-8)
    # the same series starts a branch at B = 2.5
    br = continue_orbits(m, "B", 2.5, 2.6, options={"initial_orbit": series, "ds": 0.05, "amplitude_of": "x"})
    assert br.values[0] == 2.5 and br.values[-1] > 2.6
    assert br.orbits[0].period == pytest.approx(sh.T, rel=1e-8)


def test_period_doubling_detected():
    """Period doubling on the half-twisted cycle (``twisted_cycle``) as α crosses 0.

    Derivation: the circle r = 1, z = 0 is a cycle for every α with period T = 2π/ω.  In the
    rotating transverse frame (a, b) the linearisation is diagonal, a' = αa, b' = βb, and the frame
    turns by Rot(π) over one period, so the transverse monodromy is Rot(π) diag(e^{αT}, e^{βT}) and
    the nontrivial multipliers are −e^{αT} and −e^{βT}: one crosses −1 at α = 0.  The test starts
    from a sampled circle (the time-series start) at α = −0.2 and asserts the period doubling at
    α = 0 to 1e-8 (regula falsi to machine precision on a smooth test function; collocation error
    of the multiplier ~1e-10) and the multipliers along the branch to 1e-7.
    """
    omega, beta = 1.0, -0.5
    m = twisted_cycle(omega, beta)
    t = np.linspace(0, 2 * np.pi / omega, 200)
    circle = {"t": t, "states": {"x": np.cos(omega * t), "y": np.sin(omega * t), "z": 0 * t}}
    br = continue_orbits(m, "alpha", -0.2, 0.2, options={"initial_orbit": circle, "amplitude_of": "x",
                                                         "ds": 0.05, "ds_max": 0.1})
    assert br.status.startswith("ok")
    assert len(br.period_doublings) == 1
    pd = br.period_doublings[0]
    assert pd["located"] and pd["value"] == pytest.approx(0.0, abs=1e-8)
    T = 2 * np.pi / omega
    for al, o in zip(br.values, br.orbits):
        assert o.period == pytest.approx(T, rel=1e-9)
        want = sorted([-math.exp(al * T), -math.exp(beta * T)])
        got = sorted(np.real(np.delete(o.multipliers, int(np.argmin(np.abs(o.multipliers - 1))))))
        assert got == pytest.approx(want, rel=1e-7)
        assert o.stable == (al < 0)


def test_bad_input_is_reported():
    """Bad input raises ParameterError naming the thing and the choices (no computation needed)."""
    m = cartesian_hopf(-1.0, 0.0, 1.0)
    with pytest.raises(ParameterError, match="'nu' is not a parameter"):
        continue_orbits(m, "nu", 0.0)
    with pytest.raises(ParameterError, match="unknown orbit option 'step'"):
        continue_orbits(m, "mu", 0.0, options={"step": 1})
    with pytest.raises(ParameterError, match="amplitude_of 'psi' is not a state"):
        continue_orbits(m, "mu", 0.0, options={"amplitude_of": "psi"})
    with pytest.raises(ParameterError, match="intervals=2"):
        continue_orbits(m, "mu", 0.0, options={"intervals": 2})
    with pytest.raises(ParameterError, match="initial orbit lacks state 'y'"):
        periodic_orbit(m, {"mu": 0.1}, {"t": np.linspace(0, 1, 20), "states": {"x": np.zeros(20)}})
    with pytest.raises(AnalysisError, match="no complex eigenvalue"):
        # a = 0, omega = 0: the equilibrium has no complex pair, so there is no Hopf point to start from
        continue_orbits(cartesian_hopf(-1.0, 0.0, 0.0), "mu", 0.1)


def test_branch_to_dict_and_plot(tmp_path):
    """The JSON form has the documented keys and the plot is written (smoke test of the report)."""
    from shimmy_fmu.report.orbit_plots import plot_orbit_branch
    m = cartesian_hopf(1.0, 0.0, 1.0, c5=-1.0)
    br = continue_orbits(m, "mu", 0.0, 0.1, options={"amplitude_of": "x", "ds": 0.1, "max_points": 40})
    assert isinstance(br, OrbitBranch)
    d = br.to_dict()
    assert set(d) >= {"model", "parameter", "parameters", "orbits", "folds", "period_doublings", "status"}
    assert d["parameter"] == "mu" and "mu" not in d["parameters"]
    assert isinstance(d["orbits"][0]["multipliers"][0], list)
    path = tmp_path / "branch.png"
    plot_orbit_branch(br, path)
    assert path.stat().st_size > 1000


def test_continuation_in_an_alias():
    """Continuing in the alias ν = 2μ of the supercritical normal form (a = −1, b = 0, ω = 1) gives
    the circles r² = μ = ν/2 (closed form above) at the alias values; the chain rule dμ/dν = ½ goes
    through central differences of the alias map (exact for a linear map up to rounding), so the
    same 1e-8 tolerance as for the physical parameter applies."""
    m = cartesian_hopf(-1.0, 0.0, 1.0, alias=True)
    br = continue_orbits(m, "nu", 0.0, 0.4, options={"amplitude_of": "x", "ds": 0.05, "ds_max": 0.2})
    assert br.parameter == "nu" and br.values[-1] > 0.4
    for nu, o in zip(br.values, br.orbits):
        assert o.amplitude == pytest.approx(math.sqrt(nu / 2), rel=1e-8)
        assert o.parameters["mu"] == pytest.approx(nu / 2, rel=1e-12)


def test_mesh_adaptation_improves_a_sharp_orbit():
    """Property: on the strongly non-sinusoidal Brusselator cycle at A = 1, B = 3.5 (slow–fast
    phases), moving the 40 mesh intervals to equidistribute the error estimate must reduce the
    period error against single shooting (DOP853, rtol 1e-12, error ~1e-11) by more than 100x
    (measured: ~2e-6 relative uniform, < 1e-10 adapted) and the |trivial multiplier − 1| likewise."""
    from shimmy_fmu.analysis.shooting import periodic_orbit_by_shooting
    A, B = 1.0, 3.5
    m = brusselator(A)
    rhs = lambda t, u: [A - (B + 1) * u[0] + u[0] ** 2 * u[1], B * u[0] - u[0] ** 2 * u[1]]  # noqa: E731
    sol = solve_ivp(rhs, (0, 200), [1.2, 2.0], method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=np.linspace(150, 200, 20001))
    series = {"t": sol.t, "states": {"x": sol.y[0], "y": sol.y[1]}}
    uni = periodic_orbit(m, {"B": B}, series, options={"intervals": 40, "adapt": 0})
    ada = periodic_orbit(m, {"B": B}, series, options={"intervals": 40, "adapt": 3})
    sh = periodic_orbit_by_shooting(m, {"B": B}, sol.y[:, -1], ada.period, options={"rtol": 1e-12})
    err_u, err_a = abs(uni.period / sh.T - 1), abs(ada.period / sh.T - 1)
    assert err_a < 1e-9 and err_a * 100 < err_u
    assert ada.extra["trivial_multiplier_error"] * 100 < uni.extra["trivial_multiplier_error"]
